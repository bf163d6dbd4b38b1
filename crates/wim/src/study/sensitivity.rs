//! The sensitivity study (docs/studies.md "Sensitivity", paper §4 and Table 5): how the train
//! speed, the track class, the train type, the contact stiffness and the railpads move the
//! dynamic load per axle, over a grid of their values, and the Pearson correlation matrix of the
//! factors and the load.
//!
//! Each cell is a real passage of the model: the vehicle's passage set-up (docs/model.md §5) and
//! its readings at the site (§6) on a synthetic profile of the class (§4). The receptances depend
//! on the train, the speed and the track (the railpads), never on the class or the phases, and a
//! contact stiffness only re-solves the stored couplings; so one set-up per train × speed ×
//! railpad serves every class, contact level and profile, and each profile costs one complex
//! multiply–add per harmonic and reading. Groups run in parallel (rayon); every profile is a pure
//! function of (seed, index), so the report is bit-identical whatever the thread count.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use railwim_model::warning::{Warning, WarningCode, Warnings};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::super::calibration::check_profiles;
use super::super::stats::{mean, sample_correlation};
use super::super::{Progress, WimError};
use railwim_model::interaction::PassageSetup;
use railwim_model::site::{ReadingModel, Site, SiteInput};
use railwim_model::track::{RailpadInput, Track, TrackInput};
use railwim_model::train::Train;
use railwim_model::unevenness::{GENERATOR, Spectrum, TrackClass};
use railwim_model::variant::variant_name;
use railwim_model::vehicle::{LoadedVehicle, Vehicle};
use railwim_model::{InvalidInput, require_non_negative, require_positive};

/// The most cells (one set of factor values) a study may have: the full default factorial is
/// 1,728.
pub const MAX_CELLS: usize = 20_000;
/// The most rows (cells × profiles) a report may hold: each row is one passage's dynamic load.
pub const MAX_ROWS: usize = 50_000;
/// The most passage set-ups (trains × speeds × railpad stiffnesses × railpad dampings), the
/// expensive part: the default grid has 72.
pub const MAX_SETUPS: usize = 500;
/// The stiffest railpad accepted (kN/mm per rail seat) and the most damping (kN s/m).
pub const MAX_RAILPAD_STIFFNESS_KN_PER_MM: f64 = 10_000.0;
pub const MAX_RAILPAD_DAMPING_KNS_PER_M: f64 = 1_000.0;

/// The six factors in Table 5's order, as the report's `factors` names them (each a field of a
/// row).
pub const FACTORS: [&str; 6] = [
    "speed_mps",
    "track_class",
    "train",
    "contact",
    "railpad_stiffness_kn_per_mm",
    "railpad_damping_kns_per_m",
];

/// The paper's Table 5 (V, C, T, C_S, k_p, c_p, DL), completed above the diagonal.
pub const PAPER_TABLE_5: [[f64; 7]; 7] = {
    const L: [[f64; 7]; 7] = [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-5.37e-2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [-9.87e-17, -3.34e-17, 1.0, 0.0, 0.0, 0.0, 0.0],
        [4.15e-2, -2.48e-2, 9.99e-2, 1.0, 0.0, 0.0, 0.0],
        [-1.11e-2, -1.53e-3, -1.65e-17, -1.11e-3, 1.0, 0.0, 0.0],
        [-2.19e-1, -3.04e-2, 2.50e-17, 2.34e-2, -4.11e-2, 1.0, 0.0],
        [1.45e-1, -1.18e-1, 9.46e-1, -9.17e-1, -5.05e-3, 7.99e-2, 1.0],
    ];
    let mut m = L;
    let mut i = 0;
    while i < 7 {
        let mut j = i + 1;
        while j < 7 {
            m[i][j] = L[j][i];
            j += 1;
        }
        i += 1;
    }
    m
};

/// The two trains of the paper's study (docs/model.md §2), the ones Table 4 gives contact
/// stiffnesses for. Encoded 0 and 1 in the correlation, in this order (the lighter first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", value(rename_all = "kebab-case"))]
pub enum StudyTrain {
    AlfaPendular,
    FreightWagon,
}

impl StudyTrain {
    pub const ALL: [Self; 2] = [Self::AlfaPendular, Self::FreightWagon];

