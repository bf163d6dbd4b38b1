//! Weighing a train (docs/model.md §8): which calibration judges each vehicle, the train total's
//! covariance across vehicles against the paired samples, the one-vehicle train against the
//! single-vehicle estimate, the full-correlation bound, the mass-per-metre verdict and the
//! measured coverage.

use railwim::model::warning::WarningCode;
use std::sync::OnceLock;

use railwim::model::site::{ReadingModel, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::unevenness::{HarmonicInput, ProfileInput, TrackClass};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::band::{BandCalibration, CalibrationDocument, calibrate_band};
use railwim::wim::calibration::{
    Calibration, CalibrationMethod, CalibrationModel, CalibrationSpec, calibrate,
};
use railwim::wim::estimate::{
    EstimateOptions, Estimator, GRAVITY_MPS2, LimitStatus, PassageInput, ReadingsPassage, estimate,
};
use railwim::wim::no_progress;
use railwim::wim::simulation::{TrainSpec, simulate_train};
use railwim::wim::stats::sample_std;
use railwim::wim::train::coverage::{TrainCoverageSpec, TrainTruth, train_coverage};
use railwim::wim::train::{
    CovarianceBasis, Direction, Identification, TrainAxles, TrainEstimate, TrainPassage,
    UnweighedReason, VehicleGroup, estimate_train,
};

const PAIRS: usize = 6;

fn spec(vehicle: &str, speed: f64, seed: u64, method: CalibrationMethod) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).unwrap(),
        axle_loads_n: None,
        track_class: TrackClass::parse("track_class", 7).unwrap(),
        speed_mps: speed,
        profiles: 50,
        seed,
        method,
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

fn single(vehicle: &str, speed: f64, seed: u64, method: CalibrationMethod) -> Calibration {
    calibrate(&spec(vehicle, speed, seed, method), &no_progress).unwrap()
}

struct Cals {
    wagon_band: BandCalibration,
    wagon_20: Calibration,
    alfa_18: Calibration,
    alfa_20: Calibration,
    alfa_20_other_seed: Calibration,
    mm_20: Calibration,
}

/// The calibrations of these tests, made once: all on seed 7's 50 class-7 profiles but one.
fn cals() -> &'static Cals {
    static C: OnceLock<Cals> = OnceLock::new();
    C.get_or_init(|| Cals {
        wagon_band: calibrate_band(
            &spec("freight-wagon", 0.0, 7, CalibrationMethod::Vehicle),
            &[15.0, 25.0],
            &no_progress,
        )
        .unwrap(),
        wagon_20: single("freight-wagon", 20.0, 7, CalibrationMethod::Vehicle),
        alfa_18: single("alfa-pendular", 18.0, 7, CalibrationMethod::Vehicle),
        alfa_20: single("alfa-pendular", 20.0, 7, CalibrationMethod::Vehicle),
        alfa_20_other_seed: single("alfa-pendular", 20.0, 8, CalibrationMethod::Vehicle),
        mm_20: single("freight-wagon", 20.0, 7, CalibrationMethod::MovingMass),
    })
}

fn lookup(name: &str) -> Option<Vehicle> {
    Vehicle::preset(name)
}

/// A train of the named presets at `speed`, each axle read `PAIRS` times at `load(v, a)`.
fn train(names: &[&str], speed: f64, load: &dyn Fn(usize, usize) -> f64) -> TrainAxles {
    let mut vehicles = Vec::new();
    let mut readings = Vec::new();
    for (v, n) in names.iter().enumerate() {
        let na = Vehicle::preset(n).unwrap().axles.len();
        vehicles.push(VehicleGroup {
            first_axle: readings.len(),
            axle_count: na,
            identification: Identification::Given,
            candidates: vec![n.to_string()],
        });
        for a in 0..na {
            // A spread along the site, so that n readings are really averaged.
            readings.push(
                (0..PAIRS)
                    .map(|p| load(v, a) + 100.0 * (p as f64 - 2.5))
                    .collect(),
            );
        }
    }
    TrainAxles {
        direction: Direction::Up,
        speeds_mps: vec![speed; readings.len()],
        readings_n: readings,
        axle_positions_m: None,
        unsprung_mass_kg: None,
        noise_from_signals: None,
        rail_noise_from_signals: None,
        vehicles,
        warnings: Vec::new(),
        rails: None,
        record: None,
        impacts: None,
        wheel_impacts: None,
    }
}

