//! The request and response bodies of the REST service (docs/interface.md "REST service"). Requests
//! deny unknown fields, so a misspelt optional field is a 422 naming it rather than a silently
//! ignored default.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::error::ApiError;
use railwim_model::InvalidInput;
use railwim_model::flat::FlatInput;
use railwim_model::site::SiteInput;
use railwim_model::track::TrackInput;
use railwim_model::unevenness::ProfileInput;
use railwim_model::unevenness::TrackClass as Class;
use railwim_model::vehicle::{Axle, Body, Suspension, Vehicle, VehicleDef};
use railwim_wim::band::CalibrationDocument;
use railwim_wim::calibration::{
    CalibrationMethod, CalibrationSpec, ProfileSource as WimProfileSource,
};
use railwim_wim::calibration::{ContactLaw, EngineChoice, Support};
use railwim_wim::estimate::warnings::SPEED_MISMATCH;
use railwim_wim::estimate::{
    Estimate, EstimateOptions, Estimator, LineClass, PassageDocument, PassageInput, WeighingOptions,
};
use railwim_wim::records::LoggerArtefacts;
use railwim_wim::simulation::{Passage, Signals, TrainDocument};
use railwim_wim::site::SiteDocument;
use railwim_wim::study::{StudyReport, StudyRequest};
use railwim_wim::train::{TrainEstimate, TrainInput};

/// `GET /health`.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"status": "ok", "version": "0.1.0", "workers": 2, "queue": {"queued": 3, "running": 2}}))]
pub struct Health {
    /// `ok` while the store answers.
    pub status: String,
    pub version: String,
    /// Jobs (calibrations and studies) this process runs at once (`--workers`).
    pub workers: usize,
    pub queue: QueueDepth,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct QueueDepth {
    /// Jobs (calibrations and studies) waiting for a worker, in the whole database.
    pub queued: i64,
    /// Jobs being computed, by any process on the database.
    pub running: i64,
}

/// One FRA track class (docs/model.md §4, paper Table 3).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"track_class": 7, "a_m3_per_rad": 1.02, "std_m": 0.00057}))]
pub struct TrackClass {
    #[schema(example = 7)]
    pub track_class: u8,
    /// A of the PSD, Eq. 4 (m³/rad).
    pub a_m3_per_rad: f64,
    /// σ of the unevenness over the 1–30 m band (m).
    pub std_m: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct TrackClassList {
    pub items: Vec<TrackClass>,
}

/// A catalogue entry: a preset (id = its name) or a user vehicle (id `veh_…`), with its
/// definition in docs/model.md §2's form.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"id": "moving-mass", "preset": true, "name": "moving-mass", "bodies": [], "suspensions": [],
    "axles": [{"x_m": 0.0, "unsprung_mass_kg": 2003.0, "static_load_n": 195000.0}]}))]
pub struct VehicleEntry {
    /// What requests give as `vehicle`.
    #[schema(example = "alfa-pendular")]
    pub id: String,
    /// Built in (true) or posted by a user (false).
    pub preset: bool,
    #[schema(example = "alfa-pendular")]
    pub name: String,
    pub bodies: Vec<Body>,
    pub suspensions: Vec<Suspension>,
    pub axles: Vec<Axle>,
    /// Length over buffers (m), when the definition gives it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = 26.9, nullable)]
    pub length_over_buffers_m: Option<f64>,
}

