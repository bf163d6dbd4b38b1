//! `/v1/trains`: whole trains weighed vehicle by vehicle up to the train's total (docs/model.md
//! §8, docs/service.md "Trains"). A train comes as JSON (raw signals, a train passage, or a stored
//! simulation) or as a logger's CSV file; the calibrations are the ones named, or the site's.

use std::sync::Arc;

use axum::extract::{FromRequest, Path, Request, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::estimates::succeeded_calibration;
use super::sites::{check_record_layout, check_simulation_site, resolve_site};
use super::{blocking, json_text, stored_body};
use crate::model::site::Site;
use crate::model::vehicle::{PRESETS, Vehicle, VehicleDef};
use crate::service::AppState;
use crate::service::api::{LoggerCsv, StoredTrain, TrainList, TrainQuery, TrainRequest};
use crate::service::clock::{now_ms, rfc3339};
use crate::service::error::{ApiError, ApiResult};
use crate::service::extract::{
    ApiJson, ApiQuery, NoQuery, SitePage, content_type, is_json, parse_query, read_limited,
    route_of,
};
use crate::service::ids::new_id;
use crate::service::store::Table;
use crate::wim::band::CalibrationDocument;
use crate::wim::identify::Candidate;
use crate::wim::logger::parse_logger_csv;
use crate::wim::simulation::Signals;
use crate::wim::train::{TrainInput, TrainOptions, estimate_train_input};

/// How many of a site's calibrations a train weighed there chooses from, newest first.
const SITE_CALIBRATIONS_LOOKED_AT: i64 = 256;
/// How many user vehicles of the catalogue identification compares a train's axles with.
const CATALOGUE_LOOKED_AT: i64 = 1000;

/// What a train request resolves to before the weighing runs.
struct Resolved {
    input: TrainInput,
    site_id: Option<String>,
    simulation_id: Option<String>,
    calibration_ids: Option<Vec<String>>,
    opts: TrainOptions,
}

/// Whether a `Content-Type` is `text/csv` (parameters, a charset, allowed).
fn is_csv(content_type: &str) -> bool {
    content_type
        .split(';')
        .next()
        .is_some_and(|e| e.trim().eq_ignore_ascii_case("text/csv"))
}

/// Weighs a train: every axle, running gear, vehicle and the train, with intervals that use the
/// covariance across vehicles (docs/model.md §8), and stores the result.
#[utoipa::path(post, path = "/v1/trains", tag = "trains", operation_id = "create_train",
    params(TrainQuery),
    request_body(description = "JSON (`signals`, `passage` or `simulation_id`), or a logger CSV file (`t_s` then one column per gauge pair of the site named by `?site_id=`, in newtons)",
        content((TrainRequest = "application/json"), (LoggerCsv = "text/csv"))),
    responses((status = 201, description = "The stored train estimate", body = StoredTrain,
        headers(("Location" = String, description = "/v1/trains/{id}")))))]
pub async fn create_train(State(s): State<AppState>, req: Request) -> ApiResult<Response> {
    let route = route_of(req.method(), req.uri(), req.extensions());
    let query: TrainQuery = parse_query(&route, req.uri().query().unwrap_or(""))?;
    let resolved = match content_type(req.headers()) {
        Some(ct) if is_csv(ct) => from_csv(&s, query, req).await?,
        Some(ct) if is_json(ct) => {
            if let Some(name) = query.first_given() {
                return Err(ApiError::bad_parameter(
                    name,
                    "is a parameter of a text/csv body; with a JSON body give it in the body",
                ));
            }
            let ApiJson(body) = ApiJson::<TrainRequest>::from_request(req, &s).await?;
            from_json(&s, body).await?
        }
        other => {
            return Err(ApiError::media_type_not_taken(
                &route,
                &["application/json", "text/csv"],
                other,
            ));
        }
    };
    let Resolved {
        input,
        site_id,
        simulation_id,
        calibration_ids,
        opts,
    } = resolved;
    let (cal_ids, cals) = calibrations(&s, calibration_ids, site_id.as_deref()).await?;
    // A vehicle left unweighed carries the calibration that would weigh it; at a named site
    // that is a calibration for the site (its track, layout and class).
    let site_class = match &site_id {
        Some(id) => Some(resolve_site(&s, id).await?.track_class.is_some()),
        None => None,
    };
    let (candidates, vehicles) = catalogue(&s).await?;
    let id = new_id("trn");
    let now = now_ms();
    let stored = {
        let (id, site_id) = (id.clone(), site_id.clone());
        let pool = s.interactive.clone();
        blocking(move || {
            let lookup = |name: &str| vehicles.iter().find(|v| v.name == name).cloned();
            let docs: Vec<CalibrationDocument> = cals.iter().map(|c| (**c).clone()).collect();
            pool.install(|| estimate_train_input(&input, &docs, &candidates, &lookup, &opts))
                .map(|mut estimate| {
                    if let (Some(site), Some(has_class)) = (&site_id, site_class) {
                        for_site(&mut estimate, site, has_class);
                    }
                    StoredTrain::new(id, site_id, simulation_id, cal_ids, rfc3339(now), estimate)
                })
        })
        .await??
    };
    let body = serde_json::to_string(&stored).map_err(ApiError::internal)?;
    s.store
        .insert_train(&id, site_id.as_deref(), &body, now)
        .await?;
    Ok(json_text(
        StatusCode::CREATED,
        body,
        Some(&format!("/v1/trains/{id}")),
    ))
}

