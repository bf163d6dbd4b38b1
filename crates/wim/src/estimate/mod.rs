//! Phases 1 and 3: from a passage's readings (or raw pair signals) and a calibration to static
//! axle and vehicle loads with intervals (docs/model.md §7, paper Eq. 7).
//!
//! One job per piece: [`passage`] reads the passage into per-axle P_dyn,w and spreads, [`check`]
//! refuses what cannot be estimated, [`interval`] holds the named estimators (one axle's interval
//! and the vehicle total's), [`limit`] the EN 15528 line check, [`warnings`] what is flagged.

pub mod check;
pub(crate) mod interval;
pub mod limit;
pub mod passage;
pub mod warnings;

use serde::{Deserialize, Serialize};

use super::band::CalibrationRef;
use super::calibration::{Calibration, CalibrationMethod};
use crate::flats::detect::{
    AxleDetection, ImpactEstimate, ImpactLimits, judge, judge_wheel, worse,
};
use interval::{
    Factors, GaugeNoise, Rows, Standardized, Term, axle_interval, sum_interval, sum_variances,
    vehicle_interval,
};
pub(crate) use passage::{AxleReading, Measured};
pub(crate) use passage::{
    axle_readings, check_reading_lists, check_unsprung_masses, match_vehicle, measure,
    rail_readings,
};
use railwim_model::InvalidInput;
use railwim_model::rails::Rail;
use railwim_model::warning::Warning;

pub use super::stats::normal_quantile;
pub use limit::{GRAVITY_MPS2, LimitCheck, LimitStatus, LineCategory, LineClass, MASS_PER_METRE_T};
pub use passage::{
    AXLE_SPACING_TOLERANCE_M, PassageDocument, PassageInput, RawPassage, ReadingsPassage,
};

/// Physical bounds on what a passage may claim: readings within ±1e8 N (10,000 t), unsprung
/// masses up to 1e5 kg, speeds up to 1000 m/s, gauge noise up to 1e6 N. Beyond them the
/// arithmetic of an interval can overflow, and no wayside site measures such a thing.
pub const MAX_READING_N: f64 = 1e8;
pub const MAX_UNSPRUNG_MASS_KG: f64 = 1e5;
pub const MAX_SPEED_MPS: f64 = 1000.0;
pub const MAX_NOISE_N: f64 = 1e6;

/// The interval estimators (docs/model.md §7.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", value(rename_all = "kebab-case"))]
pub enum Estimator {
    /// A prediction interval: P_dyn,w = Q + r D, D a new draw of the calibration's N(μ, σ²)
    /// estimated from its N profiles (mean P_dyn,s, Std):
    /// Q ∈ P_dyn,w − r P_dyn,s ± k √(r² Std² + σ_m²/n), k = t_{N−1,(1+c)/2} √(1 + 1/N).
    #[default]
    Coherent,
    /// Eq. 7 exactly as printed: [P − r(P_s − z Std), P + r(P_s + z Std)].
    PaperEq7,
}

/// Options of an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateOptions {
    pub estimator: Estimator,
    pub confidence: f64,
    /// σ_m, the per-reading gauge noise (N); `None` takes it from raw signals' quiet parts, or 0.
    pub noise_n: Option<f64>,
    /// The line's EN 15528 category (`D4`): the axle-load letter checks every axle; the
    /// mass-per-metre class, in a train, every vehicle whose length over buffers is known.
    pub line_category: Option<LineClass>,
    /// The largest wheel-load ratio Q_max/Q_min within a wheelset, running gear or vehicle before
    /// a two-rail estimate flags an imbalance (docs/model.md §9; default
    /// [`DEFAULT_WHEEL_LOAD_RATIO_LIMIT`]).
    pub wheel_load_ratio_limit: f64,
    /// A train read from a raw record: the travel (m) of quiet record that must lie beyond its
    /// first and last pulse for it to be complete (default [`crate::train::QUIET_M`],
    /// docs/signals.md "Incomplete trains"). One vehicle's estimate does not use it.
    pub quiet_m: f64,
    /// The wheel-force limits of a seen flat's alarm: the site's `impact_limits_n`, or the
    /// defaults (docs/model.md §12 "Alarms").
    pub impact_limits: ImpactLimits,
}

