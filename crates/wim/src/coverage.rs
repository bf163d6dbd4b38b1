//! The coverage study (docs/model.md §7.3): whether an estimator's intervals really contain the static
//! load as often as they claim. One calibration, then many synthetic passages of the train type
//! on fresh profiles of the class with random static loads, each estimated with each estimator.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::calibration::{CalibrationMethod, CalibrationModel, CalibrationSpec, calibrate};
use super::estimate::passage::{RailReadingList, RailReadings};
use super::estimate::{
    Estimate, EstimateOptions, Estimator, PassageInput, ReadingsPassage, estimate,
};
use super::{WimError, no_progress};
use railwim_model::InvalidInput;
use railwim_model::rails::Rail;
use railwim_model::site::ReadingModel;
use railwim_model::train::{Direction, Train};
use railwim_model::unevenness::UniformStream;
use railwim_model::vehicle::LoadedVehicle;

/// Trial profiles are drawn from this stream index on, so they never repeat a calibration's
/// (whose indices stay below `MAX_PROFILES`).
pub const TRIAL_STREAM_OFFSET: u64 = 1 << 40;
/// Stream offset of the random static loads and reading noise of the trials.
pub const LOAD_STREAM_OFFSET: u64 = 1 << 41;

/// The most trials a coverage study runs.
pub const MAX_TRIALS: u32 = 100_000;

#[derive(Debug, Clone)]
pub struct CoverageSpec {
    pub calibration: CalibrationSpec,
    pub trials: u32,
    pub seed: u64,
    /// Static axle loads are drawn uniformly in [lo, hi] × the train type's (or the given) loads.
    pub load_range: (f64, f64),
    /// Gauge noise per reading σ_m (N), added to the synthetic readings and told to the estimator.
    pub noise_n: f64,
    pub confidence: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct EstimatorCoverage {
    pub estimator: Estimator,
    /// Fraction of axle intervals that contain the true static axle load.
    pub axle_coverage: f64,
    /// Fraction of vehicle intervals that contain the true vehicle load.
    pub vehicle_coverage: f64,
    /// Mean axle interval width as a percentage of the true static axle load.
    pub mean_width_pct: f64,
    /// Mean vehicle interval width as a percentage of the true vehicle load.
    pub mean_vehicle_width_pct: f64,
    /// Mean (estimate − truth) / truth of the axles, in percent.
    pub mean_bias_pct: f64,
    pub axle_intervals: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct CoverageReport {
    pub vehicle: String,
    /// The random streams' generator of the calibration and trial profiles, loads and noise
    /// (`model::unevenness::GENERATOR`).
    #[serde(default = "super::unrecorded_generator")]
    pub generator: String,
    pub method: super::calibration::CalibrationMethod,
    pub track_class: u8,
    pub speed_mps: f64,
    pub calibration_profiles: u32,
    pub trials: u32,
    pub confidence: f64,
    pub load_range: [f64; 2],
    pub noise_n: f64,
    pub estimators: Vec<EstimatorCoverage>,
}

/// One trial of a coverage study: the true static axle loads and each axle's readings.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub truth: Vec<f64>,
    /// readings[axle][pair] (N).
    pub readings: Vec<Vec<f64>>,
}

/// Trial `t` of a study with `seed`: static loads drawn uniformly in `load_range` × `nominal`
/// (stream `LOAD_STREAM_OFFSET + t`), the train type's passage on profile
/// `TRIAL_STREAM_OFFSET + t` of the base's spectrum read at `site`'s pairs, plus gauge noise
/// `noise_n` per reading from the loads' stream.
pub fn draw_trial(
    base: &CalibrationModel,
    site: &railwim_model::site::Site,
    seed: u64,
    t: u64,
    load_range: (f64, f64),
    noise_n: f64,
) -> Result<Trial, InvalidInput> {
    let (lo, hi) = load_range;
    let nominal_loads = base.vehicle.axle_loads();
    let mut rng = UniformStream::new(seed, LOAD_STREAM_OFFSET + t);
    let truth: Vec<f64> = nominal_loads
        .iter()
        .map(|q| q * (lo + (hi - lo) * rng.next_f64()))
        .collect();
    let vehicle = LoadedVehicle::with_loads(base.vehicle.def.clone(), Some(&truth), None)?;
    let setup = base.setup.with_loads(&vehicle)?;
    let profile = base.spectrum.profile(seed, TRIAL_STREAM_OFFSET + t);
    let mut readings = ReadingModel::new(&setup, site).readings(&profile.phasors());
    if noise_n > 0.0 {
        for r in readings.iter_mut().flatten() {
            *r += noise_n * rng.next_normal();
        }
    }
    Ok(Trial { truth, readings })
}

/// How often `opts.estimator`'s intervals from `cal` contain the truth over `trials`, each a
/// readings passage at `speed_mps`.
pub fn estimator_coverage(
    cal: &super::calibration::Calibration,
    trials: &[Trial],
    speed_mps: f64,
    opts: EstimateOptions,
) -> Result<EstimatorCoverage, WimError> {
    let (mut hit, mut n, mut vhit, mut width, mut vwidth, mut bias) =
        (0usize, 0usize, 0usize, 0.0, 0.0, 0.0);
    for t in trials {
        let passage = PassageInput::Readings(ReadingsPassage {
            speed_mps,
            pair_readings_n: t.readings.clone(),
            unsprung_mass_kg: None,
            rails: None,
        });
        let e = estimate(cal, &passage, opts)?;
        for (a, q) in e.axles.iter().zip(&t.truth) {
            n += 1;
            if a.min_n <= *q && *q <= a.max_n {
                hit += 1;
            }
            width += (a.max_n - a.min_n) / q * 100.0;
            bias += (a.estimate_n - q) / q * 100.0;
        }
        let total: f64 = t.truth.iter().sum();
        if e.vehicle.min_n <= total && total <= e.vehicle.max_n {
            vhit += 1;
        }
        vwidth += (e.vehicle.max_n - e.vehicle.min_n) / total * 100.0;
    }
    let nt = trials.len() as f64;
    Ok(EstimatorCoverage {
        estimator: opts.estimator,
        axle_coverage: hit as f64 / n as f64,
        vehicle_coverage: vhit as f64 / nt,
        mean_width_pct: width / n as f64,
        mean_vehicle_width_pct: vwidth / nt,
        mean_bias_pct: bias / n as f64,
        axle_intervals: n,
    })
}

pub fn coverage(spec: &CoverageSpec) -> Result<CoverageReport, WimError> {
    let cs = &spec.calibration;
    if spec.trials == 0 || spec.trials > MAX_TRIALS {
        return Err(InvalidInput::new("trials", format!("must be 1 to {MAX_TRIALS}")).into());
    }
    let (lo, hi) = spec.load_range;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 3.0) {
        return Err(InvalidInput::new("load_range", "must satisfy 0 < lo ≤ hi ≤ 3").into());
    }
    let cal = calibrate(cs, &no_progress)?;

