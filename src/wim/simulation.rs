//! A synthetic passage: a vehicle over the site on a profile (docs/model.md §5–6), as `simulate`
//! prints it and `POST /v1/simulations` stores it.

use num_complex::Complex64 as C;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::stats::mean;
use super::unrecorded_generator;
use crate::model::InvalidInput;
use crate::model::interaction::PassageSetup;
use crate::model::site::{ReadingModel, SignalOptions, Site, SiteInput, pair_signals};
use crate::model::track::{Track, TrackInput};
use crate::model::unevenness::{GENERATOR, Profile, ProfileInput};
use crate::model::vehicle::{LoadedVehicle, Vehicle};

/// The contact force is reported every 5 cm over the site and 10 m either side.
pub const CONTACT_FORCE_STEP_M: f64 = 0.05;
pub const CONTACT_FORCE_MARGIN_M: f64 = 10.0;
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 5000.0;

/// What to simulate; the vehicle is already resolved (preset or catalogue entry).
#[derive(Debug, Clone)]
pub struct SimulationSpec {
    pub vehicle: Vehicle,
    pub axle_loads_n: Option<Vec<f64>>,
    pub wheel_loads_n: Option<Vec<f64>>,
    pub speed_mps: f64,
    pub profile: ProfileInput,
    pub site: SiteInput,
    pub track: TrackInput,
    pub sample_rate_hz: f64,
    pub noise_n: f64,
    pub noise_seed: u64,
}

/// Each axle's wheel–rail force P_j when that axle stands at x_m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ContactForce {
    pub x_m: Vec<f64>,
    /// force_n[axle][i] (N).
    pub force_n: Vec<Vec<f64>>,
}

/// One gauge pair's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PairSignal {
    /// Centre of the pair along the line (m).
    #[schema(example = 25.3)]
    pub x_m: f64,
    /// Distance between its two shear sections (m).
    #[serde(default = "default_gap")]
    #[schema(example = 0.25)]
    pub gap_m: f64,
    /// The pair signal V(x_a) − V(x_b) + ∫q dx, sample by sample (N).
    pub load_n: Vec<f64>,
}

fn default_gap() -> f64 {
    SiteInput::default().gap_m
}

/// Raw pair signals: what a site's logger records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Signals {
    #[schema(example = 5000.0)]
    pub sample_rate_hz: f64,
    /// Time of the first sample (s); informative only.
    #[serde(default)]
    pub t0_s: f64,
    pub pairs: Vec<PairSignal>,
}

/// A passage (docs/interface.md `simulate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Passage {
    #[schema(example = 40.0)]
    pub speed_mps: f64,
    #[schema(example = "alfa-pendular")]
    pub vehicle: String,
    /// The random streams' generator of the synthetic profile and the gauge noise
    /// (`model::unevenness::GENERATOR`): a seed means the same profile and noise only for the same
    /// generator. "unrecorded" in simulations stored before it was recorded.
    #[serde(default = "unrecorded_generator")]
    #[schema(example = "chacha8-rand_distr0.6")]
    pub generator: String,
    /// M_r per axle (kg).
    pub unsprung_mass_kg: Vec<f64>,
    /// The static axle loads simulated (N): the truth an estimate is judged against.
    pub static_axle_loads_n: Vec<f64>,
    /// Axle positions from the leading axle (m).
    pub axle_positions_m: Vec<f64>,
    pub contact_force: ContactForce,
    /// reading[axle][pair] (N): the pair signal when the wheel stands at the pair's centre.
    pub pair_readings_n: Vec<Vec<f64>>,
    /// P_dyn,w per axle: the mean of its readings (N).
    pub p_dyn_n: Vec<f64>,
    pub signals: Signals,
    pub critical_speed_mps: f64,
    pub warnings: Vec<String>,
}

/// Simulates a passage (docs/model.md §5–6).
pub fn simulate(spec: &SimulationSpec) -> Result<Passage, InvalidInput> {
    let track = Track::from_input(&spec.track).map_err(|e| e.within("track"))?;
    let site = Site::from_input(&spec.site)?;
    let vehicle = LoadedVehicle::with_loads(
        spec.vehicle.clone(),
        spec.axle_loads_n.as_deref(),
        spec.wheel_loads_n.as_deref(),
    )?;
    let opts = SignalOptions {
        sample_rate_hz: spec.sample_rate_hz,
        noise_n: spec.noise_n,
        noise_seed: spec.noise_seed,
    };
    opts.validate()?;
    let profile = Profile::from_input(&spec.profile)?;
    let wavenumbers: Vec<f64> = profile
        .harmonics
        .iter()
        .map(|h| h.wavenumber_rad_m)
        .collect();
    let setup = PassageSetup::new(
        &track,
        &vehicle,
        spec.speed_mps,
        &wavenumbers,
        site.gap_m,
        true,
    )?;
    let phasors = setup.phasors(&profile)?;
    let readings = ReadingModel::new(&setup, &site);
    let pair_readings_n = readings.readings(&phasors);
    let p_dyn_n = pair_readings_n.iter().map(|r| mean(r)).collect();
    let signals = pair_signals(&setup, &site, &phasors, opts)?;
    let contact_force = contact_force_over_site(&setup, &site, &phasors);
    Ok(Passage {
        speed_mps: spec.speed_mps,
        vehicle: spec.vehicle.name.clone(),
        generator: GENERATOR.into(),
        unsprung_mass_kg: vehicle.def.unsprung_masses(),
        static_axle_loads_n: vehicle.axle_loads(),
        axle_positions_m: vehicle.def.axle_positions(),
        contact_force,
        pair_readings_n,
        p_dyn_n,
        signals: Signals {
            sample_rate_hz: signals.sample_rate_hz,
            t0_s: signals.t0_s,
            pairs: site
                .pair_x_m
                .iter()
                .zip(signals.load_n)
                .map(|(&x_m, load_n)| PairSignal {
                    x_m,
                    gap_m: site.gap_m,
                    load_n,
                })
                .collect(),
        },
        critical_speed_mps: track.critical_speed(),
        warnings: setup.warnings.clone(),
    })
}

/// P_j(x) on a uniform grid over the site ± 10 m, by phase rotation along the grid.
fn contact_force_over_site(setup: &PassageSetup, site: &Site, phasors: &[C]) -> ContactForce {
    let x0 = site.start_m - CONTACT_FORCE_MARGIN_M;
    let n = ((site.end_m - site.start_m + 2.0 * CONTACT_FORCE_MARGIN_M) / CONTACT_FORCE_STEP_M)
        .round() as usize
        + 1;
    let x_m: Vec<f64> = (0..n)
        .map(|i| x0 + i as f64 * CONTACT_FORCE_STEP_M)
        .collect();
    let force_n = (0..setup.axles())
        .map(|j| {
            let s = setup.axle_x_m[j];
            let mut out = vec![setup.static_loads_n[j]; n];
            for (h, c) in setup.harmonics.iter().zip(phasors) {
                // Re Σ cₙ P̂ₙ,j e^{i kₙ (x − s_j)}, rotating by e^{i kₙ Δx} along the grid.
                let mut z = c * h.force[j] * C::from_polar(1.0, h.wavenumber * (x0 - s));
                let rot = C::from_polar(1.0, h.wavenumber * CONTACT_FORCE_STEP_M);
                for o in out.iter_mut() {
                    *o += z.re;
                    z *= rot;
                }
            }
            out
        })
        .collect();
    ContactForce { x_m, force_n }
}