/// The default imbalance limit: a wheel-load ratio of 1.25:1 within a wheelset, the common
/// loading rule for wagons (docs/model.md §9 says where it comes from).
pub const DEFAULT_WHEEL_LOAD_RATIO_LIMIT: f64 = 1.25;

impl Default for EstimateOptions {
    fn default() -> Self {
        Self {
            estimator: Estimator::Coherent,
            confidence: 0.95,
            noise_n: None,
            line_category: None,
            wheel_load_ratio_limit: DEFAULT_WHEEL_LOAD_RATIO_LIMIT,
            quiet_m: crate::train::QUIET_M,
            impact_limits: ImpactLimits::default(),
        }
    }
}

/// The weighing options as a request gives them, each one optional: the one type that a single
/// estimate's request, a train's request (its JSON body and its query), and `railwim estimate`
/// fill in (docs/interface.md "Weighing options"). [`WeighingOptions::resolve`] applies the
/// defaults and checks the ranges, once, for every face. The doc comments are the command
/// line's help.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct WeighingOptions {
    /// Interval estimator [default: coherent]
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub estimator: Option<Estimator>,
    /// Confidence level of the intervals, in (0, 1) [default: 0.95]
    #[cfg_attr(feature = "clap", arg(long, allow_hyphen_values = true))]
    pub confidence: Option<f64>,
    /// Gauge noise per reading σ_m (N) [default: from raw signals' quiet parts, else 0]
    #[cfg_attr(
        feature = "clap",
        arg(long = "noise-n", value_name = "SIGMA", allow_hyphen_values = true)
    )]
    pub noise_n: Option<f64>,
    /// EN 15528 line category: A 16 t … E 25 t per axle, any case; with the mass-per-metre class
    /// (D4: 22.5 t and 8.0 t/m) each vehicle of a train whose length over buffers is known too
    #[cfg_attr(
        feature = "clap",
        arg(long = "line-category", value_name = "CATEGORY", value_parser = LineClass::parse_any_case)
    )]
    pub line_category: Option<LineClass>,
    /// Two-rail sites: the wheel-load ratio Q_max/Q_min (> 1) beyond which a wheelset, running
    /// gear or vehicle is flagged as badly loaded [default: 1.25]
    #[cfg_attr(
        feature = "clap",
        arg(
            long = "wheel-load-ratio-limit",
            value_name = "RATIO",
            allow_hyphen_values = true
        )
    )]
    pub wheel_load_ratio_limit: Option<f64>,
    /// A train's raw record: the travel (m) of quiet record that must lie beyond its first and
    /// last pulse for it to be complete, 0 to 1000 [default: 20]
    #[cfg_attr(
        feature = "clap",
        arg(long = "quiet-m", value_name = "METRES", allow_hyphen_values = true)
    )]
    pub quiet_m: Option<f64>,
}

impl WeighingOptions {
    /// The options with their defaults, checked: a value out of range is refused naming its
    /// field (before any calibration is looked up).
    pub fn resolve(self) -> Result<EstimateOptions, InvalidInput> {
        let d = EstimateOptions::default();
        let opts = EstimateOptions {
            estimator: self.estimator.unwrap_or(d.estimator),
            confidence: self.confidence.unwrap_or(d.confidence),
            noise_n: self.noise_n,
            line_category: self.line_category,
            wheel_load_ratio_limit: self
                .wheel_load_ratio_limit
                .unwrap_or(d.wheel_load_ratio_limit),
            quiet_m: self.quiet_m.unwrap_or(d.quiet_m),
            impact_limits: d.impact_limits,
        };
        check::options(&opts)?;
        Ok(opts)
    }
}

