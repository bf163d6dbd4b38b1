//! `railwim estimate`: phases 1 and 3 of the method, static loads with intervals
//! (docs/model.md §7).

use railwim::wim::band::CalibrationDocument;
use railwim::wim::estimate::{
    EstimateOptions, Estimator, LineCategory, PassageDocument, estimate_document,
};

use super::{Failure, print, read_json};

/// Phases 1 and 3: static axle and vehicle loads with intervals from a passage and a calibration.
#[derive(clap::Args)]
pub struct Args {
    /// Calibration JSON file (a `calibrate` output: one speed, or a band interpolated at the
    /// passage's speed), or - for stdin
    #[arg(long, value_name = "FILE")]
    calibration: String,
    /// Passage JSON file: a `simulate` output or raw signals {"sample_rate_hz", "pairs": [...]},
    /// or - for stdin
    #[arg(long, value_name = "FILE")]
    passage: String,
    /// Interval estimator
    #[arg(long, value_enum, default_value_t = Estimator::default())]
    estimator: Estimator,
    /// Confidence level of the intervals, in (0, 1)
    #[arg(long, default_value_t = EstimateOptions::default().confidence, allow_hyphen_values = true)]
    confidence: f64,
    /// Gauge noise per reading σ_m (N) [default: from raw signals' quiet parts, else 0]
    #[arg(long = "noise-n", value_name = "SIGMA", allow_hyphen_values = true)]
    noise_n: Option<f64>,
    /// EN 15528 line category to check each axle load against (A 16 t … E 25 t), any case
    #[arg(long = "line-category", value_enum, ignore_case = true)]
    line_category: Option<LineCategory>,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let cal: CalibrationDocument = read_json("calibration", &a.calibration)?;
    let passage: PassageDocument = read_json("passage", &a.passage)?;
    let opts = EstimateOptions {
        estimator: a.estimator,
        confidence: a.confidence,
        noise_n: a.noise_n,
        line_category: a.line_category,
    };
    print(&estimate_document(&cal, &passage, opts)?)
}
