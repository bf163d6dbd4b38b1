//! `/v1/trains`: whole trains weighed vehicle by vehicle up to the train's total (docs/model.md
//! §8, docs/service.md "Trains"). A train comes as JSON (raw signals, a train passage, or a stored
//! simulation) or as a logger's CSV file; the calibrations are the ones named, or the site's.

use std::sync::Arc;

use axum::extract::{FromRequest, Path, Request, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::calibrations::succeeded_calibration;
use super::sites::{check_record_layout, check_simulation_site, resolve_site};
use super::{blocking, json_text, stored_body};
use crate::AppState;
use crate::api::{LoggerCsv, StoredTrain, TrainList, TrainQuery, TrainRequest};
use crate::clock::{now_ms, parse_rfc3339_ms, rfc3339};
use crate::drift::SiteReferences;
use crate::error::{ApiError, ApiResult};
use crate::extract::{
    ApiJson, ApiQuery, NoQuery, Page, content_type, encode_cursor, is_json, limit_param,
    parse_query, read_limited, route_of,
};
use crate::ids::new_id;
use crate::store::Field;
use crate::store::{
    DriftCheck, DriftPassageRow, EventType, NewDriftPassage, NewEvent, Table, TrainFilter,
};
use railwim_model::site::Site;
use railwim_model::vehicle::{PRESETS, Vehicle, VehicleDef};
use railwim_wim::band::CalibrationDocument;
use railwim_wim::drift::DriftStatus;
use railwim_wim::estimate::EstimateOptions;
use railwim_wim::flats::detect::ImpactAlarm;
use railwim_wim::identify::Candidate;
use railwim_wim::logger::parse_site_logger_csv;
use railwim_wim::simulation::Signals;
use railwim_wim::train::{TrainInput, estimate_train_input};

/// How many of a site's calibrations a train weighed there chooses from, newest first.
const SITE_CALIBRATIONS_LOOKED_AT: i64 = super::MAX_CALIBRATIONS_CHOSEN_FROM as i64;
/// How many user vehicles of the catalogue identification compares a train's axles with.
const CATALOGUE_LOOKED_AT: i64 = 1000;

/// What a train request resolves to before the weighing runs.
struct Resolved {
    input: TrainInput,
    site_id: Option<String>,
    simulation_id: Option<String>,
    calibration_ids: Option<Vec<String>>,
    opts: EstimateOptions,
    vehicle_tags: Option<Vec<Option<String>>>,
    /// `recorded_at`, read: its text (RFC 3339, UTC) and its time.
    recorded_at: Option<(String, i64)>,
}

/// The most tags a train's `vehicle_tags` lists.
pub const MAX_VEHICLE_TAGS: usize = 1000;

/// `recorded_at` read as an RFC 3339 instant (`field` names it in a refusal, `query` says whether
/// it came as a query parameter: a 400, else a 422).
fn recorded_at(text: Option<&str>, query: bool) -> ApiResult<Option<(String, i64)>> {
    let Some(t) = text else {
        return Ok(None);
    };
    match parse_rfc3339_ms(t) {
        Some(ms) if ms >= 0 => Ok(Some((rfc3339(ms), ms))),
        _ => {
            let detail = format!(
                "must be an RFC 3339 date and time such as 2026-12-23T08:15:00Z, after 1970 (got {t:?})"
            );
            Err(if query {
                ApiError::bad_parameter("recorded_at", detail)
            } else {
                ApiError::invalid("recorded_at", detail)
            })
        }
    }
}

/// `vehicle_tags` checked: at most [`MAX_VEHICLE_TAGS`], each at most 64 characters.
fn checked_tags(tags: Option<Vec<Option<String>>>) -> ApiResult<Option<Vec<Option<String>>>> {
    let Some(tags) = tags else {
        return Ok(None);
    };
    if tags.len() > MAX_VEHICLE_TAGS {
        return Err(ApiError::invalid(
            "vehicle_tags",
            format!("must list at most {MAX_VEHICLE_TAGS} tags, one per vehicle"),
        ));
    }
    let mut out = Vec::with_capacity(tags.len());
    for (i, t) in tags.into_iter().enumerate() {
        let t = t.map(|t| t.trim().to_string()).filter(|t| !t.is_empty());
        if t.as_ref().is_some_and(|t| t.chars().count() > 64) {
            return Err(ApiError::invalid(
                &format!("vehicle_tags[{i}]"),
                "must be at most 64 characters (null for a vehicle without a tag)",
            ));
        }
        out.push(t);
    }
    Ok(Some(out))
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
        mut opts,
        vehicle_tags,
        recorded_at,
    } = resolved;
    let (cal_ids, cals) = calibrations(&s, calibration_ids, site_id.as_deref()).await?;
    // A vehicle left unweighed carries the calibration that would weigh it; at a named site
    // that is a calibration for the site (its track, layout and class).
    let site_class = match &site_id {
        Some(id) => {
            let doc = resolve_site(&s, id).await?;
            opts.impact_limits = doc.impact_limits();
            Some(doc.track_class.is_some())
        }
        None => None,
    };
    let (candidates, vehicles) = catalogue(&s).await?;
    let id = new_id("trn");
    let now = now_ms();
    let mut stored = {
        let (id, site_id) = (id.clone(), site_id.clone());
        let pool = s.interactive.clone();
        blocking(move || {
            let lookup = |name: &str| vehicles.iter().find(|v| v.name == name).cloned();
            pool.install(|| estimate_train_input(&input, &cals, &candidates, &lookup, &opts))
                .map(|mut estimate| {
                    if let (Some(site), Some(has_class)) = (&site_id, site_class) {
                        for_site(&mut estimate, site, has_class);
                    }
                    StoredTrain::new(id, site_id, simulation_id, cal_ids, rfc3339(now), estimate)
                })
        })
        .await??
    };
    if let Some(tags) = &vehicle_tags
        && tags.len() != stored.estimate.vehicles.len()
    {
        return Err(ApiError::invalid(
            "vehicle_tags",
            format!(
                "lists {} tags; the train has {} vehicles: give one per vehicle, in running order (null for one without a tag)",
                tags.len(),
                stored.estimate.vehicles.len()
            ),
        ));
    }
    stored.vehicle_tags = vehicle_tags;
    let at_ms = recorded_at.as_ref().map_or(now, |(_, ms)| *ms);
    stored.recorded_at = recorded_at.map(|(text, _)| text);
    let body = serde_json::to_string(&stored).map_err(ApiError::internal)?;
    let events = train_events(&stored, now);
    let (passages, drift) = match &site_id {
        Some(site) => reference_passages(&s, &stored, site, at_ms, now).await?,
        None => (Vec::new(), None),
    };
    s.store
        .insert_train(&id, site_id.as_deref(), &body, now, events, passages, drift)
        .await?;
    Ok(json_text(
        StatusCode::CREATED,
        body,
        Some(&format!("/v1/trains/{id}")),
    ))
}

