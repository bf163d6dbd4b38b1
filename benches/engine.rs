//! Criterion benchmarks of the engine and the method. Run with
//! `cargo bench --bench engine`; `RAYON_NUM_THREADS=1` gives the one-core figures.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use railwim::model::interaction::PassageSetup;
use railwim::model::site::{Site, SiteInput};
use railwim::model::track::{MovingReceptance, Quantity, SpectralGrid, Track, TrackInput};
use railwim::model::train::{DEFAULT_VEHICLE_GAP_M, Direction, Train};
use railwim::model::unevenness::TrackClass;
use railwim::model::unevenness::{ProfileInput, Spectrum};
use railwim::model::vehicle::{LoadedVehicle, PRESETS, Vehicle};
use railwim::wim::band::{CalibrationDocument, DEFAULT_BAND_SPEEDS_MPS, calibrate_band};
use railwim::wim::calibration::{
    CalibrationMethod, CalibrationSpec, ProfileSource, calibrate, calibrate_with_profiles,
};
use railwim::wim::estimate::{EstimateOptions, PassageInput, RawPassage, estimate};
use railwim::wim::identify::Candidate;
use railwim::wim::no_progress;
use railwim::wim::simulation::{SimulationSpec, TrainSpec, simulate, simulate_train};
use railwim::wim::train::{TrainInput, estimate_train_input};

fn alfa_spec(speed: f64) -> SimulationSpec {
    SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: Vehicle::preset("alfa-pendular").unwrap(),
        axle_loads_n: None,
        wheel_loads_n: None,
        speed_mps: speed,
        profile: ProfileInput::Synthetic {
            track_class: 7,
            seed: 1,
        },
        site: SiteInput::default(),
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n: 50.0,
        noise_seed: 1,
    }
}

fn two_rail_site() -> SiteInput {
    SiteInput {
        rails: railwim::model::site::Rails::Both,
        ..SiteInput::default()
    }
}

fn calibration_spec(vehicle: &str, method: CalibrationMethod) -> CalibrationSpec {
    CalibrationSpec {
        engine: Default::default(),
        vehicle: Vehicle::preset(vehicle).unwrap(),
        axle_loads_n: None,
        track_class: TrackClass::parse("track_class", 7).unwrap(),
        speed_mps: 40.0,
        profiles: 50,
        seed: 1,
        method,
        site: SiteInput::default(),
        track: TrackInput::default(),
    }
}