/// One wheel's static load estimate at a two-rail site (docs/model.md §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct WheelEstimate {
    /// The mean of the wheel's readings on its rail (N).
    pub measured_n: f64,
    pub estimate_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// n: the readings averaged.
    pub readings: usize,
    /// The wheel's wheel-flat impact as the site saw it on its rail (docs/interface.md "Wheel
    /// flats"); absent in estimates stored before wheels' impacts were looked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact: Option<ImpactEstimate>,
}

/// The two wheels of an axle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct WheelEstimates {
    pub left: WheelEstimate,
    pub right: WheelEstimate,
}

/// The side-to-side difference of a wheelset, running gear, vehicle or train (docs/model.md §9):
/// ΔQ = Q_L − Q_R with its interval, and the ratio ΔQ/(Q_L + Q_R) with its interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct SideToSide {
    /// ΔQ = Q_L − Q_R (N).
    pub difference_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// ΔQ/(Q_L + Q_R): 0 balanced, ±1 all on one side.
    pub ratio: f64,
    pub ratio_min: f64,
    pub ratio_max: f64,
    /// Q_max/Q_min of the two sides' estimates (1 balanced).
    pub wheel_load_ratio: f64,
    /// The limit on Q_max/Q_min it was checked against.
    pub wheel_load_ratio_limit: f64,
    /// Where the ratio's interval stands against the limit: `over` when the whole interval of
    /// |ΔQ|/(Q_L + Q_R) lies beyond (L − 1)/(L + 1), L the wheel-load ratio limit.
    pub imbalance: LimitStatus,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct AxleEstimate {
    /// P_dyn,w: the mean of the axle's readings (N).
    pub measured_n: f64,
    /// The static axle load estimate P_dyn,w − (M_r/M_s) P_dyn,s (N).
    pub estimate_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// n: the readings averaged.
    pub readings: usize,
    /// Spread of the readings along the site (diagnostic; it is dynamics already inside Std).
    pub readings_std_n: f64,
    pub unsprung_mass_kg: f64,
    /// M_r/M_s applied.
    pub mass_ratio: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit: Option<LimitCheck>,
    /// At a two-rail site with a two-rail calibration: each wheel's static load.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheels: Option<WheelEstimates>,
    /// At a two-rail site with a two-rail calibration: the wheelset's side-to-side difference.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_to_side: Option<SideToSide>,
    /// The axle's wheel-flat impact as the site saw it (docs/interface.md "Wheel flats"); absent
    /// in estimates stored before impacts were looked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact: Option<ImpactEstimate>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct VehicleEstimate {
    pub estimate_n: f64,
    pub min_n: f64,
    pub max_n: f64,
    /// The vehicle's side-to-side difference (two-rail estimates).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_to_side: Option<SideToSide>,
}

/// An estimate (docs/interface.md `estimate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct Estimate {
    pub estimator: Estimator,
    #[cfg_attr(feature = "schema", schema(example = 0.95))]
    pub confidence: f64,
    /// The normal quantile z = Φ⁻¹((1 + c)/2) (1.96 for 95 %): paper-eq7's factor.
    pub z: f64,
    /// The factor the estimator's half-width uses: for coherent, the prediction factor
    /// k = t_{N−1,(1+c)/2} √(1 + 1/N) of the calibration's N profiles (2.0296 for N = 50 at
    /// 95 %); for paper-eq7, z. 0 in estimates stored before it was reported.
    #[serde(default)]
    pub k: f64,
    pub speed_mps: f64,
    pub axles: Vec<AxleEstimate>,
    /// Sum of the axles; its half-width from the calibration's covariance between axles.
    pub vehicle: VehicleEstimate,
    /// Axle positions from the leading one, when found from raw signals (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axle_positions_m: Option<Vec<f64>>,
    /// σ_m used (N).
    pub reading_noise_n: f64,
    /// The calibration's speed; for a band, the measured speed it was interpolated at.
    pub calibration_speed_mps: f64,
    /// For a band calibration: the two calibrated speeds the statistics were interpolated between
    /// (equal when the measured speed is a calibrated one), m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interpolated_between_mps: Option<[f64; 2]>,
    /// The running gears (bogies, or single axles), each with its side-to-side difference: only
    /// in two-rail estimates (docs/model.md §9).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub running_gears: Option<Vec<RunningGearSides>>,
    pub warnings: Vec<Warning>,
}

