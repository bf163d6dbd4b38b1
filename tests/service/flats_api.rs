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

/// A wagon's simulated passage whose flat strikes at the centre of the site's third pair: run
/// once, then again with the angle that moves the strike there (R·Δangle along the rail). At a
/// two-rail site (`site_id`) the flat is on the axle's `wheel`, and the pair is that rail's third.
async fn wagon_with_a_flat_in_a_gap(
    svc: &Svc,
    site_id: Option<&str>,
    wheel: Option<&str>,
) -> serde_json::Value {
    let sim = |angle: f64| {
        let mut flat = json!({"axle": 0, "length_m": 0.06, "angle_rad": angle});
        if let Some(w) = wheel {
            flat["wheel"] = json!(w);
        }
        let mut b = json!({"speed_mps": 30.0, "profile": {"track_class": 7, "seed": 1},
            "support": "discrete",
            "train": {"vehicles": [{"vehicle": "freight-wagon", "flats": [flat]}]}});
        if let Some(id) = site_id {
            b["site_id"] = json!(id);
        }
        b
    };
    let (s, _, first) = svc.post("/v1/simulations", sim(0.0)).await;
    assert_eq!(s, StatusCode::CREATED, "{first}");
    let angle = common::flat_angle_onto(&first, third_pair_x(&first, wheel));
    let (s, _, p) = svc.post("/v1/simulations", sim(angle)).await;
    assert_eq!(s, StatusCode::CREATED, "{p}");
    p
}

/// The x of the passage's third pair (on `rail` at a two-rail site).
fn third_pair_x(p: &serde_json::Value, rail: Option<&str>) -> f64 {
    p["signals"]["pairs"]
        .as_array()
        .expect("pairs")
        .iter()
        .filter(|q| rail.is_none_or(|r| q["rail"] == r))
        .nth(2)
        .and_then(|q| q["x_m"].as_f64())
        .expect("a third pair")
}

