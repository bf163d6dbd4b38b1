//! Wheel flats at a two-rail site (docs/model.md §12): a flat on one wheel strikes on its rail,
//! is seen on that wheel's pairs only, and is left out of that wheel's (and its axle's) weighing;
//! checked against the engine's true strikes echoed in the passage.

use railwim_model::discrete::{ContactLaw, EngineChoice, Support};
use railwim_model::flat::{DEFAULT_WHEEL_RADIUS_M, FlatInput, FlatShape, Impact};
use railwim_model::rails::Rail;
use railwim_model::site::{Rails, SiteInput};
use railwim_model::track::TrackInput;
use railwim_model::train::Direction;
use railwim_model::unevenness::{ProfileInput, TrackClass};
use railwim_model::vehicle::Vehicle;
use railwim_model::warning::WarningCode;

use super::detect::{ImpactLimits, detect_wheels};
use crate::calibration::{Calibration, CalibrationMethod, CalibrationSpec, calibrate};
use crate::estimate::{Estimate, EstimateOptions, PassageInput, RawPassage, estimate};
use crate::railway::Signals;
use crate::signals::read_signals;
use crate::simulation::{
    Passage, SimulationSpec, TrainDocument, TrainSpec, TrainVehicleInput, VehicleRef, simulate,
    simulate_train,
};

const SPEED: f64 = 30.0;
const LOAD: f64 = 160_000.0;
const MASS: f64 = 1500.0;
const LENGTH: f64 = 0.04;
const HERTZ: EngineChoice = EngineChoice {
    support: Support::Discrete,
    contact: Some(ContactLaw::Hertz),
};

fn vehicle() -> Vehicle {
    Vehicle::moving_mass(MASS, LOAD).expect("a moving mass")
}

fn site() -> SiteInput {
    SiteInput {
        rails: Rails::Both,
        ..SiteInput::default()
    }
}