    /// The name as JSON spells it (serde's): the preset's name.
    pub fn as_str(self) -> &'static str {
        variant_name(&self)
    }

    /// The train named `name` (a preset name), the error naming `field`.
    pub fn parse(field: &str, name: &str) -> Result<Self, InvalidInput> {
        Self::ALL
            .into_iter()
            .find(|t| t.as_str() == name.trim())
            .ok_or_else(|| {
                InvalidInput::new(
                    field,
                    format!(
                        "unknown train '{name}' (the study runs alfa-pendular and freight-wagon, \
                         the trains paper Table 4 gives contact stiffnesses for)"
                    ),
                )
            })
    }

    /// The factor's value in the correlation.
    pub fn code(self) -> f64 {
        match self {
            Self::AlfaPendular => 0.0,
            Self::FreightWagon => 1.0,
        }
    }

    fn vehicle(self) -> Result<Vehicle, InvalidInput> {
        Vehicle::preset(self.as_str())
            .ok_or_else(|| InvalidInput::new("trains", format!("no preset {}", self.as_str())))
    }

    /// Paper Table 4: (K_h,din+, K_h,din−) per wheel for classes 1 to 7 (N/m).
    fn table_4(self) -> [(f64, f64); 7] {
        match self {
            Self::AlfaPendular => [
                (1.282e9, 1.182e9),
                (1.288e9, 1.227e9),
                (1.232e9, 1.205e9),
                (1.224e9, 1.208e9),
                (1.197e9, 1.177e9),
                (1.209e9, 1.176e9),
                (1.187e9, 1.185e9),
            ],
            Self::FreightWagon => [
                (1.442e9, 1.438e9),
                (1.417e9, 1.414e9),
                (1.419e9, 1.417e9),
                (1.396e9, 1.396e9),
                (1.404e9, 1.402e9),
                (1.403e9, 1.402e9),
                (1.402e9, 1.402e9),
            ],
        }
    }
}

/// The contact stiffness of a cell (paper §4): Eq. 3 at the static wheel load, or Table 4's value
/// of the class at the largest or smallest dynamic load of 40 m/s. Encoded 0, +1, −1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ContactLevel {
    /// K_h,est: Eq. 3 at the static wheel load (the model's own linearised Hertz spring).
    #[serde(rename = "est")]
    #[cfg_attr(feature = "clap", value(name = "est"))]
    Est,
    /// K_h,din+: Table 4, the stiffness at the class's largest dynamic load.
    #[serde(rename = "din+")]
    #[cfg_attr(feature = "clap", value(name = "din+"))]
    DinPlus,
    /// K_h,din−: Table 4, the stiffness at the class's smallest dynamic load.
    #[serde(rename = "din-")]
    #[cfg_attr(feature = "clap", value(name = "din-"))]
    DinMinus,
}

impl ContactLevel {
    pub const ALL: [Self; 3] = [Self::Est, Self::DinPlus, Self::DinMinus];

    /// The name as JSON spells it: serde's.
    pub fn as_str(self) -> &'static str {
        variant_name(&self)
    }

    /// The level named `name`, the error naming `field`.
    pub fn parse(field: &str, name: &str) -> Result<Self, InvalidInput> {
        Self::ALL
            .into_iter()
            .find(|l| l.as_str() == name.trim())
            .ok_or_else(|| {
                InvalidInput::new(
                    field,
                    format!("unknown contact level '{name}' (est, din+, din-)"),
                )
            })
    }

    /// The factor's value in the correlation.
    pub fn code(self) -> f64 {
        match self {
            Self::Est => 0.0,
            Self::DinPlus => 1.0,
            Self::DinMinus => -1.0,
        }
    }

    /// The wheel's contact stiffness (N/m) for `train` on `class`: `None` is Eq. 3 at the static
    /// load. Class 8 (A = 0) has no dynamic load, so its extremes are the static load's K_h,est.
    pub fn wheel_stiffness(self, train: StudyTrain, class: TrackClass) -> Option<f64> {
        let row = train.table_4().get(usize::from(class.get()) - 1).copied();
        match (self, row) {
            (Self::Est, _) | (_, None) => None,
            (Self::DinPlus, Some((plus, _))) => Some(plus),
            (Self::DinMinus, Some((_, minus))) => Some(minus),
        }
    }
}