/// The events a stored train causes (docs/service.md "Events and webhooks"), written with its row:
/// `train.overloaded` when a vehicle is judged `over` the line category (its `overloads.over`,
/// the vehicle's or one of its axles' check; "possibly over" is not enough), `train.badly_loaded`
/// when a vehicle is `over` the side-to-side limit (`imbalances.over`). Each event's data names
/// the train, its site and the vehicles concerned (position and type). `wheel.flat` when a listed
/// flat is at an alarm level (`plan` or `stop`): its data names the train, its site and those flats.
fn train_events(train: &StoredTrain, created_ms: i64) -> Vec<NewEvent> {
    let e = &train.estimate;
    let alarmed: Vec<serde_json::Value> = e
        .flats
        .iter()
        .flatten()
        .filter(|f| f.alarm != ImpactAlarm::None)
        .map(|f| {
            let mut flat = serde_json::json!({
                "position": f.vehicle,
                "vehicle": e.vehicles.get(f.vehicle).and_then(|v| v.vehicle.clone()),
                "axle": f.axle,
                "peak_n": f.peak_n,
                "length_m": f.length_m,
                "alarm": f.alarm,
            });
            // At a two-rail site: which wheel of the axle.
            if let Some(w) = f.wheel {
                flat["wheel"] = serde_json::json!(w);
            }
            flat
        })
        .collect();
    let flat = (!alarmed.is_empty()).then(|| {
        let data = serde_json::json!({
            "train_id": train.id,
            "site_id": train.site_id,
            "flats": alarmed,
        });
        NewEvent::new(
            EventType::WheelFlat,
            train.site_id.as_deref(),
            &data,
            created_ms,
        )
    });
    [
        (EventType::TrainOverloaded, e.overloads.as_ref()),
        (EventType::TrainBadlyLoaded, e.imbalances.as_ref()),
    ]
    .into_iter()
    .filter_map(|(kind, summary)| {
        let over = &summary?.over;
        if over.is_empty() {
            return None;
        }
        let vehicles: Vec<serde_json::Value> = over
            .iter()
            .map(|v| serde_json::json!({"position": v.position, "vehicle": v.vehicle}))
            .collect();
        let data = serde_json::json!({
            "train_id": train.id,
            "site_id": train.site_id,
            "line_category": e.line_category,
            "vehicles": vehicles,
        });
        Some(NewEvent::new(
            kind,
            train.site_id.as_deref(),
            &data,
            created_ms,
        ))
    })
    .chain(flat)
    .collect()
}

