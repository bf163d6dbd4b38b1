//! The time-domain engine (docs/model.md §11 "Numerics"): a train of multibody vehicles over the
//! discretely supported track, stepped with Newmark's average acceleration.
//!
//! The track is a window of bays that moves with the train a whole bay at a time (its matrices
//! are the same at every position, so they are factorised once). Each step:
//! 1. the track's and every vehicle's predicted state without contact forces (one banded solve,
//!    one small dense product per vehicle);
//! 2. the contact forces from the compatibility at every wheel, the wheels' rail displacement
//!    through the contact points' receptance: the track's Newmark matrix's inverse columns, which
//!    are those of one reference bay shifted (the window is periodic); Newton on the Hertz law,
//!    vehicle after vehicle (Gauss–Seidel between vehicles, which the rail couples only weakly);
//! 3. the final state: the predicted one plus the contact forces' responses.
//!
//! The vehicles' equations are written about their static equilibrium, M ẍ + C ẋ + K x =
//! B (Q − P); the rail's about the unloaded track, M ü + C u̇ + K u = Σ N(x_j)ᵀ P_j; the compression
//! of wheel j is δ_j = Z_j + x_j − w(x_j) − r(x_j), Z_j fixed by the static start.
//!
//! **Contacts.** At a lumped site (both rails on one beam) each axle is one contact. At a two-rail
//! site (docs/model.md §9) each wheel is one: contact 2j + r is axle j's wheel on rail r (0 left,
//! 1 right, in the run's frame), each rail a half-track of its own. A half-track's matrices are
//! half the lumped track's, so a rail's state solves the lumped equations under twice its wheels'
//! forces, and its pair signal is half the lumped signal of that state (half the rail's inertia,
//! half the support force). The two rails share one factorisation and one set of influence
//! columns; a wheel's rail displacement does not feel the other rail (the half-tracks are
//! independent). Each vehicle then moves in bounce and in roll (its §9 roll model in per-axle
//! form): wheel r of axle j is at z_j ± y_j, and it sees r(x) ± c(x)/2.

use num_complex::Complex64 as C;

use super::banded::{Banded, Cholesky};
use super::contact::{ContactLaw, Spring, solve_block};
use super::dense;
use super::track::{DiscreteTrack, Mesh, shape};
use crate::InvalidInput;
use crate::flat::Flat;
use crate::linalg::CMatrix;
use crate::site::{Rails, Site};
use crate::train::Train;
use crate::unevenness::{Harmonic, Profile};
use crate::vehicle::VehicleModel;

/// The beam the window holds ahead of the leading axle and behind the last (m). The static
/// deflection decays as e^{−βx} with β⁻¹ ≈ 1 m on the default track, so the window's ends are at
/// rest to about 1e-5 of the deflection under a wheel. What matters is the bay that joins the
/// window at rest beside a deflected free end as it shifts: with 8 m, that kink (0.3 µm over one
/// element) rang through the rail and put 300 N into a pair's signal as it entered the window
/// (readings moved by 0.6 N only); with 12 m it is below 5 N.
pub const WINDOW_MARGIN_M: f64 = 12.0;
/// The travel before the first output during which the start's transient decays (m); at least
/// [`RUN_IN_S`] of time.
pub const RUN_IN_M: f64 = 6.0;
pub const RUN_IN_S: f64 = 0.15;
/// The default beam elements per sleeper bay: 0.1 m at the usual 0.6 m.
pub const ELEMENTS_PER_BAY: usize = 6;
/// How long the rail rolls in alone under the wheels' steady forces before the vehicles start
/// (s): its moving deflection settles within it (docs/model.md §11 "The start").
pub const PRE_ROLL_S: f64 = 0.05;
/// The default longest time step (s).
pub const MAX_STEP_S: f64 = 2.5e-4;
/// Time steps across the shortest flat of a run, at least (docs/model.md §12).
pub const STEPS_PER_FLAT: f64 = 16.0;
/// How far past a flat's centre its strike is looked for (m): the wheel leaves the flat at L/2
/// and, at speed, flies before it lands.
pub const STRIKE_REACH_M: f64 = 0.25;

/// How the engine steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineOptions {
    pub contact: ContactLaw,
    pub elements_per_bay: usize,
    pub max_step_s: f64,
    /// Newmark's γ (β = (γ + ½)²/4): ½ is the average acceleration; the default
    /// [`NEWMARK_GAMMA`] damps the mesh's highest modes, which a contact moving over the
    /// elements would otherwise pump.
    pub gamma: f64,
    /// Run a long train as overlapping chunks of vehicles ([`super::chunks`]; on by default).
    pub chunks: bool,
}

/// The default Newmark γ (docs/model.md §11 "Numerics").
pub const NEWMARK_GAMMA: f64 = 0.55;

impl Default for EngineOptions {
    fn default() -> Self {
        Self {
            contact: ContactLaw::Hertz,
            elements_per_bay: ELEMENTS_PER_BAY,
            max_step_s: MAX_STEP_S,
            gamma: NEWMARK_GAMMA,
            chunks: true,
        }
    }
}

/// A record's samples: sample i is at t0 + i·dt (t = 0 when the leading axle is at x = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    pub t0_s: f64,
    pub dt_s: f64,
    pub samples: usize,
}

/// A run: the train (its own frame, running up), the site (in that frame), what to output.
#[derive(Debug, Clone)]
pub struct Run<'a> {
    pub track: &'a DiscreteTrack,
    pub train: &'a Train,
    pub speed_mps: f64,
    pub profile: &'a Profile,
    pub site: &'a Site,
    /// The pair signals' samples, if wanted.
    pub record: Option<Record>,
    /// Where each axle's contact force is wanted (m, in the frame, ascending).
    pub force_x_m: &'a [f64],
    /// Keep every step's contact forces (for checks of the engine).
    pub history: bool,
    /// The vehicles' steady state to start from: per harmonic of `profile` (at a two-rail site
    /// its vertical harmonics, then its cross-level ones), every contact's dynamic force as a
    /// complex amplitude at t = 0 (c_n P̂_n,j of the frequency–wavenumber engine, docs/model.md
    /// §5). `None`: the quasi-static track's steady state (lumped sites only).
    pub start_forces: Option<&'a [Vec<C>]>,
    /// Wheel flats: (contact, flat); the flat's relief adds to that wheel's separation.
    pub flats: &'a [(usize, Flat)],
    pub options: EngineOptions,
}

/// One strike of a flat: the largest contact force from the flat's leading edge to
/// [`STRIKE_REACH_M`] past its centre, and where the contact point was then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strike {
    /// Index into [`Run::flats`].
    pub flat: usize,
    pub contact: usize,
    /// The contact point at which the flat's centre touched the rail (frame, m).
    pub centre_x_m: f64,
    /// The contact point at the force's peak (frame, m).
    pub x_m: f64,
    pub peak_n: f64,
}

/// What a run gives, per contact (module docs: an axle at a lumped site, a wheel at a two-rail
/// one).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutput {
    /// reading[contact][pair] (N): its rail's pair signal when the wheel stands at the pair's
    /// centre.
    pub readings_n: Vec<Vec<f64>>,
    /// signal[rail · pairs + pair][sample] (N), empty without a record.
    pub signals_n: Vec<Vec<f64>>,
    /// force[contact][i] when its axle stands at `force_x_m[i]` (N).
    pub contact_force_n: Vec<Vec<f64>>,
    /// The smallest and largest force of each contact over the run (N).
    pub force_range_n: Vec<(f64, f64)>,
    pub step_s: f64,
    pub steps: usize,
    /// Every step's time and contact forces, when asked for.
    pub history: Option<(Vec<f64>, Vec<Vec<f64>>)>,
    /// Every flat's strikes after the run-in, in time order.
    pub strikes: Vec<Strike>,
}

