//! The layout study (docs/studies.md "Layout"): how the coherent interval's half-width and coverage
//! change with the number and positions of the gauge pairs and with the gap, and the cheapest
//! layout that reaches a target half-width.
//!
//! The contact forces of a passage do not depend on where the gauges are, and the readings are
//! linear in the profile ([`ReadingModel`]): per speed and gap the passage is solved once, the
//! readings of every candidate crib are evaluated once per profile, and each layout is a subset
//! of those cribs. A layout's calibration is then assembled exactly as `calibrate` assembles it
//! ([`CalibrationModel::calibration`]) and its coverage measured on held-out profiles as the
//! coverage study measures it ([`draw_trial`], [`estimator_coverage`]).
//!
//! Beside the Monte Carlo, the half-width is predicted from the correlation of the dynamic error
//! between pairs: Var(mean of n readings) = σ²/n² Σᵢ Σⱼ ρ(xᵢ − xⱼ) (docs/studies.md "Layout"),
//! with ρ and σ² measured on the held-out profiles, and analytically from the spectrum (each
//! reading is Σₙ Re cₙ Aₙ e^{i kₙ x}, so ρ(Δx) = Σₙ wₙ cos(kₙ Δx) / Σₙ wₙ with wₙ = ½ aₙ² |Aₙ|²).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::tread;
use crate::calibration::{
    CalibrationMethod, CalibrationModel, CalibrationSpec, ProfileSample, ProfileSourceKind,
    check_profiles,
};
use crate::coverage::{MAX_TRIALS, Trial, draw_trial, estimator_coverage};
use crate::estimate::{EstimateOptions, Estimator};
use crate::simulation::VehicleRef;
use crate::stats::{mean, prediction_factor};
use crate::{Progress, WimError};
use railwim_model::InvalidInput;
use railwim_model::site::{MAX_SITE_CRIBS, MAX_SITE_PAIRS, ReadingModel, Site, SiteInput};
use railwim_model::track::TrackInput;
use railwim_model::unevenness::TrackClass;
use railwim_model::vehicle::Vehicle;

/// What a layout study runs (docs/studies.md "Layout"; defaults as there).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct LayoutSpec {
    /// The train type: a preset name, or the vehicle itself; over REST also a catalogue id,
    /// stored in the job's request as the catalogue's definition.
    pub vehicle: VehicleRef,
    /// Static axle loads of the train type (N) [default: the vehicle's].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axle_loads_n: Option<Vec<f64>>,
    #[cfg_attr(feature = "schema", schema(example = 4))]
    pub track_class: u8,
    /// The speeds studied (m/s): one, or a band; a layout's half-width is its worst over them.
    #[cfg_attr(feature = "schema", schema(example = json!([25.0])))]
    pub speeds_mps: Vec<f64>,
    /// The target: the coherent interval's half-width over the static axle load.
    #[serde(default = "default_target")]
    #[cfg_attr(feature = "schema", schema(example = 0.02))]
    pub target_half_width_rel: f64,
    /// The most pairs a layout may have (1 to 64).
    #[serde(default = "default_max_pairs")]
    #[cfg_attr(feature = "schema", schema(minimum = 1, maximum = 64, example = 24))]
    pub max_pairs: u32,
    /// The candidate cribs: 0 to max_cribs − 1 from the first sleeper (2 to 200).
    #[serde(default = "default_max_cribs")]
    #[cfg_attr(feature = "schema", schema(minimum = 2, maximum = 200, example = 100))]
    pub max_cribs: u32,
    /// The gaps between a pair's shear sections studied (m).
    #[serde(default = "default_gaps")]
    pub gaps_m: Vec<f64>,
    /// Calibration profiles per layout (the N of the coherent interval).
    #[serde(default = "default_profiles")]
    #[cfg_attr(feature = "schema", schema(minimum = 2, maximum = 10000, example = 50))]
    pub profiles: u32,
    /// Held-out profiles on which the coverage is measured. A study solves speeds × gaps ×
    /// (profiles + trials) passages, at most 100,000.
    #[serde(default = "default_trials")]
    #[cfg_attr(
        feature = "schema",
        schema(minimum = 1, maximum = 100000, example = 200)
    )]
    pub trials: u32,
    #[serde(default)]
    #[cfg_attr(
        feature = "schema",
        schema(minimum = 0, maximum = 9007199254740991_u64)
    )]
    pub seed: u64,
    #[serde(default = "default_confidence")]
    pub confidence: f64,
    /// Gauge noise per reading σ_m (N).
    #[serde(default)]
    pub noise_n: f64,
    /// Static loads of the held-out passages drawn uniformly in [lo, hi] × the train type's.
    #[serde(default = "default_load_range")]
    pub load_range: [f64; 2],
    /// The site's first sleeper and the sleeper spacing (the pairs and gap are the study's).
    #[serde(default)]
    pub site: SiteInput,
    #[serde(default)]
    pub track: TrackInput,
}

fn default_target() -> f64 {
    0.02
}
fn default_max_pairs() -> u32 {
    24
}
fn default_max_cribs() -> u32 {
    100
}
fn default_gaps() -> Vec<f64> {
    vec![SiteInput::default().gap_m]
}
fn default_profiles() -> u32 {
    50
}
fn default_trials() -> u32 {
    200
}
fn default_confidence() -> f64 {
    0.95
}
fn default_load_range() -> [f64; 2] {
    [1.0, 1.0]
}

