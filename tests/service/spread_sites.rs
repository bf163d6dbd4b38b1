//! Spread layouts (docs/model.md §6 "Spread layouts"): gauge pairs in chosen cribs, tens of
//! metres apart. A spread site simulates, calibrates and estimates end to end (lumped and two
//! rails); its readings and signals are those of the same cribs of one long consecutive site (up
//! and down trains); raw signals and the logger CSV read it back; bad layouts are refused naming
//! the field.

use crate::common;

use axum::http::StatusCode;
use common::svc::Svc;
use railwim::model::site::{MAX_SITE_CRIBS, Rails, Site, SiteInput};
use railwim::model::track::TrackInput;
use railwim::model::train::{Direction, Train};
use railwim::model::unevenness::{ProfileInput, TrackClass};
use railwim::model::vehicle::{LoadedVehicle, Vehicle};
use railwim::wim::calibration::{Calibration, CalibrationMethod, CalibrationSpec, calibrate};
use railwim::wim::estimate::passage::{RawPassage, ReadingsPassage};
use railwim::wim::estimate::{EstimateOptions, PassageInput, estimate};
use railwim::wim::logger::{parse_logger_csv, write_logger_csv};
use railwim::wim::no_progress;
use railwim::wim::signals::read_signals;
use railwim::wim::simulation::{Passage, SimulationSpec, TrainSpec, simulate, simulate_train};
use serde_json::json;

/// Three pairs at the start, three 12 m on: cribs 0, 1, 2 and 20, 21, 22.
const SPREAD: [u32; 6] = [0, 1, 2, 20, 21, 22];

fn spread(rails: Rails) -> SiteInput {
    SiteInput {
        rails,
        ..SiteInput::default()
    }
    .with_cribs(SPREAD.to_vec())
}

/// One consecutive site over cribs 0 to 22.
fn long() -> SiteInput {
    SiteInput {
        pairs: 23,
        ..SiteInput::default()
    }
}

fn sim(site: SiteInput, speed: f64, seed: u64, noise_n: f64) -> Passage {
    simulate(&SimulationSpec {
        flats: Vec::new(),
        engine: Default::default(),
        vehicle: Vehicle::preset("freight-wagon").unwrap(),
        axle_loads_n: Some(vec![180e3, 170e3]),
        wheel_loads_n: None,
        speed_mps: speed,
        profile: ProfileInput::Synthetic {
            track_class: 6,
            seed,
        },
        site,
        track: TrackInput::default(),
        sample_rate_hz: 5000.0,
        noise_n,
        noise_seed: 3,
    })
    .unwrap()
}