impl Run<'_> {
    /// Runs the passage whole (`Run::run`, in [`super::chunks`], runs a long train in chunks of
    /// it); `span` (s), if given, is the time its outputs need in place of
    /// what the site, the force grid and the record ask (the record is covered either way).
    pub(super) fn run_span(&self, span: Option<(f64, f64)>) -> Result<RunOutput, InvalidInput> {
        let plan = Plan::new(self, span)?;
        let mut state = State::new(self, &plan)?;
        let mut out = Outputs::new(self, &plan);
        out.record_step(self, &plan, &state, 0);
        for n in 1..=plan.steps {
            state.step(self, &plan)?;
            out.record_step(self, &plan, &state, n);
        }
        Ok(out.finish(&plan))
    }
}

/// The time grid and the window's size.
struct Plan {
    dt: f64,
    scheme: Newmark,
    t_start: f64,
    steps: usize,
    /// Steps per record sample, and the step of sample 0.
    sample_every: usize,
    sample_first: usize,
    /// Each contact's axle position in the train (m, ≤ 0).
    wheel_x: Vec<f64>,
    /// Rails: 1 at a lumped site (contact = axle), 2 at a two-rail one (contact 2j + r).
    rails: usize,
    bays: usize,
    /// The end of the run-in (s): strikes are collected after it.
    t_settled: f64,
}

impl Plan {
    fn new(run: &Run, span: Option<(f64, f64)>) -> Result<Self, InvalidInput> {
        let v = run.speed_mps;
        if !(v.is_finite() && v > 0.0) {
            return Err(InvalidInput::new(
                "speed_mps",
                "must be above 0 for the time-domain engine",
            ));
        }
        let o = run.options;
        if o.elements_per_bay == 0 || o.elements_per_bay > 40 {
            return Err(InvalidInput::new("elements_per_bay", "must be 1 to 40"));
        }
        if !(0.5..=0.75).contains(&o.gamma) {
            return Err(InvalidInput::new("gamma", "must be 0.5 to 0.75"));
        }
        if !(o.max_step_s > 0.0 && o.max_step_s <= 0.01) {
            return Err(InvalidInput::new(
                "max_step_s",
                "must be above 0 and at most 0.01 s",
            ));
        }
        let axle_x = run.train.axle_positions();
        let s_last = axle_x.last().copied().unwrap_or(0.0);
        let rails = if run.site.rails == Rails::Both { 2 } else { 1 };
        let wheel_x: Vec<f64> = axle_x
            .iter()
            .flat_map(|&s| std::iter::repeat_n(s, rails))
            .collect();
        if rails == 2 && run.start_forces.is_none() {
            return Err(InvalidInput::new(
                "start_forces",
                "a two-rail run starts from the frequency–wavenumber engine's forces",
            ));
        }
        // The times every output needs: readings, the contact force's grid, the record.
        let (mut t_lo, mut t_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut cover = |x: f64| {
            t_lo = t_lo.min((x - 0.0) / v);
            t_hi = t_hi.max((x - s_last) / v);
        };
        match span {
            Some((lo, hi)) => (t_lo, t_hi) = (lo, hi),
            None => {
                for &x in run.site.pair_x_m.iter().chain(run.force_x_m) {
                    cover(x);
                }
            }
        }
        if let Some(r) = run.record {
            t_lo = t_lo.min(r.t0_s);
            t_hi = t_hi.max(r.t0_s + r.dt_s * r.samples.saturating_sub(1) as f64);
        }
        let h = run.track.spacing_m / o.elements_per_bay as f64;
        let mut dt = o.max_step_s.min(h / (4.0 * v));
        for (j, f) in run.flats {
            if *j >= wheel_x.len() {
                return Err(InvalidInput::new(
                    "flats",
                    format!(
                        "contact {} is not one of the run's {} contacts",
                        j + 1,
                        wheel_x.len()
                    ),
                ));
            }
            dt = dt.min(f.length_m / (STEPS_PER_FLAT * v));
        }
        let run_in = (RUN_IN_M / v).max(RUN_IN_S);
        let (sample_every, t_start, sample_first) = match run.record {
            Some(r) => {
                let m = (r.dt_s / dt).ceil().max(1.0);
                dt = r.dt_s / m;
                let k = ((r.t0_s - (t_lo - run_in)) / dt).ceil().max(0.0);
                (m as usize, r.t0_s - k * dt, k as usize)
            }
            None => (usize::MAX, t_lo - run_in, 0),
        };
        let steps = ((t_hi - t_start) / dt).ceil() as usize + 1;
        if steps > 20_000_000 {
            return Err(InvalidInput::new(
                "speed_mps",
                format!("the run would take {steps} time steps: too slow for this engine"),
            ));
        }
        let span = -s_last;
        let bays = ((span + 2.0 * WINDOW_MARGIN_M) / run.track.spacing_m).ceil() as usize + 2;
        Ok(Self {
            dt,
            scheme: Newmark::new(dt, o.gamma),
            t_start,
            steps,
            sample_every,
            sample_first,
            wheel_x,
            rails,
            bays,
            t_settled: t_start + run_in,
        })
    }

    fn time(&self, n: usize) -> f64 {
        self.t_start + n as f64 * self.dt
    }
}

/// Newmark's coefficients for γ and β = (γ + ½)²/4 (average acceleration at γ = ½; above it,
/// the scheme damps the highest frequencies, docs/model.md §11 "Numerics"):
/// K_eff = K + a0 M + a1 C; R = M (a0 u + a2 u̇ + a3 ü) + C (a1 u + a4 u̇ + a5 ü).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Newmark {
    dt: f64,
    gamma: f64,
    beta: f64,
    a0: f64,
    a1: f64,
    a2: f64,
    a3: f64,
    a4: f64,
    a5: f64,
}

impl Newmark {
    fn new(dt: f64, gamma: f64) -> Self {
        let beta = 0.25 * (gamma + 0.5).powi(2);
        Self {
            dt,
            gamma,
            beta,
            a0: 1.0 / (beta * dt * dt),
            a1: gamma / (beta * dt),
            a2: 1.0 / (beta * dt),
            a3: 0.5 / beta - 1.0,
            a4: gamma / beta - 1.0,
            a5: dt * (0.5 * gamma / beta - 1.0),
        }
    }

    /// The new acceleration and velocity from the new displacement.
    fn update(&self, u_new: f64, u: &mut f64, v: &mut f64, a: &mut f64) {
        let acc = self.a0 * (u_new - *u) - self.a2 * *v - self.a3 * *a;
        *v += self.dt * ((1.0 - self.gamma) * *a + self.gamma * acc);
        *a = acc;
        *u = u_new;
    }
}

/// The contact point of a wheel in the window: its element's unknowns and shape values.
#[derive(Debug, Clone, Copy)]
struct Point {
    /// The two nodes' first unknowns (w; θ follows) in the whole state (its rail's block).
    nodes: [usize; 2],
    /// Window node index of the first node.
    node: usize,
    /// The rail (0 at a lumped site) and the first unknown of its block.
    rail: usize,
    base: usize,
    shape: [f64; 4],
}

