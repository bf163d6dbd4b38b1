//! The coverage study of trains (docs/validation.md "Trains"): whether the intervals of every
//! axle, running gear, vehicle and the whole train contain the static loads as often as they
//! claim. One calibration per train type, all on one common profile set, each of the type alone
//! (a site calibrates train types, not trains); then trains with random static loads on fresh
//! profiles of the class (streams from `wim::coverage::TRIAL_STREAM_OFFSET`, loads and noise from
//! `LOAD_STREAM_OFFSET`, never a calibration's), read from the coupled solve of the whole train
//! ([`TrainTruth`]), running up or down, each weighed by [`estimate_train`]. For comparison only,
//! the train totals are also given the interval that assumes independence across vehicles,
//! √(Σ σ_vehicle²): it exists here and nowhere in an estimate, to measure how far it under-covers.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::estimate::{TrainEstimate, estimate_train};
use super::{Direction, Identification, TrainAxles, VehicleGroup};
use crate::band::CalibrationDocument;
use crate::calibration::{CalibrationMethod, CalibrationSpec, calibrate};
use crate::coverage::{LOAD_STREAM_OFFSET, MAX_TRIALS, TRIAL_STREAM_OFFSET};
use crate::estimate::EstimateOptions;
use crate::simulation::mirrored_profile;
use crate::{WimError, no_progress};
use railwim_model::InvalidInput;
use railwim_model::interaction::PassageSetup;
use railwim_model::site::{ReadingModel, Site, SiteInput};
use railwim_model::track::{Track, TrackInput};
use railwim_model::train::{DEFAULT_VEHICLE_GAP_M, MAX_VEHICLE_GAP_M, MIN_VEHICLE_GAP_M, Train};
use railwim_model::unevenness::{Profile, Spectrum, TrackClass, UniformStream};
use railwim_model::vehicle::{LoadedVehicle, Vehicle};

/// A train coverage study.
#[derive(Debug, Clone)]
pub struct TrainCoverageSpec {
    /// The consist in running order (a type may repeat); every type is calibrated once.
    pub vehicles: Vec<Vehicle>,
    /// From each vehicle's last axle to the next one's first (m) [default
    /// `DEFAULT_VEHICLE_GAP_M`].
    pub gap_m: Option<f64>,
    /// Which way the trains run; the calibrations run up, as a site's do.
    pub direction: Direction,
    pub track_class: TrackClass,
    pub speed_mps: f64,
    /// Profiles of every calibration (one common set: the same seed and count).
    pub profiles: u32,
    pub trials: u32,
    pub seed: u64,
    /// Static axle loads drawn uniformly in [lo, hi] × each type's catalogue loads.
    pub load_range: (f64, f64),
    /// Gauge noise per reading σ_m (N), added to the readings and told to the estimator.
    pub noise_n: f64,
    pub confidence: f64,
    pub site: SiteInput,
    pub track: TrackInput,
}

/// What the study measured (coherent estimator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct TrainCoverageReport {
    pub direction: Direction,
    pub trials: u32,
    pub vehicles: usize,
    pub axles: usize,
    pub confidence: f64,
    pub axle_coverage: f64,
    pub vehicle_coverage: f64,
    pub running_gear_coverage: f64,
    pub train_coverage: f64,
    /// The train totals' coverage had independence across vehicles been assumed.
    pub train_coverage_independent: f64,
    /// Mean train interval width, % of the true train load: with the covariance, and assuming
    /// independence.
    pub mean_train_width_pct: f64,
    pub mean_train_width_independent_pct: f64,
}

/// The truth of a train coverage study: the coupled train solve (docs/model.md §8,
/// docs/numerics.md "Trains"). One set-up of the whole consist (the vehicles in order, each
/// `gap_m` behind the previous one) in the frame where it runs up, solved once for its receptances;
/// each trial re-solves it for the trial's static loads ([`PassageSetup::with_train_loads`]) and
/// reads every axle at every pair through one [`ReadingModel`] over the whole train, so each
/// vehicle's readings carry its neighbours' coupling through the track. A down train is solved over
/// the mirrored site and profile, as `wim::simulation::simulate_train` does, and its readings are
/// given per pair of the real site.
#[derive(Debug, Clone)]
pub struct TrainTruth {
    vehicles: Vec<Vehicle>,
    gap_m: f64,
    direction: Direction,
    track_class: TrackClass,
    /// The train at its catalogue loads in its own frame; `site` in the same frame.
    setup: PassageSetup,
    site: Site,
}