    // The train type's passage set-up at nominal loads (what a `vehicle` calibration builds);
    // each trial re-solves only the contact stiffness for its own loads.
    let base = CalibrationModel::new(&CalibrationSpec {
        method: CalibrationMethod::Vehicle,
        ..cs.clone()
    })?;
    let trials: Result<Vec<Trial>, InvalidInput> = (0..u64::from(spec.trials))
        .into_par_iter()
        .map(|t| draw_trial(&base, &base.site, spec.seed, t, (lo, hi), spec.noise_n))
        .collect();
    let trials = trials?;

    let mut estimators = Vec::new();
    for estimator in [Estimator::Coherent, Estimator::PaperEq7] {
        let opts = EstimateOptions {
            estimator,
            confidence: spec.confidence,
            noise_n: Some(spec.noise_n),
            line_category: None,
            ..EstimateOptions::default()
        };
        estimators.push(estimator_coverage(&cal, &trials, cs.speed_mps, opts)?);
    }
    Ok(CoverageReport {
        vehicle: cs.vehicle.name.clone(),
        generator: cal.generator.clone(),
        method: cs.method,
        track_class: cs.track_class.get(),
        speed_mps: cs.speed_mps,
        calibration_profiles: cs.profiles,
        trials: spec.trials,
        confidence: spec.confidence,
        load_range: [lo, hi],
        noise_n: spec.noise_n,
        estimators,
    })
}

/// Stream offset of a two-rail study's side-to-side offsets (one stream per trial): apart from
/// the loads' and the profiles'.
pub const OFFSET_STREAM_OFFSET: u64 = (1 << 41) + (1 << 39);

/// How a two-rail study's static side-to-side offsets ε = ΔQ/(Q_L + Q_R) are drawn, per axle:
/// the wheel loads are Q (1 ± ε)/2 of the calibration vehicle's axle loads Q.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SideOffset {
    /// ε uniform in [−s, s], independently per axle and trial.
    Uniform(f64),
    /// ε the same on every axle.
    Fixed(f64),
}

