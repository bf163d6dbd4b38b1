//! The sensitivity study (docs/studies.md "Sensitivity"): its correlation matrix, the paper's §4
//! findings on small grids, its cells against the calibration's passages, and the refusals of
//! bad grids through the binary.

use std::process::{Command, Output};

use railwim::model::interaction::PassageSetup;
use railwim::model::site::{ReadingModel, Site, SiteInput};
use railwim::model::track::{RailpadInput, Track, TrackInput};
use railwim::model::unevenness::{Spectrum, TrackClass};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::calibration::{CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::no_progress;
use railwim::wim::stats::{mean, sample_std};
use railwim::wim::study::sensitivity::{
    ContactLevel, SensitivityReport, SensitivityRow, SensitivitySpec, StudyTrain, sensitivity,
};

fn run(spec: &SensitivitySpec) -> SensitivityReport {
    sensitivity(spec, &no_progress).expect("the study runs")
}

fn spec(
    speeds: &[f64],
    classes: &[u8],
    trains: &[StudyTrain],
    contact: &[ContactLevel],
    k_p: &[f64],
    c_p: &[f64],
    profiles: u32,
) -> SensitivitySpec {
    SensitivitySpec {
        speeds_mps: speeds.to_vec(),
        track_classes: classes.to_vec(),
        trains: trains.to_vec(),
        contact: contact.to_vec(),
        railpad_stiffness_kn_per_mm: k_p.to_vec(),
        railpad_damping_kns_per_m: c_p.to_vec(),
        profiles,
        seed: 7,
        ..SensitivitySpec::default()
    }
}

/// The correlation entry of two variables by name.
fn r(report: &SensitivityReport, a: &str, b: &str) -> Option<f64> {
    let i = report.variables.iter().position(|v| v == a).unwrap();
    let j = report.variables.iter().position(|v| v == b).unwrap();
    report.correlation[i][j]
}

const BOTH: [StudyTrain; 2] = [StudyTrain::AlfaPendular, StudyTrain::FreightWagon];
const EST: [ContactLevel; 1] = [ContactLevel::Est];

#[test]
fn the_matrix_is_a_correlation_matrix_and_train_type_dominates() {
    let report = run(&spec(
        &[20.0, 40.0],
        &[4, 7],
        &BOTH,
        &EST,
        &[100.0],
        &[20.0],
        2,
    ));
    assert_eq!(report.rows.len(), 2 * 2 * 2 * 2);
    assert_eq!(report.factors.len(), 6);
    assert_eq!(report.variables.len(), 7);
    assert_eq!(report.variables[6], "dynamic_load_n");
    let m = &report.correlation;
    assert_eq!(m.len(), 7);
    for (i, row) in m.iter().enumerate() {
        assert_eq!(row.len(), 7);
        for (j, &e) in row.iter().enumerate() {
            assert_eq!(e, m[j][i], "symmetric at {i},{j}");
            if let Some(v) = e {
                assert!((-1.0..=1.0).contains(&v), "{i},{j}: {v}");
            }
        }
        // Contact, k_p and c_p take one value here: undefined, reported as null.
        let varies = matches!(i, 0 | 1 | 2 | 6);
        assert_eq!(row[i], varies.then_some(1.0), "diagonal {i}");
    }
    // A balanced factorial: the factors are uncorrelated with each other.
    for (a, b) in [
        ("speed_mps", "track_class"),
        ("speed_mps", "train"),
        ("track_class", "train"),
    ] {
        assert!(r(&report, a, b).unwrap().abs() < 1e-12, "{a}, {b}");
    }
    // Train type (0 alfa-pendular, 1 freight-wagon): the two static loads are 84 kN apart, the
    // spread within a train is a few kN on classes 4 and 7, so r = (d/2)/√(d²/4 + σ²) is above
    // 0.95 for σ below 14 kN. The paper's Table 5 has +0.946.
    let r_t = r(&report, "train", "dynamic_load_n").unwrap();
    assert!(r_t > 0.95, "r(T, DL) = {r_t}");
    // And that r is the one of the rows, recomputed here from the definition.
    let t: Vec<f64> = report.rows.iter().map(|x| x.train).collect();
    let dl: Vec<f64> = report.rows.iter().map(|x| x.dynamic_load_n).collect();
    let (mt, md) = (mean(&t), mean(&dl));
    let cov: f64 = t.iter().zip(&dl).map(|(a, b)| (a - mt) * (b - md)).sum();
    let st: f64 = t.iter().map(|a| (a - mt).powi(2)).sum::<f64>().sqrt();
    let sd: f64 = dl.iter().map(|b| (b - md).powi(2)).sum::<f64>().sqrt();
    assert!((cov / (st * sd) - r_t).abs() < 1e-12);
}

#[test]
fn the_spread_over_profiles_falls_as_the_class_improves_and_the_contact_barely_matters() {
    // Paper Figure 6: at one speed, the better the class, the closer the load to the static one.
    let classes = [4, 5, 6, 7, 8];
    let report = run(&spec(
        &[40.0],
        &classes,
        &[StudyTrain::AlfaPendular],
        &[
            ContactLevel::Est,
            ContactLevel::DinPlus,
            ContactLevel::DinMinus,
        ],
        &[100.0],
        &[20.0],
        8,
    ));
    let of = |class: u8, level: ContactLevel| -> Vec<&SensitivityRow> {
        report
            .rows
            .iter()
            .filter(|x| x.track_class == class && x.contact_level == level)
            .collect()
    };
    let spread = |class: u8| -> f64 {
        let v: Vec<f64> = of(class, ContactLevel::Est)
            .iter()
            .map(|x| x.dynamic_load_n)
            .collect();
        assert_eq!(v.len(), 8);
        sample_std(&v)
    };
    let s: Vec<f64> = classes.iter().map(|&c| spread(c)).collect();
    for w in s.windows(2) {
        assert!(w[1] < w[0], "spread {s:?}");
    }
    assert!(s[0] > 100.0, "class 4 has a spread: {s:?}");
    // The model is linear in the unevenness and profile i has the same phases in every class:
    // the dynamic part scales with the amplitude √A, so the spreads are in the ratio √(A/A').
    for (i, &c) in classes.iter().enumerate().take(4) {
        let a = |c: u8| TrackClass::parse("c", i64::from(c)).unwrap().a();
        let want = (a(c) / a(4)).sqrt();
        assert!(
            (s[i] / s[0] - want).abs() < 1e-9,
            "class {c}: {}",
            s[i] / s[0]
        );
    }
    assert!(s[4] < 1e-6, "class 8 has no spread: {}", s[4]);
    // Paper Figure 5: over the contact levels of Table 4 the load changes by at most 0.03 %.
    for &c in &classes {
        for (e, (p, m)) in of(c, ContactLevel::Est).iter().zip(
            of(c, ContactLevel::DinPlus)
                .iter()
                .zip(of(c, ContactLevel::DinMinus)),
        ) {
            let v = [e.dynamic_load_n, p.dynamic_load_n, m.dynamic_load_n];
            let range = v.iter().copied().fold(f64::MIN, f64::max)
                - v.iter().copied().fold(f64::MAX, f64::min);
            assert!(range / e.static_load_n < 3e-4, "class {c}: {v:?}");
        }
    }
}

#[test]
fn railpads_matter_little() {
    // Paper Figure 7 and Table 5 (|r| = 0.005 for k_p, 0.08 for c_p), at 20 m/s.
    let report = run(&spec(
        &[20.0],
        &[4, 6, 7, 8],
        &BOTH,
        &EST,
        &[40.0, 100.0, 500.0],
        &[10.0, 30.0],
        2,
    ));
    // The railpads move the load by at most ~3 kN (below), against an 84 kN step between the
    // trains and tens of kN between profiles on class 4: |r| stays below 0.05.
    for f in ["railpad_stiffness_kn_per_mm", "railpad_damping_kns_per_m"] {
        let v = r(&report, f, "dynamic_load_n").unwrap();
        assert!(v.abs() < 0.05, "r({f}, DL) = {v}");
    }
    // Every (train, class, profile) across its six railpads: the load changes by less than 2 % of
    // the static load (measured: 1.4 % for the wagon on class 4, whose dynamic part is the
    // largest; under 0.01 % for the Alfa Pendular).
    let mut worst: f64 = 0.0;
    for t in BOTH {
        for c in [4, 6, 7, 8] {
            for p in 0..2 {
                let v: Vec<f64> = report
                    .rows
                    .iter()
                    .filter(|x| x.train_name == t.as_str() && x.track_class == c && x.profile == p)
                    .map(|x| x.dynamic_load_n)
                    .collect();
                assert_eq!(v.len(), 6);
                let q = report
                    .rows
                    .iter()
                    .find(|x| x.train_name == t.as_str())
                    .unwrap();
                let range = v.iter().copied().fold(f64::MIN, f64::max)
                    - v.iter().copied().fold(f64::MAX, f64::min);
                worst = worst.max(range / q.static_load_n);
            }
        }
    }
    assert!(worst < 0.02, "largest change over the railpads: {worst}");
}

#[test]
fn a_smooth_track_gives_the_static_load_at_any_speed() {
    // Class 8 (A = 0): no unevenness, so each wheel force is its static load; the pairs then read
    // Q less the rail inertia of a load moving at constant speed over the gap, a few 1e-4 of Q
    // (the one beam is continuously supported: no sleeper-passing excitation).
    let report = run(&spec(
        &[5.0, 40.0],
        &[8],
        &BOTH,
        &[ContactLevel::Est, ContactLevel::DinPlus],
        &[100.0],
        &[20.0],
        2,
    ));
    assert_eq!(report.rows.len(), 2 * 2 * 2 * 2);
    for x in &report.rows {
        let dev = x.dynamic_load_n / x.static_load_n - 1.0;
        assert!(
            dev.abs() < 1e-3,
            "{} at {} m/s: {dev}",
            x.train_name,
            x.speed_mps
        );
        for a in &x.axle_dynamic_loads_n {
            assert!((a / x.static_load_n - 1.0).abs() < 1e-3);
        }
    }
    assert_eq!(report.rows[0].static_load_n, 130_000.0);
    assert_eq!(report.rows.last().unwrap().static_load_n, 214_000.0);
}

#[test]
fn a_cell_is_the_passage_the_calibration_and_a_fresh_set_up_give() {
    // Second method: the calibration's profile i is the same class profile (stream i of the seed)
    // through the same model, built by calibration.rs; the din+ cell against a set-up built from
    // scratch with the overridden contact spring (the study re-solves the stored couplings).
    let report = run(&spec(
        &[40.0],
        &[4],
        &[StudyTrain::FreightWagon],
        &[ContactLevel::Est, ContactLevel::DinPlus],
        &[200.0],
        &[30.0],
        3,
    ));
    let cal = calibrate(
        &CalibrationSpec {
            engine: Default::default(),
            vehicle: Vehicle::preset("freight-wagon").unwrap(),
            axle_loads_n: None,
            track_class: TrackClass::parse("c", 4).unwrap(),
            speed_mps: 40.0,
            profiles: 3,
            seed: 7,
            method: CalibrationMethod::Vehicle,
            site: SiteInput::default(),
            track: TrackInput::default(),
        },
        &no_progress,
    )
    .unwrap();
    let est: Vec<&SensitivityRow> = report
        .rows
        .iter()
        .filter(|x| x.contact_level == ContactLevel::Est)
        .collect();
    for (i, x) in est.iter().enumerate() {
        for (a, got) in x.axle_dynamic_loads_n.iter().enumerate() {
            let want = cal.samples_n[a][i];
            assert!((got - want).abs() < 1e-6 * want, "profile {i} axle {a}");
        }
    }
    // Table 4: the wagon's class-4 K_h,din+ is 1.396e6 kN/m per wheel.
    let track = Track::from_input(&TrackInput {
        railpad: Some(RailpadInput {
            stiffness_n_per_m: 2.0e8,
            damping_ns_per_m: 3.0e4,
        }),
        ..TrackInput::default()
    })
    .unwrap();
    let site = Site::from_input(&SiteInput::default()).unwrap();
    let spectrum = Spectrum::of_class(TrackClass::parse("c", 4).unwrap());
    let vehicle = LoadedVehicle::new(Vehicle::preset("freight-wagon").unwrap())
        .with_wheel_contact_stiffness("k", 1.396e9)
        .unwrap();
    let setup = PassageSetup::new(
        &track,
        &vehicle,
        40.0,
        &spectrum.wavenumbers,
        site.gap_m,
        false,
    )
    .unwrap();
    let readings = ReadingModel::new(&setup, &site);
    let plus: Vec<&SensitivityRow> = report
        .rows
        .iter()
        .filter(|x| x.contact_level == ContactLevel::DinPlus)
        .collect();
    for (i, x) in plus.iter().enumerate() {
        assert_eq!(x.contact_stiffness_kn_per_m, 1.396e6);
        let want = readings.p_dyn(&spectrum.profile(7, i as u64).phasors());
        for (got, w) in x.axle_dynamic_loads_n.iter().zip(&want) {
            assert!((got - w).abs() < 1e-6 * w, "profile {i}");
        }
    }
}

#[test]
fn the_study_cancels_and_counts_cells() {
    let s = spec(&[20.0], &[4, 7], &BOTH, &EST, &[100.0], &[20.0], 1);
    assert_eq!(s.cells(), 4);
    let seen = std::sync::Mutex::new(Vec::new());
    let report = sensitivity(&s, &|d, t| {
        seen.lock().unwrap().push((d, t));
        true
    })
    .unwrap();
    assert_eq!(report.cells, 4);
    let seen = seen.into_inner().unwrap();
    assert_eq!(seen.first(), Some(&(0, 4)));
    assert_eq!(seen.iter().map(|x| x.0).max(), Some(4));
    let e = sensitivity(&s, &|_, _| false).unwrap_err();
    assert_eq!(e, railwim::wim::WimError::Cancelled);
}

#[test]
fn bad_specs_are_refused_naming_the_field() {
    let field = |s: SensitivitySpec| s.check().unwrap_err().field;
    let d = SensitivitySpec::default;
    assert_eq!(
        field(SensitivitySpec {
            speeds_mps: vec![],
            ..d()
        }),
        "speeds_mps"
    );
    assert_eq!(
        field(SensitivitySpec {
            trains: vec![],
            ..d()
        }),
        "trains"
    );
    assert_eq!(
        field(SensitivitySpec {
            contact: vec![],
            ..d()
        }),
        "contact"
    );
    assert_eq!(
        field(SensitivitySpec {
            track_classes: vec![4, 9],
            ..d()
        }),
        "track_classes[1]"
    );
    assert_eq!(
        field(SensitivitySpec {
            speeds_mps: vec![5.0, 5.0],
            ..d()
        }),
        "speeds_mps[1]"
    );
    assert_eq!(
        field(SensitivitySpec {
            railpad_damping_kns_per_m: vec![-1.0],
            ..d()
        }),
        "railpad_damping_kns_per_m[0]"
    );
    // The JSON form refuses unknown fields and names outside the enums.
    let bad: Result<SensitivitySpec, _> = serde_json::from_str(r#"{"speed": [5]}"#);
    assert!(bad.is_err());
    let ok: SensitivitySpec = serde_json::from_str(r#"{"contact": ["din+", "est"]}"#).unwrap();
    assert_eq!(ok.contact, vec![ContactLevel::DinPlus, ContactLevel::Est]);
    assert_eq!(ok.speeds_mps, d().speeds_mps);
}

fn railwim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A failure: non-zero exit, nothing on stdout, exactly one line on stderr containing `needle`.
fn fails_with(args: &[&str], needle: &str) {
    let mut all = vec!["study", "sensitivity"];
    all.extend_from_slice(args);
    let out = railwim(&all);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {args:?}");
    assert!(out.stdout.is_empty());
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err:?}");
    assert!(err.contains(needle), "{err:?} should mention {needle:?}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn the_cli_refuses_bad_grids_on_one_line() {
    fails_with(&["--classes", "4,9"], "track_classes[1]");
    fails_with(&["--classes", "0"], "track_classes[0]");
    fails_with(&["--trains", "alfa-pendular,tgv"], "trains[1]");
    fails_with(&["--contact", "est,hard"], "contact[1]");
    fails_with(&["--speeds", "-5"], "speeds_mps[0]");
    fails_with(&["--speeds", "10,10"], "speeds_mps[1]");
    fails_with(&["--speeds", "400"], "critical speed");
    fails_with(&["--speeds", ""], "--speeds");
    fails_with(
        &["--railpad-stiffness-kn-per-mm", "0"],
        "railpad_stiffness_kn_per_mm[0]",
    );
    fails_with(&["--railpad-stiffness-kn-per-mm", "1e9"], "at most");
    fails_with(
        &["--railpad-damping-kns-per-m", "-1"],
        "railpad_damping_kns_per_m[0]",
    );
    fails_with(&["--profiles", "0"], "profiles");
    // The default grid's 1,728 cells × 100 profiles is above the 50,000 passages a study runs.
    fails_with(&["--profiles", "100"], "50000");
}

#[test]
fn the_cli_prints_the_three_fields_of_the_document() {
    let out = railwim(&[
        "study",
        "sensitivity",
        "--speeds",
        "10",
        "--classes",
        "5,8",
        "--trains",
        "freight-wagon",
        "--contact",
        "est,din-",
        "--railpad-stiffness-kn-per-mm",
        "100",
        "--railpad-damping-kns-per-m",
        "20",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["factors"].as_array().unwrap().len(), 6);
    assert_eq!(v["rows"].as_array().unwrap().len(), 4);
    assert_eq!(v["correlation"].as_array().unwrap().len(), 7);
    let row = &v["rows"][1];
    assert_eq!(row["contact_level"], "din-");
    assert_eq!(row["contact"], -1.0);
    // Table 4: the wagon's class-5 K_h,din− is 1.402e6 kN/m.
    assert_eq!(row["contact_stiffness_kn_per_m"], 1.402e6);
    for f in v["factors"].as_array().unwrap() {
        assert!(row.get(f.as_str().unwrap()).is_some(), "row has {f}");
    }
    // Class 8 (rows 2 and 3): the static 214 kN within 1e-3 (the smooth-track test above).
    for row in &v["rows"].as_array().unwrap()[2..] {
        assert_eq!(row["track_class"], 8);
        let dl = row["dynamic_load_n"].as_f64().unwrap();
        assert!((dl / 214_000.0 - 1.0).abs() < 1e-3, "{dl}");
    }
}