impl VehicleEntry {
    pub fn new(id: String, preset: bool, def: VehicleDef) -> Self {
        Self {
            id,
            preset,
            name: def.name,
            bodies: def.bodies,
            suspensions: def.suspensions,
            axles: def.axles,
            length_over_buffers_m: def.length_over_buffers_m,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct VehicleList {
    pub items: Vec<VehicleEntry>,
    /// Give as `?cursor=` for the next page; absent on the last page.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "c12")]
    pub next_cursor: Option<String>,
}

/// `POST /v1/calibrations`.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40.0, "profiles": 50, "seed": 1}))]
pub struct CalibrationRequest {
    /// The train type: a preset name or a catalogue id.
    #[schema(example = "alfa-pendular")]
    pub vehicle: String,
    /// FRA class 1..8. Required, unless `site_id` names a site that has one (then it must be
    /// left out).
    #[serde(default)]
    #[schema(value_type = Option<u8>, example = 7, minimum = 1, maximum = 8)]
    pub track_class: Option<Class>,
    /// One speed: > 0 and below the track's critical speed (m/s). Exactly one of this and
    /// `speeds_mps`.
    #[serde(default)]
    #[schema(example = 40.0, exclusive_minimum = 0.0)]
    pub speed_mps: Option<f64>,
    /// A speed band: 1 to 64 strictly increasing speeds (m/s), one job over speeds × profiles,
    /// the same profiles at every speed (docs/interface.md "Speed band"). Exactly one of this and
    /// `speed_mps`.
    #[serde(default)]
    #[schema(example = json!([5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0]))]
    pub speeds_mps: Option<Vec<f64>>,
    /// Monte Carlo profiles, 1 to 10,000 (default 50).
    #[serde(default)]
    #[schema(example = 50, minimum = 1, maximum = 10000)]
    pub profiles: Option<u32>,
    /// Seed of the profiles (default 0): a seed means the same profiles on every platform. At
    /// most 2^53 − 1, so that JavaScript clients read it back exactly.
    #[serde(default)]
    #[schema(example = 1, minimum = 0, maximum = 9007199254740991_u64)]
    pub seed: Option<u64>,
    // Its description, with the default, is written into the document from
    // `CalibrationMethod::default()` (openapi.rs), so the two cannot disagree.
    #[serde(default)]
    pub method: Option<CalibrationMethod>,
    /// Static axle loads of the train type, one per axle (N); used by the `vehicle` method.
    #[serde(default)]
    #[schema(example = json!([130000.0, 130000.0, 130000.0, 130000.0]))]
    pub axle_loads_n: Option<Vec<f64>>,
    /// Omitted: docs/interface.md's default site. Not with `site_id`.
    #[serde(default)]
    pub site: Option<SiteInput>,
    /// Omitted: the paper's track. Not with `site_id`.
    #[serde(default)]
    pub track: Option<TrackInput>,
    /// A stored site (`site_…`) whose track, layout and track class the calibration takes.
    #[serde(default)]
    #[schema(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    pub site_id: Option<String>,
    /// Where the profiles come from: `class` (synthetic profiles of the track class) or
    /// `measured` (the site's measured profile); default `measured` when `site_id` names a site
    /// with a measured profile, else `class`.
    #[serde(default)]
    pub profile_source: Option<ProfileSource>,
    /// What the rail stands on (docs/interface.md "Discrete support"): `continuous` (the
    /// frequency–wavenumber engine) or `discrete` (sleepers: the time-domain engine of
    /// docs/model.md §11; a lumped site whose sleeper spacing is the track's). Default: `discrete`
    /// with a `site_id` (docs/validation.md "Sleepers"), else `continuous`.
    #[serde(default)]
    pub support: Option<Support>,
    /// The wheel–rail contact on discrete support: `hertz` (default there; may lose contact) or
    /// `linear`. Continuous support is linear: `hertz` there is a 422 naming `contact`.
    #[serde(default)]
    pub contact: Option<ContactLaw>,
}

/// Where a calibration's profiles come from (docs/interface.md "Sites"): the
/// library's own names.
pub use railwim_wim::calibration::ProfileSourceKind as ProfileSource;

/// A calibration request with every default filled in: what the job runs, what its idempotency
/// key is computed from, and what `request` shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct NormalizedCalibration {
    #[schema(example = "alfa-pendular")]
    pub vehicle: String,
    #[schema(value_type = u8, example = 7)]
    pub track_class: Class,
    /// A single-speed calibration's speed (absent for a band).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = 40.0)]
    pub speed_mps: Option<f64>,
    /// A band's speeds (absent for a single speed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speeds_mps: Option<Vec<f64>>,
    #[schema(example = 50)]
    pub profiles: u32,
    #[schema(example = 1)]
    pub seed: u64,
    pub method: CalibrationMethod,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axle_loads_n: Option<Vec<f64>>,
    pub site: SiteInput,
    pub track: TrackInput,
    /// The site the track, layout and class were taken from, if the request named one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    pub site_id: Option<String>,
    /// `class` in jobs stored before sites existed.
    #[serde(default)]
    pub profile_source: ProfileSource,
    /// `continuous` (absent) or `discrete`: the engine the profiles run through.
    #[serde(default, skip_serializing_if = "Support::is_continuous")]
    pub support: Support,
    /// The contact law on discrete support (absent on continuous support).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactLaw>,
}

impl NormalizedCalibration {
    /// The single speed, or a band's first (what the spec carries; a band's job runs each).
    pub fn first_speed(&self) -> f64 {
        match (&self.speeds_mps, self.speed_mps) {
            (Some(v), _) if !v.is_empty() => v[0],
            (_, Some(v)) => v,
            _ => f64::NAN,
        }
    }

    /// The speeds the job calibrates: the band's, or the single speed.
    pub fn speeds(&self) -> Vec<f64> {
        match (&self.speeds_mps, self.speed_mps) {
            (Some(v), _) => v.clone(),
            (None, Some(v)) => vec![v],
            (None, None) => Vec::new(),
        }
    }

    /// Whether a calibration of this request covers a passage at `speed_mps`: a band covers
    /// [first, last] (it interpolates inside and never extrapolates); a single speed covers only
    /// its own speed within the estimate's speed tolerance (`SPEED_MISMATCH`, ±10 %), beyond which
    /// the estimate would warn.
    pub fn covers(&self, speed_mps: f64) -> bool {
        match (&self.speeds_mps, self.speed_mps) {
            (Some(v), _) => match (v.first(), v.last()) {
                (Some(&a), Some(&b)) => speed_mps >= a && speed_mps <= b,
                _ => false,
            },
            (None, Some(v)) => (speed_mps / v - 1.0).abs() <= SPEED_MISMATCH,
            (None, None) => false,
        }
    }

    /// The spec the job runs: this request with the vehicle resolved at submission. The one place
    /// a job's spec is built, for the submission's checks and for the worker.
    pub fn spec(&self, vehicle: Vehicle) -> Result<CalibrationSpec, InvalidInput> {
        Ok(CalibrationSpec {
            engine: EngineChoice::checked(self.support, self.contact)?,
            vehicle,
            axle_loads_n: self.axle_loads_n.clone(),
            track_class: self.track_class,
            speed_mps: self.first_speed(),
            profiles: self.profiles,
            seed: self.seed,
            method: self.method,
            site: self.site.clone(),
            track: self.track.clone(),
        })
    }

    /// The profiles the job runs on (docs/model.md §8): synthetic ones of the class, or the named
    /// site's measured profile with draws of its error. `site` is the document `site_id` names
    /// (sites are immutable, so the submission's checks and the worker read the same one).
    pub fn profiles(&self, site: Option<&SiteDocument>) -> Result<WimProfileSource, InvalidInput> {
        match (self.profile_source, site) {
            (ProfileSource::Class, _) => Ok(WimProfileSource::Class),
            (ProfileSource::Measured, Some(site)) => {
                WimProfileSource::of_site("profile_source", Some(ProfileSource::Measured), site)
            }
            (ProfileSource::Measured, None) => Err(InvalidInput::new(
                "profile_source",
                "`measured` needs site_id naming a site with a measured_profile",
            )),
        }
    }
}

pub use crate::store::{JobError, JobProgress, JobStatus};

/// A calibration job (`GET /v1/calibrations/{id}`). Lists leave `result` out.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"id": "cal_3f2a9c0d1b7e4a5f6c80", "status": "running", "progress": {"done": 20, "total": 50},
    "request": {"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40.0, "profiles": 50, "seed": 1,
        "method": "moving-mass", "site": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25}, "track": {}},
    "attempts": 1, "created_at": "2026-12-14T03:00:00.000Z", "updated_at": "2026-12-14T03:00:00.020Z",
    "started_at": "2026-12-14T03:00:00.010Z"}))]
