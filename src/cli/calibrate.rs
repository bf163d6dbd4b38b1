//! `railwim calibrate`: phase 2 of the method, the Monte Carlo calibration (docs/model.md §7).

use railwim::model::unevenness::TrackClass;
use railwim::wim::calibration::{CalibrationMethod, CalibrationSpec, DEFAULT_PROFILES, calibrate};
use railwim::wim::no_progress;

use super::{Failure, SetupArgs, print, track_class, vehicle};

/// What a calibration needs, shared by `calibrate` and `coverage`.
#[derive(clap::Args)]
pub struct CalibrationArgs {
    /// Train type: a preset name (alfa-pendular, freight-wagon, moving-mass) or a vehicle JSON
    /// file, or - for stdin
    #[arg(long, value_name = "NAME|FILE")]
    vehicle: String,
    /// FRA track class of the synthetic profiles, 1 (worst) to 8 (smooth)
    #[arg(long, value_parser = track_class, allow_hyphen_values = true)]
    class: TrackClass,
    /// Speed of the passages (m/s); must be below the track's critical speed
    #[arg(long, value_name = "MPS", allow_hyphen_values = true)]
    speed: f64,
    /// Number of synthetic profiles (Monte Carlo samples), 1 to 10,000
    #[arg(long, value_name = "N", default_value_t = DEFAULT_PROFILES, allow_hyphen_values = true)]
    profiles: u32,
    /// Seed of the profiles (profile i is stream i of the seed)
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    setup: SetupArgs,
}

impl CalibrationArgs {
    /// The library's calibration request; its checks (profiles, speed, loads) are the library's.
    pub fn spec(self, method: CalibrationMethod) -> Result<CalibrationSpec, Failure> {
        Ok(CalibrationSpec {
            vehicle: vehicle(&self.vehicle)?,
            site: self.setup.site()?,
            track: self.setup.track()?,
            axle_loads_n: self.setup.axle_loads_n,
            track_class: self.class,
            speed_mps: self.speed,
            profiles: self.profiles,
            seed: self.seed,
            method,
        })
    }
}

/// Phase 2: the Monte Carlo calibration of the dynamic load at a speed and track class.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    calibration: CalibrationArgs,
    /// Calibration vehicle: the paper's moving mass, or the train type's own model
    #[arg(long, value_enum, default_value_t = CalibrationMethod::MovingMass)]
    method: CalibrationMethod,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let spec = a.calibration.spec(a.method)?;
    print(&calibrate(&spec, &no_progress)?)
}