/// Each unweighed vehicle's calibration request made for the site `site_id`: the site in place
/// of the layout (and of the track class, when the site has one), as `POST /v1/calibrations`
/// takes a site's calibration.
fn for_site(estimate: &mut crate::wim::train::TrainEstimate, site_id: &str, has_class: bool) {
    for v in estimate.vehicles.iter_mut() {
        let Some(req) = v
            .unweighed
            .as_mut()
            .and_then(|u| u.calibration_request.as_mut())
            .and_then(|r| r.as_object_mut())
        else {
            continue;
        };
        req.remove("site");
        req.remove("track");
        if has_class {
            req.remove("track_class");
        }
        req.insert("site_id".into(), site_id.into());
    }
}

async fn from_csv(s: &AppState, query: TrainQuery, req: Request) -> ApiResult<Resolved> {
    let site_id = query.site_id.clone().ok_or_else(|| {
        ApiError::bad_parameter(
            "site_id",
            "is required with a text/csv body: the site's layout gives the pairs' positions",
        )
    })?;
    let site = resolve_site(s, &site_id).await?;
    let layout = Site::from_input(&site.layout()).map_err(|e| ApiError::from(e.within("site")))?;
    let bytes = read_limited(req.into_body(), s.max_body_bytes).await?;
    let signals: Signals = blocking(move || {
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| ApiError::invalid("csv", format!("is not UTF-8 text: {e}")))?;
        Ok::<_, ApiError>(parse_logger_csv(text, &layout)?)
    })
    .await??;
    Ok(Resolved {
        input: TrainInput::Signals(signals),
        site_id: Some(site_id),
        simulation_id: None,
        calibration_ids: query.calibration_ids(),
        opts: query.options()?,
    })
}

async fn from_json(s: &AppState, req: TrainRequest) -> ApiResult<Resolved> {
    let opts = req.options()?;
    let site = match &req.site_id {
        Some(site_id) => Some(resolve_site(s, site_id).await?),
        None => None,
    };
    let input = match (req.signals, req.passage, req.simulation_id.as_deref()) {
        (Some(signals), None, None) => TrainInput::Signals(signals),
        (None, Some(passage), None) => passage,
        (None, None, Some(sim)) => {
            if let Some(site_id) = &req.site_id {
                check_simulation_site(s, sim, site_id).await?;
            }
            let readings = s
                .store
                .simulation_readings(sim)
                .await?
                .ok_or_else(|| ApiError::not_found("simulation", sim))?;
            // A one-vehicle simulation's readings name no vehicles: weighed as a train of one.
            blocking(move || TrainInput::from_stored_readings(&readings))
                .await?
                .map_err(ApiError::internal)?
        }
        (None, None, None) => {
            return Err(ApiError::invalid(
                "signals",
                "is required: give signals (a raw record), passage (a train passage) or simulation_id (a stored simulation)",
            ));
        }
        _ => {
            return Err(ApiError::invalid(
                "signals",
                "give one of signals, passage and simulation_id",
            ));
        }
    };
    if let (Some(site), TrainInput::Signals(signals)) = (&site, &input) {
        let layout =
            Site::from_input(&site.layout()).map_err(|e| ApiError::from(e.within("site")))?;
        let pairs = signals.pairs.iter().map(|p| (p.x_m, p.gap_m, p.rail));
        check_record_layout(pairs, &layout)
            .map_err(|(field, detail)| ApiError::invalid(&format!("signals.{field}"), detail))?;
    }
    Ok(Resolved {
        input,
        site_id: req.site_id,
        simulation_id: req.simulation_id,
        calibration_ids: req.calibration_ids,
        opts,
    })
}

