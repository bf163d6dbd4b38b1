//! Whole trains (docs/model.md §8): the types that phase 1 of a train (its axles, speeds and
//! vehicles) hands to the weighing.

use railwim_model::warning::Warning;
use serde::{Deserialize, Serialize};

pub use crate::railway::{PassageVehicle, QUIET_M};
pub use railwim_model::train::Direction;

/// How a group of axles was named.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Identification {
    /// The passage itself names the vehicle (a simulated train).
    Given,
    /// Exactly one catalogue vehicle's axle spacings match.
    Identified,
    /// Several catalogue vehicles' spacings match: which one it is cannot be told.
    Ambiguous,
    /// No catalogue vehicle's spacings match.
    Unidentified,
}

/// A group of consecutive axles that form one vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct VehicleGroup {
    pub first_axle: usize,
    pub axle_count: usize,
    pub identification: Identification,
    /// The vehicles the group may be: one when given or identified, several when ambiguous,
    /// none when unidentified.
    pub candidates: Vec<String>,
}

/// A train passage reduced to what the weighing needs (phase 1 of a train).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainAxles {
    pub direction: Direction,
    /// The speed at which each axle crossed the site (m/s), running order.
    pub speeds_mps: Vec<f64>,
    /// The readings of each axle (the pairs left out dropped), N.
    pub readings_n: Vec<Vec<f64>>,
    /// Axle positions from the leading axle (m, negative behind it), when found from signals.
    pub axle_positions_m: Option<Vec<f64>>,
    /// M_r per axle when the passage carries it (kg).
    pub unsprung_mass_kg: Option<Vec<f64>>,
    /// σ_m found in the raw signals' quiet parts (N).
    pub noise_from_signals: Option<f64>,
    /// A two-rail record's σ_m on each rail, found in its quiet parts (N).
    pub rail_noise_from_signals: Option<[f64; 2]>,
    pub vehicles: Vec<VehicleGroup>,
    pub warnings: Vec<Warning>,
    /// At a two-rail site: each rail's readings per axle (left, right; the pairs left out
    /// dropped); `readings_n` are then the two rails' sums (docs/model.md §9).
    pub rails: Option<[Vec<Vec<f64>>; 2]>,
    /// Where the train lies against a raw record's ends; none for a passage given by its
    /// readings (it has no record ends).
    pub record: Option<RecordEdges>,
    /// Each axle's impact detection from a lumped raw record (docs/model.md §12 "Detection");
    /// `None` for a passage given by its readings and for a two-rail record.
    pub impacts: Option<Vec<crate::flats::detect::AxleDetection>>,
    /// Each wheel's impact detection from a two-rail raw record, per rail (left, right) per axle;
    /// `None` for a passage given by its readings and for a lumped record.
    pub wheel_impacts: Option<[Vec<crate::flats::detect::AxleDetection>; 2]>,
}

/// The largest `quiet_m` a weighing takes (m): a record that must be quiet for a kilometre is
/// asking for another train's gap.
pub const MAX_QUIET_M: f64 = 1000.0;

/// A raw record's ends against its train (docs/signals.md "Incomplete trains").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordEdges {
    /// The travel (m, at the fitted speed) from the record's first sample to its first pulse,
    /// and from its last pulse to its last sample.
    pub margins_m: [f64; 2],
    /// Whether the first (last) vehicle group is a vehicle cut by the record's start (end).
    pub cut: [bool; 2],
    /// The quiet travel the record was read with (m; [`QUIET_M`] by default).
    pub quiet_m: f64,
}

impl RecordEdges {
    /// Whether the record starts (`[0]`) and ends (`[1]`) at least `quiet_m` from the train.
    pub fn quiet(&self) -> [bool; 2] {
        self.margins_m.map(|m| m >= self.quiet_m)
    }
}

pub mod coverage;
pub mod estimate;
pub mod input;
pub mod passage;

pub use estimate::{
    CovarianceBasis, MassPerMetre, OverloadSummary, RunningGearEstimate, TrainEstimate, TrainFlat,
    TrainTotal, Unweighed, UnweighedReason, VehicleLimit, VehiclePosition, VehicleWeight,
    calibrations_pair, estimate_train,
};
pub use input::{TrainInput, estimate_train_input};
pub use passage::TrainPassage;
