//! Weighing a train (docs/model.md §8 "Derived quantities"): each vehicle judged by the
//! calibration that applies to it at its own speed, and the running gears, vehicles and the train
//! totalled with the covariance across vehicles.
//!
//! Per axle the interval is the single-vehicle one (`wim::estimate`, docs/model.md §7.3). A sum of
//! axles (a running gear, a vehicle, the train) has the variance
//! Σ_ab r_a r_b ρ_ab Std_a Std_b + Σ σ_m²/n, ρ_ab the correlation of the two axles' per-profile
//! samples, paired profile by profile (after band interpolation at each vehicle's own speed). That
//! pairing holds only between calibrations made on the same profiles (same class, seed, profile
//! count, generator, profile source, site and track); the vehicles whose calibrations do not pair
//! are summed with the bound of full correlation, σ of the sum ≤ Σ σ, and the estimate warns.
//! Independence across vehicles is never assumed (it would make a train of n identical wagons
//! about √n too narrow, docs/validation.md "Trains").

use std::borrow::Borrow;
use std::borrow::Cow;

use railwim_model::warning::{Warning, WarningCode, Warnings};
use serde::{Deserialize, Serialize};

use super::{Identification, RecordEdges, TrainAxles, VehicleGroup};
use crate::band::{CalibrationDocument, covering_band};
use crate::calibration::check_calibration;
use crate::calibration::{Calibration, CalibrationMethod, ProfileSourceKind};
use crate::estimate::check::options as check_options;
use crate::estimate::interval::{
    Factors, GaugeNoise, Rows, Standardized, Term, sum_interval, sum_variance,
};
use crate::estimate::warnings;
use crate::estimate::{
    AxleEstimate, EstimateOptions, Estimator, GRAVITY_MPS2, JudgedWheels, LimitStatus, LineClass,
    MAX_READING_N, MAX_SPEED_MPS, Measured, SideToSide, VehicleEstimate, axle_estimates,
    axle_readings, check_unsprung_masses, judge_wheels, match_vehicle, paired_sds, side_to_side,
};
use crate::estimate::{attach_impacts, attach_wheel_impacts};
use crate::flats::detect::ImpactEstimate;
use crate::railway::plausible_axle;
pub use crate::railway::{PLAUSIBLE_AXLE_MAX_T, PLAUSIBLE_AXLE_MIN_T};
use railwim_model::InvalidInput;
use railwim_model::rails::Rail;
use railwim_model::train::{Direction, MAX_TRAIN_AXLES, MAX_TRAIN_VEHICLES};
use railwim_model::vehicle::Vehicle;

/// A running gear's (or any sum's) estimate and interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RunningGearEstimate {
    /// The gear's axles, as indices into the train's `axles`.
    pub axles: Vec<usize>,
    pub estimate_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// Two-rail estimates: the gear's side-to-side difference (docs/model.md §9).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_to_side: Option<SideToSide>,
}

/// A vehicle's mass per metre of its length over buffers (t/m), with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct MassPerMetre {
    pub estimate_t_per_m: f64,
    pub min_t_per_m: f64,
    pub max_t_per_m: f64,
}

/// Where a vehicle stands against the line's EN 15528 category.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct VehicleLimit {
    pub category: LineClass,
    /// The worst of its axles' checks against the axle-load limit.
    pub axle_status: LimitStatus,
    /// The category's mass-per-metre limit (t/m), when it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_per_metre_limit_t_per_m: Option<f64>,
    /// The mass per metre's interval against that limit; absent when the category has no
    /// mass-per-metre class or the vehicle's length over buffers is unknown.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_per_metre_status: Option<LimitStatus>,
    /// The worse of the two: the vehicle's verdict.
    pub status: LimitStatus,
}

/// Why a vehicle of a train was not weighed (docs/interface.md "Estimating a train").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum UnweighedReason {
    /// The record starts or ends inside it: only some of its axles are in the record.
    CutByRecord,
    /// No calibration given applies to its type (and none of the moving mass).
    NoCalibration,
    /// Its type's only calibrations are bands that do not cover its speed.
    SpeedOutsideBand,
    /// It matched no catalogue vehicle (or several), and no moving-mass calibration is given.
    Unidentified,
}

/// A vehicle left unweighed: why, what was read of it, and the calibration that would weigh it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct Unweighed {
    pub reason: UnweighedReason,
    /// What is missing, in words.
    pub detail: String,
    /// Each of its axles' mean reading P_dyn,w (N), running order: read, not weighed.
    pub measured_n: Vec<f64>,
    /// The `POST /v1/calibrations` body that would cover it (its type, the method and a band
    /// over its speed; the track class, site, profiles and seed of the calibrations given, or
    /// the train's `site_id` over REST); absent for a vehicle cut by the record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(value_type = Option<Object>))]
    pub calibration_request: Option<serde_json::Value>,
}

/// One vehicle of a weighed train (docs/interface.md "Estimating a train"). A vehicle left
/// unweighed has null totals, calibration and `k`, and says why in `unweighed`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct VehicleWeight {
    /// Its name; null when unidentified or ambiguous.
    pub vehicle: Option<String>,
    /// Its place in the train, 0 = leading vehicle.
    pub position: usize,
    pub first_axle: usize,
    pub axle_count: usize,
    pub identification: Identification,
    pub candidates: Vec<String>,
    /// The calibration it was judged by: its index in the calibrations given; null when
    /// unweighed.
    pub calibration: Option<usize>,
    pub method: Option<CalibrationMethod>,
    /// Its own speed: the mean of its axles' (m/s).
    pub speed_mps: f64,
    /// The calibration's speed; for a band, the speed it was interpolated at.
    pub calibration_speed_mps: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interpolated_between_mps: Option<[f64; 2]>,
    /// The factor of its half-widths (coherent: k = t_{N−1} √(1 + 1/N); paper-eq7: z).
    pub k: Option<f64>,
    /// Its static load (N); null when unweighed, as are the interval and mean axle load.
    pub estimate_n: Option<f64>,
    pub min_n: Option<f64>,
    pub max_n: Option<f64>,
    pub mean_axle_load_n: Option<f64>,
    pub mean_axle_load_min_n: Option<f64>,
    pub mean_axle_load_max_n: Option<f64>,
    /// Its bogies (and single axles), when its definition is known.
    pub running_gears: Vec<RunningGearEstimate>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_over_buffers_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_per_metre: Option<MassPerMetre>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<VehicleLimit>,
    /// Two-rail estimates: the vehicle's side-to-side difference (docs/model.md §9).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_to_side: Option<SideToSide>,
    /// Present when the vehicle was not weighed: why, and the calibration that would weigh it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unweighed: Option<Unweighed>,
}

/// The whole train: its totals are over its weighed vehicles (a train of which none can be
/// weighed is refused).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct TrainTotal {
    /// Whether the whole train was weighed: every vehicle weighed, and the record (when the train
    /// was read from one) quiet for `quiet_m` ([`super::QUIET_M`] by default) of travel before its first
    /// pulse and after its
    /// last (false in trains stored before it was reported).
    #[serde(default)]
    pub complete: bool,
    pub estimate_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// Every axle in the record, weighed or not.
    pub axle_count: usize,
    /// The axles of the weighed vehicles: what the totals and the mean axle load are over.
    #[serde(default)]
    pub weighed_axle_count: usize,
    /// Every vehicle in the record, weighed or not.
    pub vehicle_count: usize,
    #[serde(default)]
    pub weighed_vehicle_count: usize,
    pub mean_axle_load_n: f64,
    pub mean_axle_load_min_n: f64,
    pub mean_axle_load_max_n: f64,
    /// The factor of the train's half-width (the largest of its vehicles').
    pub k: f64,
    /// Two-rail estimates: the train's side-to-side difference (docs/model.md §9).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_to_side: Option<SideToSide>,
}

/// How the sums across vehicles were taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "kebab-case")]
pub enum CovarianceBasis {
    /// Every vehicle's calibration is on the same profiles: the covariance across vehicles from
    /// the paired samples.
    Paired,
    /// Some calibrations are on other profiles: across those groups, σ of the sum ≤ Σ σ.
    FullCorrelationBound,
}

