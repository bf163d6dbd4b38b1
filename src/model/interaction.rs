//! Vehicle–track interaction in the frequency domain (docs/model.md §5, paper §3.3 and Eq. 2).
//!
//! Compatibility at each wheel j: wheel displacement = rail displacement + r(vt + s_j) + P_j/K_h.
//! Each unevenness harmonic kₙ excites Ωₙ = kₙ v, and for all axles at once
//!
//! ```text
//! (A_v(Ω) + A_r(Ω) + I/K_h) P̂(Ω) = −r̂(Ω),   A_r[j,l] = U(s_j − s_l; Ω, v),   r̂_j = cₙ e^{i kₙ s_j}
//! ```
//!
//! with cₙ = aₙ e^{iφₙ} the complex amplitude of the harmonic, so P_j(t) = Q_j + Re Σ P̂_j e^{iΩₙt}.
//! The solve is linear in cₙ: [`PassageSetup`] stores P̂ per unit cₙ for every harmonic, computed
//! once per (track, vehicle, speed, wavenumbers) and shared by every profile of that spectrum.

use num_complex::Complex64 as C;
use rayon::prelude::*;

use super::InvalidInput;
use super::linalg::CMatrix;
// The speed rule lives with the critical speed; re-exported here, where passages use it.
pub use super::track::{CRITICAL_SPEED_WARNING_FRACTION, check_speed};
use super::track::{MovingReceptance, Quantity, SpectralGrid, Track, XiField};
use super::unevenness::Profile;
use super::vehicle::LoadedVehicle;

/// The longest axle layout a passage models (m): 40 % of the passage grid's period, so that no
/// axle-to-axle receptance comes near its alias.
pub const MAX_AXLE_SPAN_M: f64 = 0.4 * SpectralGrid::PASSAGE.length_m;

/// docs/model.md §5: (A_v + A_r + I/K_h) P̂ = −r̂ with r̂_j = e^{i k s_j} per unit complex amplitude.
fn solve_contact_forces(
    coupling: &CMatrix,
    k_h: &[f64],
    axle_x: &[f64],
    k: f64,
) -> Result<Vec<C>, InvalidInput> {
    let mut m = coupling.clone();
    for (j, kh) in k_h.iter().enumerate() {
        m.add(j, j, C::new(1.0 / kh, 0.0));
    }
    let mut rhs = vec![
        axle_x
            .iter()
            .map(|&s| -C::from_polar(1.0, k * s))
            .collect::<Vec<C>>(),
    ];
    m.solve_columns(&mut rhs).ok_or_else(|| {
        InvalidInput::new(
            "vehicle",
            format!("the interaction is singular at k = {k:.4} rad/m"),
        )
    })?;
    Ok(rhs.pop().unwrap_or_default())
}

/// The response of a passage to one unevenness harmonic, per unit complex amplitude cₙ = 1.
#[derive(Debug, Clone)]
pub struct HarmonicResponse {
    /// kₙ (rad/m) and Ωₙ = kₙ v (rad/s).
    pub wavenumber: f64,
    pub omega: f64,
    /// P̂_j: contact force of each axle (N per m of unevenness amplitude).
    pub force: Vec<C>,
    /// A_v(Ω) + A_r(Ω): the load-independent part of the compatibility matrix, kept so that other
    /// static loads (which change only K_h) re-solve without recomputing receptances.
    pub coupling: CMatrix,
    /// Rail inertia over a gauge gap centred at ξ = s_j − s_l behind load l, per unit load at
    /// frequency Ωₙ: `gap_inertia_at_offsets[j * axles + l]` (docs/model.md §6, Eq. 6).
    pub gap_inertia_at_offsets: Vec<C>,
    /// The same on the whole ξ grid, kept when pair signals are to be synthesised.
    pub gap_inertia: Option<XiField>,
}

/// Everything of a passage that does not depend on the profile's phases.
#[derive(Debug, Clone)]
pub struct PassageSetup {
    pub speed_mps: f64,
    pub axle_x_m: Vec<f64>,
    pub static_loads_n: Vec<f64>,
    pub gap_m: f64,
    /// The Ω = 0 (static moving load) gap inertia at the axle offsets and on the ξ grid.
    pub static_gap_inertia_at_offsets: Vec<C>,
    pub static_gap_inertia: Option<XiField>,
    pub harmonics: Vec<HarmonicResponse>,
    pub warnings: Vec<String>,
}