impl TrainTruth {
    /// The set-up of `spec`'s consist at its speed on its track, on the class's wavenumbers.
    pub fn new(spec: &TrainCoverageSpec) -> Result<Self, InvalidInput> {
        let track = Track::from_input(&spec.track).map_err(|e| e.within("track"))?;
        let site = Site::from_input(&spec.site)?;
        let site = match spec.direction {
            Direction::Up => site,
            Direction::Down => site.mirrored(),
        };
        let gap_m = spec.gap_m.unwrap_or(DEFAULT_VEHICLE_GAP_M);
        if !(MIN_VEHICLE_GAP_M..=MAX_VEHICLE_GAP_M).contains(&gap_m) {
            return Err(InvalidInput::new(
                "gap_m",
                format!("must be {MIN_VEHICLE_GAP_M} to {MAX_VEHICLE_GAP_M} m (got {gap_m})"),
            ));
        }
        let spectrum = Spectrum::of_class(spec.track_class);
        let nominal: Vec<Vec<f64>> = spec.vehicles.iter().map(|v| v.static_loads()).collect();
        let train = consist(&spec.vehicles, gap_m, spec.direction, &nominal)?;
        let setup = PassageSetup::for_train(
            &track,
            &train,
            spec.speed_mps,
            &spectrum.wavenumbers,
            site.gap_m,
            false,
        )?;
        Ok(Self {
            vehicles: spec.vehicles.clone(),
            gap_m,
            direction: spec.direction,
            track_class: spec.track_class,
            setup,
            site,
        })
    }

    /// The consist with static axle loads `loads[v]` (N) per vehicle.
    pub fn train(&self, loads: &[Vec<f64>]) -> Result<Train, InvalidInput> {
        consist(&self.vehicles, self.gap_m, self.direction, loads)
    }

    /// Trial `trial`'s profile of `seed` (real track coordinates), r and cross-level: index
    /// `TRIAL_STREAM_OFFSET + trial`, never a calibration's.
    pub fn profile(&self, seed: u64, trial: u64) -> Profile {
        Profile::synthetic(self.track_class, seed, TRIAL_STREAM_OFFSET + trial)
    }

    /// reading[axle][pair] (N) of the train with static loads `loads[v]` over `profile`: axles in
    /// running order, pairs in the site's order along the line.
    pub fn readings(
        &self,
        loads: &[Vec<f64>],
        profile: &Profile,
    ) -> Result<Vec<Vec<f64>>, InvalidInput> {
        let setup = self.setup.with_train_loads(&self.train(loads)?)?;
        let down = self.direction == Direction::Down;
        let phasors = if down {
            setup.phasors(&mirrored_profile(profile))?
        } else {
            setup.phasors(profile)?
        };
        let mut readings = ReadingModel::new(&setup, &self.site).readings(&phasors);
        if down {
            // Pair q of the mirror is pair (pairs − 1 − q) of the site.
            for r in &mut readings {
                r.reverse();
            }
        }
        Ok(readings)
    }
}

fn consist(
    vehicles: &[Vehicle],
    gap_m: f64,
    direction: Direction,
    loads: &[Vec<f64>],
) -> Result<Train, InvalidInput> {
    let list = vehicles
        .iter()
        .zip(loads)
        .map(|(v, q)| Ok((LoadedVehicle::with_loads(v.clone(), Some(q), None)?, gap_m)))
        .collect::<Result<Vec<_>, InvalidInput>>()?;
    Train::new(list, direction)
}

struct Outcome {
    axle_hits: usize,
    axles: usize,
    vehicle_hits: usize,
    gear_hits: usize,
    gears: usize,
    train_hit: bool,
    train_hit_independent: bool,
    width_pct: f64,
    width_independent_pct: f64,
}