/// A vehicle named in the overload summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct VehiclePosition {
    pub position: usize,
    pub vehicle: Option<String>,
}

/// The vehicles over the line's category, and those possibly over, by position in the train.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct OverloadSummary {
    pub over: Vec<VehiclePosition>,
    pub possibly_over: Vec<VehiclePosition>,
}

/// A wheel flat a train estimate lists (docs/interface.md "Wheel flats"): an axle whose impact was
/// seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct TrainFlat {
    /// The vehicle's position in running order (0-based).
    pub vehicle: usize,
    /// The axle's index within the vehicle.
    pub axle: usize,
    /// The wheel, at a two-rail site (absent at a lumped site: the flat is the axle's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel: Option<railwim_model::rails::Rail>,
    pub peak_n: f64,
    /// Absent when the peak is outside the table's flats.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_m: Option<f64>,
    pub alarm: crate::flats::detect::ImpactAlarm,
}

/// A train estimate (docs/interface.md "Estimating a train").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct TrainEstimate {
    pub estimator: Estimator,
    pub confidence: f64,
    pub z: f64,
    pub direction: Direction,
    /// σ_m used (N).
    pub reading_noise_n: f64,
    /// All axles, running order; null for an axle of a vehicle left unweighed (its reading is
    /// in the vehicle's `unweighed.measured_n`).
    pub axles: Vec<Option<AxleEstimate>>,
    pub vehicles: Vec<VehicleWeight>,
    pub train: TrainTotal,
    pub covariance: CovarianceBasis,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line_category: Option<LineClass>,
    /// Present when a line category is given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overloads: Option<OverloadSummary>,
    /// Two-rail estimates: the vehicles whose worst side-to-side difference (any wheelset, running
    /// gear or the vehicle) is over the wheel-load ratio limit, or possibly over.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imbalances: Option<OverloadSummary>,
    /// The axles (at a two-rail site, the wheels) whose wheel-flat impact was seen, when the
    /// train was looked at for flats (a raw record); absent: not assessed (a passage given by its
    /// readings, a train weighed before flats were looked for).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flats: Option<Vec<TrainFlat>>,
    pub warnings: Vec<Warning>,
}

/// The train's seen impacts, vehicle by vehicle (an unweighed vehicle's axles have no estimate and
/// are not listed): an axle's at a lumped site; at a two-rail site each wheel's, naming it, where
/// the wheels were weighed (a lumped calibration's axle at a two-rail site: its `impact`, the worse
/// of its wheels', without a wheel).
fn train_flats(train: &TrainAxles, axles: &[Option<AxleEstimate>]) -> Vec<TrainFlat> {
    let mut out = Vec::new();
    for (pos, g) in train.vehicles.iter().enumerate() {
        for k in 0..g.axle_count {
            let Some(a) = axles.get(g.first_axle + k).and_then(|a| a.as_ref()) else {
                continue;
            };
            let seen: Vec<(Option<Rail>, &ImpactEstimate)> = match &a.wheels {
                Some(w) if train.wheel_impacts.is_some() => {
                    [(Rail::Left, &w.left), (Rail::Right, &w.right)]
                        .into_iter()
                        .filter_map(|(r, w)| w.impact.as_ref().map(|i| (Some(r), i)))
                        .collect()
                }
                _ => a.impact.iter().map(|i| (None, i)).collect(),
            };
            for (wheel, i) in seen.into_iter().filter(|(_, i)| i.seen) {
                out.push(TrainFlat {
                    vehicle: pos,
                    axle: k,
                    wheel,
                    peak_n: i.peak_n.unwrap_or(0.0),
                    length_m: i.length_m,
                    alarm: i.alarm,
                });
            }
        }
    }
    out
}

/// The calibration chosen for one vehicle, at its speed.
struct Chosen {
    index: usize,
    cal: Calibration,
    between: Option<[f64; 2]>,
    warnings: Vec<Warning>,
}

/// One vehicle, judged.
struct Judged<'a> {
    chosen: &'a Chosen,
    readings: Vec<crate::estimate::AxleReading>,
    factors: Factors,
    /// The calibration's samples standardized, for the sums over the vehicle's axles.
    z: Standardized,
    /// Its wheels, when the passage reads both rails and its calibration is a two-rail one.
    wheels: Option<JudgedWheels<'a>>,
}

/// Whether two calibrations' samples pair up profile by profile: the same profiles (class, seed,
/// count, generator, source) at the same site on the same track. A calibration records no track
/// of its own; its critical speed stands for it.
pub fn calibrations_pair(a: &Calibration, b: &Calibration) -> bool {
    a.track_class == b.track_class
        && a.seed == b.seed
        && a.profiles == b.profiles
        && a.generator == b.generator
        && a.profile_source == b.profile_source
        && a.site == b.site
        && a.critical_speed_mps.to_bits() == b.critical_speed_mps.to_bits()
}

/// Weighs a train: per vehicle group the calibration that applies at its speed (a `vehicle`
/// calibration of its type whose band covers the speed, else a single-speed one of its type
/// nearest in speed, else a moving-mass one), every axle's interval, and the running gears,
/// vehicles and train totalled with the covariance across vehicles (module doc). `lookup` gives a
/// vehicle's definition by name (M_r, running gears, length over buffers). A vehicle that no
/// calibration fits, or that the record cuts, is listed unweighed (`unweighed`: the reason and the
/// calibration that would cover it) and the totals are over the others; a train of which no
/// vehicle can be weighed is refused, naming `calibration_ids` (or `speed_mps`, when only bands'
/// speeds are missing) and each missing type once.
///
/// The calibrations are borrowed however the caller holds them (`Vec<CalibrationDocument>`, or
/// the service's shared `Arc`s): none is copied.
pub fn estimate_train<C: Borrow<CalibrationDocument>>(
    cals: &[C],
    train: &TrainAxles,
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
    opts: &EstimateOptions,
) -> Result<TrainEstimate, InvalidInput> {
    let cals: Vec<&CalibrationDocument> = cals.iter().map(Borrow::borrow).collect();
    let cals = cals.as_slice();
    check_inputs(cals, train, opts)?;
    let gauge = GaugeNoise::of(
        opts.noise_n,
        train.noise_from_signals,
        train.rail_noise_from_signals,
        train.rails.is_some(),
    );
    let noise = gauge.axle_n;
    let mut warnings_out = train.warnings.clone();

    // Every vehicle's calibration is chosen first; only a train of which nothing can be weighed
    // is refused, naming each missing type once.
    let chosen = choose_all(cals, train, lookup);
    if chosen.iter().all(Result::is_err) {
        return Err(nothing_weighed(train, &chosen));
    }
    let (mut axles, judged) = judge_all(train, &chosen, lookup, opts, &gauge, &mut warnings_out)?;
    let weighed_axles: Vec<AxleEstimate> = axles.iter().flatten().cloned().collect();
    warnings_out.extend_joined(warnings::inverted_eq7(opts.estimator, &weighed_axles));
    warnings_out.extend_joined(flag_implausible_axles(&mut axles));

    // The terms of every weighed axle, keyed by its vehicle and calibration axle.
    let terms_of = |v: usize| -> Vec<Term<'_>> {
        let Some(j) = judged[v].as_ref() else {
            return Vec::new();
        };
        let first = train.vehicles[v].first_axle;
        j.readings
            .iter()
            .enumerate()
            .map(|(i, a)| {
                Term::new(
                    v,
                    Rows::axles(&j.chosen.cal),
                    &j.z,
                    a,
                    axles[first + i].as_ref().map_or(0.0, |e| e.estimate_n),
                    noise,
                )
            })
            .collect()
    };

    let vehicles = weigh_all(
        train,
        &chosen,
        &judged,
        &terms_of,
        &axles,
        lookup,
        opts,
        &mut warnings_out,
    );
    let Some((train_total, covariance, k_factors, t)) = train_total(
        train,
        &judged,
        &terms_of,
        [axles.len(), weighed_axles.len(), vehicles.len()],
        opts,
        &mut warnings_out,
    ) else {
        return Err(nothing_weighed(train, &chosen));
    };
    check_finite(&weighed_axles, &vehicles, &t)?;
    warnings_out.extend_joined(incomplete_warnings(train, &vehicles, train_total.complete));

    // Overloads and imbalances are over the weighed vehicles (an unweighed one has no limit).
    let overloads = opts
        .line_category
        .map(|_| summarize(&vehicles, |v| v.limit.as_ref().map(|l| l.status)));
    let imbalances = judged
        .iter()
        .any(|j| j.as_ref().is_some_and(|j| j.wheels.is_some()))
        .then(|| {
            summarize(&vehicles, |v| {
                v.unweighed.is_none().then(|| worst_imbalance(v, &axles))
            })
        });
    let flats = (train.impacts.is_some() || train.wheel_impacts.is_some())
        .then(|| train_flats(train, &axles));
    Ok(TrainEstimate {
        flats,
        estimator: opts.estimator,
        confidence: opts.confidence,
        z: k_factors.z,
        direction: train.direction,
        reading_noise_n: noise,
        axles,
        vehicles,
        train: train_total,
        covariance,
        line_category: opts.line_category,
        overloads,
        imbalances,
        warnings: warnings_out,
    })
}

