//! The track as a user describes it (docs/interface.md "Track"), with the paper's defaults
//! (docs/model.md §1 table), and its validation into the distributed [`Track`].

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use super::{Ballast, Track};
use crate::{InvalidInput, require_non_negative, require_positive};

/// Rail properties, **per rail** (docs/model.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct RailInput {
    /// Young's modulus of the rail steel (Pa).
    #[cfg_attr(feature = "schema", schema(example = 2.0e11))]
    pub youngs_modulus_pa: f64,
    /// Second moment of area of one rail (m⁴); UIC60 is 3.055e-5.
    #[cfg_attr(feature = "schema", schema(example = 3.055e-5))]
    pub inertia_m4: f64,
    /// Cross-section of one rail (m²).
    #[cfg_attr(feature = "schema", schema(example = 7.67e-3))]
    pub area_m2: f64,
    /// Density of the rail steel (kg/m³).
    #[cfg_attr(feature = "schema", schema(example = 7850.0))]
    pub density_kg_m3: f64,
}

impl Default for RailInput {
    fn default() -> Self {
        Self {
            youngs_modulus_pa: 2.0e11,
            inertia_m4: 3.055e-5,
            area_m2: 7.67e-3,
            density_kg_m3: 7850.0,
        }
    }
}

/// Railpad, **per rail seat** (docs/model.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct RailpadInput {
    #[cfg_attr(feature = "schema", schema(example = 2.0e8))]
    pub stiffness_n_per_m: f64,
    #[cfg_attr(feature = "schema", schema(example = 3.0e4))]
    pub damping_ns_per_m: f64,
}

impl Default for RailpadInput {
    fn default() -> Self {
        Self {
            stiffness_n_per_m: 2.0e8,
            damping_ns_per_m: 3.0e4,
        }
    }
}

/// Sleeper, per sleeper (docs/model.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct SleeperInput {
    #[cfg_attr(feature = "schema", schema(example = 315.0))]
    pub mass_kg: f64,
}

impl Default for SleeperInput {
    fn default() -> Self {
        Self { mass_kg: 315.0 }
    }
}

/// Ballast: a one-dimensional vertical rod with complex modulus E_b(1 + iη sgn ω) (docs/model.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct BallastInput {
    #[cfg_attr(feature = "schema", schema(example = 1.3e8))]
    pub youngs_modulus_pa: f64,
    #[cfg_attr(feature = "schema", schema(example = 1550.0))]
    pub density_kg_m3: f64,
    #[cfg_attr(feature = "schema", schema(example = 0.35))]
    pub height_m: f64,
    #[cfg_attr(feature = "schema", schema(example = 2.5))]
    pub width_m: f64,
    /// Hysteretic loss factor η_b (dimensionless).
    #[cfg_attr(feature = "schema", schema(example = 0.06))]
    pub loss_factor: f64,
}

impl Default for BallastInput {
    fn default() -> Self {
        Self {
            youngs_modulus_pa: 1.3e8,
            density_kg_m3: 1550.0,
            height_m: 0.35,
            width_m: 2.5,
            loss_factor: 0.06,
        }
    }
}

/// Winkler foundation, distributed per metre of track (docs/model.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct FoundationInput {
    /// k_f (N/m²); the default is Vesić's value for the paper's ground, see [`vesic_foundation`].
    #[cfg_attr(feature = "schema", schema(example = 6.1445e7))]
    pub stiffness_n_per_m2: f64,
    /// c_f (N s/m²); the default is ρ c_s B for the paper's ground.
    #[cfg_attr(feature = "schema", schema(example = 4.873e5))]
    pub damping_ns_per_m2: f64,
}

impl Default for FoundationInput {
    fn default() -> Self {
        // docs/model.md §1: G = 20 MPa, ρ = 1900 (paper), ν = 0.35 and B = w_b = 2.5 m (assumed), with
        // the two-rail EI of the default rail.
        let rail = RailInput::default();
        let ei = 2.0 * rail.youngs_modulus_pa * rail.inertia_m4;
        let (stiffness_n_per_m2, damping_ns_per_m2) =
            vesic_foundation(20.0e6, 1900.0, 0.35, 2.5, ei);
        Self {
            stiffness_n_per_m2,
            damping_ns_per_m2,
        }
    }
}