/// A sensitivity study to run (docs/studies.md "Sensitivity"): the values of each factor, the
/// full factorial of them is run. Omitted fields take the default grid's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct SensitivitySpec {
    /// Train speeds (m/s), each below the track's critical speed.
    #[cfg_attr(feature = "schema", schema(example = json!([5.0, 10.0, 20.0, 40.0])))]
    pub speeds_mps: Vec<f64>,
    /// FRA track classes, 1 (worst) to 8 (smooth).
    #[cfg_attr(feature = "schema", schema(example = json!([1, 2, 3, 4, 5, 6, 7, 8])))]
    pub track_classes: Vec<u8>,
    pub trains: Vec<StudyTrain>,
    pub contact: Vec<ContactLevel>,
    /// Railpad stiffness per rail seat (kN/mm), greater than 0, at most 10,000.
    #[cfg_attr(feature = "schema", schema(example = json!([40.0, 100.0, 500.0])))]
    pub railpad_stiffness_kn_per_mm: Vec<f64>,
    /// Railpad damping per rail seat (kN s/m), 0 to 1,000.
    #[cfg_attr(feature = "schema", schema(example = json!([10.0, 20.0, 30.0])))]
    pub railpad_damping_kns_per_m: Vec<f64>,
    /// Synthetic profiles per cell, 1 to 10,000: profile i of every cell of a class is the same.
    #[cfg_attr(feature = "schema", schema(example = 1))]
    pub profiles: u32,
    /// Seed of the profiles (profile i is stream i of the seed). Over REST at most 2^53 − 1, so
    /// that JavaScript clients read it back exactly.
    #[cfg_attr(
        feature = "schema",
        schema(minimum = 0, maximum = 9007199254740991_u64)
    )]
    pub seed: u64,
    /// The track; its railpad is replaced by each cell's.
    pub track: TrackInput,
}

impl Default for SensitivitySpec {
    /// The default grid: the paper's §4 values, the full factorial (1,728 cells).
    fn default() -> Self {
        Self {
            speeds_mps: vec![5.0, 10.0, 20.0, 40.0],
            track_classes: (TrackClass::MIN..=TrackClass::MAX).collect(),
            trains: StudyTrain::ALL.to_vec(),
            contact: ContactLevel::ALL.to_vec(),
            railpad_stiffness_kn_per_mm: vec![40.0, 100.0, 500.0],
            railpad_damping_kns_per_m: vec![10.0, 20.0, 30.0],
            profiles: 1,
            seed: 0,
            track: TrackInput::default(),
        }
    }
}

/// A checked sensitivity study: what [`sensitivity`] runs.
#[derive(Debug, Clone)]
pub struct SensitivityGrid {
    pub speeds_mps: Vec<f64>,
    pub track_classes: Vec<TrackClass>,
    pub trains: Vec<StudyTrain>,
    pub contact: Vec<ContactLevel>,
    /// (k_p N/m, c_p N s/m), stiffness-major.
    pub railpads: Vec<(f64, f64)>,
    /// The track of each railpad, in `railpads`' order.
    pub tracks: Vec<Track>,
    pub profiles: u32,
    pub seed: u64,
}

fn non_empty<T>(field: &str, list: &[T]) -> Result<(), InvalidInput> {
    if list.is_empty() {
        Err(InvalidInput::new(field, "must list at least one value"))
    } else {
        Ok(())
    }
}

/// The first repeated value of `list` is refused: it would weigh its cells twice.
fn distinct<T: PartialEq + std::fmt::Debug>(field: &str, list: &[T]) -> Result<(), InvalidInput> {
    for (i, v) in list.iter().enumerate() {
        if list[..i].contains(v) {
            return Err(InvalidInput::new(
                format!("{field}[{i}]"),
                format!("repeats {v:?}"),
            ));
        }
    }
    Ok(())
}

fn at_most(field: &str, v: f64, max: f64) -> Result<f64, InvalidInput> {
    if v > max {
        Err(InvalidInput::new(
            field,
            format!("must be at most {max} (got {v})"),
        ))
    } else {
        Ok(v)
    }
}

impl SensitivitySpec {
    /// The number of cells of the factorial (what progress counts), whether or not the spec is
    /// valid.
    pub fn cells(&self) -> usize {
        [
            self.speeds_mps.len(),
            self.track_classes.len(),
            self.trains.len(),
            self.contact.len(),
            self.railpad_stiffness_kn_per_mm.len(),
            self.railpad_damping_kns_per_m.len(),
        ]
        .iter()
        .fold(1usize, |n, &k| n.saturating_mul(k))
    }

