//! The sleepers study (docs/validation.md "Sleepers"): on passages simulated with discrete support
//! (the time-domain engine, docs/model.md §11), how far a continuous-support calibration is off and
//! whether its interval still covers, beside a discrete-support calibration of the same profiles.
//!
//! For each vehicle, track class and speed: one calibration on each support (the same seed, so the
//! same profiles), then `passages` passages on the discrete track over profiles of other seeds,
//! each weighed with both calibrations from its clean pair readings. The run by hand is
//! `cargo run --release --example sleepers`; a small version runs in CI
//! (`tests/method/sleepers.rs`).

use rayon::prelude::*;
use serde::Serialize;

use crate::calibration::{
    Calibration, CalibrationMethod, CalibrationSpec, ContactLaw, EngineChoice, ProfileSource,
    Support, calibrate, calibrate_with_profiles,
};
use crate::discrete::{discrete_readings, discrete_track, start_forces};
use crate::estimate::{EstimateOptions, PassageInput, ReadingsPassage, estimate};
use crate::site::MeasuredProfile;
use crate::{WimError, no_progress};
use railwim_model::InvalidInput;
use railwim_model::discrete::DiscreteTrack;
use railwim_model::interaction::PassageSetup;
use railwim_model::site::{Site, SiteInput};
use railwim_model::track::{Track, TrackInput};
use railwim_model::train::Train;
use railwim_model::unevenness::{Profile, Spectrum, TrackClass, UniformStream};
use railwim_model::vehicle::{LoadedVehicle, Vehicle};

/// One cell of the study: a vehicle, a class and a speed.
#[derive(Debug, Clone)]
pub struct SleepersCase {
    pub vehicle: Vehicle,
    pub track_class: TrackClass,
    pub speed_mps: f64,
    pub profiles: u32,
    pub passages: u32,
}

/// How one calibration did on the case's discrete passages.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationScore {
    pub support: Support,
    /// Axles weighed, and how many of their 95 % intervals held the true load.
    pub axles: usize,
    pub covered: usize,
    /// Mean of (estimate − truth)/truth over the axles.
    pub bias_rel: f64,
    /// Mean half-width of the interval over the truth.
    pub half_width_rel: f64,
}

impl CalibrationScore {
    pub fn coverage(&self) -> f64 {
        self.covered as f64 / self.axles.max(1) as f64
    }
}

/// A case's result: the crib bias (the discrete calibration's mean reading over the continuous
/// one's, per axle, averaged) and each calibration's score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SleepersRow {
    pub vehicle: String,
    pub track_class: u8,
    pub speed_mps: f64,
    pub crib_bias_rel: f64,
    pub continuous: CalibrationScore,
    pub discrete: CalibrationScore,
}

/// The passages' profiles are seeds 1000 + i of the class; the calibrations use seed 0.
pub const PASSAGE_SEED: u64 = 1000;

/// A site calibration's record in the site case: every 0.25 m, 500 m either side of the site
/// with a measurement error of 0.1 mm per sample (the recording car's, docs/validation.md "Site
/// calibration").
pub const SITE_RECORD_MARGIN_M: f64 = 500.0;
pub const SITE_RECORD_ERROR_M: f64 = 1e-4;

