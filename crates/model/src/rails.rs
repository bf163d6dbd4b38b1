//! The two-rail model (docs/model.md §9): each rail a half-track, each wheel its own Hertz spring,
//! the unevenness r_L = r + c/2, r_R = r − c/2, the vehicles in bounce and in roll.
//!
//! Per axle the forces split into the symmetric S = F_L + F_R and the antisymmetric
//! D = F_L − F_R. The half-tracks are independent and each has U_rail = 2U, so the mean rail
//! displacement is U S and half the difference U D: both modes see the lumped receptance U. The
//! wheel's compatibility z_w = w_w + r_w + F_w/k_w, averaged and halved over the two wheels, is
//!
//! ```text
//! (A_v + A_r + α) S + β D = −r̂          α_j = (1/k_L + 1/k_R)/4
//! β S + (A_φ + A_r + α) D = −ĉ/2        β_j = (1/k_L − 1/k_R)/4
//! ```
//!
//! with A_v the vehicle's bounce receptance, A_φ its roll receptance in per-axle form
//! ([`crate::vehicle::Vehicle::roll_model`]) and A_r[j,l] = U(s_j − s_l). With equal wheel
//! loads β = 0, α = 1/K_h and the first row is exactly the lumped solve ([`PassageSetup`]): the
//! lumped model is the symmetric half of this one. With unequal loads the modes couple only
//! through β, and the 2n system is solved as one.
//!
//! Each rail's pair signal is §6 applied per rail: half the rail's mass under twice the lumped
//! displacement per unit load, so the gap inertia per unit load is the lumped one, applied to
//! that rail's wheel forces and static wheel loads. A rail is therefore represented by a
//! [`PassageSetup`] of its own (its *view*): the vertical harmonics, then the cross-level ones,
//! each with that rail's wheel forces per unit complex amplitude. Everything that reads a
//! set-up (readings, signals, contact forces) reads a rail's view unchanged, with the phasors
//! [`TwoRailSetup::phasors`] (r's, then c's).

use std::sync::Arc;

use num_complex::Complex64 as C;
use rayon::prelude::*;

use super::InvalidInput;
use super::interaction::{HarmonicResponse, Layout, PassageSetup, Solve, Window, solve_window};
use super::linalg::CMatrix;
pub use super::side::Rail;
use super::track::{Track, XiField};
use super::train::Train;
use super::unevenness::{Harmonic, Profile};

/// One wavenumber's bounce and roll couplings of every window (A_v + A_r and A_φ + A_r).
type Couplings = (f64, Vec<CMatrix>, Vec<CMatrix>);

/// One wavenumber's receptance pieces a view's harmonic needs: (k, Ω, the gap inertia at the
/// kept offsets, and on the ξ grid when kept).
type Pieces = (f64, f64, Vec<C>, Option<Arc<XiField>>);

/// One harmonic of the two-rail solve: per unit amplitude of r (or of c), each axle's S and D.
#[derive(Debug, Clone)]
struct ModeForces {
    s: Vec<C>,
    d: Vec<C>,
}

/// A passage on two rails: each rail's view, and what re-solves it for other wheel loads.
#[derive(Debug, Clone)]
pub struct TwoRailSetup {
    /// The views of the left and right rail ([`Rail::index`]).
    pub rails: [PassageSetup; 2],
    /// The first `vertical` harmonics of a view are r's, the rest c's.
    pub vertical: usize,
    /// Per distinct wavenumber: the bounce and roll couplings of each window, kept so that other
    /// static loads re-solve without recomputing receptances.
    couplings: Vec<Couplings>,
    vertical_wavenumbers: Vec<f64>,
    cross_level_wavenumbers: Vec<f64>,
}

/// The static wheel loads of a train, [left, right] per axle in running order.
fn wheel_loads(train: &Train) -> Vec<[f64; 2]> {
    train
        .vehicles
        .iter()
        .flat_map(|v| v.wheel_loads_n.iter().copied())
        .collect()
}