/// The track window: its mesh, matrices, factor, state and the reference bay's inverse columns.
/// The state holds one block of unknowns per rail (module docs, "Contacts").
struct Window {
    mesh: Mesh,
    mass: Banded,
    damping: Sparse,
    factor: Cholesky,
    /// The first sleeper's index (sleeper b is at site.start_m + b d).
    first_sleeper: i64,
    origin_m: f64,
    /// Rails, and the lumped load per unit wheel force on a rail (1 lumped, 2 a half-track).
    rails: usize,
    scale: f64,
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    influence: Influence,
    /// The static stiffness's factor, for the start.
    static_factor: Option<Cholesky>,
}

/// Columns of the Newmark matrix's inverse for the unknowns of one reference bay's nodes, kept
/// over the unknowns where they are not negligible.
struct Influence {
    ref_bay: usize,
    /// First and one-past-last unknown kept (for the reference bay's nodes).
    lo: usize,
    hi: usize,
    /// columns[2 o + t][i − lo]: node o of the bay, unknown t (0 w, 1 θ).
    columns: Vec<Vec<f64>>,
}

impl Window {
    fn new(run: &Run, plan: &Plan, x_last: f64) -> Result<Self, InvalidInput> {
        let mesh = Mesh::new(run.track.clone(), plan.bays, run.options.elements_per_bay);
        let m = mesh.matrices();
        let nm = plan.scheme;
        let keff = m
            .stiffness
            .combined(1.0, &m.mass, nm.a0)
            .combined(1.0, &m.damping, nm.a1);
        let factor = keff.cholesky().ok_or_else(|| {
            InvalidInput::new(
                "track",
                "the discrete track's matrix is not positive definite",
            )
        })?;
        let d = run.track.spacing_m;
        let first_sleeper = ((x_last - WINDOW_MARGIN_M - run.site.start_m) / d).floor() as i64;
        let influence = Influence::new(&mesh, &factor);
        let n = mesh.dofs * plan.rails;
        let mut w = Self {
            origin_m: run.site.start_m + first_sleeper as f64 * d,
            mass: m.mass.clone(),
            damping: Sparse::from(&m.damping),
            factor,
            first_sleeper,
            rails: plan.rails,
            scale: plan.rails as f64,
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            influence,
            mesh,
            static_factor: None,
        };
        w.static_factor = Some(m.stiffness.cholesky().ok_or_else(|| {
            InvalidInput::new("track", "the discrete track has no static stiffness")
        })?);
        Ok(w)
    }

    /// The rail in its static deflection under `forces` at the contacts' positions `xs` (frame,
    /// m; contact c on rail c mod rails).
    fn deflect(&mut self, xs: &[f64], forces: &[f64]) {
        let Some(factor) = &self.static_factor else {
            return;
        };
        let mut rhs = vec![0.0; self.u.len()];
        for (c, (&x, &f)) in xs.iter().zip(forces).enumerate() {
            add_point(&mut rhs, &self.point(x, c % self.rails), self.scale * f);
        }
        for block in rhs.chunks_mut(self.mesh.dofs) {
            factor.solve(block);
        }
        self.u = rhs;
    }

    /// The rail's static flexibility between the wheels at `xs` (frame, m; all on one rail of
    /// a lumped track): F[j][l], the static deflection at x_j per unit load at x_l (row-major).
    fn static_flexibility(&self, xs: &[f64]) -> Vec<f64> {
        let na = xs.len();
        let mut f = vec![0.0; na * na];
        let Some(factor) = &self.static_factor else {
            return f;
        };
        let points: Vec<Point> = xs.iter().map(|&x| self.point(x, 0)).collect();
        for (l, p) in points.iter().enumerate() {
            let mut g = vec![0.0; self.mesh.dofs];
            add_point(&mut g, p, 1.0);
            factor.solve(&mut g);
            for (j, q) in points.iter().enumerate() {
                f[j * na + l] = self.displacement(q, &g);
            }
        }
        f
    }

    /// The contact point at x (frame, m) on `rail`, which must lie in the window.
    fn point(&self, x: f64, rail: usize) -> Point {
        let mesh = &self.mesh;
        let h = mesh.h;
        let last = mesh.nodes() - 2;
        let e = (((x - self.origin_m) / h).floor().max(0.0) as usize).min(last);
        let xi = ((x - self.origin_m - e as f64 * h) / h).clamp(0.0, 1.0);
        let base = rail * mesh.dofs;
        Point {
            nodes: [base + mesh.node_dof(e), base + mesh.node_dof(e + 1)],
            node: e,
            rail,
            base,
            shape: shape(xi, h),
        }
    }

    /// w at a point.
    fn displacement(&self, p: &Point, u: &[f64]) -> f64 {
        let [a, b] = p.nodes;
        p.shape[0] * u[a] + p.shape[1] * u[a + 1] + p.shape[2] * u[b] + p.shape[3] * u[b + 1]
    }

    /// Shifts the window one bay forward: the rear bay leaves, a bay at rest joins at the front.
    fn shift(&mut self) {
        let bd = self.mesh.bay_dofs;
        let n = self.mesh.dofs;
        for x in [&mut self.u, &mut self.v, &mut self.a] {
            for block in x.chunks_mut(n) {
                block.copy_within(bd.., 0);
                block[n - bd..].fill(0.0);
            }
        }
        self.first_sleeper += 1;
        self.origin_m += self.mesh.track.spacing_m;
    }

    /// The predicted displacement without contact forces: K_eff⁻¹ (M y + C z), rail by rail.
    /// Into `r` (reused from step to step; `y` and `z` are scratch).
    fn predict(&self, nm: &Newmark, [r, y, z]: &mut [Vec<f64>; 3]) {
        let n = self.u.len();
        for x in [&mut *r, &mut *y, &mut *z] {
            x.resize(n, 0.0);
        }
        for i in 0..n {
            let (u, v, a) = (self.u[i], self.v[i], self.a[i]);
            y[i] = nm.a0 * u + nm.a2 * v + nm.a3 * a;
            z[i] = nm.a1 * u + nm.a4 * v + nm.a5 * a;
            r[i] = 0.0;
        }
        let m = self.mesh.dofs;
        for ((r, y), z) in r.chunks_mut(m).zip(y.chunks(m)).zip(z.chunks(m)) {
            self.mass.mul_add(y, r);
            self.damping.mul_add(z, r);
            self.factor.solve(r);
        }
    }

    /// The four columns a unit load at `p` combines: each shape function's weight, the column
    /// (node offset in its bay and unknown) and the shift of the reference bay's unknowns to the
    /// node's bay.
    fn parts(&self, p: &Point) -> [(f64, usize, isize); 4] {
        let (per_bay, bd) = (self.mesh.per_bay, self.mesh.bay_dofs as isize);
        let ref_bay = self.influence.ref_bay as isize;
        std::array::from_fn(|a| {
            let g = p.node + a / 2;
            let (bay, o) = (g / per_bay, g % per_bay);
            (p.shape[a], 2 * o + a % 2, (bay as isize - ref_bay) * bd)
        })
    }

    /// G: the rail displacement at `at` per unit wheel force at `load` within one step (0 on
    /// the other rail).
    fn flexibility(&self, at: &Point, load: &Point) -> f64 {
        if at.rail != load.rail {
            return 0.0;
        }
        let inf = &self.influence;
        let [a, b] = at.nodes;
        let dofs = [a, a + 1, b, b + 1];
        let mut g = 0.0;
        for (w, col, shift) in self.parts(load) {
            let column = &inf.columns[col];
            for (s, &d) in at.shape.iter().zip(&dofs) {
                let k = (d - at.base) as isize - shift - inf.lo as isize;
                if k >= 0 && (k as usize) < column.len() {
                    g += w * s * column[k as usize];
                }
            }
        }
        self.scale * g
    }