fn docs(list: &[CalibrationDocument]) -> Vec<CalibrationDocument> {
    list.to_vec()
}

fn weigh(cals: &[CalibrationDocument], t: &TrainAxles) -> TrainEstimate {
    estimate_train(cals, t, &lookup, &EstimateOptions::default()).unwrap()
}

fn flat(_: usize, _: usize) -> f64 {
    150_000.0
}

#[test]
fn each_vehicle_is_judged_by_the_calibration_that_applies_at_its_speed() {
    let c = cals();
    let all = docs(&[
        c.wagon_band.clone().into(),
        c.wagon_20.clone().into(),
        c.alfa_18.clone().into(),
        c.mm_20.clone().into(),
    ]);
    // At 20 m/s: the wagons by the band (inside 15–25), the Alfa by its single-speed calibration
    // at 18 m/s, 11 % off, so warned.
    let e = weigh(
        &all,
        &train(
            &["freight-wagon", "alfa-pendular", "freight-wagon"],
            20.0,
            &flat,
        ),
    );
    let picked: Vec<(usize, CalibrationMethod)> = e
        .vehicles
        .iter()
        .map(|v| (v.calibration.unwrap(), v.method.unwrap()))
        .collect();
    assert_eq!(
        picked,
        [
            (0, CalibrationMethod::Vehicle),
            (2, CalibrationMethod::Vehicle),
            (0, CalibrationMethod::Vehicle)
        ]
    );
    assert_eq!(e.vehicles[0].interpolated_between_mps, Some([15.0, 25.0]));
    assert_eq!(e.vehicles[1].calibration_speed_mps, Some(18.0));
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::SpeedMismatch && w.vehicles == [1]),
        "{:?}",
        e.warnings
    );
    // At 30 m/s the band does not cover the wagon: its single-speed calibration; the Alfa, with
    // only the 18 m/s one of its type, still by that one (never by the wagon's).
    let e = weigh(
        &all,
        &train(&["freight-wagon", "alfa-pendular"], 30.0, &flat),
    );
    assert_eq!(e.vehicles[0].calibration, Some(1));
    assert_eq!(e.vehicles[1].calibration, Some(2));
    // Without a calibration of its type, the Alfa falls to the moving mass through M_r/M_s.
    let some = docs(&[c.wagon_20.clone().into(), c.mm_20.clone().into()]);
    let e = weigh(
        &some,
        &train(&["freight-wagon", "alfa-pendular"], 20.0, &flat),
    );
    assert_eq!(e.vehicles[0].calibration, Some(0));
    assert_eq!(e.vehicles[1].calibration, Some(1));
    assert_eq!(e.vehicles[1].method, Some(CalibrationMethod::MovingMass));
    let r = 1711.0 / c.mm_20.unsprung_mass_kg[0];
    for a in e.axles[2..].iter().flatten() {
        assert!((a.mass_ratio - r).abs() < 1e-12, "{}", a.mass_ratio);
    }
    // An unidentified vehicle: the moving mass with M_r = M_s assumed, flagged; null name.
    let mut t = train(&["freight-wagon", "alfa-pendular"], 20.0, &flat);
    t.vehicles[1].identification = Identification::Unidentified;
    t.vehicles[1].candidates.clear();
    let e = weigh(&some, &t);
    assert_eq!(e.vehicles[1].vehicle, None);
    assert!(e.vehicles[1].running_gears.is_empty());
    assert!((e.axles[2].as_ref().unwrap().mass_ratio - 1.0).abs() < 1e-15);
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::UnsprungMassAssumed && w.vehicles == [1])
    );
}

