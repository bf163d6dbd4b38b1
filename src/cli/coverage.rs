//! `railwim coverage`: how often each estimator's intervals contain the true load
//! (docs/model.md §7).

use railwim::wim::calibration::CalibrationMethod;
use railwim::wim::coverage::{CoverageSpec, coverage};

use super::calibrate::CalibrationArgs;
use super::{Failure, print};

/// Coverage study: how often each estimator's intervals contain the true static load.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    calibration: CalibrationArgs,
    /// Calibration vehicle: the paper's moving mass, or the train type's own model
    #[arg(long, value_enum, default_value_t = CalibrationMethod::Vehicle)]
    method: CalibrationMethod,
    /// Number of simulated passages (trials), 1 to 100,000
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    trials: u32,
    /// Static loads drawn uniformly in [LO, HI] × the nominal ones, 0 < LO ≤ HI ≤ 3
    #[arg(long = "load-range", value_name = "LO,HI", value_delimiter = ',', num_args = 2, default_values_t = [0.7, 1.1], allow_hyphen_values = true)]
    load_range: Vec<f64>,
    /// Gauge noise per reading σ_m (N), added to the readings and told to the estimators
    #[arg(
        long = "noise-n",
        value_name = "SIGMA",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    noise_n: f64,
    /// Confidence level of the intervals, in (0, 1)
    #[arg(long, default_value_t = 0.95, allow_hyphen_values = true)]
    confidence: f64,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let seed = a.calibration.seed;
    let load_range = match a.load_range[..] {
        [lo, hi] => (lo, hi),
        _ => return Err(Failure("load_range: give two numbers LO,HI".into())),
    };
    let spec = CoverageSpec {
        calibration: a.calibration.spec(a.method)?,
        trials: a.trials,
        seed,
        load_range,
        noise_n: a.noise_n,
        confidence: a.confidence,
    };
    print(&coverage(&spec)?)
}
