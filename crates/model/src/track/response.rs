//! The `track-response` request (docs/interface.md): the moving-frame receptances of a track to a
//! unit load exp(i2πFt) moving at a speed, at a few points ξ = x − vt, checked against the limits
//! below and evaluated on the fine spectral grid (docs/numerics.md).

use std::f64::consts::PI;

use num_complex::Complex64 as C;
use serde::{Deserialize, Serialize};

use super::{MovingReceptance, Quantity, SpectralGrid, Track, TrackInput, check_speed};
use crate::warning::Warning;
use crate::{InvalidInput, require_finite};

/// The largest load frequency |F| a response is computed for (Hz): above any a passage excites
/// (100 m/s over the shortest harmonic wavelength a profile accepts, 5 cm, is 2 kHz).
pub const MAX_RESPONSE_FREQUENCY_HZ: f64 = 5000.0;

/// The most points ξ one request may ask for: each is a direct quadrature over the fine grid's
/// 2¹⁶ nodes.
pub const MAX_RESPONSE_POINTS: usize = 2000;

/// The largest |ξ| (m): the fine grid's period is 1024 m, so its aliases stay more than 800 m away.
pub const MAX_RESPONSE_XI_M: f64 = 200.0;

/// A track-response request as the CLI gives it: `speed_mps` 0 (a fixed load) or a passage speed
/// below the critical speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackResponseRequest {
    pub speed_mps: f64,
    pub frequency_hz: f64,
    /// Points ξ = x − vt (m) behind (< 0) and ahead of (> 0) the load.
    pub xi_m: Vec<f64>,
    #[serde(default)]
    pub track: TrackInput,
}

/// The receptances at the requested points, per unit load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackResponse {
    pub speed_mps: f64,
    pub frequency_hz: f64,
    pub xi_m: Vec<f64>,
    /// U(ξ) as [re, im] (m/N).
    pub displacement_m_per_n: Vec<[f64; 2]>,
    /// V(ξ) as [re, im] (N/N).
    pub shear_n_per_n: Vec<[f64; 2]>,
    pub critical_speed_mps: f64,
    pub warnings: Vec<Warning>,
}

impl TrackResponseRequest {
    /// Checks the request (the error names the field) and evaluates it.
    pub fn evaluate(&self) -> Result<TrackResponse, InvalidInput> {
        let track = Track::from_input(&self.track).map_err(|e| e.within("track"))?;
        let f = require_finite("frequency_hz", self.frequency_hz)?;
        if f.abs() > MAX_RESPONSE_FREQUENCY_HZ {
            return Err(InvalidInput::new(
                "frequency_hz",
                format!("must be within ±{MAX_RESPONSE_FREQUENCY_HZ} Hz (got {f})"),
            ));
        }
        // A load at rest has no critical speed to stay below.
        let warnings = if self.speed_mps == 0.0 {
            Vec::new()
        } else {
            check_speed(&track, self.speed_mps)?
        };
        if self.xi_m.is_empty() || self.xi_m.len() > MAX_RESPONSE_POINTS {
            return Err(InvalidInput::new(
                "xi_m",
                format!(
                    "must hold 1 to {MAX_RESPONSE_POINTS} points (got {})",
                    self.xi_m.len()
                ),
            ));
        }
        if let Some((i, x)) = self
            .xi_m
            .iter()
            .enumerate()
            .find(|(_, x)| !x.is_finite() || x.abs() > MAX_RESPONSE_XI_M)
        {
            return Err(InvalidInput::new(
                format!("xi_m[{i}]"),
                format!("must be a finite number within ±{MAX_RESPONSE_XI_M} m (got {x})"),
            ));
        }
        let omega = 2.0 * PI * f;
        let r = MovingReceptance::new(&track, self.speed_mps, SpectralGrid::FINE, omega, omega);
        let pairs = |v: Vec<C>| v.iter().map(|c| [c.re, c.im]).collect();
        Ok(TrackResponse {
            speed_mps: self.speed_mps,
            frequency_hz: f,
            xi_m: self.xi_m.clone(),
            displacement_m_per_n: pairs(r.at(Quantity::Displacement, omega, &self.xi_m)),
            shear_n_per_n: pairs(r.at(Quantity::Shear, omega, &self.xi_m)),
            critical_speed_mps: track.critical_speed(),
            warnings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(speed_mps: f64, frequency_hz: f64, xi_m: Vec<f64>) -> TrackResponseRequest {
        TrackResponseRequest {
            speed_mps,
            frequency_hz,
            xi_m,
            track: TrackInput::default(),
        }
    }

    #[test]
    fn limits_name_the_field() {
        let field = |r: TrackResponseRequest| r.evaluate().map(|_| ()).unwrap_err().field;
        assert_eq!(field(request(0.0, 5000.1, vec![0.0])), "frequency_hz");
        assert_eq!(field(request(0.0, f64::NAN, vec![0.0])), "frequency_hz");
        assert_eq!(field(request(-1.0, 1.0, vec![0.0])), "speed_mps");
        assert_eq!(field(request(0.0, 1.0, vec![])), "xi_m");
        assert_eq!(
            field(request(0.0, 1.0, vec![0.0; MAX_RESPONSE_POINTS + 1])),
            "xi_m"
        );
        assert_eq!(field(request(0.0, 1.0, vec![0.0, -200.5])), "xi_m[1]");
    }

    #[test]
    fn a_static_load_gives_the_beam_on_springs_deflection() {
        // w(0) = β / (2 k_eq) for a static point load on the quasi-static beam (docs/model.md §1).
        let r = request(0.0, 0.0, vec![0.0, MAX_RESPONSE_XI_M])
            .evaluate()
            .unwrap();
        let t = Track::paper();
        let w0 = t.quasi_static_beta() / (2.0 * t.quasi_static_stiffness());
        assert!((r.displacement_m_per_n[0][0] / w0 - 1.0).abs() < 1e-3);
        assert!(r.displacement_m_per_n[1][0].abs() < 1e-12 * w0);
        assert!(r.warnings.is_empty());
    }
}