/// Vesić's subgrade modulus and a plane-wave dashpot for a ground of shear modulus `g_pa`,
/// density `rho`, Poisson ratio `nu` under a base of width `b_m`, for a beam of bending stiffness
/// `ei` (docs/model.md §1): k_f = 0.65 E_s/(1−ν²) (E_s B⁴/EI)^(1/12), E_s = 2G(1+ν); c_f = ρ c_s B.
pub fn vesic_foundation(g_pa: f64, rho: f64, nu: f64, b_m: f64, ei: f64) -> (f64, f64) {
    let e_s = 2.0 * g_pa * (1.0 + nu);
    let k_f = 0.65 * e_s / (1.0 - nu * nu) * (e_s * b_m.powi(4) / ei).powf(1.0 / 12.0);
    let c_s = (g_pa / rho).sqrt();
    (k_f, rho * c_s * b_m)
}

/// The track as a user describes it (docs/interface.md "Track"). Any field left out takes the paper's
/// value; a layer given as `null` is absent and the rail rests on the next layer present.
// Field-level serde defaults (not a container default): utoipa would otherwise print each
// layer's default object into the `oneOf [layer, null]` of its property, which generated clients
// (openapi-python-client) refuse; the defaults are stated in the descriptions instead.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct TrackInput {
    /// Number of rails the one beam stands for, 1 to 4 (default 2).
    #[serde(default = "default_rails")]
    #[cfg_attr(
        feature = "schema",
        schema(example = 2, minimum = 1, maximum = 4, default = 2)
    )]
    pub rails: u32,
    /// Per rail; default UIC60 (docs/model.md §1).
    #[serde(default)]
    pub rail: RailInput,
    /// Sleeper spacing d (m), default 0.6.
    #[serde(default = "default_sleeper_spacing")]
    #[cfg_attr(feature = "schema", schema(example = 0.6, default = 0.6))]
    pub sleeper_spacing_m: f64,
    /// Railpads; omitted: the paper's (2.0e8 N/m, 3.0e4 N s/m per rail seat); null: none.
    #[serde(default = "default_railpad")]
    #[cfg_attr(feature = "schema", schema(nullable))]
    pub railpad: Option<RailpadInput>,
    /// Sleepers; omitted: 315 kg each; null: none.
    #[serde(default = "default_sleeper")]
    #[cfg_attr(feature = "schema", schema(nullable))]
    pub sleeper: Option<SleeperInput>,
    /// Ballast; omitted: docs/model.md §1's (E 1.3e8 Pa, ρ 1550, h 0.35 m, w 2.5 m, η 0.06); null: none.
    #[serde(default = "default_ballast")]
    #[cfg_attr(feature = "schema", schema(nullable))]
    pub ballast: Option<BallastInput>,
    /// Foundation; omitted: Vesić's k_f and ρ c_s B for the paper's ground; null: rigid ground under
    /// the lowest layer present (with `sleeper` and `ballast` null too: pads on fixed sleepers).
    #[serde(default = "default_foundation")]
    #[cfg_attr(feature = "schema", schema(nullable))]
    pub foundation: Option<FoundationInput>,
}

fn default_rails() -> u32 {
    2
}

fn default_sleeper_spacing() -> f64 {
    0.6
}

fn default_railpad() -> Option<RailpadInput> {
    Some(RailpadInput::default())
}

fn default_sleeper() -> Option<SleeperInput> {
    Some(SleeperInput::default())
}

fn default_ballast() -> Option<BallastInput> {
    Some(BallastInput::default())
}

fn default_foundation() -> Option<FoundationInput> {
    Some(FoundationInput::default())
}

impl Default for TrackInput {
    fn default() -> Self {
        Self {
            rails: default_rails(),
            rail: RailInput::default(),
            sleeper_spacing_m: default_sleeper_spacing(),
            railpad: default_railpad(),
            sleeper: default_sleeper(),
            ballast: default_ballast(),
            foundation: default_foundation(),
        }
    }
}

impl TrackInput {
    /// A "Winkler beam": rails on the foundation only (docs/model.md §1).
    pub fn winkler(foundation: FoundationInput) -> Self {
        Self {
            railpad: None,
            sleeper: None,
            ballast: None,
            foundation: Some(foundation),
            ..Self::default()
        }
    }
}