fn wheel_stiffness(train: &Train) -> Vec<[f64; 2]> {
    train
        .vehicles
        .iter()
        .flat_map(|v| v.wheel_contact_stiffness())
        .collect()
}

/// Solves one window of the two-rail system for the right-hand sides `rhs` (each 2n long: the S
/// rows then the D rows), returning for each the window's (S, D) of its solved axles written
/// into `out`.
#[allow(clippy::too_many_arguments)]
fn solve_two_rail_window(
    bounce: &CMatrix,
    roll: &CMatrix,
    window: &Window,
    k_w: &[[f64; 2]],
    axle_x: &[f64],
    k: f64,
    excite_vertical: bool,
    excite_cross: bool,
    out: &mut [Option<ModeForces>; 2],
) -> Result<(), InvalidInput> {
    let n = window.axles.len();
    let kw = &k_w[window.axles.clone()];
    let coupled = kw.iter().any(|w| w[0] != w[1]);
    let phase = |s: f64, scale: f64| -C::from_polar(scale, k * s);
    let xs = &axle_x[window.axles.clone()];
    let singular = || {
        InvalidInput::new(
            "vehicle",
            format!("the two-rail interaction is singular at k = {k:.4} rad/m"),
        )
    };
    // (S, D) per window axle for each excitation.
    let mut solutions: [Option<(Vec<C>, Vec<C>)>; 2] = [None, None];
    if coupled {
        let mut m = CMatrix::zeros(2 * n);
        for (i, w) in kw.iter().enumerate() {
            for j in 0..n {
                m.set(i, j, bounce.get(i, j));
                m.set(n + i, n + j, roll.get(i, j));
            }
            let (a, b) = (
                0.25 * (1.0 / w[0] + 1.0 / w[1]),
                0.25 * (1.0 / w[0] - 1.0 / w[1]),
            );
            m.add(i, i, C::new(a, 0.0));
            m.add(n + i, n + i, C::new(a, 0.0));
            m.set(i, n + i, C::new(b, 0.0));
            m.set(n + i, i, C::new(b, 0.0));
        }
        let zero = C::new(0.0, 0.0);
        let mut cols = Vec::new();
        if excite_vertical {
            cols.push(
                xs.iter()
                    .map(|&s| phase(s, 1.0))
                    .chain(std::iter::repeat_n(zero, n))
                    .collect::<Vec<C>>(),
            );
        }
        if excite_cross {
            cols.push(
                std::iter::repeat_n(zero, n)
                    .chain(xs.iter().map(|&s| phase(s, 0.5)))
                    .collect(),
            );
        }
        m.solve_columns(&mut cols).ok_or_else(singular)?;
        let mut it = cols.into_iter();
        for (e, on) in [excite_vertical, excite_cross].into_iter().enumerate() {
            if on {
                let x = it.next().unwrap_or_default();
                solutions[e] = Some((x[..n].to_vec(), x[n..].to_vec()));
            }
        }
    } else {
        // Equal wheel loads: β = 0, α = 1/K_h; r drives S alone (the lumped solve itself), c
        // drives D alone.
        let k_h: Vec<f64> = kw.iter().map(|w| w[0] + w[1]).collect();
        let local = Window {
            axles: 0..n,
            solved: 0..n,
        };
        let zeros = vec![C::new(0.0, 0.0); n];
        if excite_vertical {
            let mut s = vec![C::new(0.0, 0.0); n];
            solve_window(bounce, &local, &k_h, xs, k, &mut s)?;
            solutions[0] = Some((s, zeros.clone()));
        }
        if excite_cross {
            let mut d = vec![C::new(0.0, 0.0); n];
            solve_window(roll, &local, &k_h, xs, k, &mut d)?;
            // solve_window drives with −e^{iks}; c enters as ĉ/2.
            for v in &mut d {
                *v *= 0.5;
            }
            solutions[1] = Some((zeros, d));
        }
    }
    for (e, sol) in solutions.into_iter().enumerate() {
        if let (Some((s, d)), Some(o)) = (sol, out[e].as_mut()) {
            for j in window.solved.clone() {
                let i = j - window.axles.start;
                o.s[j] = s[i];
                o.d[j] = d[i];
            }
        }
    }
    Ok(())
}

