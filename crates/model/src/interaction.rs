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

use std::collections::HashMap;
use std::sync::Arc;

use num_complex::Complex64 as C;
use rayon::prelude::*;

use super::InvalidInput;
use super::linalg::CMatrix;
use crate::warning::Warning;
// The speed rule lives with the critical speed; re-exported here, where passages use it.
pub use super::track::{CRITICAL_SPEED_WARNING_FRACTION, check_speed};
use super::track::{MovingReceptance, Quantity, SpectralGrid, Track, XiField};
use super::train::Train;
use super::unevenness::Profile;
use super::vehicle::{LoadedVehicle, VehicleModel};

/// The longest axle layout one system of a passage models (m): 40 % of the passage grid's period,
/// so that no axle-to-axle receptance comes near its alias. A vehicle may not be longer; a train
/// longer than this is solved in windows ([`Solve::Windowed`]).
pub const MAX_AXLE_SPAN_M: f64 = 0.4 * SpectralGrid::PASSAGE.length_m;

/// The reach of the windowed solve of a train (m, docs/numerics.md "Trains"): a vehicle is solved
/// together with every whole vehicle that has an axle within this distance of one of its own, and
/// axles of different vehicles farther apart than this are not coupled (neither through U in the
/// solve nor through the rail inertia of the readings). On the default track |U(15 m)| is below
/// 1e-4 of U(0) (measured 5–100 m/s), and the rail inertia beyond it is neglected by the signal
/// synthesis already.
pub const TRAIN_REACH_M: f64 = 15.0;

/// How the compatibility of a passage's axles is solved (docs/numerics.md "Trains").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solve {
    /// All axles in one system, every axle pair coupled: the axle span must fit the grid
    /// ([`MAX_AXLE_SPAN_M`]). A single vehicle is always solved so.
    Full,
    /// One system per vehicle: the vehicle and the whole vehicles within [`TRAIN_REACH_M`] of it;
    /// only that vehicle's forces are kept. Time and memory grow linearly with the train.
    Windowed,
}

impl Solve {
    /// One system when the train's span fits the grid, windows otherwise: the choice of every
    /// set-up, one beam or two rails.
    pub fn for_train(train: &Train) -> Self {
        if span(&train.axle_positions()) <= MAX_AXLE_SPAN_M {
            Self::Full
        } else {
            Self::Windowed
        }
    }
}

/// The axle pairs (j, l) a set-up keeps: for each axle j a contiguous range of axles l (axles are
/// in running order, so positions decrease along the index). A full solve keeps every pair, laid
/// out as `j * axles + l`; a windowed one the pairs of one vehicle and those within the reach.
#[derive(Debug, Clone, PartialEq)]
pub struct AxlePairs {
    lo: Vec<usize>,
    hi: Vec<usize>,
    start: Vec<usize>,
    len: usize,
}

impl AxlePairs {
    fn all(na: usize) -> Self {
        Self {
            lo: vec![0; na],
            hi: vec![na; na],
            start: (0..na).map(|j| j * na).collect(),
            len: na * na,
        }
    }

    fn within(axle_x: &[f64], vehicle_of: &[usize], reach: f64) -> Self {
        let na = axle_x.len();
        let near = |j: usize, l: usize| {
            vehicle_of[j] == vehicle_of[l] || (axle_x[j] - axle_x[l]).abs() <= reach
        };
        let (mut lo, mut hi, mut start) = (Vec::new(), Vec::new(), Vec::new());
        let mut len = 0;
        for j in 0..na {
            let mut a = j;
            while a > 0 && near(j, a - 1) {
                a -= 1;
            }
            let mut b = j + 1;
            while b < na && near(j, b) {
                b += 1;
            }
            lo.push(a);
            hi.push(b);
            start.push(len);
            len += b - a;
        }
        Self { lo, hi, start, len }
    }

    /// The axles l paired with axle j.
    pub fn range(&self, j: usize) -> std::ops::Range<usize> {
        self.lo[j]..self.hi[j]
    }

    /// Where the pairs of axle j start in the per-pair arrays (pair (j, l) at
    /// `first(j) + l − range(j).start`).
    pub fn first(&self, j: usize) -> usize {
        self.start[j]
    }

    /// Where pair (j, l) sits in the per-pair arrays, if kept.
    pub fn index(&self, j: usize, l: usize) -> Option<usize> {
        (self.lo[j]..self.hi[j])
            .contains(&l)
            .then(|| self.start[j] + l - self.lo[j])
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn offsets(&self, axle_x: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len);
        for j in 0..self.lo.len() {
            out.extend(self.range(j).map(|l| axle_x[j] - axle_x[l]));
        }
        out
    }
}