    /// u += the window's response to a wheel force at `p`.
    fn add_response(&self, u: &mut [f64], p: &Point, force: f64) {
        let inf = &self.influence;
        let u = &mut u[p.base..p.base + self.mesh.dofs];
        for (w, col, shift) in self.parts(p) {
            let column = &inf.columns[col];
            let first = inf.lo as isize + shift;
            let (skip, start) = if first < 0 {
                ((-first) as usize, 0)
            } else {
                (0, first as usize)
            };
            if skip >= column.len() || start >= u.len() {
                continue;
            }
            let c = w * self.scale * force;
            for (x, &v) in u[start..].iter_mut().zip(&column[skip..]) {
                *x += c * v;
            }
        }
    }

    /// How far a unit load's response reaches along the track (m).
    fn reach_m(&self) -> f64 {
        let inf = &self.influence;
        let bays = (inf.hi - inf.lo) as f64 / self.mesh.bay_dofs as f64;
        (0.5 * bays + 1.0) * self.mesh.track.spacing_m
    }
}

impl Influence {
    fn new(mesh: &Mesh, factor: &Cholesky) -> Self {
        let ref_bay = mesh.bays / 2;
        let n = mesh.dofs;
        let mut full = Vec::with_capacity(2 * mesh.per_bay);
        for o in 0..mesh.per_bay {
            for t in 0..2 {
                let mut e = vec![0.0; n];
                e[mesh.node_dof(ref_bay * mesh.per_bay + o) + t] = 1.0;
                factor.solve(&mut e);
                full.push(e);
            }
        }
        // Keep whole bays where any column exceeds 1e-10 of its largest value.
        let big: Vec<f64> = full
            .iter()
            .map(|c| c.iter().fold(0.0f64, |m, x| m.max(x.abs())))
            .collect();
        let keep = |i: usize| full.iter().zip(&big).any(|(c, b)| c[i].abs() > 1e-10 * b);
        let bd = mesh.bay_dofs;
        let first = (0..n).find(|&i| keep(i)).unwrap_or(0);
        let last = (0..n).rev().find(|&i| keep(i)).unwrap_or(n - 1);
        let lo = (first / bd) * bd;
        let hi = ((last / bd + 1) * bd).min(n);
        Self {
            ref_bay,
            lo,
            hi,
            columns: full.iter().map(|c| c[lo..hi].to_vec()).collect(),
        }
    }
}

/// Adds P·N(x)ᵀ at a point to a load vector.
fn add_point(f: &mut [f64], p: &Point, load: f64) {
    let [a, b] = p.nodes;
    f[a] += p.shape[0] * load;
    f[a + 1] += p.shape[1] * load;
    f[b] += p.shape[2] * load;
    f[b + 1] += p.shape[3] * load;
}

/// A symmetric sparse matrix in compressed rows, from a banded one's non-zero entries.
struct Sparse {
    start: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Sparse {
    fn from(b: &Banded) -> Self {
        let n = b.size();
        let p = b.half_bandwidth();
        let (mut start, mut cols, mut vals) = (Vec::with_capacity(n + 1), Vec::new(), Vec::new());
        for i in 0..n {
            start.push(cols.len());
            for j in i.saturating_sub(p)..(i + p + 1).min(n) {
                let v = b.get(i, j);
                if v != 0.0 {
                    cols.push(j);
                    vals.push(v);
                }
            }
        }
        start.push(cols.len());
        Self { start, cols, vals }
    }

    fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (i, out) in y.iter_mut().enumerate() {
            let (a, b) = (self.start[i], self.start[i + 1]);
            *out += self.cols[a..b]
                .iter()
                .zip(&self.vals[a..b])
                .map(|(&j, &v)| v * x[j])
                .sum::<f64>();
        }
    }
}

/// One vehicle in time: its Newmark matrices and state (deviations from static equilibrium).
struct VehicleState {
    model: VehicleModel,
    keff_inv: Vec<f64>,
    /// The run's contacts this vehicle holds.
    contacts: std::ops::Range<usize>,
    /// Per contact of the vehicle, the unknowns its wheel moves with and their weights: the
    /// wheelset's (lumped), or its bounce ± its roll (two rails).
    map: Vec<Vec<(usize, f64)>>,
    x: Vec<f64>,
    xd: Vec<f64>,
    xdd: Vec<f64>,
}

impl VehicleState {
    /// `model` in bounce, and at a two-rail site (`roll`) its roll model in per-axle form.
    fn new(
        model: VehicleModel,
        roll: Option<VehicleModel>,
        contacts: std::ops::Range<usize>,
        nm: &Newmark,
    ) -> Option<Self> {
        let (model, map) = match roll {
            None => {
                let map = model.axle_dof.iter().map(|&d| vec![(d, 1.0)]).collect();
                (model, map)
            }
            Some(roll) => {
                let map = model
                    .axle_dof
                    .iter()
                    .zip(&roll.axle_dof)
                    .flat_map(|(&b, &r)| {
                        let r = r + model.dofs();
                        [vec![(b, 1.0), (r, 1.0)], vec![(b, 1.0), (r, -1.0)]]
                    })
                    .collect();
                (combined(&model, &roll), map)
            }
        };
        let n = model.dofs();
        let mut keff = model.stiffness.clone();
        for i in 0..n {
            for j in 0..n {
                keff[i * n + j] += nm.a1 * model.damping[i * n + j];
            }
            keff[i * n + i] += nm.a0 * model.mass[i];
        }
        let keff_inv = dense::inverse(&keff, n)?;
        Some(Self {
            model,
            keff_inv,
            contacts,
            map,
            x: vec![0.0; n],
            xd: vec![0.0; n],
            xdd: vec![0.0; n],
        })
    }