/// The passages of the site's reference vehicles in a train weighed there (`crate::drift`), and
/// the check that writes the `site.drifting` event when they take its monitor to `drifting`:
/// decided and written with the train, in its transaction ([`DriftCheck`]). The event's data
/// names the site, the train, the passage that tripped the monitor (its reference, time, z) and
/// the CUSUMs.
async fn reference_passages(
    s: &AppState,
    train: &StoredTrain,
    site_id: &str,
    at_ms: i64,
    now: i64,
) -> ApiResult<(Vec<NewDriftPassage>, Option<DriftCheck>)> {
    let refs = SiteReferences::load(&s.store, site_id).await?;
    if refs.is_empty() {
        return Ok((Vec::new(), None));
    }
    let new = refs.passages_of(train, site_id, at_ms, now);
    if new.is_empty() {
        return Ok((new, None));
    }
    let (site, train_id, passages) = (site_id.to_string(), train.id.clone(), new.clone());
    let decide = move |stored: &[DriftPassageRow]| -> Option<NewEvent> {
        let (before, _) = refs.evaluate(stored);
        let (after, tripped) = refs.evaluate(&crate::drift::with_new(stored, &passages));
        (before.status != DriftStatus::Drifting && after.status == DriftStatus::Drifting).then(
            || {
                let last = after.series.last();
                let data = serde_json::json!({
                    "site_id": site,
                    "train_id": train_id,
                    "since": after.since,
                    "reference_id": tripped.as_ref().map(|p| p.reference_id.clone()),
                    "z": tripped.as_ref().map(|p| p.z),
                    "cusum_high": last.and_then(|p| p.cusum_high),
                    "cusum_low": last.and_then(|p| p.cusum_low),
                    "bias_rel": after.bias_rel,
                });
                NewEvent::new(EventType::SiteDrifting, Some(&site), &data, now)
            },
        )
    };
    let check = DriftCheck {
        site_id: site_id.to_string(),
        decide: Box::new(decide),
    };
    Ok((new, Some(check)))
}

/// Each unweighed vehicle's calibration request made for the site `site_id`: the site in place
/// of the layout (and of the track class, when the site has one), as `POST /v1/calibrations`
/// takes a site's calibration.
fn for_site(estimate: &mut railwim_wim::train::TrainEstimate, site_id: &str, has_class: bool) {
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
    let logger = site.logger_info();
    let bytes = read_limited(req.into_body(), s.max_body_bytes).await?;
    let signals: Signals = blocking(move || {
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| ApiError::invalid("csv", format!("is not UTF-8 text: {e}")))?;
        Ok::<_, ApiError>(parse_site_logger_csv(text, &layout, &logger)?)
    })
    .await??;
    Ok(Resolved {
        input: TrainInput::Signals(signals),
        site_id: Some(site_id),
        simulation_id: None,
        calibration_ids: query.calibration_ids(),
        opts: query.options()?,
        vehicle_tags: checked_tags(query.vehicle_tags())
            .map_err(|e| ApiError::bad_parameter("vehicle_tags", e.problem().detail))?,
        recorded_at: recorded_at(query.recorded_at.as_deref(), true)?,
    })
}

