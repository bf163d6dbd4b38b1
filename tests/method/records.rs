//! Records with a logger's artefacts (docs/signals.md "Records with a logger's artefacts"): the
//! generator against independent truths, the CSV units and the plausibility refusal, and each
//! benign artefact weighed through today's reading path with every true axle load inside its
//! interval; every artefact at once at its typical size, and the coverage of axle, vehicle,
//! train, wheel and ΔQ intervals through them (docs/validation.md "Field records"); and a
//! simulated train read back complete from its record (docs/signals.md "Incomplete trains").

use crate::common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::OnceLock;

use railwim::model::discrete::{ContactLaw, EngineChoice, Support};
use railwim::model::rails::Rail;
use railwim::model::site::{Rails, Site, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::train::{DEFAULT_VEHICLE_GAP_M, Direction, Train};
use railwim::model::unevenness::{ProfileInput, TrackClass, UniformStream};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::band::CalibrationDocument;
use railwim::wim::calibration::{Calibration, CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::estimate::{EstimateOptions, PassageInput, RawPassage, estimate};
use railwim::wim::identify::{Candidate, read_train};
use railwim::wim::logger::{
    CsvUnit, median_pulse_height, parse_logger_csv, write_logger_csv, write_logger_csv_in,
};
use railwim::wim::no_progress;
use railwim::wim::records::{
    DEFAULT_SPIKE_N, LoggerArtefacts, butterworth_coefficients, butterworth_lowpass,
};
use railwim::wim::signals::{ReadingMode, read_signals};
use railwim::wim::simulation::{
    PairSignal, Passage, RECORD_MARGIN_M, Signals, SimulationSpec, TrainSpec, simulate,
    simulate_train,
};
use railwim::wim::train::{QUIET_M, TrainInput, estimate_train_input};
use rayon::prelude::*;
use serde_json::json;

// ---------------------------------------------------------------------------------------------
// Allocation counting: each thread's live bytes and their peak, so that one test can measure
// what a call allocates while the others run on their own threads.

struct Counting;

thread_local! {
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn count(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let v = live.get() + delta;
        live.set(v);
        let _ = PEAK.try_with(|peak| {
            if v > peak.get() {
                peak.set(v)
            }
        });
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            count(layout.size() as isize);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        count(-(layout.size() as isize));
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            count(new_size as isize - layout.size() as isize);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The peak of this thread's extra live bytes while `f` runs.
fn peak_bytes<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let start = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(start));
    let out = f();
    let peak = PEAK.with(Cell::get) - start;
    (out, peak.max(0) as usize)
}

// ---------------------------------------------------------------------------------------------
// The passage and its calibration, shared by the weighing tests.

const SPEED_MPS: f64 = 30.0;
const NOISE_N: f64 = 200.0;
const NOISE_SEED: u64 = 11;

fn spec() -> SimulationSpec {
    SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: Vehicle::preset("alfa-pendular").expect("preset"),
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: SPEED_MPS,
        profile: ProfileInput::Synthetic {
            track_class: 6,
            seed: 3,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: NOISE_N,
        noise_seed: NOISE_SEED,
    }
}

/// The clean passage (gauge noise only).
fn clean() -> &'static Passage {
    static P: OnceLock<Passage> = OnceLock::new();
    P.get_or_init(|| simulate(&spec()).expect("simulates"))
}

/// One calibration of the vehicle at the passage's speed and class (the `vehicle` method, the
/// CLI's default; 50 profiles take about a second), shared by the weighing tests.
fn calibration() -> &'static Calibration {
    static C: OnceLock<Calibration> = OnceLock::new();
    C.get_or_init(|| calibration_at("alfa-pendular", SPEED_MPS, 50))
}

fn with(logger: LoggerArtefacts) -> Passage {
    clean()
        .clone()
        .with_logger(&logger, NOISE_SEED)
        .expect("artefacts apply")
}

/// Weighs `signals` and asserts every true axle load inside its interval.
fn assert_weighed(label: &str, signals: &Signals) {
    assert_weighed_by(calibration(), &clean().static_axle_loads_n, label, signals);
}