    /// The spec checked: every list non-empty, without repeats, each value in range (a speed below
    /// the critical speed of every railpad's track), and the grid within [`MAX_CELLS`],
    /// [`MAX_ROWS`] and [`MAX_SETUPS`]. Errors name the field (`speeds_mps[2]`).
    pub fn check(&self) -> Result<SensitivityGrid, InvalidInput> {
        non_empty("speeds_mps", &self.speeds_mps)?;
        non_empty("track_classes", &self.track_classes)?;
        non_empty("trains", &self.trains)?;
        non_empty("contact", &self.contact)?;
        non_empty(
            "railpad_stiffness_kn_per_mm",
            &self.railpad_stiffness_kn_per_mm,
        )?;
        non_empty("railpad_damping_kns_per_m", &self.railpad_damping_kns_per_m)?;
        check_profiles("profiles", self.profiles)?;
        let track_classes = self
            .track_classes
            .iter()
            .enumerate()
            .map(|(i, &c)| TrackClass::parse(&format!("track_classes[{i}]"), i64::from(c)))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, &k) in self.railpad_stiffness_kn_per_mm.iter().enumerate() {
            let f = format!("railpad_stiffness_kn_per_mm[{i}]");
            at_most(
                &f,
                require_positive(&f, k)?,
                MAX_RAILPAD_STIFFNESS_KN_PER_MM,
            )?;
        }
        for (i, &c) in self.railpad_damping_kns_per_m.iter().enumerate() {
            let f = format!("railpad_damping_kns_per_m[{i}]");
            at_most(
                &f,
                require_non_negative(&f, c)?,
                MAX_RAILPAD_DAMPING_KNS_PER_M,
            )?;
        }
        for (i, &v) in self.speeds_mps.iter().enumerate() {
            require_positive(&format!("speeds_mps[{i}]"), v)?;
        }
        distinct("speeds_mps", &self.speeds_mps)?;
        distinct("track_classes", &self.track_classes)?;
        distinct("trains", &self.trains)?;
        distinct("contact", &self.contact)?;
        distinct(
            "railpad_stiffness_kn_per_mm",
            &self.railpad_stiffness_kn_per_mm,
        )?;
        distinct("railpad_damping_kns_per_m", &self.railpad_damping_kns_per_m)?;
        let cells = self.cells();
        if cells > MAX_CELLS {
            return Err(InvalidInput::new(
                "cells",
                format!("the grid has {cells} cells, more than the {MAX_CELLS} a study may have"),
            ));
        }
        let rows = cells.saturating_mul(self.profiles as usize);
        if rows > MAX_ROWS {
            return Err(InvalidInput::new(
                "profiles",
                format!(
                    "{cells} cells × {} profiles = {rows} passages, more than the {MAX_ROWS} a \
                     study may have",
                    self.profiles
                ),
            ));
        }
        let setups = self.trains.len()
            * self.speeds_mps.len()
            * self.railpad_stiffness_kn_per_mm.len()
            * self.railpad_damping_kns_per_m.len();
        if setups > MAX_SETUPS {
            return Err(InvalidInput::new(
                "speeds_mps",
                format!(
                    "trains × speeds × railpad stiffnesses × railpad dampings = {setups} passage \
                     set-ups, more than the {MAX_SETUPS} a study may have"
                ),
            ));
        }
        let mut railpads = Vec::new();
        let mut tracks = Vec::new();
        for &k in &self.railpad_stiffness_kn_per_mm {
            for &c in &self.railpad_damping_kns_per_m {
                let (k, c) = (k * 1e6, c * 1e3);
                let input = TrackInput {
                    railpad: Some(RailpadInput {
                        stiffness_n_per_m: k,
                        damping_ns_per_m: c,
                    }),
                    ..self.track.clone()
                };
                let track = Track::from_input(&input).map_err(|e| e.within("track"))?;
                for (i, &v) in self.speeds_mps.iter().enumerate() {
                    let v_cr = track.critical_speed();
                    if v >= v_cr {
                        return Err(InvalidInput::new(
                            format!("speeds_mps[{i}]"),
                            format!(
                                "{v} m/s is at or above the critical speed {v_cr:.1} m/s of the \
                                 track with railpads of {} kN/mm",
                                k / 1e6
                            ),
                        ));
                    }
                }
                railpads.push((k, c));
                tracks.push(track);
            }
        }
        Ok(SensitivityGrid {
            speeds_mps: self.speeds_mps.clone(),
            track_classes,
            trains: self.trains.clone(),
            contact: self.contact.clone(),
            railpads,
            tracks,
            profiles: self.profiles,
            seed: self.seed,
        })
    }
}