/// The two excitations' mode forces at wavenumber k over all windows.
fn solve_modes(
    couplings: &Couplings,
    windows: &[Window],
    k_w: &[[f64; 2]],
    axle_x: &[f64],
    excite: [bool; 2],
) -> Result<[Option<ModeForces>; 2], InvalidInput> {
    let na = axle_x.len();
    let blank = || ModeForces {
        s: vec![C::new(0.0, 0.0); na],
        d: vec![C::new(0.0, 0.0); na],
    };
    let mut out = [excite[0].then(blank), excite[1].then(blank)];
    let (k, bounce, roll) = couplings;
    for ((b, r), w) in bounce.iter().zip(roll).zip(windows) {
        solve_two_rail_window(b, r, w, k_w, axle_x, *k, excite[0], excite[1], &mut out)?;
    }
    Ok(out)
}

impl TwoRailSetup {
    /// The two-rail set-up of a train (in its own frame: running up, axles in running order) for
    /// vertical harmonics at `vertical_wavenumbers` and cross-level ones at
    /// `cross_level_wavenumbers`; solved in one system when its span fits the grid, in windows
    /// otherwise. Every vehicle needs roll data.
    #[allow(clippy::too_many_arguments)]
    pub fn for_train(
        track: &Track,
        train: &Train,
        speed_mps: f64,
        vertical_wavenumbers: &[f64],
        cross_level_wavenumbers: &[f64],
        gap_m: f64,
        keep_fields: bool,
    ) -> Result<Self, InvalidInput> {
        Self::for_train_with(
            track,
            train,
            speed_mps,
            vertical_wavenumbers,
            cross_level_wavenumbers,
            gap_m,
            keep_fields,
            Solve::for_train(train),
        )
    }

    /// The same with the solve chosen.
    #[allow(clippy::too_many_arguments)]
    pub fn for_train_with(
        track: &Track,
        train: &Train,
        speed_mps: f64,
        vertical_wavenumbers: &[f64],
        cross_level_wavenumbers: &[f64],
        gap_m: f64,
        keep_fields: bool,
        solve: Solve,
    ) -> Result<Self, InvalidInput> {
        let layout = Layout::new(track, train, speed_mps, solve)?;
        let bounce = layout.models(train, |v| Ok(v.def.model()))?;
        let single = train.vehicles.len() == 1;
        let roll = layout.models(train, |v| {
            v.def.roll_model().map_err(|e| {
                if single {
                    e
                } else {
                    let i = train
                        .vehicles
                        .iter()
                        .position(|u| u.def == v.def)
                        .unwrap_or(0);
                    e.within(&format!("train.vehicles[{i}]"))
                }
            })
        })?;
        let k_max = vertical_wavenumbers
            .iter()
            .chain(cross_level_wavenumbers)
            .copied()
            .fold(0.0, f64::max);
        let receptance = layout.receptance(track, speed_mps, k_max);
        let (static_at, static_field) = layout.static_inertia(&receptance, gap_m, keep_fields);
        // Each distinct wavenumber once: a class profile's r and c share one grid.
        let mut distinct: Vec<f64> = vertical_wavenumbers.to_vec();
        for &k in cross_level_wavenumbers {
            if !distinct.contains(&k) {
                distinct.push(k);
            }
        }
        let k_w = wheel_stiffness(train);
        let solved: Vec<(Couplings, [Option<ModeForces>; 2], Pieces)> = distinct
            .par_iter()
            .map(|&k| {
                let h = layout.harmonic(&receptance, &[&bounce, &roll], k, speed_mps, gap_m)?;
                let mut lists = h.couplings.into_iter();
                let couplings = (
                    k,
                    lists.next().unwrap_or_default(),
                    lists.next().unwrap_or_default(),
                );
                let excite = [
                    vertical_wavenumbers.contains(&k),
                    cross_level_wavenumbers.contains(&k),
                ];
                let modes = solve_modes(&couplings, &layout.windows, &k_w, &layout.axle_x, excite)?;
                Ok((
                    couplings,
                    modes,
                    (
                        k,
                        h.omega,
                        h.gap_inertia_at_offsets,
                        keep_fields.then(|| Arc::new(h.gap_inertia)),
                    ),
                ))
            })
            .collect::<Result<_, InvalidInput>>()?;
        let loads = wheel_loads(train);
        let base = PassageSetup {
            speed_mps,
            axle_x_m: layout.axle_x.clone(),
            static_loads_n: Vec::new(),
            gap_m,
            static_gap_inertia_at_offsets: static_at,
            static_gap_inertia: static_field,
            harmonics: Vec::new(),
            warnings: layout.warnings.clone(),
            solve,
            pairs: layout.pairs.clone(),
            windows: layout.windows.clone(),
        };
        let mut couplings = Vec::with_capacity(solved.len());
        let mut modes = Vec::with_capacity(solved.len());
        let mut pieces = Vec::with_capacity(solved.len());
        for (c, m, p) in solved {
            couplings.push(c);
            modes.push(m);
            pieces.push(p);
        }
        let mut setup = Self {
            rails: [base.clone(), base],
            vertical: vertical_wavenumbers.len(),
            couplings,
            vertical_wavenumbers: vertical_wavenumbers.to_vec(),
            cross_level_wavenumbers: cross_level_wavenumbers.to_vec(),
        };
        setup.fill_views(&loads, &modes, &pieces);
        Ok(setup)
    }

