//! Calibration and estimate per wheel at a two-rail site (docs/model.md §9 "Calibration and
//! estimate per wheel", docs/validation.md "Two rails"): the symmetric half, ΔQ recovered, the
//! mirror, the imbalance verdict, refusals, and the measured coverage.

use railwim::model::discrete::{ContactLaw, EngineChoice, Support};
use railwim::model::rails::Rail;
use railwim::model::site::{Rails, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::train::{Direction, Train};
use railwim::model::unevenness::TrackClass;
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::model::warning::WarningCode;
use railwim::wim::band::calibrate_band;
use railwim::wim::calibration::{
    Calibration, CalibrationMethod, CalibrationModel, CalibrationSpec, calibrate,
};
use railwim::wim::coverage::{
    RailCoverageReport, RailCoverageSpec, SideOffset, TRIAL_STREAM_OFFSET, rail_coverage,
    two_rail_passage,
};
use railwim::wim::estimate::{EstimateOptions, LimitStatus, PassageInput, estimate};
use railwim::wim::no_progress;
use railwim::wim::stats::{prediction_factor, sample_std};

fn site(rails: Rails) -> SiteInput {
    SiteInput {
        rails,
        ..SiteInput::default()
    }
}

fn spec(vehicle: &str, class: u8, speed: f64, profiles: u32, rails: Rails) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).unwrap(),
        axle_loads_n: None,
        track_class: TrackClass::parse("track_class", class.into()).unwrap(),
        speed_mps: speed,
        profiles,
        seed: 5,
        method: CalibrationMethod::Vehicle,
        site: site(rails),
        track: TrackInput::default(),
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// The readings of the calibration vehicle of `base` with wheel loads `wheels` (left, right per
/// axle) over profile (r, c) of trial `trial`, per rail; c negated when `negate_c`.
fn rail_readings(
    base: &CalibrationModel,
    s: &CalibrationSpec,
    wheels: &[[f64; 2]],
    trial: u64,
    negate_c: bool,
) -> [Vec<Vec<f64>>; 2] {
    let rails = base.rails.as_ref().unwrap();
    let flat: Vec<f64> = wheels.iter().flatten().copied().collect();
    let v = LoadedVehicle::with_loads(s.vehicle.clone(), None, Some(&flat)).unwrap();
    let train = Train::new(vec![(v, 0.0)], Direction::Up).unwrap();
    let setup = rails.setup.with_train_loads(&train).unwrap();
    let index = TRIAL_STREAM_OFFSET + trial;
    let mut phasors = base.phasors(s.seed, index);
    let c = base.cross_level_phasors(s.seed, index);
    phasors.extend(c.iter().map(|x| if negate_c { -x } else { *x }));
    Rail::BOTH.map(|r| {
        railwim::model::site::ReadingModel::new(setup.rail(r), &base.site).readings(&phasors)
    })
}

fn passage(speed: f64, rails: &[Vec<Vec<f64>>; 2]) -> PassageInput {
    two_rail_passage(speed, rails.clone())
}

fn opts() -> EstimateOptions {
    EstimateOptions {
        noise_n: Some(100.0),
        ..EstimateOptions::default()
    }
}

#[test]
fn a_two_rail_calibration_with_equal_wheel_loads_sums_to_the_lumped_one() {
    equal_wheel_calibrations_sum_to_the_lumped_one(
        EngineChoice::default(),
        &[("freight-wagon", 20.0), ("alfa-pendular", 40.0)],
        20,
    );
}

/// The same on sleepers (docs/model.md §11): each profile through the half-tracks, bounce and
/// roll in time. Linear contact, where the modes decouple exactly; Hertz's springs couple the
/// cross level's roll into the sum at second order (1.4e-6 of the spread here).
#[test]
fn on_sleepers_a_two_rail_calibration_with_equal_wheel_loads_sums_to_the_lumped_one() {
    equal_wheel_calibrations_sum_to_the_lumped_one(
        EngineChoice {
            support: Support::Discrete,
            contact: Some(ContactLaw::Linear),
        },
        &[("freight-wagon", 20.0)],
        6,
    );
}

