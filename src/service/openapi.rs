//! The OpenAPI 3.1 document: routes from the handlers' `#[utoipa::path]`, schemas from the types,
//! and the problem+json error responses added here from one table, so that every operation
//! documents each error it can return, with an example, in the same words.

use utoipa::OpenApi;
use utoipa::openapi::{ContentBuilder, HttpMethod, Ref, ResponseBuilder};

use super::api::*;
use super::error::Problem;
use super::routes;
use crate::model::site::SiteInput;
use crate::model::track::{
    BallastInput, FoundationInput, RailInput, RailpadInput, SleeperInput, TrackInput,
};
use crate::model::unevenness::{HarmonicInput, ProfileInput};
use crate::model::vehicle::{Attachment, Axle, Body, Suspension, VehicleDef};
use crate::wim::calibration::{Calibration, CalibrationMethod};
use crate::wim::estimate::{
    AxleEstimate, Estimate, Estimator, LimitCheck, LimitStatus, LineCategory, PassageInput,
    RawPassage, ReadingsPassage, VehicleEstimate,
};
use crate::wim::simulation::{ContactForce, PairSignal, Passage, Signals};

#[derive(OpenApi)]
#[openapi(
    info(title = "railwim"),
    paths(
        routes::health,
        routes::track_classes,
        routes::list_vehicles,
        routes::create_vehicle,
        routes::get_vehicle,
        routes::create_calibration,
        routes::list_calibrations,
        routes::get_calibration,
        routes::cancel_calibration,
        routes::create_simulation,
        routes::get_simulation,
        routes::create_estimate,
        routes::list_estimates,
        routes::get_estimate,
    ),
    components(schemas(
        Problem, Health, QueueDepth, TrackClass, TrackClassList, VehicleEntry, VehicleList, VehicleDef, Body,
        Suspension, Attachment, Axle, CalibrationRequest, NormalizedCalibration, JobStatus, JobProgress, JobError,
        CalibrationJob, JobAccepted, CalibrationList, Calibration, CalibrationMethod, SimulationRequest,
        StoredSimulation, Passage, ContactForce, Signals, PairSignal, ProfileInput, HarmonicInput, SiteInput,
        TrackInput, RailInput, RailpadInput, SleeperInput, BallastInput, FoundationInput, EstimateRequest,
        StoredEstimate, EstimateList, Estimate, AxleEstimate, VehicleEstimate, LimitCheck, LimitStatus,
        LineCategory, Estimator, PassageInput, ReadingsPassage, RawPassage,
    )),
    tags(
        (name = "service", description = "Liveness"),
        (name = "catalogue", description = "Track classes and rolling stock"),
        (name = "calibrations", description = "Monte Carlo calibrations, run as background jobs"),
        (name = "simulations", description = "Synthetic passages"),
        (name = "estimates", description = "Static loads with intervals from a passage and a calibration"),
    )
)]
struct ApiDoc;

const USAGE: &str = "Calibrations run as background jobs (`POST /v1/calibrations`, then poll \
`GET /v1/calibrations/{id}`); simulations and estimates answer at once. Errors are \
`application/problem+json` (RFC 9457) naming the offending `field`. Lists page with `?limit=&cursor=`. \
A browsable copy of this document is at `/docs`.";

/// The problem kinds an operation can answer, by status.
#[derive(Clone, Copy)]
enum Fault {
    Malformed,
    Invalid,
    BadParam,
    NotFound,
    Conflict,
    TooLarge,
    NotJson,
    Internal,
    Unavailable,
}

impl Fault {
    fn status(self) -> u16 {
        match self {
            Self::Malformed | Self::BadParam => 400,
            Self::Invalid => 422,
            Self::NotFound => 404,
            Self::Conflict => 409,
            Self::TooLarge => 413,
            Self::NotJson => 415,
            Self::Internal => 500,
            Self::Unavailable => 503,
        }
    }