/// The echoed true strike of the passage's flat at its rail's third pair (N).
fn true_peak_at_third_pair(p: &serde_json::Value, rail: Option<&str>) -> f64 {
    let x2 = third_pair_x(p, rail);
    p["vehicles"][0]["flats"][0]["impacts"]
        .as_array()
        .expect("impacts")
        .iter()
        .find(|i| i["x_m"].as_f64().is_some_and(|x| (x - x2).abs() < 0.05))
        .and_then(|i| i["peak_n"].as_f64())
        .expect("a strike at the third pair")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_train_with_a_flat_lists_it_and_is_found_by_status_and_in_the_export() {
    let svc = Svc::start(1, 0).await;
    let (s, _, acc) = svc
        .post(
            "/v1/calibrations",
            json!({"vehicle": "freight-wagon", "speed_mps": 30.0, "track_class": 7, "profiles": 4, "seed": 1}),
        )
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let cal = acc["id"].as_str().expect("id").to_string();
    let job = svc.wait_for(&cal, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");

    let p = wagon_with_a_flat_in_a_gap(&svc, None, None).await;
    let (s, _, flat) = svc
        .post(
            "/v1/trains",
            json!({"calibration_ids": [cal], "signals": p["signals"]}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{flat}");
    let listed = flat["flats"].as_array().expect("a flats list");
    assert_eq!(listed.len(), 1, "{listed:?}");
    assert_eq!(
        (listed[0]["vehicle"].as_u64(), listed[0]["axle"].as_u64()),
        (Some(0), Some(0))
    );
    let alarm = listed[0]["alarm"].as_str().expect("alarm").to_string();
    // The 60 mm flat at 30 m/s strikes far above the plan limit once half the static load is off.
    let truth = p["vehicles"][0]["flats"][0]["impacts"]
        .as_array()
        .expect("impacts")
        .iter()
        .filter_map(|i| i["peak_n"].as_f64())
        .fold(0.0, f64::max);
    assert!(truth - 0.5 * 100_000.0 > 200_000.0, "{truth}");
    assert_ne!(alarm, "none", "{listed:?}");

    // The same train given by its readings: not assessed, no flats list.
    let (s, _, plain) = svc
        .post(
            "/v1/trains",
            json!({"calibration_ids": [cal], "passage": p}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{plain}");
    assert!(plain.get("flats").is_none(), "{plain}");

    let (s, list) = svc.get("/v1/trains?status=flat").await;
    assert_eq!(s, StatusCode::OK, "{list}");
    let ids: Vec<&str> = list["items"]
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|t| t["id"].as_str())
        .collect();
    assert_eq!(ids, [flat["id"].as_str().expect("id")]);

    let req = axum::http::Request::builder()
        .uri("/v1/trains/export.csv")
        .body(axum::body::Body::empty())
        .expect("request");
    let (s, _, bytes) = svc.raw(req).await;
    assert_eq!(s, StatusCode::OK);
    let csv = String::from_utf8(bytes).expect("utf-8");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let of = |id: &str| {
        rows.iter()
            .find(|r| r.starts_with(id))
            .map(|r| r.rsplit(',').next().unwrap_or_default().to_string())
    };
    assert_eq!(
        of(flat["id"].as_str().unwrap()).as_deref(),
        Some(alarm.as_str())
    );
    assert_eq!(of(plain["id"].as_str().unwrap()).as_deref(), Some(""));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_two_rail_site_sees_a_flat_on_its_wheel_for_one_vehicle_and_a_train() {
    let svc = Svc::start(1, 0).await;
    let site = svc.two_rail_site().await;
    let site = site["id"].as_str().expect("site id").to_string();
    // A wheel that is neither rail's is refused naming it.
    let (s, _, b) = svc
        .post(
            "/v1/simulations",
            json!({"site_id": site, "vehicle": "moving-mass", "speed_mps": 30.0,
                "profile": {"track_class": 7, "seed": 1}, "support": "discrete",
                "flats": [{"axle": 0, "wheel": "middle", "length_m": 0.05}]}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");
    assert_eq!(b["field"], "flats[0].wheel", "{b}");

    let (s, _, acc) = svc
        .post(
            "/v1/calibrations",
            json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 30.0,
                "profiles": 4, "seed": 1}),
        )
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let cal = acc["id"].as_str().expect("id").to_string();
    let job = svc.wait_for(&cal, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");

    let p = wagon_with_a_flat_in_a_gap(&svc, Some(&site), Some("left")).await;
    let flat = &p["vehicles"][0]["flats"][0];
    assert_eq!(flat["wheel"], "left", "{flat}");
    assert!(
        flat["impacts"]
            .as_array()
            .expect("impacts")
            .iter()
            .all(|i| i["wheel"] == "left"),
        "{flat}"
    );
    let truth = true_peak_at_third_pair(&p, Some("left"));

    // One vehicle: the left wheel's impact seen, its interval holding the true strike; the right
    // wheel's not; the axle's the left's.
    let (s, _, est) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": cal, "passage": p["signals"]}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{est}");
    let a = &est["axles"][0];
    let left = &a["wheels"]["left"]["impact"];
    assert_eq!(left["seen"], true, "{a}");
    let (lo, hi) = (
        left["peak_min_n"].as_f64().expect("peak_min_n"),
        left["peak_max_n"].as_f64().expect("peak_max_n"),
    );
    eprintln!("two-rail wagon: true {truth:.0} N; left wheel {left}");
    assert!(lo <= truth && truth <= hi, "{truth} against {left}");
    assert_eq!(a["wheels"]["right"]["impact"]["seen"], false, "{a}");
    assert_eq!(&a["impact"], left, "{a}");
    assert_eq!(a["wheels"]["left"]["readings"], 5, "{a}");
    assert_eq!(a["wheels"]["right"]["readings"], 6, "{a}");

    // A train: its flats list the left wheel.
    let (s, _, train) = svc
        .post(
            "/v1/trains",
            json!({"calibration_ids": [cal], "signals": p["signals"]}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{train}");
    let listed = train["flats"].as_array().expect("a flats list");
    assert_eq!(listed.len(), 1, "{listed:?}");
    assert_eq!(
        (
            listed[0]["vehicle"].as_u64(),
            listed[0]["axle"].as_u64(),
            listed[0]["wheel"].as_str()
        ),
        (Some(0), Some(0), Some("left")),
        "{listed:?}"
    );
    assert_eq!(listed[0]["peak_n"], left["peak_n"], "{listed:?}");
}