fn equal_wheel_calibrations_sum_to_the_lumped_one(
    engine: EngineChoice,
    cases: &[(&str, f64)],
    profiles: u32,
) {
    for &(vehicle, speed) in cases {
        let on = |rails| CalibrationSpec {
            engine,
            ..spec(vehicle, 6, speed, profiles, rails)
        };
        let lumped = calibrate(&on(Rails::Lumped), &no_progress).unwrap();
        let two = calibrate(&on(Rails::Both), &no_progress).unwrap();
        let w = two
            .wheels
            .as_ref()
            .expect("a two-rail calibration carries its wheels");
        assert!(lumped.wheels.is_none());
        assert_eq!(
            w.running_gears,
            Vehicle::preset(vehicle).unwrap().running_gears()
        );
        let mut worst: f64 = 0.0;
        for j in 0..lumped.static_n.len() {
            assert!(rel(two.static_n[j], lumped.static_n[j]) < 1e-12);
            assert!(rel(w.left.static_n[j] + w.right.static_n[j], lumped.static_n[j]) < 1e-12);
            worst = worst.max(rel(two.mean_n[j], lumped.mean_n[j]));
            worst = worst.max(rel(two.std_n[j], lumped.std_n[j]));
            for (i, (a, b)) in two.samples_n[j]
                .iter()
                .zip(&lumped.samples_n[j])
                .enumerate()
            {
                // Dynamic part relative to the lumped's spread.
                worst = worst.max((a - b).abs() / lumped.std_n[j]);
                assert_eq!(*a, w.left.samples_n[j][i] + w.right.samples_n[j][i]);
            }
            // The cross-level makes the wheels differ: L − R varies over the profiles.
            let d: Vec<f64> = w.left.samples_n[j]
                .iter()
                .zip(&w.right.samples_n[j])
                .map(|(l, r)| l - r)
                .collect();
            assert!(
                sample_std(&d) > 0.05 * lumped.std_n[j],
                "{vehicle} axle {j}"
            );
        }
        eprintln!("{vehicle}: two-rail axle fields vs lumped, worst relative {worst:.2e}");
        assert!(worst < 1e-9, "{vehicle}: {worst}");
    }
}

#[test]
fn a_band_interpolates_the_wheels_by_the_axles_code() {
    let s = spec("freight-wagon", 7, 20.0, 20, Rails::Both);
    let band = calibrate_band(&s, &[15.0, 25.0], &no_progress).unwrap();
    // At a calibrated speed: that speed's wheels exactly.
    let (at15, _) = band.at(15.0).unwrap();
    assert_eq!(at15.wheels, band.by_speed[0].wheels);
    // Put each speed's axle fields into its left wheels: interpolated, they must come out as the
    // interpolated axles, bit for bit.
    let mut probe = band.clone();
    for c in &mut probe.by_speed {
        let w = c.wheels.as_mut().unwrap();
        w.left.static_n = c.static_n.clone();
        w.left.mean_n = c.mean_n.clone();
        w.left.std_n = c.std_n.clone();
        w.left.p_dyn_n = c.p_dyn_n.clone();
        w.left.samples_n = c.samples_n.clone();
    }
    let (c, between) = probe.at(21.0).unwrap();
    assert_eq!(between, [15.0, 25.0]);
    let w = c.wheels.as_ref().unwrap();
    assert_eq!(w.left.mean_n, c.mean_n);
    assert_eq!(w.left.std_n, c.std_n);
    assert_eq!(w.left.p_dyn_n, c.p_dyn_n);
    assert_eq!(w.left.samples_n, c.samples_n);
    // And the real right wheels lie between their neighbours' Std.
    let (real, _) = band.at(21.0).unwrap();
    let r = &real.wheels.as_ref().unwrap().right;
    for j in 0..r.std_n.len() {
        let (a, b) = (
            band.by_speed[0].wheels.as_ref().unwrap().right.std_n[j],
            band.by_speed[1].wheels.as_ref().unwrap().right.std_n[j],
        );
        assert!(r.std_n[j] >= a.min(b) && r.std_n[j] <= a.max(b));
    }
}

