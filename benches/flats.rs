//! Wheel-flat detection (docs/model.md §12 "Detection"): a 60-wagon train's estimate from its raw
//! record with a flat striking in it (the whole weighing, detection included), and the detection
//! alone on that record. The record is simulated once on sleepers with Hertz contact (about half
//! a minute of set-up). Target: the estimate within 1 s.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use railwim::model::discrete::{ContactLaw, EngineChoice, Support};
use railwim::model::flat::FlatInput;
use railwim::model::site::SiteInput;
use railwim::model::track::TrackInput;
use railwim::model::train::{DEFAULT_VEHICLE_GAP_M, Direction, Train};
use railwim::model::unevenness::{ProfileInput, TrackClass};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::band::CalibrationDocument;
use railwim::wim::calibration::{CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::estimate::EstimateOptions;
use railwim::wim::flats::detect::detect;
use railwim::wim::identify::Candidate;
use railwim::wim::no_progress;
use railwim::wim::signals::read_signals;
use railwim::wim::simulation::{TrainSpec, simulate_train};
use railwim::wim::train::{TrainInput, estimate_train_input};

fn flats(c: &mut Criterion) {
    let wagon = Vehicle::preset("freight-wagon").unwrap();
    let plain = LoadedVehicle::new(wagon.clone());
    let flat = LoadedVehicle::new(wagon.clone())
        .with_flats(&[FlatInput {
            axle: 0,
            wheel: None,
            length_m: 0.06,
            angle_rad: Some(1.0),
            shape: None,
        }])
        .unwrap();
    let mut vehicles = vec![(plain, DEFAULT_VEHICLE_GAP_M); 60];
    vehicles[10].0 = flat;
    let spec = TrainSpec {
        engine: EngineChoice {
            support: Support::Discrete,
            contact: Some(ContactLaw::Hertz),
        },
        train: Train::new(vehicles, Direction::Up).unwrap(),
        speed_mps: 30.0,
        profile: ProfileInput::Synthetic {
            track_class: 7,
            seed: 1,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 50.0,
        noise_seed: 1,
    };
    let signals = simulate_train(&spec).unwrap().signals;
    let cal = CalibrationDocument::Single(Box::new(
        calibrate(
            &CalibrationSpec {
                engine: Default::default(),
                vehicle: wagon.clone(),
                axle_loads_n: None,
                track_class: TrackClass::parse("track_class", 7).unwrap(),
                speed_mps: 30.0,
                profiles: 50,
                seed: 1,
                method: CalibrationMethod::Vehicle,
                site: SiteInput::default(),
                track: TrackInput::default(),
            },
            &no_progress,
        )
        .unwrap(),
    ));
    let catalogue = [Candidate::from_vehicle(&wagon)];
    let lookup = |name: &str| (name == wagon.name).then(|| wagon.clone());
    let cals = [cal];
    let input = TrainInput::Signals(signals.clone());
    let reading = read_signals(&signals).unwrap();

    let mut g = c.benchmark_group("flats");
    g.measurement_time(Duration::from_secs(20));
    g.bench_function(
        "estimate_60_freight_wagons_with_a_flat_from_raw_signals",
        |b| {
            b.iter(|| {
                estimate_train_input(
                    black_box(&input),
                    &cals,
                    &catalogue,
                    &lookup,
                    &EstimateOptions::default(),
                )
                .unwrap()
            })
        },
    );
    g.bench_function("detect_60_freight_wagons", |b| {
        b.iter(|| detect(black_box(&signals), black_box(&reading)))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).warm_up_time(Duration::from_millis(500));
    targets = flats
}
criterion_main!(benches);