/// Every vehicle in running order: the weighed ones by [`weigh_vehicle`], the others as
/// unweighed (their reason); a warning for the vehicles whose mass per metre the line category
/// cannot check, and one for those whose mean axle load no railway vehicle has.
#[allow(clippy::too_many_arguments)]
fn weigh_all<'t>(
    train: &TrainAxles,
    chosen: &[Result<Chosen, Missing>],
    judged: &[Option<Judged<'_>>],
    terms_of: &dyn Fn(usize) -> Vec<Term<'t>>,
    axles: &[Option<AxleEstimate>],
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
    opts: &EstimateOptions,
    warnings_out: &mut Vec<Warning>,
) -> Vec<VehicleWeight> {
    let mut vehicles = Vec::with_capacity(train.vehicles.len());
    for (pos, (g, j)) in train.vehicles.iter().zip(judged).enumerate() {
        match (j, &chosen[pos]) {
            (Some(j), _) => {
                let v = weigh_vehicle(train, pos, j, &terms_of(pos), axles, lookup, opts);
                if let Some(cat) = opts.line_category
                    && cat.per_metre.is_some()
                    && v.length_over_buffers_m.is_none()
                {
                    warnings_out.push_joined(
                        Warning::new(
                            WarningCode::LengthOverBuffersUnknown,
                            format!(
                                "its length over buffers is unknown, so its mass per metre is not checked against {cat}"
                            ),
                        )
                        .vehicles([pos]),
                    );
                }
                vehicles.push(v);
            }
            (None, Err(missing)) => vehicles.push(unweighed_vehicle(train, pos, g, missing)),
            (None, Ok(_)) => {}
        }
    }
    let implausible_vehicles: Vec<usize> = vehicles
        .iter()
        .filter(|v| v.mean_axle_load_n.is_some_and(|n| !plausible_axle(n)))
        .map(|v| v.position)
        .collect();
    if !implausible_vehicles.is_empty() {
        warnings_out.push_joined(
            Warning::new(
                WarningCode::ImplausibleAxleLoad,
                format!(
                    "these vehicles have a mean axle load below {PLAUSIBLE_AXLE_MIN_T} t or over {PLAUSIBLE_AXLE_MAX_T} t: implausible; judged possibly-over a line's limit, never within"
                ),
            )
            .vehicles(implausible_vehicles),
        );
    }
    vehicles
}

/// The train's total over its weighed vehicles (`counts`: its axles, weighed axles and
/// vehicles): within each set of calibrations that pair, the covariance across vehicles; across
/// sets, the full-correlation bound (with a warning). Also how the total was formed, the factors
/// of its interval and the interval itself; `None` when nothing is weighed.
fn train_total<'t>(
    train: &TrainAxles,
    judged: &[Option<Judged<'_>>],
    terms_of: &dyn Fn(usize) -> Vec<Term<'t>>,
    counts: [usize; 3],
    opts: &EstimateOptions,
    warnings_out: &mut Vec<Warning>,
) -> Option<(TrainTotal, CovarianceBasis, Factors, VehicleEstimate)> {
    let [axle_count, weighed_axle_count, vehicle_count] = counts;
    let weighed: Vec<usize> = (0..judged.len()).filter(|&v| judged[v].is_some()).collect();
    let sets = pairing_sets(&weighed, judged);
    let all: Vec<Term<'_>> = weighed.iter().flat_map(|&v| terms_of(v)).collect();
    let sd: f64 = sets
        .iter()
        .map(|s| {
            let t: Vec<Term<'_>> = s.iter().flat_map(|&v| terms_of(v)).collect();
            sum_variance(&t).sqrt()
        })
        .sum();
    let covariance = if sets.len() <= 1 {
        CovarianceBasis::Paired
    } else {
        warnings_out.push_joined(Warning::new(
            WarningCode::CalibrationsUnpaired,
            format!(
                "the vehicles' calibrations are on {} different sets of profiles (class, seed, profile count, generator, profile source, site or track differ), so their samples do not pair: the train's interval uses the bound of full correlation across those sets (σ of the sum ≤ Σ σ); calibrate every train type on the same profiles for the covariance across vehicles",
                sets.len()
            ),
        ));
        CovarianceBasis::FullCorrelationBound
    };
    let k_factors = weighed
        .iter()
        .filter_map(|&v| judged[v].as_ref().map(|j| j.factors))
        .reduce(|a, b| if b.k > a.k { b } else { a })?;
    let t = sum_interval(&all, sd, opts.estimator, k_factors);
    let na = weighed_axle_count as f64;
    let quiet = train
        .record
        .as_ref()
        .map_or([true, true], RecordEdges::quiet);
    let complete = weighed.len() == judged.len() && quiet[0] && quiet[1];
    let train_total = TrainTotal {
        complete,
        estimate_n: t.estimate_n,
        min_n: t.min_n,
        max_n: t.max_n,
        axle_count,
        weighed_axle_count,
        vehicle_count,
        weighed_vehicle_count: weighed.len(),
        mean_axle_load_n: t.estimate_n / na,
        mean_axle_load_min_n: t.min_n / na,
        mean_axle_load_max_n: t.max_n / na,
        k: k_factors.k,
        side_to_side: train_side_to_side(train, judged, &sets, t.estimate_n, k_factors, opts),
    };
    Some((train_total, covariance, k_factors, t))
}

/// What a train estimate refuses before it weighs: options out of range, axles that are not a
/// train's, no calibration, or one that does not hold together (named by its index).
fn check_inputs(
    cals: &[&CalibrationDocument],
    train: &TrainAxles,
    opts: &EstimateOptions,
) -> Result<(), InvalidInput> {
    check_options(opts)?;
    check_train(train)?;
    if cals.is_empty() {
        return Err(InvalidInput::new(
            "calibration_ids",
            "lists no calibration: give one per train type (or a moving-mass calibration)",
        ));
    }
    for (i, c) in cals.iter().enumerate() {
        let checked = match c {
            CalibrationDocument::Single(c) => check_calibration(c),
            CalibrationDocument::Band(b) => b.check(),
        };
        checked.map_err(|e| e.within(&format!("calibration_ids[{i}]")))?;
    }
    Ok(())
}

