//! The infinite, invariant, layered ballasted track (MODEL.md §1, paper §3.1 and Table 1).
//!
//! One Euler–Bernoulli beam stands for both rails. Below it, per metre of track: railpads
//! (spring–dashpot), a sleeper mass layer, a ballast layer carrying one-dimensional vertical waves,
//! and a Winkler foundation. Fields vary as exp(i(ωt − kx)).
//!
//! The layers below the rail carry no wavenumber dependence, so the 3×3 dynamic stiffness of
//! MODEL.md §1 condenses exactly onto the rail degree of freedom:
//!
//! ```text
//! H(k, ω) = 1 / (EI k⁴ − m_r ω² + Z(ω)),   Z = k_p* Z_s / (k_p* + Z_s),
//! Z_s = −m_s ω² + K11 − K12² / (K11 + k_f*)
//! ```
//!
//! (rail displacement per unit point load, the (1,1) entry of the inverse). The moving-frame
//! receptances U(ξ; Ω, v) and V(ξ; Ω, v) are wavenumber integrals of H(k, Ω + kv), evaluated with
//! the trapezoidal rule on a grid anchored at the wavenumber k* = −Ω/v where the frequency seen at
//! a fixed point of the track changes sign (the ballast's hysteresis jumps there; the node takes
//! the mean of both sides). On that grid the fixed-point frequency is ω_m = m v Δk for every Ω, so
//! the substructure stiffness Z(ω) is tabulated once per (track, speed) and shared by all the
//! harmonics of a passage and all the profiles of a calibration.

use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, OnceLock};

use num_complex::Complex64 as C;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::{InvalidInput, require_non_negative, require_positive};

// ---------------------------------------------------------------------------------------------
// User-facing input (INTERFACE.md "Track"); defaults exactly as MODEL.md §1's table.
// ---------------------------------------------------------------------------------------------

/// Rail properties, **per rail** (MODEL.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RailInput {
    /// Young's modulus of the rail steel (Pa).
    #[schema(example = 2.0e11)]
    pub youngs_modulus_pa: f64,
    /// Second moment of area of one rail (m⁴); UIC60 is 3.055e-5.
    #[schema(example = 3.055e-5)]
    pub inertia_m4: f64,
    /// Cross-section of one rail (m²).
    #[schema(example = 7.67e-3)]
    pub area_m2: f64,
    /// Density of the rail steel (kg/m³).
    #[schema(example = 7850.0)]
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

/// Railpad, **per rail seat** (MODEL.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RailpadInput {
    #[schema(example = 2.0e8)]
    pub stiffness_n_per_m: f64,
    #[schema(example = 3.0e4)]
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

/// Sleeper, per sleeper (MODEL.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SleeperInput {
    #[schema(example = 315.0)]
    pub mass_kg: f64,
}

impl Default for SleeperInput {
    fn default() -> Self {
        Self { mass_kg: 315.0 }
    }
}

/// Ballast: a one-dimensional vertical rod with complex modulus E_b(1 + iη sgn ω) (MODEL.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BallastInput {
    #[schema(example = 1.3e8)]
    pub youngs_modulus_pa: f64,
    #[schema(example = 1550.0)]
    pub density_kg_m3: f64,
    #[schema(example = 0.35)]
    pub height_m: f64,
    #[schema(example = 2.5)]
    pub width_m: f64,
    /// Hysteretic loss factor η_b (dimensionless).
    #[schema(example = 0.06)]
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

/// Winkler foundation, distributed per metre of track (MODEL.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FoundationInput {
    /// k_f (N/m²); the default is Vesić's value for the paper's ground, see [`vesic_foundation`].
    #[schema(example = 6.1445e7)]
    pub stiffness_n_per_m2: f64,
    /// c_f (N s/m²); the default is ρ c_s B for the paper's ground.
    #[schema(example = 4.873e5)]
    pub damping_ns_per_m2: f64,
}