    /// The generalised downward force of wheel forces `down` (per contact of the vehicle).
    fn generalised(&self, down: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; self.model.dofs()];
        for (m, &f) in self.map.iter().zip(down) {
            for &(d, c) in m {
                g[d] += c * f;
            }
        }
        g
    }

    /// The vehicle's steady state over the profile on a quasi-static track: per harmonic the
    /// §5 compatibility (A_v(Ω) + F + 1/K_h) P̂ = −r̂ with the rail's static flexibility F between
    /// this vehicle's wheels in place of the moving receptance, then every unknown's response
    /// X = −K_v(Ω)⁻¹ B P̂, summed over the harmonics at the start. The start of a run: the
    /// bodies' slow, lightly damped modes (a two-axle wagon's bounce at 1.5 Hz has 4 % of
    /// critical damping) would otherwise need many seconds of run-in, and at those frequencies the
    /// track is quasi-static; what the start leaves out (the track's own dynamics) is a fast
    /// transient that decays in the run-in. `flex` is F + diag(1/K_h) (n_a × n_a, row-major),
    /// `x0` the wheels' positions (frame), `time` the run's start; with the frequency–wavenumber
    /// engine's forces given, those are the P̂ (and F, `x0` are not used).
    /// Returns the wheels' dynamic contact forces P − Q at the start.
    fn steady_start(&mut self, start: Start, x0: &[f64], v: f64, flex: &[f64]) -> Vec<f64> {
        let n = self.model.dofs();
        let nc = self.map.len();
        let mut dynamic = vec![0.0; nc];
        for (k, h) in start.harmonics.iter().enumerate() {
            let omega = h.wavenumber_rad_m * v;
            let kv = self.model.dynamic_stiffness(omega);
            let Some(cols) = kv.inverse_columns(&self.model.axle_dof) else {
                continue;
            };
            let p: Vec<C> = match start.forces {
                // The engine's forces at t = 0, turned to the run's start.
                Some(f) => {
                    let turn = C::from_polar(1.0, omega * start.time);
                    self.contacts.clone().map(|j| f[k][j] * turn).collect()
                }
                None => {
                    let mut m = CMatrix::zeros(nc);
                    for j in 0..nc {
                        for l in 0..nc {
                            m.set(j, l, cols[l][self.model.axle_dof[j]] + flex[j * nc + l]);
                        }
                    }
                    // r̂_j at the start: the wheel's r(x0 + v t') = Re r̂ e^{iΩ t'}.
                    let rhs: Vec<C> = x0
                        .iter()
                        .map(|&x| {
                            -C::from_polar(h.amplitude_m, h.wavenumber_rad_m * x + h.phase_rad)
                        })
                        .collect();
                    let mut sol = vec![rhs];
                    if m.solve_columns(&mut sol).is_none() {
                        continue;
                    }
                    sol.swap_remove(0)
                }
            };
            for (d, q) in dynamic.iter_mut().zip(&p) {
                *d += q.re;
            }
            // X = K_v⁻¹ B (−P̂): downward force −P̂ on each wheel, through its unknowns.
            let mut g = vec![C::new(0.0, 0.0); self.model.axle_dof.len()];
            for (m, q) in self.map.iter().zip(&p) {
                for &(d, c) in m {
                    if let Some(i) = self.model.axle_dof.iter().position(|&a| a == d) {
                        g[i] -= c * q;
                    }
                }
            }
            for i in 0..n {
                let x: C = cols.iter().zip(&g).map(|(col, gi)| col[i] * gi).sum();
                self.x[i] += x.re;
                self.xd[i] += (C::new(0.0, omega) * x).re;
            }
        }
        // ẍ from the equation of motion with the contact forces at their start values.
        let minus: Vec<f64> = dynamic.iter().map(|d| -d).collect();
        let g = self.generalised(&minus);
        for i in 0..n {
            let mut f = g[i];
            for j in 0..n {
                f -= self.model.stiffness[i * n + j] * self.x[j]
                    + self.model.damping[i * n + j] * self.xd[j];
            }
            self.xdd[i] = f / self.model.mass[i];
        }
        dynamic
    }

    /// The predicted state without the contact forces' change from static, into `out`.
    fn predict(&self, nm: &Newmark, scratch: &mut Vec<f64>, out: &mut Vec<f64>) {
        let n = self.model.dofs();
        scratch.clear();
        scratch.resize(n, 0.0);
        for (i, r) in scratch.iter_mut().enumerate() {
            *r +=
                self.model.mass[i] * (nm.a0 * self.x[i] + nm.a2 * self.xd[i] + nm.a3 * self.xdd[i]);
            for j in 0..n {
                *r += self.model.damping[i * n + j]
                    * (nm.a1 * self.x[j] + nm.a4 * self.xd[j] + nm.a5 * self.xdd[j]);
            }
        }
        out.clear();
        out.resize(n, 0.0);
        dense::mul(&self.keff_inv, scratch, out);
    }

    /// Wheel j's displacement in the state `x`.
    fn wheel(&self, j: usize, x: &[f64]) -> f64 {
        self.map[j].iter().map(|&(d, c)| c * x[d]).sum()
    }

    /// H[j][l]: wheel j's displacement per unit downward force on wheel l in one step.
    fn wheel_flexibility(&self, j: usize, l: usize) -> f64 {
        let n = self.model.dofs();
        let mut h = 0.0;
        for &(a, ca) in &self.map[j] {
            for &(b, cb) in &self.map[l] {
                h += ca * cb * self.keff_inv[a * n + b];
            }
        }
        h
    }

    /// The new state from the prediction and the wheels' forces (Q − P, downward).
    fn advance(&mut self, pred: &[f64], down_force: &[f64], nm: &Newmark) {
        let n = self.model.dofs();
        let g = self.generalised(down_force);
        for i in 0..n {
            let mut x = pred[i];
            for (j, &gj) in g.iter().enumerate() {
                if gj != 0.0 {
                    x += self.keff_inv[i * n + j] * gj;
                }
            }
            nm.update(x, &mut self.x[i], &mut self.xd[i], &mut self.xdd[i]);
        }
    }
}

/// Bounce and roll as one model: the two block-diagonal, roll's unknowns after bounce's.
fn combined(bounce: &VehicleModel, roll: &VehicleModel) -> VehicleModel {
    let (nb, nr) = (bounce.dofs(), roll.dofs());
    let n = nb + nr;
    let block = |a: &[f64], b: &[f64]| {
        let mut m = vec![0.0; n * n];
        for i in 0..nb {
            m[i * n..i * n + nb].copy_from_slice(&a[i * nb..(i + 1) * nb]);
        }
        for i in 0..nr {
            m[(nb + i) * n + nb..(nb + i) * n + n].copy_from_slice(&b[i * nr..(i + 1) * nr]);
        }
        m
    };
    VehicleModel {
        mass: bounce.mass.iter().chain(&roll.mass).copied().collect(),
        stiffness: block(&bounce.stiffness, &roll.stiffness),
        damping: block(&bounce.damping, &roll.damping),
        axle_dof: bounce
            .axle_dof
            .iter()
            .copied()
            .chain(roll.axle_dof.iter().map(|d| d + nb))
            .collect(),
    }
}

/// Where a vehicle's steady start comes from: the harmonics (the profile's vertical ones, then at
/// a two-rail site its cross-level ones) and, if given, the frequency–wavenumber engine's contact
/// forces at t = 0; `time` is the run's start.
#[derive(Clone, Copy)]
struct Start<'a> {
    harmonics: &'a [Harmonic],
    forces: Option<&'a [Vec<C>]>,
    time: f64,
}

/// The profile on a fine grid, for the wheels' r(x) by cubic interpolation.
struct ProfileGrid {
    x0: f64,
    dx: f64,
    r: Vec<f64>,
}

impl ProfileGrid {
    const STEP_M: f64 = 0.01;

    fn new(harmonics: &[Harmonic], lo: f64, hi: f64) -> Self {
        let dx = Self::STEP_M;
        let x0 = lo - 2.0 * dx;
        let n = ((hi - lo) / dx).ceil() as usize + 5;
        let mut r = vec![0.0; n];
        for h in harmonics {
            let mut z = C::from_polar(h.amplitude_m, h.wavenumber_rad_m * x0 + h.phase_rad);
            let rot = C::from_polar(1.0, h.wavenumber_rad_m * dx);
            for out in r.iter_mut() {
                *out += z.re;
                z *= rot;
            }
        }
        Self { x0, dx, r }
    }

    fn at(&self, x: f64) -> f64 {
        let u = (x - self.x0) / self.dx;
        let i = (u.floor() as usize).clamp(1, self.r.len() - 3);
        let t = u - i as f64;
        let (p0, p1, p2, p3) = (self.r[i - 1], self.r[i], self.r[i + 1], self.r[i + 2]);
        let w0 = -t * (t - 1.0) * (t - 2.0) / 6.0;
        let w1 = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0;
        let w2 = -(t + 1.0) * t * (t - 2.0) / 2.0;
        let w3 = (t + 1.0) * t * (t - 1.0) / 6.0;
        p0 * w0 + p1 * w1 + p2 * w2 + p3 * w3
    }
}

