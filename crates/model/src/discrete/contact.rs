//! The wheel–rail contact of the time-domain engine (docs/model.md §11 "Vehicles"): nonlinear
//! Hertz with loss of contact, or the linearised spring of docs/model.md §3.

use serde::{Deserialize, Serialize};

use super::dense;

/// How a wheel touches the rail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum ContactLaw {
    /// F = C_H δ^{3/2} for δ > 0, 0 otherwise (the wheel may leave the rail); C_H such that the
    /// tangent at the static load is docs/model.md §3's K_h.
    #[default]
    Hertz,
    /// F = K_h δ: the linearised spring of docs/model.md §3 (it pulls as well as pushes).
    Linear,
}

impl ContactLaw {
    pub fn as_str(self) -> &'static str {
        crate::variant::variant_name(&self)
    }
}

/// One axle's contact spring: its law, its static load Q and its tangent stiffness K_h there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    law: ContactLaw,
    /// The compression at the static load (m).
    pub static_compression_m: f64,
    /// C_H (N m^-3/2) for Hertz, K_h (N/m) for the linear spring.
    coefficient: f64,
}

impl Spring {
    pub fn new(law: ContactLaw, load_n: f64, tangent_n_per_m: f64) -> Self {
        match law {
            ContactLaw::Linear => Self {
                law,
                static_compression_m: load_n / tangent_n_per_m,
                coefficient: tangent_n_per_m,
            },
            ContactLaw::Hertz => {
                // K_h = dF/dδ at Q = 1.5 C_H δ_s^{1/2} = 1.5 Q / δ_s.
                let ds = 1.5 * load_n / tangent_n_per_m;
                Self {
                    law,
                    static_compression_m: ds,
                    coefficient: load_n / ds.powf(1.5),
                }
            }
        }
    }

    /// The compression at which the spring carries `force_n` (0 for no force under Hertz).
    pub fn compression(&self, force_n: f64) -> f64 {
        match self.law {
            ContactLaw::Linear => force_n / self.coefficient,
            ContactLaw::Hertz if force_n > 0.0 => (force_n / self.coefficient).powf(2.0 / 3.0),
            ContactLaw::Hertz => 0.0,
        }
    }

    /// The force and its derivative at compression δ.
    pub fn force(&self, delta: f64) -> (f64, f64) {
        match self.law {
            ContactLaw::Linear => (self.coefficient * delta, self.coefficient),
            ContactLaw::Hertz if delta > 0.0 => {
                let s = delta.sqrt();
                (self.coefficient * delta * s, 1.5 * self.coefficient * s)
            }
            ContactLaw::Hertz => (0.0, 0.0),
        }
    }
}

/// Solves P_j = F_j(δ*_j − Σ_l F[j][l] P_l − c_j) for the wheels of one block by Newton's method
/// from the guess in `p`; `flex` is the block's n×n flexibility (row-major), `c` what the other
/// blocks add. Returns the iterations used, or `None` when it does not converge.
pub fn solve_block(
    springs: &[Spring],
    delta_free: &[f64],
    flex: &[f64],
    c: &[f64],
    p: &mut [f64],
) -> Option<usize> {
    let n = p.len();
    let mut jac = vec![0.0; n * n];
    let mut rhs = vec![0.0; n];
    let scale = springs
        .iter()
        .zip(p.iter())
        .map(|(s, q)| (s.coefficient * s.static_compression_m).abs().max(q.abs()))
        .fold(1.0, f64::max);
    for it in 1..=60 {
        for j in 0..n {
            let mut d = delta_free[j] - c[j];
            for l in 0..n {
                d -= flex[j * n + l] * p[l];
            }
            let (f, df) = springs[j].force(d);
            rhs[j] = f - p[j];
            for l in 0..n {
                jac[j * n + l] = df * flex[j * n + l] + if j == l { 1.0 } else { 0.0 };
            }
        }
        if !dense::solve(&mut jac, &mut rhs, n) {
            return None;
        }
        let mut change: f64 = 0.0;
        for (q, dq) in p.iter_mut().zip(&rhs) {
            *q += dq;
            change = change.max(dq.abs());
        }
        if !change.is_finite() {
            return None;
        }
        if change <= 1e-9 * scale {
            return Some(it);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hertz_is_tangent_to_the_linear_spring_at_the_static_load() {
        let (q, k) = (97_500.0, 1.2e9);
        let h = Spring::new(ContactLaw::Hertz, q, k);
        let (f, df) = h.force(h.static_compression_m);
        assert!((f - q).abs() < 1e-6 * q);
        assert!((df - k).abs() < 1e-9 * k);
        assert_eq!(h.force(-1e-6), (0.0, 0.0));
        let l = Spring::new(ContactLaw::Linear, q, k);
        assert!((l.force(l.static_compression_m).0 - q).abs() < 1e-6);
    }

    /// A wheel on a spring of flexibility f under a free compression δ*: P = C (δ* − f P)^{3/2},
    /// checked by substitution.
    #[test]
    fn newton_solves_a_hertz_contact_on_a_flexible_rail() {
        let s = Spring::new(ContactLaw::Hertz, 1e5, 1.4e9);
        let mut p = [0.0];
        let d_free = 2.0 * s.static_compression_m;
        solve_block(&[s], &[d_free], &[2e-9], &[0.0], &mut p).expect("converges");
        let back = s.force(d_free - 2e-9 * p[0]).0;
        assert!((back - p[0]).abs() < 1e-6, "{back} vs {}", p[0]);
        // Pulled apart: no force.
        let mut p = [5e4];
        solve_block(&[s], &[-1e-5], &[2e-9], &[0.0], &mut p).expect("converges");
        assert!(p[0].abs() < 1e-9);
    }
}
