//! The handlers of INTERFACE.md's routes. Each validates its input fully before storing anything,
//! runs CPU work on the blocking pool, and answers errors through [`ApiError`].

use std::sync::Arc;

use axum::extract::{Path, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::AppState;
use super::api::*;
use super::db::{new_id, now_ms, rfc3339, sha256_hex};
use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, Page, encode_cursor};
use super::jobs::{JobRow, SELECT_JOB, Submitted, job_from_row, spec_of};
use crate::model::unevenness::{CLASS_A, ProfileInput, class_a, class_std};
use crate::model::vehicle::{LoadedVehicle, PRESETS, VehicleDef};
use crate::wim::calibration::{Calibration, CalibrationModel, DEFAULT_PROFILES, MAX_PROFILES};
use crate::wim::estimate::{EstimateOptions, PassageInput, ReadingsPassage, estimate};
use crate::wim::simulation::{DEFAULT_SAMPLE_RATE_HZ, SimulationSpec, simulate};

/// JSON text that is already serialized (a stored body), sent as is.
fn json_text(status: StatusCode, body: String, location: Option<&str>) -> Response {
    let mut res = (status, body).into_response();
    let h = res.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    if let Some(loc) = location.and_then(|l| HeaderValue::from_str(l).ok()) {
        h.insert(header::LOCATION, loc);
    }
    res
}

fn json_body<T: serde::Serialize>(
    status: StatusCode,
    value: &T,
    location: Option<&str>,
) -> ApiResult<Response> {
    let body = serde_json::to_string(value).map_err(ApiError::internal)?;
    Ok(json_text(status, body, location))
}

/// Runs CPU-bound library code on the blocking pool; a panic there is a 500, not a crash.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> ApiResult<T> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| ApiError::internal(format!("blocking task: {e}")))
}

/// The tables whose rows are response bodies stored verbatim.
#[derive(Clone, Copy)]
enum Stored {
    Simulation,
    Estimate,
}

/// A stored body by id, sent as it was first returned.
async fn stored_body(s: &AppState, kind: Stored, id: &str) -> ApiResult<Response> {
    let (sql, what) = match kind {
        Stored::Simulation => ("SELECT body FROM simulations WHERE id = ?", "simulation"),
        Stored::Estimate => ("SELECT body FROM estimates WHERE id = ?", "estimate"),
    };
    let row: Option<(String,)> = sqlx::query_as(sqlx::AssertSqlSafe(sql))
        .bind(id)
        .fetch_optional(&s.pool)
        .await?;
    match row {
        Some((body,)) => Ok(json_text(StatusCode::OK, body, None)),
        None => Err(ApiError::not_found(what, id)),
    }
}

// ---------------------------------------------------------------------------------------------
// Service
// ---------------------------------------------------------------------------------------------

/// Liveness and the depth of the calibration queue.
#[utoipa::path(get, path = "/health", tag = "service", operation_id = "health",
    responses((status = 200, description = "The service and its store answer", body = Health)))]
pub async fn health(State(s): State<AppState>) -> ApiResult<Response> {
    let (queued, running) = s.queue.depth().await.map_err(ApiError::unavailable)?;
    json_body(
        StatusCode::OK,
        &Health {
            status: "ok".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            workers: s.workers,
            queue: QueueDepth { queued, running },
        },
        None,
    )
}

/// The eight FRA track classes with the A of Eq. 4 and the unevenness σ over 1–30 m.
#[utoipa::path(get, path = "/v1/track-classes", tag = "catalogue", operation_id = "list_track_classes",
    responses((status = 200, description = "Classes 1 (worst) to 8 (smooth)", body = TrackClassList)))]
pub async fn track_classes() -> ApiResult<Response> {
    let mut items = Vec::with_capacity(CLASS_A.len());
    for class in 1..=CLASS_A.len() as u8 {
        items.push(TrackClass {
            track_class: class,
            a_m3_per_rad: class_a(class)?,
            std_m: class_std(class)?,
        });
    }
    json_body(StatusCode::OK, &TrackClassList { items }, None)
}

