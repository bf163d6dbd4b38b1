//! The WIM method (docs/model.md §7) against the paper's figures, closed forms, scaling laws and
//! measured coverage.

use railwim::model::site::SiteInput;
use railwim::model::track::TrackInput;
use railwim::model::unevenness::TrackClass;
use railwim::model::unevenness::{CLASS_A, GENERATOR, ProfileInput};
use railwim::model::vehicle::Vehicle;
use railwim::model::warning::WarningCode;
use railwim::wim::calibration::{Calibration, CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::coverage::{CoverageSpec, MAX_TRIALS, coverage};
use railwim::wim::estimate::{
    EstimateOptions, Estimator, LimitStatus, LineCategory, PassageInput, RawPassage,
    ReadingsPassage, estimate, normal_quantile,
};
use railwim::wim::simulation::{SimulationSpec, simulate};
use railwim::wim::{WimError, no_progress};

fn spec(vehicle: &str, class: u8, speed: f64, method: CalibrationMethod) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).unwrap(),
        axle_loads_n: None,
        track_class: TrackClass::parse("track_class", class.into()).unwrap(),
        speed_mps: speed,
        profiles: 50,
        seed: 7,
        method,
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

/// A calibration with the paper's §5.2 figures: P_dyn,s = 592 N, Std = 644.15 N, M_s = 2003 kg,
/// over 50 profiles; its samples are 25 each at mean ∓ d, d = Std √(49/50), so that their mean and
/// n − 1 Std are the paper's.
fn paper_calibration() -> Calibration {
    let d = 644.15 * (49.0_f64 / 50.0).sqrt();
    let samples: Vec<f64> = (0..50)
        .map(|i| 195_592.0 + if i % 2 == 0 { -d } else { d })
        .collect();
    Calibration {
        method: CalibrationMethod::MovingMass,
        vehicle: "alfa-pendular".into(),
        speed_mps: 40.0,
        track_class: 7,
        profiles: 50,
        seed: 0,
        generator: GENERATOR.into(),
        unsprung_mass_kg: vec![2003.0],
        static_n: vec![195_000.0],
        mean_n: vec![195_592.0],
        std_n: vec![644.15],
        p_dyn_n: vec![592.0],
        samples_n: vec![samples],
        train_unsprung_mass_kg: vec![1711.0; 4],
        site: SiteInput::default(),
        critical_speed_mps: 161.4,
        warnings: vec![],
        axle_positions_m: None,
        profile_source: Default::default(),
        wheels: None,
        support: Default::default(),
        contact: None,
    }
}

fn paper_passage() -> PassageInput {
    PassageInput::Readings(ReadingsPassage {
        speed_mps: 40.0,
        pair_readings_n: vec![vec![129_006.0; 6]],
        unsprung_mass_kg: Some(vec![1711.0]),
        rails: None,
    })
}

#[test]
fn normal_quantiles_match_the_tables() {
    assert!((normal_quantile(0.975) - 1.959_963_985).abs() < 1e-8);
    assert!((normal_quantile(0.995) - 2.575_829_304).abs() < 1e-8);
    assert!((normal_quantile(0.95) - 1.644_853_627).abs() < 1e-8);
    assert!(normal_quantile(0.5).abs() < 1e-12);
    assert!((normal_quantile(0.001) + 3.090_232_306).abs() < 1e-7);
}

#[test]
fn paper_eq7_reproduces_the_printed_interval() {
    // docs/model.md §7.3: P_dyn,w = 129,006 N, P_dyn,s = 592 N, Std = 644.15 N, 1711/2003
    // → [129,579; 130,590] N.
    let opts = EstimateOptions {
        estimator: Estimator::PaperEq7,
        ..EstimateOptions::default()
    };
    let e = estimate(&paper_calibration(), &paper_passage(), opts).unwrap();
    let a = &e.axles[0];
    assert!((a.min_n - 129_579.0).abs() < 1.0, "{}", a.min_n);
    assert!((a.max_n - 130_590.0).abs() < 1.0, "{}", a.max_n);
    // Its Q_min lies above P_dyn,w − (M_r/M_s) P_dyn,s, as docs/model.md notes.
    assert!(a.min_n > 129_006.0 - 1711.0 / 2003.0 * 592.0);
}

