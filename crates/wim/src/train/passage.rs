//! A train passage in readings form (a simulated train's passage, docs/interface.md "Train
//! file") and its reduction to the phase-1 axles the weighing takes.

use serde::{Deserialize, Serialize};

use super::estimate::check_groups;
use super::{Identification, PassageVehicle, TrainAxles, VehicleGroup};
use crate::estimate::passage::{RailReadings, check_rail_reading_lists};
use crate::estimate::{check_reading_lists, check_unsprung_masses};
use railwim_model::InvalidInput;
use railwim_model::train::{Direction, MAX_TRAIN_AXLES};

/// A train passage given by its readings: every per-axle list runs over all the train's axles in
/// running order; other fields of a simulated passage are ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct TrainPassage {
    #[cfg_attr(feature = "schema", schema(example = 30.0))]
    pub speed_mps: f64,
    /// reading[axle][pair] (N), all axles.
    pub pair_readings_n: Vec<Vec<f64>>,
    /// M_r per axle; when absent, each vehicle's definition's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unsprung_mass_kg: Option<Vec<f64>>,
    pub vehicles: Vec<PassageVehicle>,
    #[serde(default)]
    pub direction: Direction,
    /// At a two-rail site: each rail's readings (a two-rail `simulate --train` output's
    /// `rails`); `pair_readings_n` are then the two rails' sums.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rails: Option<RailReadings>,
}

impl TrainPassage {
    /// The passage's axles, checked: one speed for all, the vehicles named by the passage
    /// (identification `given`).
    pub fn axles(&self) -> Result<TrainAxles, InvalidInput> {
        check_reading_lists(self.speed_mps, &self.pair_readings_n, MAX_TRAIN_AXLES)?;
        if let Some(r) = &self.rails {
            check_rail_reading_lists(
                &self.pair_readings_n,
                [&r.left.pair_readings_n, &r.right.pair_readings_n],
                MAX_TRAIN_AXLES,
            )?;
        }
        let na = self.pair_readings_n.len();
        check_groups(
            self.vehicles.iter().map(|v| (v.first_axle, v.axle_count)),
            self.vehicles.len(),
            na,
        )?;
        if let Some(i) = self
            .vehicles
            .iter()
            .position(|v| v.vehicle.trim().is_empty() || v.vehicle.len() > 100)
        {
            return Err(InvalidInput::new(
                format!("passage.vehicles[{i}].vehicle"),
                "must name the vehicle (1 to 100 characters)",
            ));
        }
        if let Some(m) = &self.unsprung_mass_kg {
            check_unsprung_masses(m, na)?;
        }
        Ok(TrainAxles {
            direction: self.direction,
            speeds_mps: vec![self.speed_mps; na],
            readings_n: self.pair_readings_n.clone(),
            axle_positions_m: None,
            unsprung_mass_kg: self.unsprung_mass_kg.clone(),
            noise_from_signals: None,
            rail_noise_from_signals: None,
            vehicles: self
                .vehicles
                .iter()
                .map(|v| VehicleGroup {
                    first_axle: v.first_axle,
                    axle_count: v.axle_count,
                    identification: Identification::Given,
                    candidates: vec![v.vehicle.clone()],
                })
                .collect(),
            warnings: Vec::new(),
            rails: self.rails.as_ref().map(|r| {
                [
                    r.left.pair_readings_n.clone(),
                    r.right.pair_readings_n.clone(),
                ]
            }),
            record: None,
            impacts: None,
            wheel_impacts: None,
        })
    }
}