// ---------------------------------------------------------------------------------------------
// Vehicles
// ---------------------------------------------------------------------------------------------

/// Paging position of the i-th preset: presets come first, before every stored vehicle
/// (whose positions are their row numbers, from 1).
fn preset_position(i: usize) -> i64 {
    i as i64 - PRESETS.len() as i64 + 1
}

/// The rolling-stock catalogue: the presets, then user vehicles in the order they were posted.
#[utoipa::path(get, path = "/v1/vehicles", tag = "catalogue", operation_id = "list_vehicles",
    params(PageParams),
    responses((status = 200, description = "A page of the catalogue", body = VehicleList)))]
pub async fn list_vehicles(State(s): State<AppState>, page: Page) -> ApiResult<Response> {
    let limit = page.limit as usize;
    let after = page.after.unwrap_or(i64::MIN);
    let mut items: Vec<(i64, VehicleEntry)> = Vec::new();
    for (i, name) in PRESETS.iter().enumerate() {
        let pos = preset_position(i);
        if pos > after
            && let Some(def) = VehicleDef::preset(name)
        {
            items.push((pos, VehicleEntry::new((*name).to_string(), true, def)));
        }
    }
    // One more than the page, to know whether there is a next page.
    let wanted = (limit + 1).saturating_sub(items.len());
    if wanted > 0 {
        let rows: Vec<(i64, String, String)> = sqlx::query_as(
            "SELECT seq, id, definition FROM vehicles WHERE seq > ? ORDER BY seq LIMIT ?",
        )
        .bind(after.max(0))
        .bind(wanted as i64)
        .fetch_all(&s.pool)
        .await?;
        for (seq, id, definition) in rows {
            let definition = serde_json::from_str(&definition).map_err(ApiError::internal)?;
            items.push((seq, VehicleEntry::new(id, false, definition)));
        }
    }
    let next_cursor = (items.len() > limit).then(|| encode_cursor(items[limit - 1].0));
    items.truncate(limit);
    json_body(
        StatusCode::OK,
        &VehicleList {
            items: items.into_iter().map(|(_, v)| v).collect(),
            next_cursor,
        },
        None,
    )
}

/// Adds a user vehicle (MODEL.md §2 form: bodies, suspensions, axles) to the catalogue.
#[utoipa::path(post, path = "/v1/vehicles", tag = "catalogue", operation_id = "create_vehicle",
    request_body(content = VehicleDef, description = "The vehicle; validated before it is stored",
        example = json!({"name": "my-wheelset", "axles": [{"x_m": 0.0, "unsprung_mass_kg": 1500.0, "static_load_n": 150000.0}]})),
    responses((status = 201, description = "Stored; use `id` as `vehicle` in requests", body = VehicleEntry,
        headers(("Location" = String, description = "/v1/vehicles/{id}")))))]
pub async fn create_vehicle(
    State(s): State<AppState>,
    ApiJson(def): ApiJson<VehicleDef>,
) -> ApiResult<Response> {
    let def = blocking(move || def.validate().map(|_| def)).await??;
    let id = new_id("veh");
    let definition = serde_json::to_string(&def).map_err(ApiError::internal)?;
    sqlx::query("INSERT INTO vehicles (id, name, definition, created_ms) VALUES (?, ?, ?, ?)")
        .bind(&id)
        .bind(&def.name)
        .bind(&definition)
        .bind(now_ms())
        .execute(&s.pool)
        .await?;
    let location = format!("/v1/vehicles/{id}");
    json_body(
        StatusCode::CREATED,
        &VehicleEntry::new(id, false, def),
        Some(&location),
    )
}

/// One catalogue entry: a preset by name or a user vehicle by id.
#[utoipa::path(get, path = "/v1/vehicles/{id}", tag = "catalogue", operation_id = "get_vehicle",
    params(("id" = String, Path, description = "A preset name or a `veh_…` id", example = "alfa-pendular")),
    responses((status = 200, description = "The vehicle", body = VehicleEntry)))]