/// The most speeds and gaps a study runs.
pub const MAX_SPEEDS: usize = 16;
pub const MAX_GAPS: usize = 8;
/// The most passages (speeds × gaps × (profiles + trials)) one study solves: about ten minutes
/// of two cores, release build (docs/studies.md "Timing").
pub const MAX_PASSAGES: usize = 100_000;

/// A checked [`LayoutSpec`]: the vehicle resolved, the candidate layouts listed.
#[derive(Debug, Clone)]
pub struct LayoutPlan {
    pub spec: LayoutSpec,
    pub vehicle: Vehicle,
    pub track_class: TrackClass,
    /// The layouts studied, each its family and its cribs.
    pub layouts: Vec<(String, Vec<u32>)>,
    /// Per gap studied (in `gaps_m`'s order): the cribs of the fewest pairs, then the shortest
    /// extent, among the candidate cribs that see every strike of the vehicle's wheel
    /// ([`tread::every_strike_cribs`]); `None` when none do. Those of at most `max_pairs` pairs
    /// are among `layouts`.
    pub every_strike: Vec<Option<Vec<u32>>>,
}

impl LayoutSpec {
    /// Checks every field (errors name it) and lists the candidate layouts. Names are resolved
    /// as presets; a caller with a catalogue passes the vehicle itself.
    pub fn check(&self) -> Result<LayoutPlan, InvalidInput> {
        let vehicle = match &self.vehicle {
            VehicleRef::Name(n) => Vehicle::preset(n).ok_or_else(|| {
                InvalidInput::new("vehicle", format!("unknown vehicle preset {n:?}"))
            })?,
            VehicleRef::Object(def) => (**def).clone().check().map_err(|e| e.within("vehicle"))?,
        };
        let track_class = TrackClass::parse("track_class", i64::from(self.track_class))?;
        if self.speeds_mps.is_empty() || self.speeds_mps.len() > MAX_SPEEDS {
            return Err(InvalidInput::new(
                "speeds_mps",
                format!("must list 1 to {MAX_SPEEDS} speeds"),
            ));
        }
        for (i, v) in self.speeds_mps.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0 && *v <= 150.0) {
                return Err(InvalidInput::new(
                    format!("speeds_mps[{i}]"),
                    "must be a speed above 0 and at most 150 m/s",
                ));
            }
        }
        let t = self.target_half_width_rel;
        if !(t.is_finite() && t > 0.0 && t < 1.0) {
            return Err(InvalidInput::new(
                "target_half_width_rel",
                "must lie strictly between 0 and 1 (0.02 is 2 % of the axle load)",
            ));
        }
        if !(1..=MAX_SITE_PAIRS).contains(&self.max_pairs) {
            return Err(InvalidInput::new(
                "max_pairs",
                format!("must be 1 to {MAX_SITE_PAIRS}"),
            ));
        }
        if !(2..=MAX_SITE_CRIBS).contains(&self.max_cribs) {
            return Err(InvalidInput::new(
                "max_cribs",
                format!("must be 2 to {MAX_SITE_CRIBS}"),
            ));
        }
        // The start and spacing through the site's own checks (with one pair).
        Site::from_input(&SiteInput {
            pairs: 1,
            cribs: None,
            ..self.site.clone()
        })?;
        if self.gaps_m.is_empty() || self.gaps_m.len() > MAX_GAPS {
            return Err(InvalidInput::new(
                "gaps_m",
                format!("must list 1 to {MAX_GAPS} gaps"),
            ));
        }
        for (i, g) in self.gaps_m.iter().enumerate() {
            Site::from_input(&SiteInput {
                pairs: 1,
                cribs: None,
                gap_m: *g,
                ..self.site.clone()
            })
            .map_err(|e| InvalidInput::new(format!("gaps_m[{i}]"), e.message))?;
        }
        check_profiles("profiles", self.profiles)?;
        if self.profiles < 2 {
            return Err(InvalidInput::new(
                "profiles",
                "must be at least 2: the coherent interval needs a Std",
            ));
        }
        if self.trials == 0 || self.trials > MAX_TRIALS {
            return Err(InvalidInput::new(
                "trials",
                format!("must be 1 to {MAX_TRIALS}"),
            ));
        }
        let passages = self.speeds_mps.len()
            * self.gaps_m.len()
            * (self.profiles as usize + self.trials as usize);
        if passages > MAX_PASSAGES {
            return Err(InvalidInput::new(
                "trials",
                format!(
                    "speeds × gaps × (profiles + trials) = {passages} passages, more than the {MAX_PASSAGES} one study solves: study fewer speeds, gaps, profiles or trials"
                ),
            ));
        }
        let c = self.confidence;
        if !(c.is_finite() && c > 0.0 && c < 1.0) {
            return Err(InvalidInput::new(
                "confidence",
                "must lie strictly between 0 and 1",
            ));
        }
        if !(self.noise_n.is_finite() && (0.0..=1e6).contains(&self.noise_n)) {
            return Err(InvalidInput::new("noise_n", "must be 0 to 1e6 N"));
        }
        let [lo, hi] = self.load_range;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 3.0) {
            return Err(InvalidInput::new(
                "load_range",
                "must satisfy 0 < lo ≤ hi ≤ 3",
            ));
        }
        let mut layouts = candidate_layouts(self.max_pairs, self.max_cribs);
        let every_strike: Vec<Option<Vec<u32>>> = self
            .gaps_m
            .iter()
            .map(|&g| {
                tread::every_strike_cribs(
                    self.site.sleeper_spacing_m,
                    g,
                    vehicle.wheel_radius(),
                    self.max_cribs,
                )
            })
            .collect();
        for (g, cribs) in self.gaps_m.iter().zip(&every_strike) {
            if let Some(cribs) = cribs
                && cribs.len() <= self.max_pairs as usize
                && !layouts.iter().any(|(_, c)| c == cribs)
            {
                layouts.push((every_strike_family(*g), cribs.clone()));
            }
        }
        Ok(LayoutPlan {
            spec: self.clone(),
            vehicle,
            track_class,
            layouts,
            every_strike,
        })
    }
}