impl Default for FoundationInput {
    fn default() -> Self {
        // MODEL.md §1: G = 20 MPa, ρ = 1900 (paper), ν = 0.35 and B = w_b = 2.5 m (assumed), with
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
/// `ei` (MODEL.md §1): k_f = 0.65 E_s/(1−ν²) (E_s B⁴/EI)^(1/12), E_s = 2G(1+ν); c_f = ρ c_s B.
pub fn vesic_foundation(g_pa: f64, rho: f64, nu: f64, b_m: f64, ei: f64) -> (f64, f64) {
    let e_s = 2.0 * g_pa * (1.0 + nu);
    let k_f = 0.65 * e_s / (1.0 - nu * nu) * (e_s * b_m.powi(4) / ei).powf(1.0 / 12.0);
    let c_s = (g_pa / rho).sqrt();
    (k_f, rho * c_s * b_m)
}

/// The track as a user describes it (INTERFACE.md "Track"). Any field left out takes the paper's
/// value; a layer given as `null` is absent and the rail rests on the next layer present.
// Field-level serde defaults (not a container default): utoipa would otherwise print each
// layer's default object into the `oneOf [layer, null]` of its property, which generated clients
// (openapi-python-client) refuse; the defaults are stated in the descriptions instead.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TrackInput {
    /// Number of rails the one beam stands for, 1 to 4 (default 2).
    #[serde(default = "default_rails")]
    #[schema(example = 2, minimum = 1, maximum = 4, default = 2)]
    pub rails: u32,
    /// Per rail; default UIC60 (MODEL.md §1).
    #[serde(default)]
    pub rail: RailInput,
    /// Sleeper spacing d (m), default 0.6.
    #[serde(default = "default_sleeper_spacing")]
    #[schema(example = 0.6, default = 0.6)]
    pub sleeper_spacing_m: f64,
    /// Railpads; omitted: the paper's (2.0e8 N/m, 3.0e4 N s/m per rail seat); null: none.
    #[serde(default = "default_railpad")]
    #[schema(nullable)]
    pub railpad: Option<RailpadInput>,
    /// Sleepers; omitted: 315 kg each; null: none.
    #[serde(default = "default_sleeper")]
    #[schema(nullable)]
    pub sleeper: Option<SleeperInput>,
    /// Ballast; omitted: MODEL.md §1's (E 1.3e8 Pa, ρ 1550, h 0.35 m, w 2.5 m, η 0.06); null: none.
    #[serde(default = "default_ballast")]
    #[schema(nullable)]
    pub ballast: Option<BallastInput>,
    /// Foundation; default Vesić's k_f and ρ c_s B for the paper's ground.
    #[serde(default)]
    pub foundation: FoundationInput,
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

impl Default for TrackInput {
    fn default() -> Self {
        Self {
            rails: default_rails(),
            rail: RailInput::default(),
            sleeper_spacing_m: default_sleeper_spacing(),
            railpad: default_railpad(),
            sleeper: default_sleeper(),
            ballast: default_ballast(),
            foundation: FoundationInput::default(),
        }
    }
}

impl TrackInput {
    /// A "Winkler beam": rails on the foundation only (MODEL.md §1).
    pub fn winkler(foundation: FoundationInput) -> Self {
        Self {
            railpad: None,
            sleeper: None,
            ballast: None,
            foundation,
            ..Self::default()
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The distributed model.
// ---------------------------------------------------------------------------------------------

/// The ballast rod in distributed form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ballast {
    pub modulus_pa: f64,
    pub density_kg_m3: f64,
    pub height_m: f64,
    pub width_m: f64,
    pub loss_factor: f64,
}

impl Ballast {
    /// Static stiffness per metre of track, E_b w_b / h_b (N/m²).
    pub fn static_stiffness(&self) -> f64 {
        self.modulus_pa * self.width_m / self.height_m
    }

    /// K11 and K12 of the rod at frequency ω with hysteresis sign `sign` ∈ {−1, 0, 1}:
    /// K11 = E* w κ cot(κh), K12 = −E* w κ / sin(κh), κ = ω √(ρ/E*) (MODEL.md §1).
    pub fn end_stiffness(&self, omega: f64, sign: f64) -> (C, C) {
        let e = C::new(self.modulus_pa, self.modulus_pa * self.loss_factor * sign);
        let s0 = e * (self.width_m / self.height_m);
        let x = omega * (self.density_kg_m3 / e).sqrt() * self.height_m;
        if x.norm() < 1e-4 {
            // Series of x cot x and x / sin x: both → 1 as ω → 0, so K11 → −K12 → E_b w_b/h_b.
            let x2 = x * x;
            (s0 * (1.0 - x2 / 3.0), -s0 * (1.0 + x2 / 6.0))
        } else {
            let (s, c) = (x.sin(), x.cos());
            (s0 * x * c / s, -s0 * x / s)
        }
    }
}

/// The track in distributed form (values per metre of track, both rails in one beam).
#[derive(Debug, Clone)]
pub struct Track {
    /// EI of the beam (N m²).
    pub bending_stiffness: f64,
    /// m_r (kg/m).
    pub rail_mass: f64,
    /// Railpad k (N/m²) and c (N s/m²), if present.
    pub railpad: Option<(f64, f64)>,
    /// Sleeper mass m_s (kg/m), if present.
    pub sleeper_mass: Option<f64>,
    pub ballast: Option<Ballast>,
    /// Foundation k_f (N/m²) and c_f (N s/m²).
    pub foundation: (f64, f64),
    critical_speed: OnceLock<f64>,
}

impl Track {
    /// Validates a user's track and turns it into the distributed model (MODEL.md §1 table).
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
        let kf = require_positive(
            "foundation.stiffness_n_per_m2",
            input.foundation.stiffness_n_per_m2,
        )?;
        let cf = require_non_negative(
            "foundation.damping_ns_per_m2",
            input.foundation.damping_ns_per_m2,
        )?;
        let track = Self {
            bending_stiffness: rails * e * i,
            rail_mass: rails * rho * a,
            railpad,
            sleeper_mass,
            ballast,
            foundation: (kf, cf),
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

    /// The paper's track with MODEL.md's defaults.
    pub fn paper() -> Self {
        // The defaults are valid by construction.
        match Self::from_input(&TrackInput::default()) {
            Ok(t) => t,
            Err(e) => unreachable!("default track is invalid: {e}"),
        }
    }

    fn is_damped(&self) -> bool {
        self.railpad.is_some_and(|(_, c)| c > 0.0)
            || self.ballast.is_some_and(|b| b.loss_factor > 0.0)
            || self.foundation.1 > 0.0
    }

    /// The same track with every damping term removed (for the free-wave dispersion).
    pub fn undamped(&self) -> Self {
        Self {
            railpad: self.railpad.map(|(k, _)| (k, 0.0)),
            ballast: self.ballast.map(|b| Ballast {
                loss_factor: 0.0,
                ..b
            }),
            foundation: (self.foundation.0, 0.0),
            critical_speed: OnceLock::new(),
            ..self.clone()
        }
    }

    /// Z(ω): the dynamic stiffness per metre of everything below the rail, seen from the rail, with
    /// the ballast's hysteresis taken with sign `sign` ∈ {−1, 0, 1} (MODEL.md §1, the 3×3 system
    /// condensed onto the rail). Absent layers are skipped.
    pub fn support_stiffness_signed(&self, omega: f64, sign: f64) -> C {
        let (kf, cf) = self.foundation;
        let kf_star = C::new(kf, omega * cf);
        let below_sleeper = match &self.ballast {
            Some(b) => {
                let (k11, k12) = b.end_stiffness(omega, sign);
                k11 - k12 * k12 / (k11 + kf_star)
            }
            None => kf_star,
        };
        let zs = below_sleeper - self.sleeper_mass.unwrap_or(0.0) * omega * omega;
        match self.railpad {
            Some((k, c)) => {
                let kp = C::new(k, omega * c);
                kp * zs / (kp + zs)
            }
            None => zs,
        }
    }

    /// Z(ω) with the hysteresis sign of ω itself (sgn 0 = 0: the static case is real).
    pub fn support_stiffness(&self, omega: f64) -> C {
        self.support_stiffness_signed(omega, sign(omega))
    }

    /// 1/H(k, ω) = EI k⁴ − m_r ω² + Z(ω).
    pub fn dynamic_stiffness(&self, k: f64, omega: f64) -> C {
        self.bending_stiffness * k.powi(4) - self.rail_mass * omega * omega
            + self.support_stiffness(omega)
    }

    /// H(k, ω): rail displacement per unit point load in the wavenumber–frequency domain.
    pub fn receptance(&self, k: f64, omega: f64) -> C {
        1.0 / self.dynamic_stiffness(k, omega)
    }

    /// The full 3×3 dynamic stiffness of MODEL.md §1 (rail, sleeper, ballast base), for a track
    /// with all layers present; `None` otherwise.
    pub fn layer_matrix(&self, k: f64, omega: f64) -> Option<super::linalg::CMatrix> {
        let (kp, cp) = self.railpad?;
        let ms = self.sleeper_mass?;
        let b = self.ballast?;
        let (kf, cf) = self.foundation;
        let kp = C::new(kp, omega * cp);
        let (k11, k12) = b.end_stiffness(omega, sign(omega));
        let mut m = super::linalg::CMatrix::zeros(3);
        m.set(
            0,
            0,
            self.bending_stiffness * k.powi(4) - self.rail_mass * omega * omega + kp,
        );
        m.set(0, 1, -kp);
        m.set(1, 0, -kp);
        m.set(1, 1, kp - ms * omega * omega + k11);
        m.set(1, 2, k12);
        m.set(2, 1, k12);
        m.set(2, 2, k11 + C::new(kf, omega * cf));
        Some(m)
    }

    /// The static support stiffness: the layers as springs in series,
    /// k_eq = (1/k + h_b/(E_b w_b) + 1/k_f)⁻¹ (MODEL.md §1, quasi-static limit).
    pub fn quasi_static_stiffness(&self) -> f64 {
        let mut flexibility = 1.0 / self.foundation.0;
        if let Some((k, _)) = self.railpad {
            flexibility += 1.0 / k;
        }
        if let Some(b) = &self.ballast {
            flexibility += 1.0 / b.static_stiffness();
        }
        1.0 / flexibility
    }

    /// β = (k_eq / 4EI)^¼ of the quasi-static beam on springs (1/m).
    pub fn quasi_static_beta(&self) -> f64 {
        (self.quasi_static_stiffness() / (4.0 * self.bending_stiffness)).powf(0.25)
    }

    /// The critical speed: the minimum phase velocity of the undamped track's free waves, i.e. the
    /// lowest v at which D(k, kv) = 0 has a real root k (MODEL.md §1). Computed once per track.
    pub fn critical_speed(&self) -> f64 {
        *self.critical_speed.get_or_init(|| {
            // Shared across Track values with the same undamped properties: the service builds a
            // Track per request, and the scan costs a few milliseconds.
            static CACHE: OnceLock<Mutex<HashMap<Vec<u64>, f64>>> = OnceLock::new();
            let key = self.undamped_key();
            let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
            if let Some(v) = cache.lock().ok().and_then(|c| c.get(&key).copied()) {
                return v;
            }
            let v = self.undamped().minimum_phase_velocity();
            if let Ok(mut c) = cache.lock() {
                if c.len() > 10_000 {
                    c.clear();
                }
                c.insert(key, v);
            }
            v
        })
    }

    /// The properties the free waves of the undamped track depend on, bit for bit.
    fn undamped_key(&self) -> Vec<u64> {
        let mut k = vec![
            self.bending_stiffness.to_bits(),
            self.rail_mass.to_bits(),
            self.foundation.0.to_bits(),
        ];
        k.push(self.railpad.map_or(u64::MAX, |(s, _)| s.to_bits()));
        k.push(self.sleeper_mass.map_or(u64::MAX, f64::to_bits));
        match &self.ballast {
            Some(b) => {
                k.extend([b.modulus_pa, b.density_kg_m3, b.height_m, b.width_m].map(f64::to_bits))
            }
            None => k.push(u64::MAX),
        }
        k
    }

    /// Lowest free-wave frequency at wavenumber k of this (undamped) track, by scanning ω upward
    /// for the first zero of the real function EI k⁴ − m_r ω² + Z(ω) (sign changes through a pole
    /// of Z are told apart from zeros by the size of the function after bisection).
    fn lowest_free_wave_frequency(&self, k: f64, omega_max: f64) -> Option<f64> {
        let f = |w: f64| self.dynamic_stiffness(k, w).re;
        let steps = 600;
        let dw = omega_max / steps as f64;
        let mut w0 = 0.0;
        let mut f0 = f(w0);
        for i in 1..=steps {
            let w1 = dw * i as f64;
            let f1 = f(w1);
            if f0.is_finite() && f1.is_finite() && f0.signum() != f1.signum() {
                let (mut a, mut b, mut fa) = (w0, w1, f0);
                for _ in 0..80 {
                    let m = 0.5 * (a + b);
                    let fm = f(m);
                    if fm.signum() == fa.signum() {
                        a = m;
                        fa = fm;
                    } else {
                        b = m;
                    }
                }
                let root = 0.5 * (a + b);
                let scale = f0
                    .abs()
                    .min(f1.abs())
                    .max(self.bending_stiffness * k.powi(4));
                if f(root).abs() <= scale {
                    return Some(root);
                }
            }
            w0 = w1;
            f0 = f1;
        }
        None
    }

    /// The critical speed as the first local minimum, in increasing wavenumber, of the lowest
    /// free-wave branch's phase velocity ω₁(k)/k. A track with a sleeper layer has, besides, the
    /// flat branch of the sleepers resonating between pad and ballast, whose phase velocity falls
    /// to zero as k → ∞ with the rail nearly at rest; that is not a speed a load can excite
    /// through the rail, and the first minimum is the classical critical speed (docs/numerics.md).
    fn minimum_phase_velocity(&self) -> f64 {
        const V_MAX: f64 = 5000.0;
        let phase_velocity = |k: f64| {
            self.lowest_free_wave_frequency(k, k * V_MAX)
                .map_or(f64::INFINITY, |w| w / k)
        };
        let n = 240;
        let (lo, hi) = (1e-2_f64.ln(), 50.0_f64.ln());
        let ks: Vec<f64> = (0..=n)
            .map(|i| (lo + (hi - lo) * i as f64 / n as f64).exp())
            .collect();
        let cs: Vec<f64> = ks.iter().map(|&k| phase_velocity(k)).collect();
        // First local minimum (or the smallest value when the branch never turns up).
        let first_min =
            (1..n).find(|&i| cs[i].is_finite() && cs[i] <= cs[i - 1] && cs[i] <= cs[i + 1]);
        let best = match first_min {
            Some(i) => i,
            None => (0..=n).fold(0, |b, i| if cs[i] < cs[b] { i } else { b }),
        };
        if !cs[best].is_finite() {
            return V_MAX;
        }
        if first_min.is_none() {
            return cs[best];
        }
        let (mut a, mut b) = (ks[best - 1], ks[best + 1]);
        let g = (5.0_f64.sqrt() - 1.0) / 2.0;
        for _ in 0..60 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if phase_velocity(c) < phase_velocity(d) {
                b = d;
            } else {
                a = c;
            }
        }
        phase_velocity(0.5 * (a + b)).min(cs[best])
    }
}

#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

// ---------------------------------------------------------------------------------------------
// Moving-frame receptances.
// ---------------------------------------------------------------------------------------------

/// The wavenumber grid of the trapezoidal rule: `points` nodes Δk = 2π/`length_m` apart. The
/// result is periodic in ξ with period `length_m` (aliasing from ξ ± L) and resolves ξ on a grid
/// of `length_m / points`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralGrid {
    pub length_m: f64,
    pub points: usize,
}

impl SpectralGrid {
    /// The grid used for passages and calibrations: L = 128 m, 2048 points (|k| ≤ 50 rad/m,
    /// ξ every 62.5 mm). The fields that matter (axle offsets ≤ 22 m, rail inertia within 15 m)
    /// are ≥ 40 m from their aliases at ξ ± 128 m, where they have decayed by over seven orders
    /// of magnitude on the default track. See docs/numerics.md for the measurements.
    pub const PASSAGE: SpectralGrid = SpectralGrid {
        length_m: 128.0,
        points: 2048,
    };
    /// The grid used for `track-response` (a few points, accuracy first): L = 1024 m,
    /// 2¹⁶ points (|k| ≤ 201 rad/m).
    pub const FINE: SpectralGrid = SpectralGrid {
        length_m: 1024.0,
        points: 65536,
    };

    pub fn dk(&self) -> f64 {
        2.0 * PI / self.length_m
    }

    pub fn dxi(&self) -> f64 {
        self.length_m / self.points as f64
    }
}

/// What a wavenumber integral computes, per unit moving load exp(iΩt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quantity {
    /// Rail displacement U(ξ) (m/N).
    Displacement,
    /// Rail shear V(ξ) = −EI ∂³w/∂x³ (N/N); the step at ξ = 0 is split off analytically.
    Shear,
    /// m_r ∫ ẅ dx over a gap of this width centred at ξ (N/N): the rail inertia term of Eq. 6.
    GapInertia(f64),
    /// ∫ q dx over a gap of this width centred at ξ (N/N): the support force under the gap.
    GapSupport(f64),
    /// The support force density q(ξ) (N/m per N).
    SupportDensity,
}

/// One quantity for one load frequency, sampled on the ξ grid of a [`SpectralGrid`]; values
/// between nodes are interpolated (4-point Lagrange).
#[derive(Debug, Clone)]
pub struct XiField {
    /// Values at ξ_j = j·dξ for j = 0..n/2 and at ξ = (j − n)·dξ for j ≥ n/2.
    pub values: Vec<C>,
    pub dxi: f64,
    /// For [`Quantity::Shear`]: the exponent `a` of the split-off step −½ sgn(ξ) e^{−a|ξ|}.
    step_decay: Option<f64>,
}

impl XiField {
    fn node(&self, j: i64) -> C {
        let n = self.values.len() as i64;
        self.values[j.rem_euclid(n) as usize]
    }

    /// The field at ξ (within half a grid period of 0).
    pub fn at(&self, xi: f64) -> C {
        let u = xi / self.dxi;
        let i = u.floor();
        let t = u - i;
        let i = i as i64;
        let (p0, p1, p2, p3) = (
            self.node(i - 1),
            self.node(i),
            self.node(i + 1),
            self.node(i + 2),
        );
        // Lagrange weights on nodes −1, 0, 1, 2.
        let w0 = -t * (t - 1.0) * (t - 2.0) / 6.0;
        let w1 = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0;
        let w2 = -(t + 1.0) * t * (t - 2.0) / 2.0;
        let w3 = (t + 1.0) * t * (t - 1.0) / 6.0;
        let smooth = p0 * w0 + p1 * w1 + p2 * w2 + p3 * w3;
        smooth
            + self
                .step_decay
                .map_or(C::new(0.0, 0.0), |a| C::new(shear_step(xi, a), 0.0))
    }

    /// The field at grid node j (ξ = j·dξ, j may be negative).
    pub fn at_node(&self, j: i64) -> C {
        let xi = j as f64 * self.dxi;
        self.node(j)
            + self
                .step_decay
                .map_or(C::new(0.0, 0.0), |a| C::new(shear_step(xi, a), 0.0))
    }
}

/// −½ sgn(ξ) e^{−a|ξ|}: the inverse transform of −i k/(k² + a²); sgn 0 = 0 gives the mean of the
/// two sides at the load (MODEL.md §1).
fn shear_step(xi: f64, a: f64) -> f64 {
    -0.5 * sign(xi) * (-a * xi.abs()).exp()
}

/// The moving-frame receptances of one track at one speed (MODEL.md §1):
/// U(ξ; Ω, v) = 1/(2π) ∫ H(k, Ω + kv) exp(−ikξ) dk and the quantities derived from it.
///
/// Built once per (track, speed, frequency range); every harmonic then costs one pass over the
/// grid and, for a whole ξ grid, one FFT.
pub struct MovingReceptance<'t> {
    track: &'t Track,
    speed: f64,
    grid: SpectralGrid,
    /// Z(ω_m) at ω_m = m v Δk for m = m_lo.. (v > 0, anchored grid); empty when the grid is not
    /// anchored (v = 0, or k* beyond the window).
    z_table: Vec<C>,
    m_lo: i64,
    /// Z(0⁻) and Z(0⁺): the two sides of the hysteresis jump.
    z_zero: [C; 2],
    fft: Arc<dyn Fft<f64>>,
    step_decay: f64,
}

impl<'t> MovingReceptance<'t> {
    /// Prepares the receptances of `track` for loads moving at `speed` (≥ 0) with frequencies in
    /// [`omega_min`, `omega_max`] (rad/s).
    pub fn new(
        track: &'t Track,
        speed: f64,
        grid: SpectralGrid,
        omega_min: f64,
        omega_max: f64,
    ) -> Self {
        let dk = grid.dk();
        let half = (grid.points / 2) as i64;
        // Anchor the grid at k* only while the table of Z(m v Δk) stays small: for a slow load at a
        // high frequency k* = −Ω/v lies far out in the k⁻⁴ tail, the jump is outside the window,
        // and Z(Ω + kv) is evaluated node by node instead (its hysteresis sign is that of Ω there).
        let step = speed * dk;
        let span = if speed > 0.0 {
            (omega_max.max(0.0) - omega_min.min(0.0)) / step
        } else {
            f64::INFINITY
        };
        let (z_table, m_lo) = if span <= (4 * grid.points) as f64 {
            let m_lo = (omega_min.min(0.0) / step).floor() as i64 - half - 1;
            let m_hi = (omega_max.max(0.0) / step).ceil() as i64 + half + 1;
            let table = (m_lo..=m_hi)
                .map(|m| track.support_stiffness(m as f64 * step))
                .collect();
            (table, m_lo)
        } else {
            (Vec::new(), 0)
        };
        let fft = FftPlanner::new().plan_fft_forward(grid.points);
        Self {
            track,
            speed,
            grid,
            z_table,
            m_lo,
            z_zero: [
                track.support_stiffness_signed(0.0, -1.0),
                track.support_stiffness_signed(0.0, 1.0),
            ],
            fft,
            step_decay: track.quasi_static_beta(),
        }
    }