/// A running gear of a two-rail estimate: its axles and side-to-side difference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct RunningGearSides {
    /// Axle indices (0 = leading).
    pub axles: Vec<usize>,
    pub side_to_side: SideToSide,
}

/// Estimates the static loads of a passage from a single-speed calibration; the passage names no
/// train type (see [`estimate_with`]).
pub fn estimate(
    cal: &Calibration,
    passage: &PassageInput,
    opts: EstimateOptions,
) -> Result<Estimate, InvalidInput> {
    estimate_with(cal.into(), passage, None, opts)
}

/// Estimates the static loads of a passage document (a passage and, when named, its train type)
/// from a single-speed or band calibration document.
pub fn estimate_document(
    cal: &super::band::CalibrationDocument,
    passage: &PassageDocument,
    opts: EstimateOptions,
) -> Result<Estimate, InvalidInput> {
    estimate_with(
        cal.into(),
        &passage.passage,
        passage.vehicle.as_deref(),
        opts,
    )
}

/// Estimates the static loads of a passage from a calibration of either kind. A band calibration
/// is interpolated at the passage's measured speed (outside the band: refused, naming
/// `speed_mps`); a `vehicle`-method calibration must match the passage's train type
/// (`passage_vehicle`, the passage's own name for it, when known) and axle spacings, else the
/// error names `passage`.
pub fn estimate_with(
    cal: CalibrationRef<'_>,
    passage: &PassageInput,
    passage_vehicle: Option<&str>,
    opts: EstimateOptions,
) -> Result<Estimate, InvalidInput> {
    check::options(&opts)?;
    let m = measure(passage)?;
    match cal {
        CalibrationRef::Single(c) => estimate_measured(c, m, passage_vehicle, opts, None),
        CalibrationRef::Band(b) => {
            let (c, between) = b.at(m.speed_mps)?;
            estimate_measured(&c, m, passage_vehicle, opts, Some(between))
        }
    }
}

/// Each axle's estimate and interval (and its line check when `opts` names a category).
pub(crate) fn axle_estimates(
    cal: &Calibration,
    readings: &[passage::AxleReading],
    opts: &EstimateOptions,
    factors: Factors,
    noise: f64,
) -> Vec<AxleEstimate> {
    let rows = Rows::axles(cal);
    readings
        .iter()
        .map(|a| {
            let (estimate_n, min_n, max_n) = axle_interval(rows, a, opts.estimator, factors, noise);
            AxleEstimate {
                measured_n: a.measured_n,
                estimate_n,
                min_n,
                max_n,
                readings: a.readings,
                readings_std_n: a.spread_n,
                unsprung_mass_kg: a.unsprung_mass_kg,
                mass_ratio: a.mass_ratio,
                limit: opts.line_category.map(|c| c.axle.check(min_n, max_n)),
                wheels: None,
                side_to_side: None,
                impact: Some(ImpactEstimate::unseen(0.0)),
            }
        })
        .collect()
}

/// Each axle's `impact` from its detection (none given: a passage without raw signals, nothing
/// seen and nothing covered), judged at `speed_mps` against `limits`.
pub(crate) fn attach_impacts(
    axles: &mut [AxleEstimate],
    impacts: Option<&[AxleDetection]>,
    speed_mps: f64,
    limits: &ImpactLimits,
) {
    let Some(d) = impacts else {
        return;
    };
    for (a, d) in axles.iter_mut().zip(d) {
        a.impact = Some(judge(
            d,
            speed_mps,
            a.estimate_n,
            a.unsprung_mass_kg,
            limits,
        ));
    }
}

