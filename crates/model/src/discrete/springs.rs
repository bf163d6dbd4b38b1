//! The static deflection of an infinite Euler–Bernoulli beam on identical discrete elastic
//! supports (springs every `d`), under one point load: the transfer-matrix solution, an
//! independent (non-finite-element) check of the discretely supported track model.
//!
//! # Conventions
//!
//! `x` runs to the right, the deflection `w` and the load are positive **downwards**. The beam
//! obeys `EI w'''' = q(x)` between supports, `q` the downward load per metre. The state vector is
//! `s = (w, θ, M, V)` with `θ = w'`, `M = −EI w''`, `V = −EI w''' = M'`, so that `V' = −q`:
//!
//! * field transfer over a free span `L` (the exact cubic):
//!   `w₁ = w + θL − ML²/(2EI) − VL³/(6EI)`, `θ₁ = θ − ML/EI − VL²/(2EI)`, `M₁ = M + VL`, `V₁ = V`;
//! * a spring of stiffness `k` pushes up with `k w`, a downward distributed load `−k w δ(x − x_n)`:
//!   `V⁺ = V⁻ + k w` (point matrix `S = I + k e₄e₁ᵀ`);
//! * the downward point load `P`: `V⁺ = V⁻ − P`.
//!
//! Internally every quantity is made dimensionless with a length `ℓ = min(d, 1/β)`,
//! `β = (k/(4EI d))^¼` (`w/ℓ`, `θ`, `Mℓ/EI`, `Vℓ²/EI`), which keeps the eigenvectors well
//! balanced both for closely spaced soft supports and for stiff ones.
//!
//! # Derivation
//!
//! Let `s_n` be the state just right of the spring at `x = n d`. Over an unloaded bay
//! `s_{n+1} = T s_n` with `T = S F(d)`. `det T = 1` and the problem is reversible, so the
//! characteristic polynomial is palindromic, `λ⁴ − c₁λ³ + c₂λ² − c₁λ + 1`, with `c₁ = tr T` and `c₂`
//! the sum of the principal 2×2 minors; with `z = λ + 1/λ` it becomes `z² − c₁z + c₂ − 2 = 0`,
//! and each root `z` gives a reciprocal pair from `λ² − zλ + 1 = 0` (complex in general, solved
//! with the small complex type below; eigenvectors are a non-zero column of `adj(T − λI)`).
//! With the load at `x₀ ∈ [0, d)`: to the right `s_n = Σ a_j λ_j^{n−1} φ_j` (`n ≥ 1`, `|λ_j| < 1`),
//! to the left `s_n = Σ b_j μ_j^n ψ_j` (`n ≤ 0`, `|μ_j| > 1`, decaying towards −∞). At the load the
//! state from the left, `F(x₀) s₀`, and from the right, `F(x₀ − d) S⁻¹ s₁`, share `w, θ, M` and
//! differ by `−P` in `V`: a 4×4 complex system for `a₁, a₂, b₁, b₂`. `w(x)` then follows by the
//! field transfer from the nearest support to its left (or from the load). The modes come in
//! conjugate pairs, so the result is real; its imaginary part (round-off) is dropped.
//!
//! Invalid input (`ei`, `k_support` or `d` not finite and positive, a non-finite load or offset)
//! gives NaN for every point; a non-finite `x` gives NaN there. An offset outside `[0, d)` is
//! reduced by the periodicity of the supports. Exactly coincident eigenvalue pairs (a measure-zero
//! set of parameters) would make the eigenvectors degenerate and also yield NaN.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A minimal complex number.
#[derive(Debug, Clone, Copy, PartialEq)]
struct C {
    re: f64,
    im: f64,
}

const ZERO: C = C { re: 0.0, im: 0.0 };
const ONE: C = C { re: 1.0, im: 0.0 };