fn spec(flats: Vec<FlatInput>) -> SimulationSpec {
    SimulationSpec {
        flats,
        engine: HERTZ,
        vehicle: vehicle(),
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: SPEED,
        profile: ProfileInput::Synthetic {
            track_class: 7,
            seed: 2,
        },
        site: site(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 100.0,
        noise_seed: 3,
    }
}

/// The same passage as one train running `direction`.
fn train_spec(direction: Direction, flats: Vec<FlatInput>) -> TrainSpec {
    let s = spec(Vec::new());
    let doc = TrainDocument {
        vehicles: vec![TrainVehicleInput {
            vehicle: VehicleRef::Name("moving-mass".into()),
            axle_loads_n: None,
            wheel_loads_n: None,
            gap_m: None,
            flats: Some(flats),
        }],
        direction,
    };
    let train = doc.resolve(|_| Ok(vehicle())).expect("a one-vehicle train");
    TrainSpec {
        train,
        speed_mps: s.speed_mps,
        profile: s.profile,
        site: s.site,
        track: s.track,
        sample_rate_hz: s.sample_rate_hz,
        noise_n: s.noise_n,
        noise_seed: s.noise_seed,
        engine: HERTZ,
    }
}

/// A 40 mm rounded flat on the `wheel` of axle 0 whose angle puts a strike's peak at `x_m`
/// (site x) for a train running `sign` (±1) whose record starts at `t0_s`: the peak's offset past
/// the flat's centre from the engine's strikes of the same wheelset.
fn flat_striking_at(wheel: Rail, x_m: f64, t0_s: f64, sign: f64) -> FlatInput {
    let strikes = super::table::strikes(FlatShape::Rounded, LENGTH, SPEED, LOAD, MASS).unwrap();
    let delta = strikes.iter().map(|s| s.1).sum::<f64>() / strikes.len() as f64;
    let c = std::f64::consts::TAU * DEFAULT_WHEEL_RADIUS_M;
    // The frame's x of the strike, less the peak's offset and the contact point at t0.
    let ahead = (sign * x_m - delta - SPEED * t0_s).rem_euclid(c);
    FlatInput {
        axle: 0,
        wheel: Some(wheel),
        length_m: LENGTH,
        angle_rad: Some(ahead / DEFAULT_WHEEL_RADIUS_M),
        shape: None,
    }
}

/// The echoed true strike of the passage's only flat near `x_m`, and that every strike is on
/// `wheel`.
fn true_strike(
    flats: Option<&Vec<railwim_model::flat::FlatEcho>>,
    wheel: Rail,
    x_m: f64,
) -> Impact {
    let f = &flats.expect("echoed")[0];
    assert_eq!(f.wheel, Some(wheel));
    assert!(f.impacts.len() >= 10, "{:?}", f.impacts);
    assert!(f.impacts.iter().all(|i| i.wheel == Some(wheel)));
    f.impacts
        .iter()
        .find(|i| (i.x_m - x_m).abs() < 0.05)
        .copied()
        .expect("a strike at the pair")
}

fn two_rail_calibration() -> Calibration {
    calibrate(
        &CalibrationSpec {
            vehicle: vehicle(),
            axle_loads_n: None,
            track_class: TrackClass::parse("track_class", 7).unwrap(),
            speed_mps: SPEED,
            profiles: 8,
            seed: 1,
            method: CalibrationMethod::Vehicle,
            site: site(),
            track: TrackInput::default(),
            engine: HERTZ,
        },
        &crate::no_progress,
    )
    .unwrap()
}

fn weigh(cal: &Calibration, signals: &Signals) -> Estimate {
    estimate(
        cal,
        &PassageInput::Raw(RawPassage {
            signals: signals.clone(),
            unsprung_mass_kg: None,
        }),
        EstimateOptions::default(),
    )
    .unwrap()
}

/// The left rail's pair 2 (the record lists the left rail's pairs, then the right's).
fn left_pair_2(p: &Passage) -> (usize, f64) {
    let i = p
        .signals
        .pairs
        .iter()
        .enumerate()
        .filter(|(_, q)| q.rail == Some(Rail::Left))
        .nth(2)
        .map(|(i, _)| i)
        .expect("a left pair 2");
    (i, p.signals.pairs[i].x_m)
}

/// What the detector and the weighing say of a passage whose left wheel's strike peaks at the
/// left rail's pair 2 (`truth`): seen there on the left wheel, its peak's interval holding the
/// true peak; nothing on the right wheel.
fn check_left_only(p: &Passage, truth: Impact) -> (f64, f64, f64) {
    let (pair, _) = left_pair_2(p);
    let r = read_signals(&p.signals).unwrap();
    let [left, right] = detect_wheels(&p.signals, &r).expect("a two-rail record");
    let seen = left[0].impact.expect("seen on the left wheel");
    eprintln!(
        "true {:.0} N at {:.3} m; seen {:.0} N [{:.0}, {:.0}] at pair {}",
        truth.peak_n, truth.x_m, seen.peak_n, seen.min_n, seen.max_n, seen.pair
    );
    assert_eq!(seen.pair, pair);
    assert_eq!(left[0].contaminated, vec![pair]);
    assert!(
        seen.min_n <= truth.peak_n && truth.peak_n <= seen.max_n,
        "{seen:?} against {truth:?}"
    );
    assert!(
        right[0].impact.is_none() && right[0].contaminated.is_empty(),
        "{:?}",
        right[0]
    );
    (seen.peak_n, seen.min_n, seen.max_n)
}

#[test]
fn a_flat_on_the_left_wheel_is_seen_on_the_left_rail_and_weighed_around() {
    // A flat-free two-rail passage: nothing seen on either wheel, every reading weighed.
    let cal = two_rail_calibration();
    let clean = simulate(&spec(Vec::new())).unwrap();
    let r = read_signals(&clean.signals).unwrap();
    for rail in detect_wheels(&clean.signals, &r).expect("a two-rail record") {
        assert!(rail[0].impact.is_none() && rail[0].contaminated.is_empty());
        assert!(rail[0].tread_covered > 0.3, "{:?}", rail[0]);
    }
    let e = weigh(&cal, &clean.signals);
    let a = &e.axles[0];
    let w = a.wheels.as_ref().expect("wheels weighed");
    for i in [
        a.impact.as_ref(),
        w.left.impact.as_ref(),
        w.right.impact.as_ref(),
    ] {
        let i = i.expect("an impact object");
        assert!(!i.seen && i.tread_covered > 0.3, "{i:?}");
    }
    assert_eq!((a.readings, w.left.readings, w.right.readings), (6, 6, 6));

    // The left wheel's flat, striking at the centre of the left rail's pair 2.
    let (_, x2) = left_pair_2(&clean);
    let flat = flat_striking_at(Rail::Left, x2, clean.signals.t0_s, 1.0);
    let p = simulate(&spec(vec![flat])).unwrap();
    let truth = true_strike(p.flats.as_ref(), Rail::Left, x2);
    let (peak, lo, hi) = check_left_only(&p, truth);

    // Weighed: the left wheel's impact judged on its own peak; its reading at pair 2 left out of
    // its static load and of its axle's, both still inside their intervals; the right wheel
    // weighed from all six.
    let e = weigh(&cal, &p.signals);
    let a = &e.axles[0];
    eprintln!("{a:?}");
    let w = a.wheels.as_ref().expect("wheels weighed");
    let li = w.left.impact.as_ref().expect("the left wheel's impact");
    assert!(li.seen);
    assert_eq!(
        (li.peak_n, li.peak_min_n, li.peak_max_n),
        (Some(peak), Some(lo), Some(hi))
    );
    assert_eq!(li.alarm, ImpactLimits::default().alarm(peak));
    let (l_lo, l_hi) = (li.length_min_m.unwrap(), li.length_max_m.unwrap());
    assert!(l_lo <= LENGTH && LENGTH <= l_hi, "{li:?}");
    let ri = w.right.impact.as_ref().expect("the right wheel's impact");
    assert!(!ri.seen && ri.peak_n.is_none(), "{ri:?}");
    // The axle's impact is its worse wheel's: the left.
    assert_eq!(a.impact.as_ref(), Some(li));
    assert_eq!((w.left.readings, w.right.readings, a.readings), (5, 6, 5));
    let half = 0.5 * LOAD;
    assert!(w.left.min_n <= half && half <= w.left.max_n, "{:?}", w.left);
    assert!(
        w.right.min_n <= half && half <= w.right.max_n,
        "{:?}",
        w.right
    );
    assert!(a.min_n <= LOAD && LOAD <= a.max_n, "{a:?}");
    let excluded = e
        .warnings
        .iter()
        .find(|w| w.code == WarningCode::ImpactReadingsExcluded)
        .expect("impact_readings_excluded");
    assert_eq!(
        (excluded.axles.clone(), excluded.pairs.clone()),
        (vec![0], vec![left_pair_2(&p).0])
    );
}

#[test]
fn a_down_train_s_left_wheel_strikes_on_the_site_s_left_rail() {
    // Running down, the site's left rail is the frame's right: the flat still strikes on the
    // site's left rail, at the pair its angle puts it at, and is seen there only.
    let clean = simulate_train(&train_spec(Direction::Down, Vec::new())).unwrap();
    let (_, x2) = left_pair_2(&clean);
    let flat = flat_striking_at(Rail::Left, x2, clean.signals.t0_s, -1.0);
    let p = simulate_train(&train_spec(Direction::Down, vec![flat])).unwrap();
    let vehicles = p.vehicles.as_ref().expect("a train's vehicles");
    let truth = true_strike(vehicles[0].flats.as_ref(), Rail::Left, x2);
    check_left_only(&p, truth);
}
