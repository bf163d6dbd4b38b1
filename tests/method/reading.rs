//! Reading records as loggers change them (docs/signals.md "Artefacts"): each artefact applied to
//! a simulated train's record by direct modification of its samples, and the reading checked
//! against the truth (axle count, positions, readings, the warnings) and, with a calibration,
//! every true axle load inside its 95 % interval.

use railwim::model::warning::WarningCode;
use std::ops::Range;
use std::sync::OnceLock;

use railwim::model::site::SiteInput;
use railwim::model::track::TrackInput;
use railwim::model::train::{DEFAULT_VEHICLE_GAP_M, Direction, Train};
use railwim::model::unevenness::{ProfileInput, TrackClass, UniformStream};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::band::CalibrationDocument;
use railwim::wim::calibration::{CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::estimate::EstimateOptions;
use railwim::wim::identify::Candidate;
use railwim::wim::no_progress;
use railwim::wim::signals::{SignalReading, read_signals};
use railwim::wim::simulation::{Passage, TrainSpec, simulate_train};
use railwim::wim::train::{TrainInput, estimate_train_input};

const SPEED_MPS: f64 = 30.0;
const CLASS: u8 = 6;

fn loaded(name: &str, axle_loads_n: Option<&[f64]>) -> LoadedVehicle {
    LoadedVehicle::with_loads(Vehicle::preset(name).unwrap(), axle_loads_n, None).unwrap()
}

fn spec(vehicles: Vec<LoadedVehicle>, speed_mps: f64, class: u8, noise_n: f64) -> TrainSpec {
    TrainSpec {
        engine: Default::default(),
        train: Train::new(
            vehicles
                .into_iter()
                .map(|v| (v, DEFAULT_VEHICLE_GAP_M))
                .collect(),
            Direction::Up,
        )
        .unwrap(),
        speed_mps,
        profile: ProfileInput::Synthetic {
            track_class: class,
            seed: 4,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n,
        noise_seed: 9,
    }
}

/// An Alfa Pendular and two loaded freight wagons, 100 N of noise: the record every artefact is
/// applied to.
fn base() -> &'static Passage {
    static P: OnceLock<Passage> = OnceLock::new();
    P.get_or_init(|| {
        simulate_train(&spec(
            vec![
                loaded("alfa-pendular", None),
                loaded("freight-wagon", None),
                loaded("freight-wagon", None),
            ],
            SPEED_MPS,
            CLASS,
            100.0,
        ))
        .unwrap()
    })
}

/// The calibrations of the base train's vehicles at its speed and class (16 profiles each).
fn cals() -> &'static [CalibrationDocument] {
    static C: OnceLock<Vec<CalibrationDocument>> = OnceLock::new();
    C.get_or_init(|| {
        ["alfa-pendular", "freight-wagon"]
            .iter()
            .map(|name| {
                CalibrationDocument::Single(Box::new(
                    calibrate(
                        &CalibrationSpec {
                            engine: Default::default(),
                            vehicle: Vehicle::preset(name).unwrap(),
                            axle_loads_n: None,
                            track_class: TrackClass::parse("track_class", i64::from(CLASS))
                                .unwrap(),
                            speed_mps: SPEED_MPS,
                            profiles: 16,
                            seed: 1,
                            method: CalibrationMethod::Vehicle,
                            site: SiteInput::default(),
                            track: TrackInput::default(),
                        },
                        &no_progress,
                    )
                    .unwrap(),
                ))
            })
            .collect()
    })
}

/// The samples during which axle `j`'s wheel is inside pair `p`'s gap.
fn pulse_samples(p: &Passage, j: usize, pair: usize) -> Range<usize> {
    let s = &p.signals;
    let g = &s.pairs[pair];
    let v = p.speed_mps;
    let at = |x: f64| ((x - p.axle_positions_m[j]) / v - s.t0_s) * s.sample_rate_hz;
    let a = at(g.x_m - 0.5 * g.gap_m).ceil() as usize;
    let b = at(g.x_m + 0.5 * g.gap_m).floor() as usize + 1;
    a..b.min(g.load_n.len())
}