fn engine(c: &mut Criterion) {
    let track = Track::paper();
    let spectrum = Spectrum::fra(7).unwrap();
    let omega_max = spectrum.wavenumbers.last().copied().unwrap_or(0.0) * 40.0;

    let mut g = c.benchmark_group("track");
    g.bench_function("receptance_table_40mps", |b| {
        b.iter(|| {
            MovingReceptance::new(
                black_box(&track),
                40.0,
                SpectralGrid::PASSAGE,
                0.0,
                omega_max,
            )
        })
    });
    let r = MovingReceptance::new(&track, 40.0, SpectralGrid::PASSAGE, 0.0, omega_max);
    g.bench_function("displacement_field_one_harmonic", |b| {
        b.iter(|| {
            r.field(
                Quantity::Displacement,
                black_box(2.0 * std::f64::consts::PI * 20.0),
            )
        })
    });
    // Cached per undamped track after the first call; the bench varies the rail mass so that
    // every iteration scans the dispersion afresh.
    let mut bump = 0u32;
    g.bench_function("critical_speed_uncached", |b| {
        b.iter(|| {
            bump += 1;
            let mut input = TrackInput::default();
            input.rail.density_kg_m3 += f64::from(bump) * 1e-9;
            Track::from_input(&input).unwrap().critical_speed()
        })
    });
    g.finish();

    let mut g = c.benchmark_group("passage");
    g.measurement_time(Duration::from_secs(4));
    let vehicle = LoadedVehicle::new(Vehicle::preset("alfa-pendular").unwrap());
    let site = Site::from_input(&SiteInput::default()).unwrap();
    g.bench_function("setup_alfa_40mps_232_harmonics", |b| {
        b.iter(|| {
            PassageSetup::new(
                &track,
                &vehicle,
                40.0,
                &spectrum.wavenumbers,
                site.gap_m,
                false,
            )
            .unwrap()
        })
    });
    let spec = alfa_spec(40.0);
    g.bench_function("simulate_alfa_40mps", |b| {
        b.iter(|| simulate(black_box(&spec)).unwrap())
    });
    // The same passage read on both rails (docs/model.md §9): r and c, two rails' signals.
    let two_rail_spec = SimulationSpec {
        site: two_rail_site(),
        ..alfa_spec(40.0)
    };
    g.bench_function("simulate_alfa_40mps_two_rails", |b| {
        b.iter(|| simulate(black_box(&two_rail_spec)).unwrap())
    });
    g.finish();

    let mut g = c.benchmark_group("method");
    g.measurement_time(Duration::from_secs(4));
    let mm = calibration_spec("alfa-pendular", CalibrationMethod::MovingMass);
    g.bench_function("calibrate_50_moving_mass_40mps", |b| {
        b.iter(|| calibrate(&mm, &no_progress).unwrap())
    });
    let veh = calibration_spec("alfa-pendular", CalibrationMethod::Vehicle);
    g.bench_function("calibrate_50_alfa_vehicle_40mps", |b| {
        b.iter(|| calibrate(&veh, &no_progress).unwrap())
    });
    // The default site band (9 speeds, 5–45 m/s) of the same calibration: about 9 × one speed.
    g.bench_function("calibrate_band_9_speeds_50_alfa_vehicle", |b| {
        b.iter(|| calibrate_band(&veh, &DEFAULT_BAND_SPEEDS_MPS, &no_progress).unwrap())
    });
    // A site calibration (docs/model.md §8): a 1.1 km record every 0.25 m (4401 samples, about
    // 1,000 harmonics in the resolved band against a class's 232) with 0.1 mm error, the site in
    // its middle, 50 draws.
    let record = Spectrum::of_class(veh.track_class).profile(3, 0);
    let site_doc = railwim::wim::site::SiteDocument {
        name: "bench".into(),
        track: None,
        track_class: Some(veh.track_class),
        layout: Some(SiteInput {
            start_m: 548.0,
            ..SiteInput::default()
        }),
        sample_rate_hz: None,
        logger: None,
        impact_limits_n: None,
        measured_profile: Some(railwim::wim::site::MeasuredProfile {
            spacing_m: 0.25,
            unevenness_m: (0..4401).map(|i| record.at(0.25 * i as f64)).collect(),
            start_m: 0.0,
            std_error_m: 1e-4,
            min_wavelength_m: None,
        }),
    };
    let site_spec = CalibrationSpec {
        site: site_doc.layout(),
        ..veh.clone()
    };
    let source = ProfileSource::of_site("profile_source", None, &site_doc).unwrap();
    g.bench_function("calibrate_site_50_draws_alfa_vehicle_1100m_record", |b| {
        b.iter(|| calibrate_with_profiles(&site_spec, &source, &no_progress).unwrap())
    });
    // What sharing the receptances saves: the same 50-profile moving-mass calibration with the
    // passage set-up recomputed for every profile (measured on 5 profiles, ×10 for 50).
    let moving = LoadedVehicle::new(Vehicle::preset("moving-mass").unwrap());
    g.bench_function("calibrate_unshared_5_profiles_moving_mass", |b| {
        b.iter(|| {
            (0..5u64)
                .map(|i| {
                    let setup = PassageSetup::new(
                        &track,
                        &moving,
                        40.0,
                        &spectrum.wavenumbers,
                        site.gap_m,
                        false,
                    )
                    .unwrap();
                    let readings = railwim::model::site::ReadingModel::new(&setup, &site);
                    let profile = spectrum.profile(1, i);
                    readings.p_dyn(&setup.phasors(&profile).unwrap())[0]
                })
                .sum::<f64>()
        })
    });
    // At a two-rail site: one two-rail set-up (r's and c's harmonics), both rails read per
    // profile, and per wheel statistics.
    let veh2 = CalibrationSpec {
        site: two_rail_site(),
        ..veh.clone()
    };
    g.bench_function("calibrate_50_alfa_vehicle_40mps_two_rails", |b| {
        b.iter(|| calibrate(&veh2, &no_progress).unwrap())
    });
    // Estimating a two-rail passage per wheel (wheels, ΔQ per wheelset, gear and vehicle) against
    // the lumped estimate of the same axles, from readings.
    let cal2 = calibrate(&veh2, &no_progress).unwrap();
    let base2 = railwim::wim::calibration::CalibrationModel::new(&veh2).unwrap();
    let rails2 = base2.rails.as_ref().unwrap();
    let mut phasors = base2.phasors(1, 1 << 40);
    phasors.extend(base2.cross_level_phasors(1, 1 << 40));
    let readings2 = railwim::model::rails::Rail::BOTH.map(|r| {
        railwim::model::site::ReadingModel::new(rails2.setup.rail(r), &base2.site)
            .readings(&phasors)
    });
    let two_rail_passage = railwim::wim::coverage::two_rail_passage(40.0, readings2);
    let cal1 = calibrate(&veh, &no_progress).unwrap();
    let PassageInput::Readings(mut lumped_readings) = two_rail_passage.clone() else {
        unreachable!()
    };
    lumped_readings.rails = None;
    let lumped_passage = PassageInput::Readings(lumped_readings);
    g.bench_function("estimate_readings_alfa_lumped", |b| {
        b.iter(|| {
            estimate(
                &cal1,
                black_box(&lumped_passage),
                EstimateOptions::default(),
            )
            .unwrap()
        })
    });
    g.bench_function("estimate_readings_alfa_two_rails", |b| {
        b.iter(|| {
            estimate(
                &cal2,
                black_box(&two_rail_passage),
                EstimateOptions::default(),
            )
            .unwrap()
        })
    });
    let cal = calibrate(&mm, &no_progress).unwrap();
    let passage = simulate(&spec).unwrap();
    let raw = PassageInput::Raw(RawPassage {
        signals: passage.signals.clone(),
        unsprung_mass_kg: Some(passage.unsprung_mass_kg.clone()),
    });
    g.bench_function("estimate_from_raw_signals_alfa", |b| {
        b.iter(|| estimate(&cal, black_box(&raw), EstimateOptions::default()).unwrap())
    });
    g.finish();

    // A train (docs/numerics.md "Trains"): 60 freight-wagon presets (120 axles, 655 m) and 120
    // (240 axles, 1.3 km) at 40 m/s over a class-7 profile, 5 kHz, six pairs: the windowed set-up,
    // readings, signals and contact forces, and the JSON a simulation prints.
    let mut g = c.benchmark_group("train");
    g.sample_size(10);
    for wagons in [60usize, 120] {
        let train = Train::new(
            (0..wagons)
                .map(|_| {
                    (
                        LoadedVehicle::new(Vehicle::preset("freight-wagon").unwrap()),
                        DEFAULT_VEHICLE_GAP_M,
                    )
                })
                .collect(),
            Direction::Up,
        )
        .unwrap();
        let spec = TrainSpec {
            engine: Default::default(),
            train,
            speed_mps: 40.0,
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
        g.bench_function(format!("simulate_{wagons}_freight_wagons_40mps"), |b| {
            b.iter(|| simulate_train(black_box(&spec)).unwrap())
        });
        // Weighing it from its raw record: pulses, direction and speed, identification against
        // the presets, and every axle, running gear, vehicle and the train with the covariance
        // across vehicles (one `vehicle`-method calibration of the wagon, 50 profiles).
        let signals = TrainInput::Signals(simulate_train(&spec).unwrap().signals);
        let cal = CalibrationDocument::Single(Box::new(
            calibrate(
                &calibration_spec("freight-wagon", CalibrationMethod::Vehicle),
                &no_progress,
            )
            .unwrap(),
        ));
        let presets: Vec<Vehicle> = PRESETS.iter().filter_map(|p| Vehicle::preset(p)).collect();
        let catalogue: Vec<Candidate> = presets
            .iter()
            .filter(|v| v.axles.len() > 1)
            .map(|v| Candidate::from_vehicle(v))
            .collect();
        let lookup = |name: &str| presets.iter().find(|v| v.name == name).cloned();
        let cals = [cal];
        g.bench_function(
            format!("estimate_{wagons}_freight_wagons_from_raw_signals"),
            |b| {
                b.iter(|| {
                    estimate_train_input(
                        black_box(&signals),
                        &cals,
                        &catalogue,
                        &lookup,
                        &EstimateOptions::default(),
                    )
                    .unwrap()
                })
            },
        );
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_millis(500));
    targets = engine
}
criterion_main!(benches);