pub struct CalibrationJob {
    #[schema(example = "cal_3f2a9c0d1b7e4a5f6c80")]
    pub id: String,
    pub status: JobStatus,
    pub progress: JobProgress,
    pub request: NormalizedCalibration,
    /// The calibration, once `succeeded`: a single-speed calibration, or for a `speeds_mps`
    /// request the band document (`speeds_mps`, `by_speed`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<CalibrationDocument>,
    /// Why, once `failed`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<JobError>,
    /// Times a worker has taken the job up (more than 1 after a restart).
    pub attempts: i64,
    /// RFC 3339, UTC.
    pub created_at: String,
    pub updated_at: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_at: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished_at: Option<String>,
}

/// `202`/`200` answer to `POST /v1/calibrations`.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"id": "cal_3f2a9c0d1b7e4a5f6c80", "status": "queued"}))]
pub struct JobAccepted {
    pub id: String,
    pub status: JobStatus,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct CalibrationList {
    pub items: Vec<CalibrationJob>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "c12")]
    pub next_cursor: Option<String>,
}

/// A study job (`GET /v1/studies/{id}`, docs/service.md "Studies"). Lists leave `result` out.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct StudyJob {
    #[schema(example = "std_3f2a9c0d1b7e4a5f8c80d1e2f3a4b5c6")]
    pub id: String,
    pub status: JobStatus,
    pub progress: JobProgress,
    /// The request with every default filled in (what the job runs).
    pub request: StudyRequest,
    /// The report, once `succeeded`, tagged with the request's `kind`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<StudyReport>,
    /// Why, once `failed`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<JobError>,
    /// Times a worker has taken the job up (more than 1 after a restart).
    pub attempts: i64,
    /// RFC 3339, UTC.
    pub created_at: String,
    pub updated_at: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_at: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished_at: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct StudyList {
    pub items: Vec<StudyJob>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "c12")]
    pub next_cursor: Option<String>,
}