pub async fn get_vehicle(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    match lookup_vehicle(&s, &id).await? {
        Some((preset, definition)) => json_body(
            StatusCode::OK,
            &VehicleEntry::new(id, preset, definition),
            None,
        ),
        None => Err(ApiError::not_found("vehicle", &id)),
    }
}

async fn lookup_vehicle(s: &AppState, id: &str) -> ApiResult<Option<(bool, VehicleDef)>> {
    if let Some(def) = VehicleDef::preset(id) {
        return Ok(Some((true, def)));
    }
    let row: Option<(String,)> = sqlx::query_as("SELECT definition FROM vehicles WHERE id = ?")
        .bind(id)
        .fetch_optional(&s.pool)
        .await?;
    match row {
        Some((d,)) => Ok(Some((
            false,
            serde_json::from_str(&d).map_err(ApiError::internal)?,
        ))),
        None => Ok(None),
    }
}

/// The vehicle a request names. Unknown is a 422 on the `vehicle` field: the body is wrong, not
/// the URL.
async fn resolve_vehicle(s: &AppState, id: &str) -> ApiResult<VehicleDef> {
    lookup_vehicle(s, id).await?.map(|(_, d)| d).ok_or_else(|| {
        ApiError::invalid(
            "vehicle",
            format!(
                "{id:?} is neither a preset ({}) nor a catalogue id",
                PRESETS.join(", ")
            ),
        )
    })
}

// ---------------------------------------------------------------------------------------------
// Calibrations
// ---------------------------------------------------------------------------------------------

/// Every check of a calibration, made before it is queued so that bad input is a 422 now rather
/// than a failed job later: ranges and loads first (cheap, precise messages), then the model's own
/// set-up (track, site, speed against the critical speed, and the receptances, which also refuse
/// speeds so low that the vehicle is singular). The set-up is a few milliseconds in release,
/// paid once per new request; a repeated request is answered before this.
fn validate_calibration(req: &NormalizedCalibration, vehicle: VehicleDef) -> Result<(), ApiError> {
    class_a(req.track_class)?;
    check_seed("seed", req.seed)?;
    if !(1..=MAX_PROFILES).contains(&req.profiles) {
        return Err(ApiError::invalid(
            "profiles",
            format!("must be 1 to {MAX_PROFILES} (got {})", req.profiles),
        ));
    }
    LoadedVehicle::with_loads(vehicle.clone(), req.axle_loads_n.as_deref(), None).map_err(|e| {
        if e.field.starts_with("axle_loads_n") || e.field.starts_with("wheel_loads_n") {
            e
        } else {
            e.within("vehicle")
        }
    })?;
    CalibrationModel::new(&spec_of(req, vehicle))?;
    Ok(())
}

/// The largest seed the API takes: 2^53 − 1, the largest integer a JavaScript client (a
/// dashboard) reads back exactly from JSON.
pub const MAX_SEED: u64 = (1 << 53) - 1;

fn check_seed(field: &str, seed: u64) -> Result<(), ApiError> {
    if seed > MAX_SEED {
        return Err(ApiError::invalid(
            field,
            format!("must be at most 2^53 − 1 = {MAX_SEED} (got {seed})"),
        ));
    }
    Ok(())
}