/// Runs the study (module doc).
pub fn train_coverage(spec: &TrainCoverageSpec) -> Result<TrainCoverageReport, WimError> {
    check_spec(spec)?;
    // One calibration per type, all on the same profiles; one coupled set-up of the whole train.
    let (types, cals) = type_calibrations(spec)?;
    let truth = TrainTruth::new(spec)?;
    let groups = given_groups(&spec.vehicles);
    let na = groups.iter().map(|g| g.axle_count).sum();
    let lookup = |name: &str| types.iter().find(|t| t.name == name).cloned();
    let opts = EstimateOptions {
        confidence: spec.confidence,
        noise_n: Some(spec.noise_n),
        ..EstimateOptions::default()
    };
    let outcomes: Result<Vec<Outcome>, InvalidInput> = (0..u64::from(spec.trials))
        .into_par_iter()
        .map(|t| {
            let (loads, train) = trial_train(spec, &truth, t, (&groups, na))?;
            let e = estimate_train(&cals, &train, &lookup, &opts)?;
            Ok(Outcome::of(
                &e,
                &loads.into_iter().flatten().collect::<Vec<f64>>(),
            ))
        })
        .collect();
    Ok(report(spec, &outcomes?, na))
}

/// The spec's trials, load range and vehicles, within bounds.
fn check_spec(spec: &TrainCoverageSpec) -> Result<(), InvalidInput> {
    if spec.trials == 0 || spec.trials > MAX_TRIALS {
        return Err(InvalidInput::new(
            "trials",
            format!("must be 1 to {MAX_TRIALS}"),
        ));
    }
    let (lo, hi) = spec.load_range;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 3.0) {
        return Err(InvalidInput::new(
            "load_range",
            "must satisfy 0 < lo ≤ hi ≤ 3",
        ));
    }
    if spec.vehicles.is_empty() {
        return Err(InvalidInput::new(
            "vehicles",
            "must list at least one vehicle",
        ));
    }
    Ok(())
}

/// The train's types in their order of first appearance, and a `vehicle`-method calibration of
/// each, all on the spec's profiles.
fn type_calibrations(
    spec: &TrainCoverageSpec,
) -> Result<(Vec<Vehicle>, Vec<CalibrationDocument>), WimError> {
    let mut types: Vec<Vehicle> = Vec::new();
    for v in &spec.vehicles {
        if !types.iter().any(|t| t.name == v.name) {
            types.push(v.clone());
        }
    }
    let mut cals = Vec::with_capacity(types.len());
    for t in &types {
        let cs = CalibrationSpec {
            engine: Default::default(),
            vehicle: t.clone(),
            axle_loads_n: None,
            track_class: spec.track_class,
            speed_mps: spec.speed_mps,
            profiles: spec.profiles,
            seed: spec.seed,
            method: CalibrationMethod::Vehicle,
            site: spec.site.clone(),
            track: spec.track.clone(),
        };
        cals.push(CalibrationDocument::from(calibrate(&cs, &no_progress)?));
    }
    Ok((types, cals))
}

/// The vehicles as given groups of axles, in running order.
fn given_groups(vehicles: &[Vehicle]) -> Vec<VehicleGroup> {
    let mut groups = Vec::with_capacity(vehicles.len());
    let mut first = 0;
    for v in vehicles {
        groups.push(VehicleGroup {
            first_axle: first,
            axle_count: v.axles.len(),
            identification: Identification::Given,
            candidates: vec![v.name.clone()],
        });
        first += v.axles.len();
    }
    groups
}