/// `POST /v1/simulations`.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profile": {"track_class": 7, "seed": 3}, "noise_n": 200.0}))]
pub struct SimulationRequest {
    /// A preset name or a catalogue id; give this or `train`.
    #[serde(default)]
    #[schema(example = "alfa-pendular")]
    pub vehicle: Option<String>,
    /// A whole train (docs/interface.md "Train file"): vehicles in running order, each a preset
    /// name, a catalogue id or a vehicle object, with its loads and gap, and the direction; give
    /// this or `vehicle`. Its loads are in the file: not with `axle_loads_n` or `wheel_loads_n`.
    #[serde(default)]
    pub train: Option<TrainDocument>,
    #[schema(example = 40.0, exclusive_minimum = 0.0)]
    pub speed_mps: f64,
    pub profile: ProfileInput,
    /// Static axle loads, one per axle (N); at most one of this and `wheel_loads_n`.
    #[serde(default)]
    pub axle_loads_n: Option<Vec<f64>>,
    /// Static wheel loads, left then right, axle by axle (N).
    #[serde(default)]
    pub wheel_loads_n: Option<Vec<f64>>,
    /// Omitted: docs/interface.md's default site. Not with `site_id`.
    #[serde(default)]
    pub site: Option<SiteInput>,
    /// Omitted: the paper's track. Not with `site_id`.
    #[serde(default)]
    pub track: Option<TrackInput>,
    /// Logger sample rate, 100 to 100,000 Hz (default 5000). Not with `site_id`.
    #[serde(default)]
    #[schema(example = 5000.0, minimum = 100.0, maximum = 100000.0)]
    pub sample_rate_hz: Option<f64>,
    /// A stored site (`site_…`) whose track, layout and sample rate the simulation takes.
    #[serde(default)]
    #[schema(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    pub site_id: Option<String>,
    /// σ of Gaussian noise added to each sample (N, default 0).
    #[serde(default)]
    #[schema(example = 200.0, minimum = 0.0, maximum = 1000000.0)]
    pub noise_n: Option<f64>,
    /// Seed of the noise (default 0), at most 2^53 − 1.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 9007199254740991_u64)]
    pub noise_seed: Option<u64>,
    /// What the site's logger adds to the raw signals after the gauge noise (docs/signals.md
    /// "Records with a logger's artefacts"); the passage's readings and loads stay the clean
    /// truth, its `signals` carry the artefacts and `logger` echoes them with their seed.
    #[serde(default)]
    pub logger: Option<LoggerArtefacts>,
    /// What the rail stands on (docs/interface.md "Discrete support"): `continuous` (default,
    /// the frequency–wavenumber engine) or `discrete` (sleepers: the time-domain engine of
    /// docs/model.md §11; a lumped site whose sleeper spacing is the track's).
    #[serde(default)]
    pub support: Option<Support>,
    /// The wheel–rail contact on discrete support: `hertz` (default there; may lose contact) or
    /// `linear`. Continuous support is linear: `hertz` there is a 422 naming `contact`.
    #[serde(default)]
    pub contact: Option<ContactLaw>,
    /// The vehicle's wheel flats (docs/interface.md "Wheel flats"): discrete support and hertz
    /// contact only; a train's are in its vehicles (`train.vehicles[k].flats`).
    #[serde(default)]
    pub flats: Option<Vec<FlatInput>>,
}

/// A stored synthetic passage: the `simulate` output plus `id`.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct StoredSimulation {
    #[schema(example = "sim_0c1d2e3f4a5b6c7d8e9f")]
    pub id: String,
    /// The site whose track, layout and sample rate it was simulated with, if named.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site_id: Option<String>,
    #[serde(flatten)]
    pub passage: Passage,
}

/// `POST /v1/estimates`. Give the passage inline (`passage`) or by the id of a stored simulation
/// (`simulation_id`), not both; and the calibration by `calibration_id`, or leave it out and give
/// `site_id` and the train type (`vehicle`) to use the site's calibration that covers the
/// passage's speed (docs/service.md "Picking the site's calibration").
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"calibration_id": "cal_3f2a9c0d1b7e4a5f6c80",
    "passage": {"speed_mps": 40.0, "pair_readings_n": [[131000.0, 129500.0, 130400.0, 128900.0, 130800.0, 129700.0]],
        "unsprung_mass_kg": [1711.0]},
    "estimator": "coherent", "confidence": 0.95}))]
