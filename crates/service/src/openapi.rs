//! The OpenAPI 3.1 document: routes from the handlers' `#[utoipa::path]`, schemas from the types,
//! and the problem+json error responses added here: which kinds each operation can answer and an
//! example of each, with status, type and title from [`ProblemKind`] (the same as the responses).

use serde_json::{Value, json};
use utoipa::OpenApi;
use utoipa::openapi::header::HeaderBuilder;
use utoipa::openapi::path::Operation;
use utoipa::openapi::schema::{ObjectBuilder, Schema};
use utoipa::openapi::security::{
    ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme,
};
use utoipa::openapi::{ContentBuilder, HttpMethod, Ref, RefOr, ResponseBuilder};

use super::api::*;
use super::error::{ApiError, Problem, ProblemKind};
use super::routes;
use super::routes::webhooks::{
    Delivery, DeliveryAttempt, DeliveryList, DeliveryState, Webhook, WebhookList, WebhookRequest,
};
use super::store::EventType;
use railwim_model::site::SiteInput;
use railwim_model::track::{
    BallastInput, FoundationInput, RailInput, RailpadInput, SleeperInput, TrackInput,
};
use railwim_model::unevenness::{HarmonicInput, ProfileInput};
use railwim_model::vehicle::{Attachment, Axle, Body, Suspension, VehicleDef};
use railwim_model::warning::{Warning, WarningCode};
use railwim_wim::band::{BandCalibration, CalibrationDocument};
use railwim_wim::calibration::{Calibration, CalibrationMethod};
use railwim_wim::drift::DriftStatus;
use railwim_wim::estimate::LineClass;
use railwim_wim::estimate::{
    AxleEstimate, Estimate, Estimator, LimitCheck, LimitStatus, LineCategory, PassageInput,
    RawPassage, ReadingsPassage, VehicleEstimate,
};
use railwim_wim::logger::{CsvUnit, LoggerInfo};
use railwim_wim::records::{Dropout, LoggerArtefacts};
use railwim_wim::simulation::{
    ContactForce, PairSignal, Passage, Signals, TrainDocument, TrainVehicleInput, VehicleRef,
};
use railwim_wim::site::{MAX_SITE_NAME_CHARS, MeasuredProfile, SiteDocument};
use railwim_wim::study::layout::{
    CorrelationPoint, LayoutReport, LayoutRow, LayoutSpec, SpeedDynamics,
};
use railwim_wim::study::sensitivity::{
    ContactLevel, FactorEncoding, SensitivityReport, SensitivityRow, SensitivitySpec, StudyTrain,
};
use railwim_wim::study::{StudyReport, StudyRequest};
use railwim_wim::train::{
    CovarianceBasis, Direction, Identification, MassPerMetre, OverloadSummary, PassageVehicle,
    RunningGearEstimate, TrainEstimate, TrainInput, TrainPassage, TrainTotal, Unweighed,
    UnweighedReason, VehicleLimit, VehiclePosition, VehicleWeight,
};

