//! The infinite, invariant, layered ballasted track (docs/model.md §1, paper §3.1 and Table 1).
//!
//! One Euler–Bernoulli beam stands for both rails. Below it, per metre of track: railpads
//! (spring–dashpot), a sleeper mass layer, a ballast layer carrying one-dimensional vertical waves,
//! and a Winkler foundation. Fields vary as exp(i(ωt − kx)).
//!
//! One concept per file:
//!
//! - [`input`]: the track as a user describes it ([`TrackInput`] and its layers), the defaults and
//!   the validation into the distributed model ([`Track::from_input`]);
//! - [`support`]: the layers' dynamic stiffness Z(ω) condensed onto the rail, and H(k, ω);
//! - [`dispersion`]: the undamped track's free waves and the critical speed;
//! - [`receptance`]: the moving-frame receptances on a spectral grid ([`MovingReceptance`]);
//! - [`response`]: the checked `track-response` request (its limits and its result).

pub mod dispersion;
pub mod input;
pub mod receptance;
pub mod response;
pub mod support;

use std::sync::OnceLock;

pub use dispersion::{CRITICAL_SPEED_WARNING_FRACTION, check_speed};
pub use input::{
    BallastInput, FoundationInput, RailInput, RailpadInput, SleeperInput, TrackInput,
    vesic_foundation,
};
pub use receptance::{MovingReceptance, Quantity, SpectralGrid, XiField};
pub use response::{
    MAX_RESPONSE_FREQUENCY_HZ, MAX_RESPONSE_POINTS, MAX_RESPONSE_XI_M, TrackResponse,
    TrackResponseRequest,
};
pub use support::Ballast;

/// The track in distributed form (values per metre of track, both rails in one beam).
#[derive(Debug, Clone)]
pub struct Track {
    /// EI of the beam (N m²).
    pub bending_stiffness: f64,
    /// m_r (kg/m).
    pub rail_mass: f64,
    /// Railpad k (N/m²) and c (N s/m²), if present.
    pub railpad: Option<(f64, f64)>,
    /// Sleeper mass m_s (kg/m), if present.
    pub sleeper_mass: Option<f64>,
    pub ballast: Option<Ballast>,
    /// Foundation k_f (N/m²) and c_f (N s/m²); `None`: rigid ground under the lowest layer.
    pub foundation: Option<(f64, f64)>,
    critical_speed: OnceLock<f64>,
}

impl Track {
    /// The paper's track with docs/model.md's defaults.
    pub fn paper() -> Self {
        // The defaults are valid by construction.
        match Self::from_input(&TrackInput::default()) {
            Ok(t) => t,
            Err(e) => unreachable!("default track is invalid: {e}"),
        }
    }
}

/// sgn x with sgn 0 = 0 (the hysteresis sign of a frequency; the mean of both sides at the jump).
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