    pub fn grid(&self) -> SpectralGrid {
        self.grid
    }

    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The integrand of `q` at one node, from H and Z there.
    #[inline]
    fn integrand(&self, q: Quantity, k: f64, omega: f64, z: C, gap: f64) -> C {
        let t = self.track;
        let h = 1.0 / (t.bending_stiffness * k.powi(4) - t.rail_mass * omega * omega + z);
        match q {
            Quantity::Displacement => h,
            Quantity::Shear => {
                let a2 = self.step_decay * self.step_decay;
                // −i (EI k³ H − k/(k² + a²)): decays as k⁻³ once the step is split off.
                C::new(0.0, -1.0) * (t.bending_stiffness * k.powi(3) * h - k / (k * k + a2))
            }
            Quantity::GapInertia(_) => -t.rail_mass * omega * omega * h * gap,
            Quantity::GapSupport(_) => z * h * gap,
            Quantity::SupportDensity => z * h,
        }
    }

    /// The integrand on the grid for load frequency Ω, in FFT order (node m at index m mod n),
    /// and the anchor wavenumber k* of node 0 (k_m = k* + m Δk).
    fn spectrum(&self, q: Quantity, omega_load: f64) -> (Vec<C>, f64) {
        let n = self.grid.points;
        let dk = self.grid.dk();
        let half = (n / 2) as i64;
        let mut out = vec![C::new(0.0, 0.0); n];
        let anchored = !self.z_table.is_empty();
        // k* = −Ω/v on the anchored grid (the fixed-point frequency Ω + kv is m v Δk at node m).
        let k_star = if anchored {
            -omega_load / self.speed
        } else {
            0.0
        };
        let m_c = self.anchor(omega_load);
        let m0 = m_c - half;
        let gap = Gap::new(q, k_star + m0 as f64 * dk, dk);
        let z_static = self.track.support_stiffness(omega_load);
        for (i, m) in (m0..m_c + half).enumerate() {
            let k = k_star + m as f64 * dk;
            let g = gap.factor(i, k);
            let v = if !anchored {
                let omega = omega_load + k * self.speed;
                let z = if self.speed > 0.0 {
                    self.track.support_stiffness(omega)
                } else {
                    z_static
                };
                self.integrand(q, k, omega, z, g)
            } else if m == 0 {
                // The hysteresis jumps here: the trapezoidal node takes the mean of both sides.
                0.5 * (self.integrand(q, k, 0.0, self.z_zero[0], g)
                    + self.integrand(q, k, 0.0, self.z_zero[1], g))
            } else {
                let omega = m as f64 * self.speed * dk;
                // Outside the prepared frequency range the table has no entry: compute it.
                let z = usize::try_from(m - self.m_lo)
                    .ok()
                    .and_then(|i| self.z_table.get(i).copied())
                    .unwrap_or_else(|| self.track.support_stiffness(omega));
                self.integrand(q, k, omega, z, g)
            };
            out[m.rem_euclid(n as i64) as usize] = v;
        }
        (out, k_star)
    }