async fn from_json(s: &AppState, req: TrainRequest) -> ApiResult<Resolved> {
    let opts = req.options()?;
    let vehicle_tags = checked_tags(req.vehicle_tags.clone())?;
    let recorded_at = recorded_at(req.recorded_at.as_deref(), false)?;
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
            // A one-vehicle simulation is weighed as a train of one.
            s.store
                .simulation_train(sim)
                .await?
                .ok_or_else(|| ApiError::not_found("simulation", sim))?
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
        vehicle_tags,
        recorded_at,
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
                    super::calibrations::check_calibration_site(s, id, site)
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
pub(crate) async fn catalogue(s: &AppState) -> ApiResult<(Vec<Candidate>, Vec<Vehicle>)> {
    let mut defs: Vec<VehicleDef> = PRESETS
        .iter()
        .filter_map(|p| VehicleDef::preset(p))
        .collect();
    for stored in s.store.vehicles(0, CATALOGUE_LOOKED_AT).await? {
        let def = stored.definition;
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

/// Deletes a stored train estimate (docs/deploy.md "Retention").
#[utoipa::path(delete, path = "/v1/trains/{id}", tag = "trains", operation_id = "delete_train",
    params(("id" = String, Path, description = "The train id", example = "trn_5e6f7a8b9c0d4e1f8a2b3c4d5e6f7a8b")),
    responses((status = 204, description = "Deleted")))]
pub async fn delete_train(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    super::delete_document(&s, crate::store::Table::Trains, "train", &id).await
}

/// The filters of the train lists (docs/service.md "Trains for people"), read strictly.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainListQuery {
    limit: Option<String>,
    cursor: Option<String>,
    site_id: Option<String>,
    from: Option<String>,
    to: Option<String>,
    status: Option<String>,
}

/// The status words of `?status=` and the bits migration 0006 gives them.
const STATUS_BITS: [(&str, i64); 3] = [("over", 1), ("badly_loaded", 2), ("flat", 4)];

impl TrainListQuery {
    /// The store's filter: `from` and `to` RFC 3339 instants (inclusive, on the stored time),
    /// `status` a comma-separated list of [`STATUS_BITS`]' words (any of them).
    fn filter(&self) -> ApiResult<TrainFilter> {
        let instant = |field: &str, v: &Option<String>| -> ApiResult<Option<i64>> {
            v.as_deref()
                .map(|t| {
                    parse_rfc3339_ms(t).ok_or_else(|| {
                        ApiError::bad_parameter(
                            field,
                            format!(
                                "must be an RFC 3339 date and time such as 2026-12-23T00:00:00Z or 2026-12-23T01:00:00+01:00 (got {t:?})"
                            ),
                        )
                    })
                })
                .transpose()
        };
        let from_ms = instant("from", &self.from)?;
        let to_ms = instant("to", &self.to)?;
        if let (Some(f), Some(t)) = (from_ms, to_ms)
            && f > t
        {
            return Err(ApiError::bad_parameter(
                "to",
                "is before `from`: give an interval that ends after it starts",
            ));
        }
        let mut status_mask = 0;
        if let Some(words) = &self.status {
            for w in words.split(',') {
                let w = w.trim();
                let bit = STATUS_BITS
                    .iter()
                    .find(|(name, _)| *name == w)
                    .map(|&(_, bit)| bit)
                    .ok_or_else(|| {
                        ApiError::bad_parameter(
                            "status",
                            format!(
                                "must be one or more of `over`, `badly_loaded`, `flat`, comma-separated (got {w:?})"
                            ),
                        )
                    })?;
                status_mask |= bit;
            }
        }
        Ok(TrainFilter {
            site_id: self.site_id.clone(),
            from_ms,
            to_ms,
            status_mask,
        })
    }
}

/// The query parameters of the filtered train lists, for the OpenAPI document.
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // read by the OpenAPI document only; the handler reads `TrainListQuery`
pub struct TrainFilterParams {
    /// Only the trains weighed at this site.
    #[param(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    site_id: Option<String>,
    /// Only the trains stored at or after this instant (RFC 3339).
    #[param(example = "2026-12-01T00:00:00Z")]
    from: Option<String>,
    /// Only the trains stored at or before this instant (RFC 3339).
    #[param(example = "2026-12-31T23:59:59.999Z")]
    to: Option<String>,
    /// Only the trains with any of these, comma-separated: `over` (a vehicle over the line
    /// category), `badly_loaded` (a vehicle badly loaded side to side), `flat` (a wheel flat
    /// listed).
    #[param(
        example = "over,badly_loaded",
        pattern = "^(over|badly_loaded|flat)(,(over|badly_loaded|flat))*$"
    )]
    status: Option<String>,
}

