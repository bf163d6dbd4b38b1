//! `/v1/calibrations`: Monte Carlo calibrations, queued as background jobs. This module also
//! maps the store's job rows to the REST resource.

use railwim_wim::calibration::{EngineChoice, default_support};
use std::sync::Arc;

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::catalogue::resolve_vehicle;
use super::jobs::JobRoute;
use super::pictures::{PlotParams, plot_query, svg_response};
use super::sites::{given_by_site, resolve_site};
use super::{PageParams, blocking, check_seed, json_body};
use crate::AppState;
use crate::api::{
    CalibrationJob, CalibrationList, CalibrationRequest, JobAccepted, JobStatus,
    NormalizedCalibration, ProfileSource,
};
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiJson, ApiQuery, NoQuery, SitePage};
use crate::ids::sha256_hex;
use crate::jobs::budget::{CALIBRATION_WORK, check_document};
use crate::store::{Job, JobKind};
use railwim_model::site::Rails;
use railwim_model::vehicle::Vehicle;
use railwim_wim::band::{CalibrationDocument, at_speed, check_speeds};
use railwim_wim::calibration::{CalibrationModel, DEFAULT_PROFILES, check_profiles};
use railwim_wim::site::SiteDocument;

/// The calibrations' place in the queue.
pub(crate) const ROUTE: JobRoute = JobRoute {
    kind: JobKind::Calibration,
    path: "/v1/calibrations",
};

/// A succeeded calibration, parsed once and kept: results never change once stored.
pub(crate) async fn succeeded_calibration(
    s: &AppState,
    id: &str,
) -> ApiResult<Arc<CalibrationDocument>> {
    if let Some(c) = s.calibrations.get(id) {
        return Ok(c);
    }
    let (status, doc) = s
        .store
        .calibration_outcome(id)
        .await?
        .ok_or_else(|| ApiError::not_found("calibration", id))?;
    let Some(cal) = doc else {
        return Err(ApiError::conflict(format!(
            "calibration {id} is {}: an estimate needs a succeeded calibration",
            status.as_str()
        ))
        .with_field("calibration_id"));
    };
    Ok(s.calibrations.insert(id, cal))
}

/// Refuses an estimate at a site with a calibration made for another track or layout: the
/// calibration's statistics belong to the site it simulated (docs/model.md §7). A calibration
/// that named the same site passes; one that spelled out the same track and layout does too.
pub(crate) async fn check_calibration_site(
    s: &AppState,
    calibration_id: &str,
    site_id: &str,
) -> ApiResult<()> {
    let doc = resolve_site(s, site_id).await?;
    let req = ROUTE
        .job::<NormalizedCalibration, serde::de::IgnoredAny>(s, calibration_id, false)
        .await?
        .request;
    if req.site_id.as_deref() == Some(site_id) {
        return Ok(());
    }
    let what = match (req.site == doc.layout(), req.track == doc.track()) {
        (true, true) => return Ok(()),
        (false, true) => "layout",
        (true, false) => "track",
        (false, false) => "track and layout",
    };
    Err(ApiError::invalid(
        "calibration_id",
        format!(
            "calibration {calibration_id} was made for another {what} than site {site_id:?}'s: calibrate for the site (site_id) first"
        ),
    ))
}

/// A calibration job as the REST resource (a list's jobs come without their results).
fn job_resource(p: Job<NormalizedCalibration, CalibrationDocument>) -> CalibrationJob {
    CalibrationJob {
        id: p.id,
        status: p.status,
        progress: p.progress,
        request: p.request,
        result: p.result,
        error: p.error,
        attempts: p.attempts,
        created_at: p.created_at,
        updated_at: p.updated_at,
        started_at: p.started_at,
        finished_at: p.finished_at,
    }
}