/// The whole state of a run.
struct State {
    n: usize,
    window: Window,
    vehicles: Vec<VehicleState>,
    springs: Vec<Spring>,
    loads: Vec<f64>,
    /// Z_j: the wheel's static position less its deviation's origin (m).
    offset: Vec<f64>,
    forces: Vec<f64>,
    profile: ProfileGrid,
    /// The cross level c(x) at a two-rail site: rail 0 sees r + c/2, rail 1 r − c/2.
    cross_level: Option<ProfileGrid>,
    /// Each contact's flats.
    flats: Vec<Vec<Flat>>,
    /// The track's predicted displacement and two scratch vectors, kept from step to step.
    buffers: [Vec<f64>; 3],
    /// Per step, reused: each vehicle's prediction, the contact points, the free compressions.
    preds: Vec<Vec<f64>>,
    scratch: Vec<f64>,
    points: Vec<Point>,
    free: Vec<f64>,
}

impl State {
    fn new(run: &Run, plan: &Plan) -> Result<Self, InvalidInput> {
        let v = run.speed_mps;
        let t0 = plan.time(0);
        // The rail rolls in alone first, under the wheels' steady forces (the pre-roll).
        let pre = (PRE_ROLL_S / plan.dt).ceil() as usize;
        let t_pre = t0 - pre as f64 * plan.dt;
        let x_last = v * t_pre + plan.wheel_x.last().copied().unwrap_or(0.0);
        let mut window = Window::new(run, plan, x_last)?;
        let two = plan.rails == 2;
        // Per contact: the static load and the tangent contact stiffness there.
        let (loads, stiff): (Vec<f64>, Vec<f64>) = if two {
            run.train
                .vehicles
                .iter()
                .flat_map(|veh| {
                    veh.wheel_loads_n
                        .iter()
                        .zip(veh.wheel_contact_stiffness())
                        .flat_map(|(q, k)| [(q[0], k[0]), (q[1], k[1])])
                })
                .unzip()
        } else {
            (run.train.axle_loads(), run.train.contact_stiffness())
        };
        let springs: Vec<Spring> = loads
            .iter()
            .zip(&stiff)
            .map(|(&q, &k)| Spring::new(run.options.contact, q, k))
            .collect();
        let x_end = v * plan.time(plan.steps) + 1.0;
        let profile = ProfileGrid::new(&run.profile.harmonics, x_last - 1.0, x_end);
        let cross_level =
            two.then(|| ProfileGrid::new(&run.profile.cross_level, x_last - 1.0, x_end));
        let harmonics: Vec<Harmonic> = if two {
            run.profile
                .harmonics
                .iter()
                .chain(&run.profile.cross_level)
                .copied()
                .collect()
        } else {
            run.profile.harmonics.clone()
        };
        let xs: Vec<f64> = plan.wheel_x.iter().map(|&s| v * t0 + s).collect();
        let mut vehicles = Vec::with_capacity(run.train.vehicles.len());
        let mut dynamic = Vec::with_capacity(loads.len());
        for (veh, axles) in run.train.vehicles.iter().zip(run.train.vehicle_axles()) {
            let roll = if two {
                Some(veh.def.roll_model()?)
            } else {
                None
            };
            let contacts = axles.start * plan.rails..axles.end * plan.rails;
            let mut s = VehicleState::new(veh.def.model(), roll, contacts.clone(), &plan.scheme)
                .ok_or_else(|| {
                    InvalidInput::new("vehicle", "the vehicle's Newmark matrix is singular")
                })?;
            let x0: Vec<f64> = contacts.clone().map(|c| xs[c]).collect();
            let mut flex = if run.start_forces.is_none() {
                window.static_flexibility(&x0)
            } else {
                Vec::new()
            };
            let na = x0.len();
            if !flex.is_empty() {
                for (k, j) in contacts.clone().enumerate() {
                    flex[k * na + k] += 1.0 / stiff[j];
                }
            }
            let start = Start {
                harmonics: &harmonics,
                forces: run.start_forces,
                time: t0,
            };
            dynamic.extend(s.steady_start(start, &x0, v, &flex));
            vehicles.push(s);
        }
        let forces: Vec<f64> = loads.iter().zip(&dynamic).map(|(q, d)| q + d).collect();
        // The wheels' steady forces in time: the frequency–wavenumber engine's, or the start's.
        let steady = |t: f64| -> Vec<f64> {
            match run.start_forces {
                Some(f) => {
                    let mut p = loads.clone();
                    for (row, h) in f.iter().zip(&harmonics) {
                        let turn = C::from_polar(1.0, h.wavenumber_rad_m * v * t);
                        for (pc, z) in p.iter_mut().zip(row) {
                            *pc += (z * turn).re;
                        }
                    }
                    p
                }
                None => forces.clone(),
            }
        };
        let at = |t: f64| -> Vec<f64> { plan.wheel_x.iter().map(|&s| v * t + s).collect() };
        window.deflect(&at(t_pre), &steady(t_pre));
        let mut buffers: [Vec<f64>; 3] = Default::default();
        for n in 1..=pre {
            let t = t_pre + n as f64 * plan.dt;
            while window.origin_m + plan.bays as f64 * run.track.spacing_m < v * t + WINDOW_MARGIN_M
            {
                window.shift();
            }
            window.predict(&plan.scheme, &mut buffers);
            for (c, (x, p)) in at(t).into_iter().zip(steady(t)).enumerate() {
                let point = window.point(x, c % plan.rails);
                window.add_response(&mut buffers[0], &point, p);
            }
            window.advance(&buffers[0], &plan.scheme);
        }
        let mut flats = vec![Vec::new(); loads.len()];
        for &(j, f) in run.flats {
            flats[j].push(f);
        }
        let preds = vehicles.iter().map(|s| vec![0.0; s.model.dofs()]).collect();
        let mut state = Self {
            n: 0,
            window,
            vehicles,
            springs,
            forces,
            loads,
            offset: Vec::new(),
            profile,
            cross_level,
            flats,
            buffers,
            preds,
            scratch: Vec::new(),
            points: Vec::new(),
            free: Vec::new(),
        };
        // Z_j such that each wheel's compression at the start is that of its start force, with
        // the rail as it rolled in and the vehicle in its steady state: the wheel then stands at
        // the rail's moving mean deflection (deeper than the static one at speed), not at the
        // static one, from which the bodies' slow bounce would carry the difference through the
        // run.
        let mut offset = Vec::with_capacity(xs.len());
        for veh in &state.vehicles {
            for (jl, c) in veh.contacts.clone().enumerate() {
                let x = xs[c];
                let w = state
                    .window
                    .displacement(&state.window.point(x, c % plan.rails), &state.window.u);
                offset.push(
                    state.springs[c].compression(state.forces[c]) - veh.wheel(jl, &veh.x)
                        + w
                        + state.unevenness(c, x)
                        + state.relief(c, x),
                );
            }
        }
        state.offset = offset;
        Ok(state)
    }

    /// The unevenness wheel c meets at x: r(x), ± c(x)/2 at a two-rail site.
    fn unevenness(&self, c: usize, x: f64) -> f64 {
        let r = self.profile.at(x);
        match &self.cross_level {
            Some(cl) if c.is_multiple_of(2) => r + 0.5 * cl.at(x),
            Some(cl) => r - 0.5 * cl.at(x),
            None => r,
        }
    }