pub struct EstimateRequest {
    /// A succeeded calibration; required unless `site_id` is given (then the site's
    /// calibration of the train type that covers the passage's speed is used).
    #[serde(default)]
    #[schema(example = "cal_3f2a9c0d1b7e4a5f6c80")]
    pub calibration_id: Option<String>,
    /// A `simulate` output (readings) or raw signals `{sample_rate_hz, pairs}`; a `vehicle`
    /// in it (a `simulate` output's) names its train type, which a `vehicle`-method
    /// calibration must match.
    #[serde(default)]
    #[schema(value_type = Option<PassageInput>)]
    pub passage: Option<PassageDocument>,
    /// The passage's train type (a preset name or catalogue id, as calibrations take it): a
    /// `vehicle`-method calibration must be of it, and without `calibration_id` it picks the
    /// site's calibration. Default: the passage's or stored simulation's own `vehicle`.
    #[serde(default)]
    #[schema(example = "alfa-pendular")]
    pub vehicle: Option<String>,
    /// A stored simulation to use as the passage.
    #[serde(default)]
    #[schema(example = "sim_0c1d2e3f4a5b6c7d8e9f")]
    pub simulation_id: Option<String>,
    /// Default `coherent`.
    #[serde(default)]
    pub estimator: Option<Estimator>,
    /// Strictly between 0 and 1 (default 0.95).
    #[serde(default)]
    #[schema(example = 0.95, exclusive_minimum = 0.0, exclusive_maximum = 1.0)]
    pub confidence: Option<f64>,
    /// σ_m, the per-reading gauge noise (N), 0 to 1e6; default: from raw signals' quiet parts,
    /// or 0.
    #[serde(default)]
    #[schema(minimum = 0.0, maximum = 1e6)]
    pub noise_n: Option<f64>,
    /// EN 15528 line category (`A`–`E`, or with a mass-per-metre class such as `D4`): each axle is
    /// checked against the letter's limit. A single vehicle's mass per metre is not checked (a
    /// train's is), and a class with the digit says so in a warning.
    #[serde(default)]
    pub line_category: Option<LineClass>,
    /// Two-rail sites: the wheel-load ratio Q_max/Q_min (> 1) beyond which a wheelset, running
    /// gear or vehicle is flagged as badly loaded (default 1.25, docs/model.md §9).
    #[serde(default)]
    #[schema(example = 1.25, exclusive_minimum = 1.0)]
    pub wheel_load_ratio_limit: Option<f64>,
    /// The site the passage was measured at (`site_…`): the calibration must have been made for
    /// its track and layout, else the request is refused naming `calibration_id`.
    #[serde(default)]
    #[schema(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    pub site_id: Option<String>,
}

/// A stored estimate: the `estimate` output plus `id` and what it was computed from.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct StoredEstimate {
    #[schema(example = "est_5e6f7a8b9c0d1e2f3a4b")]
    pub id: String,
    /// The calibration used: the one given, or the one picked from the site's.
    #[schema(example = "cal_3f2a9c0d1b7e4a5f6c80")]
    pub calibration_id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation_id: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site_id: Option<String>,
    pub created_at: String,
    #[serde(flatten)]
    pub estimate: Estimate,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct EstimateList {
    /// Each exactly as its `POST` returned it.
    pub items: Vec<StoredEstimate>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "c12")]
    pub next_cursor: Option<String>,
}

/// A stored site (`POST /v1/sites`): its checked document plus `id`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"id": "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9", "name": "Pinhal Novo km 12.4", "track_class": 7,
    "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25}, "sample_rate_hz": 5000.0}))]
pub struct StoredSite {
    #[schema(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    pub id: String,
    #[serde(flatten)]
    pub site: SiteDocument,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SiteList {
    /// Each exactly as its `POST` returned it, measured profile included.
    pub items: Vec<StoredSite>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "c12")]
    pub next_cursor: Option<String>,
}

// --- trains --------------------------------------------------------------------------------------

/// `POST /v1/trains` with a JSON body: exactly one of `signals` (a raw record), `passage` (a
/// train passage, as `simulate --train` prints it, or raw signals) or `simulation_id`; the
/// calibrations by `calibration_ids`, or leave them out and give `site_id` to choose from the
/// site's succeeded calibrations (docs/service.md "Trains").
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"site_id": "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9",
    "signals": {"sample_rate_hz": 5000.0, "pairs": [{"x_m": 25.3, "load_n": [0.0, 1.5, 3.2]}]},
    "line_category": "D4"}))]