#[test]
fn coherent_interval_is_the_model_formula() {
    // k = t_{49,(1+c)/2} √(1 + 1/50), with t from the published tables: t_{49,0.975} = 2.009575,
    // t_{49,0.995} = 2.679952.
    let r: f64 = 1711.0 / 2003.0;
    let root = (1.0_f64 + 1.0 / 50.0).sqrt();
    for &(conf, t, noise) in &[(0.95, 2.009_575, 0.0), (0.99, 2.679_952, 300.0)] {
        let z = t * root;
        let opts = EstimateOptions {
            confidence: conf,
            noise_n: Some(noise),
            ..EstimateOptions::default()
        };
        let e = estimate(&paper_calibration(), &paper_passage(), opts).unwrap();
        let a = &e.axles[0];
        let centre = 129_006.0 - r * 592.0;
        let half = z * ((r * 644.15_f64).powi(2) + noise * noise / 6.0).sqrt();
        assert!((a.estimate_n - centre).abs() < 1e-6);
        // The tables' 7 digits allow ±5e-7 of k: under 1e-3 N on this half-width.
        assert!(
            (a.min_n - (centre - half)).abs() < 1e-2 && (a.max_n - (centre + half)).abs() < 1e-2,
            "{} {} vs ±{half}",
            a.min_n,
            a.max_n
        );
        assert!((e.k - z).abs() < 1e-6 && e.k > e.z);
    }
}

fn moving_mass_calibration(profiles: u32) -> Calibration {
    let mut s = spec("moving-mass", 7, 40.0, CalibrationMethod::MovingMass);
    s.profiles = profiles;
    calibrate(&s, &no_progress).unwrap()
}

#[test]
fn coherent_half_width_is_the_prediction_factor_times_std() {
    // A moving-mass calibration and a moving-mass passage (M_r/M_s = 1) without noise: the
    // half-width is k Std, k = t_{N−1,0.975} √(1 + 1/N): 2.009575 × 1.009950 = 2.0296 for N = 50,
    // 2.262157 × 1.048809 = 2.3725 for N = 10; the vehicle (one axle) has the same.
    let p = simulate(&SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: Vehicle::preset("moving-mass").unwrap(),
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: 40.0,
        profile: ProfileInput::Synthetic {
            track_class: 7,
            seed: 3,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 0.0,
        noise_seed: 0,
    })
    .unwrap();
    let passage = PassageInput::Readings(ReadingsPassage {
        speed_mps: p.speed_mps,
        pair_readings_n: p.pair_readings_n.clone(),
        unsprung_mass_kg: Some(p.unsprung_mass_kg.clone()),
        rails: None,
    });
    for (profiles, k) in [(50, 2.0296), (10, 2.3725)] {
        let cal = moving_mass_calibration(profiles);
        let std = cal.std_n[0];
        assert!(std > 100.0, "{std}");
        let e = estimate(&cal, &passage, EstimateOptions::default()).unwrap();
        let a = &e.axles[0];
        assert_eq!(a.mass_ratio, 1.0);
        let half = 0.5 * (a.max_n - a.min_n);
        assert!(
            (half / std - k).abs() < 1e-4,
            "N = {profiles}: {}",
            half / std
        );
        let vhalf = 0.5 * (e.vehicle.max_n - e.vehicle.min_n);
        assert!(
            (vhalf / std - k).abs() < 1e-4,
            "N = {profiles}: {}",
            vhalf / std
        );
        // Against the normal quantile of the old form: wider by k/z.
        assert!((e.z - 1.959_964).abs() < 1e-6);
    }
}

#[test]
fn a_one_profile_calibration_gives_no_prediction_interval() {
    let cal = moving_mass_calibration(1);
    let passage = paper_passage();
    let err = estimate(&cal, &passage, EstimateOptions::default()).unwrap_err();
    assert_eq!(err.field, "calibration.profiles", "{err}");
    assert!(err.to_string().contains("degrees of freedom"), "{err}");
    // Eq. 7 as printed needs no t: it still answers (with Std = 0).
    let eq7 = EstimateOptions {
        estimator: Estimator::PaperEq7,
        ..EstimateOptions::default()
    };
    assert!(estimate(&cal, &passage, eq7).is_ok());
    // Samples that are not one per profile are refused, naming the field.
    let mut bad = paper_calibration();
    bad.samples_n[0].pop();
    assert_eq!(
        estimate(&bad, &passage, EstimateOptions::default())
            .unwrap_err()
            .field,
        "calibration.samples_n[0]"
    );
    // Nor more profiles than a calibration may run (the t quantile is accurate up to there).
    let mut big = paper_calibration();
    big.profiles = 20_000;
    big.samples_n[0] = vec![195_592.0; 20_000];
    let err = estimate(&big, &passage, EstimateOptions::default()).unwrap_err();
    assert_eq!(err.to_string(), "calibration.profiles: must be 1 to 10000");
}

