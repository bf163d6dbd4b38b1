//! `/v1/estimates`: static loads with intervals from a passage and a succeeded calibration.

use std::sync::Arc;

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::catalogue::resolve_vehicle;
use super::sites::resolve_site;
use super::{PageParams, blocking, json_text, stored_body};
use crate::AppState;
use crate::api::{EstimateList, EstimateRequest, NormalizedCalibration, StoredEstimate};
use crate::clock::{now_ms, rfc3339};
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiJson, ApiQuery, NoQuery, Page};
use crate::ids::new_id;
use crate::store::Table;
use crate::store::{Field, StoredReadings};
use railwim_wim::band::covering_band;
use railwim_wim::calibration::CalibrationMethod;
use railwim_wim::estimate::{PassageDocument, PassageInput, estimate_with};
use railwim_wim::signals::read_signals;

/// A stored one-vehicle simulation's passage, parsed once and kept (simulations never change);
/// a train simulation is refused, naming `simulation_id`.
async fn simulation_passage(s: &AppState, sim: &str) -> ApiResult<Arc<PassageDocument>> {
    if let Some(p) = s.passages.get(sim) {
        return Ok(p);
    }
    let doc = match s
        .store
        .simulation_passage(sim)
        .await?
        .ok_or_else(|| ApiError::not_found("simulation", sim))?
    {
        StoredReadings::Vehicle(doc) => *doc,
        StoredReadings::Train => {
            return Err(ApiError::invalid(
                "simulation_id",
                format!("{sim} is a train simulation: weigh it with POST /v1/trains"),
            ));
        }
    };
    Ok(s.passages.insert(sim, doc))
}

/// How many of a site's calibrations of one train type the pick looks through, newest first.
const PICK_LOOKS_AT: i64 = super::MAX_CALIBRATIONS_CHOSEN_FROM as i64;

/// The passage's measured speed, as the estimate will read it: a readings passage's own
/// `speed_mps`, or the speed the library fits to raw signals.
async fn passage_speed(passage: &PassageInput) -> ApiResult<f64> {
    let v = match passage {
        PassageInput::Readings(p) => p.speed_mps,
        PassageInput::Raw(raw) => {
            let signals = raw.signals.clone();
            blocking(move || read_signals(&signals)).await??.speed_mps
        }
    };
    if !(v.is_finite() && v > 0.0) {
        return Err(ApiError::invalid(
            "passage.speed_mps",
            format!("must be a finite number greater than 0 (got {v})"),
        ));
    }
    Ok(v)
}

/// The site's succeeded calibration of train type `vehicle` that covers `speed_mps`
/// (docs/service.md "Picking the site's calibration"): among those whose speed or band covers it
/// ([`NormalizedCalibration::covers`]), the newest of method `vehicle` (the train type's own
/// statistics), else the newest of any other method. None: a `409` whose `calibration_request` is
/// the calibration that would cover it. The caller has resolved the site (a `404` for an unknown
/// one) when it read its limits.
async fn pick_calibration(
    s: &AppState,
    site_id: &str,
    vehicle: &str,
    speed_mps: f64,
) -> ApiResult<String> {
    let parsed = s
        .store
        .site_calibration_requests::<NormalizedCalibration>(site_id, vehicle, PICK_LOOKS_AT)
        .await?;
    let covering = |method: Option<CalibrationMethod>| {
        parsed
            .iter()
            .find(|(_, r)| r.covers(speed_mps) && method.is_none_or(|m| r.method == m))
    };
    if let Some((id, _)) = covering(Some(CalibrationMethod::Vehicle)).or_else(|| covering(None)) {
        return Ok(id.clone());
    }
    // The request that would cover it: the site, the train type, the `vehicle` method and a band
    // over the speed; the profiles, loads and profile source of the site's newest calibration of
    // the train type, if any, so that it is made like the ones before.
    let mut body = serde_json::json!({
        "site_id": site_id,
        "vehicle": vehicle,
        "method": CalibrationMethod::Vehicle,
        "speeds_mps": covering_band(speed_mps),
    });
    if let Some((_, newest)) = parsed.first() {
        body["profiles"] = newest.profiles.into();
        body["profile_source"] = newest.profile_source.as_str().into();
        if let Some(loads) = &newest.axle_loads_n {
            body["axle_loads_n"] = loads.clone().into();
        }
    }
    Err(ApiError::conflict(format!(
        "site {site_id:?} has no succeeded calibration of {vehicle} that covers the passage's {speed_mps:.2} m/s: post calibration_request to /v1/calibrations, then estimate again"
    ))
    .with_field("calibration_id")
    .with_calibration_request(body))
}

/// Estimates the static loads of a passage with a succeeded calibration (paper Eq. 7, docs/model.md
/// §7.3) and stores the estimate. Without `calibration_id`, `site_id` and the train type pick the
/// site's calibration that covers the passage's speed, or the answer is a `409` carrying the
/// `calibration_request` that would cover it.
#[utoipa::path(post, path = "/v1/estimates", tag = "estimates", operation_id = "create_estimate",
    request_body = EstimateRequest,
    responses((status = 201, description = "The stored estimate: the `estimate` output plus `id`", body = StoredEstimate,
        headers(("Location" = String, description = "/v1/estimates/{id}")))))]