    fn step(&mut self, run: &Run, plan: &Plan) -> Result<(), InvalidInput> {
        self.n += 1;
        let v = run.speed_mps;
        let t = plan.time(self.n);
        let lead = v * t;
        let front = lead + WINDOW_MARGIN_M;
        while self.window.origin_m + plan.bays as f64 * run.track.spacing_m < front {
            self.window.shift();
        }
        let mut buffers = std::mem::take(&mut self.buffers);
        self.window.predict(&plan.scheme, &mut buffers);
        for (s, pred) in self.vehicles.iter().zip(self.preds.iter_mut()) {
            s.predict(&plan.scheme, &mut self.scratch, pred);
        }
        let mut points = std::mem::take(&mut self.points);
        points.clear();
        points.extend(
            plan.wheel_x
                .iter()
                .enumerate()
                .map(|(c, &s)| self.window.point(lead + s, c % plan.rails)),
        );

        // δ*_j: the compression with every contact force at zero and the vehicles' static Q.
        let mut free = std::mem::take(&mut self.free);
        free.clear();
        free.resize(points.len(), 0.0);
        for (veh, pred) in self.vehicles.iter().zip(&self.preds) {
            for (jl, j) in veh.contacts.clone().enumerate() {
                let mut xw = veh.wheel(jl, pred);
                for (ll, l) in veh.contacts.clone().enumerate() {
                    xw += veh.wheel_flexibility(jl, ll) * self.loads[l];
                }
                let w = self.window.displacement(&points[j], &buffers[0]);
                let x = lead + plan.wheel_x[j];
                free[j] = self.offset[j] + xw - w - self.unevenness(j, x) - self.relief(j, x);
            }
        }
        self.solve_contacts(&points, &free)?;
        // The final state.
        for (p, &f) in points.iter().zip(&self.forces) {
            self.window.add_response(&mut buffers[0], p, f);
        }
        self.window.advance(&buffers[0], &plan.scheme);
        self.buffers = buffers;
        self.points = points;
        self.free = free;
        let mut down = std::mem::take(&mut self.scratch);
        for (veh, pred) in self.vehicles.iter_mut().zip(&self.preds) {
            down.clear();
            down.extend(veh.contacts.clone().map(|l| self.loads[l] - self.forces[l]));
            veh.advance(pred, &down, &plan.scheme);
        }
        self.scratch = down;
        Ok(())
    }

    /// Wheel j's tread relief at contact point x: its deepest flat there.
    fn relief(&self, j: usize, x: f64) -> f64 {
        self.flats[j].iter().fold(0.0, |r, f| r.max(f.relief_m(x)))
    }

    /// The contact forces of every wheel: Newton per vehicle, Gauss–Seidel between vehicles.
    /// Each vehicle's flexibility (its own one-step flexibility plus the rail's between its
    /// wheels) and its wheels' coupling to other vehicles' wheels through the rail are computed
    /// once per step; a wheel couples only to the wheels whose unit responses reach its element
    /// (wheels are in running order, so those are its neighbours in the list).
    fn solve_contacts(&mut self, points: &[Point], free: &[f64]) -> Result<(), InvalidInput> {
        let na = points.len();
        let reach = self.window.reach_m();
        let h = self.window.mesh.h;
        // Wheels are in running order: node indices fall along the list.
        let reaches =
            |l: usize, j: usize| (points[l].node as f64 - points[j].node as f64).abs() * h <= reach;
        let window = &self.window;
        let blocks: Vec<ContactBlock> = self
            .vehicles
            .iter()
            .map(|veh| {
                let axles = veh.contacts.clone();
                let nv = axles.len();
                let mut flex = vec![0.0; nv * nv];
                let mut cross = vec![Vec::new(); nv];
                for (jl, j) in axles.clone().enumerate() {
                    for (ll, l) in axles.clone().enumerate() {
                        flex[jl * nv + ll] = veh.wheel_flexibility(jl, ll)
                            + window.flexibility(&points[j], &points[l]);
                    }
                    let ahead = (0..axles.start).rev().take_while(|&l| reaches(l, j));
                    let behind = (axles.end..na).take_while(|&l| reaches(l, j));
                    for l in ahead.chain(behind) {
                        let g = window.flexibility(&points[j], &points[l]);
                        if g != 0.0 {
                            cross[jl].push((l, g));
                        }
                    }
                }
                (flex, cross)
            })
            .collect();
        let coupled = blocks.iter().any(|(_, c)| c.iter().any(|w| !w.is_empty()));
        for sweep in 0..50 {
            let mut change: f64 = 0.0;
            for (veh, (flex, cross)) in self.vehicles.iter().zip(&blocks) {
                let axles = veh.contacts.clone();
                let c: Vec<f64> = cross
                    .iter()
                    .map(|w| w.iter().map(|&(l, g)| g * self.forces[l]).sum())
                    .collect();
                let mut p: Vec<f64> = self.forces[axles.clone()].to_vec();
                solve_block(
                    &self.springs[axles.clone()],
                    &free[axles.clone()],
                    flex,
                    &c,
                    &mut p,
                )
                .ok_or_else(|| {
                    InvalidInput::new("contact", "the contact forces did not converge")
                })?;
                for (k, j) in axles.enumerate() {
                    change = change.max((p[k] - self.forces[j]).abs());
                    self.forces[j] = p[k];
                }
            }
            if !coupled || (sweep > 0 && change <= 1e-6) {
                return Ok(());
            }
        }
        Err(InvalidInput::new(
            "contact",
            "the contact forces of neighbouring vehicles did not converge",
        ))
    }
}

impl Window {
    fn advance(&mut self, u: &[f64], nm: &Newmark) {
        for (i, &x) in u.iter().enumerate() {
            nm.update(x, &mut self.u[i], &mut self.v[i], &mut self.a[i]);
        }
    }

    /// A pair's signal on `rail`: the load between its sections less the rail's inertia there
    /// and any support force there (docs/model.md §6 on the real track: no support is added
    /// back). `wheels` are every contact's (x, force); contact c is on rail c mod rails. A
    /// half-track's signal is half the lumped signal of its state under twice its wheels' forces
    /// (module docs, "Contacts").
    fn pair_signal(&self, rail: usize, xp: f64, half_gap: f64, wheels: &[(f64, f64)]) -> f64 {
        let (xa, xb) = (xp - half_gap, xp + half_gap);
        let mut s: f64 = wheels
            .iter()
            .skip(rail)
            .step_by(self.rails)
            .filter(|(x, _)| (x - xp).abs() < half_gap)
            .map(|(_, p)| self.scale * p)
            .sum();
        let base = rail * self.mesh.dofs;
        let mesh = &self.mesh;
        let h = mesh.h;
        let end = self.origin_m + mesh.bays as f64 * mesh.track.spacing_m;
        let (lo, hi) = (xa.max(self.origin_m), xb.min(end));
        if lo >= hi {
            return s / self.scale;
        }
        // ∫ m_r ü dx, three Gauss points per element piece (exact for the cubic field).
        let gauss = [
            (-0.774_596_669_241_483_4, 5.0 / 9.0),
            (0.0, 8.0 / 9.0),
            (0.774_596_669_241_483_4, 5.0 / 9.0),
        ];
        let mut x = lo;
        let mut inertia = 0.0;
        while x < hi - 1e-12 {
            let e = ((x - self.origin_m) / h + 1e-9).floor();
            let e_end = (self.origin_m + (e + 1.0) * h).min(hi);
            let (mid, half) = (0.5 * (x + e_end), 0.5 * (e_end - x));
            for (g, wgt) in gauss {
                let p = self.point(mid + g * half, rail);
                inertia += wgt * half * self.displacement(&p, &self.a);
            }
            x = e_end;
        }
        s -= mesh.track.rail_mass * inertia;
        // Supports inside the gap (none in a crib): the pad's (or first link's) force.
        let d = mesh.track.spacing_m;
        let first = ((lo - self.origin_m) / d).ceil() as usize;
        let mut b = first;
        while self.origin_m + b as f64 * d < hi && b <= mesh.bays {
            s -= self.support_force(base, b);
            b += 1;
        }
        s / self.scale
    }

