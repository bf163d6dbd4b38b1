//! Wheel flats over REST (docs/interface.md "Wheel flats"): a simulation's flats that do not fit
//! are a 422 naming `flats`; a passage on sleepers with Hertz contact echoes them with their true
//! impacts, one revolution of the wheel apart.

use crate::common;

use axum::http::StatusCode;
use common::svc::Svc;
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_simulation_refuses_flats_that_do_not_fit_and_echoes_their_impacts() {
    let svc = Svc::start(1, 0).await;
    let base = json!({"vehicle": "moving-mass", "speed_mps": 30.0,
        "profile": {"track_class": 7, "seed": 1}});
    let with = |extra: serde_json::Value| {
        let mut b = base.clone();
        for (k, v) in extra.as_object().expect("an object") {
            b[k] = v.clone();
        }
        b
    };
    let refusals = [
        (json!({"flats": [{"axle": 0, "length_m": 0.05}]}), "flats"),
        (
            json!({"support": "discrete", "contact": "linear", "flats": [{"axle": 0, "length_m": 0.05}]}),
            "flats",
        ),
        (
            json!({"support": "discrete", "flats": [{"axle": 1, "length_m": 0.05}]}),
            "flats[0].axle",
        ),
        (
            json!({"support": "discrete", "flats": [{"axle": 0, "wheel": "left", "length_m": 0.05}]}),
            "flats[0].wheel",
        ),
    ];
    for (extra, field) in refusals {
        let (s, _, b) = svc.post("/v1/simulations", with(extra)).await;
        assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");
        assert_eq!(b["field"], field, "{b}");
    }
    let (s, _, b) = svc
        .post(
            "/v1/simulations",
            json!({"train": {"vehicles": [{"vehicle": "moving-mass"}]}, "speed_mps": 30.0,
                "profile": {"track_class": 7, "seed": 1}, "support": "discrete",
                "flats": [{"axle": 0, "length_m": 0.05}]}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");
    assert_eq!(b["field"], "flats", "{b}");

    let (s, _, p) = svc
        .post(
            "/v1/simulations",
            with(json!({"support": "discrete", "flats": [{"axle": 0, "length_m": 0.05, "angle_rad": 1.0}]})),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{p}");
    let flat = &p["flats"][0];
    assert_eq!(flat["angle_rad"], 1.0, "{flat}");
    let xs: Vec<f64> = flat["impacts"]
        .as_array()
        .expect("impacts")
        .iter()
        .map(|i| i["x_m"].as_f64().expect("x_m"))
        .collect();
    assert!(xs.len() >= 10, "{xs:?}");
    let c = std::f64::consts::TAU * 0.46;
    for w in xs.windows(2) {
        assert!((w[1] - w[0] - c).abs() < 0.02, "{w:?}");
    }
}
