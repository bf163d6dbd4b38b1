//! Criterion benchmarks of the time-domain engine on sleepers (docs/model.md §11). Run with
//! `cargo bench --bench discrete`; `RAYON_NUM_THREADS=1` gives the one-core figures (a passage
//! runs on one core; a calibration's profiles in parallel).

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use railwim::model::discrete::{EngineChoice, Support};
use railwim::model::site::SiteInput;
use railwim::model::track::TrackInput;
use railwim::model::train::{DEFAULT_VEHICLE_GAP_M, Direction, Train};
use railwim::model::unevenness::{ProfileInput, TrackClass};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::calibration::{CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::no_progress;
use railwim::wim::simulation::{SimulationSpec, TrainSpec, simulate, simulate_train};

const DISCRETE: EngineChoice = EngineChoice {
    support: Support::Discrete,
    contact: None,
};

fn profile() -> ProfileInput {
    ProfileInput::Synthetic {
        track_class: 7,
        seed: 1,
    }
}

fn discrete(c: &mut Criterion) {
    let mut g = c.benchmark_group("discrete");
    // One vehicle at 40 m/s: the record's 21 m margins either side of the site and the vehicle's
    // 21.7 m make a passage of about 67 m, every sample of six pairs at 5 kHz.
    let alfa = SimulationSpec {
        flats: Vec::new(),
        engine: DISCRETE,
        vehicle: Vehicle::preset("alfa-pendular").unwrap(),
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: 40.0,
        profile: profile(),
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 50.0,
        noise_seed: 1,
    };
    g.bench_function("simulate_alfa_40mps_discrete_hertz", |b| {
        b.iter(|| simulate(black_box(&alfa)).unwrap())
    });
    let cal = CalibrationSpec {
        engine: DISCRETE,
        vehicle: Vehicle::preset("alfa-pendular").unwrap(),
        axle_loads_n: None,
        track_class: TrackClass::parse("track_class", 7).unwrap(),
        speed_mps: 40.0,
        profiles: 50,
        seed: 1,
        method: CalibrationMethod::Vehicle,
        site: SiteInput::default(),
        track: TrackInput::default(),
    };
    g.sample_size(10);
    g.bench_function("calibrate_50_alfa_vehicle_40mps_discrete", |b| {
        b.iter(|| calibrate(black_box(&cal), &no_progress).unwrap())
    });
    g.measurement_time(Duration::from_secs(60));
    let wagon = LoadedVehicle::new(Vehicle::preset("freight-wagon").unwrap());
    let train = Train::new(vec![(wagon, DEFAULT_VEHICLE_GAP_M); 60], Direction::Up).unwrap();
    let spec = TrainSpec {
        engine: DISCRETE,
        train,
        speed_mps: 40.0,
        profile: profile(),
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 50.0,
        noise_seed: 1,
    };
    g.bench_function("simulate_60_freight_wagons_40mps_discrete_hertz", |b| {
        b.iter(|| simulate_train(black_box(&spec)).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_millis(500));
    targets = discrete
}
criterion_main!(benches);
