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
    #[arg(long = "load-range", value_name = "LO,HI", value_delimiter = ',', default_values_t = [0.7, 1.1], allow_hyphen_values = true)]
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

#[cfg(test)]
mod tests {
    use clap::{CommandFactory, Parser};

    /// The command alone, as `railwim coverage` parses it.
    #[derive(Parser)]
    struct Coverage {
        #[command(flatten)]
        args: super::Args,
    }

    const REQUIRED: [&str; 7] = [
        "coverage",
        "--vehicle",
        "freight-wagon",
        "--speed",
        "20",
        "--trials",
        "1",
    ];

    #[test]
    fn the_load_range_is_one_value_lo_comma_hi_and_its_help_says_so_once() {
        let given = Coverage::try_parse_from(REQUIRED.into_iter().chain(["--load-range", "0.8,1"]));
        assert_eq!(given.map(|c| c.args.load_range).ok(), Some(vec![0.8, 1.0]));
        let default = Coverage::try_parse_from(REQUIRED);
        assert_eq!(
            default.map(|c| c.args.load_range).ok(),
            Some(vec![0.7, 1.1])
        );
        let help = Coverage::command().render_long_help().to_string();
        let line = help.lines().find(|l| l.contains("--load-range"));
        assert!(
            line.is_some_and(|l| l.trim_start().starts_with("--load-range <LO,HI>")
                && l.matches("LO,HI").count() == 1),
            "{help}"
        );
    }
}