impl LayoutPlan {
    /// The study's work as its factors, each with the field that sets it: every candidate
    /// layout is read on every calibration and held-out profile (`trials`: profiles + trials),
    /// for each layout (`max_pairs`, which with `max_cribs` sets how many), speed and gap.
    pub fn work(&self) -> [(&'static str, u64); 4] {
        let s = &self.spec;
        [
            ("trials", u64::from(s.profiles) + u64::from(s.trials)),
            ("max_pairs", self.layouts.len() as u64),
            ("speeds_mps", s.speeds_mps.len() as u64),
            ("gaps_m", s.gaps_m.len() as u64),
        ]
    }

    /// The progress total: per speed and gap, the calibration and held-out profiles, then the
    /// layouts.
    pub fn steps(&self) -> usize {
        let s = &self.spec;
        s.speeds_mps.len()
            * s.gaps_m.len()
            * (s.profiles as usize + s.trials as usize + self.layouts.len())
    }
}

/// The family of the layout that sees every strike at the gap `gap_m`.
pub fn every_strike_family(gap_m: f64) -> String {
    format!("sees every strike at a {gap_m} m gap")
}

/// The layouts studied with up to `max_pairs` pairs in cribs 0..max_cribs: consecutive cribs;
/// a pair every m cribs; two or three clusters of consecutive cribs with their starts p cribs
/// apart; and the pairs spread evenly over all the cribs.
pub fn candidate_layouts(max_pairs: u32, max_cribs: u32) -> Vec<(String, Vec<u32>)> {
    let mut out: Vec<(String, Vec<u32>)> = Vec::new();
    let mut push = |family: String, cribs: Vec<u32>| {
        if cribs.last().is_some_and(|&c| c < max_cribs) && !out.iter().any(|(_, c)| *c == cribs) {
            out.push((family, cribs));
        }
    };
    for n in 1..=max_pairs {
        push("consecutive".into(), (0..n).collect());
        if n >= 2 {
            for m in [2u32, 3, 5, 8, 13, 21] {
                push(format!("every {m} cribs"), (0..n).map(|i| i * m).collect());
            }
            let span = max_cribs - 1;
            push(
                "spread over the extent".into(),
                (0..n)
                    .map(|i| (f64::from(i) * f64::from(span) / f64::from(n - 1)).round() as u32)
                    .collect(),
            );
        }
        for k in [2u32, 3] {
            if n < k {
                continue;
            }
            for pitch in [8u32, 12, 17, 25, 33] {
                // n pairs in k clusters of consecutive cribs, the first ones one larger.
                let size = n.div_ceil(k);
                if size > pitch {
                    continue;
                }
                let mut cribs = Vec::new();
                for c in 0..k {
                    let len = n / k + u32::from(c < n % k);
                    cribs.extend((0..len).map(|i| c * pitch + i));
                }
                push(format!("{k} clusters {pitch} cribs apart"), cribs);
            }
        }
    }
    out
}

/// One layout's result (docs/studies.md "What it measures").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct LayoutRow {
    pub pairs: u32,
    /// Which family of layouts it belongs to.
    pub family: String,
    pub cribs: Vec<u32>,
    /// The pair centres along the line (m).
    pub positions_m: Vec<f64>,
    /// From the first pair's centre to the last's (m).
    pub extent_m: f64,
    pub gap_m: f64,
    /// The coherent interval's half-width over the static axle load: the mean over axles and
    /// held-out passages, the worst over the speeds.
    pub half_width_rel: f64,
    /// Predicted from the correlation of the dynamic error between pairs as measured on the
    /// held-out profiles (worst speed).
    pub predicted_half_width_rel: f64,
    /// Predicted from the spectrum (the exact variance of the linear model; worst speed).
    pub analytic_half_width_rel: f64,
    /// Fraction of axle intervals that contain the true static load, held-out profiles (the
    /// lowest over the speeds).
    pub coverage: f64,
    /// Axle intervals per speed the coverage is counted over.
    pub intervals: usize,
    pub reaches_target: bool,
    /// The fraction of the wheel's circumference (2πR, modulo) whose flat's strike lands in a
    /// window where a pair sees it, at this layout and gap: what an estimate there reports as an
    /// axle's `tread_covered` (docs/model.md §12). Absent only in reports stored before it was
    /// reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tread_covered: Option<f64>,
}