pub struct TrainRequest {
    /// The site the train was weighed at (`site_…`): its calibrations are the ones chosen from
    /// when `calibration_ids` is left out, and named calibrations must have been made for it.
    #[serde(default)]
    #[schema(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    pub site_id: Option<String>,
    /// Succeeded calibrations to choose from, vehicle by vehicle (1 to 256).
    #[serde(default)]
    #[schema(min_items = 1, max_items = 256)]
    pub calibration_ids: Option<Vec<String>>,
    /// A raw record: `{sample_rate_hz, pairs: [{x_m, gap_m?, load_n}]}`.
    #[serde(default)]
    pub signals: Option<Signals>,
    /// A train passage (`simulate --train`'s output, or its readings) or raw signals.
    #[serde(default)]
    pub passage: Option<TrainInput>,
    /// A stored simulation (`sim_…`) to weigh.
    #[serde(default)]
    #[schema(example = "sim_0c1d2e3f4a5b6c7d8e9f")]
    pub simulation_id: Option<String>,
    /// Default `coherent`.
    #[serde(default)]
    pub estimator: Option<Estimator>,
    /// Strictly between 0 and 1 (default 0.95).
    #[serde(default)]
    #[schema(example = 0.95, exclusive_minimum = 0.0, exclusive_maximum = 1.0)]
    pub confidence: Option<f64>,
    /// σ_m, the per-reading gauge noise (N), 0 to 1e6; default: from raw signals' quiet parts,
    /// or 0.
    #[serde(default)]
    #[schema(minimum = 0.0, maximum = 1e6)]
    pub noise_n: Option<f64>,
    /// EN 15528 line category: `A`–`E` checks axle loads; with the mass-per-metre digit (`D4`)
    /// each vehicle's mass per metre too.
    #[serde(default)]
    pub line_category: Option<LineClass>,
    /// Two-rail sites: the wheel-load ratio Q_max/Q_min (> 1) beyond which a wheelset, running
    /// gear or vehicle is flagged as badly loaded (default 1.25, docs/model.md §9).
    #[serde(default)]
    #[schema(example = 1.25, exclusive_minimum = 1.0)]
    pub wheel_load_ratio_limit: Option<f64>,
    /// A raw record: the travel (m) of quiet record beyond the train's first and last pulse for
    /// it to be complete, 0 to 1000 (default 20; docs/signals.md "Incomplete trains").
    #[serde(default)]
    #[schema(example = 20.0, minimum = 0.0, maximum = 1000.0)]
    pub quiet_m: Option<f64>,
    /// The vehicles' tags in running order, as a tag reader gives them (null: a vehicle without
    /// one); one per vehicle of the train. A reference vehicle with a tag matches only the vehicle
    /// of that tag (docs/service.md "Reference vehicles and drift").
    #[serde(default)]
    #[schema(example = json!(["RW-TEST-1", null, null]), max_items = 1000)]
    pub vehicle_tags: Option<Vec<Option<String>>>,
    /// When the train passed the site (RFC 3339); default the time it is stored. The drift
    /// monitor orders reference passages by it.
    #[serde(default)]
    #[schema(example = "2026-12-23T08:15:00Z")]
    pub recorded_at: Option<String>,
}

/// A logger's CSV file as a `text/csv` body (docs/signals.md "Logger CSV"): `t_s`, then
/// one column per gauge pair of the site, in newtons or in the unit each column's name ends with
/// (`pair_0@25.3m [kN]`: `[N]` or `[kN]`); sent as the body's bytes.
#[derive(ToSchema)]
#[schema(value_type = String, format = Binary)]
pub struct LoggerCsv(#[allow(dead_code)] String);

/// The query of `POST /v1/trains` (docs/service.md "Trains"): with a `text/csv` body, the
/// weighing's parameters; with a JSON body none of them (they go in the body). Read strictly
/// (`crate::extract::parse_query`): each value as text, turned into what it means by
/// [`TrainQuery::options`], so that a refusal names the parameter.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct TrainQuery {
    /// With a CSV body: the site whose layout gives the pairs' positions (required); its
    /// calibrations are chosen from unless `calibration_ids` is given.
    #[param(example = "site_9a8b7c6d5e4f40a1b2c3d4e5f6a7b8c9")]
    pub site_id: Option<String>,
    /// With a CSV body: calibrations to choose from, comma-separated.
    #[param(example = "cal_3f2a9c0d1b7e4a5f6c80,cal_4a3b2c1d0e9f8a7b6c51")]
    pub calibration_ids: Option<String>,
    /// With a CSV body: default `coherent`.
    #[param(value_type = Option<Estimator>)]
    pub estimator: Option<String>,
    /// With a CSV body: strictly between 0 and 1 (default 0.95).
    #[param(value_type = Option<f64>)]
    pub confidence: Option<String>,
    /// With a CSV body: σ_m (N), 0 to 1e6.
    #[param(value_type = Option<f64>, minimum = 0.0, maximum = 1e6)]
    pub noise_n: Option<String>,
    /// With a CSV body: the EN 15528 line category.
    #[param(value_type = Option<LineClass>)]
    pub line_category: Option<String>,
    /// With a CSV body: the wheel-load ratio limit (> 1, default 1.25).
    #[param(value_type = Option<f64>)]
    pub wheel_load_ratio_limit: Option<String>,
    /// With a CSV body: the quiet travel beyond the train for it to be complete (m, 0 to 1000,
    /// default 20).
    #[param(value_type = Option<f64>)]
    pub quiet_m: Option<String>,
    /// With a CSV body: the vehicles' tags in running order, comma-separated, empty for a vehicle
    /// without one (`RW-TEST-1,,`).
    #[param(example = "RW-TEST-1,,")]
    pub vehicle_tags: Option<String>,
    /// With a CSV body: when the train passed the site (RFC 3339); default the time it is stored.
    #[param(example = "2026-12-23T08:15:00Z")]
    pub recorded_at: Option<String>,
}

