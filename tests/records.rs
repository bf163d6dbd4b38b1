//! Records with a logger's artefacts (docs/signals.md "Records with a logger's artefacts"): the
//! generator against independent truths, the CSV units and the plausibility refusal, and each
//! benign artefact weighed through today's reading path with every true axle load inside its
//! interval.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::OnceLock;

use railwim::model::site::{Site, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::unevenness::{ProfileInput, TrackClass};
use railwim::model::vehicle::Vehicle;
use railwim::wim::calibration::{Calibration, CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::estimate::{EstimateOptions, PassageInput, RawPassage, estimate};
use railwim::wim::logger::{
    CsvUnit, median_pulse_height, parse_logger_csv, write_logger_csv, write_logger_csv_in,
};
use railwim::wim::no_progress;
use railwim::wim::records::{
    DEFAULT_SPIKE_N, LoggerArtefacts, butterworth_coefficients, butterworth_lowpass,
};
use railwim::wim::simulation::{PairSignal, Passage, Signals, SimulationSpec, simulate};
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
    C.get_or_init(|| {
        calibrate(
            &CalibrationSpec {
                vehicle: Vehicle::preset("alfa-pendular").expect("preset"),
                axle_loads_n: None,
                track_class: TrackClass::parse("track_class", 6).expect("class"),
                speed_mps: SPEED_MPS,
                profiles: 50,
                seed: 7,
                method: CalibrationMethod::Vehicle,
                site: SiteInput::default(),
                track: TrackInput::default(),
            },
            &no_progress,
        )
        .expect("calibrates")
    })
}

fn with(logger: LoggerArtefacts) -> Passage {
    clean()
        .clone()
        .with_logger(&logger, NOISE_SEED)
        .expect("artefacts apply")
}

/// Weighs `signals` and asserts every true axle load inside its interval.
fn assert_weighed(label: &str, signals: &Signals) {
    let truth = &clean().static_axle_loads_n;
    let e = estimate(
        calibration(),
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
