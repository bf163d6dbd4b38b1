//! Speed bands and the matching rule (docs/model.md §8): band interpolation against calibrations
//! made at the off-grid speeds themselves, coverage at off-grid speeds against grid speeds,
//! refusal outside the band, and a `vehicle` calibration refusing another train type.

use railwim::model::warning::WarningCode;
use std::process::{Command, Output};

use railwim::model::site::{ReadingModel, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::unevenness::{ProfileInput, TrackClass, UniformStream};
use railwim::model::vehicle::{LoadedVehicle, Vehicle, VehicleDef};
use railwim::wim::band::{
    BandCalibration, CalibrationDocument, CalibrationRef, DEFAULT_BAND_SPEEDS_MPS, calibrate_band,
};
use railwim::wim::calibration::{
    Calibration, CalibrationMethod, CalibrationModel, CalibrationSpec, calibrate,
};
use railwim::wim::coverage::{LOAD_STREAM_OFFSET, TRIAL_STREAM_OFFSET};
use railwim::wim::estimate::{
    EstimateOptions, PassageInput, RawPassage, ReadingsPassage, estimate, estimate_with,
};
use railwim::wim::simulation::{SimulationSpec, simulate};
use railwim::wim::{WimError, no_progress};

fn spec(vehicle: &str, profiles: u32, seed: u64) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).unwrap(),
        axle_loads_n: None,
        track_class: TrackClass::parse("track_class", 7).unwrap(),
        speed_mps: 0.0,
        profiles,
        seed,
        method: CalibrationMethod::default(),
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

fn at(s: &CalibrationSpec, v: f64) -> Calibration {
    calibrate(
        &CalibrationSpec {
            speed_mps: v,
            ..s.clone()
        },
        &no_progress,
    )
    .unwrap()
}

#[test]
fn the_default_method_is_vehicle_and_the_default_band_is_checked() {
    assert_eq!(CalibrationMethod::default(), CalibrationMethod::Vehicle);
    assert_eq!(DEFAULT_BAND_SPEEDS_MPS.len(), 9);
    // The default band is a valid band on the paper's track (checked like any other).
    let s = spec("alfa-pendular", 2, 1);
    let b = calibrate_band(&s, &DEFAULT_BAND_SPEEDS_MPS, &no_progress).unwrap();
    assert_eq!(b.speeds_mps, DEFAULT_BAND_SPEEDS_MPS.to_vec());
}

#[test]
fn a_band_is_its_single_speed_calibrations_on_the_same_profiles() {
    let s = spec("alfa-pendular", 20, 4);
    let calls = std::sync::Mutex::new(Vec::new());
    let progress = |d: usize, t: usize| {
        calls.lock().unwrap().push((d, t));
        true
    };
    let b = calibrate_band(&s, &[10.0, 20.0, 30.0], &progress).unwrap();
    assert_eq!(b.speeds_mps, vec![10.0, 20.0, 30.0]);
    for (c, v) in b.by_speed.iter().zip([10.0, 20.0, 30.0]) {
        assert_eq!(*c, at(&s, v), "by_speed at {v} is the single calibration");
    }
    let calls = calls.into_inner().unwrap();
    assert!(
        calls.iter().all(|&(_, t)| t == 60),
        "total = speeds × profiles"
    );
    assert_eq!(calls.iter().map(|c| c.0).max(), Some(60));
    // Cancelling stops it.
    let stop = |d: usize, _: usize| d < 25;
    assert_eq!(
        calibrate_band(&s, &[10.0, 20.0, 30.0], &stop),
        Err(WimError::Cancelled)
    );
    // The band document round-trips, and a single-speed document still loads as one.
    let doc: CalibrationDocument =
        serde_json::from_str(&serde_json::to_string(&b).unwrap()).unwrap();
    assert_eq!(doc, CalibrationDocument::Band(b.clone()));
    let mut old = serde_json::to_value(&b.by_speed[0]).unwrap();
    old.as_object_mut().unwrap().remove("axle_positions_m");
    let doc: CalibrationDocument = serde_json::from_value(old).unwrap();
    assert!(matches!(doc, CalibrationDocument::Single(ref c) if c.axle_positions_m.is_none()));
}