impl Track {
    /// Validates a user's track and turns it into the distributed model (docs/model.md §1 table).
    pub fn from_input(input: &TrackInput) -> Result<Self, InvalidInput> {
        if input.rails == 0 || input.rails > 4 {
            return Err(InvalidInput::new("rails", "must be 1 to 4"));
        }
        let rails = f64::from(input.rails);
        let r = &input.rail;
        let e = require_positive("rail.youngs_modulus_pa", r.youngs_modulus_pa)?;
        let i = require_positive("rail.inertia_m4", r.inertia_m4)?;
        let a = require_positive("rail.area_m2", r.area_m2)?;
        let rho = require_positive("rail.density_kg_m3", r.density_kg_m3)?;
        let d = require_positive("sleeper_spacing_m", input.sleeper_spacing_m)?;
        if d > 5.0 {
            return Err(InvalidInput::new(
                "sleeper_spacing_m",
                "must be at most 5 m",
            ));
        }
        let railpad = match &input.railpad {
            None => None,
            Some(p) => {
                let k = require_positive("railpad.stiffness_n_per_m", p.stiffness_n_per_m)?;
                let c = require_non_negative("railpad.damping_ns_per_m", p.damping_ns_per_m)?;
                Some((rails * k / d, rails * c / d))
            }
        };
        let sleeper_mass = match &input.sleeper {
            None => None,
            Some(s) => Some(require_positive("sleeper.mass_kg", s.mass_kg)? / d),
        };
        let ballast = match &input.ballast {
            None => None,
            Some(b) => {
                let loss = require_non_negative("ballast.loss_factor", b.loss_factor)?;
                if loss >= 1.0 {
                    return Err(InvalidInput::new("ballast.loss_factor", "must be below 1"));
                }
                Some(Ballast {
                    modulus_pa: require_positive("ballast.youngs_modulus_pa", b.youngs_modulus_pa)?,
                    density_kg_m3: require_positive("ballast.density_kg_m3", b.density_kg_m3)?,
                    height_m: require_positive("ballast.height_m", b.height_m)?,
                    width_m: require_positive("ballast.width_m", b.width_m)?,
                    loss_factor: loss,
                })
            }
        };
        let foundation = match &input.foundation {
            None => None,
            Some(f) => Some((
                require_positive("foundation.stiffness_n_per_m2", f.stiffness_n_per_m2)?,
                require_non_negative("foundation.damping_ns_per_m2", f.damping_ns_per_m2)?,
            )),
        };
        if railpad.is_none() && ballast.is_none() && foundation.is_none() {
            return Err(InvalidInput::new(
                "foundation",
                "the rail needs something to stand on: give a railpad, a ballast or a foundation",
            ));
        }
        let track = Self {
            bending_stiffness: rails * e * i,
            rail_mass: rails * rho * a,
            railpad,
            sleeper_mass,
            ballast,
            foundation,
            critical_speed: OnceLock::new(),
        };
        if !track.is_damped() {
            return Err(InvalidInput::new(
                "track",
                "needs some damping (railpad damping, ballast loss factor or foundation damping): \
                 an undamped infinite track has no steady-state response to a harmonic moving load",
            ));
        }
        Ok(track)
    }

    fn is_damped(&self) -> bool {
        self.railpad.is_some_and(|(_, c)| c > 0.0)
            || self.ballast.is_some_and(|b| b.loss_factor > 0.0)
            || self.foundation.is_some_and(|(_, c)| c > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_the_model_table() {
        let t = Track::paper();
        // docs/model.md §1: EI = 1.222e7 N m², m_r = 120.4 kg/m, k = 6.67e8, c = 1.0e5, m_s = 525,
        // k_f = 6.1445e7 (Vesić), c_f = 4.873e5.
        assert!((t.bending_stiffness - 1.222e7).abs() < 1e3);
        assert!((t.rail_mass - 120.4).abs() < 0.05);
        let (k, c) = t.railpad.unwrap();
        assert!((k - 6.667e8).abs() / 6.667e8 < 1e-3);
        assert!((c - 1.0e5).abs() < 1.0);
        assert!((t.sleeper_mass.unwrap() - 525.0).abs() < 1e-9);
        let (kf, cf) = t.foundation.unwrap();
        assert!((kf - 6.1445e7).abs() / 6.1445e7 < 2e-4, "{kf}");
        assert!((cf - 4.873e5).abs() / 4.873e5 < 2e-4, "{cf}");
    }
}