impl EstimateRequest {
    /// The weighing options it gives (docs/interface.md "Weighing options").
    pub fn weighing(&self) -> WeighingOptions {
        WeighingOptions {
            estimator: self.estimator,
            confidence: self.confidence,
            noise_n: self.noise_n,
            line_category: self.line_category,
            wheel_load_ratio_limit: self.wheel_load_ratio_limit,
            quiet_m: None,
        }
    }
}

impl TrainRequest {
    /// The weighing options it gives, resolved (defaults, ranges).
    pub fn options(&self) -> Result<EstimateOptions, ApiError> {
        Ok(WeighingOptions {
            estimator: self.estimator,
            confidence: self.confidence,
            noise_n: self.noise_n,
            line_category: self.line_category,
            wheel_load_ratio_limit: self.wheel_load_ratio_limit,
            quiet_m: self.quiet_m,
        }
        .resolve()?)
    }
}

impl TrainQuery {
    /// The first weighing parameter given, if any.
    pub fn first_given(&self) -> Option<&'static str> {
        [
            ("site_id", self.site_id.is_some()),
            ("calibration_ids", self.calibration_ids.is_some()),
            ("estimator", self.estimator.is_some()),
            ("confidence", self.confidence.is_some()),
            ("noise_n", self.noise_n.is_some()),
            ("line_category", self.line_category.is_some()),
            (
                "wheel_load_ratio_limit",
                self.wheel_load_ratio_limit.is_some(),
            ),
            ("quiet_m", self.quiet_m.is_some()),
            ("vehicle_tags", self.vehicle_tags.is_some()),
            ("recorded_at", self.recorded_at.is_some()),
        ]
        .into_iter()
        .find_map(|(name, given)| given.then_some(name))
    }

    /// `?vehicle_tags=a,,b` as the JSON body's list: an empty item is a vehicle without a tag.
    pub fn vehicle_tags(&self) -> Option<Vec<Option<String>>> {
        self.vehicle_tags.as_ref().map(|s| {
            s.split(',')
                .map(|t| Some(t.trim().to_string()).filter(|t| !t.is_empty()))
                .collect()
        })
    }

    pub fn calibration_ids(&self) -> Option<Vec<String>> {
        self.calibration_ids.as_ref().map(|s| {
            s.split(',')
                .map(str::trim)
                .filter(|x| !x.is_empty())
                .map(String::from)
                .collect()
        })
    }

    /// The weighing's options; a value that does not read is a `400` naming its parameter (the
    /// ranges are the library's, a `422` as in a JSON body).
    pub fn options(&self) -> Result<EstimateOptions, ApiError> {
        use crate::extract::{query_number, query_word};
        Ok(WeighingOptions {
            estimator: query_word("estimator", self.estimator.as_deref())?,
            confidence: query_number(
                "confidence",
                self.confidence.as_deref(),
                "a number strictly between 0 and 1",
            )?,
            noise_n: query_number("noise_n", self.noise_n.as_deref(), "a number of newtons")?,
            line_category: query_word("line_category", self.line_category.as_deref())?,
            wheel_load_ratio_limit: query_number(
                "wheel_load_ratio_limit",
                self.wheel_load_ratio_limit.as_deref(),
                "a number greater than 1",
            )?,
            quiet_m: query_number(
                "quiet_m",
                self.quiet_m.as_deref(),
                "a travel in metres, 0 to 1000",
            )?,
        }
        .resolve()?)
    }
}

/// A stored train estimate: the `estimate` output of a train plus `id` and what it was computed
/// from. Each vehicle's `calibration` is an index into `calibration_ids`.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct StoredTrain {
    #[schema(example = "trn_5e6f7a8b9c0d4e1f8a2b3c4d5e6f7a8b")]
    pub id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site_id: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation_id: Option<String>,
    /// The calibrations the train chose from, in the order its vehicles' `calibration` indexes.
    pub calibration_ids: Vec<String>,
    pub created_at: String,
    /// When the train passed the site, as given (RFC 3339, UTC); absent when not given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded_at: Option<String>,
    /// The vehicles' tags in running order, as given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle_tags: Option<Vec<Option<String>>>,
    #[serde(flatten)]
    pub estimate: TrainEstimate,
}

