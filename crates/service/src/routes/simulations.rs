//! `/v1/simulations`: synthetic passages, computed in the request and stored as returned.

use railwim_wim::calibration::EngineChoice;
use std::collections::HashMap;

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;

use super::catalogue::resolve_vehicle;
use super::sites::{given_by_site, resolve_site};
use super::{blocking, check_seed, json_text, stored_body};
use crate::AppState;
use crate::api::{SimulationRequest, StoredSimulation};
use crate::clock::now_ms;
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiJson, ApiQuery, NoQuery};
use crate::ids::new_id;
use crate::store::Field;
use railwim_model::InvalidInput;
use railwim_model::train::Train;
use railwim_model::unevenness::ProfileInput;
use railwim_model::vehicle::Vehicle;
use railwim_plot::SimulatedLoads;
use railwim_wim::estimate::passage::{RailReadingList, RailReadings};
use railwim_wim::estimate::{PassageDocument, PassageInput, ReadingsPassage};
use railwim_wim::simulation::{
    DEFAULT_SAMPLE_RATE_HZ, Passage, SimulationSpec, TrainDocument, TrainSpec, VehicleRef,
    simulate, simulate_train,
};
use railwim_wim::train::TrainPassage;

/// Simulates a passage (docs/model.md §5–6) and stores it. Synchronous: the answer is the passage.
/// With `site_id`, the site's track, layout and sample rate.
#[utoipa::path(post, path = "/v1/simulations", tag = "simulations", operation_id = "create_simulation",
    request_body = SimulationRequest,
    responses((status = 201, description = "The stored passage: the `simulate` output plus `id`", body = StoredSimulation,
        headers(("Location" = String, description = "/v1/simulations/{id}")))))]
pub async fn create_simulation(
    State(s): State<AppState>,
    _: ApiQuery<NoQuery>,
    ApiJson(req): ApiJson<SimulationRequest>,
) -> ApiResult<Response> {
    check_seed("noise_seed", req.noise_seed.unwrap_or(0))?;
    if let Some(seed) = req.logger.as_ref().and_then(|l| l.seed) {
        check_seed("logger.seed", seed)?;
    }
    if let ProfileInput::Synthetic { seed, .. } = &req.profile {
        check_seed("profile.seed", *seed)?;
    }
    let what = what_of(&s, &req).await?;
    let (site, track, sample_rate_hz) = match &req.site_id {
        None => (
            req.site.unwrap_or_default(),
            req.track.unwrap_or_default(),
            req.sample_rate_hz.unwrap_or(DEFAULT_SAMPLE_RATE_HZ),
        ),
        Some(id) => {
            let doc = resolve_site(&s, id).await?;
            given_by_site(id, "site", req.site.is_some())?;
            given_by_site(id, "track", req.track.is_some())?;
            given_by_site(id, "sample_rate_hz", req.sample_rate_hz.is_some())?;
            (
                doc.layout(),
                doc.track(),
                doc.sample_rate().unwrap_or(DEFAULT_SAMPLE_RATE_HZ),
            )
        }
    };
    let (speed_mps, profile) = (req.speed_mps, req.profile);
    let (noise_n, noise_seed) = (req.noise_n.unwrap_or(0.0), req.noise_seed.unwrap_or(0));
    let (axle_loads_n, wheel_loads_n) = (req.axle_loads_n, req.wheel_loads_n);
    let logger = req.logger;
    let flats = req.flats.unwrap_or_default();
    let engine = EngineChoice::checked(req.support.unwrap_or_default(), req.contact)?;
    let simulated = move || match what {
        What::Vehicle(vehicle) => simulate(&SimulationSpec {
            flats,
            engine,
            vehicle,
            axle_loads_n,
            wheel_loads_n,
            speed_mps,
            profile,
            site,
            track,
            sample_rate_hz,
            noise_n,
            noise_seed,
        }),
        What::Train(train) => simulate_train(&TrainSpec {
            engine,
            train,
            speed_mps,
            profile,
            site,
            track,
            sample_rate_hz,
            noise_n,
            noise_seed,
        }),
    };
    // The logger's artefacts on the raw signals; the readings and loads stay the clean truth.
    let run = move || {
        let passage = simulated()?;
        match &logger {
            Some(l) => passage.with_logger(l, noise_seed),
            None => Ok(passage),
        }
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
    let passage = blocking(move || pool.install(run)).await??;
    let id = new_id("sim");
    let readings = stored_readings(&passage);
    let stored = StoredSimulation {
        id,
        site_id: req.site_id,
        passage,
    };
    let (body, readings) = blocking(move || {
        (
            serde_json::to_string(&stored).map(|b| (stored.id, b)),
            readings,
        )
    })
    .await?;
    let (id, body) = body.map_err(ApiError::internal)?;
    check_stored_size(&body)?;
    let readings = readings.map_err(ApiError::internal)?;
    s.store
        .insert_simulation(&id, &body, &readings, now_ms())
        .await?;
    Ok(json_text(
        StatusCode::CREATED,
        body,
        Some(&format!("/v1/simulations/{id}")),
    ))
}

/// What a simulation request simulates: one vehicle (a preset or a catalogue id) or a whole
/// train, never both; a train takes its loads per vehicle.
async fn what_of(s: &AppState, req: &SimulationRequest) -> ApiResult<What> {
    Ok(match (&req.vehicle, &req.train) {
        (Some(v), None) => What::Vehicle(resolve_vehicle(s, v).await?),
        (None, Some(doc)) => {
            for (field, given) in [
                ("axle_loads_n", req.axle_loads_n.is_some()),
                ("wheel_loads_n", req.wheel_loads_n.is_some()),
                ("flats", req.flats.is_some()),
            ] {
                if given {
                    return Err(ApiError::invalid(
                        field,
                        format!(
                            "is not taken with train: give each vehicle's {field} in the train"
                        ),
                    ));
                }
            }
            What::Train(resolve_train(s, doc).await?)
        }
        (Some(_), Some(_)) => {
            return Err(ApiError::invalid(
                "train",
                "give vehicle (one vehicle) or train (a whole train), not both",
            ));
        }
        (None, None) => {
            return Err(ApiError::invalid(
                "vehicle",
                "is required (a preset name or a catalogue id), or train (a whole train)",
            ));
        }
    })
}

/// A stored simulation, exactly as its `POST` returned it.
#[utoipa::path(get, path = "/v1/simulations/{id}", tag = "simulations", operation_id = "get_simulation",
    params(("id" = String, Path, description = "The simulation id", example = "sim_0c1d2e3f4a5b6c7d8e9f")),
    responses((status = 200, description = "The stored passage", body = StoredSimulation)))]