/// Stored train estimates, newest first, that pass the filters given (site, stored time, status);
/// each exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/trains", tag = "trains", operation_id = "list_trains",
    params(super::PageParams, TrainFilterParams),
    responses((status = 200, description = "A page of train estimates, newest first", body = TrainList)))]
pub async fn list_trains(
    State(s): State<AppState>,
    ApiQuery(q): ApiQuery<TrainListQuery>,
) -> ApiResult<Response> {
    let page = Page::new(q.limit.as_deref(), q.cursor.as_deref())?;
    let filter = q.filter()?;
    let before = super::checked_after(&s, Table::Trains, &page, i64::MAX).await?;
    let rows = s
        .store
        .list_trains(&filter, before, i64::from(page.limit) + 1)
        .await?;
    Ok(super::body_page(&rows, page.limit))
}

/// The most trains one export answer holds; more are on the next (the `Link` header).
pub const EXPORT_MAX_TRAINS: u32 = 5000;
/// How many stored trains an export reads at a time.
const EXPORT_BATCH: i64 = 100;

/// The query parameters of the export's paging, for the OpenAPI document.
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // read by the OpenAPI document only; the handler reads `TrainListQuery`
pub struct ExportPageParams {
    /// Trains per answer, 1 to 5000 (default 5000).
    #[param(minimum = 1, maximum = 5000, example = 5000)]
    limit: Option<u32>,
    /// The cursor of the previous answer's `Link: <…>; rel="next"`; omitted for the newest trains.
    #[param(example = "c12", pattern = "^(c-?[0-9]+)?$")]
    cursor: Option<String>,
}

/// The trains that pass the filters, newest first, as CSV for people: one row per vehicle
/// (docs/service.md "Trains for people"). Masses in tonnes (the estimate ÷ g), `position` from 0
/// as in the API; a vehicle not weighed has empty masses. When more trains match than one answer
/// holds, a `Link` header with `rel="next"` gives the next answer's address.
#[utoipa::path(get, path = "/v1/trains/export.csv", tag = "trains", operation_id = "export_trains",
    params(ExportPageParams, TrainFilterParams),
    responses((status = 200, description = "One row per vehicle: train_id, recorded_at, position, vehicle, estimate_t, min_t, max_t, line_check, side_to_side, flat_alarm", content_type = "text/csv", body = String)))]
pub async fn export_trains(
    State(s): State<AppState>,
    ApiQuery(q): ApiQuery<TrainListQuery>,
    uri: axum::http::Uri,
) -> ApiResult<Response> {
    let limit = limit_param(q.limit.as_deref(), EXPORT_MAX_TRAINS, EXPORT_MAX_TRAINS)?;
    let page = Page::new(None, q.cursor.as_deref())?;
    let filter = q.filter()?;
    let mut before = super::checked_after(&s, Table::Trains, &page, i64::MAX).await?;
    let mut csv = String::from(EXPORT_HEADER);
    let mut taken = 0u32;
    let mut more;
    loop {
        let want = EXPORT_BATCH.min(i64::from(limit - taken) + 1);
        let rows = s
            .store
            .train_documents::<serde_json::Value>(&filter, before, want)
            .await?;
        let fetched = rows.len();
        let room = (limit - taken) as usize;
        more = fetched > room;
        let rows: Vec<_> = rows.into_iter().take(room).collect();
        let Some(last) = rows.last().map(|(seq, _)| *seq) else {
            break;
        };
        taken += rows.len() as u32;
        before = last;
        let part = blocking(move || {
            let mut out = String::new();
            for (_, train) in &rows {
                export_rows(train, &mut out);
            }
            out
        })
        .await?;
        csv.push_str(&part);
        if more || taken == limit || (fetched as i64) < want {
            break;
        }
    }
    let mut res = Response::new(axum::body::Body::from(csv));
    let h = res.headers_mut();
    h.insert(
        axum::http::header::CONTENT_TYPE,
        axum::http::HeaderValue::from_static("text/csv; charset=utf-8; header=present"),
    );
    if more {
        let next = next_export_link(&uri, &encode_cursor(before));
        if let Ok(v) = axum::http::HeaderValue::from_str(&format!("<{next}>; rel=\"next\"")) {
            h.insert(axum::http::header::LINK, v);
        }
    }
    Ok(res)
}