/// A two-rail coverage study (docs/validation.md "Two rails"): one calibration at a two-rail site
/// (`calibration.site.rails` = `both`), then passages of the calibration vehicle on fresh
/// profiles (r and c) with side-to-side offsets, each estimated per wheel (coherent).
#[derive(Debug, Clone)]
pub struct RailCoverageSpec {
    pub calibration: CalibrationSpec,
    pub trials: u32,
    pub seed: u64,
    pub offset: SideOffset,
    /// Gauge noise per reading σ_m (N), on each rail's readings, told to the estimator.
    pub noise_n: f64,
    pub confidence: f64,
}

/// What a two-rail study measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RailCoverageReport {
    pub trials: u32,
    pub axle_intervals: usize,
    /// Fraction of wheel intervals that contain the true static wheel load.
    pub wheel_coverage: f64,
    /// Fraction of axle intervals (from the axle fields) that contain the true axle load.
    pub axle_coverage: f64,
    /// Fraction of ΔQ intervals per wheelset that contain the true ΔQ; of the ratio's.
    pub difference_coverage: f64,
    pub ratio_coverage: f64,
    /// The same for the vehicle's ΔQ (summed over its wheelsets).
    pub vehicle_difference_coverage: f64,
    /// Mean half-width of a wheelset's ΔQ interval (N) and as % of the mean static wheel load.
    pub mean_difference_half_width_n: f64,
    pub mean_difference_half_width_pct: f64,
    /// Fraction of wheelset ΔQ intervals that exclude 0; of the vehicle's.
    pub difference_excludes_zero: f64,
    pub vehicle_difference_excludes_zero: f64,
}

/// Runs a two-rail study (the spec's doc).
pub fn rail_coverage(spec: &RailCoverageSpec) -> Result<RailCoverageReport, WimError> {
    let cs = &spec.calibration;
    if spec.trials == 0 || spec.trials > MAX_TRIALS {
        return Err(InvalidInput::new("trials", format!("must be 1 to {MAX_TRIALS}")).into());
    }
    let bound = match spec.offset {
        SideOffset::Uniform(s) | SideOffset::Fixed(s) => s,
    };
    if !(bound.is_finite() && bound.abs() < 1.0) {
        return Err(InvalidInput::new("offset", "must lie strictly between −1 and 1").into());
    }
    let cal = calibrate(cs, &no_progress)?;
    let base = CalibrationModel::new(&CalibrationSpec {
        method: CalibrationMethod::Vehicle,
        ..cs.clone()
    })?;
    let Some(rails) = &base.rails else {
        return Err(InvalidInput::new("site.rails", "must be `both` for a two-rail study").into());
    };
    let nominal = base.vehicle.axle_loads();
    let opts = EstimateOptions {
        estimator: Estimator::Coherent,
        confidence: spec.confidence,
        noise_n: Some(spec.noise_n),
        ..EstimateOptions::default()
    };
    let tallies: Result<Vec<RailTally>, WimError> = (0..u64::from(spec.trials))
        .into_par_iter()
        .map(|t| {
            let mut rng = UniformStream::new(spec.seed, OFFSET_STREAM_OFFSET + t);
            let wheels: Vec<[f64; 2]> = nominal
                .iter()
                .map(|q| {
                    let e = match spec.offset {
                        SideOffset::Uniform(s) => s * (2.0 * rng.next_f64() - 1.0),
                        SideOffset::Fixed(e) => e,
                    };
                    [0.5 * q * (1.0 + e), 0.5 * q * (1.0 - e)]
                })
                .collect();
            let flat: Vec<f64> = wheels.iter().flatten().copied().collect();
            let vehicle = LoadedVehicle::with_loads(cs.vehicle.clone(), None, Some(&flat))?;
            let train = Train::new(vec![(vehicle, 0.0)], Direction::Up)?;
            let setup = rails.setup.with_train_loads(&train)?;
            let index = TRIAL_STREAM_OFFSET + t;
            let mut phasors = base.phasors(spec.seed, index);
            phasors.extend(base.cross_level_phasors(spec.seed, index));
            let mut noise = UniformStream::new(spec.seed, LOAD_STREAM_OFFSET + t);
            let per_rail = Rail::BOTH.map(|r| {
                let mut x = ReadingModel::new(setup.rail(r), &base.site).readings(&phasors);
                if spec.noise_n > 0.0 {
                    for v in x.iter_mut().flatten() {
                        *v += spec.noise_n * noise.next_normal();
                    }
                }
                x
            });
            let passage = two_rail_passage(cs.speed_mps, per_rail);
            let e = estimate(&cal, &passage, opts)?;
            Ok(RailTally::of(&e, &wheels))
        })
        .collect();
    let tallies = tallies?;
    let n: usize = tallies.iter().map(|t| t.axles).sum();
    let nt = tallies.len() as f64;
    let frac = |f: &dyn Fn(&RailTally) -> usize, over: f64| {
        tallies.iter().map(f).sum::<usize>() as f64 / over
    };
    let mean_wheel_n = nominal.iter().sum::<f64>() / (2 * nominal.len()) as f64;
    let half: f64 = tallies.iter().map(|t| t.half_width_n).sum::<f64>() / n as f64;
    Ok(RailCoverageReport {
        trials: spec.trials,
        axle_intervals: n,
        wheel_coverage: frac(&|t| t.wheel_hits, 2.0 * n as f64),
        axle_coverage: frac(&|t| t.axle_hits, n as f64),
        difference_coverage: frac(&|t| t.difference_hits, n as f64),
        ratio_coverage: frac(&|t| t.ratio_hits, n as f64),
        vehicle_difference_coverage: frac(&|t| usize::from(t.vehicle_hit), nt),
        mean_difference_half_width_n: half,
        mean_difference_half_width_pct: half / mean_wheel_n * 100.0,
        difference_excludes_zero: frac(&|t| t.excludes_zero, n as f64),
        vehicle_difference_excludes_zero: frac(&|t| usize::from(t.vehicle_excludes_zero), nt),
    })
}