#[test]
fn a_vehicle_without_an_applicable_calibration_is_left_unweighed_and_a_train_of_none_refused() {
    let c = cals();
    // Only the Alfa's calibration: the wagons are not judged by it, but the Alfa is weighed.
    let only_alfa = docs(&[c.alfa_20.clone().into()]);
    let e = estimate_train(
        &only_alfa,
        &train(
            &["freight-wagon", "alfa-pendular", "freight-wagon"],
            20.0,
            &flat,
        ),
        &lookup,
        &EstimateOptions::default(),
    )
    .unwrap();
    assert!(!e.train.complete);
    assert_eq!(
        (e.train.vehicle_count, e.train.weighed_vehicle_count),
        (3, 1)
    );
    assert_eq!((e.train.axle_count, e.train.weighed_axle_count), (8, 4));
    for p in [0, 2] {
        let v = &e.vehicles[p];
        assert_eq!([v.estimate_n, v.min_n, v.max_n, v.k], [None; 4]);
        let u = v.unweighed.as_ref().unwrap();
        assert_eq!(u.reason, UnweighedReason::NoCalibration);
        assert_eq!(u.measured_n.len(), 2);
        let r = u.calibration_request.as_ref().unwrap();
        assert_eq!(r["vehicle"], "freight-wagon");
        assert_eq!(r["method"], "vehicle");
        assert_eq!(r["seed"], c.alfa_20.seed);
        let speeds: Vec<f64> = serde_json::from_value(r["speeds_mps"].clone()).unwrap();
        assert!(speeds[0] <= 20.0 && 20.0 <= speeds[speeds.len() - 1]);
    }
    assert!(
        e.axles[..2]
            .iter()
            .chain(&e.axles[6..])
            .all(Option::is_none)
    );
    // The totals are the weighed vehicle's.
    let alfa = &e.vehicles[1];
    assert_eq!(alfa.unweighed, None);
    assert_eq!(
        [e.train.estimate_n, e.train.min_n, e.train.max_n].map(Some),
        [alfa.estimate_n, alfa.min_n, alfa.max_n]
    );
    let grouped: Vec<_> = e
        .warnings
        .iter()
        .filter(|w| w.code == WarningCode::VehicleUnweighed)
        .collect();
    assert_eq!(grouped.len(), 1, "{:?}", e.warnings);
    assert_eq!(grouped[0].vehicles, [0, 2], "{grouped:?}");
    assert!(
        grouped[0].message.contains("(freight-wagon)"),
        "{grouped:?}"
    );
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::TrainIncomplete)
    );

    // Nothing weighable: one refusal, naming the type once, short.
    let err = estimate_train(
        &only_alfa,
        &train(&["freight-wagon"; 10], 20.0, &flat),
        &lookup,
        &EstimateOptions::default(),
    )
    .unwrap_err();
    assert_eq!(err.field, "calibration_ids");
    assert_eq!(
        err.message.matches("freight-wagon").count(),
        1,
        "{}",
        err.message
    );
    assert!(err.message.contains("20.00 m/s ×10"), "{}", err.message);
    assert!(err.message.len() < 400, "{}", err.message);

    // A calibration named like the wagon but of another wagon (7 m between its axles): the
    // wagon's own 6 m spacing does not match it, so it is not applied.
    let mut other = Vehicle::preset("freight-wagon").unwrap().def().clone();
    other.axles[1].x_m = -7.0;
    for s in &mut other.suspensions {
        if s.x_m == -6.0 {
            s.x_m = -7.0;
        }
    }
    let other = other.check().unwrap();
    let mut s = spec("freight-wagon", 20.0, 7, CalibrationMethod::Vehicle);
    s.vehicle = other;
    let impostor = calibrate(&s, &no_progress).unwrap();
    let err = estimate_train(
        &docs(&[impostor.into()]),
        &train(&["freight-wagon"], 20.0, &flat),
        &lookup,
        &EstimateOptions::default(),
    )
    .unwrap_err();
    assert_eq!(err.field, "calibration_ids");
    assert!(err.message.contains("does not fit"), "{}", err.message);
    assert!(err.message.contains("6.000 m"), "{}", err.message);

    // An unidentified vehicle with only vehicle-method calibrations: refused, saying why.
    let mut t = train(&["freight-wagon"], 20.0, &flat);
    t.vehicles[0].identification = Identification::Unidentified;
    t.vehicles[0].candidates.clear();
    let err = estimate_train(
        &docs(&[c.wagon_20.clone().into()]),
        &t,
        &lookup,
        &EstimateOptions::default(),
    )
    .unwrap_err();
    assert_eq!(err.field, "calibration_ids");
    assert!(err.message.contains("unidentified"), "{}", err.message);
    assert!(err.message.contains("moving-mass"), "{}", err.message);
}