/// Queues a calibration (MODEL.md §7.2). The same request again (same parameters once defaults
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
    ApiJson(req): ApiJson<CalibrationRequest>,
) -> ApiResult<Response> {
    let norm = NormalizedCalibration {
        vehicle: req.vehicle,
        track_class: req.track_class,
        speed_mps: req.speed_mps,
        profiles: req.profiles.unwrap_or(DEFAULT_PROFILES),
        seed: req.seed.unwrap_or(0),
        method: req.method.unwrap_or_default(),
        axle_loads_n: req.axle_loads_n,
        site: req.site.unwrap_or_default(),
        track: req.track.unwrap_or_default(),
    };
    let vehicle = resolve_vehicle(&s, &norm.vehicle).await?;
    // The idempotency key: the normalized request and the vehicle it resolved to, so that the
    // same words meaning a different vehicle (a preset changed by an upgrade) make a new job.
    let key_material = format!(
        "{}\n{}",
        serde_json::to_string(&norm).map_err(ApiError::internal)?,
        serde_json::to_string(&vehicle).map_err(ApiError::internal)?
    );
    let hash = sha256_hex(key_material.as_bytes());
    let answer = |status: StatusCode, id: String, job_status: JobStatus| {
        let location = format!("/v1/calibrations/{id}");
        json_body(
            status,
            &JobAccepted {
                id,
                status: job_status,
            },
            Some(&location),
        )
    };
    if let Some((id, status)) = s.queue.live_job(&hash).await? {
        return answer(StatusCode::OK, id, status);
    }
    // A soft cap (concurrent submissions may pass it by a few): the queue's length bounds how
    // far behind the workers can fall and how much a client can make the service owe.
    if s.queue.queued().await? >= s.max_queued as i64 {
        return Err(ApiError::queue_full(s.max_queued));
    }
    let (n2, v2) = (norm.clone(), vehicle.clone());
    let pool = s.interactive.clone();
    blocking(move || pool.install(|| validate_calibration(&n2, v2))).await??;
    match s.queue.submit(&hash, &norm, &vehicle).await? {
        Submitted::Created(id) => answer(StatusCode::ACCEPTED, id, JobStatus::Queued),
        Submitted::Existing(id, status) => answer(StatusCode::OK, id, status),
    }
}

async fn fetch_job(s: &AppState, id: &str, with_result: bool) -> ApiResult<CalibrationJob> {
    let row: Option<JobRow> =
        sqlx::query_as(sqlx::AssertSqlSafe(format!("{SELECT_JOB} WHERE id = ?")))
            .bind(id)
            .fetch_optional(&s.pool)
            .await?;
    let row = row.ok_or_else(|| ApiError::not_found("calibration", id))?;
    job_from_row(row, with_result).map_err(ApiError::internal)
}

/// A calibration job: status, progress, the normalized request, and the result once it succeeded.
#[utoipa::path(get, path = "/v1/calibrations/{id}", tag = "calibrations", operation_id = "get_calibration",
    params(("id" = String, Path, description = "The job id", example = "cal_3f2a9c0d1b7e4a5f6c80")),
    responses((status = 200, description = "The job", body = CalibrationJob)))]
pub async fn get_calibration(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    let job = fetch_job(&s, &id, true).await?;
    json_body(StatusCode::OK, &job, None)
}

/// Calibration jobs in submission order, without their results (fetch one job for its result).
#[utoipa::path(get, path = "/v1/calibrations", tag = "calibrations", operation_id = "list_calibrations",
    params(PageParams),
    responses((status = 200, description = "A page of jobs", body = CalibrationList)))]
pub async fn list_calibrations(State(s): State<AppState>, page: Page) -> ApiResult<Response> {
    let rows: Vec<JobRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "{SELECT_JOB} WHERE seq > ? ORDER BY seq LIMIT ?"
    )))
    .bind(page.after.unwrap_or(0))
    .bind(i64::from(page.limit) + 1)
    .fetch_all(&s.pool)
    .await?;
    let more = rows.len() > page.limit as usize;
    let mut items = Vec::with_capacity(rows.len());
    for row in rows.into_iter().take(page.limit as usize) {
        items.push(job_from_row(row, false).map_err(ApiError::internal)?);
    }
    let next_cursor = match (more, items.last()) {
        (true, Some(last)) => {
            let (seq,): (i64,) = sqlx::query_as("SELECT seq FROM jobs WHERE id = ?")
                .bind(&last.id)
                .fetch_one(&s.pool)
                .await?;
            Some(encode_cursor(seq))
        }
        _ => None,
    };
    json_body(
        StatusCode::OK,
        &CalibrationList { items, next_cursor },
        None,
    )
}

