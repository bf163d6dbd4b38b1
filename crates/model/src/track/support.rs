//! The layers below the rail (railpad, sleeper mass, ballast rod, foundation) as one dynamic
//! stiffness Z(ω) per metre, condensed exactly onto the rail (docs/model.md §1):
//!
//! ```text
//! H(k, ω) = 1 / (EI k⁴ − m_r ω² + Z(ω)),   Z = k_p* Z_s / (k_p* + Z_s),
//! Z_s = −m_s ω² + K11 − K12² / (K11 + k_f*)
//! ```
//!
//! (rail displacement per unit point load, the (1,1) entry of the inverse of the 3×3 system).

use num_complex::Complex64 as C;

use super::{Track, sign};
use crate::linalg::CMatrix;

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
    /// K11 = E* w κ cot(κh), K12 = −E* w κ / sin(κh), κ = ω √(ρ/E*) (docs/model.md §1).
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

impl Track {
    /// Z(ω): the dynamic stiffness per metre of everything below the rail, seen from the rail, with
    /// the ballast's hysteresis taken with sign `sign` ∈ {−1, 0, 1} (docs/model.md §1, the 3×3 system
    /// condensed onto the rail). Absent layers are skipped.
    pub fn support_stiffness_signed(&self, omega: f64, sign: f64) -> C {
        let kf_star = self.foundation.map(|(kf, cf)| C::new(kf, omega * cf));
        // What the sleeper stands on; `None`: rigid ground (no ballast and no foundation), where
        // the sleeper is fixed.
        let below_sleeper = match (&self.ballast, kf_star) {
            (Some(b), Some(kf)) => {
                let (k11, k12) = b.end_stiffness(omega, sign);
                Some(k11 - k12 * k12 / (k11 + kf))
            }
            // The rod's base on rigid ground.
            (Some(b), None) => Some(b.end_stiffness(omega, sign).0),
            (None, kf) => kf,
        };
        let kp = self.railpad.map(|(k, c)| C::new(k, omega * c));
        match (below_sleeper, kp) {
            (Some(bs), Some(kp)) => {
                let zs = bs - self.sleeper_mass.unwrap_or(0.0) * omega * omega;
                kp * zs / (kp + zs)
            }
            (Some(bs), None) => bs - self.sleeper_mass.unwrap_or(0.0) * omega * omega,
            (None, Some(kp)) => kp,
            // Refused by `Track::from_input`: the rail on nothing.
            (None, None) => C::new(f64::INFINITY, 0.0),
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

    /// The full 3×3 dynamic stiffness of docs/model.md §1 (rail, sleeper, ballast base), for a track
    /// with all layers present; `None` otherwise.
    pub fn layer_matrix(&self, k: f64, omega: f64) -> Option<CMatrix> {
        let (kp, cp) = self.railpad?;
        let ms = self.sleeper_mass?;
        let b = self.ballast?;
        let (kf, cf) = self.foundation?;
        let kp = C::new(kp, omega * cp);
        let (k11, k12) = b.end_stiffness(omega, sign(omega));
        let mut m = CMatrix::zeros(3);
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
    /// k_eq = (1/k + h_b/(E_b w_b) + 1/k_f)⁻¹ (docs/model.md §1, quasi-static limit).
    pub fn quasi_static_stiffness(&self) -> f64 {
        let mut flexibility = self.foundation.map_or(0.0, |(kf, _)| 1.0 / kf);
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
