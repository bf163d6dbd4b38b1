//! Reading whole trains from raw signals (docs/signals.md): direction, the v(t) fit, positions,
//! identification, the logger CSV and the bounds.
//!
//! Train records are built by superposition: the model's pair signals are linear in the wheel
//! forces, and without track coupling between vehicles a vehicle's steady-state dynamic force at
//! the site does not depend on where it runs in the train; so a train's record is the sum of its
//! vehicles' single-vehicle records (same profile, site and speed), each delayed by its offset
//! behind the leading axle over the speed. The offsets are whole samples, so the sum is exact.

use railwim::model::site::{Site, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::train::Direction;
use railwim::model::unevenness::ProfileInput;
use railwim::model::vehicle::{Attachment, Suspension, Vehicle, VehicleDef};
use railwim::model::warning::WarningCode;
use railwim::wim::estimate::AXLE_SPACING_TOLERANCE_M;
use railwim::wim::identify::{Candidate, identify, read_train};
use railwim::wim::logger::{MAX_CSV_BYTES, parse_logger_csv, write_logger_csv};
use railwim::wim::signals::{MAX_RECORD_SAMPLES, SignalReading, read_signals};
use railwim::wim::simulation::{PairSignal, Passage, Signals, SimulationSpec, simulate};
use railwim::wim::train::{Identification, QUIET_M, VehicleGroup};

const GAP_M: f64 = 5.0;

fn single(def: &VehicleDef, speed: f64, rate: f64) -> Passage {
    single_loaded(def, None, speed, rate)
}

fn single_loaded(def: &VehicleDef, loads: Option<Vec<f64>>, speed: f64, rate: f64) -> Passage {
    simulate(&SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: def.clone().check().unwrap(),
        axle_loads_n: loads,
        wheel_loads_n: None,
        speed_mps: speed,
        profile: ProfileInput::Synthetic {
            track_class: 6,
            seed: 3,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: rate,
        noise_n: 0.0,
        noise_seed: 0,
    })
    .unwrap()
}

fn preset(name: &str) -> VehicleDef {
    Vehicle::preset(name).unwrap().def().clone()
}

/// The freight wagon's body and suspensions on other axle positions: a user-defined vehicle.
fn wagon_on(name: &str, axle_x: &[f64]) -> VehicleDef {
    let mut def = preset("freight-wagon");
    let axle = def.axles[0].clone();
    let spring = def.suspensions[0].clone();
    def.name = name.into();
    def.bodies[0].x_m = 0.5 * axle_x[axle_x.len() - 1];
    def.axles = axle_x
        .iter()
        .map(|&x| {
            let mut a = axle.clone();
            a.x_m = x;
            a
        })
        .collect();
    def.suspensions = axle_x
        .iter()
        .enumerate()
        .map(|(j, &x)| Suspension {
            lower: Attachment::Axle(j),
            x_m: x,
            ..spring.clone()
        })
        .collect();
    def
}

/// A user-defined three-axle wagon, not symmetric: 1.8 m then 7.2 m.
fn tri_wagon() -> VehicleDef {
    wagon_on("tri-wagon", &[0.0, -1.8, -9.0])
}

/// The same wagon running its other end first.
fn tri_wagon_reversed() -> VehicleDef {
    wagon_on("tri-wagon", &[0.0, -7.2, -9.0])
}

/// A wagon no candidate describes (4 m wheelbase).
fn stranger() -> VehicleDef {
    wagon_on("stranger", &[0.0, -4.0])
}

/// A train record by superposition, and its true axle positions (running order).
struct Train {
    signals: Signals,
    positions_m: Vec<f64>,
    /// Per vehicle: its first axle and its sample shift behind the leading vehicle.
    first_axle: Vec<usize>,
    shift: Vec<usize>,
    passages: Vec<Passage>,
}

fn superpose(vehicles: &[VehicleDef], speed: f64, rate: f64) -> Train {
    let mut passages: Vec<Passage> = Vec::new();
    for def in vehicles {
        // One simulation per vehicle type: identical vehicles have identical records.
        let known = passages
            .iter()
            .position(|p| p.vehicle == def.name && p.axle_positions_m == def.axle_positions());
        passages.push(match known {
            Some(k) => passages[k].clone(),
            None => single(def, speed, rate),
        });
    }
    superpose_passages(passages, speed, rate)
}

/// The train of these single-vehicle passages, in this order, GAP_M apart.
fn superpose_passages(passages: Vec<Passage>, speed: f64, rate: f64) -> Train {
    let (mut offset, mut positions_m, mut first_axle, mut shift) = (0.0, vec![], vec![], vec![]);
    for p in &passages {
        first_axle.push(positions_m.len());
        let s = (offset * rate / speed).round();
        assert!(
            (s * speed / rate - offset).abs() < 1e-9,
            "offset {offset} is not whole samples"
        );
        shift.push(s as usize);
        positions_m.extend(p.axle_positions_m.iter().map(|x| x - offset));
        offset += -p.axle_positions_m.last().unwrap() + GAP_M;
    }
    let len = passages
        .iter()
        .zip(&shift)
        .map(|(p, s)| s + p.signals.pairs[0].load_n.len())
        .max()
        .unwrap();
    let first = &passages[0].signals;
    let pairs = (0..first.pairs.len())
        .map(|q| {
            let mut load_n = vec![0.0; len];
            for (p, &s) in passages.iter().zip(&shift) {
                for (i, v) in p.signals.pairs[q].load_n.iter().enumerate() {
                    load_n[s + i] += v;
                }
            }
            PairSignal {
                x_m: first.pairs[q].x_m,
                gap_m: first.pairs[q].gap_m,
                load_n,
                rail: None,
            }
        })
        .collect();
    Train {
        signals: Signals {
            sample_rate_hz: rate,
            t0_s: first.t0_s,
            pairs,
        },
        positions_m,
        first_axle,
        shift,
        passages,
    }
}

/// The record of the same train running down: the site mirrored (x → −x), its pairs reversed to
/// keep increasing x.
fn mirrored(s: &Signals) -> Signals {
    Signals {
        sample_rate_hz: s.sample_rate_hz,
        t0_s: s.t0_s,
        pairs: s
            .pairs
            .iter()
            .rev()
            .map(|p| PairSignal {
                x_m: -p.x_m,
                ..p.clone()
            })
            .collect(),
    }
}

fn mixed_train() -> Vec<VehicleDef> {
    vec![
        preset("alfa-pendular"),
        preset("freight-wagon"),
        tri_wagon_reversed(),
        stranger(),
        preset("freight-wagon"),
        preset("alfa-pendular"),
        tri_wagon(),
    ]
}

fn candidates() -> Vec<Candidate> {
    vec![
        Candidate::from_vehicle(&preset("alfa-pendular")),
        Candidate::from_vehicle(&preset("freight-wagon")),
        Candidate::from_vehicle(&tri_wagon()),
    ]
}

fn group(first: usize, count: usize, id: Identification, names: &[&str]) -> VehicleGroup {
    VehicleGroup {
        first_axle: first,
        axle_count: count,
        identification: id,
        candidates: names.iter().map(|s| s.to_string()).collect(),
    }
}

/// The mixed train's groups with `candidates()`: the freight wagons `freight` (one name, or two
/// when ambiguous).
fn expected_groups(freight: &[&str]) -> Vec<VehicleGroup> {
    use Identification::*;
    let f = if freight.len() == 1 {
        Identified
    } else {
        Ambiguous
    };
    vec![
        group(0, 4, Identified, &["alfa-pendular"]),
        group(4, 2, f, freight),
        group(6, 3, Identified, &["tri-wagon"]),
        group(9, 2, Unidentified, &[]),
        group(11, 2, f, freight),
        group(13, 4, Identified, &["alfa-pendular"]),
        group(17, 3, Identified, &["tri-wagon"]),
    ]
}

/// Positions within `tol` plus 1e-4 of the distance: the speed from a 3 m site is good to about
/// 1e-4 (the profile shifts each pair's pulse times alike for every axle), and a 1 km train's
/// rear axle's position carries that relative error.
/// One axle's readings in a train against the same vehicle's read alone: the same pairs read,
/// each within 20 N (the baseline of each record is taken from its own quiet samples).
fn assert_close(got: &[Option<f64>], want: &[Option<f64>], axle: usize) {
    assert_eq!(got.len(), want.len(), "axle {axle}");
    for (g, w) in got.iter().zip(want) {
        match (g, w) {
            (Some(g), Some(w)) => assert!((g - w).abs() < 20.0, "axle {axle}: {g} vs {w}"),
            _ => assert_eq!(g, w, "axle {axle}"),
        }
    }
}

fn assert_positions(r: &SignalReading, truth: &[f64], tol: f64) {
    assert_eq!(r.axle_positions_m.len(), truth.len());
    for (j, (got, want)) in r.axle_positions_m.iter().zip(truth).enumerate() {
        assert!(
            (got - want).abs() < tol + 1e-4 * want.abs(),
            "axle {j}: {got} vs {want}"
        );
    }
    // Spacings within `tol`, however long the train.
    for (j, (g, w)) in r
        .axle_positions_m
        .windows(2)
        .zip(truth.windows(2))
        .enumerate()
    {
        let (g, w) = (g[0] - g[1], w[0] - w[1]);
        assert!((g - w).abs() < tol, "spacing {j}: {g} vs {w}");
    }
}

#[test]
fn a_mixed_train_is_read_up_and_down() {
    let speed = 20.0;
    let t = superpose(&mixed_train(), speed, 5000.0);
    let up = read_signals(&t.signals).unwrap();
    assert_eq!(up.direction, Direction::Up);
    assert_eq!(up.readings_n.len(), 20);
    assert!(
        (up.speed_mps / speed - 1.0).abs() < 1e-3,
        "{}",
        up.speed_mps
    );
    // Constant speed: no acceleration is found (fitted or not, it is far below a gentle one).
    assert!(
        up.acceleration_mps2.abs() < 0.005,
        "{}",
        up.acceleration_mps2
    );
    assert!(
        up.axle_speeds_mps
            .iter()
            .all(|v| (v / speed - 1.0).abs() < 2e-3)
    );
    assert_positions(&up, &t.positions_m, 0.01);
    // Crossing times: the site centre (26.8 m) reached by axle j when the leading axle is at
    // 26.8 − x_j, i.e. at (26.8 − x_j) / v on the simulation's clock.
    let centre = 0.5 * (t.signals.pairs[0].x_m + t.signals.pairs[5].x_m);
    for (tj, xj) in up.crossing_times_s.iter().zip(&t.positions_m) {
        let want = (centre - xj) / speed;
        assert!((tj - want).abs() < 1e-3, "{tj} vs {want}");
    }

    let down = read_signals(&mirrored(&t.signals)).unwrap();
    assert_eq!(down.direction, Direction::Down);
    assert!((down.speed_mps - up.speed_mps).abs() < 1e-9);
    assert_positions(&down, &up.axle_positions_m, 1e-9);
    // The same readings, the pairs in mirrored order.
    for (a, b) in down.readings_n.iter().zip(&up.readings_n) {
        let flipped: Vec<_> = b.iter().rev().copied().collect();
        assert_eq!(a, &flipped);
    }
    let groups = identify(&down.axle_positions_m, &candidates());
    assert_eq!(groups, expected_groups(&["freight-wagon"]));
}

#[test]
fn a_mixed_train_is_identified_with_one_stranger_and_an_ambiguous_type() {
    let t = superpose(&mixed_train(), 20.0, 5000.0);
    // On the true positions and on the positions read from the signals.
    assert_eq!(
        identify(&t.positions_m, &candidates()),
        expected_groups(&["freight-wagon"])
    );
    let train = read_train(&t.signals, &candidates(), QUIET_M).unwrap();
    assert_eq!(train.vehicles, expected_groups(&["freight-wagon"]));
    assert_eq!(train.direction, Direction::Up);
    assert_eq!(train.readings_n.len(), 20);
    assert!(train.readings_n.iter().all(|r| r.len() == 6));
    assert!(
        train
            .warnings
            .iter()
            .any(|w| w.code == WarningCode::Unidentified && w.axles == [9, 10]),
        "{:?}",
        train.warnings
    );
    // A second type with the freight wagon's spacings: both freight wagons become ambiguous,
    // naming both, and nothing else changes.
    let mut more = candidates();
    more.push(Candidate {
        name: "freight-wagon-b".into(),
        axle_positions_m: vec![0.0, -6.0 + 0.8 * AXLE_SPACING_TOLERANCE_M],
    });
    let train = read_train(&t.signals, &more, QUIET_M).unwrap();
    assert_eq!(
        train.vehicles,
        expected_groups(&["freight-wagon", "freight-wagon-b"])
    );
    // Beyond the tolerance it is not a freight wagon-b.
    more[3].axle_positions_m = vec![0.0, -6.0 + 1.2 * AXLE_SPACING_TOLERANCE_M];
    assert_eq!(
        identify(&t.positions_m, &more),
        expected_groups(&["freight-wagon"])
    );
}

#[test]
fn identification_keeps_gaps_plausible_and_prefers_whole_vehicles() {
    let freight = Candidate::from_vehicle(&preset("freight-wagon"));
    // Two axles 6 m apart but only 0.5 m behind the previous axle: no coupled vehicle is that
    // close, so it is not a wagon; the three axles are one unidentified run.
    let close = [0.0, -0.5, -6.5];
    assert_eq!(
        identify(&close, std::slice::from_ref(&freight)),
        vec![group(0, 3, Identification::Unidentified, &[])]
    );
    // 6 m, 5 m, 6 m: two wagons, or one four-axle type with those spacings: the fewest groups.
    let four = Candidate {
        name: "twin".into(),
        axle_positions_m: vec![0.0, -6.0, -11.0, -17.0],
    };
    let pos = [0.0, -6.0, -11.0, -17.0];
    assert_eq!(
        identify(&pos, &[freight.clone(), four]),
        vec![group(0, 4, Identification::Identified, &["twin"])]
    );
    assert_eq!(
        identify(&pos, std::slice::from_ref(&freight)),
        vec![
            group(0, 2, Identification::Identified, &["freight-wagon"]),
            group(2, 2, Identification::Identified, &["freight-wagon"]),
        ]
    );
    assert!(identify(&[], &[freight]).is_empty());
}

#[test]
fn superposed_train_readings_equal_each_vehicles_own_readings() {
    // Sixty vehicles (1 km), about 52 s of record at 5 kHz on six pairs: each axle's readings
    // and pulse times in the train are its vehicle's when read alone. (At 20 m/s a sample is
    // 4 mm, so every offset is whole samples and no gap edge falls exactly on a sample.)
    let mut vehicles = Vec::new();
    for i in 0..60 {
        vehicles.push(match i % 3 {
            0 => preset("freight-wagon"),
            1 => tri_wagon(),
            _ => preset("alfa-pendular"),
        });
    }
    let speed = 20.0;
    let t = superpose(&vehicles, speed, 5000.0);
    assert!(t.signals.pairs[0].load_n.len() > 100_000);
    let started = std::time::Instant::now();
    let r = read_signals(&t.signals).unwrap();
    eprintln!(
        "60 vehicles, {} samples per pair: read in {:?}",
        t.signals.pairs[0].load_n.len(),
        started.elapsed()
    );
    assert_eq!(r.readings_n.len(), t.positions_m.len());
    assert_eq!(r.readings_n.len(), 20 * (2 + 3 + 4));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_positions(&r, &t.positions_m, 0.01);
    let mut singles = std::collections::HashMap::new();
    for ((p, &first), &shift) in t.passages.iter().zip(&t.first_axle).zip(&t.shift) {
        let alone = singles
            .entry(p.vehicle.clone())
            .or_insert_with(|| read_signals(&p.signals).unwrap());
        // Equal but for the baseline (docs/signals.md "Pulses", step 3): the median of the quiet
        // samples, which in the train hold the neighbours' rail-inertia dips, not the vehicle's
        // alone: some newtons (under 20 N).
        for (k, want) in alone.readings_n.iter().enumerate() {
            assert_close(&r.readings_n[first + k], want, first + k);
        }
        // Its crossing times, delayed by the vehicle's shift.
        for (k, want) in alone.crossing_times_s.iter().enumerate() {
            let got = r.crossing_times_s[first + k] - shift as f64 / 5000.0;
            assert!(
                (got - want).abs() < 2e-5,
                "axle {}: {got} vs {want}",
                first + k
            );
        }
    }
    // The readings of each vehicle alone are the model's readings at the pair centres within
    // the pulse's own variation over its central half (as for one vehicle).
    for p in &t.passages[..3] {
        let alone = &singles[&p.vehicle];
        for (got, want) in alone.readings_n.iter().zip(&p.pair_readings_n) {
            for (g, w) in got.iter().zip(want) {
                let g = g.unwrap();
                assert!((g - w).abs() / w < 5e-3, "{}: {g} vs {w}", p.vehicle);
            }
        }
    }
    let train = read_train(
        &t.signals,
        &[
            Candidate::from_vehicle(&preset("freight-wagon")),
            Candidate::from_vehicle(&tri_wagon()),
            Candidate::from_vehicle(&preset("alfa-pendular")),
        ],
        QUIET_M,
    )
    .unwrap();
    assert_eq!(train.vehicles.len(), 60);
    for (g, p) in train.vehicles.iter().zip(&t.passages) {
        assert_eq!(g.identification, Identification::Identified);
        assert_eq!(g.candidates, vec![p.vehicle.clone()]);
    }
}

#[test]
fn an_empty_wagon_behind_loaded_stock_is_seen() {
    // 45 kN axles between 214 kN ones: a fifth of the tallest pulse, below the half-height a
    // single threshold would set; each pulse's flanks at half its own height read it as alone.
    let speed = 20.0;
    let loaded = single(&preset("freight-wagon"), speed, 5000.0);
    let empty = single_loaded(
        &preset("freight-wagon"),
        Some(vec![45_000.0; 2]),
        speed,
        5000.0,
    );
    let t = superpose_passages(vec![loaded.clone(), empty.clone(), loaded], speed, 5000.0);
    let r = read_signals(&t.signals).unwrap();
    assert_eq!(r.readings_n.len(), 6);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let alone = read_signals(&empty.signals).unwrap();
    for (k, want) in alone.readings_n.iter().enumerate() {
        assert_close(&r.readings_n[2 + k], want, 2 + k);
    }
    for (got, want) in alone.readings_n.iter().zip(&empty.pair_readings_n) {
        for (g, w) in got.iter().zip(want) {
            let g = g.unwrap();
            assert!((g - w).abs() / w < 5e-3, "{g} vs {w}");
        }
    }
    let groups = identify(
        &r.axle_positions_m,
        &[Candidate::from_vehicle(&preset("freight-wagon"))],
    );
    assert_eq!(groups.len(), 3);
    assert!(
        groups
            .iter()
            .all(|g| g.identification == Identification::Identified && g.axle_count == 2)
    );
}

#[test]
fn a_noisy_train_is_still_read_and_identified() {
    // 400 N of gauge noise per sample on the mixed train (as the single-vehicle test of
    // tests/method/method.rs): the same groups, positions within the matching tolerance, and each
    // axle's mean reading within 2e-3 of the model's P_dyn.
    let mut t = superpose(&mixed_train(), 20.0, 5000.0);
    let mut noise = railwim::model::site::noise_stream(11);
    for p in &mut t.signals.pairs {
        p.load_n
            .iter_mut()
            .for_each(|v| *v += 400.0 * noise.next_normal());
    }
    let train = read_train(&t.signals, &candidates(), QUIET_M).unwrap();
    assert_eq!(train.vehicles, expected_groups(&["freight-wagon"]));
    let got = train.axle_positions_m.as_ref().unwrap();
    for (g, w) in got.iter().zip(&t.positions_m) {
        assert!((g - w).abs() < AXLE_SPACING_TOLERANCE_M / 2.0, "{g} vs {w}");
    }
    let p_dyn: Vec<f64> = t.passages.iter().flat_map(|p| p.p_dyn_n.clone()).collect();
    for (r, want) in train.readings_n.iter().zip(&p_dyn) {
        assert_eq!(r.len(), 6);
        let mean = r.iter().sum::<f64>() / 6.0;
        assert!((mean - want).abs() / want < 2e-3, "{mean} vs {want}");
    }
    let sigma = train.noise_from_signals.unwrap();
    assert!(sigma > 0.0 && sigma < 400.0, "{sigma}");
}

/// The record resampled onto a clock along which the train accelerates: x(t) = v0 t + ½ a t²
/// for the leading axle (t = 0 at x = 0, as the constant-speed record's clock), by linear
/// interpolation of the constant-speed record as a function of the distance travelled.
fn warped(s: &Signals, speed: f64, v0: f64, a: f64, rate: f64) -> Signals {
    let n = s.pairs[0].load_n.len();
    let x_start = speed * s.t0_s;
    let x_end = speed * (s.t0_s + (n - 1) as f64 / s.sample_rate_hz);
    let time_at = |x: f64| (-v0 + (v0 * v0 + 2.0 * a * x).sqrt()) / a;
    let (t_start, t_end) = (time_at(x_start), time_at(x_end));
    let m = ((t_end - t_start) * rate).floor() as usize;
    let pairs = s
        .pairs
        .iter()
        .map(|p| PairSignal {
            load_n: (0..m)
                .map(|i| {
                    let t = t_start + i as f64 / rate;
                    let x = v0 * t + 0.5 * a * t * t;
                    let f = ((x / speed - s.t0_s) * s.sample_rate_hz).clamp(0.0, (n - 1) as f64);
                    let k = (f.floor() as usize).min(n - 2);
                    let w = f - k as f64;
                    (1.0 - w) * p.load_n[k] + w * p.load_n[k + 1]
                })
                .collect(),
            ..p.clone()
        })
        .collect();
    Signals {
        sample_rate_hz: rate,
        t0_s: t_start,
        pairs,
    }
}

#[test]
fn an_accelerating_train_gives_back_its_acceleration_speed_and_spacings() {
    // Simulated at 20 m/s and 20 kHz (1 mm a sample), resampled at 5 kHz onto a clock on which
    // the train runs 12 m/s at t = 0 and accelerates at 0.4 m/s² (up) or brakes (down).
    let t = superpose(&mixed_train(), 20.0, 20_000.0);
    for (v0, a) in [(12.0, 0.4), (16.0, -0.3)] {
        let w = warped(&t.signals, 20.0, v0, a, 5000.0);
        for (signals, direction) in [(w.clone(), Direction::Up), (mirrored(&w), Direction::Down)] {
            let r = read_signals(&signals).unwrap();
            assert_eq!(r.direction, direction);
            assert!(
                (r.acceleration_mps2 - a).abs() < 0.01 * a.abs(),
                "a = {} vs {a}",
                r.acceleration_mps2
            );
            // v0 from each axle's crossing: v_j − a t_j on the warp's clock.
            for (v, tj) in r.axle_speeds_mps.iter().zip(&r.crossing_times_s) {
                let got = v - r.acceleration_mps2 * tj;
                assert!((got - v0).abs() < 0.02, "v0 = {got} vs {v0}");
                // And the speed at the crossing is the warp's at that time.
                assert!((v - (v0 + a * tj)).abs() < 0.02, "{v} at {tj}");
            }
            assert_positions(&r, &t.positions_m, AXLE_SPACING_TOLERANCE_M / 2.0);
            assert_eq!(
                identify(&r.axle_positions_m, &candidates()),
                expected_groups(&["freight-wagon"])
            );
        }
    }
}

#[test]
fn a_single_vehicle_is_read_at_one_speed_in_either_direction() {
    // A short record does not determine an acceleration: the fit is the constant speed.
    let p = single(&preset("alfa-pendular"), 30.0, 5000.0);
    let up = read_signals(&p.signals).unwrap();
    let down = read_signals(&mirrored(&p.signals)).unwrap();
    for (r, d) in [(&up, Direction::Up), (&down, Direction::Down)] {
        assert_eq!(r.direction, d);
        assert_eq!(r.acceleration_mps2, 0.0);
        assert!(r.axle_speeds_mps.iter().all(|v| *v == r.speed_mps));
        assert!((r.speed_mps / 30.0 - 1.0).abs() < 1e-3);
        assert_positions(r, &p.axle_positions_m, 0.01);
    }
}

#[test]
fn csv_and_json_give_the_same_signals_and_reading() {
    let t = superpose(&mixed_train(), 20.0, 5000.0);
    let site = Site::from_input(&SiteInput::default()).unwrap();
    let csv = write_logger_csv(&t.signals);
    assert!(csv.starts_with("t_s,pair_0@25.3m,"));
    let from_csv = parse_logger_csv(&csv, &site).unwrap();
    let json = serde_json::to_string(&t.signals).unwrap();
    let from_json: Signals = serde_json::from_str(&json).unwrap();
    assert_eq!(from_csv, t.signals);
    assert_eq!(from_json, t.signals);
    assert_eq!(
        read_signals(&from_csv).unwrap(),
        read_signals(&from_json).unwrap()
    );
    // Another logger's layout: CRLF, spaces, a byte-order mark, times rounded to 0.1 µs. The
    // values are ramps of railway size (tens of kN): a record whose pulses are not a railway's
    // in its unit is refused (docs/signals.md "Records with a logger's artefacts").
    let mut other = String::from("\u{feff}t_s, left 1, left 2, left 3, left 4, left 5, left 6\r\n");
    for i in 0..200 {
        let t = 1.25 + i as f64 / 5000.0;
        other.push_str(&format!("{t:.7}"));
        for p in 0..6 {
            other.push_str(&format!(", {}", (500 * i * (p + 1)) as f64));
        }
        other.push_str("\r\n");
    }
    let s = parse_logger_csv(&other, &site).unwrap();
    assert_eq!(s.sample_rate_hz, 5000.0);
    assert_eq!(s.t0_s, 1.25);
    assert_eq!(s.pairs[2].load_n[7], 10_500.0);
    assert_eq!(s.pairs[5].x_m, site.pair_x_m[5]);
}

fn csv_error(text: &str) -> (String, String) {
    let site = Site::from_input(&SiteInput::default()).unwrap();
    let e = parse_logger_csv(text, &site).unwrap_err();
    (e.field, e.message)
}

fn rows(n: usize, f: impl Fn(usize) -> String) -> String {
    let mut s = String::from("t_s,a,b,c,d,e,f\n");
    for i in 0..n {
        s.push_str(&f(i));
        s.push('\n');
    }
    s
}

#[test]
fn garbage_and_oversize_csv_is_refused_naming_the_field() {
    let good = |i: usize| format!("{},1,2,3,4,5,6", i as f64 * 0.0002);
    assert_eq!(csv_error("").0, "csv");
    assert_eq!(csv_error("time,a,b,c,d,e,f\n0,1,2,3,4,5,6").0, "csv.header");
    let (field, message) = csv_error("t_s,a,b\n0,1,2");
    assert_eq!(field, "csv.header");
    assert!(message.contains("6 gauge pairs"), "{message}");
    // Line numbers count the header as line 1.
    let bad_cell = rows(50, |i| {
        if i == 10 {
            "0.002,1,2,x,4,5,6".into()
        } else {
            good(i)
        }
    });
    assert_eq!(csv_error(&bad_cell).0, "csv.line[12].pair_2");
    let nan = rows(50, |i| {
        if i == 3 {
            "0.0006,1,NaN,3,4,5,6".into()
        } else {
            good(i)
        }
    });
    assert_eq!(csv_error(&nan).0, "csv.line[5].pair_1");
    let short = rows(50, |i| if i == 4 { "0.0008,1,2".into() } else { good(i) });
    assert_eq!(csv_error(&short).0, "csv.line[6].pair_2");
    let long = rows(50, |i| if i == 4 { good(i) + ",7" } else { good(i) });
    assert_eq!(csv_error(&long).0, "csv.line[6]");
    let jitter = rows(50, |i| {
        if i == 20 {
            "0.00406,1,2,3,4,5,6".into()
        } else {
            good(i)
        }
    });
    assert_eq!(csv_error(&jitter).0, "csv.line[22].t_s");
    assert_eq!(csv_error(&rows(10, good)).0, "csv");
    let slow = rows(50, |i| format!("{},1,2,3,4,5,6", i as f64 * 0.1));
    assert_eq!(csv_error(&slow).0, "csv.t_s");
    // Bytes that are no CSV at all, as text: an error, never a panic.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let bytes: Vec<u8> = (0..20_000)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 56) as u8
        })
        .collect();
    let noise = String::from_utf8_lossy(&bytes);
    assert!(csv_error(&noise).0.starts_with("csv"));
    assert!(
        csv_error(&format!("t_s,a,b,c,d,e,f\n{noise}"))
            .0
            .starts_with("csv.line[")
    );
    // Too many bytes, and too many rows.
    let (field, message) = csv_error(&" ".repeat(MAX_CSV_BYTES + 1));
    assert_eq!(field, "csv");
    assert!(message.contains("bytes"), "{message}");
    let (field, message) = csv_error(&rows(2_000_001, |_| "0,0,0,0,0,0,0".into()));
    assert_eq!(field, "csv");
    assert!(message.contains("samples per pair"), "{message}");
}