impl SensitivityGrid {
    pub fn cells(&self) -> usize {
        self.speeds_mps.len()
            * self.track_classes.len()
            * self.trains.len()
            * self.contact.len()
            * self.railpads.len()
    }
}

/// One passage of the study: a cell's factor values (as the correlation encodes them), its
/// dynamic load, and what an engineer reads beside them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct SensitivityRow {
    #[cfg_attr(feature = "schema", schema(example = 40.0))]
    pub speed_mps: f64,
    #[cfg_attr(feature = "schema", schema(example = 4))]
    pub track_class: u8,
    /// The train's code: 0 alfa-pendular, 1 freight-wagon (`train_name`).
    #[cfg_attr(feature = "schema", schema(example = 0.0))]
    pub train: f64,
    /// The contact level's code: 0 est, +1 din+, −1 din− (`contact_level`).
    #[cfg_attr(feature = "schema", schema(example = 0.0))]
    pub contact: f64,
    #[cfg_attr(feature = "schema", schema(example = 100.0))]
    pub railpad_stiffness_kn_per_mm: f64,
    #[cfg_attr(feature = "schema", schema(example = 20.0))]
    pub railpad_damping_kns_per_m: f64,
    /// The dynamic load per axle (N): the mean over the vehicle's axles of P_dyn,w, each the mean
    /// of its readings at the site's pairs (paper Eq. 1).
    #[cfg_attr(feature = "schema", schema(example = 129_300.0))]
    pub dynamic_load_n: f64,
    /// The profile (stream of the seed) of the class the passage ran on.
    pub profile: u32,
    #[cfg_attr(feature = "schema", schema(example = "alfa-pendular"))]
    pub train_name: String,
    pub contact_level: ContactLevel,
    /// The contact stiffness of each wheel (kN/m, as Table 4 gives it).
    #[cfg_attr(feature = "schema", schema(example = 1.186e6))]
    pub contact_stiffness_kn_per_m: f64,
    /// The static load per axle Q (N): the mean of the vehicle's axle loads.
    #[cfg_attr(feature = "schema", schema(example = 130_000.0))]
    pub static_load_n: f64,
    /// P_dyn,w of each axle (N), leading axle first.
    pub axle_dynamic_loads_n: Vec<f64>,
}

/// A sensitivity study's result (docs/interface.md "study sensitivity").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct SensitivityReport {
    /// The factors in Table 5's order: each names a field of the rows.
    pub factors: Vec<String>,
    /// The correlation's rows and columns: the factors, then `dynamic_load_n`.
    pub variables: Vec<String>,
    /// One row per cell and profile, speed-major then class, train, contact, railpad stiffness,
    /// railpad damping and profile.
    pub rows: Vec<SensitivityRow>,
    /// The (k+1)×(k+1) Pearson matrix of the factors then `dynamic_load_n` over the rows; `null`
    /// where a factor takes one value only (its correlation is undefined).
    pub correlation: Vec<Vec<Option<f64>>>,
    /// The paper's Table 5 in the same layout, for comparison (from its 188 calculations).
    pub paper_correlation: Vec<Vec<f64>>,
    /// How each factor enters the correlation.
    pub encoding: Vec<FactorEncoding>,
    /// The dynamic load's definition.
    pub definition: String,
    pub cells: usize,
    pub profiles: u32,
    pub seed: u64,
    /// The random streams' generator the profiles were drawn with.
    #[cfg_attr(feature = "schema", schema(example = "chacha8-rand_distr0.6"))]
    pub generator: String,
    /// The spec as run.
    pub spec: SensitivitySpec,
    pub warnings: Vec<Warning>,
}

/// One factor's encoding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct FactorEncoding {
    pub factor: String,
    /// The paper's symbol in Table 5.
    #[cfg_attr(feature = "schema", schema(example = "V"))]
    pub symbol: String,
    pub encoding: String,
}

/// What the report says the dynamic load is.
pub const DEFINITION: &str = "dynamic_load_n: the dynamic load per axle of paper Eq. 1, the mean \
    over the vehicle's axles of P_dyn,w, each wheelset's mean reading over the site's six gauge \
    pairs, for one passage on one synthetic profile of the class; profile i is the same for every \
    cell of a class (and has the same phases in every class), so the other factors are compared on \
    equal terms";