/// One trial's hits.
struct RailTally {
    axles: usize,
    wheel_hits: usize,
    axle_hits: usize,
    difference_hits: usize,
    ratio_hits: usize,
    excludes_zero: usize,
    half_width_n: f64,
    vehicle_hit: bool,
    vehicle_excludes_zero: bool,
}

impl RailTally {
    fn of(e: &Estimate, truth: &[[f64; 2]]) -> Self {
        let inside = |q: f64, lo: f64, hi: f64| lo <= q && q <= hi;
        let mut t = RailTally {
            axles: truth.len(),
            wheel_hits: 0,
            axle_hits: 0,
            difference_hits: 0,
            ratio_hits: 0,
            excludes_zero: 0,
            half_width_n: 0.0,
            vehicle_hit: false,
            vehicle_excludes_zero: false,
        };
        for (a, q) in e.axles.iter().zip(truth) {
            t.axle_hits += usize::from(inside(q[0] + q[1], a.min_n, a.max_n));
            if let Some(w) = &a.wheels {
                t.wheel_hits += usize::from(inside(q[0], w.left.min_n, w.left.max_n));
                t.wheel_hits += usize::from(inside(q[1], w.right.min_n, w.right.max_n));
            }
            if let Some(s) = &a.side_to_side {
                let d = q[0] - q[1];
                t.difference_hits += usize::from(inside(d, s.min_n, s.max_n));
                t.ratio_hits += usize::from(inside(d / (q[0] + q[1]), s.ratio_min, s.ratio_max));
                t.excludes_zero += usize::from(!inside(0.0, s.min_n, s.max_n));
                t.half_width_n += 0.5 * (s.max_n - s.min_n);
            }
        }
        if let Some(s) = &e.vehicle.side_to_side {
            let d: f64 = truth.iter().map(|q| q[0] - q[1]).sum();
            t.vehicle_hit = inside(d, s.min_n, s.max_n);
            t.vehicle_excludes_zero = !inside(0.0, s.min_n, s.max_n);
        }
        t
    }
}

/// A readings passage of both rails: the per-axle readings are the two rails' sums (what a
/// lumped site reads), with each rail's own.
pub fn two_rail_passage(speed_mps: f64, rails: [Vec<Vec<f64>>; 2]) -> PassageInput {
    let sum = rails[0]
        .iter()
        .zip(&rails[1])
        .map(|(l, r)| l.iter().zip(r).map(|(a, b)| a + b).collect())
        .collect();
    let [left, right] = rails;
    PassageInput::Readings(ReadingsPassage {
        speed_mps,
        pair_readings_n: sum,
        unsprung_mass_kg: None,
        rails: Some(RailReadings {
            left: RailReadingList {
                pair_readings_n: left,
            },
            right: RailReadingList {
                pair_readings_n: right,
            },
        }),
    })
}