pub async fn get_simulation(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    stored_body(s.store.simulation_body(&id).await?, "simulation", &id)
}

/// Deletes a stored simulation (docs/deploy.md "Retention"); estimates and trains weighed from it
/// keep their bodies.
#[utoipa::path(delete, path = "/v1/simulations/{id}", tag = "simulations", operation_id = "delete_simulation",
    params(("id" = String, Path, description = "The simulation id", example = "sim_0c1d2e3f4a5b6c7d8e9f")),
    responses((status = 204, description = "Deleted")))]
pub async fn delete_simulation(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<NoQuery>,
) -> ApiResult<Response> {
    s.passages.remove(&id);
    super::delete_document(&s, crate::store::Table::Simulations, "simulation", &id).await
}

/// A simulation's subject: one vehicle, or a train whose vehicles are resolved.
enum What {
    Vehicle(Vehicle),
    Train(Train),
}

/// A train document's vehicles resolved as the service knows them: a name is a preset or a
/// catalogue id (never a path), an object is checked as a posted vehicle is. Errors name the
/// vehicle (`train.vehicles[3].vehicle`).
async fn resolve_train(s: &AppState, doc: &TrainDocument) -> ApiResult<Train> {
    let mut named: HashMap<String, Vehicle> = HashMap::new();
    for (i, v) in doc.vehicles.iter().enumerate() {
        if let VehicleRef::Name(name) = &v.vehicle
            && !named.contains_key(name)
        {
            let vehicle = resolve_vehicle(s, name)
                .await
                .map_err(|e| e.with_field(format!("train.vehicles[{i}].vehicle")))?;
            named.insert(name.clone(), vehicle);
        }
    }
    Ok(doc.resolve(|name| {
        named
            .get(name)
            .cloned()
            .ok_or_else(|| InvalidInput::new("vehicle", format!("{name:?} is not resolved")))
    })?)
}

