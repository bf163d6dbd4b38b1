//! What an estimate refuses before it computes: options out of range. (An inconsistent
//! calibration is refused by `calibration::check_calibration`, which bands use too.)

use super::{EstimateOptions, MAX_NOISE_N};
use crate::train::{MAX_QUIET_M, QUIET_M};
use railwim_model::{InvalidInput, require_non_negative};

/// The confidence strictly inside (0, 1); the gauge noise, when given, within [0, MAX_NOISE_N];
/// the wheel-load ratio limit finite and greater than 1.
pub fn options(opts: &EstimateOptions) -> Result<(), InvalidInput> {
    let l = opts.wheel_load_ratio_limit;
    if !l.is_finite() || l <= 1.0 {
        return Err(InvalidInput::new(
            "wheel_load_ratio_limit",
            format!(
                "must be a finite wheel-load ratio Q_max/Q_min greater than 1 (got {l}; the default is 1.25)"
            ),
        ));
    }
    let q = opts.quiet_m;
    if !q.is_finite() || !(0.0..=MAX_QUIET_M).contains(&q) {
        return Err(InvalidInput::new(
            "quiet_m",
            format!(
                "must be a travel of 0 to {MAX_QUIET_M} m of quiet record beyond the train (got {q}; the default is {QUIET_M} m)"
            ),
        ));
    }
    let c = opts.confidence;
    if !c.is_finite() || c <= 0.0 || c >= 1.0 {
        return Err(InvalidInput::new(
            "confidence",
            format!("must lie strictly between 0 and 1 (got {c})"),
        ));
    }
    if let Some(s) = opts.noise_n {
        require_non_negative("noise_n", s)?;
        if s > MAX_NOISE_N {
            return Err(InvalidInput::new(
                "noise_n",
                format!("must be at most {MAX_NOISE_N:e} N"),
            ));
        }
    }
    Ok(())
}