/// A wagon with a 55/45 split on every axle, one trial: each wheel and ΔQ recovered inside its
/// interval; the ΔQ half-width is k √(Var(L − R samples) + 2 σ_m²/n) from the calibration's own
/// samples; the axle estimate is the sum of its wheels'.
#[test]
fn a_55_45_split_is_recovered_inside_its_interval() {
    let s = spec("freight-wagon", 7, 20.0, 50, Rails::Both);
    let cal = calibrate(&s, &no_progress).unwrap();
    let base = CalibrationModel::new(&s).unwrap();
    let q = base.vehicle.axle_loads();
    let wheels: Vec<[f64; 2]> = q.iter().map(|q| [0.55 * q, 0.45 * q]).collect();
    let o = opts();
    let k = prediction_factor(0.95, 50).unwrap();
    let w = cal.wheels.as_ref().unwrap();
    for trial in 0..3 {
        let rails = rail_readings(&base, &s, &wheels, trial, false);
        let e = estimate(&cal, &passage(20.0, &rails), o).unwrap();
        for (j, a) in e.axles.iter().enumerate() {
            let wh = a.wheels.as_ref().unwrap();
            let st = a.side_to_side.as_ref().unwrap();
            let truth = wheels[j][0] - wheels[j][1];
            assert!(wh.left.min_n <= wheels[j][0] && wheels[j][0] <= wh.left.max_n);
            assert!(wh.right.min_n <= wheels[j][1] && wheels[j][1] <= wh.right.max_n);
            assert!(
                st.min_n <= truth && truth <= st.max_n,
                "{trial} {j}: {st:?} {truth}"
            );
            assert!(rel(a.estimate_n, wh.left.estimate_n + wh.right.estimate_n) < 1e-9);
            assert!(rel(st.difference_n, wh.left.estimate_n - wh.right.estimate_n) < 1e-9);
            let d: Vec<f64> = w.left.samples_n[j]
                .iter()
                .zip(&w.right.samples_n[j])
                .map(|(l, r)| l - r)
                .collect();
            let n = rails[0][j].len() as f64;
            let half = k * (sample_std(&d).powi(2) + 2.0 * 100.0_f64.powi(2) / n).sqrt();
            assert!(rel(0.5 * (st.max_n - st.min_n), half) < 1e-9);
            assert!(rel(st.ratio, st.difference_n / a.estimate_n) < 1e-12);
            assert!((st.ratio - 0.1).abs() < 0.05, "{}", st.ratio);
        }
        let v = e.vehicle.side_to_side.as_ref().unwrap();
        let truth: f64 = wheels.iter().map(|w| w[0] - w[1]).sum();
        assert!(v.min_n <= truth && truth <= v.max_n);
        if trial == 0 {
            eprintln!(
                "55/45: axle 0 ΔQ {:?}, vehicle {v:?}",
                e.axles[0].side_to_side
            );
        }
    }
}