fn encodings() -> Vec<FactorEncoding> {
    let e = |factor: &str, symbol: &str, encoding: &str| FactorEncoding {
        factor: factor.into(),
        symbol: symbol.into(),
        encoding: encoding.into(),
    };
    vec![
        e("speed_mps", "V", "the speed (m/s)"),
        e(
            "track_class",
            "C",
            "the FRA class number, 1 (worst) to 8 (smooth)",
        ),
        e("train", "T", "0 alfa-pendular, 1 freight-wagon"),
        e(
            "contact",
            "C_S",
            "0 K_h,est (Eq. 3 at the static load), +1 K_h,din+, -1 K_h,din- (Table 4)",
        ),
        e(
            "railpad_stiffness_kn_per_mm",
            "k_p",
            "the stiffness per rail seat (kN/mm)",
        ),
        e(
            "railpad_damping_kns_per_m",
            "c_p",
            "the damping per rail seat (kN s/m)",
        ),
        e("dynamic_load_n", "DL", "the dynamic load per axle (N)"),
    ]
}

/// The Pearson matrix of `columns` (each one variable over the same rows): `None` off the
/// diagonal and on it where a column does not vary; the diagonal is 1 otherwise.
pub fn correlation_matrix(columns: &[Vec<f64>]) -> Vec<Vec<Option<f64>>> {
    let varies: Vec<bool> = columns
        .iter()
        .map(|c| c.iter().any(|v| *v != c[0]))
        .collect();
    (0..columns.len())
        .map(|i| {
            (0..columns.len())
                .map(|j| {
                    (varies[i] && varies[j]).then(|| {
                        if i == j {
                            1.0
                        } else {
                            sample_correlation(&columns[i], &columns[j]).clamp(-1.0, 1.0)
                        }
                    })
                })
                .collect()
        })
        .collect()
}

/// One passage set-up's cells: a train at a speed on a railpad's track.
#[derive(Clone, Copy)]
struct Group {
    speed: usize,
    train: usize,
    railpad: usize,
}

/// A row with its place in the report's order.
type Keyed = ((usize, usize, usize, usize, usize, u32), SensitivityRow);
/// A set-up's rows and its warnings.
type GroupRows = (Vec<Keyed>, Vec<Warning>);

/// Runs the study: the full factorial of the spec's values. `progress(done, total)` is called as
/// cells finish (total = [`SensitivitySpec::cells`]); returning `false` cancels at the next
/// class of a set-up.
pub fn sensitivity(
    spec: &SensitivitySpec,
    progress: Progress<'_>,
) -> Result<SensitivityReport, WimError> {
    let grid = spec.check()?;
    let total = grid.cells();
    let site = Site::from_input(&SiteInput::default())?;
    // Profile i of each class, on the one midpoint grid every class spectrum is on.
    let spectra: Vec<Spectrum> = grid
        .track_classes
        .iter()
        .map(|&c| Spectrum::of_class(c))
        .collect();
    let wavenumbers = spectra[0].wavenumbers.clone();
    let mut groups = Vec::new();
    for speed in 0..grid.speeds_mps.len() {
        for train in 0..grid.trains.len() {
            for railpad in 0..grid.railpads.len() {
                groups.push(Group {
                    speed,
                    train,
                    railpad,
                });
            }
        }
    }
    let done = AtomicUsize::new(0);
    let cancelled = AtomicBool::new(false);
    if !progress(0, total) {
        return Err(WimError::Cancelled);
    }
    let per_group: Vec<Result<GroupRows, WimError>> = groups
        .par_iter()
        .map(|g| {
            let cell_done = |n: usize| {
                let d = done.fetch_add(n, Ordering::Relaxed) + n;
                if !progress(d, total) {
                    cancelled.store(true, Ordering::Relaxed);
                }
            };
            run_group(
                &grid,
                &site,
                &spectra,
                &wavenumbers,
                *g,
                &cancelled,
                cell_done,
            )
        })
        .collect();
    if cancelled.load(Ordering::Relaxed) {
        return Err(WimError::Cancelled);
    }
    let mut keyed = Vec::with_capacity(total * grid.profiles as usize);
    let mut warnings: Vec<Warning> = Vec::new();
    for r in per_group {
        let (rows, w) = r?;
        keyed.extend(rows);
        warnings.extend_joined(w);
    }
    keyed.sort_by_key(|(k, _)| *k);
    let rows: Vec<SensitivityRow> = keyed.into_iter().map(|(_, r)| r).collect();
    let columns: Vec<Vec<f64>> = vec![
        rows.iter().map(|r| r.speed_mps).collect(),
        rows.iter().map(|r| f64::from(r.track_class)).collect(),
        rows.iter().map(|r| r.train).collect(),
        rows.iter().map(|r| r.contact).collect(),
        rows.iter().map(|r| r.railpad_stiffness_kn_per_mm).collect(),
        rows.iter().map(|r| r.railpad_damping_kns_per_m).collect(),
        rows.iter().map(|r| r.dynamic_load_n).collect(),
    ];
    let correlation = correlation_matrix(&columns);
    for (name, row) in FACTORS.iter().zip(&correlation) {
        if row.iter().all(Option::is_none) {
            warnings.push(Warning::new(
                WarningCode::StudySetting,
                format!("{name} takes one value only: its correlations are undefined (null)"),
            ));
        }
    }
    if grid
        .track_classes
        .iter()
        .any(|c| c.get() == TrackClass::MAX)
        && grid.contact.iter().any(|&c| c != ContactLevel::Est)
    {
        warnings.push(Warning::new(
            WarningCode::StudySetting,
            "class 8 (A = 0) has no dynamic load: its din+ and din- are K_h,est (Table 4 stops \
             at class 7)",
        ));
    }
    Ok(SensitivityReport {
        factors: FACTORS.iter().map(|s| s.to_string()).collect(),
        variables: FACTORS
            .iter()
            .chain(&["dynamic_load_n"])
            .map(|s| s.to_string())
            .collect(),
        rows,
        correlation,
        paper_correlation: PAPER_TABLE_5.iter().map(|r| r.to_vec()).collect(),
        encoding: encodings(),
        definition: DEFINITION.into(),
        cells: total,
        profiles: grid.profiles,
        seed: grid.seed,
        generator: GENERATOR.into(),
        spec: spec.clone(),
        warnings,
    })
}