#[test]
fn results_record_their_generator_and_old_ones_still_load() {
    let cal = moving_mass_calibration(2);
    assert_eq!(cal.generator, GENERATOR);
    let p = noisy_passage("moving-mass", 30.0, 0.0);
    assert_eq!(p.generator, GENERATOR);
    // A calibration stored before the field existed loads, its generator "unrecorded".
    let mut old = serde_json::to_value(&cal).unwrap();
    old.as_object_mut().unwrap().remove("generator");
    let back: Calibration = serde_json::from_value(old).unwrap();
    assert_eq!(back.generator, "unrecorded");
    assert_eq!(
        Calibration {
            generator: cal.generator.clone(),
            ..back
        },
        cal
    );
    let mut old = serde_json::to_value(&p).unwrap();
    old.as_object_mut().unwrap().remove("generator");
    let back: railwim::wim::simulation::Passage = serde_json::from_value(old).unwrap();
    assert_eq!(back.generator, "unrecorded");
}

#[test]
fn track_class_and_trials_are_checked_by_their_one_rule() {
    // A calibration takes a TrackClass: the rule is the type's, at the boundary.
    for class in [0i64, 9] {
        let err = TrackClass::parse("track_class", class).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("track_class: must be 1 to 8 (got {class})")
        );
    }
    for trials in [0, MAX_TRIALS + 1] {
        let err = coverage(&CoverageSpec {
            calibration: spec("moving-mass", 7, 40.0, CalibrationMethod::MovingMass),
            trials,
            seed: 1,
            load_range: (0.7, 1.1),
            noise_n: 0.0,
            confidence: 0.95,
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "trials: must be 1 to 100000");
    }
}

#[test]
fn line_category_check_reads_the_interval() {
    // 129 kN ≈ 13.2 t: within category A (16 t); against a limit inside the interval it
    // straddles; a heavier axle is over.
    let mut opts = EstimateOptions {
        line_category: Some(LineCategory::A.into()),
        ..EstimateOptions::default()
    };
    let e = estimate(&paper_calibration(), &paper_passage(), opts).unwrap();
    assert_eq!(
        e.axles[0].limit.as_ref().unwrap().status,
        LimitStatus::Within
    );
    let heavy = PassageInput::Readings(ReadingsPassage {
        speed_mps: 40.0,
        pair_readings_n: vec![vec![16.5 * 9806.65; 6], vec![16.0 * 9806.65; 6]],
        unsprung_mass_kg: Some(vec![1711.0; 2]),
        rails: None,
    });
    opts.line_category = Some(LineCategory::A.into());
    let e = estimate(&paper_calibration(), &heavy, opts).unwrap();
    assert_eq!(e.axles[0].limit.as_ref().unwrap().status, LimitStatus::Over);
    assert_eq!(
        e.axles[1].limit.as_ref().unwrap().status,
        LimitStatus::PossiblyOver
    );
}

#[test]
fn moving_mass_on_class_7_at_40_mps_is_near_the_paper() {
    // Paper §5.2: mean 195,592 N and Std 644.15 N over 50 class-7 profiles at 40 m/s. railwim's
    // mean is within 0.5 % of 195 kN and its Std of the same order (docs/validation.md says why
    // it differs).
    let cal = calibrate(
        &spec("alfa-pendular", 7, 40.0, CalibrationMethod::MovingMass),
        &no_progress,
    )
    .unwrap();
    assert!(
        (cal.mean_n[0] / 195_000.0 - 1.0).abs() < 0.005,
        "{}",
        cal.mean_n[0]
    );
    assert!(
        cal.std_n[0] > 644.15 / 3.0 && cal.std_n[0] < 644.15 * 3.0,
        "{}",
        cal.std_n[0]
    );
    // Std as printed has the n − 1 divisor over the stored samples.
    let s = &cal.samples_n[0];
    let m = s.iter().sum::<f64>() / s.len() as f64;
    let std = (s.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (s.len() - 1) as f64).sqrt();
    assert!((std - cal.std_n[0]).abs() < 1e-9);
}