impl C {
    fn real(re: f64) -> Self {
        C { re, im: 0.0 }
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    /// Principal square root.
    fn sqrt(self) -> Self {
        let r = self.abs();
        if r == 0.0 {
            return ZERO;
        }
        let a = ((r + self.re.abs()) / 2.0).sqrt();
        let b = self.im.abs() / (2.0 * a);
        if self.re >= 0.0 {
            C {
                re: a,
                im: b.copysign(self.im),
            }
        } else {
            C {
                re: b,
                im: a.copysign(self.im),
            }
        }
    }
    /// `self^n` for a real (integer-valued) exponent, by the polar form.
    fn powf(self, n: f64) -> Self {
        if n == 0.0 {
            return ONE;
        }
        let mag = (n * self.abs().ln()).exp();
        if mag == 0.0 {
            return ZERO;
        }
        let arg = n * self.im.atan2(self.re);
        C {
            re: mag * arg.cos(),
            im: mag * arg.sin(),
        }
    }
}

impl Add for C {
    type Output = C;
    fn add(self, o: C) -> C {
        C {
            re: self.re + o.re,
            im: self.im + o.im,
        }
    }
}
impl Sub for C {
    type Output = C;
    fn sub(self, o: C) -> C {
        C {
            re: self.re - o.re,
            im: self.im - o.im,
        }
    }
}
impl Mul for C {
    type Output = C;
    fn mul(self, o: C) -> C {
        C {
            re: self.re * o.re - self.im * o.im,
            im: self.re * o.im + self.im * o.re,
        }
    }
}
impl Div for C {
    type Output = C;
    fn div(self, o: C) -> C {
        // Smith's algorithm, robust against overflow.
        if o.re.abs() >= o.im.abs() {
            let r = o.im / o.re;
            let den = o.re + o.im * r;
            C {
                re: (self.re + self.im * r) / den,
                im: (self.im - self.re * r) / den,
            }
        } else {
            let r = o.re / o.im;
            let den = o.re * r + o.im;
            C {
                re: (self.re * r + self.im) / den,
                im: (self.im * r - self.re) / den,
            }
        }
    }
}
impl Neg for C {
    type Output = C;
    fn neg(self) -> C {
        C {
            re: -self.re,
            im: -self.im,
        }
    }
}

type M4 = [[f64; 4]; 4];
type V4 = [C; 4];

/// Field transfer over a free span of dimensionless length `l`.
fn field(l: f64) -> M4 {
    [
        [1.0, l, -l * l / 2.0, -l * l * l / 6.0],
        [0.0, 1.0, -l, -l * l / 2.0],
        [0.0, 0.0, 1.0, l],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// Point transfer at a spring of dimensionless stiffness `kappa` (`V⁺ = V⁻ + κ w`).
fn spring(kappa: f64) -> M4 {
    let mut s = [[0.0; 4]; 4];
    for (i, row) in s.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    s[3][0] = kappa;
    s
}

fn mat_mul(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn apply(a: &M4, v: &V4) -> V4 {
    let mut out = [ZERO; 4];
    for (o, row) in out.iter_mut().zip(a) {
        *o = row
            .iter()
            .zip(v)
            .fold(ZERO, |acc, (&m, &x)| acc + C::real(m) * x);
    }
    out
}

/// The roots of `z² − b z + c = 0`, computed without cancellation.
fn quadratic(b: C, c: C) -> (C, C) {
    let sq = (b * b - C::real(4.0) * c).sqrt();
    let (p, m) = (b + sq, b - sq);
    let q = if p.abs() >= m.abs() { p } else { m } * C::real(0.5);
    if q.abs() == 0.0 {
        return (ZERO, ZERO);
    }
    (q, c / q)
}

/// The four eigenvalues of the bay matrix as two reciprocal pairs `(small, large)`,
/// `|small| ≤ 1 ≤ |large|`.
fn eigenvalue_pairs(t: &M4) -> [(C, C); 2] {
    let c1 = (0..4).map(|i| t[i][i]).sum::<f64>();
    let mut c2 = 0.0;
    for i in 0..4 {
        for j in (i + 1)..4 {
            c2 += t[i][i] * t[j][j] - t[i][j] * t[j][i];
        }
    }
    let (z1, z2) = quadratic(C::real(c1), C::real(c2 - 2.0));
    [z1, z2].map(|z| {
        // λ² − zλ + 1 = 0: the larger root first, the smaller as its reciprocal.
        let (big, _) = quadratic(z, ONE);
        let big = if big.abs() < 1.0 { ONE / big } else { big };
        (ONE / big, big)
    })
}

/// Determinant of the 3×3 minor of `a` without row `r` and column `c`.
fn minor3(a: &[[C; 4]; 4], r: usize, c: usize) -> C {
    let rows: Vec<usize> = (0..4).filter(|&i| i != r).collect();
    let cols: Vec<usize> = (0..4).filter(|&j| j != c).collect();
    let m = |i: usize, j: usize| a[rows[i]][cols[j]];
    m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1))
        - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
        + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0))
}