#[test]
fn band_speeds_are_checked_naming_the_element() {
    let s = spec("alfa-pendular", 2, 1);
    let field = |speeds: &[f64]| match calibrate_band(&s, speeds, &no_progress) {
        Err(WimError::Invalid(e)) => e.field,
        other => panic!("{speeds:?} accepted: {other:?}"),
    };
    assert_eq!(field(&[]), "speeds_mps");
    assert_eq!(field(&[1.0; 65]), "speeds_mps");
    assert_eq!(field(&[10.0, 10.0]), "speeds_mps[1]");
    assert_eq!(field(&[10.0, 5.0]), "speeds_mps[1]");
    assert_eq!(field(&[10.0, f64::NAN]), "speeds_mps[1]");
    assert_eq!(field(&[-1.0]), "speeds_mps[0]");
    // Above the track's critical speed (161 m/s), as a single speed would be.
    assert_eq!(field(&[10.0, 20.0, 200.0]), "speeds_mps[2]");
}

/// Interpolation error at an off-grid speed: (max |ΔP_dyn,s| / Std, max |ΔStd| / Std) over axles,
/// the band's interpolation against a calibration made at that speed on the same profiles.
fn interpolation_error(b: &BandCalibration, direct: &Calibration) -> (f64, f64) {
    let (c, _) = b.at(direct.speed_mps).unwrap();
    let mut e = (0.0_f64, 0.0_f64);
    for j in 0..c.std_n.len() {
        let std = direct.std_n[j];
        e.0 = e.0.max((c.p_dyn_n[j] - direct.p_dyn_n[j]).abs() / std);
        e.1 = e.1.max((c.std_n[j] - std).abs() / std);
    }
    e
}

#[test]
fn interpolation_agrees_with_calibrations_made_at_the_off_grid_speeds() {
    // docs/validation.md "Speed bands": the measured errors and why the tolerance.
    for (vehicle, band, off) in [
        ("alfa-pendular", [10.0, 20.0, 30.0], [15.0, 25.0]),
        ("alfa-pendular", [30.0, 35.0, 40.0], [32.5, 37.5]),
        ("freight-wagon", [10.0, 15.0, 20.0], [12.5, 17.5]),
    ] {
        let s = spec(vehicle, 100, 1);
        let b = calibrate_band(&s, &band, &no_progress).unwrap();
        for v in off {
            let direct = at(&s, v);
            let (dp, ds) = interpolation_error(&b, &direct);
            println!(
                "{vehicle} band {band:?} at {v}: |ΔP_dyn,s|/Std = {dp:.3}, |ΔStd|/Std = {ds:.3}"
            );
            let (tp, ts) = if band[1] - band[0] <= 5.0 {
                (0.1, 0.2)
            } else {
                (0.25, 0.35)
            };
            assert!(dp < tp && ds < ts, "{vehicle} at {v}: {dp} {ds}");
        }
        // At a calibrated speed the band is that calibration exactly.
        let (c, between) = b.at(band[1]).unwrap();
        assert_eq!(c, b.by_speed[1]);
        assert_eq!(between, [band[1], band[1]]);
    }
}

