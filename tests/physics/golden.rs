//! Golden values of the random streams (docs/model.md §4, §6): a seed names a profile and a
//! record's gauge noise only for one generator (`GENERATOR`, recorded in every result). These
//! tests pin the first values of each stream, so a dependency upgrade that changes a stream
//! (rand_chacha's keystream or stream selection, rand_distr's `StandardNormal`) fails here instead
//! of silently changing the meaning of every stored seed. If one fails on purpose, change
//! `GENERATOR` with the values.
//!
//! Source of the values: computed once with this code (ChaCha8 from rand_chacha 0.10, normal
//! deviates by rand_distr 0.6's `StandardNormal` ziggurat) on x86_64 Linux, printed with `{:e}`
//! (shortest round-trip form) and pasted. They are a record, not an independent truth: the truth
//! tests of the profiles (spectrum, σ) are in tests/physics/physics.rs and crates/model/src/unevenness.rs.

use railwim::model::site::SiteInput;
use railwim::model::site::{NOISE_STREAM, noise_stream};
use railwim::model::track::TrackInput;
use railwim::model::unevenness::{GENERATOR, Profile, ProfileInput, TrackClass, random_phases};
use railwim::model::vehicle::Vehicle;
use railwim::wim::simulation::{SimulationSpec, simulate};

const TOL: f64 = 1e-12;

fn close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= TOL * want.abs(),
        "{what}: got {got:e}, pinned {want:e} (generator {GENERATOR})"
    );
}

fn class_7() -> TrackClass {
    TrackClass::parse("track_class", 7).unwrap()
}

/// The first phases of profile 0 of seed 1: 2π × the first uniforms of ChaCha8 stream 0.
const PHASES_SEED_1: [f64; 4] = [
    2.528892008289398e0,
    5.050657388842066e-1,
    3.7482981636982755e0,
    1.3780569815991395e0,
];

/// r(x) of `Profile::synthetic(7, seed 1, index 0)` (what `simulate --class 7 --seed 1` rides).
const PROFILE_7_SEED_1: [(f64, f64); 8] = [
    (0.0, -3.4601957113495653e-4),
    (0.25, -3.7285743422820134e-4),
    (0.5, -4.3845967830628374e-4),
    (0.75, -5.518413486192166e-4),
    (1.0, -6.735125194658173e-4),
    (2.0, -8.118258382133213e-4),
    (10.0, -3.362360451742194e-4),
    (100.0, 1.053001753373011e-3),
];

/// The first gauge-noise deviates of noise seed 1 (stream `NOISE_STREAM` = 2⁶⁴ − 1).
const NOISE_SEED_1: [f64; 8] = [
    -4.44967191817815e-1,
    2.1842459730305794e0,
    1.0161405760382916e0,
    1.1827032799867494e0,
    5.474982125857152e-1,
    9.022212853358343e-1,
    -1.002063170155935e0,
    1.428182519843724e0,
];

#[test]
fn the_generator_is_the_one_these_values_were_pinned_with() {
    assert_eq!(GENERATOR, "chacha8-rand_distr0.6");
    assert_eq!(NOISE_STREAM, u64::MAX);
}

#[test]
fn a_class_7_profile_starts_with_the_pinned_phases_and_values() {
    for (i, (&got, &want)) in random_phases(1, 0, 4)
        .iter()
        .zip(&PHASES_SEED_1)
        .enumerate()
    {
        close(got, want, &format!("phase {i}"));
    }
    let p = Profile::synthetic(class_7(), 1, 0);
    for (i, &want) in PHASES_SEED_1.iter().enumerate() {
        close(
            p.harmonics[i].phase_rad,
            want,
            &format!("harmonic {i} phase"),
        );
    }
    for (x, want) in PROFILE_7_SEED_1 {
        close(p.at(x), want, &format!("r({x})"));
    }
    // The user-facing form means the same profile.
    let input = ProfileInput::Synthetic {
        track_class: 7,
        seed: 1,
    };
    assert_eq!(Profile::from_input(&input).unwrap(), p);
}

#[test]
fn the_gauge_noise_stream_starts_with_the_pinned_deviates() {
    let mut s = noise_stream(1);
    for (i, &want) in NOISE_SEED_1.iter().enumerate() {
        close(s.next_normal(), want, &format!("deviate {i}"));
    }
}

#[test]
fn a_simulated_record_adds_exactly_that_noise() {
    // The same passage with and without noise: pair 0's first samples differ by σ × the pinned
    // deviates (σ large, so the noise-free signal's rounding is far below the tolerance).
    let sigma = 1e6;
    let spec = |noise_n: f64| SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: Vehicle::preset("moving-mass").unwrap(),
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: 20.0,
        profile: ProfileInput::Synthetic {
            track_class: 7,
            seed: 1,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 1000.0,
        noise_n,
        noise_seed: 1,
    };
    let noisy = simulate(&spec(sigma)).unwrap();
    let quiet = simulate(&spec(0.0)).unwrap();
    let (a, b) = (
        &noisy.signals.pairs[0].load_n,
        &quiet.signals.pairs[0].load_n,
    );
    for (i, &want) in NOISE_SEED_1.iter().enumerate() {
        close((a[i] - b[i]) / sigma, want, &format!("sample {i}"));
    }
}