/// Every vehicle's calibration at its speed. A vehicle the record cuts, or that no calibration
/// given fits, is left unweighed: its reason and the calibration that would cover it.
fn choose_all(
    cals: &[&CalibrationDocument],
    train: &TrainAxles,
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
) -> Vec<Result<Chosen, Missing>> {
    let nv = train.vehicles.len();
    train
        .vehicles
        .iter()
        .enumerate()
        .map(|(pos, g)| {
            let cut = train.record.as_ref().and_then(|r| {
                if pos == 0 && r.cut[0] {
                    Some("start")
                } else if pos + 1 == nv && r.cut[1] {
                    Some("end")
                } else {
                    None
                }
            });
            match cut {
                Some(end) => Err(Missing {
                    reason: UnweighedReason::CutByRecord,
                    detail: format!(
                        "cut by the record's {end}: {} of its axles are in the record (listed, not weighed)",
                        g.axle_count
                    ),
                    request: None,
                    notes: Vec::new(),
                }),
                None => choose(cals, train, g, lookup),
            }
        })
        .collect()
}

/// Every axle of the train (`None`: its vehicle is unweighed), and every vehicle judged.
type JudgedTrain<'a> = (Vec<Option<AxleEstimate>>, Vec<Option<Judged<'a>>>);

/// Every axle of the vehicles with a calibration weighed (phase 3), and their wheels judged at a
/// two-rail site; an unweighed vehicle's axles are `None`. Each vehicle's own warnings go to
/// `warnings_out`, placed at the vehicle.
fn judge_all<'a>(
    train: &TrainAxles,
    chosen: &'a [Result<Chosen, Missing>],
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
    opts: &EstimateOptions,
    gauge: &GaugeNoise,
    warnings_out: &mut Vec<Warning>,
) -> Result<JudgedTrain<'a>, InvalidInput> {
    let mut axles: Vec<Option<AxleEstimate>> = Vec::with_capacity(train.speeds_mps.len());
    let mut judged: Vec<Option<Judged<'a>>> = Vec::with_capacity(chosen.len());
    for (pos, (g, c)) in train.vehicles.iter().zip(chosen).enumerate() {
        let Ok(c) = c else {
            axles.extend((0..g.axle_count).map(|_| None));
            judged.push(None);
            continue;
        };
        let (m, mut w) = measured(train, g, &c.cal, lookup);
        let readings = axle_readings(&c.cal, &m).map_err(|e| in_vehicle(e, pos, g))?;
        let factors = Factors::new(&c.cal, opts.estimator, opts.confidence)
            .map_err(|e| e.within(&format!("calibration_ids[{}]", c.index)))?;
        let mut estimates = axle_estimates(&c.cal, &readings, opts, factors, gauge.axle_n);
        attach_impacts(
            &mut estimates,
            m.impacts.as_deref(),
            m.speed_mps,
            &opts.impact_limits,
        );
        let wheels = judge_wheels(&c.cal, &readings, m.rails(), opts, factors, gauge.rails_n)
            .map_err(|e| in_vehicle(e, pos, g))?;
        if let Some(wh) = &wheels {
            wh.attach(pos, &mut estimates, opts, factors);
        }
        attach_wheel_impacts(
            &mut estimates,
            m.wheel_impacts.as_ref(),
            m.speed_mps,
            &opts.impact_limits,
        );
        w.extend(warnings::wheels_uncalibrated(m.rails.is_some(), &c.cal));
        axles.extend(estimates.into_iter().map(Some));
        w.extend(c.warnings.iter().cloned());
        if c.between.is_none() {
            w.extend(warnings::speed(m.speed_mps, c.cal.speed_mps));
        }
        warnings_out.extend_joined(w.into_iter().map(|w| w.in_vehicle(pos)));
        judged.push(Some(Judged {
            z: Standardized::of(Rows::axles(&c.cal)),
            chosen: c,
            readings,
            factors,
            wheels,
        }));
    }
    Ok((axles, judged))
}

/// An axle outside what a railway axle can weigh is never judged within a limit: such axles'
/// `within` becomes `possibly-over`, and one warning lists them.
fn flag_implausible_axles(axles: &mut [Option<AxleEstimate>]) -> Option<Warning> {
    let mut implausible = Vec::new();
    for (i, a) in axles.iter_mut().enumerate() {
        if let Some(a) = a
            && !plausible_axle(a.estimate_n)
        {
            implausible.push(i);
            if let Some(l) = a.limit.as_mut()
                && l.status == LimitStatus::Within
            {
                l.status = LimitStatus::PossiblyOver;
            }
        }
    }
    (!implausible.is_empty()).then(|| {
        Warning::new(
            WarningCode::ImplausibleAxleLoad,
            format!(
                "these axles weigh below 0, under {PLAUSIBLE_AXLE_MIN_T} t or over {PLAUSIBLE_AXLE_MAX_T} t: implausible for a railway axle (a misread record, or readings of another unit); such an axle, and its vehicle, is judged possibly-over a line's limit, never within"
            ),
        )
        .axles(implausible)
    })
}

