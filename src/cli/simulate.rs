//! `railwim simulate`: a passage of a vehicle over the site (docs/model.md §5, §6).

use railwim::model::unevenness::{ProfileInput, TrackClass};
use railwim::wim::simulation::{DEFAULT_SAMPLE_RATE_HZ, SimulationSpec, simulate};

use super::{Failure, SetupArgs, print, read_json, track_class, vehicle};

/// A passage of a vehicle over the site: contact forces, pair signals and readings.
#[derive(clap::Args)]
pub struct Args {
    /// Vehicle: a preset name (alfa-pendular, freight-wagon, moving-mass) or a vehicle JSON file,
    /// or - for stdin
    #[arg(long, value_name = "NAME|FILE")]
    vehicle: String,
    /// Speed of the vehicle (m/s); must be below the track's critical speed
    #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
    speed: f64,
    /// FRA track class of a synthetic profile, 1 (worst) to 8 (smooth); or give --profile
    #[arg(long, value_parser = track_class, allow_hyphen_values = true, conflicts_with = "profile")]
    class: Option<TrackClass>,
    /// Seed of the synthetic profile's random phases (with --class)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Profile JSON file (docs/interface.md "Profile"), or - for stdin; or give --class
    #[arg(long, value_name = "FILE")]
    profile: Option<String>,
    /// Static wheel loads (N), comma-separated, left and right per axle [default: the vehicle's]
    #[arg(
        long = "wheel-loads-n",
        value_name = "N,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    wheel_loads_n: Option<Vec<f64>>,
    #[command(flatten)]
    setup: SetupArgs,
    /// Sample rate of the pair signals (Hz), 100 to 100,000
    #[arg(long = "sample-rate-hz", value_name = "HZ", default_value_t = DEFAULT_SAMPLE_RATE_HZ, allow_hyphen_values = true)]
    sample_rate_hz: f64,
    /// Standard deviation of the Gaussian noise added to every signal sample (N)
    #[arg(
        long = "noise-n",
        value_name = "SIGMA",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    noise_n: f64,
    /// Seed of the signal noise
    #[arg(long = "noise-seed", default_value_t = 0)]
    noise_seed: u64,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let profile = match (a.class, a.profile) {
        (Some(c), None) => ProfileInput::Synthetic {
            track_class: c.get(),
            seed: a.seed,
        },
        (None, Some(p)) => read_json("profile", &p)?,
        _ => {
            return Err(Failure(
                "profile: give --class (with --seed) or --profile FILE".into(),
            ));
        }
    };
    let spec = SimulationSpec {
        vehicle: vehicle(&a.vehicle)?,
        site: a.setup.site()?,
        track: a.setup.track()?,
        axle_loads_n: a.setup.axle_loads_n,
        wheel_loads_n: a.wheel_loads_n,
        speed_mps: a.speed,
        profile,
        sample_rate_hz: a.sample_rate_hz,
        noise_n: a.noise_n,
        noise_seed: a.noise_seed,
    };
    print(&simulate(&spec)?)
}