    fn describe(self, op: &str) -> (&'static str, serde_json::Value) {
        let p = |kind: &str, title: &str, status: u16, detail: &str, field: Option<&str>| {
            let mut v = serde_json::json!({
                "type": format!("urn:railwim:problem:{kind}"), "title": title, "status": status, "detail": detail,
            });
            if let (Some(f), Some(o)) = (field, v.as_object_mut()) {
                o.insert("field".into(), f.into());
            }
            v
        };
        match self {
            Self::Malformed => (
                "The body is not well-formed JSON",
                p(
                    "malformed-json",
                    "Malformed JSON",
                    400,
                    "EOF while parsing an object at line 1 column 42",
                    None,
                ),
            ),
            Self::Invalid => {
                let (detail, field) = match op {
                    "create_vehicle" => ("must list 1 to 32 axles", "axles"),
                    "create_simulation" => (
                        "must be a finite number greater than 0 (got -5)",
                        "speed_mps",
                    ),
                    "create_estimate" => {
                        ("must lie strictly between 0 and 1 (got 1.5)", "confidence")
                    }
                    _ => ("must be 1 to 8 (got 9)", "track_class"),
                };
                (
                    "A value is missing, of the wrong type, unknown or out of range; `field` names it",
                    p("invalid-value", "Invalid value", 422, detail, Some(field)),
                )
            }
            Self::BadParam => (
                "A query parameter is not acceptable",
                p(
                    "invalid-parameter",
                    "Invalid parameter",
                    400,
                    "must be an integer from 1 to 500 (got \"0\")",
                    Some("limit"),
                ),
            ),
            Self::NotFound => {
                let detail = match op {
                    "get_vehicle" => "no vehicle with id \"veh_0000\"",
                    "get_simulation" => "no simulation with id \"sim_0000\"",
                    "get_estimate" => "no estimate with id \"est_0000\"",
                    _ => "no calibration with id \"cal_0000\"",
                };
                ("No such id", p("not-found", "Not found", 404, detail, None))
            }
            Self::Conflict => match op {
                "create_estimate" => (
                    "The calibration has not succeeded (yet)",
                    p(
                        "conflict",
                        "Conflict",
                        409,
                        "calibration cal_3f2a9c0d1b7e4a5f6c80 is running: an estimate needs a succeeded calibration",
                        Some("calibration_id"),
                    ),
                ),
                _ => (
                    "The job has already finished",
                    p(
                        "conflict",
                        "Conflict",
                        409,
                        "calibration cal_3f2a9c0d1b7e4a5f6c80 has already succeeded; only a queued or running job can be cancelled",
                        None,
                    ),
                ),
            },
            Self::TooLarge => (
                "The body is over the limit (judged from Content-Length before it is read)",
                p(
                    "body-too-large",
                    "Request body too large",
                    413,
                    "the body is over the limit of 16777216 bytes",
                    None,
                ),
            ),
            Self::NotJson => (
                "The body is not application/json",
                p(
                    "unsupported-media-type",
                    "Unsupported media type",
                    415,
                    "the body must be application/json, not \"text/plain\"",
                    None,
                ),
            ),
            Self::Unavailable => (
                "The store does not answer",
                p(
                    "unavailable",
                    "Service unavailable",
                    503,
                    "the service's store does not answer",
                    None,
                ),
            ),
            Self::Internal => (
                "A fault of the service (its store failed); never the answer to bad input",
                p(
                    "internal",
                    "Internal error",
                    500,
                    "the service failed to handle the request; it has been logged",
                    None,
                ),
            ),
        }
    }
}

/// Which errors each operation can answer.
fn errors_of(op: &str) -> &'static [Fault] {
    use Fault::*;
    const BODY: &[Fault] = &[Malformed, Invalid, TooLarge, NotJson, Internal];
    match op {
        "health" => &[Unavailable],
        "list_track_classes" => &[Internal],
        "list_vehicles" | "list_calibrations" | "list_estimates" => &[BadParam, Internal],
        "get_vehicle" | "get_calibration" | "get_simulation" | "get_estimate" => {
            &[NotFound, Internal]
        }
        "cancel_calibration" => &[NotFound, Conflict, Internal],
        "create_estimate" => &[
            Malformed, Invalid, NotFound, Conflict, TooLarge, NotJson, Internal,
        ],
        _ => BODY,
    }
}

/// The document as served and committed.
pub fn document() -> utoipa::openapi::OpenApi {
    let mut doc = ApiDoc::openapi();
    // Description and licence come from Cargo.toml, so the two never disagree.
    doc.info.version = env!("CARGO_PKG_VERSION").to_string();
    doc.info.description = Some(format!("{}\n\n{USAGE}", env!("CARGO_PKG_DESCRIPTION")));
    let mut license = utoipa::openapi::License::new(env!("CARGO_PKG_LICENSE"));
    license.identifier = Some(env!("CARGO_PKG_LICENSE").to_string());
    doc.info.license = Some(license);
    for item in doc.paths.paths.values_mut() {
        let ops = [
            (HttpMethod::Get, item.get.as_mut()),
            (HttpMethod::Post, item.post.as_mut()),
            (HttpMethod::Delete, item.delete.as_mut()),
        ];
        for (_, op) in ops {
            let Some(op) = op else { continue };
            let name = op.operation_id.clone().unwrap_or_default();
            for e in errors_of(&name) {
                let (description, example) = e.describe(&name);
                let content = ContentBuilder::new()
                    .schema(Some(Ref::from_schema_name("Problem")))
                    .example(Some(example))
                    .build();
                let response = ResponseBuilder::new()
                    .description(description)
                    .content("application/problem+json", content)
                    .build();
                op.responses
                    .responses
                    .insert(e.status().to_string(), response.into());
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