/// Every check of a calibration, made before it is queued so that bad input is a 422 now rather
/// than a failed job later: ranges and loads first (cheap, precise messages), then the model's own
/// set-up (the vehicle, track, site, speed against the critical speed, and the receptances, which
/// also refuse speeds so low that the vehicle is singular). The set-up is a few milliseconds in
/// release, paid once per new request; a repeated request is answered before this.
///
/// A band's speeds are checked as a list (count, order), then the set-up is made at its first and
/// last speed only: the critical-speed bound refuses the fastest speed first and the singular
/// receptances the slowest, so the speeds between pass when both ends do, and a 64-speed band
/// costs two set-ups, not 64. The job checks every speed again before it runs any.
fn validate_calibration(
    req: &NormalizedCalibration,
    vehicle: Vehicle,
    site: Option<&SiteDocument>,
) -> Result<(), ApiError> {
    check_seed("seed", req.seed)?;
    check_profiles("profiles", req.profiles)?;
    // Its work and its result's size, from the counts alone (docs/service.md "Limits").
    let speeds = ("speeds_mps", req.speeds().len().max(1) as u64);
    let profiles = ("profiles", u64::from(req.profiles));
    CALIBRATION_WORK.check(&[profiles, speeds])?;
    // Every profile's sample per axle and speed, and at a two-rail site each wheel's too.
    let per_axle = if req.site.rails == Rails::Both { 3 } else { 1 };
    check_document(
        "the calibration's result",
        &[
            profiles,
            speeds,
            ("vehicle", vehicle.axles.len() as u64 * per_axle),
        ],
    )?;
    // The loads against the vehicle's axles (the model reads them only for the `vehicle`
    // method).
    if let Some(loads) = req.axle_loads_n.as_deref() {
        vehicle.with_axle_loads(loads)?;
    }
    let spec = req.spec(vehicle)?;
    let source = req.profiles(site)?;
    let Some(speeds) = req.speeds_mps.as_deref() else {
        CalibrationModel::with_source(&spec, &source)?;
        return Ok(());
    };
    check_speeds("speeds_mps", speeds)?;
    let last = speeds.len() - 1;
    for i in if last == 0 { vec![0] } else { vec![0, last] } {
        let at = railwim_wim::calibration::CalibrationSpec {
            speed_mps: speeds[i],
            ..spec.clone()
        };
        CalibrationModel::with_source(&at, &source).map_err(|e| at_speed(e, i))?;
    }
    Ok(())
}

/// Exactly one of `speed_mps` and `speeds_mps` (docs/service.md "Speed bands").
fn one_speed_or_band(
    speed_mps: Option<f64>,
    speeds_mps: Option<Vec<f64>>,
) -> ApiResult<(Option<f64>, Option<Vec<f64>>)> {
    match (speed_mps, speeds_mps) {
        (Some(_), Some(_)) => Err(ApiError::invalid(
            "speeds_mps",
            "give speed_mps (one speed) or speeds_mps (a band), not both",
        )),
        (None, None) => Err(ApiError::invalid(
            "speed_mps",
            "is required (or speeds_mps, a speed band)",
        )),
        (Some(v), None) => Ok((Some(v), None)),
        (None, Some(band)) => {
            check_speeds("speeds_mps", &band)?;
            Ok((None, Some(band)))
        }
    }
}

