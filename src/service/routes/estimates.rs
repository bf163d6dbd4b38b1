//! `/v1/estimates`: static loads with intervals from a passage and a succeeded calibration.

use std::sync::Arc;

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::sites::resolve_site;
use super::{PageParams, blocking, json_text, stored_body};
use crate::service::AppState;
use crate::service::api::{
    EstimateList, EstimateRequest, JobStatus, NormalizedCalibration, StoredEstimate,
};
use crate::service::clock::{now_ms, rfc3339};
use crate::service::error::{ApiError, ApiResult};
use crate::service::extract::{ApiJson, Page, encode_cursor};
use crate::service::ids::new_id;
use crate::wim::calibration::Calibration;
use crate::wim::estimate::{EstimateOptions, PassageInput, estimate};

/// A succeeded calibration, parsed once and kept: results never change once stored.
async fn succeeded_calibration(s: &AppState, id: &str) -> ApiResult<Arc<Calibration>> {
    if let Some(c) = s.calibrations.lock().ok().and_then(|m| m.get(id).cloned()) {
        return Ok(c);
    }
    let job = s
        .store
        .job_outcome(id)
        .await?
        .ok_or_else(|| ApiError::not_found("calibration", id))?;
    let result = match (job.status, job.result) {
        (JobStatus::Succeeded, Some(r)) => r,
        (status, _) => {
            return Err(ApiError::conflict(format!(
                "calibration {id} is {}: an estimate needs a succeeded calibration",
                status.as_str()
            ))
            .with_field("calibration_id"));
        }
    };
    let cal: Calibration = blocking(move || serde_json::from_str(&result))
        .await?
        .map_err(ApiError::internal)?;
    let cal = Arc::new(cal);
    if let Ok(mut m) = s.calibrations.lock() {
        // A crude bound: calibrations are small and few are hot; forgetting them all is cheap.
        if m.len() >= 256 {
            m.clear();
        }
        m.insert(id.to_string(), cal.clone());
    }
    Ok(cal)
}

/// Refuses an estimate at a site with a calibration made for another track or layout: the
/// calibration's statistics belong to the site it simulated (docs/model.md §7). A calibration
/// that named the same site passes; one that spelled out the same track and layout does too.
async fn check_calibration_site(
    s: &AppState,
    calibration_id: &str,
    site_id: &str,
) -> ApiResult<()> {
    let doc = resolve_site(s, site_id).await?;
    let row = s
        .store
        .job(calibration_id)
        .await?
        .ok_or_else(|| ApiError::not_found("calibration", calibration_id))?;
    let req: NormalizedCalibration =
        serde_json::from_str(&row.request).map_err(ApiError::internal)?;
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

/// Estimates the static loads of a passage with a succeeded calibration (paper Eq. 7, docs/model.md
/// §7.3) and stores the estimate.
#[utoipa::path(post, path = "/v1/estimates", tag = "estimates", operation_id = "create_estimate",
    request_body = EstimateRequest,
    responses((status = 201, description = "The stored estimate: the `estimate` output plus `id`", body = StoredEstimate,
        headers(("Location" = String, description = "/v1/estimates/{id}")))))]
pub async fn create_estimate(
    State(s): State<AppState>,
    ApiJson(req): ApiJson<EstimateRequest>,
) -> ApiResult<Response> {
    let passage: PassageInput = match (req.passage, &req.simulation_id) {
        (Some(p), None) => p,
        (None, Some(sim)) => {
            let readings = s
                .store
                .simulation_readings(sim)
                .await?
                .ok_or_else(|| ApiError::not_found("simulation", sim))?;
            PassageInput::Readings(serde_json::from_str(&readings).map_err(ApiError::internal)?)
        }
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "simulation_id",
                "give passage or simulation_id, not both",
            ));
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "passage",
                "is required (or simulation_id, the id of a stored simulation)",
            ));
        }
    };
    let cal = succeeded_calibration(&s, &req.calibration_id).await?;
    if let Some(site_id) = &req.site_id {
        check_calibration_site(&s, &req.calibration_id, site_id).await?;
    }
    let defaults = EstimateOptions::default();
    let opts = EstimateOptions {
        estimator: req.estimator.unwrap_or(defaults.estimator),
        confidence: req.confidence.unwrap_or(defaults.confidence),
        noise_n: req.noise_n,
        line_category: req.line_category,
    };
    let id = new_id("est");
    let now = now_ms();
    let stored = {
        let (id, calibration_id, simulation_id, site_id) = (
            id.clone(),
            req.calibration_id.clone(),
            req.simulation_id,
            req.site_id,
        );
        blocking(move || {
            estimate(&cal, &passage, opts).map(|estimate| StoredEstimate {
                id,
                calibration_id,
                simulation_id,
                site_id,
                created_at: rfc3339(now),
                estimate,
            })
        })
        .await??
    };
    let body = serde_json::to_string(&stored).map_err(ApiError::internal)?;
    s.store
        .insert_estimate(&id, &req.calibration_id, &body, now)
        .await?;
    Ok(json_text(
        StatusCode::CREATED,
        body,
        Some(&format!("/v1/estimates/{id}")),
    ))
}

/// A stored estimate, exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/estimates/{id}", tag = "estimates", operation_id = "get_estimate",
    params(("id" = String, Path, description = "The estimate id", example = "est_5e6f7a8b9c0d1e2f3a4b")),
    responses((status = 200, description = "The estimate", body = StoredEstimate)))]
pub async fn get_estimate(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    stored_body(s.store.estimate_body(&id).await?, "estimate", &id)
}

/// Stored estimates in the order they were made, each exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/estimates", tag = "estimates", operation_id = "list_estimates",
    params(PageParams),
    responses((status = 200, description = "A page of estimates", body = EstimateList)))]
pub async fn list_estimates(State(s): State<AppState>, page: Page) -> ApiResult<Response> {
    let rows = s
        .store
        .list_estimates(page.after.unwrap_or(0), i64::from(page.limit) + 1)
        .await?;
    let limit = page.limit as usize;
    let next_cursor = (rows.len() > limit).then(|| encode_cursor(rows[limit - 1].seq));
    // The stored bodies are spliced in verbatim: a list item is byte for byte what POST returned.
    let body = super::spliced_list(
        rows.iter().take(limit).map(|r| r.body.as_str()),
        next_cursor,
    );
    Ok(json_text(StatusCode::OK, body, None))
}