/// The reading checked against the simulation's truth: the axle count, the direction, every
/// position within 2 cm, every reading present within `tol` (relative) of the model's, and at
/// least `min_readings` readings per axle.
fn check_against_truth(r: &SignalReading, p: &Passage, tol: f64, min_readings: usize) {
    assert_eq!(
        r.axle_positions_m.len(),
        p.axle_positions_m.len(),
        "{:?}",
        r.warnings
    );
    assert_eq!(r.direction, Direction::Up);
    assert!((r.speed_mps - p.speed_mps).abs() < 0.01 * p.speed_mps);
    for (g, w) in r.axle_positions_m.iter().zip(&p.axle_positions_m) {
        assert!((g - w).abs() < 0.02, "position {g} vs {w}");
    }
    for (j, (got, want)) in r.readings_n.iter().zip(&p.pair_readings_n).enumerate() {
        assert!(
            got.iter().flatten().count() >= min_readings,
            "axle {j}: {got:?}"
        );
        for (g, w) in got.iter().zip(want) {
            if let Some(g) = g {
                assert!((g - w).abs() / w < tol, "axle {j}: {g} vs {w}");
            }
        }
    }
}

/// Every true axle load inside its 95 % interval, the record weighed against the calibrations.
fn check_intervals(signals: &railwim::wim::simulation::Signals, p: &Passage) {
    let presets: Vec<Vehicle> = ["alfa-pendular", "freight-wagon"]
        .iter()
        .filter_map(|n| Vehicle::preset(n))
        .collect();
    let catalogue: Vec<Candidate> = presets.iter().map(|v| Candidate::from_vehicle(v)).collect();
    let lookup = |name: &str| presets.iter().find(|v| v.name == name).cloned();
    let e = estimate_train_input(
        &TrainInput::Signals(signals.clone()),
        cals(),
        &catalogue,
        &lookup,
        &EstimateOptions::default(),
    )
    .unwrap();
    assert_eq!(e.axles.len(), p.static_axle_loads_n.len());
    for (j, (a, truth)) in e.axles.iter().zip(&p.static_axle_loads_n).enumerate() {
        let a = a
            .as_ref()
            .unwrap_or_else(|| panic!("axle {j} is not weighed: {:?}", e.warnings));
        assert!(
            a.min_n <= *truth && *truth <= a.max_n,
            "axle {j}: {truth} outside [{}, {}]",
            a.min_n,
            a.max_n
        );
    }
}

/// Whether the reading warns `code` about exactly these pairs and axles.
fn has_warning(r: &SignalReading, code: WarningCode, pairs: &[usize], axles: &[usize]) -> bool {
    r.warnings
        .iter()
        .any(|w| w.code == code && w.pairs == pairs && w.axles == axles)
}

#[test]
fn the_clean_record_is_read_and_weighed_right() {
    let p = base();
    let r = read_signals(&p.signals).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    check_against_truth(&r, p, 5e-3, 6);
    check_intervals(&p.signals, p);
}

#[test]
fn spikes_never_become_axles_nor_bias_a_reading() {
    // 25 single samples of ±300 kN per pair, anywhere, inside pulses too (the first five of
    // each pair put on a pulse's top).
    let p = base();
    let clean = read_signals(&p.signals).unwrap();
    let mut s = p.signals.clone();
    let mut rng = UniformStream::new(3, 1);
    let axles = p.axle_positions_m.len();
    for (k, pair) in s.pairs.iter_mut().enumerate() {
        let n = pair.load_n.len();
        for i in 0..25 {
            let at = if i < 5 {
                let range = pulse_samples(p, (i * 3 + k) % axles, k);
                (range.start + range.end) / 2 + i % 2
            } else {
                ((rng.next_f64() * n as f64) as usize).min(n - 1)
            };
            pair.load_n[at] = if i % 2 == 0 { 300_000.0 } else { -300_000.0 };
        }
    }
    let r = read_signals(&s).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    check_against_truth(&r, p, 5e-3, 6);
    // A spike on a pulse's top is not in its reading: the readings are the clean record's to
    // well under the noise's share.
    for (a, b) in r.readings_n.iter().zip(&clean.readings_n) {
        for (x, y) in a.iter().zip(b) {
            let (x, y) = (x.unwrap(), y.unwrap());
            assert!((x - y).abs() < 100.0, "{x} vs {y}");
        }
    }
    check_intervals(&s, p);
}

