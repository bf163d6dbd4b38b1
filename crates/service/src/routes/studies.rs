//! `/v1/studies`: the engineering studies (docs/service.md "Studies"), queued as background jobs
//! of the same queue as calibrations (one table, a `kind` apart: leases, restarts, cancellation
//! and idempotency are the queue's). This module also maps the store's study rows to the REST
//! resource.

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde_json::Value;

use super::catalogue::vehicle_definition;
use super::jobs::JobRoute;
use super::{PageParams, blocking, check_seed, json_body};
use crate::AppState;
use crate::api::{JobAccepted, JobStatus, StudyJob, StudyList};
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiQuery, BLOCKING_PARSE_BYTES, JsonBytes, NoQuery, Page, parse_json};
use crate::ids::sha256_hex;
use crate::jobs::budget::LAYOUT_WORK;
use crate::store::{Job, JobKind};
use railwim_model::vehicle::VehicleDef;
use railwim_wim::simulation::VehicleRef;
use railwim_wim::study::layout::LayoutSpec;
use railwim_wim::study::sensitivity::SensitivitySpec;
use railwim_wim::study::{StudyReport, StudyRequest};
use railwim_wim::train::input::UniqueKeys;

/// The studies' place in the queue.
pub(crate) const ROUTE: JobRoute = JobRoute {
    kind: JobKind::Study,
    path: "/v1/studies",
};

/// A study job as the REST resource (a list's jobs come without their reports).
fn study_resource(p: Job<StudyRequest, StudyReport>) -> StudyJob {
    StudyJob {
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

/// The body as a study request: `kind` picks the study, and the other fields are that study's,
/// parsed on their own so that a bad one is named by its path in the body (`speeds_mps[2]`,
/// `track.rail.inertia_m4`), as every other request names it.
fn parse_request(body: Value) -> ApiResult<StudyRequest> {
    let Value::Object(mut fields) = body else {
        return Err(ApiError::invalid(
            "",
            "must be an object with `kind` and the study's fields",
        ));
    };
    let kinds = StudyRequest::KINDS
        .iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ");
    let kind = match fields.remove("kind") {
        None => {
            return Err(ApiError::invalid(
                "kind",
                format!("is required: one of {kinds}"),
            ));
        }
        Some(Value::String(k)) => k,
        Some(other) => {
            return Err(ApiError::invalid(
                "kind",
                format!("must be one of {kinds} (got {other})"),
            ));
        }
    };
    let rest = serde_json::to_vec(&Value::Object(fields)).map_err(ApiError::internal)?;
    match kind.as_str() {
        "sensitivity" => {
            let spec: SensitivitySpec = parse_json(&rest)?;
            check_seed("seed", spec.seed)?;
            Ok(StudyRequest::Sensitivity(spec))
        }
        "layout" => {
            let spec: LayoutSpec = parse_json(&rest)?;
            check_seed("seed", spec.seed)?;
            Ok(StudyRequest::Layout(spec))
        }
        other => Err(ApiError::invalid(
            "kind",
            format!("must be one of {kinds} (got {other:?})"),
        )),
    }
}

/// A layout study names its vehicle as a calibration does, a preset's name or a catalogue id, or
/// gives the vehicle itself. A catalogue vehicle goes into the stored request as its definition:
/// the job needs no catalogue to run (or to run again after a restart), and the request is the
/// same job whether it names the id or gives the same vehicle inline.
async fn with_catalogue_vehicle(s: &AppState, request: StudyRequest) -> ApiResult<StudyRequest> {
    match request {
        StudyRequest::Layout(mut spec) => {
            if let VehicleRef::Name(id) = &spec.vehicle
                && VehicleDef::preset(id).is_none()
            {
                spec.vehicle = VehicleRef::Object(Box::new(vehicle_definition(s, id).await?));
            }
            Ok(StudyRequest::Layout(spec))
        }
        other => Ok(other),
    }
}

/// Queues a study. The body is checked whole before anything is stored (a bad value is a `422`
/// naming its field); the same request again (the same values once defaults are filled in)
/// answers `200` with the existing job instead of queueing another.
#[utoipa::path(post, path = "/v1/studies", tag = "studies", operation_id = "create_study",
    request_body = StudyRequest,
    responses(
        (status = 202, description = "Queued", body = JobAccepted,
            headers(("Location" = String, description = "/v1/studies/{id}")),
            example = json!({"id": "std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6", "status": "queued"})),
        (status = 200, description = "The same request was already submitted: its live job", body = JobAccepted,
            headers(("Location" = String, description = "/v1/studies/{id}")),
            example = json!({"id": "std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6", "status": "succeeded"}))))]