#[derive(OpenApi)]
#[openapi(
    info(title = "railwim"),
    paths(
        routes::health::health,
        routes::catalogue::track_classes,
        routes::catalogue::list_vehicles,
        routes::catalogue::create_vehicle,
        routes::catalogue::get_vehicle,
        routes::calibrations::create_calibration,
        routes::calibrations::list_calibrations,
        routes::calibrations::get_calibration,
        routes::calibrations::cancel_calibration,
        routes::calibrations::calibration_histogram,
        routes::simulations::create_simulation,
        routes::simulations::get_simulation,
        routes::simulations::delete_simulation,
        routes::simulations::simulation_signals,
        routes::estimates::create_estimate,
        routes::estimates::list_estimates,
        routes::estimates::get_estimate,
        routes::estimates::delete_estimate,
        routes::estimates::estimate_intervals,
        routes::sites::create_site,
        routes::sites::list_sites,
        routes::sites::get_site,
        routes::references::create_reference,
        routes::references::list_references,
        routes::references::delete_reference,
        routes::references::get_drift,
        routes::trains::create_train,
        routes::trains::list_trains,
        routes::trains::export_trains,
        routes::trains::get_train,
        routes::trains::delete_train,
        routes::trains::train_intervals,
        routes::studies::create_study,
        routes::studies::list_studies,
        routes::studies::get_study,
        routes::studies::cancel_study,
        routes::studies::study_plot,
        routes::webhooks::create_webhook,
        routes::webhooks::list_webhooks,
        routes::webhooks::delete_webhook,
        routes::webhooks::list_deliveries,
    ),
    components(schemas(
        Problem, Health, QueueDepth, TrackClass, TrackClassList, VehicleEntry, VehicleList, VehicleDef, Body,
        Suspension, Attachment, Axle, CalibrationRequest, NormalizedCalibration, JobStatus, JobProgress, JobError,
        CalibrationJob, JobAccepted, CalibrationList, Calibration, CalibrationDocument, BandCalibration,
        CalibrationMethod, SimulationRequest,
        StoredSimulation, Passage, ContactForce, Signals, PairSignal, ProfileInput, HarmonicInput, SiteInput,
        TrackInput, RailInput, RailpadInput, SleeperInput, BallastInput, FoundationInput, EstimateRequest,
        StoredEstimate, EstimateList, Estimate, AxleEstimate, VehicleEstimate, LimitCheck, LimitStatus,
        LineCategory, Estimator, PassageInput, ReadingsPassage, RawPassage, ProfileSource, SiteDocument,
        MeasuredProfile, StoredSite, SiteList, TrainDocument, TrainVehicleInput, VehicleRef, Direction,
        PassageVehicle, TrainRequest, StoredTrain, TrainList, TrainEstimate, VehicleWeight, TrainTotal,
        RunningGearEstimate, MassPerMetre, VehicleLimit, CovarianceBasis, OverloadSummary, VehiclePosition,
        Identification, LineClass, TrainInput, TrainPassage, LoggerCsv, StudyRequest, StudyReport, StudyJob,
        StudyList, SensitivitySpec, SensitivityReport, SensitivityRow, FactorEncoding, StudyTrain, ContactLevel,
        LayoutSpec, LayoutReport, LayoutRow, SpeedDynamics, CorrelationPoint, LoggerArtefacts, Dropout,
        Unweighed, UnweighedReason, Warning, WarningCode, LoggerInfo, CsvUnit,
        ReferenceRequest, StoredReference, ReferenceList, SiteDrift, DriftPoint, DriftStatus,
        EventType, WebhookRequest, Webhook, WebhookList, Delivery, DeliveryState, DeliveryAttempt, DeliveryList,
    )),
    tags(
        (name = "service", description = "Liveness"),
        (name = "catalogue", description = "Track classes and rolling stock"),
        (name = "calibrations", description = "Monte Carlo calibrations, run as background jobs"),
        (name = "simulations", description = "Synthetic passages"),
        (name = "estimates", description = "Static loads with intervals from a passage and a calibration"),
        (name = "sites", description = "Weighing sites: track, class, gauge layout, logger rate, measured profile"),
        (name = "trains", description = "Whole trains weighed axle by axle up to the train's total"),
        (name = "studies", description = "Engineering studies (sensitivity, gauge layout), run as background jobs"),
        (name = "webhooks", description = "Events (a train overloaded or badly loaded, a site drifting, a job failed) posted, signed, to subscribed urls on the allow-list"),
    )
)]
struct ApiDoc;

const USAGE: &str = "Calibrations and studies run as background jobs (`POST /v1/calibrations`, then poll \
`GET /v1/calibrations/{id}`; `POST /v1/studies`, then `GET /v1/studies/{id}`); simulations and estimates \
answer at once. Errors are \
`application/problem+json` (RFC 9457) naming the offending `field`. Lists page with `?limit=&cursor=`. \
A browsable copy of this document is at `/docs`.";