/// The cells of one set-up: every class, contact level and profile of a train at a speed on a
/// railpad's track. Contact levels re-solve the set-up's stored couplings
/// ([`PassageSetup::with_train_loads`]); a stiffness met twice (est, or class 8's extremes) is
/// solved once.
fn run_group(
    grid: &SensitivityGrid,
    site: &Site,
    spectra: &[Spectrum],
    wavenumbers: &[f64],
    g: Group,
    cancelled: &AtomicBool,
    cell_done: impl Fn(usize),
) -> Result<GroupRows, WimError> {
    if cancelled.load(Ordering::Relaxed) {
        return Ok((Vec::new(), Vec::new()));
    }
    let train = grid.trains[g.train];
    let speed = grid.speeds_mps[g.speed];
    let (k_p, c_p) = grid.railpads[g.railpad];
    let vehicle = LoadedVehicle::new(train.vehicle()?);
    let static_load_n = mean(&vehicle.axle_loads());
    let base = PassageSetup::new(
        &grid.tracks[g.railpad],
        &vehicle,
        speed,
        wavenumbers,
        site.gap_m,
        false,
    )
    .map_err(|e| e.within(&format!("speeds_mps[{}]", g.speed)))?;
    let warnings = base.warnings.clone();
    let est_k = vehicle.wheel_contact_stiffness()[0][0];
    // (wheel stiffness bits, reading model) for each stiffness solved so far.
    let mut models: Vec<(Option<u64>, ReadingModel)> = vec![(None, ReadingModel::new(&base, site))];
    let mut rows = Vec::new();
    for (ci, (&class, spectrum)) in grid.track_classes.iter().zip(spectra).enumerate() {
        if cancelled.load(Ordering::Relaxed) {
            return Ok((Vec::new(), Vec::new()));
        }
        let phasors = (0..grid.profiles)
            .map(|i| base.phasors(&spectrum.profile(grid.seed, u64::from(i))))
            .collect::<Result<Vec<_>, _>>()?;
        for (li, &level) in grid.contact.iter().enumerate() {
            let k = level.wheel_stiffness(train, class);
            let key = k.map(f64::to_bits);
            let m = match models.iter().position(|(b, _)| *b == key) {
                Some(m) => m,
                None => {
                    let contact = vehicle
                        .clone()
                        .with_wheel_contact_stiffness("contact", k.unwrap_or(est_k))?;
                    let setup = base.with_train_loads(&Train::single(contact))?;
                    models.push((key, ReadingModel::new(&setup, site)));
                    models.len() - 1
                }
            };
            let readings = &models[m].1;
            for (i, c) in phasors.iter().enumerate() {
                let axles = readings.p_dyn(c);
                rows.push((
                    (g.speed, ci, g.train, li, g.railpad, i as u32),
                    SensitivityRow {
                        speed_mps: speed,
                        track_class: class.get(),
                        train: train.code(),
                        contact: level.code(),
                        railpad_stiffness_kn_per_mm: k_p / 1e6,
                        railpad_damping_kns_per_m: c_p / 1e3,
                        dynamic_load_n: mean(&axles),
                        profile: i as u32,
                        train_name: train.as_str().into(),
                        contact_level: level,
                        contact_stiffness_kn_per_m: k.unwrap_or(est_k) / 1e3,
                        static_load_n,
                        axle_dynamic_loads_n: axles,
                    },
                ));
            }
        }
        cell_done(grid.contact.len());
    }
    Ok((rows, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;
    use railwim_model::contact::wheel_contact_stiffness;

    #[test]
    fn correlation_matrix_matches_a_hand_computed_example() {
        // x = 1,2,3,4; y = 2,1,4,3: Σdxdy = 3, Σdx² = Σdy² = 5, r = 0.6.
        // z = 4,3,2,1 = 5 − x: r(x,z) = −1, r(y,z) = −0.6. w constant: undefined.
        let cols = vec![
            vec![1.0, 2.0, 3.0, 4.0],
            vec![2.0, 1.0, 4.0, 3.0],
            vec![4.0, 3.0, 2.0, 1.0],
            vec![7.0; 4],
        ];
        let m = correlation_matrix(&cols);
        let want = [[1.0, 0.6, -1.0], [0.6, 1.0, -0.6], [-1.0, -0.6, 1.0]];
        for i in 0..3 {
            for j in 0..3 {
                let got = m[i][j].unwrap();
                assert!((got - want[i][j]).abs() < 1e-12, "{i},{j}: {got}");
            }
            assert_eq!(m[i][3], None);
            assert_eq!(m[3][i], None);
        }
        assert_eq!(m[3][3], None);
    }

    #[test]
    fn the_papers_table_5_is_symmetric_and_not_a_correlation_matrix() {
        for (i, row) in PAPER_TABLE_5.iter().enumerate() {
            assert_eq!(row[i], 1.0);
            for (j, v) in row.iter().enumerate() {
                assert_eq!(*v, PAPER_TABLE_5[j][i]);
            }
        }
        // T, C_S, DL: r(T,DL) = 0.946 and r(C_S,DL) = −0.917 with r(T,C_S) = 0.0999 cannot all
        // hold: the 3×3 matrix has a negative determinant (docs/studies.md).
        let (a, b, c) = (
            PAPER_TABLE_5[3][2],
            PAPER_TABLE_5[6][2],
            PAPER_TABLE_5[6][3],
        );
        let det = 1.0 - a * a - b * b - c * c + 2.0 * a * b * c;
        assert!(det < -0.5, "{det}");
    }

    #[test]
    fn the_default_grid_is_the_full_factorial_of_the_papers_values() {
        let s = SensitivitySpec::default();
        assert_eq!(s.cells(), 4 * 8 * 2 * 3 * 3 * 3);
        let g = s.check().unwrap();
        assert_eq!(g.cells(), 1728);
        assert_eq!(g.railpads.len(), 9);
    }

    #[test]
    fn table_4_levels_and_class_8() {
        let c = |n: i64| TrackClass::parse("c", n).unwrap();
        let t = StudyTrain::AlfaPendular;
        assert_eq!(
            ContactLevel::DinPlus.wheel_stiffness(t, c(1)),
            Some(1.282e9)
        );
        assert_eq!(
            ContactLevel::DinMinus.wheel_stiffness(t, c(7)),
            Some(1.185e9)
        );
        assert_eq!(ContactLevel::DinPlus.wheel_stiffness(t, c(8)), None);
        assert_eq!(ContactLevel::Est.wheel_stiffness(t, c(3)), None);
        // K_h,est of Table 4's caption is the model's Eq. 3 at the static wheel load.
        let est = wheel_contact_stiffness(65_000.0);
        assert!((est / 1.186e9 - 1.0).abs() < 5e-4);
    }
}
