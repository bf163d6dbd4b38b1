//! The layout study (docs/studies.md "Layout"): the coherent half-width against the number and the
//! positions of the pairs, checked against the prediction from the correlation of the dynamic
//! error between pairs (analytic, from the spectrum), against a calibration at the spread site
//! itself, and its coverage against the nominal level; refusals name the field.

use std::sync::OnceLock;

use railwim::model::site::SiteInput;
use railwim::model::track::TrackInput;
use railwim::model::unevenness::TrackClass;
use railwim::model::vehicle::Vehicle;
use railwim::wim::WimError;
use railwim::wim::calibration::{CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::flats::detect::{covered_fraction, seen_windows};
use railwim::wim::no_progress;
use railwim::wim::simulation::VehicleRef;
use railwim::wim::stats::prediction_factor;
use railwim::wim::study::layout::{LayoutReport, LayoutRow, LayoutSpec, layout_study};

/// The freight wagon on class 6 at 15 m/s: bounce ≈ 1.5 Hz, wavelength ≈ 10 m, so 40 cribs
/// (24 m) hold more than two wavelengths.
fn spec() -> LayoutSpec {
    LayoutSpec {
        vehicle: VehicleRef::Name("freight-wagon".into()),
        axle_loads_n: None,
        track_class: 6,
        speeds_mps: vec![15.0],
        target_half_width_rel: 0.02,
        max_pairs: 12,
        max_cribs: 40,
        gaps_m: vec![0.25],
        profiles: 40,
        trials: 150,
        seed: 3,
        confidence: 0.95,
        noise_n: 0.0,
        load_range: [1.0, 1.0],
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

fn report() -> &'static LayoutReport {
    static R: OnceLock<LayoutReport> = OnceLock::new();
    R.get_or_init(|| layout_study(&spec(), &no_progress).unwrap())
}

fn consecutive(r: &LayoutReport, n: u32) -> &LayoutRow {
    r.layouts
        .iter()
        .find(|l| l.family == "consecutive" && l.pairs == n)
        .unwrap()
}

#[test]
fn the_half_width_falls_with_pairs_at_the_rate_the_correlation_predicts_much_slower_than_root_n() {
    let r = report();
    let d = &r.dynamics[0];
    // The body bounce dominates: about 1.5 Hz, v / f ≈ 10 m at 15 m/s.
    assert!(
        (1.0..2.2).contains(&d.dominant_frequency_hz),
        "{}",
        d.dominant_frequency_hz
    );
    // The measured correlation function follows the analytic one (sampling error of a
    // correlation from 150 profiles ≈ (1 − ρ²)/√150 ≤ 0.08, averaged over pairs).
    for p in &d.correlation {
        assert!((p.measured - p.analytic).abs() < 0.15, "{p:?}");
    }
    let one = consecutive(r, 1);
    for n in 2..=12 {
        let row = consecutive(r, n);
        // The fall from one pair, measured (Monte Carlo on common profiles) against the analytic
        // Σᵢ Σⱼ ρ(xᵢ − xⱼ)/n² of the correlation function.
        let measured = row.half_width_rel / one.half_width_rel;
        let predicted = row.analytic_half_width_rel / one.analytic_half_width_rel;
        // Tolerance: the ratio of two Stds from the same 40 profiles, whose correlation falls
        // as the layouts differ (measured: up to 10 % at n = 11).
        assert!(
            (measured / predicted - 1.0).abs() < 0.15,
            "n = {n}: measured {measured}, predicted {predicted}"
        );
        // The prediction from the correlation measured on the held-out profiles, against the
        // half-width from the calibration's own profiles (independent draws: Std from 40
        // profiles is within ±25 % at 3σ).
        assert!(
            (row.predicted_half_width_rel / row.half_width_rel - 1.0).abs() < 0.25,
            "{row:?}"
        );
    }
    // Slower than 1/√n: six consecutive pairs (3.6 m, a third of the bounce wavelength) gain far
    // less than √6.
    let six = consecutive(r, 6);
    let gain = one.half_width_rel / six.half_width_rel;
    assert!(gain < 0.7 * 6f64.sqrt(), "gain {gain}");
}

#[test]
fn a_spread_layout_beats_a_compact_one_with_the_same_pairs() {
    let r = report();
    for n in [4u32, 6, 8] {
        let compact = consecutive(r, n);
        let best = r
            .layouts
            .iter()
            .filter(|l| l.pairs == n && l.family != "consecutive")
            .min_by(|a, b| a.half_width_rel.partial_cmp(&b.half_width_rel).unwrap())
            .unwrap();
        assert!(
            best.half_width_rel < 0.8 * compact.half_width_rel,
            "n = {n}: spread {best:?} vs compact {compact:?}"
        );
        assert!(best.extent_m > 3.0 * compact.extent_m, "{best:?}");
        // The analysis agrees on the order.
        assert!(best.analytic_half_width_rel < compact.analytic_half_width_rel);
    }
}

#[test]
fn a_layouts_half_width_is_the_calibration_at_that_spread_site() {
    // Second method: calibrate at the spread site itself (its own passage solve and readings)
    // and take the coherent half-width k Std / Q of each axle.
    let r = report();
    let row = r
        .layouts
        .iter()
        .find(|l| l.family != "consecutive" && l.pairs == 6)
        .unwrap();
    let s = spec();
    let cal = calibrate(
        &CalibrationSpec {
            engine: Default::default(),
            vehicle: Vehicle::preset("freight-wagon").unwrap(),
            axle_loads_n: None,
            track_class: TrackClass::parse("track_class", 6).unwrap(),
            speed_mps: 15.0,
            profiles: s.profiles,
            seed: s.seed,
            method: CalibrationMethod::Vehicle,
            site: SiteInput::default().with_cribs(row.cribs.clone()),
            track: TrackInput::default(),
        },
        &no_progress,
    )
    .unwrap();
    let k = prediction_factor(0.95, s.profiles).unwrap();
    let half: f64 = cal
        .std_n
        .iter()
        .zip(&cal.static_n)
        .map(|(sd, q)| k * sd / q)
        .sum::<f64>()
        / cal.std_n.len() as f64;
    assert!(
        (half / row.half_width_rel - 1.0).abs() < 1e-9,
        "{half} vs {row:?}"
    );
}

#[test]
fn the_coherent_interval_covers_near_its_nominal_level() {
    let r = report();
    let t = f64::from(spec().trials);
    // Binomial: 3σ of a fraction over the trials (an axle pair of one trial counted as one,
    // the conservative count), plus the spread a 40-profile Std leaves in the conditional level
    // (±0.03 at 95 %, docs/studies.md "Coverage").
    let tol = 3.0 * (0.95f64 * 0.05 / t).sqrt() + 0.03;
    let mean: f64 = r.layouts.iter().map(|l| l.coverage).sum::<f64>() / r.layouts.len() as f64;
    assert!((mean - 0.95).abs() < tol, "mean coverage {mean} ± {tol}");
    for l in &r.layouts {
        assert!(l.coverage > 0.95 - 2.0 * tol, "{l:?}");
    }
}

#[test]
fn the_cheapest_is_the_fewest_pairs_that_reach_the_target() {
    let r = report();
    match &r.cheapest {
        Some(c) => {
            assert!(c.half_width_rel <= r.target_half_width_rel);
            for l in &r.layouts {
                if l.half_width_rel <= r.target_half_width_rel {
                    assert!(
                        l.pairs > c.pairs || (l.pairs == c.pairs && l.extent_m >= c.extent_m),
                        "{l:?} beats {c:?}"
                    );
                }
            }
            assert!(r.limit.is_none());
        }
        None => {
            assert!(r.layouts.iter().all(|l| l.half_width_rel > 0.02));
            assert!(r.limit.is_some());
        }
    }
}

#[test]
fn bad_specs_are_refused_naming_the_field() {
    let cases: Vec<(LayoutSpec, &str)> = vec![
        (
            LayoutSpec {
                max_pairs: 0,
                ..spec()
            },
            "max_pairs",
        ),
        (
            LayoutSpec {
                max_pairs: 65,
                ..spec()
            },
            "max_pairs",
        ),
        (
            LayoutSpec {
                max_cribs: 201,
                ..spec()
            },
            "max_cribs",
        ),
        (
            LayoutSpec {
                speeds_mps: vec![],
                ..spec()
            },
            "speeds_mps",
        ),
        (
            LayoutSpec {
                speeds_mps: vec![15.0, -1.0],
                ..spec()
            },
            "speeds_mps[1]",
        ),
        (
            LayoutSpec {
                target_half_width_rel: 0.0,
                ..spec()
            },
            "target_half_width_rel",
        ),
        (
            LayoutSpec {
                gaps_m: vec![0.25, 0.7],
                ..spec()
            },
            "gaps_m[1]",
        ),
        (
            LayoutSpec {
                profiles: 1,
                ..spec()
            },
            "profiles",
        ),
        (
            LayoutSpec {
                trials: 0,
                ..spec()
            },
            "trials",
        ),
        (
            LayoutSpec {
                track_class: 9,
                ..spec()
            },
            "track_class",
        ),
        (
            LayoutSpec {
                confidence: 1.0,
                ..spec()
            },
            "confidence",
        ),
        (
            LayoutSpec {
                vehicle: VehicleRef::Name("no-such".into()),
                ..spec()
            },
            "vehicle",
        ),
    ];
    for (s, field) in cases {
        match layout_study(&s, &no_progress) {
            Err(WimError::Invalid(e)) => assert_eq!(e.field, field, "{e}"),
            other => panic!("{field}: {other:?}"),
        }
    }
    // Cancellation through the progress callback.
    let stop = |done: usize, _: usize| done < 3;
    assert_eq!(layout_study(&spec(), &stop), Err(WimError::Cancelled));
}

/// With few held-out profiles the measured correlations, averaged per separation, need not sum to
/// a positive variance (8 calibration and 16 held-out profiles of seed 2 did, for two pairs 11
/// cribs apart): every number of the report is still finite, so its JSON has no `null`.
#[test]
fn few_held_out_profiles_still_give_finite_numbers() {
    let r = layout_study(
        &LayoutSpec {
            max_pairs: 4,
            max_cribs: 12,
            profiles: 8,
            trials: 16,
            seed: 2,
            ..spec()
        },
        &no_progress,
    )
    .unwrap();
    for row in &r.layouts {
        for v in [
            row.half_width_rel,
            row.predicted_half_width_rel,
            row.analytic_half_width_rel,
            row.coverage,
        ] {
            assert!(v.is_finite() && v >= 0.0, "{row:?}");
        }
    }
    // Every layout's tread coverage is reported.
    assert!(r.layouts.iter().all(|l| l.tread_covered.is_some()));
    // `cheapest` is null when no layout reaches the target; no other value may be.
    let mut json = serde_json::to_value(&r).unwrap();
    json["cheapest"] = serde_json::json!(0);
    let text = json.to_string();
    assert!(!text.contains("null"), "{text}");
}

/// Every layout's tread coverage is the estimate's own (`covered_fraction` of `seen_windows`
/// modulo 2πR): six consecutive pairs at 0.6 m with a 0.25 m gap see (6 · 0.2 − (0.2 − (3.0 −
/// 2πR)))/2πR = 0.384 of the tread, and fewer than ⌈2πR / 0.2⌉ = 15 pairs never all of it.
#[test]
fn every_layout_reports_the_tread_its_windows_cover() {
    let r = report();
    assert_eq!(r.wheel_radius_m, 0.46);
    let c = 2.0 * std::f64::consts::PI * 0.46;
    let six = consecutive(r, 6);
    let hand = (6.0 * 0.2 - (0.2 - (3.0 - c))) / c;
    let six_covered = six.tread_covered.expect("a coverage");
    assert!((six_covered - hand).abs() < 1e-12, "{six_covered}");
    assert!((hand - 0.384).abs() < 5e-4);
    // One pair: its window alone.
    assert!((consecutive(r, 1).tread_covered.expect("a coverage") - 0.2 / c).abs() < 1e-12);
    for row in &r.layouts {
        let windows = seen_windows(row.positions_m.iter().map(|&x| (x, row.gap_m)));
        assert_eq!(
            row.tread_covered,
            Some(covered_fraction(&windows, c)),
            "{row:?}"
        );
        if row.pairs < 15 {
            assert!(row.tread_covered < Some(1.0), "{row:?}");
        }
    }
    // At most 12 pairs here: the study says how many would see every strike, and that it did not
    // measure that layout's half-width.
    let e = &r.every_strike[0];
    assert_eq!((e.gap_m, e.lower_bound_pairs), (0.25, 15));
    assert!((e.window_m - 0.2).abs() < 1e-12 && (e.circumference_m - c).abs() < 1e-12);
    let pairs = e
        .pairs
        .expect("40 cribs hold a layout that sees every strike");
    assert!(pairs >= 15, "{pairs} pairs");
    assert_eq!(e.half_width_rel, None);
    assert!(e.limit.as_deref().is_some_and(|l| l.contains("max_pairs")));
}

/// The layout named to see every strike really does (by `covered_fraction`), with no pair spare,
/// and, when the study may have that many pairs, it is studied like any other: its half-width and
/// coverage are in `layouts` and beside the answer.
#[test]
fn the_layout_that_sees_every_strike_is_named_and_studied() {
    let r = layout_study(
        &LayoutSpec {
            max_pairs: 20,
            max_cribs: 60,
            profiles: 8,
            trials: 16,
            ..spec()
        },
        &no_progress,
    )
    .unwrap();
    let c = 2.0 * std::f64::consts::PI * 0.46;
    let e = &r.every_strike[0];
    let cribs = e.cribs.clone().expect("a layout of 60 cribs");
    let positions = e.positions_m.clone().unwrap();
    assert_eq!(cribs[0], 0);
    assert!(cribs.iter().all(|&k| k < 60));
    assert_eq!(positions.len(), cribs.len());
    for (k, x) in cribs.iter().zip(&positions) {
        assert!((x - (25.0 + (f64::from(*k) + 0.5) * 0.6)).abs() < 1e-9);
    }
    let seen = |xs: &[f64]| covered_fraction(&seen_windows(xs.iter().map(|&x| (x, 0.25))), c);
    assert!(1.0 - seen(&positions) < 1e-12, "{}", seen(&positions));
    assert_eq!(e.tread_covered, Some(seen(&positions)));
    for skip in 0..positions.len() {
        let mut fewer = positions.clone();
        fewer.remove(skip);
        assert!(seen(&fewer) < 1.0 - 1e-6, "pair {skip} is spare");
    }
    let row = r
        .layouts
        .iter()
        .find(|l| l.cribs == cribs)
        .expect("the layout is studied");
    assert_eq!(row.family, "sees every strike at a 0.25 m gap");
    assert_eq!(row.tread_covered, Some(seen(&positions)));
    assert_eq!(e.half_width_rel, Some(row.half_width_rel));
    assert!(row.half_width_rel.is_finite() && row.half_width_rel > 0.0);
    assert_eq!(e.limit, None);
    // No other studied layout of fewer pairs sees every strike.
    assert!(
        r.layouts
            .iter()
            .filter(|l| l.pairs < row.pairs)
            .all(|l| l.tread_covered < Some(1.0))
    );
}

/// A report stored before the tread coverage was reported still reads (the service serves stored
/// jobs by deserialising them): without `tread_covered`, `wheel_radius_m` and `every_strike` it
/// has no coverage, the default wheel and no every-strike answer, and writes none back.
#[test]
fn a_report_stored_before_tread_coverage_still_reads() {
    let mut old = serde_json::to_value(report()).unwrap();
    let map = old.as_object_mut().unwrap();
    map.remove("wheel_radius_m");
    map.remove("every_strike");
    for row in map["layouts"].as_array_mut().unwrap() {
        row.as_object_mut().unwrap().remove("tread_covered");
    }
    if let Some(c) = map["cheapest"].as_object_mut() {
        c.remove("tread_covered");
    }
    let back: LayoutReport = serde_json::from_value(old).unwrap();
    assert_eq!(back.wheel_radius_m, 0.46);
    assert!(back.every_strike.is_empty());
    assert!(back.layouts.iter().all(|l| l.tread_covered.is_none()));
    let text = serde_json::to_string(&back).unwrap();
    assert!(!text.contains("tread_covered"), "{text}");
}