/// How the document describes a problem kind an operation can answer: the response's
/// description, the headers it carries besides Content-Type, and an example's detail and field
/// for that operation. Status, type and title come from [`ProblemKind`] itself.
fn describe(kind: ProblemKind, op: &str) -> (&'static str, &'static str, Option<&'static str>) {
    use ProblemKind::*;
    match kind {
        MalformedJson if op == "create_train" => (
            "The body is not well-formed JSON; or a query parameter is not acceptable (one the route does not take; with a `text/csv` body `site_id` missing, `confidence` not a number)",
            "EOF while parsing an object at line 1 column 42",
            None,
        ),
        MalformedJson => (
            "The body is not well-formed JSON; or a query parameter the route does not take (queries are strict)",
            "EOF while parsing an object at line 1 column 42",
            None,
        ),
        InvalidValue => {
            let (detail, field) = match op {
                "create_vehicle" => ("must list 1 to 32 axles", "axles"),
                "create_simulation" => (
                    "must be a finite number greater than 0 (got -5)",
                    "speed_mps",
                ),
                "create_estimate" => ("must lie strictly between 0 and 1 (got 1.5)", "confidence"),
                "create_site" => ("must be 1 to 100 characters", "name"),
                "create_webhook" => (
                    "host \"hooks.example.org\" (port 80) is not in RAILWIM_WEBHOOK_ALLOW",
                    "url",
                ),
                "create_study" => ("must be greater than 0 (got -5)", "speeds_mps[2]"),
                "create_train" => (
                    "no vehicle can be weighed; no calibration given covers freight-wagon at 30.01 m/s ×3: calibrate each type (method vehicle, a band covering its speed), or give a moving-mass calibration",
                    "calibration_ids",
                ),
                _ => ("must be 1 to 8 (got 9)", "track_class"),
            };
            (
                "A value is missing, of the wrong type, unknown or out of range; `field` names it",
                detail,
                Some(field),
            )
        }
        InvalidParameter => describe_parameter(op),
        NotFound => {
            let detail = match op {
                "get_vehicle" => "no vehicle with id \"veh_0000\"",
                "get_simulation" | "get_simulation_signals" | "delete_simulation" => {
                    "no simulation with id \"sim_0000\""
                }
                "get_estimate" | "get_estimate_intervals" | "delete_estimate" => {
                    "no estimate with id \"est_0000\""
                }
                "get_site" => "no site with id \"site_0000\"",
                "get_train" | "get_train_intervals" | "delete_train" => {
                    "no train with id \"trn_0000\""
                }
                "get_study" | "cancel_study" | "get_study_plot" => "no study with id \"std_0000\"",
                "delete_webhook" | "list_webhook_deliveries" => "no webhook with id \"whk_0000\"",
                _ => "no calibration with id \"cal_0000\"",
            };
            ("No such id", detail, None)
        }
        Conflict => describe_conflict(op),
        BodyTooLarge => (
            "The body is over the limit (judged from Content-Length before it is read)",
            "the body is over the limit of 16777216 bytes",
            None,
        ),
        UnsupportedMediaType if op == "create_train" => (
            "The body is neither application/json nor text/csv",
            "POST /v1/trains takes application/json or text/csv, not \"application/x-www-form-urlencoded\"",
            None,
        ),
        UnsupportedMediaType => (
            "The body is not application/json",
            "POST /v1/calibrations takes application/json, not \"text/plain\"",
            None,
        ),
        Unavailable => (
            "The store does not answer",
            "the service's store does not answer",
            None,
        ),
        Unauthorized => (
            "No API key, or one that is not configured (only when the server has keys)",
            "an API key is required: send `Authorization: Bearer <key>` or `X-API-Key: <key>`",
            None,
        ),
        Forbidden => (
            "The API key has the `read` scope; this operation needs `write`",
            "this API key has the read scope; POST needs write",
            None,
        ),
        QueueFull => (
            "Too many jobs (calibrations and studies) are queued (`RAILWIM_MAX_QUEUED`, default 100); retry after `Retry-After` seconds",
            "100 jobs (calibrations and studies) are already queued; retry later",
            None,
        ),
        StorageUnavailable => (
            "The store cannot be used for now (disk full, read-only, I/O error, locked), or the request took over 120 s; retry later",
            "the service's store cannot be written (disk full); retry later",
            None,
        ),
        Internal => (
            "A fault of the service (its store failed); never the answer to bad input",
            "the service failed to handle the request; it has been logged",
            None,
        ),
        // Not documented per operation: a timeout is documented with the storage 503 (the same
        // status and advice), the others answer routes and methods that do not exist.
        MethodNotAllowed | Timeout | Http(_) => ("", "", None),
    }
}

/// [`describe`] for [`ProblemKind::Conflict`]: what each operation finds not yet (or no longer) so.
fn describe_conflict(op: &str) -> (&'static str, &'static str, Option<&'static str>) {
    match op {
        "get_calibration_histogram" => (
            "The calibration has not succeeded (yet): it has no samples to draw",
            "calibration cal_3f2a9c0d1b7e4a5f6c80 is running: its histogram needs a succeeded calibration",
            None,
        ),
        "create_train" => (
            "A calibration named in `calibration_ids` has not succeeded (yet)",
            "calibration cal_3f2a9c0d1b7e4a5f6c80 is running: an estimate needs a succeeded calibration",
            Some("calibration_ids[0]"),
        ),
        "create_estimate" => (
            "The calibration has not succeeded (yet); or, by `site_id` without `calibration_id`, no succeeded calibration of the site and train type covers the passage's speed: then `calibration_request` is the `POST /v1/calibrations` body that would (the example below is the first kind)",
            "calibration cal_3f2a9c0d1b7e4a5f6c80 is running: an estimate needs a succeeded calibration",
            Some("calibration_id"),
        ),
        "get_study_plot" => (
            "The study has not succeeded (yet): it has no report to draw",
            "study std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6 is running: its picture needs a succeeded study",
            None,
        ),
        "cancel_study" => (
            "The job has already finished",
            "study std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6 has already succeeded; only a queued or running job can be cancelled",
            None,
        ),
        _ => (
            "The job has already finished",
            "calibration cal_3f2a9c0d1b7e4a5f6c80 has already succeeded; only a queued or running job can be cancelled",
            None,
        ),
    }
}

/// [`describe`] for [`ProblemKind::InvalidParameter`]: what each operation's query refuses.
fn describe_parameter(op: &str) -> (&'static str, &'static str, Option<&'static str>) {
    match op {
        _ if op.ends_with("_histogram") => (
            "A query parameter is not acceptable (`width`, `height`, or `speed_mps` not a calibrated speed)",
            "must be an integer from 200 to 4000 pixels (got \"100\")",
            Some("width"),
        ),
        _ if op.ends_with("_intervals") || op.ends_with("_signals") || op == "get_study_plot" => (
            "A query parameter is not acceptable (`width`, `height`)",
            "must be an integer from 200 to 4000 pixels (got \"100\")",
            Some("width"),
        ),
        "export_trains" => (
            "A query parameter is not acceptable (`limit`, `cursor`, a filter), or one the route does not take",
            "must be an integer from 1 to 5000 (got \"0\")",
            Some("limit"),
        ),
        _ if op.starts_with("list_") && op != "list_track_classes" => (
            "A query parameter is not acceptable (`limit`, `cursor`, a filter), or one the route does not take",
            "must be an integer from 1 to 500 (got \"0\")",
            Some("limit"),
        ),
        _ => (
            "A query parameter the route does not take (docs/service.md \"Paging\": queries are strict)",
            "is not a parameter of this route: it takes none",
            Some("verbose"),
        ),
    }
}