    /// Node index m_c nearest to k = 0 on the anchored grid (0 when not anchored).
    fn anchor(&self, omega_load: f64) -> i64 {
        if self.z_table.is_empty() {
            0
        } else {
            (omega_load / (self.speed * self.grid.dk())).round() as i64
        }
    }

    /// The quantity on the whole ξ grid for load frequency Ω (one FFT).
    pub fn field(&self, q: Quantity, omega_load: f64) -> XiField {
        let (mut buf, k_star) = self.spectrum(q, omega_load);
        self.fft.process(&mut buf);
        let n = self.grid.points;
        let dxi = self.grid.dxi();
        let scale = self.grid.dk() / (2.0 * PI);
        // × (Δk/2π) e^{−i k* ξ_j}: by rotation along the grid (sin/cos per node would cost more
        // than the FFT itself); the recurrence's rounding stays ~n ε.
        let rot = C::from_polar(1.0, -k_star * dxi);
        let mut ph = C::new(scale, 0.0);
        for v in buf.iter_mut().take(n / 2) {
            *v *= ph;
            ph *= rot;
        }
        let mut ph = C::from_polar(scale, k_star * dxi * (n / 2) as f64);
        for v in buf.iter_mut().skip(n / 2) {
            *v *= ph;
            ph *= rot;
        }
        XiField {
            values: buf,
            dxi,
            step_decay: matches!(q, Quantity::Shear).then_some(self.step_decay),
        }
    }

