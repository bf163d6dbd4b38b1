//! Wheel flats (docs/model.md §12 "Geometry"): the tread's relief that a flat adds to the
//! wheel–rail separation, once per revolution.

use serde::{Deserialize, Serialize};

use crate::InvalidInput;
use crate::side::Rail;

/// The wheel radius a vehicle that gives none is taken to have (m): a 0.92 m wheel.
pub const DEFAULT_WHEEL_RADIUS_M: f64 = 0.46;
/// The wheel radii a vehicle may give (m): from a small-wheeled low-floor wagon's to a
/// locomotive's 1.4 m wheels.
pub const MIN_WHEEL_RADIUS_M: f64 = 0.2;
pub const MAX_WHEEL_RADIUS_M: f64 = 0.7;
/// The longest flat a vehicle may carry (m): beyond 0.2 m a wheel is no longer round enough for
/// the geometry of docs/model.md §12.
pub const MAX_FLAT_LENGTH_M: f64 = 0.2;

/// How a flat's edges stand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum FlatShape {
    /// Worn round in service: a haversine dip of depth L²/(16R).
    #[default]
    Rounded,
    /// New: the chord of length L with sharp edges, depth L²/(8R).
    Sharp,
}

impl FlatShape {
    pub fn as_str(self) -> &'static str {
        crate::variant::variant_name(&self)
    }
}

/// One flat on one wheel, placed in a run's frame: it is under the contact point whenever the
/// wheel's contact point is at `centre_x_m + k·2πR` (k any integer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flat {
    pub length_m: f64,
    pub radius_m: f64,
    pub shape: FlatShape,
    /// A position of the contact point (frame, m) at which the flat's centre touches the rail.
    pub centre_x_m: f64,
}

impl Flat {
    /// A flat, its length and radius checked (errors name `flats`).
    pub fn new(
        length_m: f64,
        radius_m: f64,
        shape: FlatShape,
        centre_x_m: f64,
    ) -> Result<Self, InvalidInput> {
        if !(radius_m.is_finite() && (MIN_WHEEL_RADIUS_M..=MAX_WHEEL_RADIUS_M).contains(&radius_m))
        {
            return Err(InvalidInput::new(
                "wheel_radius_m",
                format!("must be {MIN_WHEEL_RADIUS_M} to {MAX_WHEEL_RADIUS_M} m (got {radius_m})"),
            ));
        }
        if !(length_m.is_finite() && length_m > 0.0 && length_m <= MAX_FLAT_LENGTH_M) {
            return Err(InvalidInput::new(
                "flats",
                format!(
                    "a flat's length_m must be above 0 and at most {MAX_FLAT_LENGTH_M} m (got {length_m})"
                ),
            ));
        }
        if !centre_x_m.is_finite() {
            return Err(InvalidInput::new(
                "flats",
                "a flat's position must be finite",
            ));
        }
        Ok(Self {
            length_m,
            radius_m,
            shape,
            centre_x_m,
        })
    }

    /// The wheel's circumference: the travel between two strikes (m).
    pub fn circumference_m(&self) -> f64 {
        std::f64::consts::TAU * self.radius_m
    }

    /// The flat's largest depth (m): L²/(16R) rounded, L²/(8R) sharp.
    pub fn depth_m(&self) -> f64 {
        let l2 = self.length_m * self.length_m;
        match self.shape {
            FlatShape::Rounded => l2 / (16.0 * self.radius_m),
            FlatShape::Sharp => l2 / (8.0 * self.radius_m),
        }
    }

    /// How far the flat's centre is from the contact point at x (m), in −C/2..C/2.
    pub fn offset_m(&self, x: f64) -> f64 {
        let c = self.circumference_m();
        let u = (x - self.centre_x_m).rem_euclid(c);
        if u > 0.5 * c { u - c } else { u }
    }

    /// The tread's relief at the contact point x (m, ≥ 0): how much farther from the rail the
    /// wheel's surface is than a round wheel's. Rounded: D/2 (1 + cos 2πξ/L); sharp: the chord,
    /// D − ξ²/(2R) to second order in ξ/R; ξ the offset from the flat's centre, |ξ| < L/2.
    pub fn relief_m(&self, x: f64) -> f64 {
        let xi = self.offset_m(x);
        let half = 0.5 * self.length_m;
        if xi.abs() >= half {
            return 0.0;
        }
        match self.shape {
            FlatShape::Rounded => {
                0.5 * self.depth_m() * (1.0 + (std::f64::consts::TAU * xi / self.length_m).cos())
            }
            FlatShape::Sharp => (half * half - xi * xi) / (2.0 * self.radius_m),
        }
    }

    /// The contact points (frame, m) within [lo, hi] at which the flat's centre touches the
    /// rail, ascending.
    pub fn strikes_in(&self, lo: f64, hi: f64) -> Vec<f64> {
        let c = self.circumference_m();
        let k0 = ((lo - self.centre_x_m) / c).ceil() as i64;
        (k0..)
            .map(|k| self.centre_x_m + k as f64 * c)
            .take_while(|&x| x <= hi)
            .collect()
    }
}