#[test]
fn an_oversize_record_is_refused_naming_the_field() {
    let pair = |x: f64, n: usize| PairSignal {
        x_m: x,
        gap_m: 0.25,
        load_n: vec![0.0; n],
        rail: None,
    };
    // Seven pairs, each within its own bound, more than the record's in all.
    let per_pair = MAX_RECORD_SAMPLES / 7 + 1;
    let big = Signals {
        sample_rate_hz: 5000.0,
        t0_s: 0.0,
        pairs: (0..7)
            .map(|p| pair(25.3 + 0.6 * p as f64, per_pair))
            .collect(),
    };
    let e = read_signals(&big).unwrap_err();
    assert_eq!(e.field, "passage.pairs", "{}", e.message);
    assert!(e.message.contains("1.5 km train"), "{}", e.message);
    // Pairs out of the site's order.
    let mut swapped = superpose(&[preset("freight-wagon")], 20.0, 5000.0).signals;
    swapped.pairs.swap(1, 2);
    let e = read_signals(&swapped).unwrap_err();
    assert_eq!(e.field, "passage.pairs[2].x_m");
    assert!(e.message.contains("increasing x_m"), "{}", e.message);
}

/// A light axle whose trailing flank ramps down through the detection level (an empty wagon's
/// 45 kN behind a 214 kN one): its half height lies below the level, so its flanks are followed
/// past the detected run. Its reading is its plateau, and a pulse whose flank would otherwise be
/// extrapolated far past the record cannot panic.
#[test]
fn a_light_pulse_with_a_ramped_flank_reads_its_plateau() {
    let rate = 5000.0;
    let (heavy, light) = (214_000.0, 45_000.0);
    let pulse = |at: usize, n: usize, plateau: f64, tail: &[f64], out: &mut Vec<f64>| {
        // Not held flat (a saturated pair would be left out): a ripple of 1e-4.
        for k in 0..n {
            out[at + k] = plateau * (1.0 + 1e-4 * (k as f64).sin());
        }
        for (k, v) in tail.iter().enumerate() {
            out[at + n + k] = *v;
        }
    };
    let record = |shift: usize| {
        let mut v = vec![0.0; 2000];
        pulse(200 + shift, 60, heavy, &[], &mut v);
        pulse(
            900 + shift,
            8,
            light,
            &[33_000.0, 31_500.0, 20_000.0, 5_000.0],
            &mut v,
        );
        v
    };
    let signals = Signals {
        sample_rate_hz: rate,
        t0_s: 0.0,
        pairs: (0..3)
            .map(|p| PairSignal {
                x_m: 0.3 + 0.6 * p as f64,
                gap_m: 0.25,
                load_n: record(300 * p),
                rail: None,
            })
            .collect(),
    };
    let r = read_signals(&signals).expect("two axles are read");
    assert_eq!(r.readings_n.len(), 2);
    for (j, want) in [heavy, light].into_iter().enumerate() {
        for got in r.readings_n[j].iter().flatten() {
            assert!(
                (got - want).abs() < 2e-4 * want,
                "axle {j}: {got} for {want}"
            );
        }
    }
    // The reviewer's case: a small pulse whose last sample sits a hair above the next one.
    let mut tiny = vec![0.0; 400];
    for (k, v) in tiny.iter_mut().enumerate().take(80).skip(50) {
        *v = 990.0 + k as f64 / 8.0;
    }
    tiny[200..204].copy_from_slice(&[200.0, 200.0, 200.0, 150.001]);
    tiny[204] = 150.0;
    let shifted: Vec<f64> = std::iter::repeat_n(0.0, 10)
        .chain(tiny.iter().copied())
        .take(400)
        .collect();
    let odd = Signals {
        sample_rate_hz: rate,
        t0_s: 0.0,
        pairs: vec![
            PairSignal {
                x_m: 0.3,
                gap_m: 0.25,
                load_n: tiny,
                rail: None,
            },
            PairSignal {
                x_m: 0.9,
                gap_m: 0.25,
                load_n: shifted,
                rail: None,
            },
        ],
    };
    // Read or refused, never a panic; a reading is within the record's values.
    if let Ok(r) = read_signals(&odd) {
        for v in r.readings_n.iter().flatten().flatten() {
            assert!((0.0..=1000.0).contains(v), "{v}");
        }
    }
}

/// `quiet_m` is the weighing's: a record is quiet at an end when its margin there (the travel
/// from the record's edge to the nearest pulse) is at least `quiet_m`, whatever that margin is.
#[test]
fn the_quiet_margin_is_the_one_asked_for() {
    let t = superpose(&mixed_train(), 20.0, 5000.0);
    let at = |q: f64| {
        read_train(&t.signals, &candidates(), q)
            .unwrap()
            .record
            .expect("a raw record has edges")
    };
    let margins = at(QUIET_M).margins_m;
    assert!(margins.iter().all(|m| *m > 0.5), "{margins:?}");
    for (end, &m) in margins.iter().enumerate() {
        assert!(at(m - 0.25).quiet()[end], "end {end}: margin {m}");
        assert!(!at(m + 0.25).quiet()[end], "end {end}: margin {m}");
    }
    assert_eq!(at(0.0).quiet(), [true, true]);
}