    /// Writes each rail's view: its static wheel loads, and per harmonic (r's, then c's) that
    /// rail's force F_L = (S + D)/2, F_R = (S − D)/2.
    fn fill_views(
        &mut self,
        loads: &[[f64; 2]],
        modes: &[[Option<ModeForces>; 2]],
        pieces: &[Pieces],
    ) {
        let lists = [
            (0, self.vertical_wavenumbers.clone()),
            (1, self.cross_level_wavenumbers.clone()),
        ];
        for rail in Rail::BOTH {
            let sign = if rail == Rail::Left { 1.0 } else { -1.0 };
            let mut harmonics = Vec::with_capacity(lists[0].1.len() + lists[1].1.len());
            for (e, ks) in &lists {
                for &k in ks {
                    let i = pieces.iter().position(|p| p.0 == k).unwrap_or(0);
                    let (_, omega, at, field) = &pieces[i];
                    let force = modes[i][*e]
                        .as_ref()
                        .map(|m| {
                            m.s.iter()
                                .zip(&m.d)
                                .map(|(s, d)| 0.5 * (s + sign * d))
                                .collect()
                        })
                        .unwrap_or_default();
                    harmonics.push(HarmonicResponse {
                        wavenumber: k,
                        omega: *omega,
                        force,
                        coupling: Vec::new(),
                        gap_inertia_at_offsets: at.clone(),
                        gap_inertia: field.clone(),
                    });
                }
            }
            let view = &mut self.rails[rail.index()];
            view.static_loads_n = loads.iter().map(|w| w[rail.index()]).collect();
            view.harmonics = harmonics;
        }
    }

    pub fn rail(&self, rail: Rail) -> &PassageSetup {
        &self.rails[rail.index()]
    }

    pub fn axles(&self) -> usize {
        self.rails[0].axles()
    }