/// The compact passage an estimate or a train weighing reads back, JSON. One vehicle: its
/// readings and train type (a `vehicle`-method calibration must be of it). A train: its readings
/// over all axles, its vehicles and its direction (docs/service.md "Trains").
fn stored_readings(passage: &Passage) -> Result<String, serde_json::Error> {
    match &passage.vehicles {
        None => serde_json::to_string(&PassageDocument {
            passage: PassageInput::Readings(ReadingsPassage {
                speed_mps: passage.speed_mps,
                pair_readings_n: passage.pair_readings_n.clone(),
                unsprung_mass_kg: Some(passage.unsprung_mass_kg.clone()),
                rails: passage.rails.as_ref().map(|r| RailReadings {
                    left: RailReadingList {
                        pair_readings_n: r.left.pair_readings_n.clone(),
                    },
                    right: RailReadingList {
                        pair_readings_n: r.right.pair_readings_n.clone(),
                    },
                }),
            }),
            vehicle: Some(passage.vehicle.clone()),
        }),
        Some(vehicles) => serde_json::to_string(&TrainPassage {
            speed_mps: passage.speed_mps,
            pair_readings_n: passage.pair_readings_n.clone(),
            unsprung_mass_kg: Some(passage.unsprung_mass_kg.clone()),
            vehicles: vehicles.clone(),
            direction: passage.direction.unwrap_or_default(),
            rails: passage.rails.as_ref().map(|r| RailReadings {
                left: RailReadingList {
                    pair_readings_n: r.left.pair_readings_n.clone(),
                },
                right: RailReadingList {
                    pair_readings_n: r.right.pair_readings_n.clone(),
                },
            }),
        }),
    }
}

/// The static axle loads a stored simulation simulated (the truth an estimate made from it is
/// judged against); `None` for no such simulation.
/// A stored estimate or train for a picture: its body (`None`: a 404 naming `what`) parsed on the
/// blocking pool, and the static axle loads of the simulation it was weighed from
/// (`simulation_id`), the truth the picture rings.
pub(crate) async fn pictured<T>(
    s: &AppState,
    stored: Option<T>,
    what: &str,
    id: &str,
    simulation_id: fn(&T) -> Option<&str>,
) -> ApiResult<(T, Option<SimulatedLoads>)> {
    let stored = stored.ok_or_else(|| ApiError::not_found(what, id))?;
    let truth = match simulation_id(&stored) {
        Some(sim) => simulated_loads(s, sim).await?,
        None => None,
    };
    Ok((stored, truth))
}

/// The loads stored simulation `id` was simulated with (its axles', and at a two-rail site its
/// wheels'); `None` when it is no longer there.
pub(crate) async fn simulated_loads(s: &AppState, id: &str) -> ApiResult<Option<SimulatedLoads>> {
    Ok(s.store.document(Field::SimulationBody, id).await?)
}

/// A stored passage's pair signals as a picture (docs/plots.md): one panel per gauge pair, its
/// load against time, and each axle's pulse as the signal reading finds it.
#[utoipa::path(get, path = "/v1/simulations/{id}/signals.svg", tag = "simulations", operation_id = "get_simulation_signals",
    params(("id" = String, Path, description = "The simulation id", example = "sim_0c1d2e3f4a5b6c7d8e9f"),
        super::pictures::PlotParams),
    responses((status = 200, description = "The pair signals with their pulses", content_type = "image/svg+xml", body = String)))]
pub async fn simulation_signals(
    State(s): State<AppState>,
    Path(id): Path<String>,
    _: ApiQuery<super::pictures::PictureKeys>,
    uri: axum::http::Uri,
) -> ApiResult<Response> {
    #[derive(serde::Deserialize)]
    struct Stored {
        signals: railwim_wim::simulation::Signals,
    }
    let q = super::pictures::plot_query(&uri)?;
    let stored: Stored = s
        .store
        .document(Field::SimulationBody, &id)
        .await?
        .ok_or_else(|| ApiError::not_found("simulation", &id))?;
    let svg = blocking(move || {
        railwim_plot::passage_signals(&stored.signals, q.size).map_err(ApiError::internal)
    })
    .await??;
    Ok(super::pictures::svg_response(svg))
}

/// A simulation's stored body within the cap on a stored document (docs/service.md "Limits"):
/// its size follows from the record's samples (the rate × the passage's duration) × its pairs,
/// known once the passage is computed; refused before it is stored, naming `sample_rate_hz`.
fn check_stored_size(body: &str) -> ApiResult<()> {
    let limit = crate::jobs::budget::max_document_bytes();
    if body.len() as u64 > limit {
        return Err(ApiError::invalid(
            "sample_rate_hz",
            format!(
                "the passage's record (its samples per pair × pairs, with its contact force per axle) is {} MB of JSON, more than the {} MB a stored document may take (RAILWIM_MAX_DOCUMENT_BYTES raises it): lower the sample rate, or simulate a shorter train or fewer pairs",
                body.len() / 1_000_000,
                limit / 1_000_000
            ),
        ));
    }
    Ok(())
}