/// One weighed vehicle: its total from its axles' `terms` (with the covariance across its axles),
/// its running gears, its mass per metre when its length over buffers is known, its EN 15528
/// judgement, and its side-to-side difference at a two-rail site.
fn weigh_vehicle(
    train: &TrainAxles,
    pos: usize,
    j: &Judged<'_>,
    terms: &[Term<'_>],
    axles: &[Option<AxleEstimate>],
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
    opts: &EstimateOptions,
) -> VehicleWeight {
    let g = &train.vehicles[pos];
    let total = sum_interval(terms, sum_variance(terms).sqrt(), opts.estimator, j.factors);
    let def = name_of(g)
        .and_then(lookup)
        .filter(|d| d.axles.len() == g.axle_count);
    let running_gears = def
        .as_ref()
        .map(|d| {
            d.running_gears()
                .into_iter()
                .map(|gear| {
                    let t: Vec<Term<'_>> = gear.iter().map(|&i| terms[i]).collect();
                    let e = sum_interval(&t, sum_variance(&t).sqrt(), opts.estimator, j.factors);
                    RunningGearEstimate {
                        axles: gear.iter().map(|i| g.first_axle + i).collect(),
                        estimate_n: e.estimate_n,
                        min_n: e.min_n,
                        max_n: e.max_n,
                        side_to_side: j
                            .wheels
                            .as_ref()
                            .map(|w| w.sides(pos, &gear, e.estimate_n, opts, j.factors)),
                    }
                })
                .collect()
        })
        .unwrap_or_default();
    let length = def.as_ref().and_then(|d| d.length_over_buffers_m);
    let mass_per_metre = length.map(|l| {
        let t = |n: f64| n / GRAVITY_MPS2 / 1000.0 / l;
        MassPerMetre {
            estimate_t_per_m: t(total.estimate_n),
            min_t_per_m: t(total.min_n),
            max_t_per_m: t(total.max_n),
        }
    });
    let n = g.axle_count as f64;
    let vehicle_plausible = plausible_axle(total.estimate_n / n);
    let limit = opts.line_category.map(|cat| {
        let axle_status = axles[g.first_axle..g.first_axle + g.axle_count]
            .iter()
            .flatten()
            .filter_map(|a| a.limit.as_ref().map(|l| l.status))
            .fold(LimitStatus::Within, LimitStatus::worst);
        let mpm =
            mass_per_metre.and_then(|m| cat.check_mass_per_metre(m.min_t_per_m, m.max_t_per_m));
        let status = mpm.map_or(axle_status, |s| axle_status.worst(s));
        VehicleLimit {
            category: cat,
            axle_status,
            mass_per_metre_limit_t_per_m: cat.mass_per_metre_limit_t(),
            mass_per_metre_status: mpm,
            status: if vehicle_plausible {
                status
            } else {
                status.worst(LimitStatus::PossiblyOver)
            },
        }
    });
    let all: Vec<usize> = (0..g.axle_count).collect();
    let side_to_side = j
        .wheels
        .as_ref()
        .map(|w| w.sides(pos, &all, total.estimate_n, opts, j.factors));
    VehicleWeight {
        vehicle: name_of(g).map(str::to_string),
        position: pos,
        first_axle: g.first_axle,
        axle_count: g.axle_count,
        identification: g.identification,
        candidates: g.candidates.clone(),
        calibration: Some(j.chosen.index),
        method: Some(j.chosen.cal.method),
        speed_mps: group_speed(train, g),
        calibration_speed_mps: Some(j.chosen.cal.speed_mps),
        interpolated_between_mps: j.chosen.between,
        k: Some(j.factors.k),
        estimate_n: Some(total.estimate_n),
        min_n: Some(total.min_n),
        max_n: Some(total.max_n),
        mean_axle_load_n: Some(total.estimate_n / n),
        mean_axle_load_min_n: Some(total.min_n / n),
        mean_axle_load_max_n: Some(total.max_n / n),
        running_gears,
        length_over_buffers_m: length,
        mass_per_metre,
        limit,
        side_to_side,
        unweighed: None,
    }
}

/// The weighed vehicles in sets whose calibrations' samples pair ([`calibrations_pair`]).
fn pairing_sets(weighed: &[usize], judged: &[Option<Judged<'_>>]) -> Vec<Vec<usize>> {
    let cal_of = |v: usize| judged[v].as_ref().map(|j| &j.chosen.cal);
    let mut sets: Vec<Vec<usize>> = Vec::new();
    for &v in weighed {
        let Some(cal) = cal_of(v) else {
            continue;
        };
        match sets
            .iter_mut()
            .find(|s| cal_of(s[0]).is_some_and(|c| calibrations_pair(c, cal)))
        {
            Some(s) => s.push(v),
            None => sets.push(vec![v]),
        }
    }
    sets
}

/// The train's side-to-side difference: every wheel of every weighed vehicle, with the covariance
/// across vehicles within each set that pairs and the full-correlation bound across sets, as the
/// total; only when every weighed vehicle was weighed per wheel.
fn train_side_to_side(
    train: &TrainAxles,
    judged: &[Option<Judged<'_>>],
    sets: &[Vec<usize>],
    total_n: f64,
    k_factors: Factors,
    opts: &EstimateOptions,
) -> Option<SideToSide> {
    let weighed: Vec<&Judged<'_>> = judged.iter().flatten().collect();
    if !weighed.iter().all(|j| j.wheels.is_some()) {
        return None;
    }
    let all: Vec<Term<'_>> = judged
        .iter()
        .enumerate()
        .filter_map(|(v, j)| j.as_ref().map(|j| (v, j)))
        .flat_map(|(v, j)| {
            let local: Vec<usize> = (0..train.vehicles[v].axle_count).collect();
            j.wheels
                .as_ref()
                .map(|w| w.difference_terms(v, &local))
                .unwrap_or_default()
        })
        .collect();
    // Vehicle v's wheel terms are keyed 2v and 2v + 1: within a set that pairs, one covariance;
    // across sets, σ ≤ Σ σ_set.
    let sds_of = |terms: &[Term<'_>], shift: f64| -> (f64, f64) {
        sets.iter()
            .map(|s| {
                let t: Vec<Term<'_>> = terms
                    .iter()
                    .filter(|t| s.contains(&(t.key.0 / 2)))
                    .copied()
                    .collect();
                paired_sds(&t, shift)
            })
            .fold((0.0, 0.0), |acc, x| (acc.0 + x.0, acc.1 + x.1))
    };
    Some(side_to_side(
        &all,
        &sds_of,
        total_n,
        opts.estimator,
        k_factors,
        opts.wheel_load_ratio_limit,
    ))
}

/// The worst side-to-side judgement of a weighed vehicle: any of its wheelsets, running gears,
/// or the vehicle's own.
fn worst_imbalance(v: &VehicleWeight, axles: &[Option<AxleEstimate>]) -> LimitStatus {
    axles[v.first_axle..v.first_axle + v.axle_count]
        .iter()
        .flatten()
        .filter_map(|a| a.side_to_side.as_ref())
        .chain(
            v.running_gears
                .iter()
                .filter_map(|g| g.side_to_side.as_ref()),
        )
        .chain(v.side_to_side.as_ref())
        .map(|d| d.imbalance)
        .fold(LimitStatus::Within, LimitStatus::worst)
}

/// The vehicles over, and possibly over, by `status` (none: not judged), in running order: the
/// one summary of overloads and of imbalances.
fn summarize(
    vehicles: &[VehicleWeight],
    status: impl Fn(&VehicleWeight) -> Option<LimitStatus>,
) -> OverloadSummary {
    let mut s = OverloadSummary::default();
    for v in vehicles {
        let r = || VehiclePosition {
            position: v.position,
            vehicle: v.vehicle.clone(),
        };
        match status(v) {
            Some(LimitStatus::Over) => s.over.push(r()),
            Some(LimitStatus::PossiblyOver) => s.possibly_over.push(r()),
            _ => {}
        }
    }
    s
}

/// Why a vehicle was left unweighed, as the weighing found it.
struct Missing {
    reason: UnweighedReason,
    detail: String,
    request: Option<serde_json::Value>,
    /// Why the calibrations given that were looked at do not apply, if any said why.
    notes: Vec<String>,
}

/// An unweighed vehicle: its place, its axles' measured means, null totals and the reason.
fn unweighed_vehicle(
    train: &TrainAxles,
    pos: usize,
    g: &VehicleGroup,
    missing: &Missing,
) -> VehicleWeight {
    let measured_n = train.readings_n[g.first_axle..g.first_axle + g.axle_count]
        .iter()
        .map(|r| r.iter().sum::<f64>() / r.len().max(1) as f64)
        .collect();
    VehicleWeight {
        vehicle: name_of(g).map(str::to_string),
        position: pos,
        first_axle: g.first_axle,
        axle_count: g.axle_count,
        identification: g.identification,
        candidates: g.candidates.clone(),
        calibration: None,
        method: None,
        speed_mps: group_speed(train, g),
        calibration_speed_mps: None,
        interpolated_between_mps: None,
        k: None,
        estimate_n: None,
        min_n: None,
        max_n: None,
        mean_axle_load_n: None,
        mean_axle_load_min_n: None,
        mean_axle_load_max_n: None,
        running_gears: Vec::new(),
        length_over_buffers_m: None,
        mass_per_metre: None,
        limit: None,
        side_to_side: None,
        unweighed: Some(Unweighed {
            reason: missing.reason,
            detail: missing.detail.clone(),
            measured_n,
            calibration_request: missing.request.clone(),
        }),
    }
}

/// A type as the refusals and warnings name it: its name, else what identification found.
fn type_label(g: &VehicleGroup) -> String {
    match name_of(g) {
        Some(n) => n.to_string(),
        None => format!(
            "{} {}-axle vehicle",
            match g.identification {
                Identification::Ambiguous => "ambiguous",
                _ => "unidentified",
            },
            g.axle_count
        ),
    }
}

/// The warnings of an incomplete train: which end of the record is too near it, and the
/// unweighed vehicles grouped by reason and type (one sentence per group, not per vehicle).
fn incomplete_warnings(
    train: &TrainAxles,
    vehicles: &[VehicleWeight],
    complete: bool,
) -> Vec<Warning> {
    let mut out = Vec::new();
    if let Some(r) = &train.record {
        for (end, (m, side)) in r.margins_m.iter().zip(["begins", "ends"]).enumerate() {
            if *m < r.quiet_m {
                out.push(Warning::new(
                    WarningCode::RecordEdge,
                    format!(
                        "the record {side} {m:.1} m of travel from the train's {} axle, less than the quiet margin of {} m: the train may go on beyond the record's {}",
                        if end == 0 { "first" } else { "last" },
                        r.quiet_m,
                        if end == 0 { "start" } else { "end" }
                    ),
                ));
            }
        }
    }
    let mut groups: Vec<(UnweighedReason, String, Vec<usize>)> = Vec::new();
    for v in vehicles {
        let Some(u) = &v.unweighed else { continue };
        let label = type_label(&train.vehicles[v.position]);
        match groups
            .iter_mut()
            .find(|(r, l, _)| *r == u.reason && *l == label)
        {
            Some((_, _, p)) => p.push(v.position),
            None => groups.push((u.reason, label, vec![v.position])),
        }
    }
    for (reason, label, pos) in &groups {
        let (speeds_lo, speeds_hi) = pos
            .iter()
            .map(|&p| vehicles[p].speed_mps)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let why = match reason {
            UnweighedReason::CutByRecord => {
                "cut by the record (its axles inside are listed, not weighed)".to_string()
            }
            UnweighedReason::NoCalibration => format!(
                "no calibration given applies at {}; its calibration_request is what POST /v1/calibrations takes to cover it",
                speed_range(speeds_lo, speeds_hi)
            ),
            UnweighedReason::SpeedOutsideBand => format!(
                "its type's band does not cover {}; its calibration_request is a band that does",
                speed_range(speeds_lo, speeds_hi)
            ),
            UnweighedReason::Unidentified => {
                "not identified, and no moving-mass calibration is given to judge it by".to_string()
            }
        };
        out.push(
            Warning::new(
                WarningCode::VehicleUnweighed,
                format!("not weighed ({label}): {why}"),
            )
            .vehicles(pos.iter().copied()),
        );
    }
    if !complete {
        let weighed = vehicles.iter().filter(|v| v.unweighed.is_none()).count();
        out.push(Warning::new(
            WarningCode::TrainIncomplete,
            format!(
                "the train is incomplete: its totals, overloads and imbalances are over the {weighed} weighed vehicle(s) of the {} in the record only, and say nothing of the others",
                vehicles.len()
            ),
        ));
    }
    out
}

fn speed_range(lo: f64, hi: f64) -> String {
    if hi - lo < 0.005 {
        format!("{lo:.2} m/s")
    } else {
        format!("{lo:.2}–{hi:.2} m/s")
    }
}

/// The refusal of a train of which no vehicle can be weighed: each missing type once, with the
/// speeds it ran at, short; naming `speed_mps` when every type lacks only a band covering its
/// speed, `passage` when every vehicle is cut, else `calibration_ids`.
fn nothing_weighed(train: &TrainAxles, chosen: &[Result<Chosen, Missing>]) -> InvalidInput {
    /// One missing type: its label, the worst reason, its speeds' range, its vehicles, the
    /// first vehicle's notes.
    struct Type<'a> {
        label: String,
        reason: UnweighedReason,
        lo: f64,
        hi: f64,
        n: usize,
        notes: &'a [String],
    }
    let mut types: Vec<Type<'_>> = Vec::new();
    for (g, c) in train.vehicles.iter().zip(chosen) {
        let Err(m) = c else { continue };
        if m.reason == UnweighedReason::CutByRecord {
            continue;
        }
        let (label, v) = (type_label(g), group_speed(train, g));
        match types.iter_mut().find(|t| t.label == label) {
            Some(t) => {
                t.lo = t.lo.min(v);
                t.hi = t.hi.max(v);
                t.n += 1;
                if m.reason != UnweighedReason::SpeedOutsideBand {
                    t.reason = m.reason;
                }
            }
            None => types.push(Type {
                label,
                reason: m.reason,
                lo: v,
                hi: v,
                n: 1,
                notes: &m.notes,
            }),
        }
    }
    if types.is_empty() {
        return InvalidInput::new(
            "passage",
            "no vehicle lies wholly inside the record: nothing can be weighed",
        );
    }
    let field = if types
        .iter()
        .all(|t| t.reason == UnweighedReason::SpeedOutsideBand)
    {
        "speed_mps"
    } else {
        "calibration_ids"
    };
    let list: Vec<String> = types
        .iter()
        .map(
            |Type {
                 label,
                 reason,
                 lo,
                 hi,
                 n,
                 notes,
             }| {
                format!(
                    "{label} at {}{}{}{}",
                    speed_range(*lo, *hi),
                    if *n > 1 {
                        format!(" ×{n}")
                    } else {
                        String::new()
                    },
                    if *reason == UnweighedReason::SpeedOutsideBand {
                        " (outside its band)"
                    } else {
                        ""
                    },
                    if notes.is_empty() {
                        String::new()
                    } else {
                        format!(" [{}]", notes.join("; "))
                    }
                )
            },
        )
        .collect();
    InvalidInput::new(
        field,
        format!(
            "no vehicle can be weighed; no calibration given covers {}: calibrate each type (method vehicle, a band covering its speed), or give a moving-mass calibration",
            list.join(", ")
        ),
    )
}

/// The group's train type: the one candidate of a given or identified group; none otherwise.
fn name_of(g: &VehicleGroup) -> Option<&str> {
    match g.identification {
        Identification::Given | Identification::Identified => {
            g.candidates.first().map(String::as_str)
        }
        Identification::Ambiguous | Identification::Unidentified => None,
    }
}

/// The mean of the group's axles' speeds.
fn group_speed(train: &TrainAxles, g: &VehicleGroup) -> f64 {
    let s = &train.speeds_mps[g.first_axle..g.first_axle + g.axle_count];
    s.iter().sum::<f64>() / s.len() as f64
}

fn in_vehicle(e: InvalidInput, pos: usize, g: &VehicleGroup) -> InvalidInput {
    InvalidInput::new(
        e.field,
        format!(
            "vehicle {pos} ({}, axles {}–{}): {}",
            name_of(g).unwrap_or("unnamed"),
            g.first_axle,
            g.first_axle + g.axle_count - 1,
            e.message
        ),
    )
}

/// The group as one passage: its axles' readings, its speed, its axle positions (measured, else
/// its definition's), its M_r (the passage's, else its definition's; for a vehicle of unknown
/// definition judged by a moving mass, M_r = M_s is assumed and flagged).
fn measured<'a>(
    train: &'a TrainAxles,
    g: &VehicleGroup,
    cal: &Calibration,
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
) -> (Measured<'a>, Vec<Warning>) {
    let r = g.first_axle..g.first_axle + g.axle_count;
    let def = name_of(g)
        .and_then(lookup)
        .filter(|d| d.axles.len() == g.axle_count);
    let mut w = Vec::new();
    let masses = match (&train.unsprung_mass_kg, &def) {
        (Some(m), _) => Some(m[r.clone()].to_vec()),
        (None, Some(d)) => Some(d.unsprung_masses()),
        (None, None) if cal.method == CalibrationMethod::MovingMass => {
            w.push(Warning::new(
                WarningCode::UnsprungMassAssumed,
                format!(
                    "its unsprung mass is unknown (no definition and none in the passage): M_r = M_s = {} kg of the moving-mass calibration is assumed, so its interval does not carry its own unsprung mass",
                    cal.unsprung_mass_kg[0]
                ),
            ));
            Some(vec![cal.unsprung_mass_kg[0]; g.axle_count])
        }
        (None, None) => None,
    };
    let positions = group_positions(train, g).or_else(|| def.map(|d| d.axle_positions()));
    (
        Measured {
            speed_mps: group_speed(train, g),
            readings: Cow::Borrowed(&train.readings_n[r.clone()]),
            unsprung_mass_kg: masses,
            axle_positions_m: positions,
            noise_from_signals: train.noise_from_signals,
            rail_noise_from_signals: train.rail_noise_from_signals,
            warnings: Vec::new(),
            impacts: train.impacts.as_ref().map(|d| d[r.clone()].to_vec()),
            wheel_impacts: train
                .wheel_impacts
                .as_ref()
                .map(|w| w.each_ref().map(|d| d[r.clone()].to_vec())),
            rails: train.rails.as_ref().map(|[l, r]| {
                [
                    Cow::Borrowed(&l[g.first_axle..g.first_axle + g.axle_count]),
                    Cow::Borrowed(&r[g.first_axle..g.first_axle + g.axle_count]),
                ]
            }),
        },
        w,
    )
}

/// The group's measured axle positions from its own leading axle.
fn group_positions(train: &TrainAxles, g: &VehicleGroup) -> Option<Vec<f64>> {
    train.axle_positions_m.as_ref().map(|p| {
        let s = &p[g.first_axle..g.first_axle + g.axle_count];
        s.iter().map(|x| x - s[0]).collect()
    })
}

/// Whether a `vehicle`-method calibration applies to the group of type `name`: its train type,
/// axle count and spacings (`match_vehicle`, docs/model.md §8). `Err` says why not.
fn vehicle_fits(cal: &Calibration, name: &str, m: &Measured) -> Result<Option<Warning>, String> {
    if cal.method != CalibrationMethod::Vehicle || cal.vehicle != name {
        return Err(String::new());
    }
    if cal.static_n.len() != m.readings.len() {
        return Err(format!(
            "a calibration of {name} has {} axles, the vehicle {}",
            cal.static_n.len(),
            m.readings.len()
        ));
    }
    match_vehicle(cal, m, Some(name)).map_err(|e| e.message)
}

/// The calibration that applies to the group at its speed (module doc); `Err` says why none does
/// and what to calibrate.
fn choose(
    cals: &[&CalibrationDocument],
    train: &TrainAxles,
    g: &VehicleGroup,
    lookup: &dyn Fn(&str) -> Option<Vehicle>,
) -> Result<Chosen, Missing> {
    let v = group_speed(train, g);
    let name = name_of(g);
    let mut notes = Vec::new();
    let usable = usable_calibrations(cals, &mut notes);
    // Whether a band of the type fits the vehicle but not its speed.
    let mut band_outside = false;
    if let Some(name) = name {
        // The probe's readings only carry the count; the spacings come from the group.
        let probe = |cal: &Calibration| {
            let (m, _) = measured(train, g, cal, lookup);
            vehicle_fits(cal, name, &m)
        };
        let of_type = choose_of_type(cals, &usable, &probe, name, v, &mut notes);
        band_outside = of_type.band_outside;
        if let Some(c) = of_type.chosen {
            return Ok(c);
        }
    }
    if let Some(c) = choose_moving_mass(cals, &usable, v, &notes) {
        return Ok(with_fallback_note(c, name));
    }
    Err(missing(cals, g, name, v, notes, band_outside))
}

/// Which calibrations may be chosen: a calibration of one profile has no Std, so no interval,
/// and is never chosen (noted in `notes`).
fn usable_calibrations(cals: &[&CalibrationDocument], notes: &mut Vec<String>) -> Vec<bool> {
    cals.iter()
        .enumerate()
        .map(|(i, doc)| {
            let profiles = match doc {
                CalibrationDocument::Single(c) => c.profiles,
                CalibrationDocument::Band(b) => b.by_speed.first().map_or(0, |c| c.profiles),
            };
            if profiles < 2 {
                notes.push(format!(
                    "calibration {i} has {profiles} profile(s): no Std, so no interval"
                ));
            }
            profiles >= 2
        })
        .collect()
}

/// Whether a band's speeds (ascending) cover `v`.
fn covers(speeds: &[f64], v: f64) -> bool {
    speeds.first().is_some_and(|&a| a <= v) && speeds.last().is_some_and(|&b| v <= b)
}

/// Band calibration `i` interpolated at `v`, with `warnings` (`None` if it cannot be).
fn band_at(
    i: usize,
    b: &crate::band::BandCalibration,
    v: f64,
    warnings: Vec<Warning>,
) -> Option<Chosen> {
    b.at(v).ok().map(|(cal, between)| Chosen {
        index: i,
        cal,
        between: Some(between),
        warnings,
    })
}

/// A calibration that is not of the group's type says nothing (`why` empty); one of its type
/// that does not fit says why in `notes`.
fn note_misfit(notes: &mut Vec<String>, i: usize, why: &str) {
    if !why.is_empty() {
        notes.push(format!("calibration {i} does not fit: {why}"));
    }
}

/// What the search among the group's own type's calibrations found.
struct OfType {
    chosen: Option<Chosen>,
    /// Whether a band of the type fits the vehicle but not its speed.
    band_outside: bool,
}

/// A `vehicle`-method calibration of type `name` that fits the group (`probe`): a band covering
/// `v`, else the single one nearest in speed. Why the others do not apply goes into `notes`.
fn choose_of_type(
    cals: &[&CalibrationDocument],
    usable: &[bool],
    probe: &dyn Fn(&Calibration) -> Result<Option<Warning>, String>,
    name: &str,
    v: f64,
    notes: &mut Vec<String>,
) -> OfType {
    let mut band_outside = false;
    let mut nearest: Option<(usize, f64, Vec<Warning>)> = None;
    for (i, doc) in cals.iter().enumerate().filter(|(i, _)| usable[*i]) {
        match doc {
            CalibrationDocument::Band(b) => {
                let Some(first) = b.by_speed.first() else {
                    continue;
                };
                match probe(first) {
                    Ok(w) if covers(&b.speeds_mps, v) => {
                        if let Some(c) = band_at(i, b, v, w.into_iter().collect()) {
                            return OfType {
                                chosen: Some(c),
                                band_outside,
                            };
                        }
                    }
                    Ok(_) => {
                        band_outside = true;
                        notes.push(format!(
                            "calibration {i} of {name} covers {}–{} m/s, not {v:.2} m/s",
                            b.speeds_mps[0],
                            b.speeds_mps[b.speeds_mps.len() - 1]
                        ))
                    }
                    Err(why) => note_misfit(notes, i, &why),
                }
            }
            CalibrationDocument::Single(c) => match probe(c) {
                Ok(w) => {
                    let d = (c.speed_mps - v).abs();
                    if nearest.as_ref().is_none_or(|(_, e, _)| d < *e) {
                        nearest = Some((i, d, w.into_iter().collect()));
                    }
                }
                Err(why) => note_misfit(notes, i, &why),
            },
        }
    }
    let chosen = match nearest {
        Some((i, _, w)) => match &cals[i] {
            CalibrationDocument::Single(c) => Some(Chosen {
                index: i,
                cal: (**c).clone(),
                between: None,
                warnings: notes_as_warnings(notes).chain(w).collect(),
            }),
            CalibrationDocument::Band(_) => None,
        },
        None => None,
    };
    OfType {
        chosen,
        band_outside,
    }
}

/// A moving-mass calibration: a band covering `v`, else the single one nearest in speed; the
/// `notes` so far as its warnings.
fn choose_moving_mass(
    cals: &[&CalibrationDocument],
    usable: &[bool],
    v: f64,
    notes: &[String],
) -> Option<Chosen> {
    let mut nearest: Option<(usize, f64)> = None;
    for (i, doc) in cals.iter().enumerate().filter(|(i, _)| usable[*i]) {
        match doc {
            CalibrationDocument::Band(b)
                if b.method == CalibrationMethod::MovingMass && covers(&b.speeds_mps, v) =>
            {
                if let Some(c) = band_at(i, b, v, notes_as_warnings(notes).collect()) {
                    return Some(c);
                }
            }
            CalibrationDocument::Single(c) if c.method == CalibrationMethod::MovingMass => {
                let d = (c.speed_mps - v).abs();
                if nearest.is_none_or(|(_, e)| d < e) {
                    nearest = Some((i, d));
                }
            }
            _ => {}
        }
    }
    let (i, _) = nearest?;
    match &cals[i] {
        CalibrationDocument::Single(c) => Some(Chosen {
            index: i,
            cal: (**c).clone(),
            between: None,
            warnings: notes_as_warnings(notes).collect(),
        }),
        CalibrationDocument::Band(_) => None,
    }
}

/// Why no calibration applies to the group at `v`, and the calibration request that would.
fn missing(
    cals: &[&CalibrationDocument],
    g: &VehicleGroup,
    name: Option<&str>,
    v: f64,
    notes: Vec<String>,
    band_outside: bool,
) -> Missing {
    let axles = format!(
        "axles {}–{}, {v:.2} m/s",
        g.first_axle,
        g.first_axle + g.axle_count - 1
    );
    let mut what = match name {
        Some(n) => format!(
            "{n}, {axles}: calibrate {n} (method vehicle, a band covering {v:.2} m/s), or give a moving-mass calibration"
        ),
        None => format!(
            "{} vehicle of {} axles, {axles}: give a moving-mass calibration (a vehicle-method one applies only to a named train type)",
            match g.identification {
                Identification::Ambiguous => "an ambiguous",
                _ => "an unidentified",
            },
            g.axle_count
        ),
    };
    if !notes.is_empty() {
        what.push_str(&format!(" [{}]", notes.join("; ")));
    }
    let (reason, request) = match name {
        Some(n) => (
            if band_outside {
                UnweighedReason::SpeedOutsideBand
            } else {
                UnweighedReason::NoCalibration
            },
            calibration_request(cals, n, CalibrationMethod::Vehicle, v),
        ),
        None => (
            UnweighedReason::Unidentified,
            calibration_request(cals, MOVING_MASS, CalibrationMethod::MovingMass, v),
        ),
    };
    Missing {
        reason,
        detail: what,
        request: Some(request),
        notes,
    }
}

/// The preset a moving-mass calibration is made of.
const MOVING_MASS: &str = "moving-mass";

/// The `POST /v1/calibrations` body that would cover a vehicle of type `vehicle` at `speed_mps`:
/// the method and a band over the speed, on the profiles, track class and site of the first
/// calibration given (so that its samples pair with theirs, docs/model.md §8). The service puts
/// its `site_id` in place of the site when the train names one.
fn calibration_request(
    cals: &[&CalibrationDocument],
    vehicle: &str,
    method: CalibrationMethod,
    speed_mps: f64,
) -> serde_json::Value {
    let mut body = serde_json::json!({
        "vehicle": vehicle,
        "method": method,
        "speeds_mps": covering_band(speed_mps),
    });
    let reference = cals.iter().find_map(|d| match d {
        CalibrationDocument::Single(c) => Some(&**c),
        CalibrationDocument::Band(b) => b.by_speed.first(),
    });
    if let Some(c) = reference {
        body["track_class"] = c.track_class.into();
        body["profiles"] = c.profiles.into();
        body["seed"] = c.seed.into();
        if let Ok(site) = serde_json::to_value(&c.site) {
            body["site"] = site;
        }
        // A site calibration's source is the service's default at its site; a class one's is
        // said, so that the new calibration's profiles pair with the others'.
        if c.profile_source == ProfileSourceKind::Class {
            body["profile_source"] = c.profile_source.as_str().into();
        }
    }
    body
}

fn with_fallback_note(mut c: Chosen, name: Option<&str>) -> Chosen {
    c.warnings.push(Warning::new(
        WarningCode::MovingMassFallback,
        match name {
            Some(n) => format!(
                "no vehicle-method calibration of {n} applies: judged by the moving-mass calibration {}, which under-covers real vehicles (docs/model.md §7.2)",
                c.index
            ),
            None => format!(
                "not identified: judged by the moving-mass calibration {} through M_r/M_s, and flagged",
                c.index
            ),
        },
    ));
    c
}

/// Why the calibrations looked at and passed over do not apply, as the warnings of the one
/// chosen.
fn notes_as_warnings(notes: &[String]) -> impl Iterator<Item = Warning> + '_ {
    notes
        .iter()
        .map(|n| Warning::new(WarningCode::CalibrationNotApplicable, n.clone()))
}

