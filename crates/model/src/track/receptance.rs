//! The moving-frame receptances U(ξ; Ω, v) and V(ξ; Ω, v) (docs/model.md §1): wavenumber
//! integrals of H(k, Ω + kv), evaluated with the trapezoidal rule on a grid anchored at the
//! wavenumber k* = −Ω/v where the frequency seen at a fixed point of the track changes sign (the
//! ballast's hysteresis jumps there; the node takes the mean of both sides). On that grid the
//! fixed-point frequency is ω_m = m v Δk for every Ω, so the substructure stiffness Z(ω) is
//! tabulated once per (track, speed) and shared by all the harmonics of a passage and all the
//! profiles of a calibration.

use std::f64::consts::PI;
use std::sync::Arc;

use num_complex::Complex64 as C;
use rustfft::{Fft, FftPlanner};

use super::{Track, sign};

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
/// two sides at the load (docs/model.md §1).
fn shear_step(xi: f64, a: f64) -> f64 {
    -0.5 * sign(xi) * (-a * xi.abs()).exp()
}

/// The moving-frame receptances of one track at one speed (docs/model.md §1):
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