/// The request with every default filled in and, when it names a site, the site's track, layout
/// and class taken in (docs/service.md, "Sites").
async fn normalize(
    s: &AppState,
    req: CalibrationRequest,
) -> ApiResult<(NormalizedCalibration, Option<SiteDocument>)> {
    let (speed_mps, speeds_mps) = one_speed_or_band(req.speed_mps, req.speeds_mps.clone())?;
    let mut document = None;
    let (track_class, site, track, profile_source) = match &req.site_id {
        None => {
            if req.profile_source == Some(ProfileSource::Measured) {
                return Err(ApiError::invalid(
                    "profile_source",
                    "`measured` needs site_id naming a site with a measured_profile",
                ));
            }
            let class = req.track_class.ok_or_else(|| {
                ApiError::invalid(
                    "track_class",
                    "is required (or site_id, naming a site that has a track_class)",
                )
            })?;
            (
                class,
                req.site.unwrap_or_default(),
                req.track.unwrap_or_default(),
                ProfileSource::Class,
            )
        }
        Some(id) => {
            let doc = resolve_site(s, id).await?;
            given_by_site(id, "site", req.site.is_some())?;
            given_by_site(id, "track", req.track.is_some())?;
            let class = match (doc.track_class, req.track_class) {
                (Some(_), given) => {
                    given_by_site(id, "track_class", given.is_some())?;
                    doc.track_class
                }
                (None, given) => given,
            }
            .ok_or_else(|| {
                ApiError::invalid(
                    "track_class",
                    format!("is required: site {id:?} has no track_class"),
                )
            })?;
            let measured = doc.measured_profile.is_some();
            let source = match req.profile_source {
                Some(ProfileSource::Measured) if !measured => {
                    return Err(ApiError::invalid(
                        "profile_source",
                        format!("`measured` needs a measured_profile, and site {id:?} has none"),
                    ));
                }
                Some(source) => source,
                None if measured => ProfileSource::Measured,
                None => ProfileSource::Class,
            };
            let resolved = (class, doc.layout(), doc.track(), source);
            document = Some(doc);
            resolved
        }
    };
    let support = req
        .support
        .unwrap_or_else(|| default_support(document.as_ref(), &site, &track));
    let norm = NormalizedCalibration {
        vehicle: req.vehicle,
        track_class,
        speed_mps,
        speeds_mps,
        profiles: req.profiles.unwrap_or(DEFAULT_PROFILES),
        seed: req.seed.unwrap_or(0),
        method: req.method.unwrap_or_default(),
        axle_loads_n: req.axle_loads_n,
        site,
        track,
        site_id: req.site_id,
        profile_source,
        support,
        contact: req.contact,
    };
    EngineChoice::checked(norm.support, norm.contact)?;
    Ok((norm, document))
}

/// Queues a calibration (docs/model.md §7.2). The same request again (same parameters once defaults
/// are filled in) answers `200` with the existing job instead of queueing another.
#[utoipa::path(post, path = "/v1/calibrations", tag = "calibrations", operation_id = "create_calibration",
    request_body = CalibrationRequest,
    responses(
        (status = 202, description = "Queued", body = JobAccepted,
            headers(("Location" = String, description = "/v1/calibrations/{id}"))),
        (status = 200, description = "The same request was already submitted: its live job", body = JobAccepted,
            headers(("Location" = String, description = "/v1/calibrations/{id}")),
            example = json!({"id": "cal_3f2a9c0d1b7e4a5f6c80", "status": "succeeded"}))))]
pub async fn create_calibration(
    State(s): State<AppState>,
    _: ApiQuery<NoQuery>,
    ApiJson(req): ApiJson<CalibrationRequest>,
) -> ApiResult<Response> {
    let (norm, site) = normalize(&s, req).await?;
    let vehicle = resolve_vehicle(&s, &norm.vehicle).await?;
    let request_json = serde_json::to_string(&norm).map_err(ApiError::internal)?;
    let vehicle_json = serde_json::to_string(&vehicle).map_err(ApiError::internal)?;
    // The idempotency key: the normalized request and the vehicle it resolved to, so that the
    // same words meaning a different vehicle (a preset changed by an upgrade) make a new job.
    let hash = sha256_hex(format!("{request_json}\n{vehicle_json}").as_bytes());
    // Progress counts over speeds × profiles.
    let steps = u64::from(norm.profiles) * norm.speeds().len().max(1) as u64;
    ROUTE
        .submit(&s, &hash, &request_json, &vehicle_json, steps, move || {
            validate_calibration(&norm, vehicle, site.as_ref())
        })
        .await
}

async fn fetch_job(s: &AppState, id: &str, with_result: bool) -> ApiResult<CalibrationJob> {
    Ok(job_resource(ROUTE.job(s, id, with_result).await?))
}