pub async fn create_estimate(
    State(s): State<AppState>,
    _: ApiQuery<NoQuery>,
    ApiJson(req): ApiJson<EstimateRequest>,
) -> ApiResult<Response> {
    // Checked before anything is looked up, as a train's options are.
    let mut opts = req.weighing().resolve()?;
    if let Some(site_id) = &req.site_id {
        opts.impact_limits = resolve_site(&s, site_id).await?.impact_limits();
    }
    let doc: Arc<PassageDocument> = match (req.passage, &req.simulation_id) {
        (Some(p), None) => Arc::new(p),
        (None, Some(sim)) => {
            if let Some(site_id) = &req.site_id {
                super::sites::check_simulation_site(&s, sim, site_id).await?;
            }
            simulation_passage(&s, sim).await?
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
    // The passage's train type: the request's `vehicle` (resolved, so that a catalogue id means
    // its train type's name, as calibrations record it), else the passage's own.
    let named = match &req.vehicle {
        Some(v) => Some(resolve_vehicle(&s, v).await?.name.clone()),
        None => None,
    };
    if let (Some(n), Some(own)) = (&named, &doc.vehicle)
        && n != own
    {
        return Err(ApiError::invalid(
            "vehicle",
            format!("names {n}, but the passage is one of {own}: give one train type"),
        ));
    }
    let passage_vehicle = named.or(doc.vehicle.clone());
    let calibration_id = match (req.calibration_id, &req.site_id) {
        (Some(id), site) => {
            if let Some(site_id) = site {
                super::calibrations::check_calibration_site(&s, &id, site_id).await?;
            }
            id
        }
        (None, Some(site_id)) => {
            let vehicle = req.vehicle.or(doc.vehicle.clone()).ok_or_else(|| {
                ApiError::invalid(
                    "vehicle",
                    "is required to pick the site's calibration (the passage's train type), or give calibration_id",
                )
            })?;
            let speed = passage_speed(&doc.passage).await?;
            pick_calibration(&s, site_id, &vehicle, speed).await?
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "calibration_id",
                "is required (or site_id and vehicle, to use the site's calibration that covers the passage's speed)",
            ));
        }
    };
    let cal = super::calibrations::succeeded_calibration(&s, &calibration_id).await?;
    let id = new_id("est");
    let now = now_ms();
    // Readings are weighed in microseconds, on the request's own thread (a hop to the blocking
    // pool would cost more than the estimate); raw signals are read first, on the blocking pool.
    let raw = matches!(doc.passage, PassageInput::Raw(_));
    let run = {
        let (id, calibration_id, simulation_id, site_id) = (
            id.clone(),
            calibration_id.clone(),
            req.simulation_id,
            req.site_id,
        );
        move || {
            estimate_with(
                cal.as_ref().into(),
                &doc.passage,
                passage_vehicle.as_deref(),
                opts,
            )
            .map(|estimate| StoredEstimate {
                id,
                calibration_id,
                simulation_id,
                site_id,
                created_at: rfc3339(now),
                estimate,
            })
        }
    };
    let stored = if raw { blocking(run).await?? } else { run()? };
    let body = serde_json::to_string(&stored).map_err(ApiError::internal)?;
    s.store
        .insert_estimate(&id, &calibration_id, &body, now)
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
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    stored_body(s.store.estimate_body(&id).await?, "estimate", &id)
}

/// Deletes a stored estimate (docs/deploy.md "Retention").
#[utoipa::path(delete, path = "/v1/estimates/{id}", tag = "estimates", operation_id = "delete_estimate",
    params(("id" = String, Path, description = "The estimate id", example = "est_5e6f7a8b9c0d1e2f3a4b")),
    responses((status = 204, description = "Deleted")))]
pub async fn delete_estimate(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    super::delete_document(&s, crate::store::Table::Estimates, "estimate", &id).await
}

/// Stored estimates in the order they were made, each exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/estimates", tag = "estimates", operation_id = "list_estimates",
    params(PageParams),
    responses((status = 200, description = "A page of estimates", body = EstimateList)))]
pub async fn list_estimates(State(s): State<AppState>, page: Page) -> ApiResult<Response> {
    let after = super::checked_after(&s, Table::Estimates, &page, 0).await?;
    let rows = s
        .store
        .list_estimates(after, i64::from(page.limit) + 1)
        .await?;
    Ok(super::body_page(&rows, page.limit))
}

/// A stored estimate's intervals as a picture (docs/plots.md): per axle a bar from `min_n` to
/// `max_n` with a tick at `estimate_n`; when it was made from a stored simulation, the simulated
/// static load as a ring; with a line category, its EN 15528 axle-load limit as a line.
#[utoipa::path(get, path = "/v1/estimates/{id}/intervals.svg", tag = "estimates", operation_id = "get_estimate_intervals",
    params(("id" = String, Path, description = "The estimate id", example = "est_5e6f7a8b9c0d1e2f3a4b"),
        super::pictures::PlotParams),
    responses((status = 200, description = "The intervals, axle by axle", content_type = "image/svg+xml", body = String)))]
pub async fn estimate_intervals(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<super::pictures::PictureKeys>,
    uri: axum::http::Uri,
) -> ApiResult<Response> {
    let q = super::pictures::plot_query(&uri)?;
    let stored = s.store.document(Field::EstimateBody, &id).await?;
    let (stored, truth) =
        super::simulations::pictured(&s, stored, "estimate", &id, |e: &StoredEstimate| {
            e.simulation_id.as_deref()
        })
        .await?;
    let svg = blocking(move || {
        railwim_plot::estimate_intervals(&stored.estimate, truth.as_ref(), q.size)
    })
    .await?;
    Ok(super::pictures::svg_response(svg))
}
