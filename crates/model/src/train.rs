//! A train: an ordered list of vehicles on one track (docs/model.md §8).

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::vehicle::LoadedVehicle;
use super::{InvalidInput, require_positive};

/// Which way a train runs along the line (docs/model.md §8 "Direction"): `up` toward increasing
/// x, `down` toward decreasing x. Axles are always numbered in running order, leading axle first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    #[default]
    Up,
    Down,
}

impl Direction {
    /// The direction as JSON spells it: serde's.
    pub fn as_str(self) -> &'static str {
        crate::variant::variant_name(&self)
    }
}

/// The default distance from a vehicle's last axle to the next vehicle's first axle (m).
pub const DEFAULT_VEHICLE_GAP_M: f64 = 5.0;

/// The most vehicles and axles a train may have, and its longest axle span (m): a 1.5 km train of
/// 100 four-axle wagons and a few locomotives is inside; the longest trains run in Europe are
/// about 740 m.
pub const MAX_TRAIN_VEHICLES: usize = 150;
pub const MAX_TRAIN_AXLES: usize = 600;
pub const MAX_TRAIN_LENGTH_M: f64 = 2000.0;

/// The distances from one vehicle's last axle to the next one's first that a train may have (m).
/// Each end's overhang (axle to buffer or coupler face) is at least about half a metre on any
/// stock, so a gap under 1 m is not a coupling (identification reads such a spacing as one inside
/// a vehicle); beyond 100 m the vehicles are not one train.
pub const MIN_VEHICLE_GAP_M: f64 = 1.0;
pub const MAX_VEHICLE_GAP_M: f64 = 100.0;

/// A train (docs/model.md §8): loaded vehicles in running order, each after a gap, and the
/// direction it runs. Vehicles are coupled without vertical force; all axles load the same track.
#[derive(Debug, Clone, PartialEq)]
pub struct Train {
    pub vehicles: Vec<LoadedVehicle>,
    /// `gaps_m[j]`: from vehicle j−1's last axle to vehicle j's first (m); `gaps_m[0]` is 0.
    pub gaps_m: Vec<f64>,
    pub direction: Direction,
}

impl Train {
    /// A train of `vehicles` with the gap before each (the first vehicle's is ignored), checked
    /// against the train bounds; errors name `train.vehicles[i].gap_m` and the like.
    pub fn new(
        vehicles: Vec<(LoadedVehicle, f64)>,
        direction: Direction,
    ) -> Result<Self, InvalidInput> {
        if vehicles.is_empty() || vehicles.len() > MAX_TRAIN_VEHICLES {
            return Err(InvalidInput::new(
                "train.vehicles",
                format!(
                    "must list 1 to {MAX_TRAIN_VEHICLES} vehicles (got {})",
                    vehicles.len()
                ),
            ));
        }
        let mut gaps_m = Vec::with_capacity(vehicles.len());
        let mut list = Vec::with_capacity(vehicles.len());
        for (i, (v, gap)) in vehicles.into_iter().enumerate() {
            if i == 0 {
                gaps_m.push(0.0);
            } else {
                let field = format!("train.vehicles[{i}].gap_m");
                let g = require_positive(&field, gap)?;
                if !(MIN_VEHICLE_GAP_M..=MAX_VEHICLE_GAP_M).contains(&g) {
                    return Err(InvalidInput::new(
                        field,
                        format!("must be {MIN_VEHICLE_GAP_M} to {MAX_VEHICLE_GAP_M} m (got {g})"),
                    ));
                }
                gaps_m.push(g);
            }
            list.push(v);
        }
        let train = Self {
            vehicles: list,
            gaps_m,
            direction,
        };
        let axles = train.axle_count();
        if axles > MAX_TRAIN_AXLES {
            return Err(InvalidInput::new(
                "train.vehicles",
                format!("has {axles} axles, more than {MAX_TRAIN_AXLES}"),
            ));
        }
        let length = train.span_m();
        if length > MAX_TRAIN_LENGTH_M {
            return Err(InvalidInput::new(
                "train.vehicles",
                format!("spans {length:.1} m of axles, more than {MAX_TRAIN_LENGTH_M} m"),
            ));
        }
        Ok(train)
    }