/// Weighs `signals` with `calibration` and asserts every load of `truth` inside its interval.
fn assert_weighed_by(calibration: &Calibration, truth: &[f64], label: &str, signals: &Signals) {
    let e = estimate(
        calibration,
        &PassageInput::Raw(RawPassage {
            signals: signals.clone(),
            unsprung_mass_kg: None,
        }),
        EstimateOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{label}: not weighed: {e}"));
    assert_eq!(e.axles.len(), truth.len(), "{label}: axles");
    for (j, (a, q)) in e.axles.iter().zip(truth).enumerate() {
        assert!(
            a.min_n <= *q && *q <= a.max_n,
            "{label}: axle {j}'s true {q} N outside [{}, {}] (estimate {}, {} readings; warnings {:?})",
            a.min_n,
            a.max_n,
            a.estimate_n,
            a.readings,
            e.warnings
        );
        // The record is flat-free: no artefact may read as a wheel's impact.
        let i = a
            .impact
            .as_ref()
            .unwrap_or_else(|| panic!("{label}: axle {j} was not looked at for impacts"));
        assert!(!i.seen, "{label}: axle {j} sees an impact: {i:?}");
    }
}

fn logger(v: serde_json::Value) -> LoggerArtefacts {
    serde_json::from_value(v).expect("a logger document")
}

// ---------------------------------------------------------------------------------------------
// Weighing through the artefacts that must keep working.

#[test]
fn the_clean_record_is_weighed_within_its_intervals() {
    assert_weighed("clean", &clean().signals);
}

/// The logger seeds every artefact is drawn with: one draw could be lucky (eight offsets whose
/// mean over the pairs is near zero), eight are the artefact's range.
const LOGGER_SEEDS: std::ops::RangeInclusive<u64> = 1..=8;

/// Weighs the passage through `artefacts` drawn with each of [`LOGGER_SEEDS`].
fn assert_weighed_through(label: &str, artefacts: serde_json::Value) {
    for seed in LOGGER_SEEDS {
        let mut l = artefacts.clone();
        l["seed"] = json!(seed);
        let p = with(logger(l));
        assert_weighed(&format!("{label}, logger seed {seed}"), &p.signals);
    }
}

#[test]
fn a_baseline_offset_of_8_kn_per_pair_is_weighed() {
    assert_weighed_through("offset ±8 kN", json!({"offset_n": 8000.0}));
}

#[test]
fn a_drift_of_5_kn_is_weighed() {
    assert_weighed_through("drift ±5 kN", json!({"drift_n": 5000.0}));
}

#[test]
fn a_250_hz_low_pass_is_weighed() {
    assert_weighed_through("low-pass 250 Hz", json!({"lowpass_hz": 250.0}));
}

#[test]
fn a_50_hz_hum_with_50_n_quantisation_is_weighed() {
    assert_weighed_through(
        "hum 1 kN at 50 Hz, quantum 50 N",
        json!({"hum_n": 1000.0, "hum_hz": 50.0, "quantum_n": 50.0}),
    );
}

#[test]
fn a_pair_wired_backwards_is_weighed() {
    for pair in [0, 2, 5] {
        assert_weighed_through(
            &format!("pair {pair} flipped"),
            json!({"flip_pairs": [pair]}),
        );
    }
}

/// Whether any of pair `pair`'s samples differs between `a` and `b` inside a pulse (above half
/// the clean pair's pulse height).
fn touches_a_pulse(clean: &Signals, held: &Signals, pair: usize) -> bool {
    let c = &clean.pairs[pair].load_n;
    let h = &held.pairs[pair].load_n;
    let top = c.iter().copied().fold(0.0, f64::max);
    c.iter()
        .zip(h)
        .any(|(x, y)| x != y && (*x > 0.5 * top || *y > 0.5 * top))
}

#[test]
fn a_40_ms_dropout_on_one_pair_is_weighed() {
    // The first four seeds whose dropout lands on a pulse: the hard case (a dropout in the quiet
    // part changes nothing).
    let dropout = |seed: u64| logger(json!({"dropouts": [{"pair": 3, "ms": 40.0}], "seed": seed}));
    let seeds: Vec<u64> = (0..400)
        .filter(|&seed| {
            let mut s = clean().signals.clone();
            dropout(seed).apply(&mut s, NOISE_SEED).is_ok()
                && touches_a_pulse(&clean().signals, &s, 3)
        })
        .take(4)
        .collect();
    assert_eq!(seeds.len(), 4, "seeds that put the dropout on a pulse");
    for seed in seeds {
        let p = with(dropout(seed));
        assert_weighed(
            &format!("40 ms dropout on pair 3 over a pulse, logger seed {seed}"),
            &p.signals,
        );
    }
}

/// The same reading paths on a record of the track on sleepers (docs/model.md §11): the Alfa
/// Pendular's passage from the time-domain engine with Hertz contact, through each artefact above
/// (three logger seeds each), weighed with a calibration on discrete support: every axle's true
/// load inside its interval.
#[test]
fn on_sleepers_every_artefact_is_weighed() {
    let engine = EngineChoice {
        support: Support::Discrete,
        contact: Some(ContactLaw::Hertz),
    };
    let clean = simulate(&SimulationSpec { engine, ..spec() }).expect("simulates");
    let cal = calibrate(
        &CalibrationSpec {
            engine,
            ..calibration_spec("alfa-pendular", SPEED_MPS, 50)
        },
        &no_progress,
    )
    .expect("calibrates");
    let truth = &clean.static_axle_loads_n;
    assert_weighed_by(&cal, truth, "sleepers, clean", &clean.signals);
    for (label, artefacts) in [
        ("offset ±8 kN", json!({"offset_n": 8000.0})),
        ("drift ±5 kN", json!({"drift_n": 5000.0})),
        ("low-pass 250 Hz", json!({"lowpass_hz": 250.0})),
        (
            "hum 1 kN, quantum 50 N",
            json!({"hum_n": 1000.0, "quantum_n": 50.0}),
        ),
        ("pair 2 flipped", json!({"flip_pairs": [2]})),
        ("3 spikes of 300 kN a pair", json!({"spikes": 3})),
    ] {
        for seed in 1..=3u64 {
            let mut l = artefacts.clone();
            l["seed"] = json!(seed);
            let p = clean
                .clone()
                .with_logger(&logger(l), NOISE_SEED)
                .expect("artefacts apply");
            assert_weighed_by(
                &cal,
                truth,
                &format!("sleepers, {label}, logger seed {seed}"),
                &p.signals,
            );
        }
    }
}

#[test]
fn the_truth_stays_clean_and_the_logger_is_echoed_with_its_seed() {
    let l = logger(json!({"offset_n": 8000.0, "drift_n": 5000.0, "hum_n": 1000.0}));
    let p = with(l.clone());
    let c = clean();
    assert_eq!(p.pair_readings_n, c.pair_readings_n);
    assert_eq!(p.contact_force, c.contact_force);
    assert_eq!(p.static_axle_loads_n, c.static_axle_loads_n);
    assert_ne!(p.signals, c.signals);
    let echoed = p.logger.as_ref().expect("echoed");
    assert_eq!(echoed.seed, Some(NOISE_SEED + 1));
    assert_eq!(
        LoggerArtefacts {
            seed: None,
            ..echoed.clone()
        },
        l
    );
    // The example logger of the docs is a valid document and applies.
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/logger.json"))
            .expect("examples/logger.json");
    let example: LoggerArtefacts = serde_json::from_str(&text).expect("valid");
    assert_eq!(example.offset_n, Some(8000.0));
    assert_eq!(example.lowpass_hz, Some(250.0));
    clean().clone().with_logger(&example, 0).expect("applies");
}

// ---------------------------------------------------------------------------------------------
// The generator against independent truths, on synthetic records.

const RATE: f64 = 5000.0;

/// Six pairs of `n` samples, each `f(pair, i)`.
fn record(n: usize, f: impl Fn(usize, usize) -> f64) -> Signals {
    Signals {
        sample_rate_hz: RATE,
        t0_s: -0.5,
        pairs: (0..6)
            .map(|p| PairSignal {
                x_m: 25.3 + 0.6 * p as f64,
                gap_m: 0.25,
                load_n: (0..n).map(|i| f(p, i)).collect(),
                rail: None,
            })
            .collect(),
    }
}

fn applied(mut s: Signals, l: serde_json::Value) -> Signals {
    logger(l).apply(&mut s, 0).expect("applies");
    s
}

/// A pseudo-random, never-repeating record (a noise-like signal of a few hundred N).
fn noisy(n: usize) -> Signals {
    record(n, |p, i| {
        let x = ((i * 7919 + p * 104_729) % 10_007) as f64;
        300.0 * (x / 10_007.0 - 0.5) + 0.001 * i as f64
    })
}

/// The amplitude of the `f` Hz component of `y` (a whole number of periods) by projection.
fn amplitude(y: &[f64], f: f64, rate: f64) -> f64 {
    let w = std::f64::consts::TAU * f / rate;
    let (mut s, mut c) = (0.0, 0.0);
    for (i, v) in y.iter().enumerate() {
        s += v * (w * i as f64).sin();
        c += v * (w * i as f64).cos();
    }
    2.0 * s.hypot(c) / y.len() as f64
}

#[test]
fn the_butterworth_is_minus_3_db_at_its_cut_off_and_1_at_dc() {
    let (fc, fs) = (250.0, 5000.0);
    // At DC, started in steady state: a constant passes unchanged from the first sample.
    let mut dc = vec![1234.5; 2000];
    butterworth_lowpass(&mut dc, fc, fs);
    assert!(
        dc.iter().all(|v| (v - 1234.5).abs() < 1e-9),
        "{:?}",
        &dc[..4]
    );
    let [b0, b1, b2, a1, a2] = butterworth_coefficients(fc, fs);
    assert!(((b0 + b1 + b2) / (1.0 + a1 + a2) - 1.0).abs() < 1e-12);
    // The gain of a sine in steady state (the first second dropped, one second measured), against
    // the bilinear Butterworth's |H| = 1 / √(1 + (tan(π f/fs) / tan(π fc/fs))⁴).
    for f in [25.0, 100.0, 250.0, 500.0, 1000.0] {
        let n = 2 * fs as usize;
        let w = std::f64::consts::TAU * f / fs;
        let mut y: Vec<f64> = (0..n).map(|i| (w * i as f64).sin()).collect();
        butterworth_lowpass(&mut y, fc, fs);
        let gain = amplitude(&y[n / 2..], f, fs);
        let pi = std::f64::consts::PI;
        let truth = 1.0 / (1.0 + ((pi * f / fs).tan() / (pi * fc / fs).tan()).powi(4)).sqrt();
        assert!((gain - truth).abs() < 1e-6, "{f} Hz: {gain} vs {truth}");
        if f == fc {
            assert!(
                (gain - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-6,
                "{gain}"
            );
        }
    }
}

#[test]
fn offset_drift_and_hum_keep_within_their_sizes() {
    let n = 5000;
    let zero = record(n, |_, _| 0.0);
    let offsets = applied(zero.clone(), json!({"offset_n": 8000.0}));
    let mut values = Vec::new();
    for p in &offsets.pairs {
        let c = p.load_n[0];
        assert!(c.abs() <= 8000.0 && p.load_n.iter().all(|v| *v == c), "{c}");
        values.push(c);
    }
    assert!(
        values.windows(2).any(|w| w[0] != w[1]),
        "one offset per pair"
    );
    let drift = applied(zero.clone(), json!({"drift_n": 5000.0}));
    for p in &drift.pairs {
        let (first, last) = (p.load_n[0], p.load_n[n - 1]);
        assert_eq!(first, 0.0);
        assert!(last.abs() <= 5000.0 && last != 0.0, "{last}");
        // Linear: every sample on the line from 0 to the last.
        for (i, v) in p.load_n.iter().enumerate() {
            assert!((v - last * i as f64 / (n - 1) as f64).abs() < 1e-9);
        }
    }
    let hum = applied(zero.clone(), json!({"hum_n": 1000.0, "hum_hz": 60.0}));
    let mut phases = Vec::new();
    for p in &hum.pairs {
        let peak = p.load_n.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(peak <= 1000.0 + 1e-9 && peak > 990.0, "{peak}");
        // 60 Hz over one second: its amplitude by projection.
        assert!((amplitude(&p.load_n, 60.0, RATE) - 1000.0).abs() < 1e-6);
        phases.push(p.load_n[0]);
    }
    assert!(phases.windows(2).any(|w| w[0] != w[1]), "a phase per pair");
}

#[test]
fn quantisation_rounds_to_multiples_of_the_quantum() {
    let s = noisy(3000);
    let q = applied(s.clone(), json!({"quantum_n": 50.0}));
    for (a, b) in s.pairs.iter().zip(&q.pairs) {
        for (x, y) in a.load_n.iter().zip(&b.load_n) {
            assert_eq!((y / 50.0).round() * 50.0, *y);
            assert!((x - y).abs() <= 25.0 + 1e-9, "{x} → {y}");
        }
    }
}

#[test]
fn spikes_are_counted_single_samples_of_their_height() {
    let s = noisy(3000);
    let spiked = applied(s.clone(), json!({"spikes": 7}));
    for (a, b) in s.pairs.iter().zip(&spiked.pairs) {
        let changed: Vec<f64> = a
            .load_n
            .iter()
            .zip(&b.load_n)
            .filter(|(x, y)| x != y)
            .map(|(x, y)| y - x)
            .collect();
        assert_eq!(changed.len(), 7);
        assert!(
            changed
                .iter()
                .all(|d| (d.abs() - DEFAULT_SPIKE_N).abs() < 1e-6)
        );
    }
    let signs: Vec<bool> = spiked
        .pairs
        .iter()
        .zip(&s.pairs)
        .flat_map(|(b, a)| {
            a.load_n
                .iter()
                .zip(&b.load_n)
                .filter(|(x, y)| x != y)
                .map(|(x, y)| y > x)
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(
        signs.contains(&true) && signs.contains(&false),
        "random signs"
    );
    let small = applied(s.clone(), json!({"spikes": 2, "spike_n": 1000.0}));
    let d: f64 = s.pairs[0]
        .load_n
        .iter()
        .zip(&small.pairs[0].load_n)
        .map(|(x, y)| (y - x).abs())
        .sum();
    assert!((d - 2000.0).abs() < 1e-6);
}

/// The longest run of equal consecutive samples.
fn longest_hold(v: &[f64]) -> usize {
    let (mut best, mut run) = (1, 1);
    for w in v.windows(2) {
        run = if w[0] == w[1] { run + 1 } else { 1 };
        best = best.max(run);
    }
    best
}

#[test]
fn a_dropout_holds_one_value_for_its_samples_and_flips_negate() {
    let s = noisy(3000);
    assert_eq!(longest_hold(&s.pairs[1].load_n), 1);
    for ms in [40.0, 10.1, 0.2] {
        let held = applied(s.clone(), json!({"dropouts": [{"pair": 1, "ms": ms}]}));
        let want = (ms * RATE / 1000.0_f64).round() as usize;
        assert_eq!(longest_hold(&held.pairs[1].load_n), want, "{ms} ms");
        for p in [0, 2, 3, 4, 5] {
            assert_eq!(held.pairs[p], s.pairs[p]);
        }
    }
    let flipped = applied(s.clone(), json!({"flip_pairs": [0, 4]}));
    for (p, (a, b)) in s.pairs.iter().zip(&flipped.pairs).enumerate() {
        let sign = if p == 0 || p == 4 { -1.0 } else { 1.0 };
        assert!(a.load_n.iter().zip(&b.load_n).all(|(x, y)| *y == sign * x));
    }
}

#[test]
fn cuts_shorten_the_record_by_their_samples() {
    let s = noisy(3000);
    let cut = applied(s.clone(), json!({"cut_start_s": 0.1, "cut_end_s": 0.0502}));
    // 0.1 s and 0.0502 s at 5 kHz: 500 and 251 samples.
    for (a, b) in s.pairs.iter().zip(&cut.pairs) {
        assert_eq!(b.load_n.len(), 3000 - 500 - 251);
        assert_eq!(b.load_n[..], a.load_n[500..3000 - 251]);
    }
    assert!((cut.t0_s - (s.t0_s + 0.1)).abs() < 1e-12);
}

#[test]
fn the_same_seed_gives_the_same_record() {
    let every = json!({"offset_n": 8000.0, "drift_n": 5000.0, "hum_n": 1000.0,
        "lowpass_hz": 250.0, "quantum_n": 50.0, "spikes": 3,
        "dropouts": [{"pair": 2, "ms": 40.0}], "flip_pairs": [5], "cut_start_s": 0.01});
    let s = noisy(4000);
    let a = applied(s.clone(), every.clone());
    assert_eq!(a, applied(s.clone(), every.clone()));
    let mut other = every.clone();
    other["seed"] = json!(99);
    assert_ne!(a, applied(s.clone(), other));
    // The default seed is the noise seed + 1.
    let mut explicit = every.clone();
    explicit["seed"] = json!(1);
    assert_eq!(a, applied(s, explicit));
}

#[test]
fn bad_logger_fields_are_refused_naming_them() {
    let field = |l: serde_json::Value| {
        clean()
            .clone()
            .with_logger(&logger(l), 0)
            .expect_err("refused")
            .field
    };
    assert_eq!(field(json!({"lowpass_hz": 2500.0})), "logger.lowpass_hz");
    assert_eq!(field(json!({"lowpass_hz": 0.0})), "logger.lowpass_hz");
    assert_eq!(field(json!({"hum_hz": 3000.0})), "logger.hum_hz");
    assert_eq!(field(json!({"offset_n": -1.0})), "logger.offset_n");
    assert_eq!(field(json!({"drift_n": 1e9})), "logger.drift_n");
    assert_eq!(field(json!({"quantum_n": -50.0})), "logger.quantum_n");
    assert_eq!(field(json!({"spike_n": -1.0})), "logger.spike_n");
    assert_eq!(field(json!({"spikes": 100_000_000})), "logger.spikes");
    assert_eq!(
        field(json!({"dropouts": [{"pair": 1, "ms": 5.0}, {"pair": 6, "ms": 5.0}]})),
        "logger.dropouts[1].pair"
    );
    assert_eq!(
        field(json!({"dropouts": [{"pair": 1, "ms": 0.0}]})),
        "logger.dropouts[0].ms"
    );
    assert_eq!(field(json!({"flip_pairs": [1, 9]})), "logger.flip_pairs[1]");
    assert_eq!(field(json!({"flip_pairs": [1, 1]})), "logger.flip_pairs[1]");
    assert_eq!(field(json!({"cut_end_s": 1000.0})), "logger.cut_end_s");
    assert_eq!(field(json!({"cut_start_s": -1.0})), "logger.cut_start_s");
    // Not finite (only a struct can hold it: JSON has no NaN).
    let nan = LoggerArtefacts {
        hum_n: Some(f64::NAN),
        ..LoggerArtefacts::default()
    };
    let e = clean().clone().with_logger(&nan, 0).expect_err("refused");
    assert_eq!(e.field, "logger.hum_n");
    // An unknown field is refused by the document itself.
    assert!(serde_json::from_value::<LoggerArtefacts>(json!({"offset": 1.0})).is_err());
    assert!(
        serde_json::from_value::<LoggerArtefacts>(json!({"dropouts": [{"pair": 0, "s": 1}]}))
            .is_err()
    );
    // A dropout of a record's worth of samples is refused; of the whole pair it is allowed.
    let n = clean().signals.pairs[0].load_n.len();
    let ms = (n + 1) as f64 * 1000.0 / RATE;
    assert_eq!(
        field(json!({"dropouts": [{"pair": 0, "ms": ms}]})),
        "logger.dropouts[0].ms"
    );
}

// ---------------------------------------------------------------------------------------------
// The logger CSV's units and the plausibility of a record.

fn site() -> Site {
    Site::from_input(&SiteInput::default()).expect("site")
}

#[test]
fn a_kn_csv_round_trips_within_the_quantum() {
    let p = with(logger(json!({"offset_n": 8000.0, "quantum_n": 50.0})));
    let csv = write_logger_csv_in(&p.signals, CsvUnit::Kilonewton);
    let header = csv.lines().next().expect("header");
    assert!(header.starts_with("t_s,pair_0@25.3m [kN],"), "{header}");
    let back = parse_logger_csv(&csv, &site()).expect("reads");
    assert_eq!(back.pairs.len(), p.signals.pairs.len());
    for (a, b) in p.signals.pairs.iter().zip(&back.pairs) {
        assert_eq!(a.load_n.len(), b.load_n.len());
        for (x, y) in a.load_n.iter().zip(&b.load_n) {
            assert!((x - y).abs() <= 50.0, "{x} vs {y}");
            // In fact to the rounding of the division by 1000.
            assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{x} vs {y}");
        }
    }
    // [N], any case, and no unit read the same newtons.
    let n = write_logger_csv_in(&p.signals, CsvUnit::Newton);
    assert!(n.starts_with("t_s,pair_0@25.3m [N],"));
    assert_eq!(parse_logger_csv(&n, &site()).expect("reads"), p.signals);
    let lower = n.replace(" [N]", "[n]");
    assert_eq!(parse_logger_csv(&lower, &site()).expect("reads"), p.signals);
    let bare = write_logger_csv(&p.signals);
    assert_eq!(parse_logger_csv(&bare, &site()).expect("reads"), p.signals);
    let kn_any_case = csv.replace("[kN]", "[KN]");
    assert!(parse_logger_csv(&kn_any_case, &site()).is_ok());
    // The record's median pulse height is a railway axle's (kN), whatever the unit written.
    let h = median_pulse_height(&back);
    assert!((50_000.0..200_000.0).contains(&h), "{h}");
}

/// The header line replaced.
fn with_header(csv: &str, header: &str) -> String {
    let mut lines = csv.lines();
    lines.next();
    let mut out = header.to_string();
    out.push('\n');
    for l in lines {
        out.push_str(l);
        out.push('\n');
    }
    out
}

#[test]
fn a_csv_in_the_wrong_unit_is_refused_naming_the_header() {
    let csv = write_logger_csv_in(&clean().signals, CsvUnit::Kilonewton);
    // kN values under a header without units: they look like kN.
    let bare = csv.replace(" [kN]", "");
    let e = parse_logger_csv(&bare, &site()).expect_err("refused");
    assert_eq!(e.field, "csv.header", "{e:?}");
    assert!(e.message.contains("look like kN"), "{}", e.message);
    assert!(!e.message.contains('\n'));
    // Newtons declared kN: they look like newtons.
    let n = write_logger_csv(&clean().signals);
    let header: Vec<String> = n
        .lines()
        .next()
        .expect("header")
        .split(',')
        .enumerate()
        .map(|(k, c)| {
            if k == 0 {
                c.to_string()
            } else {
                format!("{c} [kN]")
            }
        })
        .collect();
    let e = parse_logger_csv(&with_header(&n, &header.join(",")), &site()).expect_err("refused");
    assert_eq!(e.field, "csv.header", "{e:?}");
    assert!(e.message.contains("look like newtons"), "{}", e.message);
    // Another unit is refused naming its column.
    let mv = csv.replacen("pair_0@25.3m [kN]", "pair_0@25.3m [mV]", 1);
    let e = parse_logger_csv(&mv, &site()).expect_err("refused");
    assert_eq!(e.field, "csv.header[1]", "{e:?}");
    assert!(e.message.contains("[mV]"), "{}", e.message);
    let later = csv.replacen("pair_3@27.1m [kN]", "pair_3@27.1m [daN]", 1);
    assert_eq!(
        parse_logger_csv(&later, &site())
            .expect_err("refused")
            .field,
        "csv.header[4]"
    );
    // One unit for the record.
    let mixed = csv.replacen("pair_2@26.5m [kN]", "pair_2@26.5m [N]", 1);
    assert_eq!(
        parse_logger_csv(&mixed, &site())
            .expect_err("refused")
            .field,
        "csv.header[3]"
    );
    // A column whose position is not its pair's: the record is of another layout.
    let moved = csv.replacen("pair_1@25.9m", "pair_1@26.2m", 1);
    let e = parse_logger_csv(&moved, &site()).expect_err("refused");
    assert_eq!(e.field, "csv.header[2]", "{e:?}");
    // Silence (no train) is refused too, as no railway record.
    let quiet = record(400, |_, i| (i % 7) as f64);
    let e = parse_logger_csv(&write_logger_csv(&quiet), &site()).expect_err("refused");
    assert_eq!(e.field, "csv.header", "{e:?}");
}

#[test]
fn a_huge_header_is_refused_before_any_row_is_read() {
    // Seven million columns, then rows that would each be an error: the header's error comes
    // first, and the parse allocates nothing like the column count (7 million columns would be
    // some 170 MB of column records and 7 million vectors of samples).
    let columns = 7_000_000;
    let mut csv = String::with_capacity(columns * 2 + 100);
    csv.push_str("t_s");
    for _ in 0..columns {
        csv.push_str(",p");
    }
    csv.push_str("\n0,x\n0.0002,x\n");
    let (e, peak) = peak_bytes(|| parse_logger_csv(&csv, &site()));
    let e = e.expect_err("refused");
    assert_eq!(e.field, "csv.header", "{e:?}");
    assert!(
        e.message.contains("7000000 signal columns"),
        "{}",
        e.message
    );
    assert!(peak < 64 * 1024, "the refusal allocated {peak} bytes");
    // A two-rail site: the seventh left column is refused at once.
    let two = Site::from_input(&SiteInput {
        rails: railwim::model::site::Rails::Both,
        ..SiteInput::default()
    })
    .expect("two-rail site");
    let mut csv = String::from("t_s");
    for _ in 0..columns {
        csv.push_str(",p@left");
    }
    csv.push_str("\n0,x\n");
    let (e, peak) = peak_bytes(|| parse_logger_csv(&csv, &two));
    assert_eq!(e.expect_err("refused").field, "csv.header[7]");
    assert!(peak < 64 * 1024, "the refusal allocated {peak} bytes");
}

// ---------------------------------------------------------------------------------------------
// The faces: `railwim simulate --logger --csv --csv-unit`, and `POST /v1/simulations`.

#[test]
fn simulate_writes_the_logger_record_and_its_csv() {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv_path = dir.path().join("record.csv");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args([
            "simulate",
            "--vehicle",
            "alfa-pendular",
            "--speed",
            "30",
            "--class",
            "6",
            "--seed",
            "3",
            "--noise-n",
            "200",
            "--noise-seed",
            "4",
            "--logger",
            concat!(env!("CARGO_MANIFEST_DIR"), "/examples/logger.json"),
            "--csv",
        ])
        .arg(&csv_path)
        .args(["--csv-unit", "kN"])
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p: Passage = serde_json::from_slice(&out.stdout).expect("a passage");
    assert_eq!(p.logger.as_ref().and_then(|l| l.seed), Some(5));
    let csv = std::fs::read_to_string(&csv_path).expect("the CSV");
    assert!(csv.starts_with("t_s,pair_0@25.3m [kN],"), "{}", &csv[..80]);
    let back = parse_logger_csv(&csv, &site()).expect("reads");
    for (a, b) in p.signals.pairs.iter().zip(&back.pairs) {
        for (x, y) in a.load_n.iter().zip(&b.load_n) {
            assert!((x - y).abs() <= 50.0, "{x} vs {y}");
        }
    }
    // A bad logger file is one line naming the field.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"lowpass_hz": 9000}"#).expect("write");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args([
            "simulate",
            "--vehicle",
            "alfa-pendular",
            "--speed",
            "30",
            "--class",
            "6",
            "--logger",
        ])
        .arg(&bad)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("logger.lowpass_hz"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_simulation_request_takes_a_logger() {
    let svc = common::svc::Svc::start(1, 0).await;
    let body = json!({"vehicle": "alfa-pendular", "speed_mps": 30.0,
        "profile": {"track_class": 6, "seed": 3}, "noise_n": 200.0, "noise_seed": 11});
    let (s, _, plain) = svc.post("/v1/simulations", body.clone()).await;
    assert_eq!(s, axum::http::StatusCode::CREATED, "{plain}");
    let mut with_logger = body.clone();
    with_logger["logger"] = json!({"offset_n": 8000.0, "flip_pairs": [1]});
    let (s, _, p) = svc.post("/v1/simulations", with_logger).await;
    assert_eq!(s, axum::http::StatusCode::CREATED, "{p}");
    assert_eq!(p["pair_readings_n"], plain["pair_readings_n"]);
    assert_eq!(p["contact_force"], plain["contact_force"]);
    assert_ne!(p["signals"], plain["signals"]);
    assert_eq!(p["logger"]["seed"], 12);
    assert!(plain.get("logger").is_none());
    let mut bad = body.clone();
    bad["logger"] = json!({"lowpass_hz": 2500.0});
    let (s, _, e) = svc.post("/v1/simulations", bad).await;
    assert_eq!(s, axum::http::StatusCode::UNPROCESSABLE_ENTITY, "{e}");
    assert_eq!(e["field"], "logger.lowpass_hz");
    let mut unknown = body;
    unknown["logger"] = json!({"offset": 1.0});
    let (s, _, e) = svc.post("/v1/simulations", unknown).await;
    assert!(s.is_client_error(), "{e}");
    svc.stop().await;
}

// ---------------------------------------------------------------------------------------------
// Coverage through every artefact at once (docs/validation.md "Field records"): each trial a
// fresh profile, gauge noise and logger draw, the record read from its raw signals.

/// The study's site, speed and class: the weighing tests' (30 m/s, class 6), 5 kHz, 200 N of
/// gauge noise.
const STUDY_CLASS: u8 = 6;

/// The lumped train of the study: an Alfa Pendular and three freight wagons.
const STUDY_TRAIN: [&str; 4] = [
    "alfa-pendular",
    "freight-wagon",
    "freight-wagon",
    "freight-wagon",
];

/// The two-rail site's vehicle.
const STUDY_TWO_RAIL_VEHICLE: &str = "alfa-pendular";

/// The seeds of trial `t` start at these (noise, profile, logger, loads and pairs): apart from
/// each other and from the calibrations' seed.
const TRIAL_SEEDS: [u64; 4] = [100_000, 200_000, 300_000, 400_000];

/// The two-rail passage's noise, profile and logger seeds are the lumped train's plus this.
const TWO_RAIL_SEEDS: u64 = 1_000_000;

/// Every artefact at its typical size (docs/signals.md "Records with a logger's artefacts"), on
/// a record of `pairs` pairs: the dropout's and the flipped pair drawn from `pick`.
fn combined_artefacts(pairs: usize, seed: u64, pick: &mut UniformStream) -> LoggerArtefacts {
    let mut draw = || ((pick.next_f64() * pairs as f64) as usize).min(pairs - 1);
    let (dropout, flip) = (draw(), draw());
    let all = json!({
        "offset_n": 8000.0, "drift_n": 5000.0, "hum_n": 1000.0, "hum_hz": 50.0,
        "lowpass_hz": 250.0, "quantum_n": 50.0, "spikes": 5, "spike_n": 300_000.0,
        "dropouts": [{"pair": dropout, "ms": 40.0}], "flip_pairs": [flip], "seed": seed
    });
    logger(all)
}

fn study_calibration(vehicle: &str, rails: Rails, profiles: u32) -> Calibration {
    calibrate(
        &CalibrationSpec {
            engine: Default::default(),
            vehicle: Vehicle::preset(vehicle).expect("preset"),
            axle_loads_n: None,
            track_class: TrackClass::parse("track_class", STUDY_CLASS.into()).expect("class"),
            speed_mps: SPEED_MPS,
            profiles,
            seed: 7,
            method: CalibrationMethod::Vehicle,
            site: SiteInput {
                rails,
                ..SiteInput::default()
            },
            track: TrackInput::default(),
        },
        &no_progress,
    )
    .expect("calibrates")
}

/// Hits and trials of one quantity.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    hits: usize,
    n: usize,
}

impl Tally {
    fn add(&mut self, hit: bool) {
        self.hits += usize::from(hit);
        self.n += 1;
    }

    fn merge(self, o: Tally) -> Tally {
        Tally {
            hits: self.hits + o.hits,
            n: self.n + o.n,
        }
    }

    fn rate(&self) -> f64 {
        self.hits as f64 / self.n.max(1) as f64
    }

    /// The Wilson score interval of the rate at 95 %.
    fn range(&self) -> (f64, f64) {
        let (n, p, z) = (self.n.max(1) as f64, self.rate(), 1.959_964);
        let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
        let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
        (centre - half, centre + half)
    }
}

/// The study's tallies: per axle, vehicle and train (lumped train), per wheel, wheelset ΔQ and
/// axle (two-rail site), and the trials refused at either.
#[derive(Debug, Default, Clone, Copy)]
struct Study {
    axle: Tally,
    vehicle: Tally,
    train: Tally,
    wheel: Tally,
    delta_q: Tally,
    two_rail_axle: Tally,
    refused_train: usize,
    refused_two_rail: usize,
}

impl Study {
    fn merge(self, o: Study) -> Study {
        Study {
            axle: self.axle.merge(o.axle),
            vehicle: self.vehicle.merge(o.vehicle),
            train: self.train.merge(o.train),
            wheel: self.wheel.merge(o.wheel),
            delta_q: self.delta_q.merge(o.delta_q),
            two_rail_axle: self.two_rail_axle.merge(o.two_rail_axle),
            refused_train: self.refused_train + o.refused_train,
            refused_two_rail: self.refused_two_rail + o.refused_two_rail,
        }
    }

    fn rows(&self) -> [(&'static str, Tally); 6] {
        [
            ("axle", self.axle),
            ("vehicle", self.vehicle),
            ("train", self.train),
            ("wheel (two rails)", self.wheel),
            ("wheelset ΔQ (two rails)", self.delta_q),
            ("axle (two rails)", self.two_rail_axle),
        ]
    }

    fn report(&self, trials: u64) -> String {
        let mut out = format!(
            "{trials} trials; refused: {} lumped, {} two-rail\n",
            self.refused_train, self.refused_two_rail
        );
        for (name, t) in self.rows() {
            let (lo, hi) = t.range();
            out.push_str(&format!(
                "{name:<26} {:>6} / {:>6} = {:.4}  (95 % range {lo:.4}–{hi:.4})\n",
                t.hits,
                t.n,
                t.rate()
            ));
        }
        out
    }
}

struct StudySetup {
    train_cals: Vec<CalibrationDocument>,
    two_rail_cal: Calibration,
    presets: Vec<Vehicle>,
}

impl StudySetup {
    fn new(profiles: u32) -> Self {
        let train_cals = ["alfa-pendular", "freight-wagon"]
            .iter()
            .map(|v| {
                CalibrationDocument::Single(Box::new(study_calibration(v, Rails::Lumped, profiles)))
            })
            .collect();
        StudySetup {
            train_cals,
            two_rail_cal: study_calibration(STUDY_TWO_RAIL_VEHICLE, Rails::Both, profiles),
            presets: ["alfa-pendular", "freight-wagon"]
                .iter()
                .filter_map(|n| Vehicle::preset(n))
                .collect(),
        }
    }

    /// Trial `t`: the lumped train and the two-rail vehicle, each on its own fresh profile, noise
    /// and artefacts, read from their raw signals and weighed.
    fn trial(&self, t: u64) -> Study {
        let [noise, profile, logger_seed, pick] = TRIAL_SEEDS.map(|s| s + t);
        let mut pick = UniformStream::new(pick, 0);
        let mut study = Study::default();
        // Random static loads 0.7–1.1 × nominal per axle, as the coverage studies draw them.
        let scale = |pick: &mut UniformStream| 0.7 + 0.4 * pick.next_f64();
        // The lumped train.
        let vehicles: Vec<(LoadedVehicle, f64)> = STUDY_TRAIN
            .iter()
            .map(|name| {
                let v = Vehicle::preset(name).expect("preset");
                let loads: Vec<f64> = v
                    .static_loads()
                    .iter()
                    .map(|q| q * scale(&mut pick))
                    .collect();
                (
                    LoadedVehicle::with_loads(v, Some(&loads), None).expect("loads"),
                    DEFAULT_VEHICLE_GAP_M,
                )
            })
            .collect();
        let spec = TrainSpec {
            engine: Default::default(),
            train: Train::new(vehicles, Direction::Up).expect("train"),
            speed_mps: SPEED_MPS,
            profile: ProfileInput::Synthetic {
                track_class: STUDY_CLASS,
                seed: profile,
            },
            site: SiteInput::default(),
            track: TrackInput::default(),
            sample_rate_hz: 5000.0,
            noise_n: NOISE_N,
            noise_seed: noise,
        };
        let p = simulate_train(&spec).expect("simulates");
        let artefacts = combined_artefacts(p.signals.pairs.len(), logger_seed, &mut pick);
        let p = p.with_logger(&artefacts, noise).expect("artefacts apply");
        let catalogue: Vec<Candidate> = self
            .presets
            .iter()
            .map(|v| Candidate::from_vehicle(v))
            .collect();
        let lookup = |name: &str| self.presets.iter().find(|v| v.name == name).cloned();
        let truth = &p.static_axle_loads_n;
        match estimate_train_input(
            &TrainInput::Signals(p.signals.clone()),
            &self.train_cals,
            &catalogue,
            &lookup,
            &EstimateOptions::default(),
        ) {
            Ok(e) if e.axles.len() == truth.len() => {
                for (a, q) in e.axles.iter().zip(truth) {
                    study
                        .axle
                        .add(a.as_ref().is_some_and(|a| a.min_n <= *q && *q <= a.max_n));
                }
                let groups = p.vehicles.as_deref().unwrap_or_default();
                for g in groups {
                    let q: f64 = truth[g.first_axle..g.first_axle + g.axle_count]
                        .iter()
                        .sum();
                    // The vehicle read at the same axles, weighed, its interval holding q.
                    let hit = e.vehicles.iter().any(|w| {
                        w.first_axle == g.first_axle
                            && w.axle_count == g.axle_count
                            && matches!((w.min_n, w.max_n), (Some(lo), Some(hi)) if lo <= q && q <= hi)
                    });
                    study.vehicle.add(hit);
                }
                let q: f64 = truth.iter().sum();
                study.train.add(
                    e.train.weighed_axle_count == truth.len()
                        && e.train.min_n <= q
                        && q <= e.train.max_n,
                );
            }
            other => {
                // Refused, or read with another axle count: every quantity of the trial missed.
                let why = match other {
                    Ok(e) => format!(
                        "{} axles read of {}: {:?}",
                        e.axles.len(),
                        truth.len(),
                        e.warnings
                    ),
                    Err(e) => e.to_string(),
                };
                eprintln!("trial {t}, lumped train not weighed: {why}");
                study.refused_train += 1;
                for _ in truth {
                    study.axle.add(false);
                }
                for _ in STUDY_TRAIN {
                    study.vehicle.add(false);
                }
                study.train.add(false);
            }
        }
        // The two-rail site: wheel loads Q (1 ± ε)/2, ε uniform in ±10 % per axle.
        let v = Vehicle::preset(STUDY_TWO_RAIL_VEHICLE).expect("preset");
        let wheels: Vec<f64> = v
            .static_loads()
            .iter()
            .flat_map(|q| {
                let q = q * scale(&mut pick);
                let e = 0.1 * (2.0 * pick.next_f64() - 1.0);
                [0.5 * q * (1.0 + e), 0.5 * q * (1.0 - e)]
            })
            .collect();
        let spec = SimulationSpec {
            flats: Vec::new(),
            engine: Default::default(),
            vehicle: v,
            axle_loads_n: None,
            wheel_loads_n: Some(wheels),
            speed_mps: SPEED_MPS,
            profile: ProfileInput::Synthetic {
                track_class: STUDY_CLASS,
                seed: profile + TWO_RAIL_SEEDS,
            },
            site: SiteInput {
                rails: Rails::Both,
                ..SiteInput::default()
            },
            track: TrackInput::default(),
            sample_rate_hz: 5000.0,
            noise_n: NOISE_N,
            noise_seed: noise + TWO_RAIL_SEEDS,
        };
        let p = simulate(&spec).expect("simulates");
        let artefacts = combined_artefacts(
            p.signals.pairs.len(),
            logger_seed + TWO_RAIL_SEEDS,
            &mut pick,
        );
        let p = p.with_logger(&artefacts, noise).expect("artefacts apply");
        let rails = p.rails.as_ref().expect("two rails");
        let (left, right) = (
            &rails.get(Rail::Left).static_wheel_loads_n,
            &rails.get(Rail::Right).static_wheel_loads_n,
        );
        let inside = |lo: f64, q: f64, hi: f64| lo <= q && q <= hi;
        let est = estimate(
            &self.two_rail_cal,
            &PassageInput::Raw(RawPassage {
                signals: p.signals.clone(),
                unsprung_mass_kg: None,
            }),
            EstimateOptions::default(),
        );
        match est {
            Ok(e) if e.axles.len() == left.len() => {
                for (j, a) in e.axles.iter().enumerate() {
                    let (l, r) = (left[j], right[j]);
                    study.two_rail_axle.add(inside(a.min_n, l + r, a.max_n));
                    match (&a.wheels, &a.side_to_side) {
                        (Some(w), Some(d)) => {
                            study.wheel.add(inside(w.left.min_n, l, w.left.max_n));
                            study.wheel.add(inside(w.right.min_n, r, w.right.max_n));
                            study.delta_q.add(inside(d.min_n, l - r, d.max_n));
                        }
                        _ => {
                            study.wheel.add(false);
                            study.wheel.add(false);
                            study.delta_q.add(false);
                        }
                    }
                }
            }
            _ => {
                study.refused_two_rail += 1;
                for _ in left {
                    study.two_rail_axle.add(false);
                    study.wheel.add(false);
                    study.wheel.add(false);
                    study.delta_q.add(false);
                }
            }
        }
        study
    }

    fn run(&self, trials: u64) -> Study {
        (0..trials)
            .into_par_iter()
            .map(|t| self.trial(t))
            .reduce(Study::default, Study::merge)
    }
}

/// A handful of trials, for every run of the tests: every trial weighed (none refused, every
/// axle and vehicle read), and coverage no broken reading path reaches (an offset left in, a
/// flipped pair read as negative, a spike read as an axle would each miss most intervals).
#[test]
fn combined_artefacts_at_their_typical_sizes_are_weighed_and_covered() {
    let trials = 6;
    let study = StudySetup::new(50).run(trials);
    let report = study.report(trials);
    eprintln!("{report}");
    assert_eq!(study.refused_train + study.refused_two_rail, 0, "{report}");
    for (name, t, floor) in [
        ("axle", study.axle, 0.8),
        ("vehicle", study.vehicle, 0.75),
        ("train", study.train, 0.5),
        ("wheel", study.wheel, 0.8),
        ("ΔQ", study.delta_q, 0.75),
    ] {
        assert!(
            t.rate() >= floor,
            "{name}: {:.3} < {floor}\n{report}",
            t.rate()
        );
    }
}

/// The study of docs/validation.md "Field records": 1000-profile calibrations and `HEAVY_TRIALS`
/// trials, each coverage at least 0.93.
/// `cargo test --release --features test-hooks --test method records::combined_artefacts_coverage_heavy -- --ignored --nocapture`
#[test]
#[ignore = "heavy: 2000 trials of a 4-vehicle train and a two-rail passage through every artefact (minutes in release)"]
fn combined_artefacts_coverage_heavy() {
    const HEAVY_TRIALS: u64 = 2000;
    let t0 = std::time::Instant::now();
    let study = StudySetup::new(1000).run(HEAVY_TRIALS);
    let report = study.report(HEAVY_TRIALS);
    eprintln!("{report}(in {:.0} s)", t0.elapsed().as_secs_f64());
    for (name, t) in study.rows() {
        assert!(t.rate() >= 0.93, "{name}: {:.4} < 0.93\n{report}", t.rate());
    }
}

// ---------------------------------------------------------------------------------------------
// A simulated record's quiet margins (docs/signals.md "Incomplete trains").

/// A simulated train read back from its raw record is complete: the record runs
/// `RECORD_MARGIN_M` beyond the first and last pulses, more than the reader's `QUIET_M`. Cut by
/// `cut_end_s` inside the train, it is not, and the cut wagon is not weighed.
#[test]
fn a_simulated_train_reads_complete_and_one_cut_inside_it_does_not() {
    let setup = StudySetup::new(50);
    let train = Train::new(
        STUDY_TRAIN
            .iter()
            .map(|name| {
                (
                    LoadedVehicle::new(Vehicle::preset(name).expect("preset")),
                    DEFAULT_VEHICLE_GAP_M,
                )
            })
            .collect(),
        Direction::Up,
    )
    .expect("train");
    let p = simulate_train(&TrainSpec {
        engine: Default::default(),
        train,
        speed_mps: SPEED_MPS,
        profile: ProfileInput::Synthetic {
            track_class: STUDY_CLASS,
            seed: 3,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: NOISE_N,
        noise_seed: NOISE_SEED,
    })
    .expect("simulates");
    let catalogue: Vec<Candidate> = setup
        .presets
        .iter()
        .map(|v| Candidate::from_vehicle(v))
        .collect();
    let lookup = |name: &str| setup.presets.iter().find(|v| v.name == name).cloned();
    let weigh = |signals: &Signals| {
        estimate_train_input(
            &TrainInput::Signals(signals.clone()),
            &setup.train_cals,
            &catalogue,
            &lookup,
            &EstimateOptions::default(),
        )
        .expect("weighed")
    };
    let edges = |signals: &Signals| {
        read_train(signals, &catalogue, QUIET_M)
            .expect("reads")
            .record
            .expect("a raw record has edges")
    };
    // The clean record and the same with every artefact but a cut: complete at both ends.
    let mut pick = UniformStream::new(1, 0);
    let artefacts = combined_artefacts(p.signals.pairs.len(), 5, &mut pick);
    let with_artefacts = p.clone().with_logger(&artefacts, 0).expect("applies");
    for (label, signals) in [
        ("clean", &p.signals),
        ("artefacts", &with_artefacts.signals),
    ] {
        let r = edges(signals);
        assert_eq!(
            r.quiet(),
            [true, true],
            "{label}: margins {:?}",
            r.margins_m
        );
        for m in r.margins_m {
            assert!(
                (m - RECORD_MARGIN_M).abs() < 0.5,
                "{label}: margin {m} m, simulated {RECORD_MARGIN_M} m"
            );
        }
        let e = weigh(signals);
        assert!(e.train.complete, "{label}: {:?}", e.warnings);
        assert_eq!(e.train.weighed_vehicle_count, STUDY_TRAIN.len());
    }
    // Cut 10 m of travel inside the train: the last wagon's rear axle never reaches the site.
    let cut_s = (RECORD_MARGIN_M + 10.0) / SPEED_MPS;
    let cut = p
        .clone()
        .with_logger(&logger(json!({"cut_end_s": cut_s})), 0)
        .expect("applies");
    let r = edges(&cut.signals);
    assert_eq!(r.quiet(), [true, false], "margins {:?}", r.margins_m);
    let e = weigh(&cut.signals);
    assert!(!e.train.complete, "{:?}", e.warnings);
    assert!(e.train.weighed_vehicle_count < STUDY_TRAIN.len());
    const { assert!(QUIET_M < RECORD_MARGIN_M) };
}

// ---------------------------------------------------------------------------------------------
// A slow anti-alias low-pass (docs/signals.md "Pulses", step 7): where the filter leaves no flat
// top, each reading is the pulse's area over the time its wheel spends in the gap.

/// A `vehicle`-method calibration of `vehicle` at `speed` on class 6 at the default site.
fn calibration_at(vehicle: &str, speed: f64, profiles: u32) -> Calibration {
    calibrate(&calibration_spec(vehicle, speed, profiles), &no_progress).expect("calibrates")
}

fn calibration_spec(vehicle: &str, speed: f64, profiles: u32) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).expect("preset"),
        axle_loads_n: None,
        track_class: TrackClass::parse("track_class", 6).expect("class"),
        speed_mps: speed,
        profiles,
        seed: 7,
        method: CalibrationMethod::Vehicle,
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

/// What one low-passed record says against the simulation's truth, and the same record
/// without the filter.
#[derive(Debug, Default, Clone, Copy)]
struct LowPassTrial {
    /// Axles whose true static load lies inside the interval, of `axles`; `clean_covered` those
    /// of the record without the filter.
    covered: usize,
    clean_covered: usize,
    axles: usize,
    /// Σ over the readings of (reading − the model's reading) / the model's reading, and their
    /// count: the readings' bias against what the calibration reads.
    bias_sum: f64,
    readings: usize,
    /// Σ over the axles of the interval's half-width over the static load; `clean_…` the
    /// unfiltered record's.
    half_width_sum: f64,
    clean_half_width_sum: f64,
    /// The largest |estimate − the unfiltered record's estimate| over the half-width.
    shift_max: f64,
    area: bool,
}

impl LowPassTrial {
    fn merge(self, o: Self) -> Self {
        Self {
            covered: self.covered + o.covered,
            clean_covered: self.clean_covered + o.clean_covered,
            axles: self.axles + o.axles,
            bias_sum: self.bias_sum + o.bias_sum,
            readings: self.readings + o.readings,
            half_width_sum: self.half_width_sum + o.half_width_sum,
            clean_half_width_sum: self.clean_half_width_sum + o.clean_half_width_sum,
            shift_max: self.shift_max.max(o.shift_max),
            area: self.area || o.area,
        }
    }
    fn bias(&self) -> f64 {
        self.bias_sum / self.readings.max(1) as f64
    }
    fn half_width(&self) -> f64 {
        self.half_width_sum / self.axles.max(1) as f64
    }
    fn clean_half_width(&self) -> f64 {
        self.clean_half_width_sum / self.axles.max(1) as f64
    }
    fn coverage(&self) -> f64 {
        self.covered as f64 / self.axles.max(1) as f64
    }
    fn clean_coverage(&self) -> f64 {
        self.clean_covered as f64 / self.axles.max(1) as f64
    }
}

/// `vehicle` at `speed` on a class-6 profile of `seed` with 200 N of gauge noise (noise seed
/// `seed` + 1), weighed from its raw signals against `cal` as simulated and low-passed at
/// `lowpass_hz` by the record generator.
fn low_pass_trial(
    vehicle: &str,
    speed: f64,
    lowpass_hz: f64,
    seed: u64,
    cal: &Calibration,
) -> LowPassTrial {
    let clean = simulate(&SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).expect("preset"),
        speed_mps: speed,
        profile: ProfileInput::Synthetic {
            track_class: 6,
            seed,
        },
        noise_seed: seed + 1,
        ..spec()
    })
    .expect("simulates");
    let p = clean
        .clone()
        .with_logger(&logger(json!({"lowpass_hz": lowpass_hz})), seed + 2)
        .expect("applies");
    let label = format!("{vehicle} at {speed} m/s through {lowpass_hz} Hz, seed {seed}");
    let r = read_signals(&p.signals).unwrap_or_else(|e| panic!("{label}: not read: {e}"));
    let mut t = LowPassTrial {
        area: r.reading_mode == ReadingMode::Area,
        ..LowPassTrial::default()
    };
    assert_eq!(
        r.readings_n.len(),
        p.pair_readings_n.len(),
        "{label}: axles"
    );
    for (got, model) in r.readings_n.iter().zip(&p.pair_readings_n) {
        for (g, m) in got.iter().zip(model) {
            if let Some(g) = g {
                t.bias_sum += g / m - 1.0;
                t.readings += 1;
            }
        }
    }
    let weigh = |signals: &Signals| {
        estimate(
            cal,
            &PassageInput::Raw(RawPassage {
                signals: signals.clone(),
                unsprung_mass_kg: None,
            }),
            EstimateOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{label}: not weighed: {e}"))
    };
    let (e, c) = (weigh(&p.signals), weigh(&clean.signals));
    assert_eq!(e.axles.len(), p.static_axle_loads_n.len(), "{label}: axles");
    assert_eq!(c.axles.len(), p.static_axle_loads_n.len(), "{label}: axles");
    for ((a, b), q) in e.axles.iter().zip(&c.axles).zip(&p.static_axle_loads_n) {
        t.covered += usize::from(a.min_n <= *q && *q <= a.max_n);
        t.clean_covered += usize::from(b.min_n <= *q && *q <= b.max_n);
        t.axles += 1;
        let half = 0.5 * (a.max_n - a.min_n);
        t.half_width_sum += half / q;
        t.clean_half_width_sum += 0.5 * (b.max_n - b.min_n) / q;
        t.shift_max = t.shift_max.max((a.estimate_n - b.estimate_n).abs() / half);
    }
    t
}

/// Through the slow filter the readings are taken from the areas, every true static axle load
/// is inside its interval, each estimate stays within half its half-width of the unfiltered
/// record's, and the readings' bias against the model's readings (what the calibration reads)
/// is within a tenth of the half-width. The records are the first four of profile seeds 1, 2, …
/// whose unfiltered records have every axle covered: a 95 % interval misses one axle in twenty
/// by itself, which is the method's and not the reading's.
fn assert_weighed_through_low_pass(vehicle: &str, speed: f64, lowpass_hz: f64) {
    let cal = calibration_at(vehicle, speed, 50);
    let trials: Vec<(u64, LowPassTrial)> = (1..=12u64)
        .into_par_iter()
        .map(|seed| (seed, low_pass_trial(vehicle, speed, lowpass_hz, seed, &cal)))
        .collect();
    let kept: Vec<&(u64, LowPassTrial)> = trials
        .iter()
        .filter(|(_, t)| t.clean_covered == t.axles)
        .take(4)
        .collect();
    assert_eq!(kept.len(), 4, "{vehicle}: unfiltered records covered");
    let mut all = LowPassTrial::default();
    for &&(seed, t) in &kept {
        let label = format!("{vehicle} {speed} m/s {lowpass_hz} Hz seed {seed}");
        assert!(t.area, "{label}: read from the flat tops");
        assert_eq!(t.covered, t.axles, "{label}: {t:?}");
        assert!(t.shift_max < 0.5, "{label}: {t:?}");
        all = all.merge(t);
    }
    eprintln!(
        "{vehicle} {speed} m/s {lowpass_hz} Hz: bias {:+.3} %, half-width {:.2} %, largest shift {:.3} half-widths",
        100.0 * all.bias(),
        100.0 * all.half_width(),
        all.shift_max
    );
    assert!(
        all.bias().abs() < 0.1 * all.half_width(),
        "{vehicle} {speed} m/s {lowpass_hz} Hz: bias {:.4} against half-width {:.4}",
        all.bias(),
        all.half_width()
    );
}

#[test]
fn a_100_hz_low_pass_at_40_mps_is_weighed_from_the_pulse_areas() {
    for vehicle in ["alfa-pendular", "freight-wagon"] {
        assert_weighed_through_low_pass(vehicle, 40.0, 100.0);
    }
}

#[test]
fn a_150_hz_low_pass_at_30_mps_is_weighed_from_the_pulse_areas() {
    for vehicle in ["alfa-pendular", "freight-wagon"] {
        assert_weighed_through_low_pass(vehicle, 30.0, 150.0);
    }
}

/// docs/validation.md "A slow low-pass": per cut-off and speed, the readings' bias against the
/// model's and the axle intervals' coverage over `TRIALS` profiles of the Alfa Pendular
/// (200-profile calibrations at each speed), and the coverage of the same records unfiltered.
/// Every coverage at least 0.93; where the areas are read, the bias within a tenth of the
/// half-width and the coverage at most 0.03 under the unfiltered records'; where the flat tops
/// are, the bias within a third of the half-width.
/// `cargo test --release --features test-hooks --test method records::low_pass_bias_and_coverage_heavy -- --ignored --nocapture`
#[test]
#[ignore = "heavy: 12 cut-off × speed cells of 100 trials each"]
fn low_pass_bias_and_coverage_heavy() {
    const TRIALS: u64 = 100;
    let vehicle = "alfa-pendular";
    let mut table = String::from(
        "| cut-off | speed | read from | bias of readings | half-width (unfiltered) | axles covered | coverage (unfiltered) | largest shift |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut failures = Vec::new();
    for speed in [20.0, 30.0, 40.0] {
        let cal = calibration_at(vehicle, speed, 200);
        for fc in [100.0, 150.0, 250.0, 500.0] {
            let t = (0..TRIALS)
                .into_par_iter()
                .map(|k| low_pass_trial(vehicle, speed, fc, 10_000 + 10 * k, &cal))
                .reduce(LowPassTrial::default, LowPassTrial::merge);
            table += &format!(
                "| {fc} Hz | {speed} m/s | {} | {:+.3} % | {:.2} % ({:.2} %) | {} / {} | {:.3} ({:.3}) | {:.2} |\n",
                if t.area { "areas" } else { "flat tops" },
                100.0 * t.bias(),
                100.0 * t.half_width(),
                100.0 * t.clean_half_width(),
                t.covered,
                t.axles,
                t.coverage(),
                t.clean_coverage(),
                t.shift_max
            );
            // The areas: unbiased, and the coverage of the unfiltered records. The flat tops
            // a filter leaves just under `FLAT_TOP_RISE_FRACTION` keep its overshoot (+1.1 % at
            // 150 Hz and 20 m/s): that costs coverage, bounded here.
            let fails = if t.area {
                t.bias().abs() >= 0.1 * t.half_width() || t.coverage() < t.clean_coverage() - 0.03
            } else {
                t.bias().abs() >= t.half_width() / 3.0
            };
            if fails || t.coverage() < 0.93 {
                failures.push(format!("{fc} Hz at {speed} m/s: {t:?}"));
            }
        }
    }
    eprintln!("{table}");
    assert!(failures.is_empty(), "{failures:?}\n{table}");
}

/// At the two-rail site through 100 Hz at 40 m/s: the areas are read on both rails, and every
/// axle (the two rails' sum), wheel and wheelset ΔQ interval holds its truth, on the first four
/// profile seeds whose unfiltered records have every one of them covered.
#[test]
fn a_100_hz_low_pass_at_40_mps_at_a_two_rail_site_is_weighed_from_the_pulse_areas() {
    let site = SiteInput {
        rails: Rails::Both,
        ..SiteInput::default()
    };
    let cal = calibrate(
        &CalibrationSpec {
            engine: Default::default(),
            vehicle: Vehicle::preset("alfa-pendular").expect("preset"),
            axle_loads_n: None,
            track_class: TrackClass::parse("track_class", 6).expect("class"),
            speed_mps: 40.0,
            profiles: 50,
            seed: 7,
            method: CalibrationMethod::Vehicle,
            site: site.clone(),
            track: TrackInput::default(),
        },
        &no_progress,
    )
    .expect("calibrates");
    // Per seed: (every interval of the unfiltered record covered, of the filtered one, read
    // from the areas).
    let trial = |seed: u64| {
        let clean = simulate(&SimulationSpec {
            flats: Vec::new(),
            engine: Default::default(),
            speed_mps: 40.0,
            profile: ProfileInput::Synthetic {
                track_class: 6,
                seed,
            },
            site: site.clone(),
            noise_seed: seed + 1,
            ..spec()
        })
        .expect("simulates");
        let rails = clean.rails.as_ref().expect("two rails");
        let (left, right) = (
            rails.get(Rail::Left).static_wheel_loads_n.clone(),
            rails.get(Rail::Right).static_wheel_loads_n.clone(),
        );
        let filtered = clean
            .clone()
            .with_logger(&logger(json!({"lowpass_hz": 100.0})), seed + 2)
            .expect("applies");
        let covered = |signals: &Signals| {
            let e = estimate(
                &cal,
                &PassageInput::Raw(RawPassage {
                    signals: signals.clone(),
                    unsprung_mass_kg: None,
                }),
                EstimateOptions::default(),
            )
            .unwrap_or_else(|e| panic!("seed {seed}: not weighed: {e}"));
            let inside = |lo: f64, q: f64, hi: f64| lo <= q && q <= hi;
            e.axles.len() == left.len()
                && e.axles.iter().enumerate().all(|(j, a)| {
                    let (l, r) = (left[j], right[j]);
                    let (Some(w), Some(d)) = (&a.wheels, &a.side_to_side) else {
                        return false;
                    };
                    inside(a.min_n, l + r, a.max_n)
                        && inside(w.left.min_n, l, w.left.max_n)
                        && inside(w.right.min_n, r, w.right.max_n)
                        && inside(d.min_n, l - r, d.max_n)
                })
        };
        let area = read_signals(&filtered.signals)
            .map(|r| r.reading_mode == ReadingMode::Area)
            .unwrap_or(false);
        (
            seed,
            covered(&clean.signals),
            covered(&filtered.signals),
            area,
        )
    };
    let trials: Vec<(u64, bool, bool, bool)> = (1..=12u64).into_par_iter().map(trial).collect();
    let kept: Vec<_> = trials.iter().filter(|t| t.1).take(4).collect();
    assert_eq!(kept.len(), 4, "unfiltered records covered: {trials:?}");
    for &&(seed, _, filtered, area) in &kept {
        assert!(area, "seed {seed}: read from the flat tops");
        assert!(filtered, "seed {seed}: an interval misses through 100 Hz");
    }
}