/// The site case: `passages` sites, each with its own rail (profile `PASSAGE_SEED + i` of the
/// class), recorded with error; at each a site calibration on each support from that record
/// (`profiles` draws), and the one passage over the real rail on the discrete track, weighed with
/// both. The crib bias is the two site calibrations' mean difference.
pub fn run_site_case(case: &SleepersCase) -> Result<SleepersRow, WimError> {
    let passages = DiscretePassages::new(case)?;
    let site_input = SiteInput::default();
    let truth = passages.vehicle.axle_loads();
    let spectrum = &passages.spectrum;
    let per_site: Result<Vec<_>, WimError> = (0..u64::from(case.passages))
        .into_par_iter()
        .map(|i| {
            let rail = spectrum.profile(PASSAGE_SEED + i, 0);
            let record = site_record(&rail, &site_input, i);
            let source = ProfileSource::Measured {
                profile: record,
                track_class: Some(case.track_class),
            };
            let cal = |support| {
                let spec = CalibrationSpec {
                    engine: EngineChoice {
                        support,
                        contact: (support == Support::Discrete).then_some(ContactLaw::Hertz),
                    },
                    ..class_spec(case, Support::Continuous)
                };
                calibrate_with_profiles(&spec, &source, &no_progress)
            };
            let (c, d) = (cal(Support::Continuous)?, cal(Support::Discrete)?);
            Ok((c, d, passages.readings(&rail)?))
        })
        .collect();
    let per_site = per_site?;
    let mut scores = [Vec::new(), Vec::new()];
    let mut bias = 0.0;
    for (c, d, readings) in &per_site {
        for (k, cal) in [c, d].into_iter().enumerate() {
            scores[k].push(score(
                cal,
                std::slice::from_ref(readings),
                &truth,
                case.speed_mps,
            )?);
        }
        bias += d
            .mean_n
            .iter()
            .zip(&c.mean_n)
            .zip(&truth)
            .map(|((a, b), q)| (a - b) / q)
            .sum::<f64>()
            / truth.len() as f64;
    }
    let [cs, ds] = scores;
    Ok(SleepersRow {
        vehicle: case.vehicle.name.clone(),
        track_class: case.track_class.get(),
        speed_mps: case.speed_mps,
        crib_bias_rel: bias / per_site.len().max(1) as f64,
        continuous: pooled(Support::Continuous, &cs),
        discrete: pooled(Support::Discrete, &ds),
    })
}

/// The site's record of its rail: every 0.25 m, [`SITE_RECORD_MARGIN_M`] either side, white
/// error of [`SITE_RECORD_ERROR_M`] from stream `index` of seed 7.
fn site_record(rail: &Profile, site: &SiteInput, index: u64) -> MeasuredProfile {
    let spacing = 0.25;
    let start = site.start_m - SITE_RECORD_MARGIN_M;
    let end = site.start_m + f64::from(site.pairs) * site.sleeper_spacing_m + SITE_RECORD_MARGIN_M;
    let n = ((end - start) / spacing).ceil() as usize + 1;
    let mut noise = UniformStream::new(7, index);
    MeasuredProfile {
        spacing_m: spacing,
        unevenness_m: (0..n)
            .map(|k| {
                rail.at(start + k as f64 * spacing) + SITE_RECORD_ERROR_M * noise.next_normal()
            })
            .collect(),
        start_m: start,
        std_error_m: SITE_RECORD_ERROR_M,
        min_wavelength_m: None,
    }
}

/// Scores of one calibration kind over many sites, pooled axle by axle.
fn pooled(support: Support, scores: &[CalibrationScore]) -> CalibrationScore {
    let axles: usize = scores.iter().map(|s| s.axles).sum();
    let n = axles.max(1) as f64;
    CalibrationScore {
        support,
        axles,
        covered: scores.iter().map(|s| s.covered).sum(),
        bias_rel: scores
            .iter()
            .map(|s| s.bias_rel * s.axles as f64)
            .sum::<f64>()
            / n,
        half_width_rel: scores
            .iter()
            .map(|s| s.half_width_rel * s.axles as f64)
            .sum::<f64>()
            / n,
    }
}

/// The case's class calibration request on `support`.
fn class_spec(case: &SleepersCase, support: Support) -> CalibrationSpec {
    CalibrationSpec {
        vehicle: case.vehicle.clone(),
        axle_loads_n: None,
        track_class: case.track_class,
        speed_mps: case.speed_mps,
        profiles: case.profiles,
        seed: 0,
        method: CalibrationMethod::Vehicle,
        site: SiteInput::default(),
        track: TrackInput::default(),
        engine: EngineChoice {
            support,
            contact: (support == Support::Discrete).then_some(ContactLaw::Hertz),
        },
    }
}

