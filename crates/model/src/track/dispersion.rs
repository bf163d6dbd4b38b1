//! The free waves of the undamped track and the critical speed (docs/model.md §1,
//! docs/numerics.md "Critical speed").

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use super::{Ballast, Track};
use crate::InvalidInput;
use crate::warning::{Warning, WarningCode};

/// Above this fraction of the critical speed a result carries a warning (docs/model.md §1).
pub const CRITICAL_SPEED_WARNING_FRACTION: f64 = 0.7;

/// Checks a passage speed against the track: > 0 and below the critical speed. Returns the
/// warnings that go with an accepted speed.
pub fn check_speed(track: &Track, speed_mps: f64) -> Result<Vec<Warning>, InvalidInput> {
    if !speed_mps.is_finite() || speed_mps <= 0.0 {
        return Err(InvalidInput::new(
            "speed_mps",
            format!("must be a finite number greater than 0 (got {speed_mps})"),
        ));
    }
    let v_cr = track.critical_speed();
    if speed_mps >= v_cr {
        return Err(InvalidInput::new(
            "speed_mps",
            format!("{speed_mps} m/s is at or above the track's critical speed of {v_cr:.1} m/s"),
        ));
    }
    let mut warnings = Vec::new();
    if speed_mps > CRITICAL_SPEED_WARNING_FRACTION * v_cr {
        warnings.push(Warning::new(
            WarningCode::NearCriticalSpeed,
            format!(
                "speed {speed_mps} m/s is above {:.0} % of the track's critical speed ({v_cr:.1} m/s): \
                 the track response is strongly amplified",
                CRITICAL_SPEED_WARNING_FRACTION * 100.0
            ),
        ));
    }
    Ok(warnings)
}

impl Track {
    /// The same track with every damping term removed (for the free-wave dispersion).
    pub fn undamped(&self) -> Self {
        Self {
            railpad: self.railpad.map(|(k, _)| (k, 0.0)),
            ballast: self.ballast.map(|b| Ballast {
                loss_factor: 0.0,
                ..b
            }),
            foundation: self.foundation.map(|(k, _)| (k, 0.0)),
            critical_speed: OnceLock::new(),
            ..self.clone()
        }
    }

    /// The critical speed: the minimum phase velocity of the undamped track's free waves, i.e. the
    /// lowest v at which D(k, kv) = 0 has a real root k (docs/model.md §1). Computed once per track.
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
            self.foundation.map_or(u64::MAX, |(k, _)| k.to_bits()),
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