    /// The same passage with other static wheel loads (same axle layout and speed): only the
    /// wheels' Hertz springs change, so the stored couplings are re-solved, not recomputed.
    pub fn with_train_loads(&self, train: &Train) -> Result<Self, InvalidInput> {
        if train.axle_positions() != self.rails[0].axle_x_m {
            return Err(InvalidInput::new(
                "train",
                "has another axle layout than the set-up",
            ));
        }
        let k_w = wheel_stiffness(train);
        let view = &self.rails[0];
        let modes = self
            .couplings
            .par_iter()
            .map(|c| {
                let excite = [
                    self.vertical_wavenumbers.contains(&c.0),
                    self.cross_level_wavenumbers.contains(&c.0),
                ];
                solve_modes(c, &view.windows, &k_w, &view.axle_x_m, excite)
            })
            .collect::<Result<Vec<_>, InvalidInput>>()?;
        // The receptance pieces are the views' own: take them from the harmonics.
        let pieces: Vec<_> = self
            .couplings
            .iter()
            .map(|c| {
                let h = view
                    .harmonics
                    .iter()
                    .find(|h| h.wavenumber == c.0)
                    .cloned()
                    .unwrap_or_else(|| HarmonicResponse {
                        wavenumber: c.0,
                        omega: 0.0,
                        force: Vec::new(),
                        coupling: Vec::new(),
                        gap_inertia_at_offsets: Vec::new(),
                        gap_inertia: None,
                    });
                (c.0, h.omega, h.gap_inertia_at_offsets, h.gap_inertia)
            })
            .collect();
        let mut out = self.clone();
        out.fill_views(&wheel_loads(train), &modes, &pieces);
        Ok(out)
    }

    /// The complex amplitudes of a profile whose wavenumbers are this set-up's: r's, then c's
    /// (the order of a view's harmonics).
    pub fn phasors(&self, profile: &Profile) -> Result<Vec<C>, InvalidInput> {
        let same = |list: &[Harmonic], ks: &[f64]| {
            list.len() == ks.len() && list.iter().zip(ks).all(|(h, &k)| h.wavenumber_rad_m == k)
        };
        if !same(&profile.harmonics, &self.vertical_wavenumbers)
            || !same(&profile.cross_level, &self.cross_level_wavenumbers)
        {
            return Err(InvalidInput::new(
                "profile",
                "does not match the passage's wavenumbers",
            ));
        }
        let mut out = profile.phasors();
        out.extend(profile.cross_level_phasors());
        Ok(out)
    }

