//! What any railway record is, below everything that reads, simulates or weighs one: a site's raw
//! pair signals as a logger records them, the vehicles of a passage, the quiet margin that says a
//! train is wholly inside a record, and the loads a railway axle can have.

use railwim_model::rails::Rail;
use railwim_model::site::SiteInput;
use serde::{Deserialize, Serialize};

/// A logger's sample rate when none is given (Hz).
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 5000.0;

/// Standard gravity, for the EN 15528 limits in tonnes.
pub const GRAVITY_MPS2: f64 = 9.80665;

/// One gauge pair's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct PairSignal {
    /// Centre of the pair along the line (m).
    #[cfg_attr(feature = "schema", schema(example = 25.3))]
    pub x_m: f64,
    /// Distance between its two shear sections (m).
    #[serde(default = "default_gap")]
    #[cfg_attr(feature = "schema", schema(example = 0.25))]
    pub gap_m: f64,
    /// The pair signal V(x_a) − V(x_b) + ∫q dx, sample by sample (N).
    pub load_n: Vec<f64>,
    /// The rail the pair is on, at a two-rail site (docs/model.md §9); absent: a lumped pair
    /// reading both rails.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rail: Option<Rail>,
}

fn default_gap() -> f64 {
    SiteInput::default().gap_m
}

/// Raw pair signals: what a site's logger records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct Signals {
    #[cfg_attr(feature = "schema", schema(example = 5000.0))]
    pub sample_rate_hz: f64,
    /// Time of the first sample (s); informative only.
    #[serde(default)]
    pub t0_s: f64,
    pub pairs: Vec<PairSignal>,
}

/// One vehicle of a train passage (docs/interface.md "Train file"): its name and its axles in the
/// passage's running order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct PassageVehicle {
    #[cfg_attr(feature = "schema", schema(example = "freight-wagon"))]
    pub vehicle: String,
    pub first_axle: usize,
    pub axle_count: usize,
    /// The vehicle's wheel flats as given, each with its true impacts (docs/interface.md "Wheel
    /// flats"; axles within the vehicle). Absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flats: Option<Vec<railwim_model::flat::FlatEcho>>,
}

/// The travel that must lie between a record's edge and its first or last pulse for the train to
/// be taken as wholly inside it (m; docs/signals.md "Incomplete trains"): a coupling gap is at
/// most 100 m in a train file but 1–10 m in a real train, and no vehicle overhangs its end axle by
/// more than a few metres, so 20 m of quiet record says that no axle of the same train was
/// running just outside it. The default of the weighing's `quiet_m` option.
pub const QUIET_M: f64 = 20.0;

/// The smallest and largest axle load a railway axle can plausibly weigh (t): an empty two-axle
/// wagon's axle is about 6 t, a trolley's about 1 t; EN 15528's heaviest category is 25 t and no
/// railway carries 40 t axles.
pub const PLAUSIBLE_AXLE_MIN_T: f64 = 1.0;
/// See [`PLAUSIBLE_AXLE_MIN_T`].
pub const PLAUSIBLE_AXLE_MAX_T: f64 = 40.0;

/// Whether an axle load (N) lies within [`PLAUSIBLE_AXLE_MIN_T`] and [`PLAUSIBLE_AXLE_MAX_T`].
pub(crate) fn plausible_axle(estimate_n: f64) -> bool {
    let t = estimate_n / GRAVITY_MPS2 / 1000.0;
    (PLAUSIBLE_AXLE_MIN_T..=PLAUSIBLE_AXLE_MAX_T).contains(&t)
}