    /// The force the rail puts into support b's first link (N, downward), in the lumped state
    /// whose block starts at `base`.
    fn support_force(&self, base: usize, b: usize) -> f64 {
        let mesh = &self.mesh;
        let rail = base + mesh.node_dof(b * mesh.per_bay);
        let link = mesh.track.links[0];
        let (w, wd) = (self.u[rail], self.v[rail]);
        let (l, ld) = if mesh.track.support_dofs() > 0 {
            let i = base + mesh.support_dof(b, 0);
            (self.u[i], self.v[i])
        } else {
            (0.0, 0.0)
        };
        let seat = mesh.track.rail_seat_mass_kg * self.a[rail];
        link.stiffness_n_per_m * (w - l) + link.damping_ns_per_m * (wd - ld) + seat
    }
}

/// One vehicle's contact system in a step: its n×n flexibility (row-major) and, per wheel, the
/// other vehicles' wheels that load its rail, with their flexibility.
type ContactBlock = (Vec<f64>, Vec<Vec<(usize, f64)>>);

/// What a run collects as it steps.
struct Outputs {
    readings: Vec<Vec<f64>>,
    signals: Vec<Vec<f64>>,
    forces: Vec<Vec<f64>>,
    range: Vec<(f64, f64)>,
    /// The previous step's time, pair signals and contact forces (for interpolation).
    prev: Option<(f64, Vec<f64>, Vec<f64>)>,
    next_pair: Vec<usize>,
    next_force: Vec<usize>,
    history: Option<(Vec<f64>, Vec<Vec<f64>>)>,
    strikes: Vec<Strike>,
    /// Per step, reused: every contact's (x, force), and the signals' spare buffer.
    wheels: Vec<(f64, f64)>,
    spare: Vec<f64>,
}

impl Outputs {
    fn new(run: &Run, plan: &Plan) -> Self {
        let nc = plan.wheel_x.len();
        let np = run.site.pairs();
        Self {
            readings: vec![vec![f64::NAN; np]; nc],
            signals: match run.record {
                Some(r) => vec![vec![0.0; r.samples]; np * plan.rails],
                None => Vec::new(),
            },
            forces: vec![vec![f64::NAN; run.force_x_m.len()]; nc],
            range: vec![(f64::INFINITY, f64::NEG_INFINITY); nc],
            prev: None,
            next_pair: vec![0; nc],
            next_force: vec![0; nc],
            history: run.history.then(|| (Vec::new(), vec![Vec::new(); nc])),
            strikes: Vec::new(),
            wheels: Vec::with_capacity(nc),
            spare: Vec::new(),
        }
    }

    /// Follows each flat's strike: from its leading edge to [`STRIKE_REACH_M`] past its centre,
    /// the largest force; a strike whose leading edge passed before the run-in's end is left out.
    fn record_strikes(&mut self, run: &Run, plan: &Plan, state: &State, t: f64) {
        if t < plan.t_settled {
            return;
        }
        let v = run.speed_mps;
        for (i, &(j, f)) in run.flats.iter().enumerate() {
            let x = v * t + plan.wheel_x[j];
            let xi = f.offset_m(x);
            if xi < -0.5 * f.length_m || xi > STRIKE_REACH_M {
                continue;
            }
            let centre = x - xi;
            let edge_t = (centre - 0.5 * f.length_m - plan.wheel_x[j]) / v;
            if edge_t < plan.t_settled {
                continue;
            }
            let p = state.forces[j];
            let open = self
                .strikes
                .iter_mut()
                .rev()
                .find(|s| s.flat == i && (s.centre_x_m - centre).abs() < 1e-6);
            match open {
                Some(s) if p > s.peak_n => {
                    s.peak_n = p;
                    s.x_m = x;
                }
                Some(_) => {}
                None => self.strikes.push(Strike {
                    flat: i,
                    contact: j,
                    centre_x_m: centre,
                    x_m: x,
                    peak_n: p,
                }),
            }
        }
    }

    fn record_step(&mut self, run: &Run, plan: &Plan, state: &State, n: usize) {
        let t = plan.time(n);
        let v = run.speed_mps;
        self.record_strikes(run, plan, state, t);
        let half = 0.5 * run.site.gap_m;
        let np = run.site.pairs();
        let mut wheels = std::mem::take(&mut self.wheels);
        wheels.clear();
        wheels.extend(
            plan.wheel_x
                .iter()
                .zip(&state.forces)
                .map(|(&s, &p)| (v * t + s, p)),
        );
        // Signal rail·pairs + q: rail's pair q.
        let mut sig_now = std::mem::take(&mut self.spare);
        sig_now.clear();
        for rail in 0..plan.rails {
            for &xp in &run.site.pair_x_m {
                sig_now.push(state.window.pair_signal(rail, xp, half, &wheels));
            }
        }
        if n >= plan.sample_first
            && (n - plan.sample_first).is_multiple_of(plan.sample_every.max(1))
        {
            let i = (n - plan.sample_first) / plan.sample_every.max(1);
            for (p, s) in sig_now.iter().enumerate() {
                if let Some(out) = self.signals.get_mut(p).and_then(|o| o.get_mut(i)) {
                    *out = *s;
                }
            }
        }
        for (j, &(_, p)) in wheels.iter().enumerate() {
            let r = &mut self.range[j];
            *r = (r.0.min(p), r.1.max(p));
        }
        if let Some((times, hist)) = self.history.as_mut() {
            times.push(t);
            for (h, &(_, p)) in hist.iter_mut().zip(&wheels) {
                h.push(p);
            }
        }
        if let Some((t_prev, sig, forces)) = &self.prev {
            let t_prev = *t_prev;
            for (j, &s) in plan.wheel_x.iter().enumerate() {
                let rail = j % plan.rails;
                // Readings: the instant the wheel stands at each pair's centre.
                while let Some(&xp) = run.site.pair_x_m.get(self.next_pair[j]) {
                    let tc = (xp - s) / v;
                    if tc > t {
                        break;
                    }
                    let q = self.next_pair[j];
                    let k = rail * np + q;
                    let f = ((tc - t_prev) / (t - t_prev)).clamp(0.0, 1.0);
                    self.readings[j][q] = sig[k] + f * (sig_now[k] - sig[k]);
                    self.next_pair[j] += 1;
                }
                while let Some(&x) = run.force_x_m.get(self.next_force[j]) {
                    let tc = (x - s) / v;
                    if tc > t {
                        break;
                    }
                    let i = self.next_force[j];
                    let f = ((tc - t_prev) / (t - t_prev)).clamp(0.0, 1.0);
                    self.forces[j][i] = forces[j] + f * (state.forces[j] - forces[j]);
                    self.next_force[j] += 1;
                }
            }
        }
        self.prev = match self.prev.take() {
            Some((_, old, mut forces)) => {
                self.spare = old;
                forces.clear();
                forces.extend_from_slice(&state.forces);
                Some((t, sig_now, forces))
            }
            None => Some((t, sig_now, state.forces.clone())),
        };
        self.wheels = wheels;
    }

    fn finish(self, plan: &Plan) -> RunOutput {
        RunOutput {
            readings_n: self.readings,
            signals_n: self.signals,
            contact_force_n: self.forces,
            force_range_n: self.range,
            step_s: plan.dt,
            steps: plan.steps,
            history: self.history,
            strikes: self.strikes,
        }
    }
}