/// At a two-rail site, each wheel's `impact` from its detection on its rail (`impacts`, per rail
/// per axle; none given: a passage without raw signals), judged at `speed_mps` against the default
/// limits on the wheel's own peak, its static load the wheel's estimate (half the axle's when the
/// calibration is lumped and the wheels are not weighed); the axle's `impact` is the worse of its
/// two wheels' ([`worse`]). Call it once the wheels are attached.
pub(crate) fn attach_wheel_impacts(
    axles: &mut [AxleEstimate],
    impacts: Option<&[Vec<AxleDetection>; 2]>,
    speed_mps: f64,
    limits: &ImpactLimits,
) {
    let Some(d) = impacts else {
        return;
    };
    for (j, a) in axles.iter_mut().enumerate() {
        let judged = Rail::BOTH.map(|rail| {
            let load_n = a
                .wheels
                .as_ref()
                .map_or(0.5 * a.estimate_n, |w| match rail {
                    Rail::Left => w.left.estimate_n,
                    Rail::Right => w.right.estimate_n,
                });
            d[rail.index()]
                .get(j)
                .map(|d| judge_wheel(d, speed_mps, load_n, a.unsprung_mass_kg, limits))
        });
        let [Some(left), Some(right)] = judged else {
            continue;
        };
        a.impact = Some(worse(&left, &right));
        if let Some(w) = a.wheels.as_mut() {
            w.left.impact = Some(left);
            w.right.impact = Some(right);
        }
    }
}

fn estimate_measured(
    cal: &Calibration,
    m: Measured<'_>,
    passage_vehicle: Option<&str>,
    opts: EstimateOptions,
    between: Option<[f64; 2]>,
) -> Result<Estimate, InvalidInput> {
    crate::calibration::check_calibration(cal)?;
    let factors = Factors::new(cal, opts.estimator, opts.confidence)?;
    let matched = match_vehicle(cal, &m, passage_vehicle)?;
    let readings = axle_readings(cal, &m)?;
    let gauge = GaugeNoise::of(
        opts.noise_n,
        m.noise_from_signals,
        m.rail_noise_from_signals,
        m.rails.is_some(),
    );
    let noise = gauge.axle_n;

    let mut axles = axle_estimates(cal, &readings, &opts, factors, noise);
    attach_impacts(
        &mut axles,
        m.impacts.as_deref(),
        m.speed_mps,
        &opts.impact_limits,
    );
    let estimates: Vec<f64> = axles.iter().map(|a| a.estimate_n).collect();
    let z = Standardized::of(Rows::axles(cal));
    let mut vehicle = vehicle_interval(
        Rows::axles(cal),
        &z,
        &readings,
        &estimates,
        opts.estimator,
        factors,
        noise,
    );
    let wheels = judge_wheels(cal, &readings, m.rails(), &opts, factors, gauge.rails_n)?;
    let mut running_gears = None;
    if let Some(w) = &wheels {
        w.attach(0, &mut axles, &opts, factors);
        let all: Vec<usize> = (0..axles.len()).collect();
        vehicle.side_to_side = Some(w.sides(0, &all, vehicle.estimate_n, &opts, factors));
        // A vehicle-method calibration's running gears are the passage's (the same train type).
        if cal.method == CalibrationMethod::Vehicle
            && let Some(cw) = &cal.wheels
        {
            running_gears = Some(
                cw.running_gears
                    .iter()
                    .map(|g| {
                        let total: f64 = g.iter().map(|&j| axles[j].estimate_n).sum();
                        RunningGearSides {
                            axles: g.clone(),
                            side_to_side: w.sides(0, g, total, &opts, factors),
                        }
                    })
                    .collect(),
            );
        }
    }
    attach_wheel_impacts(
        &mut axles,
        m.wheel_impacts.as_ref(),
        m.speed_mps,
        &opts.impact_limits,
    );

    let numbers = axles
        .iter()
        .flat_map(|a| [a.measured_n, a.estimate_n, a.min_n, a.max_n])
        .chain([vehicle.estimate_n, vehicle.min_n, vehicle.max_n]);
    if numbers.into_iter().any(|x| !x.is_finite()) {
        return Err(InvalidInput::new(
            "passage",
            "gives an interval that is not a finite number: check the readings and masses",
        ));
    }
    let warnings = m
        .warnings
        .into_iter()
        .chain(matched)
        .chain(
            between
                .is_none()
                .then(|| warnings::speed(m.speed_mps, cal.speed_mps))
                .flatten(),
        )
        .chain(warnings::inverted_eq7(opts.estimator, &axles))
        .chain(warnings::wheels_uncalibrated(m.rails.is_some(), cal))
        .chain(warnings::per_metre_unchecked(opts.line_category))
        .collect();
    Ok(Estimate {
        estimator: opts.estimator,
        confidence: opts.confidence,
        z: factors.z,
        k: factors.k,
        speed_mps: m.speed_mps,
        axles,
        vehicle,
        running_gears,
        axle_positions_m: m.axle_positions_m,
        reading_noise_n: noise,
        calibration_speed_mps: cal.speed_mps,
        interpolated_between_mps: between,
        warnings,
    })
}

