//! The method's enums are named by serde alone: every `as_str` reads serde's name
//! (`railwim_model::variant`), and under the `clap` feature each command-line name is the same.

use railwim_model::variant::testing::round_trips;
use railwim_model::variant::variant_name;

use crate::calibration::{CalibrationMethod, ProfileSourceKind};
use crate::estimate::{Estimator, LineCategory};
use crate::study::sensitivity::{ContactLevel, StudyTrain};

#[test]
fn the_methods_enums_are_named_by_serde_alone() {
    round_trips(
        &[CalibrationMethod::MovingMass, CalibrationMethod::Vehicle],
        CalibrationMethod::as_str,
    );
    round_trips(
        &[ProfileSourceKind::Class, ProfileSourceKind::Measured],
        ProfileSourceKind::as_str,
    );
    round_trips(&StudyTrain::ALL, StudyTrain::as_str);
    round_trips(&ContactLevel::ALL, ContactLevel::as_str);
    round_trips(&[Estimator::Coherent, Estimator::PaperEq7], |e| {
        variant_name(&e)
    });
    use LineCategory::*;
    round_trips(&[A, B, C, D, E], |c| variant_name(&c));
}

#[cfg(feature = "clap")]
#[test]
fn the_methods_clap_names_are_serde_names() {
    use railwim_model::variant::testing::clap_names_are_serde_names;
    clap_names_are_serde_names::<CalibrationMethod>();
    clap_names_are_serde_names::<ProfileSourceKind>();
    clap_names_are_serde_names::<StudyTrain>();
    clap_names_are_serde_names::<ContactLevel>();
    clap_names_are_serde_names::<Estimator>();
    clap_names_are_serde_names::<LineCategory>();
}