/// A train's phase-1 axles, consistent: 1 to `MAX_TRAIN_AXLES` axles with one speed, reading
/// list (and position and M_r, when given) each; vehicles that tile the axles in order.
fn check_train(t: &TrainAxles) -> Result<(), InvalidInput> {
    let na = t.readings_n.len();
    if na == 0 || na > MAX_TRAIN_AXLES {
        return Err(InvalidInput::new(
            "passage.pair_readings_n",
            format!("must list 1 to {MAX_TRAIN_AXLES} axles (got {na})"),
        ));
    }
    if t.speeds_mps.len() != na {
        return Err(InvalidInput::new(
            "passage.speeds_mps",
            format!(
                "needs one speed per axle: {na} axles, {} speeds",
                t.speeds_mps.len()
            ),
        ));
    }
    if let Some(i) = t
        .speeds_mps
        .iter()
        .position(|v| !v.is_finite() || *v <= 0.0 || *v > MAX_SPEED_MPS)
    {
        return Err(InvalidInput::new(
            format!("passage.speeds_mps[{i}]"),
            format!("must be a finite number greater than 0 and at most {MAX_SPEED_MPS} m/s"),
        ));
    }
    for (j, r) in t.readings_n.iter().enumerate() {
        if r.is_empty() {
            return Err(InvalidInput::new(
                format!("passage.pair_readings_n[{j}]"),
                "has no usable reading",
            ));
        }
        if r.iter().any(|v| !v.is_finite() || v.abs() > MAX_READING_N) {
            return Err(InvalidInput::new(
                format!("passage.pair_readings_n[{j}]"),
                format!("must hold finite readings within ±{MAX_READING_N:e} N"),
            ));
        }
    }
    if let Some(p) = &t.axle_positions_m
        && (p.len() != na || p.iter().any(|x| !x.is_finite()))
    {
        return Err(InvalidInput::new(
            "passage.axle_positions_m",
            format!("needs one finite position per axle ({na})"),
        ));
    }
    if let Some(m) = &t.unsprung_mass_kg {
        check_unsprung_masses(m, na)?;
    }
    if let Some(rails) = &t.rails {
        for (name, x) in ["left", "right"].iter().zip(rails) {
            let field = format!("passage.rails.{name}.pair_readings_n");
            if x.len() != na {
                return Err(InvalidInput::new(
                    field,
                    format!(
                        "needs one reading list per axle: {na} axles, {} lists",
                        x.len()
                    ),
                ));
            }
            if let Some(j) = x.iter().position(|r| {
                r.is_empty() || r.iter().any(|v| !v.is_finite() || v.abs() > MAX_READING_N)
            }) {
                return Err(InvalidInput::new(
                    format!("{field}[{j}]"),
                    format!("must hold 1 or more finite readings within ±{MAX_READING_N:e} N"),
                ));
            }
        }
    }
    check_groups(
        t.vehicles.iter().map(|g| (g.first_axle, g.axle_count)),
        t.vehicles.len(),
        na,
    )
}