/// A null vector of `T − λI`: the largest column of its adjugate, scaled to a unit largest entry.
fn eigenvector(t: &M4, lambda: C) -> V4 {
    let mut a = [[ZERO; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            a[i][j] = C::real(t[i][j]) - if i == j { lambda } else { ZERO };
        }
    }
    let mut best = [ZERO; 4];
    let mut best_norm = -1.0;
    for r in 0..4 {
        // Cofactors of row r form column r of adj(A), a null vector when rank A = 3.
        let v: V4 = std::array::from_fn(|c| {
            let sign = if (r + c) % 2 == 0 { 1.0 } else { -1.0 };
            minor3(&a, r, c) * C::real(sign)
        });
        let norm = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
        if norm > best_norm {
            best_norm = norm;
            best = v;
        }
    }
    let pivot = best
        .iter()
        .copied()
        .fold(ZERO, |p, x| if x.abs() > p.abs() { x } else { p });
    best.map(|x| x / pivot)
}

/// Solves the complex 4×4 system `a x = b` by Gaussian elimination with partial pivoting.
fn solve4(mut a: [[C; 4]; 4], mut b: V4) -> V4 {
    for k in 0..4 {
        let p = (k..4).fold(k, |p, i| if a[i][k].abs() > a[p][k].abs() { i } else { p });
        a.swap(k, p);
        b.swap(k, p);
        for i in (k + 1)..4 {
            let f = a[i][k] / a[k][k];
            let row_k = a[k];
            for (x, &y) in a[i].iter_mut().zip(&row_k).skip(k) {
                *x = *x - f * y;
            }
            b[i] = b[i] - f * b[k];
        }
    }
    let mut x = [ZERO; 4];
    for k in (0..4).rev() {
        let s = ((k + 1)..4).fold(b[k], |s, j| s - a[k][j] * x[j]);
        x[k] = s / a[k][k];
    }
    x
}

/// The solved problem, in dimensionless form (lengths in units of `ell`, unit load).
struct Solution {
    ell: f64,
    d: f64,
    x0: f64,
    kappa: f64,
    right: [(C, V4); 2],
    left: [(C, V4); 2],
    a: [C; 2],
    b: [C; 2],
}