impl PassageSetup {
    /// Computes the receptances and the contact-force responses for `vehicle` at `speed_mps` on
    /// `track`, for unevenness harmonics at `wavenumbers`, with gauge gaps of `gap_m`.
    /// `keep_fields` keeps the gap-inertia fields on the ξ grid (needed for pair signals).
    pub fn new(
        track: &Track,
        vehicle: &LoadedVehicle,
        speed_mps: f64,
        wavenumbers: &[f64],
        gap_m: f64,
        keep_fields: bool,
    ) -> Result<Self, InvalidInput> {
        let warnings = check_speed(track, speed_mps)?;
        let model = vehicle.def.model();
        let axle_x = vehicle.def.axle_positions();
        let na = axle_x.len();
        let k_h = vehicle.contact_stiffness();
        let k_max = wavenumbers.iter().copied().fold(0.0, f64::max);
        let grid = SpectralGrid::PASSAGE;
        // The moving-frame fields are periodic in ξ with the grid's length: axle offsets must stay
        // well inside half of it (docs/numerics.md).
        let span = axle_x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - axle_x.iter().copied().fold(f64::INFINITY, f64::min);
        if span > MAX_AXLE_SPAN_M {
            return Err(InvalidInput::new(
                "vehicle.axles",
                format!(
                    "span {span:.1} m, more than the {MAX_AXLE_SPAN_M} m one passage model covers: \
                     weigh the train vehicle by vehicle"
                ),
            ));
        }
        let receptance = MovingReceptance::new(track, speed_mps, grid, 0.0, k_max * speed_mps);
        let offsets: Vec<f64> = (0..na * na)
            .map(|i| axle_x[i / na] - axle_x[i % na])
            .collect();

        let static_field = receptance.field(Quantity::GapInertia(gap_m), 0.0);
        let static_gap_inertia_at_offsets = offsets.iter().map(|&x| static_field.at(x)).collect();

        let harmonics: Result<Vec<HarmonicResponse>, InvalidInput> = wavenumbers
            .par_iter()
            .map(|&k| {
                let omega = k * speed_mps;
                let u = receptance.field(Quantity::Displacement, omega);
                let inertia = receptance.field(Quantity::GapInertia(gap_m), omega);
                let a_v = model.receptance(omega).ok_or_else(|| {
                    InvalidInput::new(
                        "vehicle",
                        format!("the vehicle is singular at {omega:.3} rad/s"),
                    )
                })?;
                let mut coupling = CMatrix::zeros(na);
                for j in 0..na {
                    for l in 0..na {
                        coupling.set(j, l, a_v.get(j, l) + u.at(offsets[j * na + l]));
                    }
                }
                let force = solve_contact_forces(&coupling, &k_h, &axle_x, k)?;
                Ok(HarmonicResponse {
                    wavenumber: k,
                    omega,
                    force,
                    coupling,
                    gap_inertia_at_offsets: offsets.iter().map(|&x| inertia.at(x)).collect(),
                    gap_inertia: keep_fields.then_some(inertia),
                })
            })
            .collect();
        Ok(Self {
            speed_mps,
            axle_x_m: axle_x,
            static_loads_n: vehicle.axle_loads(),
            gap_m,
            static_gap_inertia_at_offsets,
            static_gap_inertia: keep_fields.then_some(static_field),
            harmonics: harmonics?,
            warnings,
        })
    }

    pub fn axles(&self) -> usize {
        self.axle_x_m.len()
    }

    /// The same passage with other static loads (same vehicle geometry and speed): only the
    /// contact stiffness changes, so the stored receptances are re-used (docs/model.md §5).
    pub fn with_loads(&self, vehicle: &LoadedVehicle) -> Result<Self, InvalidInput> {
        if vehicle.def.axle_positions() != self.axle_x_m {
            return Err(InvalidInput::new(
                "vehicle",
                "has another axle layout than the set-up",
            ));
        }
        let k_h = vehicle.contact_stiffness();
        let harmonics = self
            .harmonics
            .iter()
            .map(|h| {
                Ok(HarmonicResponse {
                    force: solve_contact_forces(&h.coupling, &k_h, &self.axle_x_m, h.wavenumber)?,
                    ..h.clone()
                })
            })
            .collect::<Result<Vec<_>, InvalidInput>>()?;
        Ok(Self {
            static_loads_n: vehicle.axle_loads(),
            harmonics,
            ..self.clone()
        })
    }

    /// The complex amplitudes cₙ = aₙ e^{iφₙ} of a profile whose wavenumbers are this set-up's.
    pub fn phasors(&self, profile: &Profile) -> Result<Vec<C>, InvalidInput> {
        if profile.harmonics.len() != self.harmonics.len()
            || profile
                .harmonics
                .iter()
                .zip(&self.harmonics)
                .any(|(p, h)| p.wavenumber_rad_m != h.wavenumber)
        {
            return Err(InvalidInput::new(
                "profile",
                "does not match the passage's wavenumbers",
            ));
        }
        Ok(profile.phasors())
    }

    /// P_j when axle j stands at track position x: Q_j + Re Σ cₙ P̂_j e^{i kₙ (x − s_j)}
    /// (Ωₙ t = kₙ v t and v t = x − s_j).
    pub fn contact_force(&self, phasors: &[C], axle: usize, x: f64) -> f64 {
        let s = self.axle_x_m[axle];
        let dynamic: f64 = self
            .harmonics
            .iter()
            .zip(phasors)
            .map(|(h, c)| (c * h.force[axle] * C::from_polar(1.0, h.wavenumber * (x - s))).re)
            .sum();
        self.static_loads_n[axle] + dynamic
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::vehicle::{Vehicle, moving_mass};

    #[test]
    fn refuses_an_axle_layout_longer_than_the_grid_resolves() {
        let mut def = moving_mass(1500.0, 100_000.0);
        let mut far = def.axles[0].clone();
        far.x_m = -60.0;
        def.axles.push(far);
        let v = LoadedVehicle::new(def.check().unwrap());
        let e = PassageSetup::new(&Track::paper(), &v, 20.0, &[1.0], 0.25, false).unwrap_err();
        assert_eq!(e.field, "vehicle.axles");
        let ok = LoadedVehicle::new(Vehicle::preset("alfa-pendular").unwrap());
        assert!(PassageSetup::new(&Track::paper(), &ok, 20.0, &[1.0], 0.25, false).is_ok());
    }
}
