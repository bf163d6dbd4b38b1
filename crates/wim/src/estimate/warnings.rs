//! What an estimate says about itself without refusing it.

use super::{AxleEstimate, Estimator, LineClass};
use crate::calibration::Calibration;
use railwim_model::warning::{Warning, WarningCode};

/// A passage more than this fraction from the calibration's speed is flagged: the calibration's
/// P_dyn,s and Std grow as v² (docs/validation.md), so they do not carry over far.
pub const SPEED_MISMATCH: f64 = 0.1;

pub(crate) fn speed(passage_mps: f64, calibration_mps: f64) -> Option<Warning> {
    ((passage_mps / calibration_mps - 1.0).abs() > SPEED_MISMATCH).then(|| {
        Warning::new(
            WarningCode::SpeedMismatch,
            format!(
                "the passage's speed {passage_mps:.2} m/s is more than {:.0} % from the calibration's {calibration_mps:.2} m/s",
                SPEED_MISMATCH * 100.0
            ),
        )
    })
}

pub(crate) fn inverted_eq7(estimator: Estimator, axles: &[AxleEstimate]) -> Option<Warning> {
    (estimator == Estimator::PaperEq7 && axles.iter().any(|a| a.min_n > a.max_n)).then(|| {
        Warning::new(
            WarningCode::InvertedInterval,
            "paper-eq7: the interval is inverted (its width is 2 (M_r/M_s) P_dyn,s and P_dyn,s < 0 here): \
             Eq. 7 as printed does not widen with Std",
        )
    })
}

/// A single vehicle's estimate given a line category with a mass-per-metre class (`D4`): its
/// axles are checked against the letter; its mass per metre is not, since one vehicle's estimate
/// does not know its length over buffers (a train's does, from its identified vehicles).
pub(crate) fn per_metre_unchecked(category: Option<LineClass>) -> Option<Warning> {
    let c = category?;
    let limit_t = c.mass_per_metre_limit_t()?;
    Some(Warning::new(
        WarningCode::LengthOverBuffersUnknown,
        format!(
            "line category {c}: the axles are checked against {} t; the mass per metre ({limit_t} t/m) is not, since a single vehicle's estimate does not know its length over buffers (weigh it as a train)",
            c.axle.limit_t()
        ),
    ))
}

/// A two-rail passage judged by a lumped calibration: its axles only.
pub(crate) fn wheels_uncalibrated(two_rail_passage: bool, cal: &Calibration) -> Option<Warning> {
    (two_rail_passage && cal.wheels.is_none()).then(|| {
        Warning::new(
            WarningCode::WheelsUncalibrated,
            "the passage reads both rails but the calibration is lumped: only axle loads are estimated; wheel loads and side-to-side differences need a calibration at a two-rail site (site rails `both`)",
        )
    })
}