/// The wheels of a passage judged by a two-rail calibration: each rail's rows of the calibration
/// (its wheels', borrowed), its readings per axle, each wheel's (estimate, min, max) and each
/// rail's gauge noise σ_m (N).
pub(crate) struct JudgedWheels<'a> {
    pub rows: [Rows<'a>; 2],
    /// Each rail's samples standardized, for the sums over its wheels.
    pub z: [Standardized; 2],
    pub readings: [Vec<AxleReading>; 2],
    pub intervals: [Vec<(f64, f64, f64)>; 2],
    pub noise_n: [f64; 2],
}

/// Each wheel of a passage with per-rail readings (`rails`, per rail per axle), judged by the
/// two-rail calibration `cal` with the per-axle estimator as is on each rail's rows; `axles` are
/// the passage's axle readings, whose calibration rows and masses each rail's wheels share.
/// `None` when the passage or the calibration is lumped.
pub(crate) fn judge_wheels<'a>(
    cal: &'a Calibration,
    axles: &[AxleReading],
    rails: Option<[&[Vec<f64>]; 2]>,
    opts: &EstimateOptions,
    factors: Factors,
    noise_n: [f64; 2],
) -> Result<Option<JudgedWheels<'a>>, InvalidInput> {
    let (Some(rails), Some(w)) = (rails, cal.wheels.as_ref()) else {
        return Ok(None);
    };
    let rows = Rail::BOTH.map(|rail| Rows::wheels(w.get(rail)));
    let mut readings: [Vec<AxleReading>; 2] = [Vec::new(), Vec::new()];
    for rail in Rail::BOTH {
        let i = rail.index();
        readings[i] = rail_readings(axles, rails[i]).map_err(|e| {
            InvalidInput::new(e.field, format!("{} rail: {}", rail.as_str(), e.message))
        })?;
    }
    let intervals = Rail::BOTH.map(|rail| {
        let i = rail.index();
        readings[i]
            .iter()
            .map(|a| axle_interval(rows[i], a, opts.estimator, factors, noise_n[i]))
            .collect()
    });
    Ok(Some(JudgedWheels {
        z: rows.map(Standardized::of),
        rows,
        readings,
        intervals,
        noise_n,
    }))
}