/// The descriptions of the headers a problem kind's response carries besides Content-Type.
fn headers_of(kind: ProblemKind) -> Vec<(&'static str, &'static str)> {
    let mut h = Vec::new();
    if kind.challenges() {
        h.push((
            "WWW-Authenticate",
            "`Bearer realm=\"railwim\"`: send the key as `Authorization: Bearer <key>` (or `X-API-Key`)",
        ));
    }
    if kind.retry_after().is_some() {
        h.push((
            "Retry-After",
            if kind == ProblemKind::QueueFull {
                "Seconds to wait before submitting again"
            } else {
                "Seconds to wait before trying again"
            },
        ));
    }
    h
}

/// Which problems each operation can answer: what its own input can go wrong in, then what
/// every read or write answers (a bad key, a read-only key, the store failing).
fn errors_of(op: &str) -> Vec<ProblemKind> {
    use ProblemKind::*;
    /// A JSON body that is not acceptable.
    const BODY: &[ProblemKind] = &[
        MalformedJson,
        InvalidValue,
        BodyTooLarge,
        UnsupportedMediaType,
    ];
    const READ: &[ProblemKind] = &[Unauthorized, Internal, StorageUnavailable];
    const WRITE: &[ProblemKind] = &[Unauthorized, Forbidden, Internal, StorageUnavailable];
    let parts: &[&[ProblemKind]] = match op {
        "health" => &[&[Unavailable]],
        "list_track_classes" => &[READ],
        "list_vehicles" | "list_calibrations" | "list_estimates" | "list_sites" | "list_trains"
        | "list_studies" | "export_trains" | "list_webhooks" => &[&[InvalidParameter], READ],
        "list_references" | "get_site_drift" => &[&[NotFound], READ],
        "delete_reference" => &[&[NotFound], WRITE],
        "create_reference" => &[BODY, &[NotFound], WRITE],
        "list_webhook_deliveries" => &[&[InvalidParameter, NotFound], READ],
        "get_vehicle" | "get_calibration" | "get_simulation" | "get_estimate" | "get_site"
        | "get_train" | "get_study" => &[&[NotFound], READ],
        "cancel_calibration" | "cancel_study" => &[&[NotFound, Conflict], WRITE],
        "delete_simulation" | "delete_estimate" | "delete_train" | "delete_webhook" => {
            &[&[NotFound], WRITE]
        }
        // The pictures (docs/plots.md): `?width=&height=`, the id, and a calibration that has not
        // succeeded.
        "get_calibration_histogram" | "get_study_plot" => {
            &[&[InvalidParameter, NotFound, Conflict], READ]
        }
        "get_estimate_intervals" | "get_train_intervals" | "get_simulation_signals" => {
            &[&[InvalidParameter, NotFound], READ]
        }
        "create_estimate" => &[BODY, &[NotFound, Conflict], WRITE],
        // Its 400s are also a CSV body's query parameters (one example per status: see
        // `describe`, MalformedJson).
        "create_train" => &[BODY, &[NotFound, Conflict], WRITE],
        "create_calibration" | "create_study" => &[BODY, &[QueueFull], WRITE],
        _ => &[BODY, WRITE],
    };
    // Every route reads its query strictly: a parameter it does not take is a 400 (first, so
    // that a body's 400, which says so too, describes the status where both apply).
    let mut kinds = parts.concat();
    if !kinds.contains(&InvalidParameter) {
        kinds.insert(0, InvalidParameter);
    }
    kinds
}

/// An example problem document of `kind`, built by the error type itself.
fn problem_example(kind: ProblemKind, detail: &str, field: Option<&str>) -> Value {
    let mut e = ApiError::new(kind, detail);
    if let Some(f) = field {
        e = e.with_field(f);
    }
    serde_json::to_value(e.problem()).unwrap_or(Value::Null)
}

/// The scope an operation needs, `None` for open ones.
fn scope_of(op: &str, method: &HttpMethod) -> Option<&'static str> {
    match (op, method) {
        ("health", _) => None,
        (_, HttpMethod::Get) => Some("read"),
        _ => Some("write"),
    }
}

const AUTH_USAGE: &str = "Access: when the server is configured with API keys (`RAILWIM_API_KEYS`, \
`RAILWIM_API_KEYS_FILE`), every operation but `/health` needs one, sent as `Authorization: Bearer <key>` \
(or `X-API-Key: <key>`): `GET`s need the `read` or `write` scope, `POST` and `DELETE` need `write`. \
Without keys the server listens on loopback only and asks for none.";