impl Solution {
    fn new(ei: f64, k_support: f64, d_m: f64, x0_m: f64) -> Self {
        let beta = (k_support / (4.0 * ei * d_m)).powf(0.25);
        let ell = d_m.min(1.0 / beta);
        let (d, x0) = (d_m / ell, x0_m / ell);
        let kappa = k_support * ell.powi(3) / ei;
        let t = mat_mul(&spring(kappa), &field(d));
        let pairs = eigenvalue_pairs(&t);
        let right = pairs.map(|(s, _)| (s, eigenvector(&t, s)));
        let left = pairs.map(|(_, l)| (l, eigenvector(&t, l)));
        // From the right: F(x0 − d) S⁻¹ φ; from the left: F(x0) ψ.
        let back = mat_mul(&field(x0 - d), &spring(-kappa));
        let fwd = field(x0);
        let cols: [V4; 4] = [
            apply(&back, &right[0].1),
            apply(&back, &right[1].1),
            apply(&fwd, &left[0].1).map(|x| -x),
            apply(&fwd, &left[1].1).map(|x| -x),
        ];
        let m: [[C; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| cols[j][i]));
        // Jump (right − left) = (0, 0, 0, −P) with a unit load.
        let x = solve4(m, [ZERO, ZERO, ZERO, C::real(-1.0)]);
        Solution {
            ell,
            d,
            x0,
            kappa,
            right,
            left,
            a: [x[0], x[1]],
            b: [x[2], x[3]],
        }
    }

    /// The dimensionless state just right of the spring at support `n`.
    fn support_state(&self, n: f64) -> V4 {
        let mut s = [ZERO; 4];
        let (modes, coef, power) = if n >= 1.0 {
            (&self.right, &self.a, n - 1.0)
        } else {
            (&self.left, &self.b, n)
        };
        for ((lambda, phi), &c) in modes.iter().zip(coef) {
            let f = c * lambda.powf(power);
            for (si, &p) in s.iter_mut().zip(phi) {
                *si = *si + f * p;
            }
        }
        s
    }

    /// The complex dimensionless deflection at dimensionless `x` (load at `x0` in bay 0).
    fn deflection(&self, x: f64) -> C {
        let n = (x / self.d).floor();
        let xi = x - n * self.d;
        let (state, from) = if n == 0.0 && xi > self.x0 {
            // Right of the load in the loaded bay: come back from the next support.
            let s1 = self.support_state(1.0);
            (
                apply(
                    &mat_mul(&field(self.x0 - self.d), &spring(-self.kappa)),
                    &s1,
                ),
                self.x0,
            )
        } else {
            (self.support_state(n), 0.0)
        };
        apply(&field(xi - from), &state)[0]
    }
}