/// Coverage of the coherent axle intervals at `speed_mps` for a band over `seeds` × `trials`
/// passages of the Alfa Pendular on fresh profiles (the trial streams of the coverage study) at
/// random static loads 0.7–1.1 × nominal, no gauge noise; also the mean width (% of the truth).
fn band_coverage(band: &[f64], speed_mps: f64, seeds: u64, trials: u64) -> (f64, f64) {
    let (mut hit, mut n, mut width) = (0usize, 0usize, 0.0);
    for seed in 1..=seeds {
        let s = spec("alfa-pendular", 50, seed);
        let b = calibrate_band(&s, band, &no_progress).unwrap();
        let base = CalibrationModel::new(&CalibrationSpec {
            speed_mps,
            ..s.clone()
        })
        .unwrap();
        let nominal = base.vehicle.axle_loads();
        for t in 0..trials {
            let mut rng = UniformStream::new(seed, LOAD_STREAM_OFFSET + t);
            let truth: Vec<f64> = nominal
                .iter()
                .map(|q| q * (0.7 + 0.4 * rng.next_f64()))
                .collect();
            let vehicle = LoadedVehicle::with_loads(s.vehicle.clone(), Some(&truth), None).unwrap();
            let setup = base.setup.with_loads(&vehicle).unwrap();
            let profile = base.spectrum.profile(seed, TRIAL_STREAM_OFFSET + t);
            let readings = ReadingModel::new(&setup, &base.site).readings(&profile.phasors());
            let passage = PassageInput::Readings(ReadingsPassage {
                speed_mps,
                pair_readings_n: readings,
                unsprung_mass_kg: None,
                rails: None,
            });
            let e = estimate_with(
                CalibrationRef::Band(&b),
                &passage,
                Some("alfa-pendular"),
                EstimateOptions {
                    noise_n: Some(0.0),
                    ..EstimateOptions::default()
                },
            )
            .unwrap();
            for (a, q) in e.axles.iter().zip(&truth) {
                n += 1;
                hit += usize::from(a.min_n <= *q && *q <= a.max_n);
                width += (a.max_n - a.min_n) / q * 100.0;
            }
        }
    }
    (hit as f64 / n as f64, width / n as f64)
}

#[test]
fn off_grid_speeds_are_covered_as_well_as_calibrated_ones() {
    // 4 seeds × 100 trials × 4 axles = 1600 intervals per speed: a binomial standard error of
    // about 0.005 around 0.95 (more with the per-calibration spread, docs/validation.md).
    let band = [10.0, 20.0, 30.0];
    let mut grid = Vec::new();
    let mut off = Vec::new();
    for v in [10.0, 20.0, 30.0] {
        grid.push(band_coverage(&band, v, 4, 100).0);
    }
    for v in [15.0, 25.0] {
        off.push(band_coverage(&band, v, 4, 100).0);
    }
    println!("grid {grid:?} off-grid {off:?}");
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    for c in grid.iter().chain(&off) {
        assert!((0.92..=0.99).contains(c), "coverage {c}");
    }
    assert!(
        (mean(&off) - mean(&grid)).abs() < 0.03,
        "off-grid {off:?} vs grid {grid:?}"
    );
}

#[test]
fn outside_the_band_an_estimate_is_refused_naming_speed_mps() {
    let s = spec("alfa-pendular", 10, 2);
    let b = calibrate_band(&s, &[20.0, 30.0], &no_progress).unwrap();
    let passage = |v: f64| {
        PassageInput::Readings(ReadingsPassage {
            speed_mps: v,
            pair_readings_n: vec![vec![130_000.0; 6]; 4],
            unsprung_mass_kg: None,
            rails: None,
        })
    };
    for v in [19.9, 30.1, 45.0] {
        let e = estimate_with(
            CalibrationRef::Band(&b),
            &passage(v),
            None,
            Default::default(),
        )
        .unwrap_err();
        assert_eq!(e.field, "speed_mps", "{v}: {e}");
        assert!(e.message.contains("20–30 m/s"), "{e}");
    }
    // Inside: interpolated, no speed-mismatch warning (it is at the passage's speed).
    let e = estimate_with(
        CalibrationRef::Band(&b),
        &passage(24.0),
        None,
        Default::default(),
    )
    .unwrap();
    assert_eq!(e.interpolated_between_mps, Some([20.0, 30.0]));
    assert_eq!(e.calibration_speed_mps, 24.0);
    assert!(
        !e.warnings
            .iter()
            .any(|w| w.code == WarningCode::SpeedMismatch)
    );
    // A single-speed calibration keeps its speed-mismatch warning.
    let e = estimate(&b.by_speed[0], &passage(24.0), Default::default()).unwrap();
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::SpeedMismatch),
        "{:?}",
        e.warnings
    );
    // A band whose calibrations do not pair up is refused, naming the odd one.
    let mut bad = b.clone();
    bad.by_speed[1].seed = 99;
    let e = estimate_with(
        CalibrationRef::Band(&bad),
        &passage(24.0),
        None,
        Default::default(),
    )
    .unwrap_err();
    assert_eq!(e.field, "calibration.by_speed[1]");
}