#[test]
fn the_train_total_variance_is_the_variance_of_the_sum_over_the_paired_profiles() {
    let c = cals();
    // Wagons by the band (interpolated at 20 m/s), the Alfa by its single speed: both on seed 7.
    let all = docs(&[c.wagon_band.clone().into(), c.alfa_20.clone().into()]);
    let names = ["freight-wagon", "alfa-pendular", "freight-wagon"];
    let e = weigh(&all, &train(&names, 20.0, &flat));
    assert_eq!(e.covariance, CovarianceBasis::Paired);
    let sd = (e.train.max_n - e.train.min_n) / (2.0 * e.train.k);
    // The second method: the per-profile sum of every axle's sample, its sample Std.
    let (wagon, _) = c.wagon_band.at(20.0).unwrap();
    let n = c.alfa_20.profiles as usize;
    let sums: Vec<f64> = (0..n)
        .map(|p| {
            names
                .iter()
                .map(|v| {
                    let cal = if *v == "freight-wagon" {
                        &wagon
                    } else {
                        &c.alfa_20
                    };
                    cal.samples_n.iter().map(|s| s[p]).sum::<f64>()
                })
                .sum()
        })
        .collect();
    let want = sample_std(&sums);
    assert!((sd - want).abs() < 1e-9 * want, "{sd} vs {want}");
    // And it is far from independence: identical wagons on one profile move together.
    let indep: f64 = e
        .vehicles
        .iter()
        .map(|v| ((v.max_n.unwrap() - v.min_n.unwrap()) / (2.0 * v.k.unwrap())).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        (sd - indep).abs() > 0.05 * sd,
        "{sd} vs independent {indep}"
    );
    // The mean axle load's interval is the train's over its axle count.
    assert!((e.train.mean_axle_load_max_n - e.train.max_n / 8.0).abs() < 1e-9);
    // A bogie of the Alfa: its two axles with their covariance (second method again).
    let g = &e.vehicles[1].running_gears[0];
    assert_eq!(g.axles, vec![2, 3]);
    let gsums: Vec<f64> = (0..n)
        .map(|p| c.alfa_20.samples_n[0][p] + c.alfa_20.samples_n[1][p])
        .collect();
    let gsd = (g.max_n - g.min_n) / (2.0 * e.vehicles[1].k.unwrap());
    assert!((gsd - sample_std(&gsums)).abs() < 1e-9 * gsd);
}

#[test]
fn a_train_of_one_vehicle_gives_the_single_vehicle_estimate() {
    let c = cals();
    for (cal, estimator) in [
        (&c.wagon_20, Estimator::Coherent),
        (&c.wagon_20, Estimator::PaperEq7),
        (&c.mm_20, Estimator::Coherent),
        (&c.mm_20, Estimator::PaperEq7),
    ] {
        let t = train(&["freight-wagon"], 20.0, &|_, a| {
            140_000.0 + 9_000.0 * a as f64
        });
        let one = estimate(
            cal,
            &PassageInput::Readings(ReadingsPassage {
                speed_mps: 20.0,
                pair_readings_n: t.readings_n.clone(),
                unsprung_mass_kg: None,
                rails: None,
            }),
            EstimateOptions {
                estimator,
                noise_n: Some(300.0),
                ..EstimateOptions::default()
            },
        )
        .unwrap();
        let e = estimate_train(
            &docs(&[cal.clone().into()]),
            &t,
            &lookup,
            &EstimateOptions {
                estimator,
                noise_n: Some(300.0),
                ..EstimateOptions::default()
            },
        )
        .unwrap();
        assert_eq!(
            e.axles,
            one.axles.iter().cloned().map(Some).collect::<Vec<_>>()
        );
        let v = &e.vehicles[0];
        assert_eq!(
            [v.estimate_n.unwrap(), v.min_n.unwrap(), v.max_n.unwrap()],
            [one.vehicle.estimate_n, one.vehicle.min_n, one.vehicle.max_n]
        );
        assert_eq!(
            [e.train.estimate_n, e.train.min_n, e.train.max_n],
            [one.vehicle.estimate_n, one.vehicle.min_n, one.vehicle.max_n]
        );
        assert_eq!(v.k, Some(one.k));
    }
}