/// The export's columns (docs/service.md "Trains for people").
pub const EXPORT_HEADER: &str = "train_id,recorded_at,position,vehicle,estimate_t,min_t,max_t,line_check,side_to_side,flat_alarm\r\n";

/// The same address with its `cursor` replaced.
fn next_export_link(uri: &axum::http::Uri, cursor: &str) -> String {
    let kept: Vec<&str> = uri
        .query()
        .unwrap_or("")
        .split('&')
        .filter(|p| !p.is_empty() && !p.starts_with("cursor="))
        .collect();
    let mut q = kept.join("&");
    if !q.is_empty() {
        q.push('&');
    }
    format!("{}?{q}cursor={cursor}", uri.path())
}

/// The rows of one stored train: one per vehicle.
pub fn export_rows(train: &serde_json::Value, out: &mut String) {
    use serde_json::Value;
    let text = |v: &Value| v.as_str().map(str::to_string).unwrap_or_default();
    let id = text(&train["id"]);
    let at = train
        .get("recorded_at")
        .and_then(Value::as_str)
        .or_else(|| train["created_at"].as_str())
        .unwrap_or_default()
        .to_string();
    let tonnes = |v: &Value| {
        v.as_f64()
            .map(|n| format!("{:.3}", n / G / 1000.0))
            .unwrap_or_default()
    };
    let flats = train["flats"].as_array();
    for v in train["vehicles"].as_array().into_iter().flatten() {
        let position = v["position"].as_u64();
        let flat_alarm = match flats {
            // Not assessed: the train has no flats list (weighed before wheel flats were looked for).
            None => String::new(),
            Some(list) => {
                let alarms = list
                    .iter()
                    .filter(|f| f["vehicle"].as_u64() == position)
                    .filter_map(|f| f["alarm"].as_str());
                ["stop", "plan"]
                    .into_iter()
                    .find(|worst| alarms.clone().any(|a| a == *worst))
                    .unwrap_or("none")
                    .to_string()
            }
        };
        let fields = [
            csv_field(&id),
            csv_field(&at),
            position.map(|p| p.to_string()).unwrap_or_default(),
            csv_field(&text(&v["vehicle"])),
            tonnes(&v["estimate_n"]),
            tonnes(&v["min_n"]),
            tonnes(&v["max_n"]),
            csv_field(&text(&v["limit"]["status"])),
            csv_field(&text(&v["side_to_side"]["imbalance"])),
            flat_alarm,
        ];
        out.push_str(&fields.join(","));
        out.push_str("\r\n");
    }
}

/// g (m/s²), the standard gravity EN 15528's tonnes are counted in (docs/model.md §7.3).
const G: f64 = 9.80665;

/// A text field of the CSV (RFC 4180): quoted when it holds a comma, a quote or a line end; and a
/// text a spreadsheet would run as a formula (`=`, `+`, `-`, `@`, a tab or a carriage return
/// first) is prefixed with `'` so that it is shown, not run.
fn csv_field(s: &str) -> String {
    let s = if s.starts_with(['=', '+', '-', '@', '\t', '\r']) {
        format!("'{s}")
    } else {
        s.to_string()
    };
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

/// A stored train's intervals as a picture (docs/plots.md): its axles as an estimate's are drawn,
/// then one bar per vehicle (its total), the vehicles over the line's category and possibly over
/// it marked by colour and by a text label.
#[utoipa::path(get, path = "/v1/trains/{id}/intervals.svg", tag = "trains", operation_id = "get_train_intervals",
    params(("id" = String, Path, description = "The train id", example = "trn_5e6f7a8b9c0d4e1f8a2b3c4d5e6f7a8b"),
        super::pictures::PlotParams),
    responses((status = 200, description = "The intervals of the axles and the vehicles", content_type = "image/svg+xml", body = String)))]
pub async fn train_intervals(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<super::pictures::PictureKeys>,
    uri: axum::http::Uri,
) -> ApiResult<Response> {
    let q = super::pictures::plot_query(&uri)?;
    let stored = s.store.document(Field::TrainBody, &id).await?;
    let (stored, truth) =
        super::simulations::pictured(&s, stored, "train", &id, |t: &StoredTrain| {
            t.simulation_id.as_deref()
        })
        .await?;
    let svg =
        blocking(move || railwim_plot::train_intervals(&stored.estimate, truth.as_ref(), q.size))
            .await?;
    Ok(super::pictures::svg_response(svg))
}