#[test]
fn calibration_spread_scales_with_the_root_of_the_track_class_parameter() {
    // The model is linear in the unevenness and every class has the same PSD shape, so with the
    // same phases the spread scales exactly as √A (docs/model.md §4).
    let base = calibrate(
        &spec("alfa-pendular", 7, 40.0, CalibrationMethod::MovingMass),
        &no_progress,
    )
    .unwrap();
    for class in [1u8, 3, 6] {
        let c = calibrate(
            &spec("alfa-pendular", class, 40.0, CalibrationMethod::MovingMass),
            &no_progress,
        )
        .unwrap();
        let expected = (CLASS_A[usize::from(class) - 1] / CLASS_A[6]).sqrt();
        assert!(
            (c.std_n[0] / base.std_n[0] / expected - 1.0).abs() < 1e-9,
            "class {class}"
        );
    }
    let smooth = calibrate(
        &spec("alfa-pendular", 8, 40.0, CalibrationMethod::MovingMass),
        &no_progress,
    )
    .unwrap();
    assert!(smooth.std_n[0] < 1e-6);
}

#[test]
fn calibration_is_bit_identical_whatever_the_thread_count() {
    let s = spec("alfa-pendular", 5, 30.0, CalibrationMethod::Vehicle);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let a = one.install(|| calibrate(&s, &no_progress)).unwrap();
    let b = three.install(|| calibrate(&s, &no_progress)).unwrap();
    assert_eq!(a, b);
}

#[test]
fn calibration_reports_progress_and_can_be_cancelled() {
    let s = spec("freight-wagon", 7, 20.0, CalibrationMethod::Vehicle);
    let last = std::sync::atomic::AtomicUsize::new(0);
    let cal = calibrate(&s, &|done, total| {
        assert_eq!(total, 50);
        last.fetch_max(done, std::sync::atomic::Ordering::Relaxed);
        true
    })
    .unwrap();
    assert_eq!(last.into_inner(), 50);
    assert_eq!(cal.samples_n[0].len(), 50);
    let r = calibrate(&s, &|done, _| done < 10);
    assert_eq!(r, Err(WimError::Cancelled));
}

fn noisy_passage(vehicle: &str, speed: f64, noise: f64) -> railwim::wim::simulation::Passage {
    simulate(&SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).unwrap(),
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: speed,
        profile: ProfileInput::Synthetic {
            track_class: 6,
            seed: 3,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: noise,
        noise_seed: 11,
    })
    .unwrap()
}

#[test]
fn speed_axles_and_spacings_are_recovered_from_noisy_raw_signals() {
    let cases = [
        ("alfa-pendular", 40.0),
        ("alfa-pendular", 12.0),
        ("freight-wagon", 20.0),
        ("moving-mass", 30.0),
    ];
    for (vehicle, speed) in cases {
        let p = noisy_passage(vehicle, speed, 400.0);
        let raw = PassageInput::Raw(RawPassage {
            signals: p.signals.clone(),
            unsprung_mass_kg: Some(p.unsprung_mass_kg.clone()),
        });
        let cal = calibrate(
            &spec(vehicle, 6, speed, CalibrationMethod::MovingMass),
            &no_progress,
        )
        .unwrap();
        let e = estimate(&cal, &raw, EstimateOptions::default()).unwrap();
        assert_eq!(e.axles.len(), p.static_axle_loads_n.len(), "{vehicle}");
        assert!(
            (e.speed_mps / speed - 1.0).abs() < 0.01,
            "{vehicle}: {} vs {speed}",
            e.speed_mps
        );
        for (got, want) in e
            .axle_positions_m
            .as_ref()
            .unwrap()
            .iter()
            .zip(&p.axle_positions_m)
        {
            assert!(
                (got - want).abs() < 0.05,
                "{vehicle}: axle at {got} vs {want}"
            );
        }
        // The readings from the pulses' central halves agree with the model's readings at the
        // pair centres within the noise and the pulse's own variation over the central half.
        for (a, want) in e.axles.iter().zip(&p.p_dyn_n) {
            assert!(
                (a.measured_n - want).abs() / want < 2e-3,
                "{vehicle}: {} vs {want}",
                a.measured_n
            );
            assert_eq!(a.readings, 6);
        }
        // The gauge noise is found from the quiet parts of the record: 400 N per sample.
        assert!(
            e.reading_noise_n > 0.0 && e.reading_noise_n < 400.0,
            "{}",
            e.reading_noise_n
        );
    }
}