#[test]
fn swapping_the_wheel_loads_and_negating_c_swaps_the_wheels_and_negates_dq() {
    let s = spec("alfa-pendular", 6, 30.0, 30, Rails::Both);
    let cal = calibrate(&s, &no_progress).unwrap();
    // The mirrored site's calibration: the same profiles with c negated are the rails swapped.
    let mut mirrored = cal.clone();
    let w = mirrored.wheels.as_mut().unwrap();
    std::mem::swap(&mut w.left, &mut w.right);
    let base = CalibrationModel::new(&s).unwrap();
    let q = base.vehicle.axle_loads();
    let wheels: Vec<[f64; 2]> = q
        .iter()
        .enumerate()
        .map(|(j, q)| [q * (0.5 + 0.02 * j as f64), q * (0.5 - 0.02 * j as f64)])
        .collect();
    let swapped: Vec<[f64; 2]> = wheels.iter().map(|w| [w[1], w[0]]).collect();
    let a = rail_readings(&base, &s, &wheels, 7, false);
    let b = rail_readings(&base, &s, &swapped, 7, true);
    // The physics: B's left rail reads A's right.
    for rail in Rail::BOTH {
        for (x, y) in a[rail.index()]
            .iter()
            .flatten()
            .zip(b[rail.other().index()].iter().flatten())
        {
            assert!(rel(*x, *y) < 1e-9, "{x} {y}");
        }
    }
    let ea = estimate(&cal, &passage(30.0, &a), opts()).unwrap();
    let eb = estimate(&mirrored, &passage(30.0, &b), opts()).unwrap();
    for (x, y) in ea.axles.iter().zip(&eb.axles) {
        let (wx, wy) = (x.wheels.as_ref().unwrap(), y.wheels.as_ref().unwrap());
        for (p, r) in [(&wx.left, &wy.right), (&wx.right, &wy.left)] {
            assert!(rel(p.estimate_n, r.estimate_n) < 1e-9);
            assert!(rel(p.min_n, r.min_n) < 1e-9 && rel(p.max_n, r.max_n) < 1e-9);
        }
        let (sx, sy) = (
            x.side_to_side.as_ref().unwrap(),
            y.side_to_side.as_ref().unwrap(),
        );
        assert!(rel(sx.difference_n, -sy.difference_n) < 1e-9);
        assert!(rel(sx.min_n, -sy.max_n) < 1e-9 && rel(sx.max_n, -sy.min_n) < 1e-9);
        assert_eq!(sx.imbalance, sy.imbalance);
        assert!(rel(x.estimate_n, y.estimate_n) < 1e-9);
    }
    let (vx, vy) = (
        ea.vehicle.side_to_side.as_ref().unwrap(),
        eb.vehicle.side_to_side.as_ref().unwrap(),
    );
    assert!(rel(vx.difference_n, -vy.difference_n) < 1e-9);
}

#[test]
fn the_imbalance_status_goes_from_within_to_over_as_the_split_grows() {
    let s = spec("freight-wagon", 7, 10.0, 50, Rails::Both);
    let cal = calibrate(&s, &no_progress).unwrap();
    let base = CalibrationModel::new(&s).unwrap();
    let q = base.vehicle.axle_loads();
    let rank = |st: LimitStatus| match st {
        LimitStatus::Within => 0,
        LimitStatus::PossiblyOver => 1,
        LimitStatus::Over => 2,
    };
    let mut seen = Vec::new();
    for step in 0..=10 {
        let left = 0.5 + 0.02 * step as f64; // 50/50 to 70/30: ratio 0 to 0.4
        let wheels: Vec<[f64; 2]> = q.iter().map(|q| [left * q, (1.0 - left) * q]).collect();
        let rails = rail_readings(&base, &s, &wheels, 0, false);
        let e = estimate(&cal, &passage(10.0, &rails), opts()).unwrap();
        let st = e.axles[0].side_to_side.as_ref().unwrap();
        seen.push(st.imbalance);
        // The wheel-load ratio is the ratio's (1 + |ρ|)/(1 − |ρ|).
        let r = st.ratio.abs();
        assert!(rel(st.wheel_load_ratio, (1.0 + r) / (1.0 - r)) < 1e-12);
    }
    eprintln!("statuses 50/50 → 70/30: {seen:?}");
    assert_eq!(seen[0], LimitStatus::Within);
    assert_eq!(*seen.last().unwrap(), LimitStatus::Over);
    assert!(
        seen.windows(2).all(|w| rank(w[0]) <= rank(w[1])),
        "{seen:?}"
    );
}