/// A calibration result as the service returns it (a real 5-profile run).
fn calibration_example() -> Value {
    json!({
        "method": "moving-mass", "vehicle": "alfa-pendular", "speed_mps": 40.0, "track_class": 7,
        "profiles": 5, "seed": 1, "unsprung_mass_kg": [2003.0], "static_n": [195000.0],
        "mean_n": [195142.8071700369], "std_n": [414.1611523970509], "p_dyn_n": [142.80717003688915],
        "samples_n": [[195446.2897937888, 194833.56966130625, 195698.10961011235, 194728.34401693704, 195007.7227680399]],
        "train_unsprung_mass_kg": [1711.0, 1711.0, 1711.0, 1711.0],
        "site": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25},
        "critical_speed_mps": 161.39704223152333, "warnings": []
    })
}

/// An estimate as the service returns it (a real run against [`calibration_example`]).
fn estimate_example() -> Value {
    json!({
        "id": "est_06b69adbd994a33c935c", "calibration_id": "cal_f5bd98124835096fd79e",
        "created_at": "2026-12-14T03:42:06.470Z", "estimator": "coherent", "confidence": 0.95,
        "z": 1.959963986120195, "speed_mps": 40.0,
        "axles": [{"measured_n": 130050.0, "estimate_n": 129928.01144886015, "min_n": 129234.60717840251,
            "max_n": 130621.4157193178, "readings": 6, "readings_std_n": 816.7006795638167,
            "unsprung_mass_kg": 1711.0, "mass_ratio": 0.854218671992012,
            "limit": {"category": "C", "limit_n": 196133.0, "status": "within"}}],
        "vehicle": {"estimate_n": 129928.01144886015, "min_n": 129234.60717840251, "max_n": 130621.4157193178},
        "reading_noise_n": 0.0, "calibration_speed_mps": 40.0, "warnings": []
    })
}

/// A stored simulation, its arrays shortened to a few entries (a real one holds thousands).
fn simulation_example() -> Value {
    json!({
        "id": "sim_0c1d2e3f4a5b6c7d8e9f", "speed_mps": 40.0, "vehicle": "moving-mass",
        "unsprung_mass_kg": [2003.0], "static_axle_loads_n": [195000.0], "axle_positions_m": [0.0],
        "contact_force": {"x_m": [15.0, 15.05, 15.1], "force_n": [[195210.4, 195188.9, 195160.2]]},
        "pair_readings_n": [[195843.1, 194577.0, 195120.6, 195931.8, 194410.2, 195302.5]],
        "p_dyn_n": [195197.5],
        "signals": {"sample_rate_hz": 5000.0, "t0_s": 0.0,
            "pairs": [{"x_m": 25.3, "gap_m": 0.25, "load_n": [0.0, 12.5, 240.8]}]},
        "critical_speed_mps": 161.39704223152333, "warnings": []
    })
}

fn job_example(status: &str) -> Value {
    let mut job = json!({
        "id": "cal_f5bd98124835096fd79e", "status": status, "progress": {"done": 5, "total": 5},
        "request": {"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40.0, "profiles": 5, "seed": 1,
            "method": "moving-mass", "site": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25},
            "track": {"rails": 2, "rail": {"youngs_modulus_pa": 200000000000.0, "inertia_m4": 0.00003055,
                "area_m2": 0.00767, "density_kg_m3": 7850.0}, "sleeper_spacing_m": 0.6,
                "railpad": {"stiffness_n_per_m": 200000000.0, "damping_ns_per_m": 30000.0},
                "sleeper": {"mass_kg": 315.0},
                "ballast": {"youngs_modulus_pa": 130000000.0, "density_kg_m3": 1550.0, "height_m": 0.35,
                    "width_m": 2.5, "loss_factor": 0.06},
                "foundation": {"stiffness_n_per_m2": 61444574.396772295, "damping_ns_per_m2": 487339.7172404482}}},
        "attempts": 1, "created_at": "2026-12-14T03:42:05.855Z", "updated_at": "2026-12-14T03:42:05.865Z",
        "started_at": "2026-12-14T03:42:05.856Z", "finished_at": "2026-12-14T03:42:05.865Z"
    });
    if let Some(o) = job.as_object_mut() {
        match status {
            "succeeded" => {
                o.insert("result".into(), calibration_example());
            }
            "cancelled" => {
                o.insert("progress".into(), json!({"done": 2, "total": 5}));
            }
            _ => {}
        }
    }
    job
}