#[test]
fn dead_saturated_and_noisy_pairs_are_left_out() {
    let p = noisy_passage("alfa-pendular", 30.0, 50.0);
    let mut signals = p.signals.clone();
    signals.pairs[1].load_n.iter_mut().for_each(|v| *v *= 0.001); // dead
    let clip = signals.pairs[3]
        .load_n
        .iter()
        .copied()
        .fold(f64::MIN, f64::max)
        * 0.95;
    signals.pairs[3]
        .load_n
        .iter_mut()
        .for_each(|v| *v = v.min(clip)); // saturated
    let mut rng = railwim::model::unevenness::UniformStream::new(5, 5);
    signals.pairs[4]
        .load_n
        .iter_mut()
        .for_each(|v| *v += 20_000.0 * rng.next_normal()); // noisy
    let raw = PassageInput::Raw(RawPassage {
        signals,
        unsprung_mass_kg: None,
    });
    let cal = calibrate(
        &spec("alfa-pendular", 6, 30.0, CalibrationMethod::MovingMass),
        &no_progress,
    )
    .unwrap();
    let e = estimate(&cal, &raw, EstimateOptions::default()).unwrap();
    assert_eq!(e.axles.len(), 4);
    assert!(e.axles.iter().all(|a| a.readings == 3), "{:?}", e.axles);
    for (code, pair) in [
        (WarningCode::PairDead, 1),
        (WarningCode::PairSaturated, 3),
        (WarningCode::PairNoisy, 4),
    ] {
        assert!(
            e.warnings
                .iter()
                .any(|w| w.code == code && w.pairs == [pair]),
            "{code:?}: {:?}",
            e.warnings
        );
    }
    // M_r comes from the catalogue when the passage does not carry it.
    assert!(e.axles.iter().all(|a| a.unsprung_mass_kg == 1711.0));
}

#[test]
fn a_passage_far_from_the_calibration_speed_is_flagged() {
    let cal = paper_calibration();
    let p = PassageInput::Readings(ReadingsPassage {
        speed_mps: 46.0,
        pair_readings_n: vec![vec![129_006.0; 6]],
        unsprung_mass_kg: Some(vec![1711.0]),
        rails: None,
    });
    let e = estimate(&cal, &p, EstimateOptions::default()).unwrap();
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::SpeedMismatch)
    );
}

#[test]
fn vehicle_total_uses_the_calibration_covariance() {
    // Per-axle calibration of the wagon: the vehicle's variance is Σ ρ_ij σ_i σ_j with ρ from the
    // samples, which lies strictly between independence and full correlation here.
    let cal = calibrate(
        &spec("freight-wagon", 6, 20.0, CalibrationMethod::Vehicle),
        &no_progress,
    )
    .unwrap();
    let p = PassageInput::Readings(ReadingsPassage {
        speed_mps: 20.0,
        pair_readings_n: vec![vec![214_000.0; 6]; 2],
        unsprung_mass_kg: None,
        rails: None,
    });
    let e = estimate(&cal, &p, EstimateOptions::default()).unwrap();
    // The vehicle's factor is the axles': k = t_{49,0.975} √(1 + 1/50) (table t = 2.009575).
    let z = e.k;
    assert!((z - 2.009_575 * 1.02_f64.sqrt()).abs() < 1e-6);
    let half = 0.5 * (e.vehicle.max_n - e.vehicle.min_n);
    let (s0, s1) = (cal.std_n[0], cal.std_n[1]);
    let independent = z * (s0 * s0 + s1 * s1).sqrt();
    let full = z * (s0 + s1);
    let x = &cal.samples_n;
    let (m0, m1) = (
        x[0].iter().sum::<f64>() / 50.0,
        x[1].iter().sum::<f64>() / 50.0,
    );
    let cov = x[0]
        .iter()
        .zip(&x[1])
        .map(|(a, b)| (a - m0) * (b - m1))
        .sum::<f64>()
        / 49.0;
    let expected = z * (s0 * s0 + s1 * s1 + 2.0 * cov).sqrt();
    assert!((half - expected).abs() < 1e-6 * expected);
    assert!(half != independent && half != full);
}

fn coverage_case(
    vehicle: &str,
    speed: f64,
    loads: Option<Vec<f64>>,
) -> railwim::wim::coverage::CoverageReport {
    let mut calibration = spec(vehicle, 7, speed, CalibrationMethod::Vehicle);
    calibration.axle_loads_n = loads;
    // 400 calibration profiles: with the paper's 50 the Std estimate's own ±10 % error moves the
    // conditional coverage between about 0.89 and 0.98 from one calibration to the next
    // (docs/validation.md); the study is about the estimator, not about that draw.
    calibration.profiles = 400;
    calibration.seed = 1;
    coverage(&CoverageSpec {
        calibration,
        trials: 400,
        seed: 1,
        load_range: (0.7, 1.1),
        noise_n: 0.0,
        confidence: 0.95,
    })
    .unwrap()
}