/// A calibration job: status, progress, the normalized request, and the result once it succeeded.
#[utoipa::path(get, path = "/v1/calibrations/{id}", tag = "calibrations", operation_id = "get_calibration",
    params(("id" = String, Path, description = "The job id", example = "cal_3f2a9c0d1b7e4a5f6c80")),
    responses((status = 200, description = "The job", body = CalibrationJob)))]
pub async fn get_calibration(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    let job = fetch_job(&s, &id, true).await?;
    json_body(StatusCode::OK, &job, None)
}

/// Calibration jobs in submission order, without their results (fetch one job for its result);
/// only those made for one site (`site_id`) when it is given.
#[utoipa::path(get, path = "/v1/calibrations", tag = "calibrations", operation_id = "list_calibrations",
    params(PageParams, ("site_id" = Option<String>, Query, description = "Only the calibrations made for this site (their request's `site_id`)", example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")),
    responses((status = 200, description = "A page of jobs", body = CalibrationList)))]
pub async fn list_calibrations(State(s): State<AppState>, q: SitePage) -> ApiResult<Response> {
    ROUTE
        .list(&s, &q.page, q.site_id.as_deref(), job_resource)
        .await
}

/// Cancels a queued or running job: it becomes `cancelled` at once, and a running calibration
/// stops at its next profile. Cancelling a cancelled job again is a no-op (`200`).
#[utoipa::path(delete, path = "/v1/calibrations/{id}", tag = "calibrations", operation_id = "cancel_calibration",
    params(("id" = String, Path, description = "The job id", example = "cal_3f2a9c0d1b7e4a5f6c80")),
    responses((status = 200, description = "The job, now `cancelled`", body = CalibrationJob)))]
pub async fn cancel_calibration(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    ROUTE.cancel(&s, &id).await?;
    json_body(StatusCode::OK, &fetch_job(&s, &id, false).await?, None)
}

/// The parameters a calibration's histogram takes: a picture's and `speed_mps`.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct HistogramKeys {
    width: Option<String>,
    height: Option<String>,
    speed_mps: Option<String>,
}

/// A calibration's samples as a picture (docs/plots.md): per axle, the histogram of its
/// profiles' P_dyn, the normal fit of its stored mean and Std, the mean and mean ± k·Std (k the
/// `coherent` prediction factor at 95 %). For a band, one of its speeds (`speed_mps`, default the
/// first). A job that has not succeeded has no samples: `409`.
#[utoipa::path(get, path = "/v1/calibrations/{id}/histogram.svg", tag = "calibrations", operation_id = "get_calibration_histogram",
    params(("id" = String, Path, description = "The job id", example = "cal_3f2a9c0d1b7e4a5f6c80"),
        PlotParams,
        ("speed_mps" = Option<f64>, Query, description = "A band calibration: which of its calibrated speeds to show (m/s; default its first). A single-speed calibration takes only its own speed", example = 40.0)),
    responses((status = 200, description = "The histograms, one panel per axle", content_type = "image/svg+xml", body = String)))]
pub async fn calibration_histogram(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<HistogramKeys>,
    uri: axum::http::Uri,
) -> ApiResult<Response> {
    let q = plot_query(&uri)?;
    let status = s
        .store
        .job_status_of(JobKind::Calibration, &id)
        .await?
        .ok_or_else(|| ApiError::not_found("calibration", &id))?;
    if status != JobStatus::Succeeded {
        return Err(ApiError::conflict(format!(
            "calibration {id} is {}: its histogram needs a succeeded calibration",
            status.as_str()
        )));
    }
    let cal = succeeded_calibration(&s, &id).await?;
    let svg = blocking(move || {
        railwim_plot::calibration_histogram(&cal, q.speed_mps, q.size)
            .map_err(|e| ApiError::bad_parameter(&e.field, e.message))
    })
    .await??;
    Ok(svg_response(svg))
}