impl JudgedWheels<'_> {
    /// The terms of Q_L − Q_R over the axles `axles` (weights +1 left, −1 right), keyed as sample
    /// sets `2 which + rail` (`which` numbers the calibrations of a train's vehicles).
    pub fn difference_terms(&self, which: usize, axles: &[usize]) -> Vec<Term<'_>> {
        let mut t = Vec::with_capacity(2 * axles.len());
        for rail in Rail::BOTH {
            let i = rail.index();
            let w = if rail == Rail::Left { 1.0 } else { -1.0 };
            for &j in axles {
                let a = &self.readings[i][j];
                let mut term = Term::new(
                    2 * which + i,
                    self.rows[i],
                    &self.z[i],
                    a,
                    self.intervals[i][j].0,
                    self.noise_n[i],
                );
                term = term.weighted(w);
                t.push(term);
            }
        }
        t
    }

    /// Axle `j`'s wheels.
    pub fn wheel_estimates(&self, j: usize) -> WheelEstimates {
        let one = |i: usize| {
            let (estimate_n, min_n, max_n) = self.intervals[i][j];
            WheelEstimate {
                measured_n: self.readings[i][j].measured_n,
                estimate_n,
                min_n,
                max_n,
                readings: self.readings[i][j].readings,
                impact: Some(ImpactEstimate::unseen(0.0)),
            }
        };
        WheelEstimates {
            left: one(0),
            right: one(1),
        }
    }
}

/// The standard deviations of a weighted sum of terms and of the same with weights w − shift.
pub(crate) type SumSpreads<'a> = dyn Fn(&[Term<'_>], f64) -> (f64, f64) + 'a;