/// Cancels a queued or running job: it becomes `cancelled` at once, and a running calibration
/// stops at its next profile. Cancelling a cancelled job again is a no-op (`200`).
#[utoipa::path(delete, path = "/v1/calibrations/{id}", tag = "calibrations", operation_id = "cancel_calibration",
    params(("id" = String, Path, description = "The job id", example = "cal_3f2a9c0d1b7e4a5f6c80")),
    responses((status = 200, description = "The job, now `cancelled`", body = CalibrationJob)))]
pub async fn cancel_calibration(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    match s.queue.cancel(&id).await? {
        None => Err(ApiError::not_found("calibration", &id)),
        Some(JobStatus::Cancelled) => {
            json_body(StatusCode::OK, &fetch_job(&s, &id, false).await?, None)
        }
        Some(other) => Err(ApiError::conflict(format!(
            "calibration {id} has already {}; only a queued or running job can be cancelled",
            other.as_str()
        ))),
    }
}

// ---------------------------------------------------------------------------------------------
// Simulations
// ---------------------------------------------------------------------------------------------

/// Simulates a passage (MODEL.md §5–6) and stores it. Synchronous: the answer is the passage.
#[utoipa::path(post, path = "/v1/simulations", tag = "simulations", operation_id = "create_simulation",
    request_body = SimulationRequest,
    responses((status = 201, description = "The stored passage: the `simulate` output plus `id`", body = StoredSimulation,
        headers(("Location" = String, description = "/v1/simulations/{id}")))))]
pub async fn create_simulation(
    State(s): State<AppState>,
    ApiJson(req): ApiJson<SimulationRequest>,
) -> ApiResult<Response> {
    check_seed("noise_seed", req.noise_seed.unwrap_or(0))?;
    if let ProfileInput::Synthetic { seed, .. } = &req.profile {
        check_seed("profile.seed", *seed)?;
    }
    let vehicle = resolve_vehicle(&s, &req.vehicle).await?;
    let spec = SimulationSpec {
        vehicle,
        axle_loads_n: req.axle_loads_n,
        wheel_loads_n: req.wheel_loads_n,
        speed_mps: req.speed_mps,
        profile: req.profile,
        site: req.site.unwrap_or_default(),
        track: req.track.unwrap_or_default(),
        sample_rate_hz: req.sample_rate_hz.unwrap_or(DEFAULT_SAMPLE_RATE_HZ),
        noise_n: req.noise_n.unwrap_or(0.0),
        noise_seed: req.noise_seed.unwrap_or(0),
    };
    // Simulations run in the request: bound how many at once, so that a burst of them cannot
    // starve the calibration workers of the cores.
    let _permit = s
        .simulation_permits
        .clone()
        .acquire_owned()
        .await
        .map_err(ApiError::internal)?;
    let pool = s.interactive.clone();
    let passage = blocking(move || pool.install(|| simulate(&spec))).await??;
    let id = new_id("sim");
    let readings = ReadingsPassage {
        speed_mps: passage.speed_mps,
        pair_readings_n: passage.pair_readings_n.clone(),
        unsprung_mass_kg: Some(passage.unsprung_mass_kg.clone()),
    };
    let stored = StoredSimulation { id, passage };
    let (body, readings) = blocking(move || {
        (
            serde_json::to_string(&stored).map(|b| (stored.id, b)),
            serde_json::to_string(&readings),
        )
    })
    .await?;
    let (id, body) = body.map_err(ApiError::internal)?;
    let readings = readings.map_err(ApiError::internal)?;
    sqlx::query("INSERT INTO simulations (id, body, readings, created_ms) VALUES (?, ?, ?, ?)")
        .bind(&id)
        .bind(&body)
        .bind(&readings)
        .bind(now_ms())
        .execute(&s.pool)
        .await?;
    Ok(json_text(
        StatusCode::CREATED,
        body,
        Some(&format!("/v1/simulations/{id}")),
    ))
}

/// A stored simulation, exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/simulations/{id}", tag = "simulations", operation_id = "get_simulation",
    params(("id" = String, Path, description = "The simulation id", example = "sim_0c1d2e3f4a5b6c7d8e9f")),
    responses((status = 200, description = "The stored passage", body = StoredSimulation)))]