#[test]
fn refusals_name_their_fields() {
    let s = spec("freight-wagon", 7, 20.0, 10, Rails::Both);
    let cal = calibrate(&s, &no_progress).unwrap();
    let base = CalibrationModel::new(&s).unwrap();
    let q = base.vehicle.axle_loads();
    let wheels: Vec<[f64; 2]> = q.iter().map(|q| [0.5 * q, 0.5 * q]).collect();
    let p = passage(20.0, &rail_readings(&base, &s, &wheels, 0, false));
    for bad in [1.0, 0.8, f64::NAN, f64::INFINITY, -2.0] {
        let o = EstimateOptions {
            wheel_load_ratio_limit: bad,
            ..opts()
        };
        assert_eq!(
            estimate(&cal, &p, o).unwrap_err().field,
            "wheel_load_ratio_limit",
            "{bad}"
        );
    }
    let broken = |f: &dyn Fn(&mut Calibration)| {
        let mut c = cal.clone();
        f(&mut c);
        estimate(&c, &p, opts()).unwrap_err().field
    };
    assert_eq!(
        broken(&|c| c.wheels.as_mut().unwrap().left.samples_n[1]
            .pop()
            .map(drop)
            .unwrap_or(())),
        "calibration.wheels.left.samples_n[1]"
    );
    assert_eq!(
        broken(&|c| {
            c.wheels.as_mut().unwrap().right.std_n.pop();
        }),
        "calibration.wheels.right"
    );
    assert_eq!(
        broken(&|c| c.wheels.as_mut().unwrap().right.std_n[0] = f64::NAN),
        "calibration.wheels.right"
    );
    assert_eq!(
        broken(&|c| c.wheels.as_mut().unwrap().running_gears = vec![vec![0], vec![2]]),
        "calibration.wheels.running_gears[1]"
    );
}

#[test]
fn lumped_and_two_rail_halves_meet_as_the_axles() {
    let two = spec("freight-wagon", 7, 20.0, 30, Rails::Both);
    let lumped_spec = spec("freight-wagon", 7, 20.0, 30, Rails::Lumped);
    let cal2 = calibrate(&two, &no_progress).unwrap();
    let cal1 = calibrate(&lumped_spec, &no_progress).unwrap();
    let base = CalibrationModel::new(&two).unwrap();
    let q = base.vehicle.axle_loads();
    let wheels: Vec<[f64; 2]> = q.iter().map(|q| [0.52 * q, 0.48 * q]).collect();
    let p2 = passage(20.0, &rail_readings(&base, &two, &wheels, 3, false));
    // A two-rail passage judged by a lumped calibration: the axles, and a warning.
    let e = estimate(&cal1, &p2, opts()).unwrap();
    assert!(
        e.axles
            .iter()
            .all(|a| a.wheels.is_none() && a.side_to_side.is_none())
    );
    assert!(
        e.warnings
            .iter()
            .any(|w| w.code == WarningCode::WheelsUncalibrated),
        "{:?}",
        e.warnings
    );
    // A lumped passage judged by a two-rail calibration: exactly the lumped calibration's axles.
    let PassageInput::Readings(mut r) = p2.clone() else {
        unreachable!()
    };
    r.rails = None;
    let lumped_passage = PassageInput::Readings(r);
    let a = estimate(&cal2, &lumped_passage, opts()).unwrap();
    let b = estimate(&cal1, &lumped_passage, opts()).unwrap();
    for (x, y) in a.axles.iter().zip(&b.axles) {
        assert!(x.wheels.is_none());
        for (u, v) in [
            (x.estimate_n, y.estimate_n),
            (x.min_n, y.min_n),
            (x.max_n, y.max_n),
        ] {
            assert!(rel(u, v) < 1e-9, "{u} {v}");
        }
    }
    assert!(rel(a.vehicle.max_n, b.vehicle.max_n) < 1e-9);
}

fn study(class: u8, offset: SideOffset, trials: u32, profiles: u32) -> RailCoverageReport {
    noisy_study(class, offset, trials, profiles, 200.0)
}

fn noisy_study(
    class: u8,
    offset: SideOffset,
    trials: u32,
    profiles: u32,
    noise_n: f64,
) -> RailCoverageReport {
    let r = rail_coverage(&RailCoverageSpec {
        calibration: CalibrationSpec {
            seed: 11,
            ..spec("freight-wagon", class, 20.0, profiles, Rails::Both)
        },
        trials,
        seed: 11,
        offset,
        noise_n,
        confidence: 0.95,
    })
    .unwrap();
    eprintln!("class {class}, {offset:?}, {trials} trials, {profiles} profiles: {r:?}");
    r
}