/// The calibrations a train chooses from: the ones named (each a succeeded calibration, made for
/// the site when one is named), else the site's succeeded calibrations, newest first.
async fn calibrations(
    s: &AppState,
    ids: Option<Vec<String>>,
    site_id: Option<&str>,
) -> ApiResult<(Vec<String>, Vec<Arc<CalibrationDocument>>)> {
    let ids = match (ids, site_id) {
        (Some(ids), _) => {
            if ids.is_empty() || ids.len() > SITE_CALIBRATIONS_LOOKED_AT as usize {
                return Err(ApiError::invalid(
                    "calibration_ids",
                    format!("must list 1 to {SITE_CALIBRATIONS_LOOKED_AT} calibrations"),
                ));
            }
            if let Some(site) = site_id {
                for (i, id) in ids.iter().enumerate() {
                    super::estimates::check_calibration_site(s, id, site)
                        .await
                        .map_err(|e| e.with_field(format!("calibration_ids[{i}]")))?;
                }
            }
            ids
        }
        (None, Some(site)) => {
            let rows = s
                .store
                .all_site_calibrations(site, SITE_CALIBRATIONS_LOOKED_AT)
                .await?;
            if rows.is_empty() {
                return Err(ApiError::invalid(
                    "calibration_ids",
                    format!(
                        "site {site:?} has no succeeded calibration: calibrate for the site (site_id) first, or name calibration_ids"
                    ),
                ));
            }
            rows.into_iter().map(|r| r.id).collect()
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "calibration_ids",
                "is required (or site_id, to choose from the site's calibrations)",
            ));
        }
    };
    let mut docs = Vec::with_capacity(ids.len());
    for (i, id) in ids.iter().enumerate() {
        docs.push(
            succeeded_calibration(s, id)
                .await
                .map_err(|e| e.with_field(format!("calibration_ids[{i}]")))?,
        );
    }
    Ok((ids, docs))
}

/// The vehicles a train's axles are identified against: the presets and the user vehicles of
/// the catalogue.
async fn catalogue(s: &AppState) -> ApiResult<(Vec<Candidate>, Vec<Vehicle>)> {
    let mut defs: Vec<VehicleDef> = PRESETS
        .iter()
        .filter_map(|p| VehicleDef::preset(p))
        .collect();
    for row in s.store.list_vehicles(0, CATALOGUE_LOOKED_AT).await? {
        let def: VehicleDef = serde_json::from_str(&row.definition).map_err(ApiError::internal)?;
        // A vehicle is found, and calibrations name it, by its name: the first with a name (a
        // preset, else the oldest user vehicle) is the one that name means.
        if !defs.iter().any(|d| d.name == def.name) {
            defs.push(def);
        }
    }
    let vehicles: Vec<Vehicle> = defs.into_iter().filter_map(|d| d.check().ok()).collect();
    // One-axle vehicles (the moving mass) have no spacing to be identified by.
    let candidates = vehicles
        .iter()
        .filter(|v| v.axles.len() > 1)
        .map(|v| Candidate::from_vehicle(v))
        .collect();
    Ok((candidates, vehicles))
}

/// A stored train estimate, exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/trains/{id}", tag = "trains", operation_id = "get_train",
    params(("id" = String, Path, description = "The train id", example = "trn_5e6f7a8b9c0d4e1f8a2b3c4d5e6f7a8b")),
    responses((status = 200, description = "The train estimate", body = StoredTrain)))]
pub async fn get_train(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    stored_body(s.store.train_body(&id).await?, "train", &id)
}

/// Stored train estimates, newest first, of one site when `site_id` is given; each exactly as its
/// `POST` returned it.
#[utoipa::path(get, path = "/v1/trains", tag = "trains", operation_id = "list_trains",
    params(super::PageParams, ("site_id" = Option<String>, Query, description = "Only the trains weighed at this site", example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")),
    responses((status = 200, description = "A page of train estimates, newest first", body = TrainList)))]
pub async fn list_trains(State(s): State<AppState>, q: SitePage) -> ApiResult<Response> {
    let before = super::checked_after(&s, Table::Trains, &q.page, i64::MAX).await?;
    let rows = s
        .store
        .list_trains(q.site_id.as_deref(), before, i64::from(q.page.limit) + 1)
        .await?;
    Ok(super::body_page(&rows, q.page.limit))
}

/// A stored train's intervals as a picture (docs/plots.md): its axles as an estimate's are drawn,
/// then one bar per vehicle (its total), the vehicles over the line's category and possibly over
/// it marked by colour and by a text label.
#[utoipa::path(get, path = "/v1/trains/{id}/intervals.svg", tag = "trains", operation_id = "get_train_intervals",
    params(("id" = String, Path, description = "The train id", example = "trn_5e6f7a8b9c0d4e1f8a2b3c4d5e6f7a8b"),
        super::calibrations::PlotParams),
    responses((status = 200, description = "The intervals of the axles and the vehicles", content_type = "image/svg+xml", body = String)))]
pub async fn train_intervals(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<super::calibrations::PictureKeys>,
    uri: axum::http::Uri,
) -> ApiResult<Response> {
    let q = super::calibrations::plot_query(&uri)?;
    let body = s.store.train_body(&id).await?;
    let (stored, truth) =
        super::simulations::pictured(&s, body, "train", &id, |t: &StoredTrain| {
            t.simulation_id.as_deref()
        })
        .await?;
    let svg =
        blocking(move || crate::plot::train_intervals(&stored.estimate, truth.as_ref(), q.size))
            .await?;
    Ok(super::calibrations::svg_response(svg))
}