#[test]
fn calibrations_on_other_profiles_fall_back_to_the_full_correlation_bound() {
    let c = cals();
    let unpaired = docs(&[
        c.wagon_20.clone().into(),
        c.alfa_20_other_seed.clone().into(),
    ]);
    let e = weigh(
        &unpaired,
        &train(&["freight-wagon", "alfa-pendular"], 20.0, &flat),
    );
    assert_eq!(e.covariance, CovarianceBasis::FullCorrelationBound);
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::CalibrationsUnpaired)
    );
    let sd = |lo: f64, hi: f64, k: f64| (hi - lo) / (2.0 * k);
    let total = sd(e.train.min_n, e.train.max_n, e.train.k);
    let parts: f64 = e
        .vehicles
        .iter()
        .map(|v| sd(v.min_n.unwrap(), v.max_n.unwrap(), v.k.unwrap()))
        .sum();
    assert!(
        (total - parts).abs() < 1e-9 * parts,
        "{total} vs Σσ {parts}"
    );
    // Paired (same seed), the same train's σ is below that bound (the vehicles are not fully
    // correlated).
    let paired = docs(&[c.wagon_20.clone().into(), c.alfa_20.clone().into()]);
    let p = weigh(
        &paired,
        &train(&["freight-wagon", "alfa-pendular"], 20.0, &flat),
    );
    let ps: f64 = p
        .vehicles
        .iter()
        .map(|v| sd(v.min_n.unwrap(), v.max_n.unwrap(), v.k.unwrap()))
        .sum();
    assert!(sd(p.train.min_n, p.train.max_n, p.train.k) < ps);
}

#[test]
fn the_mass_per_metre_verdict_reads_the_vehicle_interval_over_its_length() {
    let c = cals();
    let (wagon, _) = c.wagon_band.at(20.0).unwrap();
    // 6.5 m over buffers; class E2: 25 t per axle, 6.4 t/m.
    let long = |name: &str| {
        let mut d = Vehicle::preset(name)?.def().clone();
        d.length_over_buffers_m = Some(6.5);
        d.check().ok()
    };
    // Readings Q + P_dyn,s give estimates of exactly Q: axles of 20 t (40 t / 6.5 m = 6.15 t/m,
    // within) and of 22 t (6.77 t/m, over, while each axle is within 25 t).
    let t_of = |v: usize| if v == 0 { 20.0 } else { 22.0 };
    let t = train(&["freight-wagon", "freight-wagon"], 20.0, &|v, a| {
        t_of(v) * 1000.0 * GRAVITY_MPS2 + wagon.p_dyn_n[a]
    });
    let opts = EstimateOptions {
        line_category: Some("E2".parse().unwrap()),
        ..EstimateOptions::default()
    };
    let e = estimate_train(&docs(&[c.wagon_band.clone().into()]), &t, &long, &opts).unwrap();
    for (v, w) in e.vehicles.iter().enumerate() {
        let m = w.mass_per_metre.unwrap();
        let tonnes = 2.0 * t_of(v);
        assert!((w.estimate_n.unwrap() / GRAVITY_MPS2 / 1000.0 - tonnes).abs() < 1e-9);
        assert!((m.estimate_t_per_m - tonnes / 6.5).abs() < 1e-9);
        assert!((m.max_t_per_m - w.max_n.unwrap() / GRAVITY_MPS2 / 1000.0 / 6.5).abs() < 1e-12);
        let l = w.limit.as_ref().unwrap();
        assert_eq!(l.mass_per_metre_limit_t_per_m, Some(6.4));
        assert_eq!(l.axle_status, LimitStatus::Within);
    }
    // The 22 t wagon's interval stays above 6.4 t/m (half-width a few kN on 431 kN).
    assert!(e.vehicles[1].mass_per_metre.unwrap().min_t_per_m > 6.4);
    assert_eq!(
        e.vehicles[0].limit.as_ref().unwrap().status,
        LimitStatus::Within
    );
    assert_eq!(
        e.vehicles[1].limit.as_ref().unwrap().status,
        LimitStatus::Over
    );
    let s = e.overloads.as_ref().unwrap();
    assert_eq!(s.over.len(), 1);
    assert_eq!(s.over[0].position, 1);
    assert!(s.possibly_over.is_empty());
    // Without a known length: no mass per metre, the axle verdict alone, and a warning.
    let e = estimate_train(&docs(&[c.wagon_band.clone().into()]), &t, &lookup, &opts).unwrap();
    assert!(e.vehicles[1].mass_per_metre.is_none());
    assert_eq!(
        e.vehicles[1].limit.as_ref().unwrap().status,
        LimitStatus::Within
    );
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::LengthOverBuffersUnknown)
    );
}