/// The binomial band of a coverage over `n` independent intervals at 0.95: ±3 standard errors.
fn band(n: usize) -> f64 {
    3.0 * (0.95 * 0.05 / n as f64).sqrt()
}

#[test]
fn wheel_and_side_to_side_intervals_cover_near_nominal() {
    let r = study(7, SideOffset::Uniform(0.15), 300, 400);
    // Both wheels and axles of a trial share its profile: count trials × axles as independent
    // (the wagon's two axles are far apart for the 1–30 m band), a conservative band.
    let b = band(r.axle_intervals);
    for (what, c) in [
        ("wheel", r.wheel_coverage),
        ("ΔQ", r.difference_coverage),
        ("ratio", r.ratio_coverage),
        ("axle", r.axle_coverage),
    ] {
        assert!((c - 0.95).abs() <= b, "{what}: {c} outside 0.95 ± {b:.3}");
    }
    assert!(r.mean_difference_half_width_n > 0.0);
}

/// On a smooth track (class 8: A = 0, every profile alike, Std = 0) the intervals are the gauge
/// noise's alone. σ_m is each rail's pair, so an axle's reading, the sum of two independent
/// rails' pairs, carries √2 σ_m: with σ_m instead its interval would cover P(|Z| < 1.96/√2) = 0.83,
/// not 0.95. Wheels carry σ_m.
#[test]
fn gauge_noise_is_each_rails_and_the_axles_sum_carries_both() {
    let r = noisy_study(8, SideOffset::Fixed(0.0), 300, 400, 5000.0);
    let b = band(r.axle_intervals);
    for (what, c) in [
        ("wheel", r.wheel_coverage),
        ("axle", r.axle_coverage),
        ("ΔQ", r.difference_coverage),
    ] {
        assert!((c - 0.95).abs() <= b, "{what}: {c} outside 0.95 ± {b:.3}");
    }
}

#[test]
fn six_pairs_per_rail_tell_a_10_percent_offset_from_none() {
    let none = study(7, SideOffset::Fixed(0.0), 200, 400);
    let ten = study(7, SideOffset::Fixed(0.10), 200, 400);
    // At 0 the ΔQ interval includes 0 about as often as it covers; at 10 % it excludes it.
    assert!((1.0 - none.difference_excludes_zero - 0.95).abs() <= band(none.axle_intervals));
    assert!(
        ten.difference_excludes_zero > 0.9,
        "{}",
        ten.difference_excludes_zero
    );
}

/// The numbers of docs/validation.md "Two rails", asserted as that section states them: on every
/// class, each coverage at least 0.95 (less the binomial band) and at most 0.99; with no offset, the wheelset's ΔQ
/// interval excludes 0 about as often as it fails to cover (a false alarm rate near 0.05); at a
/// 10 % offset the vehicle's ΔQ interval excludes 0 in nearly every trial.
#[test]
#[ignore = "heavy: run with --ignored --nocapture (docs/validation.md \"Two rails\")"]
fn rail_coverage_heavy() {
    for class in [4, 5, 6, 7] {
        let r = study(class, SideOffset::Uniform(0.15), 2000, 400);
        let b = band(r.axle_intervals);
        for (what, c) in [
            ("wheel", r.wheel_coverage),
            ("ΔQ", r.difference_coverage),
            ("ratio", r.ratio_coverage),
            ("vehicle ΔQ", r.vehicle_difference_coverage),
        ] {
            // At least what is claimed (within the binomial band), and not so wide as to be
            // useless: the measured 0.96–0.97 is conservative, as the section says.
            assert!(
                c >= 0.95 - b && c <= 0.99,
                "class {class}, {what}: {c} outside [0.95 − {b:.3}, 0.99]"
            );
        }
        let none = study(class, SideOffset::Fixed(0.0), 1000, 400);
        assert!(
            none.difference_excludes_zero <= 0.05 + band(none.axle_intervals),
            "class {class}: false alarms {}",
            none.difference_excludes_zero
        );
        let ten = study(class, SideOffset::Fixed(0.10), 1000, 400);
        assert!(
            ten.vehicle_difference_excludes_zero >= 0.99,
            "class {class}: a 10 % offset seen in {} of trials",
            ten.vehicle_difference_excludes_zero
        );
    }
}