/// A band calibration's job: its request and its band document (one speed here, for brevity).
fn band_job_example() -> Value {
    let mut job = job_example("succeeded");
    let single = calibration_example();
    if let Some(o) = job.as_object_mut() {
        o.insert("progress".into(), json!({"done": 10, "total": 10}));
        if let Some(r) = o.get_mut("request").and_then(Value::as_object_mut) {
            r.remove("speed_mps");
            r.insert("speeds_mps".into(), json!([40.0, 45.0]));
        }
        let at = |v: f64| {
            let mut c = single.clone();
            c["speed_mps"] = v.into();
            c
        };
        o.insert(
            "result".into(),
            json!({"method": single["method"], "vehicle": single["vehicle"], "track_class": single["track_class"],
                "profiles": single["profiles"], "seed": single["seed"], "generator": railwim_model::unevenness::GENERATOR,
                "speeds_mps": [40.0, 45.0], "by_speed": [at(40.0), at(45.0)]}),
        );
    }
    job
}

/// Both result shapes of `GET /v1/calibrations/{id}`: a single speed and a band.
fn set_calibration_examples(op: &mut Operation) {
    use utoipa::openapi::example::ExampleBuilder;
    if let Some(RefOr::T(response)) = op.responses.responses.get_mut("200")
        && let Some(RefOr::T(content)) = response.content.get_mut("application/json")
    {
        content.example = None;
        for (name, summary, value) in [
            (
                "single",
                "A single-speed calibration",
                job_example("succeeded"),
            ),
            ("band", "A speed band (`speeds_mps`)", band_job_example()),
        ] {
            content.examples.insert(
                name.to_string(),
                RefOr::T(
                    ExampleBuilder::new()
                        .summary(summary)
                        .value(Some(value))
                        .build(),
                ),
            );
        }
    }
}

/// Real answers for the success responses whose schema alone says little.
fn success_examples(op: &str) -> Vec<(&'static str, Value)> {
    match op {
        "get_calibration" => vec![],
        "cancel_calibration" => vec![("200", job_example("cancelled"))],
        "list_calibrations" => {
            let mut job = job_example("succeeded");
            if let Some(o) = job.as_object_mut() {
                o.remove("result");
            }
            vec![("200", json!({"items": [job], "next_cursor": "c12"}))]
        }
        "create_estimate" => vec![("201", estimate_example())],
        "get_estimate" => vec![("200", estimate_example())],
        "list_estimates" => vec![("200", json!({"items": [estimate_example()]}))],
        "create_simulation" => vec![("201", simulation_example())],
        "get_simulation" => vec![("200", simulation_example())],
        _ => vec![],
    }
}

fn set_example(op: &mut Operation, status: &str, example: Value) {
    if let Some(RefOr::T(response)) = op.responses.responses.get_mut(status)
        && let Some(RefOr::T(content)) = response.content.get_mut("application/json")
    {
        content.example = Some(example);
    }
}

/// A property of a component schema, for what the derives cannot take from the code.
fn property<'a>(
    doc: &'a mut utoipa::openapi::OpenApi,
    schema: &str,
    prop: &str,
) -> Option<&'a mut Schema> {
    let RefOr::T(Schema::Object(o)) = doc.components.as_mut()?.schemas.get_mut(schema)? else {
        return None;
    };
    match o.properties.get_mut(prop)? {
        RefOr::T(s) => Some(s),
        RefOr::Ref(_) => None,
    }
}

/// What the derives take only as literals, written from the constants the code checks against.
fn from_constants(doc: &mut utoipa::openapi::OpenApi) {
    let method = format!(
        "Default `{}`; the other method by name.",
        CalibrationMethod::default().as_str()
    );
    if let Some(Schema::OneOf(one)) = property(doc, "CalibrationRequest", "method") {
        one.description = Some(method);
    }
    if let Some(Schema::Object(name)) = property(doc, "SiteDocument", "name") {
        name.min_length = Some(1);
        name.max_length = Some(MAX_SITE_NAME_CHARS);
        // Not only white space (the name is checked trimmed).
        name.pattern = Some("\\S".to_string());
    }
}

/// A stored site is its document plus `id`. The derive composes that as `allOf`, but the
/// document refuses unknown fields (`additionalProperties: false`, as a request must), and JSON
/// Schema would then refuse the `id` beside it: the stored site is written as the document's own
/// object with `id` added.
fn stored_site_schema(doc: &mut utoipa::openapi::OpenApi) {
    let Some(components) = doc.components.as_mut() else {
        return;
    };
    let Some(RefOr::T(Schema::Object(site))) = components.schemas.get("SiteDocument").cloned()
    else {
        return;
    };
    let Some(RefOr::T(Schema::AllOf(stored))) = components.schemas.get("StoredSite").cloned()
    else {
        return;
    };
    let mut object = site;
    let id = ObjectBuilder::new()
        .schema_type(utoipa::openapi::schema::Type::String)
        .examples([serde_json::json!("site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")])
        .build();
    object
        .properties
        .insert("id".into(), RefOr::T(Schema::Object(id)));
    object.required.insert(0, "id".into());
    object.description = stored.description;
    object.example = stored.example;
    components
        .schemas
        .insert("StoredSite".into(), RefOr::T(Schema::Object(object)));
}