#[test]
fn a_record_negative_on_every_pair_is_flipped_and_read_as_the_clean_one() {
    let p = base();
    let clean = read_signals(&p.signals).unwrap();
    let mut s = p.signals.clone();
    s.pairs
        .iter_mut()
        .for_each(|pair| pair.load_n.iter_mut().for_each(|v| *v = -*v));
    let r = read_signals(&s).unwrap();
    assert!(
        has_warning(&r, WarningCode::RecordInverted, &[], &[]),
        "{:?}",
        r.warnings
    );
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    assert_eq!(r.readings_n, clean.readings_n);
    assert_eq!(r.axle_positions_m, clean.axle_positions_m);
}

#[test]
fn one_pair_wired_backwards_is_flipped_with_a_warning() {
    let p = base();
    let clean = read_signals(&p.signals).unwrap();
    let mut s = p.signals.clone();
    s.pairs[2].load_n.iter_mut().for_each(|v| *v = -*v);
    let r = read_signals(&s).unwrap();
    assert!(
        has_warning(&r, WarningCode::PairInverted, &[2], &[]),
        "{:?}",
        r.warnings
    );
    assert_eq!(r.readings_n, clean.readings_n);
}

#[test]
fn a_pulse_missing_at_one_pair_leaves_out_that_reading_only() {
    let p = base();
    let mut s = p.signals.clone();
    let (axle, pair) = (5, 3);
    let range = pulse_samples(p, axle, pair);
    let (a, b) = (range.start.saturating_sub(5), range.end + 5);
    // The quiet level before it, with the record's noise (not a held value: a dropout).
    let level = s.pairs[pair].load_n[a - 30..a - 10].iter().sum::<f64>() / 20.0;
    let mut rng = UniformStream::new(5, 3);
    s.pairs[pair].load_n[a..b]
        .iter_mut()
        .for_each(|v| *v = level + 100.0 * rng.next_normal());
    let r = read_signals(&s).unwrap();
    check_against_truth(&r, p, 5e-3, 5);
    assert_eq!(r.readings_n[axle][pair], None);
    assert_eq!(
        r.readings_n
            .iter()
            .flatten()
            .filter(|v| v.is_none())
            .count(),
        1
    );
    assert!(
        has_warning(&r, WarningCode::PulseMissing, &[pair], &[axle]),
        "{:?}",
        r.warnings
    );
    check_intervals(&s, p);
}

#[test]
fn light_axles_behind_loaded_stock_on_rough_track_are_seen() {
    // An Alfa Pendular, a loaded wagon, an empty one (40 kN axles) and a loaded one on class 4
    // at 20 m/s with 300 N of noise: the empty wagon's pulses are down to a fifth of the
    // tallest. (On some class-4 profiles the model's empty wagon bounces off the rail, its
    // readings near zero or negative: no reading can see an axle that carries nothing, so the
    // profile is one where it stays on.)
    let mut s = spec(
        vec![
            loaded("alfa-pendular", None),
            loaded("freight-wagon", None),
            loaded("freight-wagon", Some(&[40_000.0, 40_000.0])),
            loaded("freight-wagon", None),
        ],
        20.0,
        4,
        300.0,
    );
    s.profile = ProfileInput::Synthetic {
        track_class: 4,
        seed: 6,
    };
    let p = simulate_train(&s).unwrap();
    let lightest = p
        .pair_readings_n
        .iter()
        .flatten()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let tallest = p
        .pair_readings_n
        .iter()
        .flatten()
        .copied()
        .fold(0.0, f64::max);
    assert!(lightest < 0.25 * tallest, "{lightest} of {tallest}");
    let r = read_signals(&p.signals).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.acceleration_mps2, 0.0);
    check_against_truth(&r, &p, 2e-2, 6);
}