/// A flat as a vehicle carries it (docs/interface.md "Wheel flats"): on which axle (and, at a
/// two-rail site, which wheel), how long, its shape, and where it stands on the wheel when the
/// simulation starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct FlatInput {
    /// The axle, by index within its vehicle (0: the vehicle's leading axle).
    pub axle: usize,
    /// The wheel at a two-rail site: the one on the site's `left` or `right` rail. Absent: the
    /// flat is on both wheels of the wheelset at the same angle, what a wheelset sliding under
    /// braking makes (at a lumped, one-beam site always so: a `wheel` is refused there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel: Option<Rail>,
    /// The flat's length along the tread (m), above 0 and at most 0.2.
    #[cfg_attr(
        feature = "schema",
        schema(example = 0.06, maximum = 0.2, exclusive_minimum = 0.0)
    )]
    pub length_m: f64,
    /// The flat centre's angle ahead of the contact point, in the direction of rolling, when the
    /// record's first sample is taken (rad) [default 0: the flat is under the contact point then].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 0.0, nullable))]
    pub angle_rad: Option<f64>,
    /// `rounded` (worn, the default) or `sharp` (new).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<FlatShape>,
}

impl FlatInput {
    /// The flat placed for a wheel of `radius_m` whose contact point is at `contact_x_m` (a run's
    /// frame, running up) when the record starts: its centre meets the rail R·angle further on.
    /// Errors name `flats` (the caller nests them).
    pub fn placed(&self, radius_m: f64, contact_x_m: f64) -> Result<Flat, InvalidInput> {
        let angle = self.angle_rad.unwrap_or(0.0);
        if !angle.is_finite() {
            return Err(InvalidInput::new(
                "flats",
                "a flat's angle_rad must be finite",
            ));
        }
        // The angle modulo a turn: the flat is where it is, whatever number of turns is given.
        let ahead = radius_m * angle.rem_euclid(std::f64::consts::TAU);
        Flat::new(
            self.length_m,
            radius_m,
            self.shape.unwrap_or_default(),
            contact_x_m + ahead,
        )
    }

    /// A vehicle's flats checked against its `axles` (errors name `flats[i].…`).
    pub fn check_all(flats: &[FlatInput], axles: usize, radius_m: f64) -> Result<(), InvalidInput> {
        for (i, f) in flats.iter().enumerate() {
            let at = format!("flats[{i}]");
            if f.axle >= axles {
                return Err(InvalidInput::new(
                    format!("{at}.axle"),
                    format!(
                        "is {} but the vehicle has {axles} axles (0 to {})",
                        f.axle,
                        axles.saturating_sub(1)
                    ),
                ));
            }
            f.placed(radius_m, 0.0).map_err(|e| InvalidInput {
                field: at.clone(),
                message: e.message,
            })?;
        }
        Ok(())
    }
}

/// One strike of a flat as a passage echoes it: where the contact point was at the force's peak
/// (site coordinates, m), the peak (N), and at a two-rail site the wheel that struck (the site's
/// rail it runs on): a flat given without a wheel is on both, and strikes on each.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct Impact {
    pub x_m: f64,
    pub peak_n: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel: Option<Rail>,
}

/// A flat as a passage echoes it: the input and its true impacts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
pub struct FlatEcho {
    pub axle: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel: Option<Rail>,
    pub length_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_rad: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<FlatShape>,
    /// Every strike after the engine's run-in, in time order.
    pub impacts: Vec<Impact>,
}

impl FlatEcho {
    pub fn new(input: &FlatInput, impacts: Vec<Impact>) -> Self {
        Self {
            axle: input.axle,
            wheel: input.wheel,
            length_m: input.length_m,
            angle_rad: input.angle_rad,
            shape: input.shape,
            impacts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depths_are_those_of_the_geometry() {
        // 60 mm on a 0.92 m wheel: 0.49 mm rounded, twice that sharp.
        let r = Flat::new(0.06, 0.46, FlatShape::Rounded, 0.0).unwrap();
        assert!((r.depth_m() - 0.489e-3).abs() < 1e-6, "{}", r.depth_m());
        assert!((r.relief_m(0.0) - r.depth_m()).abs() < 1e-15);
        let s = Flat::new(0.06, 0.46, FlatShape::Sharp, 0.0).unwrap();
        // The chord's sagitta, exactly R − √(R² − L²/4), to its next term, L²/(16R²) of itself.
        let exact = 0.46 - (0.46f64.powi(2) - 0.03f64.powi(2)).sqrt();
        assert!((s.relief_m(0.0) - exact).abs() < 2e-3 * exact);
        assert!((s.relief_m(0.0) - s.depth_m()).abs() < 1e-15);
        // Zero at the edges and beyond, again one circumference on.
        for f in [r, s] {
            assert!(f.relief_m(0.0301).abs() < 1e-18);
            assert!(f.relief_m(-0.0301).abs() < 1e-18);
            assert!((f.relief_m(f.circumference_m()) - f.depth_m()).abs() < 1e-12);
        }
    }

    #[test]
    fn strikes_fall_once_a_revolution() {
        let f = Flat::new(0.05, 0.46, FlatShape::Rounded, 1.0).unwrap();
        let c = f.circumference_m();
        let xs = f.strikes_in(-5.0, 5.0);
        assert_eq!(xs.len(), 4, "{xs:?}");
        assert!(xs.windows(2).all(|w| (w[1] - w[0] - c).abs() < 1e-12));
        assert!(xs.iter().any(|&x| (x - 1.0).abs() < 1e-12));
        assert!(Flat::new(0.5, 0.46, FlatShape::Rounded, 0.0).is_err());
        assert!(Flat::new(0.05, 2.0, FlatShape::Rounded, 0.0).is_err());
    }
}