/// Two wagons weighed as a train per wheel: the train's ΔQ has the variance of the sum over all
/// wheels of the paired (L − R) samples (both wagons on one calibration: the covariance across
/// vehicles), and a one-vehicle train gives the one-vehicle estimate's side-to-side differences.
#[test]
fn a_trains_side_to_side_difference_carries_the_covariance_across_vehicles() {
    use railwim::wim::band::CalibrationDocument;
    use railwim::wim::estimate::EstimateOptions;
    use railwim::wim::train::{Identification, TrainAxles, VehicleGroup, estimate_train};
    let s = spec("freight-wagon", 7, 20.0, 40, Rails::Both);
    let cal = calibrate(&s, &no_progress).unwrap();
    let base = CalibrationModel::new(&s).unwrap();
    let q = base.vehicle.axle_loads();
    let wheels: Vec<[f64; 2]> = q.iter().map(|q| [0.53 * q, 0.47 * q]).collect();
    let (a, b) = (
        rail_readings(&base, &s, &wheels, 1, false),
        rail_readings(&base, &s, &wheels, 2, false),
    );
    let lookup = |n: &str| Vehicle::preset(n);
    let group = |first: usize| VehicleGroup {
        first_axle: first,
        axle_count: 2,
        identification: Identification::Given,
        candidates: vec!["freight-wagon".into()],
    };
    let train_of = |parts: &[&[Vec<Vec<f64>>; 2]]| {
        let rails = [0, 1].map(|i| parts.iter().flat_map(|p| p[i].clone()).collect::<Vec<_>>());
        let sum = rails[0]
            .iter()
            .zip(&rails[1])
            .map(|(l, r)| l.iter().zip(r).map(|(x, y)| x + y).collect())
            .collect::<Vec<Vec<f64>>>();
        TrainAxles {
            direction: Direction::Up,
            speeds_mps: vec![20.0; sum.len()],
            readings_n: sum,
            axle_positions_m: None,
            unsprung_mass_kg: None,
            noise_from_signals: None,
            rail_noise_from_signals: None,
            vehicles: (0..parts.len()).map(|v| group(2 * v)).collect(),
            warnings: Vec::new(),
            rails: Some(rails),
            record: None,
            impacts: None,
            wheel_impacts: None,
        }
    };
    let cals = [CalibrationDocument::from(cal.clone())];
    let o: EstimateOptions = opts();
    let one = estimate_train(&cals, &train_of(&[&a]), &lookup, &o).unwrap();
    let single = estimate(&cal, &passage(20.0, &a), o).unwrap();
    for (x, y) in one.axles.iter().flatten().zip(&single.axles) {
        assert_eq!(x.side_to_side, y.side_to_side);
        assert_eq!(x.wheels, y.wheels);
    }
    assert_eq!(one.vehicles[0].side_to_side, single.vehicle.side_to_side);

    let two = estimate_train(&cals, &train_of(&[&a, &b]), &lookup, &o).unwrap();
    let w = cal.wheels.as_ref().unwrap();
    let per_profile: Vec<f64> = (0..40)
        .map(|i| {
            2.0 * (0..2)
                .map(|j| w.left.samples_n[j][i] - w.right.samples_n[j][i])
                .sum::<f64>()
        })
        .collect();
    let k = prediction_factor(0.95, 40).unwrap();
    let n = a[0][0].len() as f64;
    let sd = (sample_std(&per_profile).powi(2) + 8.0 * 100.0_f64.powi(2) / n).sqrt();
    let t = two.train.side_to_side.as_ref().unwrap();
    assert!(
        rel(0.5 * (t.max_n - t.min_n), k * sd) < 1e-9,
        "{t:?} {}",
        k * sd
    );
    let truth: f64 = 2.0 * wheels.iter().map(|w| w[0] - w[1]).sum::<f64>();
    assert!(t.min_n <= truth && truth <= t.max_n);
    assert!(two.imbalances.is_some());
}