#[test]
fn a_baseline_offset_and_drift_per_pair_are_removed() {
    // ±8 kN of offset and a drift of ±5 kN over the record, differing pair by pair.
    let p = base();
    let clean = read_signals(&p.signals).unwrap();
    let mut s = p.signals.clone();
    for (k, pair) in s.pairs.iter_mut().enumerate() {
        let n = pair.load_n.len() as f64;
        let offset = if k % 2 == 0 { 8_000.0 } else { -8_000.0 };
        let drift = 5_000.0 * (1.0 - 0.4 * k as f64);
        for (i, v) in pair.load_n.iter_mut().enumerate() {
            *v += offset + drift * (i as f64 / n - 0.5);
        }
    }
    let r = read_signals(&s).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    check_against_truth(&r, p, 5e-3, 6);
    for (a, b) in r.readings_n.iter().zip(&clean.readings_n) {
        for (x, y) in a.iter().zip(b) {
            let (x, y) = (x.unwrap(), y.unwrap());
            assert!((x - y).abs() < 150.0, "{x} vs {y}");
        }
    }
    check_intervals(&s, p);
}

#[test]
fn a_dropout_leaves_out_the_pulses_it_holds_never_interpolated() {
    // Pair 1 holds its value for 40 ms from the middle of axle 2's pulse.
    let p = base();
    let clean = read_signals(&p.signals).unwrap();
    let mut s = p.signals.clone();
    let range = pulse_samples(p, 2, 1);
    let from = (range.start + range.end) / 2;
    let held = s.pairs[1].load_n[from];
    s.pairs[1].load_n[from..from + 200]
        .iter_mut()
        .for_each(|v| *v = held);
    let r = read_signals(&s).unwrap();
    check_against_truth(&r, p, 5e-3, 5);
    assert_eq!(r.readings_n[2][1], None);
    assert!(
        has_warning(&r, WarningCode::PulseInDropout, &[1], &[2]),
        "{:?}",
        r.warnings
    );
    // The other readings are the clean record's (the baseline under the held stretch is taken
    // from fewer quiet samples: a few newtons).
    for (j, (a, b)) in r.readings_n.iter().zip(&clean.readings_n).enumerate() {
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            if (j, k) != (2, 1) {
                let (x, y) = (x.unwrap(), y.unwrap());
                assert!((x - y).abs() < 20.0, "axle {j} pair {k}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn a_low_pass_hum_and_quantisation_still_read_the_train() {
    // The amplifier's 250 Hz low-pass (one pole), 1 kN of 50 Hz hum, then a 50 N quantum.
    let p = base();
    let mut s = p.signals.clone();
    let rate = s.sample_rate_hz;
    let alpha = 1.0 - (-2.0 * std::f64::consts::PI * 250.0 / rate).exp();
    for (k, pair) in s.pairs.iter_mut().enumerate() {
        let mut y = 0.0;
        for (i, v) in pair.load_n.iter_mut().enumerate() {
            y += alpha * (*v - y);
            let t = i as f64 / rate;
            let hum = 1_000.0 * (2.0 * std::f64::consts::PI * 50.0 * t + k as f64).sin();
            *v = ((y + hum) / 50.0).round() * 50.0;
        }
    }
    let r = read_signals(&s).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    // The filter delays every pair alike: positions and speed stay; a reading moves by the hum.
    check_against_truth(&r, p, 2e-2, 6);
}

#[test]
fn a_record_of_noise_alone_is_refused_naming_signals() {
    let p = base();
    let mut s = p.signals.clone();
    let mut rng = UniformStream::new(8, 2);
    s.pairs.iter_mut().for_each(|pair| {
        pair.load_n
            .iter_mut()
            .for_each(|v| *v = 300.0 * rng.next_normal())
    });
    let e = read_signals(&s).unwrap_err();
    assert_eq!(e.field, "signals", "{e:?}");
    assert!(e.message.contains("no train"), "{e:?}");
    assert!(!e.message.contains('\n'));
}