fn cal(site: SiteInput, speed: f64, profiles: u32) -> Calibration {
    calibrate(
        &CalibrationSpec {
            engine: Default::default(),
            vehicle: Vehicle::preset("freight-wagon").unwrap(),
            axle_loads_n: None,
            track_class: TrackClass::parse("track_class", 6).unwrap(),
            speed_mps: speed,
            profiles,
            seed: 11,
            method: CalibrationMethod::Vehicle,
            site,
            track: TrackInput::default(),
        },
        &no_progress,
    )
    .unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn a_spread_layout_puts_its_pairs_in_its_cribs_and_serialises_as_before_when_consecutive() {
    let s = Site::from_input(&spread(Rails::Lumped)).unwrap();
    // Crib c's centre is x₀ + (c + ½) d.
    let want: Vec<f64> = SPREAD
        .iter()
        .map(|&c| 25.0 + (f64::from(c) + 0.5) * 0.6)
        .collect();
    for (x, w) in s.pair_x_m.iter().zip(&want) {
        assert!((x - w).abs() < 1e-12, "{x} vs {w}");
    }
    assert!((s.end_m - (25.0 + 23.0 * 0.6)).abs() < 1e-12);
    // The mirror of a down train: the pairs reversed and negated, the extent with them.
    let m = s.mirrored();
    assert_eq!(m.pair_x_m[0], -s.pair_x_m[5]);
    assert_eq!((m.start_m, m.end_m), (-s.end_m, -s.start_m));

    // pairs left out beside cribs is their number; a consecutive list is the default layout.
    let read: SiteInput = serde_json::from_value(json!({"cribs": [0, 1, 2, 20, 21, 22]})).unwrap();
    assert_eq!(read, spread(Rails::Lumped));
    assert_eq!(read.pairs, 6);
    let text = serde_json::to_value(&read).unwrap();
    assert_eq!(text["cribs"], json!(SPREAD));
    let consecutive: SiteInput =
        serde_json::from_value(json!({"pairs": 4, "cribs": [0, 1, 2, 3]})).unwrap();
    assert_eq!(
        consecutive,
        SiteInput {
            pairs: 4,
            ..SiteInput::default()
        }
    );
    assert_eq!(
        serde_json::to_value(SiteInput::default()).unwrap(),
        json!({"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25})
    );
}

#[test]
fn bad_layouts_are_refused_naming_the_field() {
    let cases = [
        (json!({"cribs": [0, 2, 2]}), "site.cribs[2]"),
        (json!({"cribs": [3, 1]}), "site.cribs[1]"),
        (json!({"pairs": 4, "cribs": [0, 1, 2]}), "site.cribs"),
        (json!({"cribs": [0, MAX_SITE_CRIBS]}), "site.cribs[1]"),
        (
            json!({"cribs": (0..65).map(|c| 2 * c).collect::<Vec<u32>>()}),
            "site.cribs",
        ),
        (json!({"cribs": []}), "site.cribs"),
        (json!({"pairs": 65}), "site.pairs"),
    ];
    // `pairs` may be left out beside `cribs`, but not given as null (the schema's integer).
    assert!(serde_json::from_value::<SiteInput>(json!({"pairs": null, "cribs": [0, 5]})).is_err());
    for (json, field) in cases {
        let s: SiteInput = serde_json::from_value(json.clone()).unwrap();
        let e = Site::from_input(&s).unwrap_err();
        assert_eq!(e.field, field, "{json}: {e}");
    }
    // The farthest crib allowed is allowed.
    let s: SiteInput = serde_json::from_value(json!({"cribs": [0, MAX_SITE_CRIBS - 1]})).unwrap();
    let site = Site::from_input(&s).unwrap();
    assert!((site.end_m - (25.0 + f64::from(MAX_SITE_CRIBS) * 0.6)).abs() < 1e-9);
}

#[test]
fn a_spread_site_reads_what_the_same_cribs_of_a_long_consecutive_site_read() {
    // One vehicle up, and a train down (solved in the mirrored frame).
    let a = sim(spread(Rails::Lumped), 22.0, 4, 0.0);
    let b = sim(long(), 22.0, 4, 0.0);
    let up_train = |site: SiteInput, direction| {
        let v = LoadedVehicle::new(Vehicle::preset("freight-wagon").unwrap());
        simulate_train(&TrainSpec {
            engine: Default::default(),
            train: Train::new(vec![(v.clone(), 0.0), (v, 5.0)], direction).unwrap(),
            speed_mps: 18.0,
            profile: ProfileInput::Synthetic {
                track_class: 5,
                seed: 9,
            },
            site,
            track: TrackInput::default(),
            sample_rate_hz: 4000.0,
            noise_n: 0.0,
            noise_seed: 0,
        })
        .unwrap()
    };
    let c = up_train(spread(Rails::Lumped), Direction::Down);
    let d = up_train(long(), Direction::Down);
    for (s, l) in [(&a, &b), (&c, &d)] {
        let mut worst = 0.0f64;
        for (ra, rb) in s.pair_readings_n.iter().zip(&l.pair_readings_n) {
            for (p, &crib) in SPREAD.iter().enumerate() {
                worst = worst.max(rel(ra[p], rb[crib as usize]));
            }
        }
        assert!(worst < 1e-9, "readings differ by {worst:e}");
        // The records: the same samples (the first and last pairs, so the record's span, agree).
        assert_eq!(s.signals.t0_s, l.signals.t0_s);
        for (p, &crib) in SPREAD.iter().enumerate() {
            let (x, y) = (&s.signals.pairs[p], &l.signals.pairs[crib as usize]);
            assert_eq!(x.x_m, y.x_m);
            assert_eq!(x.load_n.len(), y.load_n.len());
            let peak = y.load_n.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let diff = x
                .load_n
                .iter()
                .zip(&y.load_n)
                .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
            assert!(diff <= 1e-9 * peak, "pair {p}: {diff} of {peak}");
        }
        // The contact force covers the whole extent, 10 m either side.
        let xs = &s.contact_force.x_m;
        assert!((xs[0] - 15.0).abs() < 1e-9);
        assert!((xs[xs.len() - 1] - (25.0 + 23.0 * 0.6 + 10.0)).abs() < 1e-9);
        assert_eq!(xs, &l.contact_force.x_m);
    }
}

#[test]
fn a_spread_site_calibrates_and_estimates_and_its_raw_signals_read_back_the_same_loads() {
    let speed = 20.0;
    let c = cal(spread(Rails::Lumped), speed, 20);
    let p = sim(spread(Rails::Lumped), speed, 21, 0.0);
    let opts = EstimateOptions {
        noise_n: Some(0.0),
        ..EstimateOptions::default()
    };
    let readings = PassageInput::Readings(ReadingsPassage {
        speed_mps: speed,
        pair_readings_n: p.pair_readings_n.clone(),
        unsprung_mass_kg: None,
        rails: None,
    });
    let e = estimate(&c, &readings, opts).unwrap();
    for (a, q) in e.axles.iter().zip(&p.static_axle_loads_n) {
        assert!(a.min_n <= *q && *q <= a.max_n, "{q} outside {a:?}");
    }
    // The raw record of the same passage, and the same record through the logger CSV with the
    // pair positions taken from the site: the same axles, speed and loads.
    let raw = |signals| {
        PassageInput::Raw(RawPassage {
            signals,
            unsprung_mass_kg: None,
        })
    };
    let site = Site::from_input(&spread(Rails::Lumped)).unwrap();
    let csv = parse_logger_csv(&write_logger_csv(&p.signals), &site).unwrap();
    for (q, x) in csv.pairs.iter().zip(&site.pair_x_m) {
        assert!((q.x_m - x).abs() < 1e-12);
    }
    let read = read_signals(&p.signals).unwrap();
    assert!(rel(read.speed_mps, speed) < 1e-3, "{}", read.speed_mps);
    assert_eq!(read.pairs_used.len(), 6);
    for signals in [p.signals.clone(), csv] {
        let r = estimate(&c, &raw(signals), opts).unwrap();
        assert_eq!(r.axles.len(), e.axles.len());
        for (x, y) in r.axles.iter().zip(&e.axles) {
            // The mean over the pulse's central half against the value at its centre.
            assert!(rel(x.estimate_n, y.estimate_n) < 2e-3, "{x:?} vs {y:?}");
        }
    }
}

#[test]
fn a_two_rail_spread_site_estimates_its_wheels() {
    let speed = 18.0;
    let c = cal(spread(Rails::Both), speed, 8);
    assert!(c.wheels.is_some());
    let p = sim(spread(Rails::Both), speed, 31, 0.0);
    let rails = p.rails.as_ref().unwrap();
    assert_eq!(rails.left.pair_readings_n[0].len(), 6);
    assert_eq!(p.signals.pairs.len(), 12);
    let e = estimate(
        &c,
        &railwim::wim::coverage::two_rail_passage(
            speed,
            [
                rails.left.pair_readings_n.clone(),
                rails.right.pair_readings_n.clone(),
            ],
        ),
        EstimateOptions {
            noise_n: Some(0.0),
            ..EstimateOptions::default()
        },
    )
    .unwrap();
    for (a, q) in e.axles.iter().zip(&p.static_axle_loads_n) {
        assert!(a.min_n <= *q && *q <= a.max_n, "{q} outside {a:?}");
        let w = a.wheels.as_ref().unwrap();
        // Each axle load split evenly: each wheel's interval holds half of it.
        for wheel in [&w.left, &w.right] {
            assert!(
                wheel.min_n <= 0.5 * q && 0.5 * q <= wheel.max_n,
                "{wheel:?}"
            );
        }
    }
    // The raw two-rail record reads back both rails at the spread positions.
    let read = read_signals(&p.signals).unwrap();
    assert_eq!(read.readings_n[0].len(), 6);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spread_site_document_is_stored_and_simulated_by_site_id() {
    let svc = Svc::start(1, 0).await;
    let (s, _, body) = svc
        .post(
            "/v1/sites",
            json!({"name": "spread", "layout": {"cribs": SPREAD}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{body}");
    let id = body["id"].as_str().unwrap().to_string();
    let (_, got) = svc.get(&format!("/v1/sites/{id}")).await;
    assert_eq!(got["layout"]["cribs"], json!(SPREAD), "{got}");
    assert_eq!(got["layout"]["pairs"], 6, "{got}");
    let (s, _, sim) = svc
        .post(
            "/v1/simulations",
            json!({"vehicle": "freight-wagon", "speed_mps": 20.0,
                   "profile": {"track_class": 6, "seed": 2}, "site_id": id}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{sim}");
    let site = Site::from_input(&spread(Rails::Lumped)).unwrap();
    for (pair, x) in sim["signals"]["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&site.pair_x_m)
    {
        assert!((pair["x_m"].as_f64().unwrap() - x).abs() < 1e-9, "{pair:?}");
    }
    let (s, _, bad) = svc
        .post(
            "/v1/sites",
            json!({"name": "bad", "layout": {"cribs": [0, 5, 4]}}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{bad}");
    assert_eq!(bad["field"], "layout.cribs[2]", "{bad}");
    svc.stop().await;
}