    /// The wheel force of `rail` under axle `axle` when it stands at track position x.
    pub fn contact_force(&self, phasors: &[C], rail: Rail, axle: usize, x: f64) -> f64 {
        self.rail(rail).contact_force(phasors, axle, x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::WHEEL_CONTACT_SEMI_SPACING_M;
    use crate::site::{ReadingModel, Site, SiteInput};
    use crate::track::{MovingReceptance, Quantity, SpectralGrid};
    use crate::unevenness::{Spectrum, TrackClass};
    use crate::vehicle::{LoadedVehicle, Vehicle};

    fn loaded(name: &str, split: Option<f64>) -> LoadedVehicle {
        let v = Vehicle::preset(name).unwrap();
        match split {
            None => LoadedVehicle::new(v),
            Some(f) => {
                let w: Vec<f64> = v
                    .axles
                    .iter()
                    .flat_map(|a| [f * a.static_load_n, (1.0 - f) * a.static_load_n])
                    .collect();
                LoadedVehicle::with_loads(v, None, Some(&w)).unwrap()
            }
        }
    }

    fn rel(a: C, b: C) -> f64 {
        (a - b).norm() / b.norm().max(a.norm()).max(1e-300)
    }

    #[test]
    fn with_equal_wheels_and_no_cross_level_each_rail_is_half_the_lumped_model() {
        let track = Track::paper();
        let ks = Spectrum::of_class(TrackClass::parse("c", 7).unwrap()).wavenumbers;
        for name in ["alfa-pendular", "freight-wagon", "moving-mass"] {
            let train = Train::single(loaded(name, None));
            let lumped = PassageSetup::for_train(&track, &train, 30.0, &ks, 0.25, false).unwrap();
            let two = TwoRailSetup::for_train(&track, &train, 30.0, &ks, &[], 0.25, false).unwrap();
            let site = Site::from_input(&SiteInput::default()).unwrap();
            let phasors: Vec<C> = (0..ks.len())
                .map(|i| C::from_polar(1e-3, 0.7 * i as f64))
                .collect();
            let whole = ReadingModel::new(&lumped, &site).readings(&phasors);
            for rail in Rail::BOTH {
                let view = two.rail(rail);
                for (h, l) in view.harmonics.iter().zip(&lumped.harmonics) {
                    for (a, b) in h.force.iter().zip(&l.force) {
                        assert!(rel(*a, 0.5 * b) < 1e-12, "{name} {rail:?}");
                    }
                }
                let half = ReadingModel::new(view, &site).readings(&phasors);
                for (a, b) in half.iter().flatten().zip(whole.iter().flatten()) {
                    assert!((a - 0.5 * b).abs() <= 1e-9 * b.abs(), "{name}: {a} {b}");
                }
            }
        }
    }

    #[test]
    fn cross_level_alone_on_the_moving_mass_is_one_roll_inertia_on_the_lumped_receptance() {
        // docs/model.md §9: with equal wheels the antisymmetric mode is the §5 solve of a mass
        // I_x/b₀² on the same U, excited by c/2: D = −(c/2)/(−b₀²/(I_x Ω²) + U(0; Ω) + 1/K_h).
        let track = Track::paper();
        let v = 25.0;
        let mm = loaded("moving-mass", None);
        let i_x = mm.def.axles[0].roll_inertia_kg_m2.unwrap();
        let k_h: f64 = mm.contact_stiffness()[0];
        let train = Train::single(mm);
        let ks = [0.3, 1.1, 2.9, 5.5];
        let two = TwoRailSetup::for_train(&track, &train, v, &[], &ks, 0.25, false).unwrap();
        let rec = MovingReceptance::new(&track, v, SpectralGrid::PASSAGE, 0.0, 5.5 * v);
        let b0 = WHEEL_CONTACT_SEMI_SPACING_M;
        for (i, &k) in ks.iter().enumerate() {
            let w = k * v;
            let u0 = rec.at(Quantity::Displacement, w, &[0.0])[0];
            let a_phi = C::new(-b0 * b0 / (i_x * w * w), 0.0);
            let d = -0.5 / (a_phi + u0 + 1.0 / k_h);
            let (fl, fr) = (
                two.rail(Rail::Left).harmonics[i].force[0],
                two.rail(Rail::Right).harmonics[i].force[0],
            );
            // S = F_L + F_R: with equal wheels the cross-level loads the axle not at all.
            assert!((fl + fr).norm() <= 1e-12 * fl.norm(), "{fl} {fr}");
            assert!(rel(fl - fr, d) < 1e-9, "k = {k}: {} vs {d}", fl - fr);
        }
    }

    /// The two-rail system written wheel by wheel (a second method): z_L = −(A_v + A_φ) F_L −
    /// (A_v − A_φ) F_R, w_L = 2U F_L, z_L = w_L + r_L + F_L/k_L, and the same on the right.
    fn per_wheel_forces(
        track: &Track,
        vehicle: &LoadedVehicle,
        v: f64,
        k: f64,
        excite: [C; 2],
    ) -> (Vec<C>, Vec<C>) {
        let x = vehicle.def.axle_positions();
        let n = x.len();
        let w = k * v;
        let rec = MovingReceptance::new(track, v, SpectralGrid::PASSAGE, 0.0, k * v);
        let u = rec.field(Quantity::Displacement, w);
        let av = vehicle.def.model().receptance(w).unwrap();
        let ap = vehicle.def.roll_model().unwrap().receptance(w).unwrap();
        let kw = vehicle.wheel_contact_stiffness();
        let mut m = CMatrix::zeros(2 * n);
        for j in 0..n {
            for l in 0..n {
                let same = av.get(j, l) + ap.get(j, l);
                let cross = av.get(j, l) - ap.get(j, l);
                let rail = 2.0 * u.at(x[j] - x[l]);
                m.set(j, l, same + rail);
                m.set(n + j, n + l, same + rail);
                m.set(j, n + l, cross);
                m.set(n + j, l, cross);
            }
            m.add(j, j, C::new(1.0 / kw[j][0], 0.0));
            m.add(n + j, n + j, C::new(1.0 / kw[j][1], 0.0));
        }
        let mut rhs = vec![
            (0..2 * n)
                .map(|i| -excite[i / n] * C::from_polar(1.0, k * x[i % n]))
                .collect::<Vec<C>>(),
        ];
        m.solve_columns(&mut rhs).unwrap();
        let f = rhs.pop().unwrap();
        (f[..n].to_vec(), f[n..].to_vec())
    }

    #[test]
    fn unequal_wheel_loads_solve_the_per_wheel_system() {
        let track = Track::paper();
        let v = 22.0;
        let ks = [0.4, 1.7, 4.1];
        for name in ["freight-wagon", "alfa-pendular"] {
            let veh = loaded(name, Some(0.62));
            let train = Train::single(veh.clone());
            let two = TwoRailSetup::for_train(&track, &train, v, &ks, &ks, 0.25, false).unwrap();
            for (i, &k) in ks.iter().enumerate() {
                // Unit r: r_L = r_R = r; unit c: r_L = c/2, r_R = −c/2.
                for (e, excite) in [[C::new(1.0, 0.0); 2], [C::new(0.5, 0.0), C::new(-0.5, 0.0)]]
                    .into_iter()
                    .enumerate()
                {
                    let (fl, fr) = per_wheel_forces(&track, &veh, v, k, excite);
                    let h = e * ks.len() + i;
                    for j in 0..fl.len() {
                        let (a, b) = (
                            two.rail(Rail::Left).harmonics[h].force[j],
                            two.rail(Rail::Right).harmonics[h].force[j],
                        );
                        assert!(
                            rel(a, fl[j]) < 1e-9,
                            "{name} k={k} e={e} axle {j}: {a} {}",
                            fl[j]
                        );
                        assert!(
                            rel(b, fr[j]) < 1e-9,
                            "{name} k={k} e={e} axle {j}: {b} {}",
                            fr[j]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn swapping_the_wheels_and_negating_the_cross_level_swaps_the_forces() {
        let track = Track::paper();
        let ks = Spectrum::of_class(TrackClass::parse("c", 6).unwrap()).wavenumbers;
        let va = loaded("freight-wagon", Some(0.58));
        let swapped: Vec<f64> = va.wheel_loads_n.iter().flat_map(|w| [w[1], w[0]]).collect();
        let vb = LoadedVehicle::with_loads(va.def.clone(), None, Some(&swapped)).unwrap();
        let (a, b) = (Train::single(va), Train::single(vb));
        let sa = TwoRailSetup::for_train(&track, &a, 18.0, &ks, &ks, 0.25, false).unwrap();
        let sb = TwoRailSetup::for_train(&track, &b, 18.0, &ks, &ks, 0.25, false).unwrap();
        let n = ks.len();
        for h in 0..2 * n {
            // r harmonics keep their sign, c harmonics change it.
            let sign = if h < n { 1.0 } else { -1.0 };
            for j in 0..sa.axles() {
                let l = sb.rail(Rail::Left).harmonics[h].force[j];
                let r = sa.rail(Rail::Right).harmonics[h].force[j];
                assert!(rel(l, sign * r) < 1e-9, "h {h} axle {j}: {l} {r}");
            }
        }
        assert_eq!(
            sb.rail(Rail::Left).static_loads_n,
            sa.rail(Rail::Right).static_loads_n
        );
    }

    #[test]
    fn other_wheel_loads_re_solve_as_a_fresh_set_up() {
        let track = Track::paper();
        let ks = [0.5, 2.0, 6.0];
        let base = Train::single(loaded("alfa-pendular", None));
        let skew = Train::single(loaded("alfa-pendular", Some(0.57)));
        let s0 = TwoRailSetup::for_train(&track, &base, 30.0, &ks, &ks, 0.25, false).unwrap();
        let fresh = TwoRailSetup::for_train(&track, &skew, 30.0, &ks, &ks, 0.25, false).unwrap();
        let again = s0.with_train_loads(&skew).unwrap();
        for rail in Rail::BOTH {
            assert_eq!(
                again.rail(rail).static_loads_n,
                fresh.rail(rail).static_loads_n
            );
            for (a, b) in again
                .rail(rail)
                .harmonics
                .iter()
                .zip(&fresh.rail(rail).harmonics)
            {
                for (x, y) in a.force.iter().zip(&b.force) {
                    assert!(rel(*x, *y) < 1e-12);
                }
            }
        }
    }

    #[test]
    fn a_view_folded_for_one_profile_gives_the_same_readings_signals_and_forces() {
        // The folded view merges each wavenumber's r and c harmonics (PassageSetup::folded):
        // against the view as solved, harmonic by harmonic (the second method), on an unequal
        // wagon whose r and c both load each wheel.
        use crate::site::{SignalOptions, pair_signals};
        let track = Track::paper();
        let profile = Profile::synthetic(TrackClass::parse("c", 6).unwrap(), 3, 0);
        let train = Train::single(loaded("freight-wagon", Some(0.6)));
        let of =
            |list: &[Harmonic]| -> Vec<f64> { list.iter().map(|h| h.wavenumber_rad_m).collect() };
        let (ks, cs) = (of(&profile.harmonics), of(&profile.cross_level));
        // A class's r and c share one grid.
        assert_eq!(ks, cs);
        let two = TwoRailSetup::for_train(&track, &train, 22.0, &ks, &cs, 0.25, true).unwrap();
        let site = Site::from_input(&SiteInput::default()).unwrap();
        let phasors = two.phasors(&profile).unwrap();
        let opts = SignalOptions {
            sample_rate_hz: 2000.0,
            noise_n: 0.0,
            noise_seed: 1,
            margin_m: 1.0,
        };
        for rail in Rail::BOTH {
            let view = two.rail(rail);
            let (folded, ones) = view.clone().folded(&phasors);
            assert_eq!(folded.harmonics.len(), ks.len());
            assert_eq!(view.harmonics.len(), 2 * ks.len());
            let close = |a: &[Vec<f64>], b: &[Vec<f64>], what: &str| {
                let scale = b.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
                    assert!((x - y).abs() <= 1e-9 * scale, "{rail:?} {what}: {x} {y}");
                }
            };
            close(
                &ReadingModel::new(&folded, &site).readings(&ones),
                &ReadingModel::new(view, &site).readings(&phasors),
                "readings",
            );
            close(
                &pair_signals(&folded, &site, &ones, opts).unwrap().load_n,
                &pair_signals(view, &site, &phasors, opts).unwrap().load_n,
                "signals",
            );
            for j in 0..view.axles() {
                for x in [-3.0, 0.4, 7.7] {
                    let (a, b) = (
                        folded.contact_force(&ones, j, x),
                        view.contact_force(&phasors, j, x),
                    );
                    assert!(
                        (a - b).abs() <= 1e-9 * b.abs(),
                        "{rail:?} axle {j}: {a} {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_vehicle_without_roll_data_is_refused_naming_the_field() {
        let mut def = Vehicle::preset("freight-wagon").unwrap().def().clone();
        def.bodies[0].roll_inertia_kg_m2 = None;
        let v = LoadedVehicle::new(def.check().unwrap());
        let e = TwoRailSetup::for_train(
            &Track::paper(),
            &Train::single(v),
            20.0,
            &[1.0],
            &[],
            0.25,
            false,
        )
        .unwrap_err();
        assert!(e.field.contains("roll_inertia_kg_m2"), "{e}");
    }
}