/// A study's request and report are tagged by `kind` beside the study's own fields. The derive
/// writes each variant as `allOf` of the study's schema and `{kind}`, but a study's request refuses
/// unknown fields (`additionalProperties: false`), and JSON Schema would then refuse the `kind`
/// beside them: each variant is written as the study's own object with `kind` added (required,
/// first), and the `oneOf` gets `kind` as its discriminator.
fn tagged_study_schemas(doc: &mut utoipa::openapi::OpenApi) {
    use utoipa::openapi::Discriminator;
    let Some(components) = doc.components.as_mut() else {
        return;
    };
    for name in ["StudyRequest", "StudyReport"] {
        let Some(RefOr::T(Schema::OneOf(mut one))) = components.schemas.get(name).cloned() else {
            continue;
        };
        for variant in one.items.iter_mut() {
            let RefOr::T(Schema::AllOf(all)) = variant else {
                continue;
            };
            let (mut study, mut tag) = (None, None);
            for part in &all.items {
                match part {
                    RefOr::Ref(r) => {
                        let key = r.ref_location.rsplit('/').next().unwrap_or_default();
                        if let Some(RefOr::T(Schema::Object(o))) = components.schemas.get(key) {
                            study = Some(o.clone());
                        }
                    }
                    RefOr::T(Schema::Object(o)) => tag = o.properties.get("kind").cloned(),
                    _ => {}
                }
            }
            let (Some(mut object), Some(kind)) = (study, tag) else {
                continue;
            };
            object.properties.shift_insert(0, "kind".into(), kind);
            object.required.insert(0, "kind".into());
            if all.description.is_some() {
                object.description = all.description.clone();
            }
            *variant = RefOr::T(Schema::Object(object));
        }
        one.discriminator = Some(Discriminator::new("kind"));
        components
            .schemas
            .insert(name.into(), RefOr::T(Schema::OneOf(one)));
    }
}

/// The document as served and committed.
pub fn document() -> utoipa::openapi::OpenApi {
    let mut doc = ApiDoc::openapi();
    from_constants(&mut doc);
    stored_site_schema(&mut doc);
    tagged_study_schemas(&mut doc);
    // Description and licence come from Cargo.toml, so the two never disagree.
    doc.info.version = env!("CARGO_PKG_VERSION").to_string();
    let mut license = utoipa::openapi::License::new(env!("CARGO_PKG_LICENSE"));
    license.identifier = Some(env!("CARGO_PKG_LICENSE").to_string());
    doc.info.license = Some(license);
    doc.info.description = Some(format!(
        "{}\n\n{USAGE}\n\n{AUTH_USAGE}",
        env!("CARGO_PKG_DESCRIPTION")
    ));
    if let Some(components) = doc.components.as_mut() {
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some(
                        "An API key with the `read` or `write` scope: `Authorization: Bearer <key>`",
                    ))
                    .build(),
            ),
        );
        components.add_security_scheme(
            "api_key",
            SecurityScheme::ApiKey(ApiKey::Header(ApiKeyValue::with_description(
                "X-API-Key",
                "The same API key in the `X-API-Key` header instead",
            ))),
        );
    }
    for item in doc.paths.paths.values_mut() {
        let ops = [
            (HttpMethod::Get, item.get.as_mut()),
            (HttpMethod::Post, item.post.as_mut()),
            (HttpMethod::Delete, item.delete.as_mut()),
        ];
        for (method, op) in ops {
            let Some(op) = op else { continue };
            let name = op.operation_id.clone().unwrap_or_default();
            if let Some(scope) = scope_of(&name, &method) {
                op.security = Some(vec![
                    SecurityRequirement::new("bearer", [scope]),
                    SecurityRequirement::new("api_key", [scope]),
                ]);
            }
            for (status, example) in success_examples(&name) {
                set_example(op, status, example);
            }
            if name == "get_calibration" {
                set_calibration_examples(op);
            }
            for kind in errors_of(&name) {
                let (description, detail, field) = describe(kind, &name);
                let example = problem_example(kind, detail, field);
                let content = ContentBuilder::new()
                    .schema(Some(Ref::from_schema_name("Problem")))
                    .example(Some(example))
                    .build();
                let mut response = ResponseBuilder::new()
                    .description(description)
                    .content("application/problem+json", content);
                for (h, d) in headers_of(kind) {
                    let schema = if h == "Retry-After" {
                        utoipa::openapi::ObjectBuilder::new()
                            .schema_type(utoipa::openapi::schema::Type::Integer)
                            .minimum(Some(0))
                            .build()
                    } else {
                        utoipa::openapi::ObjectBuilder::new()
                            .schema_type(utoipa::openapi::schema::Type::String)
                            .build()
                    };
                    response = response.header(
                        h,
                        HeaderBuilder::new()
                            .schema(Some(schema))
                            .description(Some(d))
                            .build(),
                    );
                }
                let response = response.build();
                op.responses
                    .responses
                    .insert(kind.status().as_u16().to_string(), response.into());
            }
        }
    }
    doc
}