fn simulated(vehicle: Vehicle, speed: f64, seed: u64) -> railwim::wim::simulation::Passage {
    simulate(&SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle,
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: speed,
        profile: ProfileInput::Synthetic {
            track_class: 7,
            seed,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 0.0,
        noise_seed: 0,
    })
    .unwrap()
}

fn raw(p: &railwim::wim::simulation::Passage) -> PassageInput {
    PassageInput::Raw(RawPassage {
        signals: p.signals.clone(),
        unsprung_mass_kg: None,
    })
}

#[test]
fn a_vehicle_calibration_refuses_another_train_type() {
    let mut s = spec("alfa-pendular", 50, 3);
    s.speed_mps = 20.0;
    let alfa = calibrate(&s, &no_progress).unwrap();
    let wagon = Vehicle::preset("freight-wagon").unwrap();
    let w = simulated(wagon.clone(), 20.0, 11);
    let named = PassageInput::Readings(ReadingsPassage {
        speed_mps: w.speed_mps,
        pair_readings_n: w.pair_readings_n.clone(),
        unsprung_mass_kg: Some(w.unsprung_mass_kg.clone()),
        rails: None,
    });
    // The wagon's simulate output names its vehicle: refused, naming passage and both names.
    let e =
        estimate_with((&alfa).into(), &named, Some(&w.vehicle), Default::default()).unwrap_err();
    assert_eq!(e.field, "passage");
    assert!(
        e.message.contains("freight-wagon") && e.message.contains("alfa-pendular"),
        "{e}"
    );
    // Its raw signals (no name): refused by their axles.
    let e = estimate(&alfa, &raw(&w), Default::default()).unwrap_err();
    assert_eq!(e.field, "passage", "{e}");
    // The Alfa Pendular's own passage, named and raw, passes; its intervals hold the truth.
    let a = simulated(Vehicle::preset("alfa-pendular").unwrap(), 20.0, 12);
    let named = PassageInput::Readings(ReadingsPassage {
        speed_mps: a.speed_mps,
        pair_readings_n: a.pair_readings_n.clone(),
        unsprung_mass_kg: None,
        rails: None,
    });
    for (p, name) in [(named, Some("alfa-pendular")), (raw(&a), None)] {
        let e = estimate_with((&alfa).into(), &p, name, Default::default()).unwrap();
        assert!(
            e.warnings
                .iter()
                .all(|w| w.code != WarningCode::AxleSpacingsUnchecked),
            "{:?}",
            e.warnings
        );
        let total: f64 = a.static_axle_loads_n.iter().sum();
        assert!(e.vehicle.min_n <= total && total <= e.vehicle.max_n);
    }
    // A moving-mass calibration applies to any axle: the wagon is estimated through M_r/M_s.
    let mm = calibrate(
        &CalibrationSpec {
            method: CalibrationMethod::MovingMass,
            ..s.clone()
        },
        &no_progress,
    )
    .unwrap();
    let with_masses = PassageInput::Raw(RawPassage {
        signals: w.signals.clone(),
        unsprung_mass_kg: Some(w.unsprung_mass_kg.clone()),
    });
    assert!(estimate(&mm, &with_masses, Default::default()).is_ok());
}