#[test]
fn coherent_intervals_cover_between_93_and_99_percent() {
    // The paper's §6 case (69.47 kN per wheel) for the wagon at 10 and 20 m/s on class 7, and the
    // Alfa Pendular at 40 m/s: 400 synthetic passages each, fresh profiles, random loads.
    let wagon = Some(vec![2.0 * 69_470.0; 2]);
    for (vehicle, speed, loads) in [
        ("freight-wagon", 10.0, wagon.clone()),
        ("freight-wagon", 20.0, wagon),
        ("alfa-pendular", 40.0, None),
    ] {
        let r = coverage_case(vehicle, speed, loads);
        let coherent = &r.estimators[0];
        let eq7 = &r.estimators[1];
        assert_eq!(coherent.estimator, Estimator::Coherent);
        eprintln!(
            "{vehicle} {speed} m/s: coherent {:.3} (vehicle {:.3}, width {:.2} %), paper-eq7 {:.3} (width {:.2} %)",
            coherent.axle_coverage,
            coherent.vehicle_coverage,
            coherent.mean_width_pct,
            eq7.axle_coverage,
            eq7.mean_width_pct
        );
        // With 400 profiles one calibration's coverage lies in about 0.93–0.98 (docs/validation.md:
        // 20 seeds per case); above 0.99 the intervals would be needlessly wide.
        assert!(
            (0.93..=0.99).contains(&coherent.axle_coverage),
            "{vehicle} {speed}: {}",
            coherent.axle_coverage
        );
        assert!(coherent.axle_intervals >= 400);
        // Eq. 7's interval has width 2 r P_dyn,s whatever Std is: it cannot cover 95 %.
        assert!(
            eq7.axle_coverage < 0.5,
            "{vehicle} {speed}: {}",
            eq7.axle_coverage
        );
    }
}

#[test]
fn pulses_are_found_in_a_long_quiet_record() {
    // The logger ran for 10 s around a 0.7 s passage: pulses are under 0.5 % of the samples.
    let p = noisy_passage("alfa-pendular", 40.0, 100.0);
    let mut signals = p.signals.clone();
    let mut rng = railwim::model::unevenness::UniformStream::new(9, 9);
    for pair in &mut signals.pairs {
        let mut padded: Vec<f64> = (0..25_000).map(|_| 100.0 * rng.next_normal()).collect();
        padded.extend(&pair.load_n);
        padded.extend((0..25_000).map(|_| 100.0 * rng.next_normal()));
        pair.load_n = padded;
    }
    let raw = PassageInput::Raw(RawPassage {
        signals,
        unsprung_mass_kg: None,
    });
    let cal = calibrate(
        &spec("alfa-pendular", 6, 40.0, CalibrationMethod::MovingMass),
        &no_progress,
    )
    .unwrap();
    let e = estimate(&cal, &raw, EstimateOptions::default()).unwrap();
    assert_eq!(e.axles.len(), 4);
    assert!((e.speed_mps / 40.0 - 1.0).abs() < 0.01);
    assert!(e.warnings.is_empty(), "{:?}", e.warnings);
}

#[test]
fn absurd_passages_are_refused_not_overflowed() {
    // Found by schemathesis: without bounds these overflowed the interval to ±inf (JSON null).
    let cal = paper_calibration();
    let huge_noise = EstimateOptions {
        noise_n: Some(1.377e308),
        ..EstimateOptions::default()
    };
    assert_eq!(
        estimate(&cal, &paper_passage(), huge_noise)
            .unwrap_err()
            .field,
        "noise_n"
    );
    for (readings, masses, field) in [
        (
            vec![vec![1.7e308; 6]],
            vec![1711.0],
            "passage.pair_readings_n[0][0]",
        ),
        (
            vec![vec![129_006.0; 6]],
            vec![1e160],
            "passage.unsprung_mass_kg[0]",
        ),
    ] {
        let p = PassageInput::Readings(ReadingsPassage {
            speed_mps: 40.0,
            pair_readings_n: readings,
            unsprung_mass_kg: Some(masses),
            rails: None,
        });
        assert_eq!(
            estimate(&cal, &p, EstimateOptions::default())
                .unwrap_err()
                .field,
            field
        );
    }
}
