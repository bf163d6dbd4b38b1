//! The method's integration tests, one binary: calibrations, bands, the three-phase estimate,
//! reading records (field artefacts included), trains, two rails, site calibrations and the
//! studies, each against the simulated truth or a second method.

#[path = "../common/mod.rs"]
mod common;

mod bands;
mod method;
mod rails_method;
mod rails_signals;
mod reading;
mod records;
mod site_calibration;
mod sleepers;
mod study_layout;
mod study_sensitivity;
mod train_estimate;
mod train_signals;
mod trains;