/// Vehicles that tile the train's `na` axles in running order, 1 to `MAX_TRAIN_VEHICLES` of
/// them, each of at least one axle.
pub(super) fn check_groups(
    groups: impl Iterator<Item = (usize, usize)>,
    count: usize,
    na: usize,
) -> Result<(), InvalidInput> {
    if count == 0 || count > MAX_TRAIN_VEHICLES {
        return Err(InvalidInput::new(
            "passage.vehicles",
            format!("must list 1 to {MAX_TRAIN_VEHICLES} vehicles (got {count})"),
        ));
    }
    let mut next = 0;
    for (i, (first, n)) in groups.enumerate() {
        if first != next || n == 0 {
            return Err(InvalidInput::new(
                format!("passage.vehicles[{i}]"),
                format!(
                    "must start at axle {next} (right after the vehicle before it) with at least one axle (got first_axle {first}, axle_count {n})"
                ),
            ));
        }
        next = match first.checked_add(n).filter(|&e| e <= na) {
            Some(e) => e,
            None => {
                return Err(InvalidInput::new(
                    format!("passage.vehicles[{i}].axle_count"),
                    format!(
                        "runs past the passage's {na} axles (first_axle {first}, axle_count {n})"
                    ),
                ));
            }
        };
    }
    if next != na {
        return Err(InvalidInput::new(
            "passage.vehicles",
            format!("cover {next} axles; the passage has {na}"),
        ));
    }
    Ok(())
}

fn check_finite(
    axles: &[AxleEstimate],
    vehicles: &[VehicleWeight],
    t: &VehicleEstimate,
) -> Result<(), InvalidInput> {
    let numbers = axles
        .iter()
        .flat_map(|a| [a.measured_n, a.estimate_n, a.min_n, a.max_n])
        .chain(
            vehicles
                .iter()
                .flat_map(|v| [v.estimate_n, v.min_n, v.max_n])
                .flatten(),
        )
        .chain([t.estimate_n, t.min_n, t.max_n]);
    if numbers.into_iter().any(|x| !x.is_finite()) {
        return Err(InvalidInput::new(
            "passage",
            "gives an interval that is not a finite number: check the readings and masses",
        ));
    }
    Ok(())
}