/// Trial `t`: random static loads per vehicle and axle (the spec's load range of each axle's
/// static load), and the train's axles as read from the coupled solve on the trial's profile,
/// with gauge noise; the train of `na` axles in the given `groups`.
fn trial_train(
    spec: &TrainCoverageSpec,
    truth: &TrainTruth,
    t: u64,
    (groups, na): (&[VehicleGroup], usize),
) -> Result<(Vec<Vec<f64>>, TrainAxles), InvalidInput> {
    let (lo, hi) = spec.load_range;
    let mut rng = UniformStream::new(spec.seed, LOAD_STREAM_OFFSET + t);
    let loads: Vec<Vec<f64>> = spec
        .vehicles
        .iter()
        .map(|v| {
            v.static_loads()
                .iter()
                .map(|q| q * (lo + (hi - lo) * rng.next_f64()))
                .collect()
        })
        .collect();
    let mut readings = truth.readings(&loads, &truth.profile(spec.seed, t))?;
    if spec.noise_n > 0.0 {
        for r in readings.iter_mut().flatten() {
            *r += spec.noise_n * rng.next_normal();
        }
    }
    let train = TrainAxles {
        direction: spec.direction,
        speeds_mps: vec![spec.speed_mps; na],
        readings_n: readings,
        axle_positions_m: None,
        unsprung_mass_kg: None,
        noise_from_signals: None,
        rail_noise_from_signals: None,
        vehicles: groups.to_vec(),
        warnings: Vec::new(),
        rails: None,
        record: None,
        impacts: None,
        wheel_impacts: None,
    };
    Ok((loads, train))
}

/// Whether `q` lies in [lo, hi].
fn inside(q: f64, lo: f64, hi: f64) -> bool {
    lo <= q && q <= hi
}

impl Outcome {
    /// What the estimate `e` of a trial covered of its static axle loads `truth`.
    fn of(e: &TrainEstimate, truth: &[f64]) -> Self {
        let axle_hits = e
            .axles
            .iter()
            .zip(truth)
            .filter(|(a, q)| a.as_ref().is_some_and(|a| inside(**q, a.min_n, a.max_n)))
            .count();
        let mut vehicle_hits = 0;
        let (mut gear_hits, mut gears) = (0, 0);
        let mut var_independent = 0.0;
        for v in &e.vehicles {
            // A vehicle left unweighed covers nothing: counted as a miss.
            let (Some(lo), Some(hi), Some(k)) = (v.min_n, v.max_n, v.k) else {
                continue;
            };
            let q: f64 = truth[v.first_axle..v.first_axle + v.axle_count]
                .iter()
                .sum();
            vehicle_hits += usize::from(inside(q, lo, hi));
            for g in &v.running_gears {
                let q: f64 = g.axles.iter().map(|&i| truth[i]).sum();
                gears += 1;
                gear_hits += usize::from(inside(q, g.min_n, g.max_n));
            }
            let sd = (hi - lo) / (2.0 * k);
            var_independent += sd * sd;
        }
        let total: f64 = truth.iter().sum();
        let half_independent = e.train.k * var_independent.sqrt();
        let est = e.train.estimate_n;
        Self {
            axle_hits,
            axles: truth.len(),
            vehicle_hits,
            gear_hits,
            gears,
            train_hit: inside(total, e.train.min_n, e.train.max_n),
            train_hit_independent: inside(total, est - half_independent, est + half_independent),
            width_pct: (e.train.max_n - e.train.min_n) / total * 100.0,
            width_independent_pct: 2.0 * half_independent / total * 100.0,
        }
    }
}

/// The study's report over the trials' outcomes `o`, of a train of `na` axles.
fn report(spec: &TrainCoverageSpec, o: &[Outcome], na: usize) -> TrainCoverageReport {
    let nt = o.len() as f64;
    let sum = |f: &dyn Fn(&Outcome) -> f64| o.iter().map(f).sum::<f64>();
    let nv = spec.vehicles.len();
    TrainCoverageReport {
        direction: spec.direction,
        trials: spec.trials,
        vehicles: nv,
        axles: na,
        confidence: spec.confidence,
        axle_coverage: sum(&|x| x.axle_hits as f64) / sum(&|x| x.axles as f64),
        vehicle_coverage: sum(&|x| x.vehicle_hits as f64) / (nt * nv as f64),
        running_gear_coverage: sum(&|x| x.gear_hits as f64) / sum(&|x| x.gears as f64).max(1.0),
        train_coverage: sum(&|x| f64::from(u8::from(x.train_hit))) / nt,
        train_coverage_independent: sum(&|x| f64::from(u8::from(x.train_hit_independent))) / nt,
        mean_train_width_pct: sum(&|x| x.width_pct) / nt,
        mean_train_width_independent_pct: sum(&|x| x.width_independent_pct) / nt,
    }
}