#[test]
fn raw_signals_must_match_every_axle_spacing_within_5_cm() {
    let wagon = Vehicle::preset("freight-wagon").unwrap();
    let mut s = spec("freight-wagon", 50, 5);
    s.speed_mps = 15.0;
    let cal = calibrate(&s, &no_progress).unwrap();
    let spacing = |def: &VehicleDef| def.axles[0].x_m - def.axles[1].x_m;
    let base = spacing(wagon.def());
    // The same wagon with its rear axle moved back: 3 cm passes, 30 cm is another train type.
    let moved = |dx: f64| {
        let mut def = wagon.def().clone();
        let last = def.axles.len() - 1;
        def.axles[last].x_m -= dx;
        def.name = "freight-wagon".into();
        def.check().unwrap()
    };
    let ok = simulated(moved(0.03), 15.0, 21);
    let e = estimate(&cal, &raw(&ok), Default::default()).unwrap();
    assert_eq!(e.axles.len(), 2);
    let far = simulated(moved(0.30), 15.0, 21);
    let e = estimate(&cal, &raw(&far), Default::default()).unwrap_err();
    assert_eq!(e.field, "passage");
    assert!(e.message.contains(&format!("{base:.3} m apart")), "{e}");
    // A calibration stored before axle positions were recorded: the axle count only, said so.
    let old = Calibration {
        axle_positions_m: None,
        profile_source: Default::default(),
        ..cal.clone()
    };
    let e = estimate(&old, &raw(&far), Default::default()).unwrap();
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::AxleSpacingsUnchecked
                && w.message.contains("predates recorded axle positions")),
        "{:?}",
        e.warnings
    );
}

fn railwim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn one_line_failure(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {err}");
    assert!(out.stdout.is_empty());
    assert_eq!(err.trim_end().lines().count(), 1, "{err:?}");
    assert!(err.contains(needle), "{err:?} should mention {needle:?}");
}

#[test]
fn cli_band_round_trip_and_its_refusals() {
    let dir = tempfile::tempdir().unwrap();
    let base = [
        "calibrate",
        "--vehicle",
        "freight-wagon",
        "--class",
        "7",
        "--profiles",
        "20",
    ];
    let band = railwim(&[&base[..], &["--speeds", "10,15,20"]].concat());
    assert!(
        band.status.success(),
        "{}",
        String::from_utf8_lossy(&band.stderr)
    );
    let b: serde_json::Value = serde_json::from_slice(&band.stdout).unwrap();
    assert_eq!(b["speeds_mps"], serde_json::json!([10.0, 15.0, 20.0]));
    assert_eq!(b["by_speed"].as_array().unwrap().len(), 3);
    assert_eq!(b["method"], "vehicle", "the default method");
    let band_path = dir.path().join("band.json");
    std::fs::write(&band_path, &band.stdout).unwrap();
    for (speed, inside) in [("12", true), ("25", false)] {
        let sim = railwim(&[
            "simulate",
            "--vehicle",
            "freight-wagon",
            "--speed",
            speed,
            "--class",
            "7",
            "--seed",
            "4",
        ]);
        let p = dir.path().join(format!("p{speed}.json"));
        std::fs::write(&p, &sim.stdout).unwrap();
        let args = [
            "estimate",
            "--calibration",
            band_path.to_str().unwrap(),
            "--passage",
            p.to_str().unwrap(),
        ];
        let out = railwim(&args);
        if inside {
            let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(
                e["interpolated_between_mps"],
                serde_json::json!([10.0, 15.0])
            );
        } else {
            one_line_failure(&out, "speed_mps");
        }
    }
    // An Alfa Pendular passage against the wagon band: refused, naming passage.
    let sim = railwim(&[
        "simulate",
        "--vehicle",
        "alfa-pendular",
        "--speed",
        "12",
        "--class",
        "7",
    ]);
    let p = dir.path().join("alfa.json");
    std::fs::write(&p, &sim.stdout).unwrap();
    one_line_failure(
        &railwim(&[
            "estimate",
            "--calibration",
            band_path.to_str().unwrap(),
            "--passage",
            p.to_str().unwrap(),
        ]),
        "passage",
    );
    // Exactly one of --speed and --speeds.
    one_line_failure(&railwim(&base), "exactly one of --speed");
    one_line_failure(
        &railwim(&[&base[..], &["--speed", "10", "--speeds", "10,20"]].concat()),
        "exactly one of --speed",
    );
    one_line_failure(
        &railwim(&[&base[..], &["--speeds", "20,10"]].concat()),
        "speeds_mps[1]",
    );
}