    /// The quantity at arbitrary points ξ by direct quadrature on the same grid (no interpolation).
    pub fn at(&self, q: Quantity, omega_load: f64, xi: &[f64]) -> Vec<C> {
        let (spec, k_star) = self.spectrum(q, omega_load);
        let n = self.grid.points as i64;
        let dk = self.grid.dk();
        let half = n / 2;
        let m_c = self.anchor(omega_load);
        xi.iter()
            .map(|&x| {
                // Σ_m f_m e^{−i m Δk ξ}, by rotation (the recurrence's error stays ~n ε).
                let rot = C::from_polar(1.0, -dk * x);
                let mut ph = C::from_polar(1.0, -((m_c - half) as f64) * dk * x);
                let mut acc = C::new(0.0, 0.0);
                for m in (m_c - half)..(m_c + half) {
                    acc += spec[m.rem_euclid(n) as usize] * ph;
                    ph *= rot;
                }
                let smooth = acc * C::from_polar(dk / (2.0 * PI), -k_star * x);
                match q {
                    Quantity::Shear => smooth + shear_step(x, self.step_decay),
                    _ => smooth,
                }
            })
            .collect()
    }
}

/// ∫ over a gap of width g centred at 0 of e^{−ikξ} dξ = 2 sin(kg/2)/k (→ g at k = 0), along
/// a grid k₀ + iΔk by rotating e^{ikg/2} (one complex multiply a node instead of a sine; the
/// sine is recomputed every 256 nodes to keep the recurrence's rounding at the ε level).
struct Gap {
    width: f64,
    start: f64,
    dk: f64,
    rot: C,
    state: std::cell::Cell<C>,
}

impl Gap {
    fn new(q: Quantity, k0: f64, dk: f64) -> Self {
        let width = match q {
            Quantity::GapInertia(g) | Quantity::GapSupport(g) => g,
            _ => 0.0,
        };
        Self {
            width,
            start: k0,
            dk,
            rot: C::from_polar(1.0, 0.5 * dk * width),
            state: std::cell::Cell::new(C::from_polar(1.0, 0.5 * k0 * width)),
        }
    }