/// A side-to-side difference from its terms (Q_L − Q_R over some axles, [`JudgedWheels::
/// difference_terms`]; `sds_of(terms, shift)` gives the standard deviations of their weighted sum
/// and of the same with weights w − shift) over the
/// same axles' load `total_n` (their axle estimate): ΔQ with the weighted sum's interval; the ratio
/// ρ = ΔQ/(Q_L + Q_R) with ρ̂ = ΔQ̂/total and, linearised, ρ − ρ̂ ≈ ((ΔQ − ΔQ̂) − ρ̂ (S − Ŝ))/Ŝ,
/// whose standard deviation is that of the same wheels reweighted w − ρ̂ (S = Q_L + Q_R has
/// weight 1 on every wheel), over Ŝ, times the same k: so the denominator's own uncertainty is
/// carried (docs/model.md §9); the wheel-load ratio (1 + |ρ̂|)/(1 − |ρ̂|) and the imbalance status
/// of |ρ|'s interval against (L − 1)/(L + 1), L = `limit`.
pub(crate) fn side_to_side(
    terms: &[Term<'_>],
    sds_of: &SumSpreads<'_>,
    total_n: f64,
    estimator: Estimator,
    f: Factors,
    limit: f64,
) -> SideToSide {
    // ΔQ̂ = Σ w Q̂ does not depend on the spread: ρ̂ first, then both spreads in one pass.
    let ratio = terms.iter().map(|t| t.weight * t.estimate_n).sum::<f64>() / total_n;
    let (sd, sd_linearised) = sds_of(terms, ratio);
    let d = sum_interval(terms, sd, estimator, f);
    let half = f.k * sd_linearised / total_n.abs();
    let (lo, hi) = (ratio - half, ratio + half);
    let (abs_lo, abs_hi) = if lo >= 0.0 {
        (lo, hi)
    } else if hi <= 0.0 {
        (-hi, -lo)
    } else {
        (0.0, hi.max(-lo))
    };
    let r = ratio.abs();
    SideToSide {
        difference_n: d.estimate_n,
        min_n: d.min_n,
        max_n: d.max_n,
        ratio,
        ratio_min: lo,
        ratio_max: hi,
        wheel_load_ratio: (1.0 + r) / (1.0 - r),
        wheel_load_ratio_limit: limit,
        imbalance: LimitStatus::of_interval(abs_lo, abs_hi, (limit - 1.0) / (limit + 1.0)),
    }
}

/// The standard deviations of a weighted sum of terms with one covariance and of the same with
/// weights w − shift ([`sum_variances`]).
pub(crate) fn paired_sds(terms: &[Term<'_>], shift: f64) -> (f64, f64) {
    let (a, b) = sum_variances(terms, Some(shift));
    (a.sqrt(), b.sqrt())
}

impl JudgedWheels<'_> {
    /// The side-to-side difference over `axles`, whose axle estimates sum to `total_n`.
    pub fn sides(
        &self,
        which: usize,
        axles: &[usize],
        total_n: f64,
        opts: &EstimateOptions,
        f: Factors,
    ) -> SideToSide {
        let t = self.difference_terms(which, axles);
        side_to_side(
            &t,
            &paired_sds,
            total_n,
            opts.estimator,
            f,
            opts.wheel_load_ratio_limit,
        )
    }

    /// Each axle's wheels and side-to-side difference into its estimate.
    pub fn attach(
        &self,
        which: usize,
        axles: &mut [AxleEstimate],
        opts: &EstimateOptions,
        f: Factors,
    ) {
        for (j, a) in axles.iter_mut().enumerate() {
            a.wheels = Some(self.wheel_estimates(j));
            a.side_to_side = Some(self.sides(which, &[j], a.estimate_n, opts, f));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weighing_options_given_none_are_the_defaults() {
        let opts = WeighingOptions::default().resolve().unwrap();
        assert_eq!(opts, EstimateOptions::default());
        assert_eq!(opts.confidence, 0.95);
        assert_eq!(opts.wheel_load_ratio_limit, DEFAULT_WHEEL_LOAD_RATIO_LIMIT);
        assert_eq!(opts.quiet_m, crate::train::QUIET_M);
        assert_eq!(opts.estimator, Estimator::Coherent);
    }

    #[test]
    fn weighing_options_keep_what_is_given_and_refuse_naming_the_field() {
        let given = WeighingOptions {
            estimator: Some(Estimator::PaperEq7),
            confidence: Some(0.9),
            noise_n: Some(150.0),
            line_category: Some("D4".parse().unwrap()),
            wheel_load_ratio_limit: Some(1.5),
            quiet_m: Some(0.0),
        };
        let opts = given.resolve().unwrap();
        assert_eq!(opts.estimator, Estimator::PaperEq7);
        assert_eq!((opts.confidence, opts.noise_n), (0.9, Some(150.0)));
        assert_eq!(opts.line_category.map(|c| c.to_string()), Some("D4".into()));
        assert_eq!((opts.wheel_load_ratio_limit, opts.quiet_m), (1.5, 0.0));
        let bad = [
            (
                "confidence",
                WeighingOptions {
                    confidence: Some(1.0),
                    ..given
                },
            ),
            (
                "noise_n",
                WeighingOptions {
                    noise_n: Some(-1.0),
                    ..given
                },
            ),
            (
                "noise_n",
                WeighingOptions {
                    noise_n: Some(2.0 * MAX_NOISE_N),
                    ..given
                },
            ),
            (
                "wheel_load_ratio_limit",
                WeighingOptions {
                    wheel_load_ratio_limit: Some(1.0),
                    ..given
                },
            ),
            (
                "quiet_m",
                WeighingOptions {
                    quiet_m: Some(1001.0),
                    ..given
                },
            ),
        ];
        for (field, w) in bad {
            assert_eq!(w.resolve().unwrap_err().field, field);
        }
    }

    #[test]
    fn the_command_line_reads_a_line_category_in_any_case() {
        assert_eq!(LineClass::parse_any_case("d4").unwrap().to_string(), "D4");
        assert!("d4".parse::<LineClass>().is_err());
        assert_eq!(
            LineClass::parse_any_case("x").unwrap_err().field,
            "line_category"
        );
    }
}