    /// One vehicle running up: the passage of today's single-vehicle simulation.
    pub fn single(vehicle: LoadedVehicle) -> Self {
        Self {
            vehicles: vec![vehicle],
            gaps_m: vec![0.0],
            direction: Direction::Up,
        }
    }

    pub fn axle_count(&self) -> usize {
        self.vehicles.iter().map(|v| v.def.axles.len()).sum()
    }

    /// The axles of each vehicle, as index ranges in running order.
    pub fn vehicle_axles(&self) -> Vec<Range<usize>> {
        let mut first = 0;
        self.vehicles
            .iter()
            .map(|v| {
                let r = first..first + v.def.axles.len();
                first = r.end;
                r
            })
            .collect()
    }

    /// Axle positions in the train frame (m), running order: the leading axle at 0, the others
    /// negative behind it; vehicle j's first axle `gaps_m[j]` behind vehicle j−1's last.
    pub fn axle_positions(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.axle_count());
        let mut offset = 0.0;
        for (j, v) in self.vehicles.iter().enumerate() {
            if j > 0 {
                offset = out.last().copied().unwrap_or(0.0) - self.gaps_m[j];
            }
            out.extend(v.def.axle_positions().iter().map(|x| offset + x));
        }
        out
    }

    /// From the leading axle to the last (m).
    pub fn span_m(&self) -> f64 {
        -self.axle_positions().last().copied().unwrap_or(0.0)
    }

    pub fn axle_loads(&self) -> Vec<f64> {
        self.vehicles.iter().flat_map(|v| v.axle_loads()).collect()
    }

    pub fn contact_stiffness(&self) -> Vec<f64> {
        self.vehicles
            .iter()
            .flat_map(|v| v.contact_stiffness())
            .collect()
    }

    pub fn unsprung_masses(&self) -> Vec<f64> {
        self.vehicles
            .iter()
            .flat_map(|v| v.def.unsprung_masses())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Vehicle;

    fn wagon() -> LoadedVehicle {
        LoadedVehicle::new(Vehicle::preset("freight-wagon").unwrap())
    }

    #[test]
    fn axles_follow_each_other_with_the_gaps() {
        let t = Train::new(
            vec![(wagon(), 0.0), (wagon(), 5.0), (wagon(), 2.5)],
            Direction::Up,
        )
        .unwrap();
        // Wagon axles at 0 and −6: then −11, −17, then −19.5, −25.5.
        assert_eq!(
            t.axle_positions(),
            vec![0.0, -6.0, -11.0, -17.0, -19.5, -25.5]
        );
        assert_eq!(t.vehicle_axles(), vec![0..2, 2..4, 4..6]);
        assert_eq!(t.span_m(), 25.5);
    }

    #[test]
    fn bounds_name_the_field() {
        let e = Train::new(vec![(wagon(), 0.0), (wagon(), -1.0)], Direction::Up).unwrap_err();
        assert_eq!(e.field, "train.vehicles[1].gap_m");
        let e = Train::new(vec![(wagon(), 0.0), (wagon(), 0.1)], Direction::Up).unwrap_err();
        assert_eq!(e.field, "train.vehicles[1].gap_m");
        let many = (0..MAX_TRAIN_VEHICLES + 1)
            .map(|_| (wagon(), 5.0))
            .collect();
        assert_eq!(
            Train::new(many, Direction::Up).unwrap_err().field,
            "train.vehicles"
        );
        // 150 wagons with 100 m gaps: 150 × 6 + 149 × 100 m, far beyond 2 km.
        let long = (0..MAX_TRAIN_VEHICLES).map(|_| (wagon(), 100.0)).collect();
        let e = Train::new(long, Direction::Up).unwrap_err();
        assert!(e.message.contains("spans"), "{e}");
    }
}