/// The layout that sees every strike of a wheel flat at one gap: the fewest pairs, then the
/// shortest extent, among the candidate cribs, whose windows cover the whole circumference
/// (docs/studies.md "Tread coverage").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct EveryStrike {
    pub gap_m: f64,
    /// A pair's window where a strike is seen: 2 × 0.4 × the gap (m).
    pub window_m: f64,
    /// 2πR of the vehicle's wheel (m).
    pub circumference_m: f64,
    /// ⌈2πR / window⌉: no layout of fewer pairs sees every strike.
    pub lower_bound_pairs: u32,
    /// The layout found; absent (with `limit`) when no layout of the candidate cribs does.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pairs: Option<u32>,
    /// Its cribs from the first sleeper, from 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cribs: Option<Vec<u32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub positions_m: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extent_m: Option<f64>,
    /// Its coverage by the estimate's own computation: 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tread_covered: Option<f64>,
    /// Its half-width as the study measured it (a layout among `layouts`); absent when it has
    /// more than `max_pairs` pairs, and so was not studied.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_width_rel: Option<f64>,
    /// Why no layout is given, or why its half-width is not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<String>,
}

/// The dynamic error's correlation between two pairs `separation_m` apart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct CorrelationPoint {
    pub separation_m: f64,
    /// Measured on the held-out profiles (averaged over axles and over pairs so far apart).
    pub measured: f64,
    /// From the spectrum.
    pub analytic: f64,
}

/// What one speed (at the first gap) says of the vehicle's dynamics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct SpeedDynamics {
    pub speed_mps: f64,
    /// The frequency carrying the most variance of the dynamic reading per unit wavenumber (Hz):
    /// the body bounce for a lightly damped vehicle.
    pub dominant_frequency_hz: f64,
    /// Its wavelength along the track, v / f (m).
    pub dominant_wavelength_m: f64,
    /// The dynamic reading's standard deviation at one pair over the axle load (analytic).
    pub one_pair_std_rel: f64,
    /// The half-width with a pair in every candidate crib (analytic): what filling the whole
    /// extent gives. Not a lower bound: a few pairs placed half a dominant wavelength apart can
    /// cancel the dominant wave better than the uniform mean over every crib does.
    pub every_crib_half_width_rel: f64,
    pub correlation: Vec<CorrelationPoint>,
}

/// A layout study's result (docs/studies.md "Layout").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct LayoutReport {
    pub vehicle: String,
    pub track_class: u8,
    pub speeds_mps: Vec<f64>,
    pub target_half_width_rel: f64,
    pub confidence: f64,
    pub profiles: u32,
    pub trials: u32,
    pub sleeper_spacing_m: f64,
    pub dynamics: Vec<SpeedDynamics>,
    pub layouts: Vec<LayoutRow>,
    /// The wheel radius the tread coverage is over (m): the vehicle's, 0.46 m unless it gives one.
    #[serde(default = "default_wheel_radius")]
    pub wheel_radius_m: f64,
    /// Per gap studied: the layout that sees every strike of a wheel flat (empty in reports
    /// stored before it was reported).
    #[serde(default)]
    pub every_strike: Vec<EveryStrike>,
    /// The layout with the fewest pairs (tie: the shortest extent, then the narrowest) whose
    /// half-width reaches the target; `null` when none does.
    pub cheapest: Option<LayoutRow>,
    /// Why none reaches the target (absent when one does).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<String>,
}

fn default_wheel_radius() -> f64 {
    railwim_model::flat::DEFAULT_WHEEL_RADIUS_M
}

/// Per speed and gap: what every layout measured.
struct Measured {
    half: Vec<f64>,
    predicted: Vec<f64>,
    analytic: Vec<f64>,
    coverage: Vec<(f64, usize)>,
    dynamics: SpeedDynamics,
}