#[test]
fn a_train_passage_in_readings_form_reduces_to_its_axles() {
    let json = serde_json::json!({
        "speed_mps": 20.0,
        "pair_readings_n": [[1.0, 2.0], [3.0], [4.0], [5.0], [6.0], [7.0]],
        "vehicles": [
            {"vehicle": "freight-wagon", "first_axle": 0, "axle_count": 2},
            {"vehicle": "alfa-pendular", "first_axle": 2, "axle_count": 4}
        ],
        "direction": "down",
        "contact_force": {"ignored": true}
    });
    let p: TrainPassage = serde_json::from_value(json.clone()).unwrap();
    let t = p.axles().unwrap();
    assert_eq!(t.direction, Direction::Down);
    assert_eq!(t.speeds_mps, vec![20.0; 6]);
    assert_eq!(t.vehicles[1].identification, Identification::Given);
    assert_eq!(t.vehicles[1].candidates, vec!["alfa-pendular".to_string()]);
    // Vehicles must tile the axles.
    let mut bad = json;
    bad["vehicles"][1]["first_axle"] = 3.into();
    let p: TrainPassage = serde_json::from_value(bad).unwrap();
    assert_eq!(p.axles().unwrap_err().field, "passage.vehicles[1]");
}

fn coverage_spec(
    wagons: usize,
    direction: Direction,
    trials: u32,
    profiles: u32,
) -> TrainCoverageSpec {
    let mut vehicles = vec![Vehicle::preset("alfa-pendular").unwrap()];
    vehicles.extend(std::iter::repeat_n(
        Vehicle::preset("freight-wagon").unwrap(),
        wagons,
    ));
    TrainCoverageSpec {
        vehicles,
        gap_m: None,
        direction,
        track_class: TrackClass::parse("track_class", 7).unwrap(),
        speed_mps: 20.0,
        profiles,
        trials,
        seed: 3,
        load_range: (0.7, 1.1),
        noise_n: 200.0,
        confidence: 0.95,
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

/// Loads of an Alfa Pendular and wagons, distinct per axle, so that running order matters.
fn uneven_loads(spec: &TrainCoverageSpec) -> Vec<Vec<f64>> {
    spec.vehicles
        .iter()
        .enumerate()
        .map(|(v, def)| {
            def.static_loads()
                .iter()
                .enumerate()
                .map(|(a, q)| q * (0.75 + 0.05 * ((3 * v + a) % 7) as f64))
                .collect()
        })
        .collect()
}

#[test]
fn the_study_truth_is_the_simulated_coupled_train_both_ways() {
    // The study's readings against the second piece of code that solves a train passage,
    // `simulate_train` (the train solved with its pair signals, a down train mirrored there too),
    // on the trial profile given as its harmonics: an Alfa and two wagons, 44 m of axles (one
    // system), and an Alfa and three (55 m, in windows).
    for (wagons, direction) in [
        (2, Direction::Up),
        (2, Direction::Down),
        (3, Direction::Up),
        (3, Direction::Down),
    ] {
        let spec = coverage_spec(wagons, direction, 1, 1);
        let truth = TrainTruth::new(&spec).unwrap();
        let loads = uneven_loads(&spec);
        let profile = truth.profile(spec.seed, 5);
        let got = truth.readings(&loads, &profile).unwrap();
        let harmonics = profile
            .harmonics
            .iter()
            .map(|h| HarmonicInput {
                wavelength_m: 2.0 * std::f64::consts::PI / h.wavenumber_rad_m,
                amplitude_m: h.amplitude_m,
                phase_rad: h.phase_rad,
            })
            .collect();
        let sim = simulate_train(&TrainSpec {
            engine: Default::default(),
            train: truth.train(&loads).unwrap(),
            speed_mps: spec.speed_mps,
            profile: ProfileInput::Harmonics {
                harmonics,
                cross_level_harmonics: None,
            },
            site: spec.site.clone(),
            track: spec.track.clone(),
            sample_rate_hz: 5000.0,
            noise_n: 0.0,
            noise_seed: 0,
        })
        .unwrap();
        assert_eq!(sim.static_axle_loads_n, loads.concat());
        let want = &sim.pair_readings_n;
        assert_eq!(got.len(), want.len());
        let mut worst: f64 = 0.0;
        for (j, (g, w)) in got.iter().zip(want).enumerate() {
            let q = sim.static_axle_loads_n[j];
            let scale = w.iter().fold(0.0_f64, |m, r| m.max((r - q).abs()));
            for (a, b) in g.iter().zip(w) {
                worst = worst.max((a - b).abs() / scale);
            }
        }
        eprintln!(
            "{wagons} wagons {direction:?}: truth − simulate_train {worst:.2e} of the dynamic reading"
        );
        assert!(worst < 1e-9, "{wagons} wagons {direction:?}: {worst}");
    }
}

#[test]
fn the_neighbours_coupling_moves_the_readings_by_little() {
    // The second method: each vehicle alone, its single-vehicle set-up and reading model (what a
    // calibration runs), on the same profile. The coupled train differs from it by the track's
    // coupling of neighbouring vehicles only: measured here, to the scale of the windowed solve's
    // neglect (docs/numerics.md "Trains").
    let spec = coverage_spec(3, Direction::Up, 1, 1);
    let truth = TrainTruth::new(&spec).unwrap();
    let loads = uneven_loads(&spec);
    let alone: Vec<CalibrationModel> = spec
        .vehicles
        .iter()
        .map(|v| CalibrationModel::new(&spec_of(v, &spec)).unwrap())
        .collect();
    let (mut worst, mut worst_n, mut dynamic_n): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for trial in 0..4 {
        let profile = truth.profile(spec.seed, trial);
        let coupled = truth.readings(&loads, &profile).unwrap();
        let phasors = profile.phasors();
        let mut uncoupled = Vec::new();
        for (m, q) in alone.iter().zip(&loads) {
            let v = LoadedVehicle::with_loads(m.vehicle.def.clone(), Some(q), None).unwrap();
            let setup = m.setup.with_loads(&v).unwrap();
            uncoupled.extend(ReadingModel::new(&setup, &m.site).readings(&phasors));
        }
        let flat = loads.concat();
        for (j, (c, u)) in coupled.iter().zip(&uncoupled).enumerate() {
            let scale = u.iter().fold(0.0_f64, |m, r| m.max((r - flat[j]).abs()));
            let diff = c
                .iter()
                .zip(u)
                .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
            worst = worst.max(diff / scale);
            worst_n = worst_n.max(diff);
            dynamic_n = dynamic_n.max(scale);
        }
    }
    eprintln!(
        "coupled − each vehicle alone: {worst:.3e} of the dynamic reading, at most {worst_n:.1} N \
         (dynamic readings up to {dynamic_n:.0} N)"
    );
    assert!(worst > 0.0);
    assert!(worst < 0.005, "{worst}");
}

fn spec_of(v: &Vehicle, s: &TrainCoverageSpec) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: v.clone(),
        axle_loads_n: None,
        track_class: s.track_class,
        speed_mps: s.speed_mps,
        profiles: s.profiles,
        seed: s.seed,
        method: CalibrationMethod::Vehicle,
        site: s.site.clone(),
        track: s.track.clone(),
    }
}