    /// The factor at node i (k = k₀ + iΔk); nodes are visited in order.
    #[inline]
    fn factor(&self, i: usize, k: f64) -> f64 {
        if self.width == 0.0 {
            return 0.0;
        }
        let e = if i.is_multiple_of(256) {
            C::from_polar(1.0, 0.5 * (self.start + i as f64 * self.dk) * self.width)
        } else {
            self.state.get() * self.rot
        };
        self.state.set(e);
        let x = 0.5 * k * self.width;
        if x.abs() < 1e-6 {
            self.width * (1.0 - x * x / 6.0)
        } else {
            2.0 * e.im / k
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_the_model_table() {
        let t = Track::paper();
        // MODEL.md §1: EI = 1.222e7 N m², m_r = 120.4 kg/m, k = 6.67e8, c = 1.0e5, m_s = 525,
        // k_f = 6.1445e7 (Vesić), c_f = 4.873e5.
        assert!((t.bending_stiffness - 1.222e7).abs() < 1e3);
        assert!((t.rail_mass - 120.4).abs() < 0.05);
        let (k, c) = t.railpad.unwrap();
        assert!((k - 6.667e8).abs() / 6.667e8 < 1e-3);
        assert!((c - 1.0e5).abs() < 1.0);
        assert!((t.sleeper_mass.unwrap() - 525.0).abs() < 1e-9);
        assert!(
            (t.foundation.0 - 6.1445e7).abs() / 6.1445e7 < 2e-4,
            "{}",
            t.foundation.0
        );
        assert!(
            (t.foundation.1 - 4.873e5).abs() / 4.873e5 < 2e-4,
            "{}",
            t.foundation.1
        );
    }

    #[test]
    fn condensed_receptance_equals_the_inverse_of_the_three_by_three() {
        let t = Track::paper();
        for &(k, w) in &[
            (0.0, 0.0),
            (0.7, 35.0),
            (-2.0, 180.0),
            (3.0, -420.0),
            (0.1, 2500.0),
        ] {
            let inv = t.layer_matrix(k, w).unwrap().inverse().unwrap();
            let h = t.receptance(k, w);
            assert!((inv.get(0, 0) - h).norm() / h.norm() < 1e-10, "k={k} w={w}");
        }
    }

    #[test]
    fn ballast_stiffness_is_continuous_at_the_series_switch() {
        let b = Ballast {
            modulus_pa: 1.3e8,
            density_kg_m3: 1550.0,
            height_m: 0.35,
            width_m: 2.5,
            loss_factor: 0.06,
        };
        // x = κh crosses 1e-4 near ω ≈ 0.0826 rad/s.
        let (a1, b1) = b.end_stiffness(0.0825, 1.0);
        let (a2, b2) = b.end_stiffness(0.0827, 1.0);
        assert!((a1 - a2).norm() / a1.norm() < 1e-9);
        assert!((b1 - b2).norm() / b1.norm() < 1e-9);
    }
}