pub async fn create_study(
    State(s): State<AppState>,
    _: ApiQuery<NoQuery>,
    JsonBytes(bytes): JsonBytes,
) -> ApiResult<Response> {
    // Read whole (refusing a key given twice, `kind` or any other), then as the study `kind`
    // names; a large body on the blocking pool (docs/service.md "Limits").
    let large = bytes.len() > BLOCKING_PARSE_BYTES;
    let parse = move || parse_request(parse_json::<UniqueKeys>(&bytes)?.0);
    let request = if large {
        blocking(parse).await??
    } else {
        parse()?
    };
    let request = with_catalogue_vehicle(&s, request).await?;
    // Every default is in the serialized form: it is what the job runs and what `request` shows.
    let request_json = serde_json::to_string(&request).map_err(ApiError::internal)?;
    // The idempotency key holds the job kind and the study's own `kind` (in the JSON), so that no
    // study shares one with a calibration or with a study of the other kind.
    let hash = sha256_hex(format!("{}\n{request_json}", ROUTE.kind.as_str()).as_bytes());
    let steps = request.steps() as u64;
    ROUTE
        .submit(&s, &hash, &request_json, "null", steps, move || {
            request.check().map_err(ApiError::from)?;
            // The sensitivity study is bounded by its own rows (cells × profiles, 50,000); the
            // layout study by its budget.
            match &request {
                StudyRequest::Sensitivity(_) => Ok(()),
                StudyRequest::Layout(_) => LAYOUT_WORK.check(&request.work()).map(|_| ()),
            }
        })
        .await
}

async fn fetch_study(s: &AppState, id: &str, with_result: bool) -> ApiResult<StudyJob> {
    Ok(study_resource(ROUTE.job(s, id, with_result).await?))
}

/// A study job: status, progress, the normalized request, and the report once it succeeded.
#[utoipa::path(get, path = "/v1/studies/{id}", tag = "studies", operation_id = "get_study",
    params(("id" = String, Path, description = "The job id", example = "std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6")),
    responses((status = 200, description = "The job", body = StudyJob)))]
pub async fn get_study(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    let job = fetch_study(&s, &id, true).await?;
    json_body(StatusCode::OK, &job, None)
}

/// A study's picture (docs/plots.md "Study pictures"): the sensitivity study's dynamic load against
/// speed per track class, one panel per train; the layout study's half-width against the number
/// of pairs. A job that has not succeeded has no report: `409`.
#[utoipa::path(get, path = "/v1/studies/{id}/plot.svg", tag = "studies", operation_id = "get_study_plot",
    params(("id" = String, Path, description = "The job id", example = "std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6"),
        super::pictures::PlotParams),
    responses((status = 200, description = "The study's picture", content_type = "image/svg+xml", body = String)))]
pub async fn study_plot(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<super::pictures::PictureKeys>,
    uri: axum::http::Uri,
) -> ApiResult<Response> {
    let q = super::pictures::plot_query(&uri)?;
    let job = fetch_study(&s, &id, true).await?;
    let Some(report) = job.result.filter(|_| job.status == JobStatus::Succeeded) else {
        return Err(ApiError::conflict(format!(
            "study {id} is {}: its picture needs a succeeded study",
            job.status.as_str()
        )));
    };
    // A stored report always has rows to draw: a refusal here is the store's fault, not the
    // caller's.
    let svg = blocking(move || {
        railwim_plot::study_plot(&report, q.size).map_err(|e| ApiError::internal(e.message))
    })
    .await??;
    Ok(super::pictures::svg_response(svg))
}

/// Study jobs in submission order, without their reports (fetch one job for its report).
#[utoipa::path(get, path = "/v1/studies", tag = "studies", operation_id = "list_studies",
    params(PageParams),
    responses((status = 200, description = "A page of jobs", body = StudyList)))]
pub async fn list_studies(State(s): State<AppState>, page: Page) -> ApiResult<Response> {
    ROUTE.list(&s, &page, None, study_resource).await
}

/// Cancels a queued or running study: it becomes `cancelled` at once, and a running study stops
/// at its next step. Cancelling a cancelled job again is a no-op (`200`).
#[utoipa::path(delete, path = "/v1/studies/{id}", tag = "studies", operation_id = "cancel_study",
    params(("id" = String, Path, description = "The job id", example = "std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6")),
    responses((status = 200, description = "The job, now `cancelled`", body = StudyJob)))]
pub async fn cancel_study(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    ROUTE.cancel(&s, &id).await?;
    json_body(StatusCode::OK, &fetch_study(&s, &id, false).await?, None)
}