#[test]
fn train_intervals_cover_near_nominal_and_independence_would_not() {
    // An Alfa Pendular and 8 wagons with random loads, 300 trains on fresh profiles, read from the
    // coupled train solve; every type calibrated alone on the same 400 profiles
    // (docs/validation.md "Trains"). Then 4 wagons running down, 200 trains.
    for (wagons, direction, trials) in [(8, Direction::Up, 300), (4, Direction::Down, 200)] {
        let r = train_coverage(&coverage_spec(wagons, direction, trials, 400)).unwrap();
        eprintln!("{wagons} wagons {direction:?}: {r:?}");
        assert_eq!(r.axles, 4 + 2 * wagons);
        assert_eq!(r.direction, direction);
        for (what, c) in [
            ("axle", r.axle_coverage),
            ("vehicle", r.vehicle_coverage),
            ("running gear", r.running_gear_coverage),
            ("train", r.train_coverage),
        ] {
            assert!((0.91..=0.99).contains(&c), "{what}: {c}");
        }
        // Independence across vehicles narrows the train's interval and loses its coverage.
        assert!(
            r.mean_train_width_independent_pct < 0.6 * r.mean_train_width_pct,
            "{r:?}"
        );
        assert!(
            r.train_coverage_independent < r.train_coverage - 0.15,
            "{r:?}"
        );
    }
}

