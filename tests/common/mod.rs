//! Independent truths for the tests: closed-form and residue solutions that share no code with
//! the library's numerics.
#![allow(dead_code)]

pub mod http;
pub mod pg;
pub mod svc;

use num_complex::Complex64 as C;
use std::time::{Duration, Instant};

/// How long what a test waits on may stand still before the test fails: a liveness guard, not a
/// time budget. A busy machine makes a job slow, not still.
pub const STALL: Duration = Duration::from_secs(300);

/// Waits on progress, not on the clock: fails only when what it watches has not changed for
/// [`STALL`], however long the whole wait takes.
pub struct Stall<T> {
    last: Option<T>,
    since: Instant,
}

impl<T> Default for Stall<T> {
    fn default() -> Self {
        Self {
            last: None,
            since: Instant::now(),
        }
    }
}

impl<T: PartialEq + std::fmt::Debug> Stall<T> {
    /// Notes the state now; panics naming `what` when it has stood still for [`STALL`].
    pub fn watch(&mut self, state: T, what: &str) {
        if self.last.as_ref() != Some(&state) {
            self.last = Some(state);
            self.since = Instant::now();
        } else if self.since.elapsed() > STALL {
            panic!(
                "{what}: no progress for {} s (state {:?})",
                STALL.as_secs(),
                self.last
            );
        }
    }
}

/// A job's observable progress (its status and the progress counters), what [`Stall`] watches
/// while a test waits on a calibration or a study.
pub fn job_state(job: &serde_json::Value) -> (String, serde_json::Value) {
    (
        job["status"].as_str().unwrap_or("").to_string(),
        job["progress"].clone(),
    )
}

/// All roots of the polynomial Σ c[i] zⁱ (c[last] ≠ 0) by Aberth–Ehrlich iteration, polished.
pub fn polynomial_roots(c: &[C]) -> Vec<C> {
    let n = c.len() - 1;
    let lead = c[n];
    let a: Vec<C> = c.iter().map(|v| v / lead).collect();
    let radius = (0..n)
        .map(|i| a[i].norm().powf(1.0 / (n - i) as f64))
        .fold(0.0, f64::max)
        * 2.0;
    let mut z: Vec<C> = (0..n)
        .map(|i| {
            C::from_polar(
                radius.max(1e-3),
                0.4 + 2.0 * std::f64::consts::PI * i as f64 / n as f64,
            )
        })
        .collect();
    let p = |x: C| {
        a.iter()
            .rev()
            .fold(C::new(0.0, 0.0), |acc, &ci| acc * x + ci)
    };
    let dp = |x: C| {
        (1..=n)
            .rev()
            .fold(C::new(0.0, 0.0), |acc, i| acc * x + a[i] * i as f64)
    };
    for _ in 0..500 {
        let mut moved = 0.0_f64;
        for i in 0..n {
            let ratio = p(z[i]) / dp(z[i]);
            let s: C = (0..n)
                .filter(|&j| j != i)
                .map(|j| 1.0 / (z[i] - z[j]))
                .sum();
            let w = ratio / (1.0 - ratio * s);
            z[i] -= w;
            moved = moved.max(w.norm() / z[i].norm().max(1e-30));
        }
        if moved < 1e-15 {
            break;
        }
    }
    z
}

/// A Winkler beam: D(k) = EI k⁴ − m (Ω + kv)² + k_f + i(Ω + kv) c_f.
#[derive(Clone, Copy)]
pub struct Winkler {
    pub ei: f64,
    pub m: f64,
    pub kf: f64,
    pub cf: f64,
}

impl Winkler {
    /// Coefficients of D(k) as a polynomial in k, constant first.
    fn coefficients(&self, omega: f64, v: f64) -> [C; 5] {
        [
            C::new(self.kf - self.m * omega * omega, self.cf * omega),
            C::new(-2.0 * self.m * omega * v, self.cf * v),
            C::new(-self.m * v * v, 0.0),
            C::new(0.0, 0.0),
            C::new(self.ei, 0.0),
        ]
    }

    /// U(ξ) and V(ξ) of a unit load exp(iΩt) moving at v, by residues: for ξ > 0 the contour closes
    /// in the lower half-plane, for ξ < 0 in the upper one.
    pub fn response(&self, omega: f64, v: f64, xi: f64) -> (C, C) {
        let c = self.coefficients(omega, v);
        let roots = polynomial_roots(&c);
        let d_prime = |k: C| c[1] + 2.0 * c[2] * k + 4.0 * c[4] * k * k * k;
        let mut u = C::new(0.0, 0.0);
        let mut s = C::new(0.0, 0.0);
        let i = C::new(0.0, 1.0);
        for k in roots {
            let below = k.im < 0.0;
            if (xi >= 0.0) != below {
                continue;
            }
            let sign = if below { -i } else { i };
            let e = (-i * k * xi).exp() / d_prime(k);
            u += sign * e;
            s += sign * (-i * self.ei * k * k * k) * e;
        }
        (u, s)
    }

    pub fn critical_speed(&self) -> f64 {
        (4.0 * self.kf * self.ei / (self.m * self.m)).powf(0.25)
    }
}

/// Zimmermann/Hetényi: a beam EI on a Winkler bed k under a static point load Q at x = 0.
pub fn zimmermann(ei: f64, k: f64, x: f64) -> (f64, f64) {
    let beta = (k / (4.0 * ei)).powf(0.25);
    let bx = beta * x.abs();
    let w = beta / (2.0 * k) * (-bx).exp() * (bx.cos() + bx.sin());
    let sgn = if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    };
    let v = -0.5 * sgn * (-bx).exp() * bx.cos();
    (w, v)
}

/// Composite 8-point Gauss–Legendre over [a, b] in `panels` panels.
pub fn gauss_legendre<F: Fn(f64) -> C>(f: F, a: f64, b: f64, panels: usize) -> C {
    const X: [f64; 4] = [
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    let h = (b - a) / panels as f64;
    let mut s = C::new(0.0, 0.0);
    for p in 0..panels {
        let c = a + (p as f64 + 0.5) * h;
        for i in 0..4 {
            let d = 0.5 * h * X[i];
            s += W[i] * (f(c - d) + f(c + d));
        }
    }
    s * 0.5 * h
}

/// The angle (rad) that moves a simulated flat's strike onto `x_pair` (a pair's centre, m): from a
/// first passage (`first`, a train simulation whose first vehicle carries one flat), the strike
/// nearest that point moved there by R·Δangle along the rail (R the default 0.46 m).
pub fn flat_angle_onto(first: &serde_json::Value, x_pair: f64) -> f64 {
    let x = first["vehicles"][0]["flats"][0]["impacts"]
        .as_array()
        .expect("impacts")
        .iter()
        .filter_map(|i| i["x_m"].as_f64())
        .min_by(|a, b| (a - x_pair).abs().total_cmp(&(b - x_pair).abs()))
        .expect("an impact");
    let angle = first["vehicles"][0]["flats"][0]["angle_rad"]
        .as_f64()
        .unwrap_or(0.0);
    (angle + (x_pair - x) / 0.46).rem_euclid(std::f64::consts::TAU)
}
