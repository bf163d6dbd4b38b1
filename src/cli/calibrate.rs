//! `railwim calibrate`: phase 2 of the method, the Monte Carlo calibration (docs/model.md §7).

use railwim::model::unevenness::TrackClass;
use railwim::wim::band::calibrate_band;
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
    speed: Option<f64>,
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
        let speed_mps = self
            .speed
            .ok_or_else(|| Failure("speed: give --speed MPS".into()))?;
        self.spec_at(method, speed_mps)
    }

    /// The request with the speed given apart (a band's speeds replace it).
    fn spec_at(
        self,
        method: CalibrationMethod,
        speed_mps: f64,
    ) -> Result<CalibrationSpec, Failure> {
        Ok(CalibrationSpec {
            vehicle: vehicle(&self.vehicle)?,
            site: self.setup.site()?,
            track: self.setup.track()?,
            axle_loads_n: self.setup.axle_loads_n,
            track_class: self.class,
            speed_mps,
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
    /// A speed band instead of --speed: 1 to 64 strictly increasing speeds (m/s), comma-separated,
    /// e.g. 10,15,20,25; one calibration per speed on the same profiles
    #[arg(
        long,
        value_name = "MPS,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    speeds: Option<Vec<f64>>,
    /// Calibration vehicle: the train type's own model, or the paper's moving mass (any axle,
    /// scaled by M_r/M_s)
    #[arg(long, value_enum, default_value_t = CalibrationMethod::default())]
    method: CalibrationMethod,
}

pub fn run(a: Args) -> Result<(), Failure> {
    match (a.calibration.speed, a.speeds) {
        (Some(_), None) => print(&calibrate(&a.calibration.spec(a.method)?, &no_progress)?),
        (None, Some(speeds)) => {
            let first = speeds.first().copied().unwrap_or(0.0);
            let spec = a.calibration.spec_at(a.method, first)?;
            print(&calibrate_band(&spec, &speeds, &no_progress)?)
        }
        _ => Err(Failure(
            "speed: give exactly one of --speed MPS and --speeds MPS,… (a band)".into(),
        )),
    }
}
