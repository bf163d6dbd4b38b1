//! `railwim profile`: a synthetic unevenness profile sampled on a grid (docs/model.md §4).

use railwim::model::unevenness::{TrackClass, sample_profile};

use super::{Failure, print, track_class};

/// A synthetic FRA unevenness profile (profile 0 of the seed), its samples and their σ.
#[derive(clap::Args)]
pub struct Args {
    /// FRA track class, 1 (worst) to 8 (smooth); the paper's is 7
    #[arg(long, value_parser = track_class, allow_hyphen_values = true)]
    class: TrackClass,
    /// Seed of the random phases (the same seed is the same profile everywhere)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Length sampled from x = 0 (m), at most 100,000
    #[arg(long = "length-m", value_name = "M", allow_hyphen_values = true)]
    length_m: f64,
    /// Distance between samples (m); at most 10,000,000 samples
    #[arg(long = "spacing-m", value_name = "M", allow_hyphen_values = true)]
    spacing_m: f64,
}

pub fn run(a: Args) -> Result<(), Failure> {
    print(&sample_profile(a.class, a.seed, a.length_m, a.spacing_m)?)
}