/// Runs one case on the default track and site.
pub fn run_case(case: &SleepersCase) -> Result<SleepersRow, WimError> {
    let continuous = calibrate(&class_spec(case, Support::Continuous), &no_progress)?;
    let discrete = calibrate(&class_spec(case, Support::Discrete), &no_progress)?;
    let passages = discrete_passages(case)?;
    let truth = LoadedVehicle::new(case.vehicle.clone()).axle_loads();
    let score = |cal: &Calibration| score(cal, &passages, &truth, case.speed_mps);
    let crib_bias_rel = discrete
        .mean_n
        .iter()
        .zip(&continuous.mean_n)
        .zip(&truth)
        .map(|((d, c), q)| (d - c) / q)
        .sum::<f64>()
        / truth.len() as f64;
    Ok(SleepersRow {
        vehicle: case.vehicle.name.clone(),
        track_class: case.track_class.get(),
        speed_mps: case.speed_mps,
        crib_bias_rel,
        continuous: score(&continuous)?,
        discrete: score(&discrete)?,
    })
}

/// The case's passages on the discrete track (the default track and site, Hertz contact): what
/// every passage of the case shares.
struct DiscretePassages {
    speed_mps: f64,
    site: Site,
    track: DiscreteTrack,
    vehicle: LoadedVehicle,
    train: Train,
    spectrum: Spectrum,
    /// The continuous set-up the vehicles start from.
    setup: PassageSetup,
}

impl DiscretePassages {
    fn new(case: &SleepersCase) -> Result<Self, InvalidInput> {
        let input = TrackInput::default();
        let continuous = Track::from_input(&input)?;
        let site = Site::from_input(&SiteInput::default())?;
        let track = discrete_track(&input, &continuous, &site, case.speed_mps)?;
        let vehicle = LoadedVehicle::new(case.vehicle.clone());
        let spectrum = Spectrum::of_class(case.track_class);
        let setup = PassageSetup::new(
            &continuous,
            &vehicle,
            case.speed_mps,
            &spectrum.wavenumbers,
            site.gap_m,
            false,
        )?;
        Ok(Self {
            speed_mps: case.speed_mps,
            site,
            track,
            train: Train::single(vehicle.clone()),
            vehicle,
            spectrum,
            setup,
        })
    }

    /// The pair readings per axle of the passage over `profile` (on the class's wavenumbers).
    fn readings(&self, profile: &Profile) -> Result<Vec<Vec<f64>>, InvalidInput> {
        let start = start_forces(&self.setup, &profile.phasors());
        discrete_readings(
            &self.track,
            (&self.site, &self.train),
            self.speed_mps,
            profile,
            &start,
            EngineChoice {
                support: Support::Discrete,
                contact: Some(ContactLaw::Hertz),
            },
        )
    }
}

/// The case's passages on the discrete track: each one's pair readings per axle.
fn discrete_passages(case: &SleepersCase) -> Result<Vec<Vec<Vec<f64>>>, InvalidInput> {
    let passages = DiscretePassages::new(case)?;
    (0..u64::from(case.passages))
        .into_par_iter()
        .map(|i| passages.readings(&passages.spectrum.profile(PASSAGE_SEED + i, 0)))
        .collect()
}

/// A calibration's coverage, bias and half-width over the passages' axles.
fn score(
    cal: &Calibration,
    passages: &[Vec<Vec<f64>>],
    truth: &[f64],
    speed_mps: f64,
) -> Result<CalibrationScore, InvalidInput> {
    let (mut axles, mut covered, mut bias, mut half) = (0, 0, 0.0, 0.0);
    for readings in passages {
        let passage = PassageInput::Readings(ReadingsPassage {
            speed_mps,
            pair_readings_n: readings.clone(),
            unsprung_mass_kg: None,
            rails: None,
        });
        let e = estimate(cal, &passage, EstimateOptions::default())?;
        for (a, &q) in e.axles.iter().zip(truth) {
            axles += 1;
            covered += usize::from(a.min_n <= q && q <= a.max_n);
            bias += (a.estimate_n - q) / q;
            half += 0.5 * (a.max_n - a.min_n) / q;
        }
    }
    let n = axles.max(1) as f64;
    Ok(CalibrationScore {
        support: cal.support,
        axles,
        covered,
        bias_rel: bias / n,
        half_width_rel: half / n,
    })
}