/// Runs the study. `progress(done, total)` as profiles and layouts finish ([`LayoutPlan::steps`]);
/// returning `false` cancels.
pub fn layout_study(spec: &LayoutSpec, progress: Progress<'_>) -> Result<LayoutReport, WimError> {
    let plan = spec.check()?;
    let total = plan.steps();
    let done = AtomicUsize::new(0);
    let cancelled = AtomicBool::new(false);
    if !progress(0, total) {
        return Err(WimError::Cancelled);
    }
    let tick = || {
        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
        if !progress(d, total) {
            cancelled.store(true, Ordering::Relaxed);
        }
        !cancelled.load(Ordering::Relaxed)
    };
    let radius = plan.vehicle.wheel_radius();
    let mut rows = Vec::new();
    let mut dynamics = Vec::new();
    for (gi, &gap) in spec.gaps_m.iter().enumerate() {
        let mut per_speed = Vec::new();
        for &speed in &spec.speeds_mps {
            per_speed.push(measure(&plan, speed, gap, &tick, &cancelled)?);
        }
        for (li, (family, cribs)) in plan.layouts.iter().enumerate() {
            let worst = |f: &dyn Fn(&Measured) -> f64| {
                per_speed.iter().map(f).fold(f64::NEG_INFINITY, f64::max)
            };
            let half = worst(&|m| m.half[li]);
            let site = Site::from_input(&spec.site.with_cribs(cribs.clone()))?;
            let tread_covered = Some(tread::tread_covered(&site.pair_x_m, gap, radius));
            rows.push(LayoutRow {
                pairs: cribs.len() as u32,
                family: family.clone(),
                cribs: cribs.clone(),
                extent_m: site.pair_x_m[site.pairs() - 1] - site.pair_x_m[0],
                positions_m: site.pair_x_m,
                gap_m: gap,
                half_width_rel: half,
                predicted_half_width_rel: worst(&|m| m.predicted[li]),
                analytic_half_width_rel: worst(&|m| m.analytic[li]),
                coverage: per_speed
                    .iter()
                    .map(|m| m.coverage[li].0)
                    .fold(f64::INFINITY, f64::min),
                intervals: per_speed[0].coverage[li].1,
                reaches_target: half <= spec.target_half_width_rel,
                tread_covered,
            });
        }
        if gi == 0 {
            dynamics = per_speed.into_iter().map(|m| m.dynamics).collect();
        }
    }
    let cheapest = rows
        .iter()
        .filter(|r| r.reaches_target)
        .min_by(|a, b| {
            (a.pairs, a.extent_m, a.half_width_rel)
                .partial_cmp(&(b.pairs, b.extent_m, b.half_width_rel))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .cloned();
    let limit = cheapest
        .is_none()
        .then(|| limit_reason(spec, &rows, &dynamics));
    let every_strike = every_strike_rows(&plan, &rows);
    Ok(LayoutReport {
        vehicle: plan.vehicle.name.clone(),
        track_class: spec.track_class,
        speeds_mps: spec.speeds_mps.clone(),
        target_half_width_rel: spec.target_half_width_rel,
        confidence: spec.confidence,
        profiles: spec.profiles,
        trials: spec.trials,
        sleeper_spacing_m: spec.site.sleeper_spacing_m,
        dynamics,
        layouts: rows,
        wheel_radius_m: radius,
        every_strike,
        cheapest,
        limit,
    })
}

/// The plan's layout that sees every strike at each gap, with its half-width where the study
/// measured it (its row at that gap among `rows`).
fn every_strike_rows(plan: &LayoutPlan, rows: &[LayoutRow]) -> Vec<EveryStrike> {
    let spec = &plan.spec;
    let radius = plan.vehicle.wheel_radius();
    let mut out = Vec::new();
    for (&gap, found) in spec.gaps_m.iter().zip(&plan.every_strike) {
        let mut e = EveryStrike {
            gap_m: gap,
            window_m: tread::window_m(gap),
            circumference_m: tread::circumference_m(radius),
            lower_bound_pairs: tread::lower_bound_pairs(gap, radius),
            pairs: None,
            cribs: None,
            positions_m: None,
            extent_m: None,
            tread_covered: None,
            half_width_rel: None,
            limit: None,
        };
        match found {
            None => {
                e.limit = Some(format!(
                    "even a pair in every one of the {} candidate cribs leaves part of the tread unseen: raise max_cribs (at most {MAX_SITE_CRIBS}) or widen the gap",
                    spec.max_cribs
                ));
            }
            Some(cribs) => {
                let site = Site::from_input(&spec.site.with_cribs(cribs.clone()));
                match site {
                    Ok(site) => {
                        let row = rows.iter().find(|r| r.gap_m == gap && r.cribs == *cribs);
                        e.half_width_rel = row.map(|r| r.half_width_rel);
                        if row.is_none() {
                            e.limit = Some(format!(
                                "{} pairs, more than max_pairs ({}): its half-width is not studied",
                                cribs.len(),
                                spec.max_pairs
                            ));
                        }
                        e.pairs = Some(cribs.len() as u32);
                        e.tread_covered = Some(tread::tread_covered(&site.pair_x_m, gap, radius));
                        e.extent_m = Some(site.pair_x_m[site.pairs() - 1] - site.pair_x_m[0]);
                        e.positions_m = Some(site.pair_x_m);
                        e.cribs = Some(cribs.clone());
                    }
                    // More pairs than a site may carry.
                    Err(err) => {
                        e.limit = Some(format!(
                            "{} pairs, more than a site may carry: {}",
                            cribs.len(),
                            err.message
                        ));
                    }
                }
            }
        }
        out.push(e);
    }
    out
}

/// Why no layout reaches the target: the extent (even a pair in every candidate crib stays above
/// it), or too few pairs.
fn limit_reason(spec: &LayoutSpec, rows: &[LayoutRow], dynamics: &[SpeedDynamics]) -> String {
    let best = rows
        .iter()
        .min_by(|a, b| {
            a.half_width_rel
                .partial_cmp(&b.half_width_rel)
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .map_or(f64::NAN, |r| r.half_width_rel);
    let every_crib = dynamics
        .iter()
        .map(|d| d.every_crib_half_width_rel)
        .fold(f64::NEG_INFINITY, f64::max);
    let extent = f64::from(spec.max_cribs) * spec.site.sleeper_spacing_m;
    let lambda = dynamics
        .iter()
        .map(|d| d.dominant_wavelength_m)
        .fold(f64::NEG_INFINITY, f64::max);
    if every_crib > spec.target_half_width_rel {
        format!(
            "the extent: a pair in every one of the {} candidate cribs ({extent:.1} m) leaves a half-width of {:.2} % and the best layout of at most {} pairs {:.2} %, both above the target {:.2} %; the dynamic load's long wavelengths (dominant {lambda:.1} m) stay correlated across the extent: raise max_cribs or lower the target",
            spec.max_cribs,
            100.0 * every_crib,
            spec.max_pairs,
            100.0 * best,
            100.0 * spec.target_half_width_rel
        )
    } else {
        format!(
            "the pairs: the best layout of at most {} pairs reaches {:.2} %, above the target {:.2} %, though a pair in every one of the {} candidate cribs would reach {:.2} %: raise max_pairs",
            spec.max_pairs,
            100.0 * best,
            100.0 * spec.target_half_width_rel,
            spec.max_cribs,
            100.0 * every_crib
        )
    }
}

/// One layout's (half-width, coverage, intervals, predicted half-width, analytic half-width),
/// the half-widths relative to the static axle load.
type LayoutMeasure = (f64, f64, usize, f64, f64);

/// One speed and gap: the passage solved once, every candidate crib read on every calibration
/// and held-out profile, then every layout's calibration, coverage and predictions.
fn measure(
    plan: &LayoutPlan,
    speed: f64,
    gap: f64,
    tick: &(dyn Fn() -> bool + Sync),
    cancelled: &AtomicBool,
) -> Result<Measured, WimError> {
    let spec = &plan.spec;
    // The model on a one-pair site of this gap (the set-up depends on the gap, never on the
    // pairs); the candidate site holds a pair in every crib (more than a site may: read only).
    let model = CalibrationModel::new(&calibration_spec(plan, speed, gap, &[0]))?;
    let all = every_crib_site(spec, gap)?;
    let readings = ReadingModel::new(&model.setup, &all);
    let stop = || cancelled.load(Ordering::Relaxed);
    // readings[axle][crib] of every calibration profile.
    let cal_readings = each_ticked(0..u64::from(spec.profiles), (tick, cancelled), |i| {
        readings.readings(&model.phasors(spec.seed, i))
    });
    let trials = each_ticked(0..u64::from(spec.trials), (tick, cancelled), |t| {
        draw_trial(
            &model,
            &all,
            spec.seed,
            t,
            (spec.load_range[0], spec.load_range[1]),
            spec.noise_n,
        )
    });
    if stop() {
        return Err(WimError::Cancelled);
    }
    let cal_readings: Vec<Vec<Vec<f64>>> = cal_readings.into_iter().flatten().collect();
    let trials: Vec<Trial> = trials
        .into_iter()
        .flatten()
        .collect::<Result<Vec<_>, InvalidInput>>()?;
    if cal_readings.len() != spec.profiles as usize || trials.len() != spec.trials as usize {
        return Err(WimError::Cancelled);
    }
    let static_n = model.vehicle.axle_loads();
    let axles = static_n.len();
    let dynamics = dynamics(&readings, &model, &trials, spec, speed, &static_n)?;
    let k = factor(spec)?;
    // σ² of one pair's dynamic reading per axle: measured on the held-out profiles, analytic.
    let sigma_m = measured_sigma(&trials, 0..axles);
    let var_a: Vec<f64> = (0..axles)
        .map(|j| density(&readings, &model, j).iter().sum())
        .collect();
    let opts = EstimateOptions {
        estimator: Estimator::Coherent,
        confidence: spec.confidence,
        noise_n: Some(spec.noise_n),
        line_category: None,
        ..EstimateOptions::default()
    };
    let at = AtSpeed {
        plan,
        speed,
        gap,
        model: &model,
        cal_readings: &cal_readings,
        trials: &trials,
        dynamics: &dynamics,
        k,
        sigma_m: &sigma_m,
        var_a: &var_a,
        static_n: &static_n,
        opts,
    };
    let measured = each_ticked(plan.layouts.par_iter(), (tick, cancelled), |(_, cribs)| {
        at.measure_layout(cribs)
    });
    if stop() {
        return Err(WimError::Cancelled);
    }
    gathered(measured, dynamics)
}

/// The study's site at the pair gap `gap` with a pair in every candidate crib.
fn every_crib_site(spec: &LayoutSpec, gap: f64) -> Result<Site, InvalidInput> {
    let base = Site::from_input(&layout_input(spec, gap, &[0]))?;
    let d = spec.site.sleeper_spacing_m;
    Ok(Site {
        pair_x_m: (0..spec.max_cribs)
            .map(|c| base.start_m + (f64::from(c) + 0.5) * d)
            .collect(),
        end_m: base.start_m + f64::from(spec.max_cribs) * d,
        ..base
    })
}

/// `f` of every item, in parallel, a tick after each; `None` for an item once the study is
/// cancelled, or whose tick says to stop.
fn each_ticked<I, T>(
    items: I,
    (tick, cancelled): (&(dyn Fn() -> bool + Sync), &AtomicBool),
    f: impl Fn(I::Item) -> T + Sync + Send,
) -> Vec<Option<T>>
where
    I: IntoParallelIterator,
    T: Send,
{
    items
        .into_par_iter()
        .map(|item| {
            if cancelled.load(Ordering::Relaxed) {
                return None;
            }
            let r = f(item);
            tick().then_some(r)
        })
        .collect()
}

/// The layouts' measures in the plan's order, with the speed's `dynamics`; a layout not reached
/// means the study was cancelled.
fn gathered(
    measured: Vec<Option<Result<LayoutMeasure, WimError>>>,
    dynamics: SpeedDynamics,
) -> Result<Measured, WimError> {
    let mut out = Measured {
        half: Vec::new(),
        predicted: Vec::new(),
        analytic: Vec::new(),
        coverage: Vec::new(),
        dynamics,
    };
    for m in measured {
        let Some(m) = m else {
            return Err(WimError::Cancelled);
        };
        let (half, cov, n, predicted, analytic) = m?;
        out.half.push(half);
        out.coverage.push((cov, n));
        out.predicted.push(predicted);
        out.analytic.push(analytic);
    }
    Ok(out)
}

/// A candidate layout's site: the study's site with pairs in `cribs`, at the pair gap `gap`.
fn layout_input(spec: &LayoutSpec, gap: f64, cribs: &[u32]) -> SiteInput {
    SiteInput {
        gap_m: gap,
        ..spec.site.with_cribs(cribs.to_vec())
    }
}

/// A candidate layout's calibration request, as `calibrate` would take it.
fn calibration_spec(plan: &LayoutPlan, speed: f64, gap: f64, cribs: &[u32]) -> CalibrationSpec {
    let spec = &plan.spec;
    CalibrationSpec {
        engine: Default::default(),
        vehicle: plan.vehicle.clone(),
        axle_loads_n: spec.axle_loads_n.clone(),
        track_class: plan.track_class,
        speed_mps: speed,
        profiles: spec.profiles,
        seed: spec.seed,
        method: CalibrationMethod::Vehicle,
        site: layout_input(spec, gap, cribs),
        track: spec.track.clone(),
    }
}

/// What every candidate layout at one speed and gap shares: the model, every calibration
/// profile's and held-out trial's readings at every crib, and the spreads the prediction needs.
struct AtSpeed<'a> {
    plan: &'a LayoutPlan,
    speed: f64,
    gap: f64,
    model: &'a CalibrationModel,
    /// readings[axle][crib] of every calibration profile.
    cal_readings: &'a [Vec<Vec<f64>>],
    trials: &'a [Trial],
    dynamics: &'a SpeedDynamics,
    /// The prediction factor of the confidence and profile count.
    k: f64,
    /// σ² of one pair's dynamic reading per axle: measured on the held-out profiles, analytic.
    sigma_m: &'a [f64],
    var_a: &'a [f64],
    static_n: &'a [f64],
    opts: EstimateOptions,
}

impl AtSpeed<'_> {
    fn calibration_spec(&self, cribs: &[u32]) -> CalibrationSpec {
        calibration_spec(self.plan, self.speed, self.gap, cribs)
    }

    /// One layout (pairs in `cribs`): its calibration's measured half-width and coverage on the
    /// held-out trials, and the half-width the correlation predicts (measured, analytic).
    fn measure_layout(&self, cribs: &[u32]) -> Result<LayoutMeasure, WimError> {
        let subset = |r: &[Vec<f64>]| -> Vec<Vec<f64>> {
            r.iter()
                .map(|a| cribs.iter().map(|&c| a[c as usize]).collect())
                .collect()
        };
        // The layout's calibration, assembled as `calibrate` assembles it from the
        // mean of each axle's readings at the layout's pairs.
        let samples: Vec<ProfileSample> = self
            .cal_readings
            .iter()
            .map(|r| ProfileSample {
                axles: subset(r)
                    .iter()
                    .map(|a| a.iter().sum::<f64>() / a.len() as f64)
                    .collect(),
                wheels: None,
            })
            .collect();
        let cal = self.model.calibration(
            &self.calibration_spec(cribs),
            ProfileSourceKind::Class,
            &samples,
        );
        let held: Vec<Trial> = self
            .trials
            .iter()
            .map(|t| Trial {
                truth: t.truth.clone(),
                readings: subset(&t.readings),
            })
            .collect();
        let cov = estimator_coverage(&cal, &held, self.speed, self.opts)?;
        let half = cov.mean_width_pct / 200.0;
        let n = cribs.len() as f64;
        let noise = self.plan.spec.noise_n * self.plan.spec.noise_n / n;
        // Σᵢ Σⱼ ρ(xᵢ − xⱼ) / n², measured and analytic.
        let (mut rho_m, mut rho_a) = (0.0, 0.0);
        for &a in cribs {
            for &b in cribs {
                let s = a.abs_diff(b) as usize;
                rho_m += self.dynamics.correlation[s].measured;
                rho_a += self.dynamics.correlation[s].analytic;
            }
        }
        // The measured ρ is averaged per separation from finitely many held-out
        // profiles, which need not make a positive definite matrix: with few profiles
        // the double sum can fall below zero, a variance of the mean of (about) zero.
        // The spectrum's ρ is positive definite; the clamp only absorbs rounding there.
        let predicted = mean(
            &(0..self.static_n.len())
                .map(|j| {
                    self.k * (self.sigma_m[j] * rho_m.max(0.0) / (n * n) + noise).sqrt()
                        / self.static_n[j]
                })
                .collect::<Vec<_>>(),
        );
        let analytic = mean(
            &(0..self.static_n.len())
                .map(|j| {
                    self.k * (self.var_a[j] * rho_a.max(0.0) / (n * n) + noise).sqrt()
                        / self.static_n[j]
                })
                .collect::<Vec<_>>(),
        );
        Ok((
            half,
            cov.axle_coverage,
            cov.axle_intervals,
            predicted,
            analytic,
        ))
    }
}

/// The variance density of axle j's dynamic reading per harmonic: wₙ = ½ aₙ² |Aₙ|² (the reading
/// at every pair is Re Σ cₙ Aₙ e^{i kₙ (x − s_j)}, |cₙ| = aₙ, uniform phases).
fn density(readings: &ReadingModel, model: &CalibrationModel, j: usize) -> Vec<f64> {
    readings
        .per_harmonic
        .iter()
        .zip(&model.spectrum.amplitudes)
        .map(|(r, a)| 0.5 * a * a * r[j * readings.pairs].norm_sqr())
        .collect()
}

/// σ² of each axle's dynamic reading at one pair, measured on the held-out profiles (the mean
/// over cribs of the sample variance of reading − truth).
fn measured_sigma(trials: &[Trial], axles: std::ops::Range<usize>) -> Vec<f64> {
    axles
        .map(|j| {
            let cribs = trials[0].readings[j].len();
            let per: Vec<f64> = (0..cribs)
                .map(|c| {
                    let e: Vec<f64> = trials
                        .iter()
                        .map(|t| t.readings[j][c] - t.truth[j])
                        .collect();
                    crate::stats::sample_std(&e).powi(2)
                })
                .collect();
            mean(&per)
        })
        .collect()
}

/// The dominant frequency, the every-crib half-width and the correlation function at one speed.
fn dynamics(
    readings: &ReadingModel,
    model: &CalibrationModel,
    trials: &[Trial],
    spec: &LayoutSpec,
    speed: f64,
    static_n: &[f64],
) -> Result<SpeedDynamics, WimError> {
    let axles = static_n.len();
    let k = &model.spectrum.wavenumbers;
    let w: Vec<Vec<f64>> = (0..axles).map(|j| density(readings, model, j)).collect();
    let total: Vec<f64> = w.iter().map(|x| x.iter().sum()).collect();
    // Per unit wavenumber: divide by the grid's local spacing.
    let dk = |n: usize| {
        let lo = if n == 0 { k[0] } else { k[n - 1] };
        let hi = if n + 1 == k.len() { k[n] } else { k[n + 1] };
        ((hi - lo).abs() / if n == 0 || n + 1 == k.len() { 1.0 } else { 2.0 }).max(1e-12)
    };
    let dominant = (0..k.len())
        .max_by(|&a, &b| {
            let da: f64 = w.iter().map(|x| x[a]).sum::<f64>() / dk(a);
            let db: f64 = w.iter().map(|x| x[b]).sum::<f64>() / dk(b);
            da.partial_cmp(&db).unwrap_or(std::cmp::Ordering::Equal)
        })
        .unwrap_or(0);
    let kd = k.get(dominant).copied().ok_or_else(|| {
        InvalidInput::new(
            "track_class",
            "the profile has no harmonic in the band studied",
        )
    })?;
    let d = spec.site.sleeper_spacing_m;
    let cribs = spec.max_cribs as usize;
    let sigma = measured_sigma(trials, 0..axles);
    let correlation = (0..cribs)
        .map(|s| {
            let dx = s as f64 * d;
            let analytic = mean(
                &(0..axles)
                    .map(|j| {
                        w[j].iter()
                            .zip(k)
                            .map(|(wn, kn)| wn * (kn * dx).cos())
                            .sum::<f64>()
                            / total[j]
                    })
                    .collect::<Vec<_>>(),
            );
            // Measured: the covariance of the errors s cribs apart, over the pairs so far apart
            // and the held-out profiles, over the mean variance.
            let measured = mean(
                &(0..axles)
                    .map(|j| {
                        let mut cov = 0.0;
                        let mut count = 0usize;
                        for a in 0..cribs - s {
                            let x: Vec<f64> = trials
                                .iter()
                                .map(|t| t.readings[j][a] - t.truth[j])
                                .collect();
                            let y: Vec<f64> = trials
                                .iter()
                                .map(|t| t.readings[j][a + s] - t.truth[j])
                                .collect();
                            cov += crate::stats::sample_covariance(&x, &y);
                            count += 1;
                        }
                        cov / count as f64 / sigma[j]
                    })
                    .collect::<Vec<_>>(),
            );
            CorrelationPoint {
                separation_m: dx,
                measured,
                analytic,
            }
        })
        .collect();
    // Every candidate crib: Var = Σₙ wₙ |(1/n) Σ_p e^{i kₙ x_p}|².
    let n = cribs as f64;
    let pk = factor(spec)?;
    let noise = spec.noise_n * spec.noise_n / n;
    let every_crib = mean(
        &(0..axles)
            .map(|j| {
                let var: f64 = w[j]
                    .iter()
                    .zip(k)
                    .map(|(wn, kn)| {
                        let s: num_complex::Complex64 = (0..cribs)
                            .map(|c| num_complex::Complex64::from_polar(1.0, kn * c as f64 * d))
                            .sum();
                        wn * (s / n).norm_sqr()
                    })
                    .sum();
                pk * (var + noise).sqrt() / static_n[j]
            })
            .collect::<Vec<_>>(),
    );
    Ok(SpeedDynamics {
        speed_mps: speed,
        dominant_frequency_hz: speed * kd / (2.0 * std::f64::consts::PI),
        dominant_wavelength_m: 2.0 * std::f64::consts::PI / kd,
        one_pair_std_rel: mean(
            &(0..axles)
                .map(|j| total[j].sqrt() / static_n[j])
                .collect::<Vec<_>>(),
        ),
        every_crib_half_width_rel: every_crib,
        correlation,
    })
}

/// The coherent interval's prediction factor t·√(1 + 1/N). The spec's check has made N ≥ 2 and
/// 0 < confidence < 1, where it is always defined; should it not be, the study refuses rather than
/// report a NaN (which JSON would write as `null`).
fn factor(spec: &LayoutSpec) -> Result<f64, InvalidInput> {
    prediction_factor(spec.confidence, spec.profiles).ok_or_else(|| {
        InvalidInput::new(
            "confidence",
            format!("gives no prediction factor with {} profiles", spec.profiles),
        )
    })
}
