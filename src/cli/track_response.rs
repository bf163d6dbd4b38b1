//! `railwim track-response`: the moving-frame receptance of the track (docs/model.md §1).

use railwim::model::track::TrackResponseRequest;

use super::{Failure, print, track_input};

/// The receptances U(ξ) and V(ξ) of the track to a unit load exp(i2πFt) moving at a speed.
#[derive(clap::Args)]
pub struct Args {
    /// Speed of the load (m/s): 0 for a load at rest, else above 0 and below the track's critical
    /// speed
    #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
    speed: f64,
    /// Frequency F of the load exp(i2πFt) (Hz), within ±5000
    #[arg(long = "frequency-hz", value_name = "F", allow_hyphen_values = true)]
    frequency_hz: f64,
    /// Points ξ = x − vt (m) behind (< 0) and ahead of (> 0) the load, comma-separated, 1 to 2000
    /// points within ±200 m
    #[arg(long, value_name = "M,…", value_delimiter = ',', allow_hyphen_values = true, required = true, num_args = 1..)]
    xi: Vec<f64>,
    /// Track JSON file (docs/interface.md "Track"), or - for stdin [default: the paper's track]
    #[arg(long, value_name = "FILE")]
    track: Option<String>,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let request = TrackResponseRequest {
        speed_mps: a.speed,
        frequency_hz: a.frequency_hz,
        xi_m: a.xi,
        track: track_input(a.track.as_deref())?,
    };
    print(&request.evaluate()?)
}