impl StoredTrain {
    pub fn new(
        id: String,
        site_id: Option<String>,
        simulation_id: Option<String>,
        calibration_ids: Vec<String>,
        created_at: String,
        estimate: TrainEstimate,
    ) -> Self {
        Self {
            id,
            site_id,
            simulation_id,
            calibration_ids,
            created_at,
            recorded_at: None,
            vehicle_tags: None,
            estimate,
        }
    }
}

// --- reference vehicles and drift ------------------------------------------------------------------

/// `POST /v1/sites/{id}/references`: a vehicle of known axle loads that passes the site again
/// and again (docs/service.md "Reference vehicles and drift").
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"name": "test wagon 1", "vehicle": "freight-wagon",
    "axle_loads_n": [180000.0, 180500.0, 179800.0, 180200.0], "uncertainty_rel": 0.005, "tag": "RW-TEST-1"}))]
pub struct ReferenceRequest {
    /// 1 to 100 characters.
    #[schema(min_length = 1, max_length = 100)]
    pub name: String,
    /// Its vehicle type's name, as trains are identified by (a preset or a vehicle of the
    /// catalogue): a known type's axle count must be `axle_loads_n`'s.
    #[schema(example = "freight-wagon")]
    pub vehicle: String,
    /// Its static axle loads (N), running order, each above 0 and at most 1e7: measured on a
    /// static weighbridge. Their sum is the known total the passages are compared with.
    #[schema(min_items = 1, max_items = 64)]
    pub axle_loads_n: Vec<f64>,
    /// One standard uncertainty of the known loads, relative, 0 to 0.1 (default 0.005).
    #[serde(default)]
    #[schema(example = 0.005, minimum = 0.0, maximum = 0.1)]
    pub uncertainty_rel: Option<f64>,
    /// The tag a reader gives it (1 to 64 characters): it then matches only the vehicle of that
    /// tag; without one it matches every identified vehicle of its type.
    #[serde(default)]
    #[schema(example = "RW-TEST-1", min_length = 1, max_length = 64)]
    pub tag: Option<String>,
}

/// A stored reference vehicle.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct StoredReference {
    #[schema(example = "ref_0193f0c2a1b27c3d8e4f5a6b7c8d9e0f")]
    pub id: String,
    pub site_id: String,
    pub name: String,
    pub vehicle: String,
    pub axle_loads_n: Vec<f64>,
    /// The sum of its axle loads (N).
    pub known_n: f64,
    pub uncertainty_rel: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag: Option<String>,
    pub created_at: String,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ReferenceList {
    /// In the order they were made.
    pub items: Vec<StoredReference>,
}

/// One reference passage of a site's drift monitor.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct DriftPoint {
    /// The train it was weighed in (it may since have been deleted).
    pub train_id: String,
    /// The train's `recorded_at`, else the time it was stored (RFC 3339).
    pub at: String,
    pub reference_id: String,
    /// The vehicle's place in the train (0 = leading).
    pub position: i64,
    /// (estimate − known) / known, of the vehicle total.
    pub residual_rel: f64,
    /// (estimate − known) / σ, σ the estimate's (half-width / k) and the reference's
    /// (uncertainty_rel × known) combined.
    pub z: f64,
    /// The CUSUMs after this passage, in baseline standard deviations; null for a passage of a
    /// reference's baseline.
    pub cusum_high: Option<f64>,
    pub cusum_low: Option<f64>,
}

/// `GET /v1/sites/{id}/drift`: the site's drift monitor (docs/model.md §13).
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"status": "ok", "passages": 31, "baseline_passages": 20,
    "bias_rel": 0.0061, "bias_min_rel": -0.0045, "bias_max_rel": 0.0167,
    "cusum_k": 0.5, "cusum_h": 7.25, "series": []}))]
pub struct SiteDrift {
    pub status: railwim_wim::drift::DriftStatus,
    /// `drifting`: when the passage that tripped it passed (RFC 3339).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub since: Option<String>,
    /// Reference passages since the calibrations that cover them.
    pub passages: usize,
    /// Of them, those that made the references' baselines (20 each).
    pub baseline_passages: usize,
    /// The mean residual_rel of the passages, with its 95 % interval; null below two passages.
    pub bias_rel: Option<f64>,
    pub bias_min_rel: Option<f64>,
    pub bias_max_rel: Option<f64>,
    /// The CUSUM's reference value and decision interval (baseline standard deviations).
    pub cusum_k: f64,
    pub cusum_h: f64,
    /// The passages in the order they were recorded.
    pub series: Vec<DriftPoint>,
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct TrainList {
    /// Newest first, each exactly as its `POST` returned it.
    pub items: Vec<StoredTrain>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "c12")]
    pub next_cursor: Option<String>,
}