pub async fn get_simulation(
    State(s): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    stored_body(&s, Stored::Simulation, &id).await
}

// ---------------------------------------------------------------------------------------------
// Estimates
// ---------------------------------------------------------------------------------------------

/// A succeeded calibration, parsed once and kept: results never change once stored.
async fn succeeded_calibration(s: &AppState, id: &str) -> ApiResult<Arc<Calibration>> {
    if let Some(c) = s.calibrations.lock().ok().and_then(|m| m.get(id).cloned()) {
        return Ok(c);
    }
    let row: Option<(String, Option<String>)> =
        sqlx::query_as("SELECT status, result FROM jobs WHERE id = ?")
            .bind(id)
            .fetch_optional(&s.pool)
            .await?;
    let (status, result) = row.ok_or_else(|| ApiError::not_found("calibration", id))?;
    let result = match (status.as_str(), result) {
        ("succeeded", Some(r)) => r,
        (status, _) => {
            return Err(ApiError::conflict(format!(
                "calibration {id} is {status}: an estimate needs a succeeded calibration"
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

/// Estimates the static loads of a passage with a succeeded calibration (paper Eq. 7, MODEL.md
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
            let row: Option<(String,)> =
                sqlx::query_as("SELECT readings FROM simulations WHERE id = ?")
                    .bind(sim)
                    .fetch_optional(&s.pool)
                    .await?;
            let (readings,) = row.ok_or_else(|| ApiError::not_found("simulation", sim))?;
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
        let (id, calibration_id, simulation_id) =
            (id.clone(), req.calibration_id.clone(), req.simulation_id);
        blocking(move || {
            estimate(&cal, &passage, opts).map(|estimate| StoredEstimate {
                id,
                calibration_id,
                simulation_id,
                created_at: rfc3339(now),
                estimate,
            })
        })
        .await??
    };
    let body = serde_json::to_string(&stored).map_err(ApiError::internal)?;
    sqlx::query("INSERT INTO estimates (id, calibration_id, body, created_ms) VALUES (?, ?, ?, ?)")
        .bind(&id)
        .bind(&req.calibration_id)
        .bind(&body)
        .bind(now)
        .execute(&s.pool)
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
    stored_body(&s, Stored::Estimate, &id).await
}

/// Stored estimates in the order they were made, each exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/estimates", tag = "estimates", operation_id = "list_estimates",
    params(PageParams),
    responses((status = 200, description = "A page of estimates", body = EstimateList)))]
pub async fn list_estimates(State(s): State<AppState>, page: Page) -> ApiResult<Response> {
    let rows: Vec<(i64, String)> =
        sqlx::query_as("SELECT seq, body FROM estimates WHERE seq > ? ORDER BY seq LIMIT ?")
            .bind(page.after.unwrap_or(0))
            .bind(i64::from(page.limit) + 1)
            .fetch_all(&s.pool)
            .await?;
    let limit = page.limit as usize;
    let next_cursor = (rows.len() > limit).then(|| encode_cursor(rows[limit - 1].0));
    // The stored bodies are spliced in verbatim: a list item is byte for byte what POST returned.
    let mut body = String::from("{\"items\":[");
    for (i, (_, b)) in rows.iter().take(limit).enumerate() {
        if i > 0 {
            body.push(',');
        }
        body.push_str(b);
    }
    body.push(']');
    if let Some(c) = next_cursor {
        body.push_str(&format!(",\"next_cursor\":\"{c}\""));
    }
    body.push('}');
    Ok(json_text(StatusCode::OK, body, None))
}

/// `?limit=&cursor=` as documented (the extractor is [`Page`]).
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)]
pub struct PageParams {
    /// Items per page, 1 to 500 (default 50).
    #[param(minimum = 1, maximum = 500, example = 50)]
    limit: Option<u32>,
    /// `next_cursor` of the previous page; omitted (or empty) for the first page.
    #[param(example = "c12", pattern = "^(c-?[0-9]+)?$")]
    cursor: Option<String>,
}
