//! The method (docs/architecture.md, middle floor): the three phases of Pintão et al. (2022, §5) on top of
//! the physics, speed bands, and the coverage study that measures whether the intervals hold.
//!
//! Synchronous; parallel over profiles with rayon; progress and cancellation through a callback.
//! It never touches storage or HTTP.

pub mod band;
pub mod calibration;
pub mod coverage;
pub mod discrete;
pub mod drift;
pub mod estimate;
pub mod flats;
pub mod identify;
pub mod logger;
pub mod railway;
pub mod records;
pub mod signals;
pub mod simulation;
pub mod site;
pub mod stats;
pub mod study;
pub mod train;
#[cfg(test)]
mod variant_names;

use railwim_model::InvalidInput;

/// The value a result stored before results recorded their random streams' generator reads as.
pub const UNRECORDED_GENERATOR: &str = "unrecorded";

/// serde's default for a result's `generator` field: [`UNRECORDED_GENERATOR`].
pub fn unrecorded_generator() -> String {
    UNRECORDED_GENERATOR.into()
}

/// Why a method step did not produce a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WimError {
    /// The input is not acceptable (the field is named).
    #[error("{0}")]
    Invalid(#[from] InvalidInput),
    /// The caller asked to stop (a cancelled job).
    #[error("cancelled")]
    Cancelled,
}

/// Progress of a long step: called with (done, total); returning `false` asks the step to stop at
/// the next profile boundary.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) -> bool + Sync);

/// A progress callback that never cancels.
pub fn no_progress(_: usize, _: usize) -> bool {
    true
}
