//! The catalogue: track classes (`/v1/track-classes`) and rolling stock (`/v1/vehicles`).

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::{PageParams, blocking, json_body};
use crate::AppState;
use crate::api::{TrackClass as TrackClassItem, TrackClassList, VehicleEntry, VehicleList};
use crate::clock::now_ms;
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiJson, ApiQuery, NoQuery, Page};
use crate::ids::new_id;
use crate::store::Table;
use railwim_model::unevenness::{TrackClass, class_std};
use railwim_model::vehicle::{PRESETS, Vehicle, VehicleDef};

/// The eight FRA track classes with the A of Eq. 4 and the unevenness σ over 1–30 m.
#[utoipa::path(get, path = "/v1/track-classes", tag = "catalogue", operation_id = "list_track_classes",
    responses((status = 200, description = "Classes 1 (worst) to 8 (smooth)", body = TrackClassList)))]
pub async fn track_classes(_: ApiQuery<NoQuery>) -> ApiResult<Response> {
    let mut items = Vec::new();
    for class in TrackClass::all() {
        items.push(TrackClassItem {
            track_class: class.get(),
            a_m3_per_rad: class.a(),
            std_m: class_std(class.get())?,
        });
    }
    json_body(StatusCode::OK, &TrackClassList { items }, None)
}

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
    let after = match page.after {
        None => i64::MIN,
        Some(_) => {
            let last = s.store.last_position(Table::Vehicles).await?;
            page.within(preset_position(0), Some(last.unwrap_or(0).max(0)), i64::MIN)?
        }
    };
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
    let wanted = (page.limit as usize + 1).saturating_sub(items.len());
    if wanted > 0 {
        for v in s.store.vehicles(after.max(0), wanted as i64).await? {
            items.push((v.seq, VehicleEntry::new(v.id, false, v.definition)));
        }
    }
    let mut texts = Vec::with_capacity(items.len());
    for (position, entry) in &items {
        texts.push((
            *position,
            serde_json::to_string(entry).map_err(ApiError::internal)?,
        ));
    }
    Ok(super::page_of(
        texts.iter().map(|(p, t)| (*p, t.as_str())),
        page.limit,
    ))
}

/// Adds a user vehicle (docs/model.md §2 form: bodies, suspensions, axles) to the catalogue.
#[utoipa::path(post, path = "/v1/vehicles", tag = "catalogue", operation_id = "create_vehicle",
    request_body(content = VehicleDef, description = "The vehicle; validated before it is stored",
        example = json!({"name": "my-wheelset", "axles": [{"x_m": 0.0, "unsprung_mass_kg": 1500.0, "static_load_n": 150000.0}]})),
    responses((status = 201, description = "Stored; use `id` as `vehicle` in requests", body = VehicleEntry,
        headers(("Location" = String, description = "/v1/vehicles/{id}")))))]
pub async fn create_vehicle(
    State(s): State<AppState>,
    _: ApiQuery<NoQuery>,
    ApiJson(def): ApiJson<VehicleDef>,
) -> ApiResult<Response> {
    let def: VehicleDef = blocking(move || def.check()).await??.into();
    let id = new_id("veh");
    let definition = serde_json::to_string(&def).map_err(ApiError::internal)?;
    s.store
        .insert_vehicle(&id, &def.name, &definition, now_ms())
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
pub async fn get_vehicle(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    match lookup_vehicle(&s, &id).await? {
        Some((preset, definition)) => json_body(
            StatusCode::OK,
            &VehicleEntry::new(id, preset, definition),
            None,
        ),
        None => Err(ApiError::not_found("vehicle", &id)),
    }
}

/// A preset by name (`true`) or a stored vehicle by id (`false`).
async fn lookup_vehicle(s: &AppState, id: &str) -> ApiResult<Option<(bool, VehicleDef)>> {
    if let Some(def) = VehicleDef::preset(id) {
        return Ok(Some((true, def)));
    }
    Ok(s.store.vehicle(id).await?.map(|def| (false, def)))
}

/// The vehicle a request names, checked once here (a stored definition was checked when it was
/// posted; it is checked again as it leaves the store, which also guards against older rows).
/// Unknown is a 422 on the `vehicle` field: the body is wrong, not the URL.
pub(crate) async fn resolve_vehicle(s: &AppState, id: &str) -> ApiResult<Vehicle> {
    let def = vehicle_definition(s, id).await?;
    Ok(def.check().map_err(|e| e.within("vehicle"))?)
}

/// The definition of the vehicle a request names, a preset or a catalogue id, as it was stored;
/// unknown is a 422 on the `vehicle` field.
pub(crate) async fn vehicle_definition(s: &AppState, id: &str) -> ApiResult<VehicleDef> {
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