/// One system of the compatibility solve: its axles and those whose forces it yields.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub axles: std::ops::Range<usize>,
    pub solved: std::ops::Range<usize>,
}

/// docs/model.md §5: (A_v + A_r + I/K_h) P̂ = −r̂ with r̂_j = e^{i k s_j} per unit complex
/// amplitude, for the axles of one window; the forces of its solved axles go to `force`.
pub(super) fn solve_window(
    coupling: &CMatrix,
    window: &Window,
    k_h: &[f64],
    axle_x: &[f64],
    k: f64,
    force: &mut [C],
) -> Result<(), InvalidInput> {
    let mut m = coupling.clone();
    for (j, kh) in k_h[window.axles.clone()].iter().enumerate() {
        m.add(j, j, C::new(1.0 / kh, 0.0));
    }
    let mut rhs = vec![
        axle_x[window.axles.clone()]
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
    let x = rhs.pop().unwrap_or_default();
    for j in window.solved.clone() {
        force[j] = x[j - window.axles.start];
    }
    Ok(())
}

/// The response of a passage to one unevenness harmonic, per unit complex amplitude cₙ = 1.
#[derive(Debug, Clone)]
pub struct HarmonicResponse {
    /// kₙ (rad/m) and Ωₙ = kₙ v (rad/s).
    pub wavenumber: f64,
    pub omega: f64,
    /// P̂_j: contact force of each axle (N per m of unevenness amplitude).
    pub force: Vec<C>,
    /// A_v(Ω) + A_r(Ω) of each window: the load-independent part of its compatibility matrix,
    /// kept so that other static loads (which change only K_h) re-solve without recomputing
    /// receptances.
    pub coupling: Vec<CMatrix>,
    /// Rail inertia over a gauge gap centred at ξ = s_j − s_l behind load l, per unit load at
    /// frequency Ωₙ, for the kept pairs: `gap_inertia_at_offsets[pairs.index(j, l)]`
    /// (docs/model.md §6, Eq. 6).
    pub gap_inertia_at_offsets: Vec<C>,
    /// The same on the whole ξ grid, kept when pair signals are to be synthesised (shared: the
    /// two rails' views of a two-rail set-up, and its r and c harmonics at one wavenumber, hold
    /// the same field).
    pub gap_inertia: Option<Arc<XiField>>,
}

/// Everything of a passage that does not depend on the profile's phases.
#[derive(Debug, Clone)]
pub struct PassageSetup {
    pub speed_mps: f64,
    pub axle_x_m: Vec<f64>,
    pub static_loads_n: Vec<f64>,
    pub gap_m: f64,
    /// The Ω = 0 (static moving load) gap inertia at the kept pairs' offsets and on the ξ grid.
    pub static_gap_inertia_at_offsets: Vec<C>,
    pub static_gap_inertia: Option<XiField>,
    pub harmonics: Vec<HarmonicResponse>,
    pub warnings: Vec<Warning>,
    pub solve: Solve,
    pub pairs: AxlePairs,
    pub windows: Vec<Window>,
}

/// The windows of a train: one system for all (full), or one per vehicle with the whole vehicles
/// within the reach (windowed).
fn windows(axle_x: &[f64], vehicle_axles: &[std::ops::Range<usize>], solve: Solve) -> Vec<Window> {
    let na = axle_x.len();
    match solve {
        Solve::Full => vec![Window {
            axles: 0..na,
            solved: 0..na,
        }],
        Solve::Windowed => {
            // Vehicle u is within reach of v if the closest axles of the two are (positions
            // decrease along the train).
            let near = |u: usize, v: usize| {
                let (a, b) = if u < v { (u, v) } else { (v, u) };
                axle_x[vehicle_axles[a].end - 1] - axle_x[vehicle_axles[b].start] <= TRAIN_REACH_M
            };
            (0..vehicle_axles.len())
                .map(|v| {
                    let mut a = v;
                    while a > 0 && near(a - 1, v) {
                        a -= 1;
                    }
                    let mut b = v;
                    while b + 1 < vehicle_axles.len() && near(b + 1, v) {
                        b += 1;
                    }
                    Window {
                        axles: vehicle_axles[a].start..vehicle_axles[b].end,
                        solved: vehicle_axles[v].clone(),
                    }
                })
                .collect()
        }
    }
}

fn span(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - x.iter().copied().fold(f64::INFINITY, f64::min)
}

/// What a set-up's systems share, whatever the model on top (one beam, or two rails): the axles
/// and their vehicles, the pairs kept, the windows, and the speed's warnings.
pub(super) struct Layout {
    pub axle_x: Vec<f64>,
    pub vehicle_axles: Vec<std::ops::Range<usize>>,
    pub vehicle_of: Vec<usize>,
    /// For each vehicle, the first vehicle of the train with the same definition (equal vehicles
    /// share one model).
    pub kind: Vec<usize>,
    pub pairs: AxlePairs,
    pub windows: Vec<Window>,
    /// ξ = s_j − s_l of the kept pairs, in pair order.
    pub offsets: Vec<f64>,
    pub warnings: Vec<Warning>,
}

/// One harmonic's load-independent pieces: per model given, the window couplings
/// A_v(Ω) + A_r(Ω), and the rail's gap inertia.
pub(super) struct HarmonicPieces {
    pub omega: f64,
    pub couplings: Vec<Vec<CMatrix>>,
    pub gap_inertia_at_offsets: Vec<C>,
    pub gap_inertia: XiField,
}

impl Layout {
    pub fn new(
        track: &Track,
        train: &Train,
        speed_mps: f64,
        solve: Solve,
    ) -> Result<Self, InvalidInput> {
        let warnings = check_speed(track, speed_mps)?;
        let single = train.vehicles.len() == 1;
        // The moving-frame fields are periodic in ξ with the grid's length: the offsets of the
        // pairs coupled must stay well inside half of it (docs/numerics.md).
        for (i, v) in train.vehicles.iter().enumerate() {
            let s = span(&v.def.axle_positions());
            if s > MAX_AXLE_SPAN_M {
                let field = if single {
                    "vehicle.axles".to_string()
                } else {
                    format!("train.vehicles[{i}].vehicle.axles")
                };
                return Err(InvalidInput::new(
                    field,
                    format!(
                        "span {s:.1} m, more than the {MAX_AXLE_SPAN_M} m one vehicle may have"
                    ),
                ));
            }
        }
        let axle_x = train.axle_positions();
        let na = axle_x.len();
        if solve == Solve::Full && span(&axle_x) > MAX_AXLE_SPAN_M {
            return Err(InvalidInput::new(
                "train",
                format!(
                    "span {:.1} m, more than the {MAX_AXLE_SPAN_M} m one system covers: solve it \
                     in windows",
                    span(&axle_x)
                ),
            ));
        }
        let vehicle_axles = train.vehicle_axles();
        let mut vehicle_of = vec![0; na];
        for (v, r) in vehicle_axles.iter().enumerate() {
            for j in r.clone() {
                vehicle_of[j] = v;
            }
        }
        let pairs = match solve {
            Solve::Full => AxlePairs::all(na),
            Solve::Windowed => AxlePairs::within(&axle_x, &vehicle_of, TRAIN_REACH_M),
        };
        let windows = windows(&axle_x, &vehicle_axles, solve);
        let kind = (0..train.vehicles.len())
            .map(|v| {
                (0..v)
                    .find(|&u| train.vehicles[u].def == train.vehicles[v].def)
                    .unwrap_or(v)
            })
            .collect();
        let offsets = pairs.offsets(&axle_x);
        Ok(Self {
            axle_x,
            vehicle_axles,
            vehicle_of,
            kind,
            pairs,
            windows,
            offsets,
            warnings,
        })
    }

    /// One model per distinct vehicle (`None` for a vehicle equal to an earlier one).
    pub fn models(
        &self,
        train: &Train,
        model: impl Fn(&LoadedVehicle) -> Result<VehicleModel, InvalidInput>,
    ) -> Result<Vec<Option<VehicleModel>>, InvalidInput> {
        train
            .vehicles
            .iter()
            .enumerate()
            .map(|(v, veh)| (self.kind[v] == v).then(|| model(veh)).transpose())
            .collect()
    }

    pub fn receptance<'t>(
        &self,
        track: &'t Track,
        speed_mps: f64,
        k_max: f64,
    ) -> MovingReceptance<'t> {
        MovingReceptance::new(
            track,
            speed_mps,
            SpectralGrid::PASSAGE,
            0.0,
            k_max * speed_mps,
        )
    }

    /// The Ω = 0 gap inertia at the kept pairs' offsets, and on the ξ grid when kept.
    pub fn static_inertia(
        &self,
        receptance: &MovingReceptance<'_>,
        gap_m: f64,
        keep_fields: bool,
    ) -> (Vec<C>, Option<XiField>) {
        let field = receptance.field(Quantity::GapInertia(gap_m), 0.0);
        let at = self.offsets.iter().map(|&x| field.at(x)).collect();
        (at, keep_fields.then_some(field))
    }

    /// The pieces of harmonic k for each model list (each list one model per distinct vehicle,
    /// as [`Self::models`] gives).
    pub fn harmonic(
        &self,
        receptance: &MovingReceptance<'_>,
        model_lists: &[&[Option<VehicleModel>]],
        k: f64,
        speed_mps: f64,
        gap_m: f64,
    ) -> Result<HarmonicPieces, InvalidInput> {
        let omega = k * speed_mps;
        let u = receptance.field(Quantity::Displacement, omega);
        let inertia = receptance.field(Quantity::GapInertia(gap_m), omega);
        let u_at: Vec<C> = self.offsets.iter().map(|&x| u.at(x)).collect();
        let mut couplings = Vec::with_capacity(model_lists.len());
        for models in model_lists {
            let mut a_v = Vec::with_capacity(models.len());
            for m in models.iter() {
                a_v.push(match m {
                    Some(m) => Some(m.receptance(omega).ok_or_else(|| {
                        InvalidInput::new(
                            "vehicle",
                            format!("the vehicle is singular at {omega:.3} rad/s"),
                        )
                    })?),
                    None => None,
                });
            }
            couplings.push(self.couplings(&a_v, &u_at));
        }
        Ok(HarmonicPieces {
            omega,
            couplings,
            gap_inertia_at_offsets: self.offsets.iter().map(|&x| inertia.at(x)).collect(),
            gap_inertia: inertia,
        })
    }

    /// A_v + A_r of each window: the vehicle receptance is block-diagonal (no vertical force in
    /// the couplings), the track's couples every kept pair.
    fn couplings(&self, a_v: &[Option<CMatrix>], u_at: &[C]) -> Vec<CMatrix> {
        self.windows
            .iter()
            .map(|w| {
                let mut c = CMatrix::zeros(w.axles.len());
                for j in w.axles.clone() {
                    let vj = self.vehicle_of[j];
                    let first = self.vehicle_axles[vj].start;
                    let av = a_v[self.kind[vj]].as_ref();
                    for l in w.axles.clone() {
                        let vehicle = match av {
                            Some(a) if self.vehicle_of[l] == vj => a.get(j - first, l - first),
                            _ => C::new(0.0, 0.0),
                        };
                        let track = self.pairs.index(j, l).map_or(C::new(0.0, 0.0), |i| u_at[i]);
                        c.set(j - w.axles.start, l - w.axles.start, vehicle + track);
                    }
                }
                c
            })
            .collect()
    }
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
        Self::for_train_with(
            track,
            &Train::single(vehicle.clone()),
            speed_mps,
            wavenumbers,
            gap_m,
            keep_fields,
            Solve::Full,
        )
    }

    /// The same for a train (in its own frame: running up, axles in running order), solved in one
    /// system when its span fits the grid and in windows otherwise.
    pub fn for_train(
        track: &Track,
        train: &Train,
        speed_mps: f64,
        wavenumbers: &[f64],
        gap_m: f64,
        keep_fields: bool,
    ) -> Result<Self, InvalidInput> {
        Self::for_train_with(
            track,
            train,
            speed_mps,
            wavenumbers,
            gap_m,
            keep_fields,
            Solve::for_train(train),
        )
    }

    /// The same with the solve chosen.
    pub fn for_train_with(
        track: &Track,
        train: &Train,
        speed_mps: f64,
        wavenumbers: &[f64],
        gap_m: f64,
        keep_fields: bool,
        solve: Solve,
    ) -> Result<Self, InvalidInput> {
        let layout = Layout::new(track, train, speed_mps, solve)?;
        let models = layout.models(train, |v| Ok(v.def.model()))?;
        let k_h = train.contact_stiffness();
        let k_max = wavenumbers.iter().copied().fold(0.0, f64::max);
        let receptance = layout.receptance(track, speed_mps, k_max);
        let (static_gap_inertia_at_offsets, static_gap_inertia) =
            layout.static_inertia(&receptance, gap_m, keep_fields);

        let harmonics: Result<Vec<HarmonicResponse>, InvalidInput> = wavenumbers
            .par_iter()
            .map(|&k| {
                let h = layout.harmonic(&receptance, &[&models], k, speed_mps, gap_m)?;
                let mut force = vec![C::new(0.0, 0.0); layout.axle_x.len()];
                let coupling = h.couplings.into_iter().next().unwrap_or_default();
                for (c, w) in coupling.iter().zip(&layout.windows) {
                    solve_window(c, w, &k_h, &layout.axle_x, k, &mut force)?;
                }
                Ok(HarmonicResponse {
                    wavenumber: k,
                    omega: h.omega,
                    force,
                    coupling,
                    gap_inertia_at_offsets: h.gap_inertia_at_offsets,
                    gap_inertia: keep_fields.then(|| Arc::new(h.gap_inertia)),
                })
            })
            .collect();
        Ok(Self {
            speed_mps,
            axle_x_m: layout.axle_x,
            static_loads_n: train.axle_loads(),
            gap_m,
            static_gap_inertia_at_offsets,
            static_gap_inertia,
            harmonics: harmonics?,
            warnings: layout.warnings,
            solve,
            pairs: layout.pairs,
            windows: layout.windows,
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
        self.with_train_loads(&Train::single(vehicle.clone()))
    }

    /// [`Self::with_loads`] for a train: the same axle layout with other static loads.
    pub fn with_train_loads(&self, train: &Train) -> Result<Self, InvalidInput> {
        if train.axle_positions() != self.axle_x_m {
            return Err(InvalidInput::new(
                "train",
                "has another axle layout than the set-up",
            ));
        }
        let k_h = train.contact_stiffness();
        let harmonics = self
            .harmonics
            .iter()
            .map(|h| {
                let mut force = vec![C::new(0.0, 0.0); self.axles()];
                for (c, w) in h.coupling.iter().zip(&self.windows) {
                    solve_window(c, w, &k_h, &self.axle_x_m, h.wavenumber, &mut force)?;
                }
                Ok(HarmonicResponse { force, ..h.clone() })
            })
            .collect::<Result<Vec<_>, InvalidInput>>()?;
        Ok(Self {
            static_loads_n: train.axle_loads(),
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

    /// This set-up for one profile's complex amplitudes with the harmonics of one wavenumber
    /// merged: each wavenumber's first harmonic carries P̂_j = Σ cₙ P̂ₙ,j over the harmonics at
    /// it, with amplitude 1. Every quantity of a passage (readings, signals, contact force) is
    /// Re Σ cₙ P̂ₙ,j times a kernel of kₙ alone (the gap inertia and the phase, the same for
    /// every harmonic at kₙ), so the folded set-up gives the same passage with one harmonic per
    /// distinct wavenumber: a two-rail view, whose r and c harmonics share a class's grid
    /// (docs/model.md §9), then synthesises signals at a lumped set-up's cost. Wavenumbers are
    /// matched exactly (they are the same list's numbers or none). The folded set-up is that
    /// profile's alone: it keeps no couplings to re-solve for other loads.
    pub fn folded(mut self, phasors: &[C]) -> (Self, Vec<C>) {
        let mut first: HashMap<u64, usize> = HashMap::with_capacity(self.harmonics.len());
        let mut kept: Vec<HarmonicResponse> = Vec::with_capacity(self.harmonics.len());
        for (mut h, &c) in std::mem::take(&mut self.harmonics).into_iter().zip(phasors) {
            match first.get(&h.wavenumber.to_bits()) {
                Some(&i) => {
                    for (f, g) in kept[i].force.iter_mut().zip(&h.force) {
                        *f += c * g;
                    }
                }
                None => {
                    first.insert(h.wavenumber.to_bits(), kept.len());
                    for f in h.force.iter_mut() {
                        *f *= c;
                    }
                    h.coupling = Vec::new();
                    kept.push(h);
                }
            }
        }
        let ones = vec![C::new(1.0, 0.0); kept.len()];
        self.harmonics = kept;
        (self, ones)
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
    use crate::vehicle::{Vehicle, moving_mass};

    #[test]
    fn refuses_an_axle_layout_longer_than_the_grid_resolves() {
        let mut def = moving_mass(1500.0, 100_000.0);
        let mut far = def.axles[0].clone();
        far.x_m = -60.0;
        def.axles.push(far);
        let v = LoadedVehicle::new(def.check().unwrap());
        let e = PassageSetup::new(&Track::paper(), &v, 20.0, &[1.0], 0.25, false).unwrap_err();
        assert_eq!(e.field, "vehicle.axles");
        // A train of such vehicles names the vehicle.
        let w = LoadedVehicle::new(Vehicle::preset("freight-wagon").unwrap());
        let train = Train::new(vec![(w, 0.0), (v, 5.0)], Default::default()).unwrap();
        let e = PassageSetup::for_train(&Track::paper(), &train, 20.0, &[1.0], 0.25, false)
            .unwrap_err();
        assert_eq!(e.field, "train.vehicles[1].vehicle.axles");
        let ok = LoadedVehicle::new(Vehicle::preset("alfa-pendular").unwrap());
        assert!(PassageSetup::new(&Track::paper(), &ok, 20.0, &[1.0], 0.25, false).is_ok());
    }
}
