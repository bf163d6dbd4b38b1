//! The sleepers study in small (docs/validation.md "Sleepers"; the run by hand is
//! `cargo run --release --example sleepers`): on passages simulated over sleepers, a
//! continuous-support calibration at 40 m/s is biased by the cribs and under-covers, and a
//! discrete-support one of the same profiles covers.

use railwim::model::unevenness::TrackClass;
use railwim::model::vehicle::Vehicle;
use railwim::wim::study::sleepers::{SleepersCase, run_case, run_site_case};

#[test]
fn over_sleepers_a_discrete_calibration_covers_where_a_continuous_one_is_biased() {
    let case = SleepersCase {
        vehicle: Vehicle::preset("alfa-pendular").unwrap(),
        track_class: TrackClass::parse("class", 7).unwrap(),
        speed_mps: 40.0,
        profiles: 24,
        passages: 10,
    };
    let row = run_case(&case).unwrap();
    let (c, d) = (&row.continuous, &row.discrete);
    eprintln!(
        "crib bias {:+.3} %; continuous {}/{} bias {:+.3} %; discrete {}/{} bias {:+.3} %; half-width {:.3} %",
        100.0 * row.crib_bias_rel,
        c.covered,
        c.axles,
        100.0 * c.bias_rel,
        d.covered,
        d.axles,
        100.0 * d.bias_rel,
        100.0 * d.half_width_rel
    );
    // The cribs read about 0.6 % above the continuous model at 40 m/s (docs/model.md §11).
    assert!(row.crib_bias_rel > 0.3e-2 && row.crib_bias_rel < 1.0e-2);
    // The continuous calibration carries that bias into every estimate; the discrete one does
    // not (its bias is the passages' spread over ten profiles, a few hundredths of a per cent).
    assert!(c.bias_rel > 0.3e-2, "{}", c.bias_rel);
    assert!(d.bias_rel.abs() < 0.2e-2, "{}", d.bias_rel);
    assert!(d.coverage() >= 0.85 && d.coverage() > c.coverage());
}

/// Site calibrations (docs/validation.md "Sleepers"): at eight sites, each with its own rail
/// recorded with 0.1 mm of error, the site calibration's narrow interval holds the one passage over
/// the real rail on sleepers only when it was made on sleepers too.
#[test]
fn over_sleepers_site_calibrations_cover_only_on_discrete_support() {
    let case = SleepersCase {
        vehicle: Vehicle::preset("alfa-pendular").unwrap(),
        track_class: TrackClass::parse("class", 7).unwrap(),
        speed_mps: 40.0,
        profiles: 12,
        passages: 8,
    };
    let row = run_site_case(&case).unwrap();
    let (c, d) = (&row.continuous, &row.discrete);
    eprintln!(
        "sites: crib bias {:+.3} %; continuous {}/{} bias {:+.3} % half-width {:.3} %; discrete {}/{} bias {:+.3} % half-width {:.3} %",
        100.0 * row.crib_bias_rel,
        c.covered,
        c.axles,
        100.0 * c.bias_rel,
        100.0 * c.half_width_rel,
        d.covered,
        d.axles,
        100.0 * d.bias_rel,
        100.0 * d.half_width_rel
    );
    assert!(
        d.half_width_rel < 1e-2,
        "a site calibration's interval is below 1 %"
    );
    assert!(c.coverage() < 0.8, "{}/{}", c.covered, c.axles);
    assert!(d.coverage() >= 0.9, "{}/{}", d.covered, d.axles);
}