/// The downward static deflection (m) at each `x_m` of an infinite Euler–Bernoulli beam of bending
/// stiffness `ei` (N m²) on springs `k_support` (N/m) at every `x = n d`, under a downward point
/// load `load_n` (N) at `x = load_offset_m` (`0` at a support, `d/2` mid-span), by transfer
/// matrices (see the module documentation). Returns NaN for invalid parameters.
pub fn discrete_springs_deflection(
    ei: f64,
    k_support: f64,
    d: f64,
    load_n: f64,
    load_offset_m: f64,
    x_m: &[f64],
) -> Vec<f64> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let valid = positive(ei)
        && positive(k_support)
        && positive(d)
        && load_n.is_finite()
        && load_offset_m.is_finite();
    if !valid {
        return vec![f64::NAN; x_m.len()];
    }
    // Reduce the offset to x0 ∈ [0, d) by the periodicity; the load stays at shift + x0.
    let mut shift = (load_offset_m / d).floor() * d;
    let mut x0 = load_offset_m - shift;
    if x0 >= d {
        shift += d;
        x0 -= d;
    }
    let x0 = x0.max(0.0);
    let sol = Solution::new(ei, k_support, d, x0);
    // Unit dimensionless load: w = ℓ w̃ with w̃ for P̃ = P ℓ²/EI = 1, i.e. w = w̃ P ℓ³/EI.
    let scale = load_n * sol.ell.powi(3) / ei;
    x_m.iter()
        .map(|&x| {
            if x.is_finite() {
                sol.deflection((x - shift) / sol.ell).re * scale
            } else {
                f64::NAN
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const EI: f64 = 1.222e7;

    /// Continuous Winkler beam (Hetényi/Zimmermann), load `q` at 0, modulus `k` (N/m²).
    fn winkler(ei: f64, k: f64, q: f64, x: f64) -> f64 {
        let beta = (k / (4.0 * ei)).powf(0.25);
        let bx = beta * x.abs();
        q * beta / (2.0 * k) * (-bx).exp() * (bx.cos() + bx.sin())
    }

    /// The project's default support: two rail pads (one per rail, 2e8 N/m each) in parallel,
    /// in series with the ballast column E_b w_b d / h_b and the foundation 6.1445e7 N/m² · d.
    fn default_support(d: f64) -> f64 {
        let pads = 2.0 * 2.0e8;
        let ballast = 1.3e8 * 2.5 * d / 0.35;
        let foundation = 6.1445e7 * d;
        1.0 / (1.0 / pads + 1.0 / ballast + 1.0 / foundation)
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn tends_to_winkler_for_dense_springs() {
        let (k, d, q) = (6.67e8, 0.01, 1.0e5);
        let xs = [0.0, 0.5, 1.0, 2.0, -1.0];
        let w = discrete_springs_deflection(EI, k * d, d, q, 0.0, &xs);
        for (&x, &wx) in xs.iter().zip(&w) {
            let exact = winkler(EI, k, q, x);
            eprintln!(
                "Winkler limit x = {x}: {wx:.6e} vs {exact:.6e} (rel {:.2e})",
                rel(wx, exact)
            );
            assert!(rel(wx, exact) < 1e-3, "x = {x}: {wx} vs {exact}");
        }
    }

    #[test]
    fn spring_forces_balance_the_load() {
        let d = 0.6;
        for k_s in [default_support(d), 6.67e8 * d, 1.0e10] {
            for offset in [0.0, d / 2.0, 0.17] {
                let xs: Vec<f64> = (-400..=400).map(|n| n as f64 * d).collect();
                let w = discrete_springs_deflection(EI, k_s, d, 1.0e5, offset, &xs);
                let sum: f64 = w.iter().map(|wn| k_s * wn).sum();
                assert!(rel(sum, 1.0e5) < 1e-9, "k {k_s}, offset {offset}: {sum}");
            }
        }
    }

    #[test]
    fn symmetric_about_the_load() {
        let d = 0.6;
        let k_s = default_support(d);
        let ys: Vec<f64> = (0..60).map(|i| 0.137 * i as f64).collect();
        for offset in [0.0, d / 2.0] {
            let plus: Vec<f64> = ys.iter().map(|y| offset + y).collect();
            let minus: Vec<f64> = ys.iter().map(|y| offset - y).collect();
            let wp = discrete_springs_deflection(EI, k_s, d, 1.0e5, offset, &plus);
            let wm = discrete_springs_deflection(EI, k_s, d, 1.0e5, offset, &minus);
            let w0 = wp[0];
            for (a, b) in wp.iter().zip(&wm) {
                assert!(
                    (a - b).abs() < 1e-10 * w0.abs(),
                    "offset {offset}: {a} vs {b}"
                );
            }
        }
    }

    /// Infinite continuous beam over rigid supports, load P at mid-span of one span L.
    /// Three-moment (Clapeyron) equation, sagging moments positive, at the support between the
    /// loaded and the next span: M₀ + 4M₁ + M₂ = −3PL/8 (6Aā/L = 3PL²/8 for a central load);
    /// symmetry gives M₀ = M₁ = Mₐ and the unloaded spans M_{n−1} + 4M_n + M_{n+1} = 0, so the
    /// moments decay by r = √3 − 2 per span: M₂ = r Mₐ ⇒ Mₐ = −3PL/(8(3 + √3)). The mid-span
    /// deflection is that of a simple span plus the constant end moment:
    /// w = PL³/(48EI) + MₐL²/(8EI) = PL³/EI · (1/48 − 3/(64(3 + √3))) ≈ 0.010927 PL³/EI.
    #[test]
    fn rigid_supports_limit() {
        let (d, q): (f64, f64) = (0.6, 1.0e5);
        let exact = q * d.powi(3) / EI * (1.0 / 48.0 - 3.0 / (64.0 * (3.0 + 3f64.sqrt())));
        for k_s in [1e12, 1e14] {
            let w = discrete_springs_deflection(EI, k_s, d, q, d / 2.0, &[d / 2.0, 0.0])[0];
            eprintln!(
                "rigid limit k = {k_s:e}: {w:.6e} vs {exact:.6e} (rel {:.2e})",
                rel(w, exact)
            );
            assert!(rel(w, exact) < 1e-2, "k {k_s}: {w} vs {exact}");
        }
    }

    #[test]
    fn default_track_is_close_to_winkler() {
        let (d, q) = (0.6, 1.0e5);
        let k_s = default_support(d);
        let w_support = discrete_springs_deflection(EI, k_s, d, q, 0.0, &[0.0])[0];
        let w_mid = discrete_springs_deflection(EI, k_s, d, q, d / 2.0, &[d / 2.0])[0];
        let w_cont = winkler(EI, k_s / d, q, 0.0);
        eprintln!(
            "default track: k_support = {k_s:.6e} N/m; w(load at support) = {w_support:.6e} m, \
             w(load at mid-span) = {w_mid:.6e} m, continuous Winkler (k = {:.6e} N/m²) = {w_cont:.6e} m",
            k_s / d
        );
        assert!(rel(w_support, w_cont) < 0.15);
        assert!(rel(w_mid, w_cont) < 0.15);
        assert!(w_mid > w_support);
    }

    #[test]
    fn real_result_and_eigen_residuals() {
        for (k_s, d) in [(default_support(0.6), 0.6), (6.67e6, 0.01), (1e12, 0.6)] {
            let sol = Solution::new(EI, k_s, d, 0.3 * d);
            let t = mat_mul(&spring(sol.kappa), &field(sol.d));
            for (lambda, phi) in sol.right.iter().chain(&sol.left) {
                let tphi = apply(&t, phi);
                let res = tphi
                    .iter()
                    .zip(phi)
                    .map(|(a, &p)| (*a - *lambda * p).abs())
                    .fold(0.0, f64::max);
                assert!(res < 1e-8 * (1.0 + lambda.abs()), "k {k_s}: residual {res}");
            }
            for r in sol.right.iter() {
                assert!(r.0.abs() < 1.0);
            }
            for i in -50..50 {
                let w = sol.deflection(0.173 * i as f64 * sol.d);
                assert!(
                    w.im.abs() <= 1e-9 * sol.deflection(0.3 * sol.d).re.abs(),
                    "{w:?}"
                );
            }
        }
    }

    #[test]
    fn far_field_periodicity_and_invalid_input() {
        let d = 0.6;
        let k_s = default_support(d);
        let far = discrete_springs_deflection(EI, k_s, d, 1.0e5, 0.2, &[1e4, -1e6, 1e300]);
        assert!(far.iter().all(|w| w.abs() < 1e-20), "{far:?}");
        let xs = [-1.0, 0.0, 0.4, 2.0];
        let shifted: Vec<f64> = xs.iter().map(|x| x + 3.0 * d).collect();
        let a = discrete_springs_deflection(EI, k_s, d, 1.0e5, 0.2, &xs);
        let b = discrete_springs_deflection(EI, k_s, d, 1.0e5, 0.2 + 3.0 * d, &shifted);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9 * a[2].abs());
        }
        assert!(discrete_springs_deflection(EI, 0.0, d, 1.0, 0.0, &[0.0])[0].is_nan());
        assert!(discrete_springs_deflection(EI, k_s, -d, 1.0, 0.0, &[0.0])[0].is_nan());
        assert!(discrete_springs_deflection(EI, k_s, d, 1.0, 0.0, &[f64::NAN])[0].is_nan());
    }
}