#[test]
#[ignore = "heavy: run with --ignored (docs/validation.md \"Trains\")"]
fn train_coverage_heavy() {
    for (wagons, direction) in [
        (4, Direction::Up),
        (20, Direction::Up),
        (20, Direction::Down),
    ] {
        let r = train_coverage(&coverage_spec(wagons, direction, 4000, 1000)).unwrap();
        eprintln!("{wagons} wagons {direction:?}: {r:?}");
        // The wagon at 20 m/s over-covers alone too (0.965, docs/validation.md "Coverage").
        assert!((0.93..=0.98).contains(&r.train_coverage), "{r:?}");
        assert!(
            r.train_coverage_independent < r.train_coverage - 0.15,
            "{r:?}"
        );
    }
}

#[test]
fn a_study_gap_outside_the_train_bounds_is_refused_naming_gap_m() {
    for gap in [0.1, 150.0, f64::NAN] {
        let mut s = coverage_spec(1, Direction::Down, 1, 1);
        s.gap_m = Some(gap);
        let e = TrainTruth::new(&s).unwrap_err();
        assert_eq!(e.field, "gap_m", "{gap}: {e}");
    }
    // A named gap inside the bounds moves the second vehicle's axles by exactly its difference.
    let mut s = coverage_spec(1, Direction::Up, 1, 1);
    s.gap_m = Some(7.5);
    let t = TrainTruth::new(&s).unwrap();
    let train = t.train(&uneven_loads(&s)).unwrap();
    let x = train.axle_positions();
    let alfa = Vehicle::preset("alfa-pendular").unwrap().axle_positions();
    assert_eq!(x[4], alfa[3] - 7.5);
    assert_eq!(x[5], x[4] - 6.0);
}

#[test]
fn a_vehicle_outside_its_band_asks_for_a_band_over_its_speed() {
    let c = cals();
    // The wagon band covers 15–25 m/s; at 30 m/s the wagon is not weighed, the Alfa (by its
    // 20 m/s calibration, with a warning) is.
    let some = docs(&[c.wagon_band.clone().into(), c.alfa_20.clone().into()]);
    let e = weigh(
        &some,
        &train(&["freight-wagon", "alfa-pendular"], 30.0, &flat),
    );
    let u = e.vehicles[0].unweighed.as_ref().unwrap();
    assert_eq!(u.reason, UnweighedReason::SpeedOutsideBand);
    let r = u.calibration_request.as_ref().unwrap();
    let speeds: Vec<f64> = serde_json::from_value(r["speeds_mps"].clone()).unwrap();
    assert!(
        speeds[0] <= 30.0 && 30.0 <= speeds[speeds.len() - 1],
        "{speeds:?}"
    );
    assert!(e.vehicles[1].unweighed.is_none());
    // Only the band, only wagons: nothing to weigh, and it is the speed that is missing.
    let err = estimate_train(
        &docs(&[c.wagon_band.clone().into()]),
        &train(&["freight-wagon"; 3], 30.0, &flat),
        &lookup,
        &EstimateOptions::default(),
    )
    .unwrap_err();
    assert_eq!(err.field, "speed_mps", "{}", err.message);
    assert!(err.message.contains("outside its band"), "{}", err.message);
}

#[test]
fn an_implausible_axle_is_never_judged_within_a_limit() {
    let c = cals();
    // Readings far below the dynamic part: negative estimates, which category E would call
    // within 25 t.
    let t = train(&["freight-wagon", "freight-wagon"], 20.0, &|v, _| {
        if v == 0 { 150_000.0 } else { -50_000.0 }
    });
    let opts = EstimateOptions {
        line_category: Some("E".parse().unwrap()),
        ..EstimateOptions::default()
    };
    let e = estimate_train(&docs(&[c.wagon_20.clone().into()]), &t, &lookup, &opts).unwrap();
    for a in e.axles[2..].iter().flatten() {
        assert!(a.estimate_n < 0.0);
        assert_eq!(a.limit.as_ref().unwrap().status, LimitStatus::PossiblyOver);
    }
    assert_eq!(
        e.vehicles[1].limit.as_ref().unwrap().status,
        LimitStatus::PossiblyOver
    );
    assert_eq!(
        e.vehicles[0].limit.as_ref().unwrap().status,
        LimitStatus::Within
    );
    let o = e.overloads.as_ref().unwrap();
    assert_eq!(
        o.possibly_over
            .iter()
            .map(|p| p.position)
            .collect::<Vec<_>>(),
        [1]
    );
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::ImplausibleAxleLoad && w.axles == [2, 3]),
        "{:?}",
        e.warnings
    );
}