pub fn json() -> String {
    let mut s = document()
        .to_pretty_json()
        .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::extract::MAX_LIMIT;
    use crate::routes::MAX_SEED;
    use railwim_model::site::{MAX_SAMPLE_RATE_HZ, MIN_SAMPLE_RATE_HZ};
    use railwim_model::unevenness::TrackClass;
    use railwim_wim::calibration::MAX_PROFILES;

    /// (minimum, maximum) of a JSON schema object.
    fn bounds(schema: &Value) -> (f64, f64) {
        let num = |k: &str| {
            schema[k]
                .as_f64()
                .unwrap_or_else(|| panic!("no {k} in {schema}"))
        };
        (num("minimum"), num("maximum"))
    }

    /// utoipa takes only literals for `minimum`/`maximum`: every bound the document declares is
    /// compared here with the constant the code checks against.
    #[test]
    fn declared_bounds_are_the_codes_constants() {
        let doc: Value = serde_json::from_str(&json()).unwrap();
        let schemas = &doc["components"]["schemas"];
        let cal = &schemas["CalibrationRequest"]["properties"];
        assert_eq!(
            bounds(&cal["track_class"]),
            (f64::from(TrackClass::MIN), f64::from(TrackClass::MAX))
        );
        assert_eq!(bounds(&cal["profiles"]), (1.0, f64::from(MAX_PROFILES)));
        assert_eq!(bounds(&cal["seed"]), (0.0, MAX_SEED as f64));
        let sim = &schemas["SimulationRequest"]["properties"];
        assert_eq!(
            bounds(&sim["sample_rate_hz"]),
            (MIN_SAMPLE_RATE_HZ, MAX_SAMPLE_RATE_HZ)
        );
        assert_eq!(bounds(&sim["noise_seed"]), (0.0, MAX_SEED as f64));
        let site = &schemas["SiteDocument"]["properties"];
        assert_eq!(
            bounds(&site["sample_rate_hz"]),
            (MIN_SAMPLE_RATE_HZ, MAX_SAMPLE_RATE_HZ)
        );
        assert_eq!(
            bounds(&site["track_class"]),
            (f64::from(TrackClass::MIN), f64::from(TrackClass::MAX))
        );
        assert_eq!(site["name"]["maxLength"], MAX_SITE_NAME_CHARS);
        for request in ["EstimateRequest", "TrainRequest"] {
            assert_eq!(
                bounds(&schemas[request]["properties"]["noise_n"]),
                (0.0, railwim_wim::estimate::MAX_NOISE_N),
                "{request}"
            );
        }
        let params = doc["paths"]["/v1/trains"]["post"]["parameters"]
            .as_array()
            .unwrap();
        let noise = params.iter().find(|p| p["name"] == "noise_n").unwrap();
        assert_eq!(
            bounds(&noise["schema"]),
            (0.0, railwim_wim::estimate::MAX_NOISE_N)
        );
        let train = &schemas["TrainRequest"]["properties"];
        assert_eq!(
            train["calibration_ids"]["maxItems"],
            crate::routes::MAX_CALIBRATIONS_CHOSEN_FROM
        );
        assert_eq!(site["name"]["minLength"], 1);
        for path in [
            "/v1/vehicles",
            "/v1/calibrations",
            "/v1/estimates",
            "/v1/sites",
        ] {
            let params = doc["paths"][path]["get"]["parameters"].as_array().unwrap();
            let limit = params.iter().find(|p| p["name"] == "limit").unwrap();
            assert_eq!(
                bounds(&limit["schema"]),
                (1.0, f64::from(MAX_LIMIT)),
                "{path}"
            );
        }
    }

    /// The documented default method is the code's.
    #[test]
    fn the_documented_default_method_is_the_codes() {
        let doc: Value = serde_json::from_str(&json()).unwrap();
        let method = &doc["components"]["schemas"]["CalibrationRequest"]["properties"]["method"];
        let text = method["description"].as_str().unwrap();
        let default = format!("Default `{}`", CalibrationMethod::default().as_str());
        assert!(text.starts_with(&default), "{text}");
    }

    /// Every documented problem has the status, type and title the error type gives its kind.
    #[test]
    fn documented_problems_come_from_the_error_kinds() {
        let doc: Value = serde_json::from_str(&json()).unwrap();
        let mut seen = 0;
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                let name = op["operationId"].as_str().unwrap();
                // One example per status: it must be one of the kinds that status stands for.
                let kinds = errors_of(name);
                for kind in &kinds {
                    let status = kind.status().as_u16().to_string();
                    let ex =
                        &op["responses"][&status]["content"]["application/problem+json"]["example"];
                    let of_status: Vec<&ProblemKind> = kinds
                        .iter()
                        .filter(|k| k.status() == kind.status())
                        .collect();
                    let shown = of_status
                        .iter()
                        .find(|k| ex["type"] == k.problem_type())
                        .unwrap_or_else(|| panic!("{method} {path} {status}: {}", ex["type"]));
                    assert_eq!(ex["status"], kind.status().as_u16(), "{method} {path}");
                    assert_eq!(ex["title"], shown.title(), "{method} {path}");
                    seen += 1;
                }
            }
        }
        assert!(seen > 40, "{seen}");
    }
}
