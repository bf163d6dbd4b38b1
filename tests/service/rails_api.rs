//! Two rails over REST, in-process (as tests/service/api.rs): a site with gauge pairs on both rails, a
//! calibration made there, a passage with a side-to-side load shift simulated there, and its
//! estimate by `simulation_id`: each wheel's interval holds the simulated static wheel load and the
//! side-to-side interval holds the simulated difference. The refusals name their fields.

use crate::common;

use axum::http::StatusCode;
use common::svc::Svc;
use railwim::model::vehicle::Vehicle;
use serde_json::{Value, json};

async fn post_ok(svc: &Svc, uri: &str, body: Value, want: StatusCode) -> Value {
    let (s, _, v) = svc.post(uri, body).await;
    assert_eq!(s, want, "{uri}: {v}");
    v
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_two_rail_site_weighs_each_wheel_and_the_side_to_side_difference() {
    let svc = Svc::start(1, 0).await;
    let site = svc.two_rail_site().await;
    let site = site["id"].as_str().expect("site id").to_string();

    let (s, _, acc) = svc
        .post(
            "/v1/calibrations",
            json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 20.0,
                "profiles": 12, "seed": 1}),
        )
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let cal = acc["id"].as_str().expect("id").to_string();
    let job = svc.wait_for(&cal, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let wheels = &job["result"]["wheels"];
    assert_eq!(
        wheels["left"]["samples_n"][0].as_array().map(Vec::len),
        Some(12),
        "{job}"
    );

    // 56/44 side to side on both axles of the wagon.
    let wagon = Vehicle::preset("freight-wagon").expect("preset");
    let loads: Vec<f64> = wagon
        .axles
        .iter()
        .flat_map(|a| [0.56 * a.static_load_n, 0.44 * a.static_load_n])
        .collect();
    let sim = post_ok(
        &svc,
        "/v1/simulations",
        json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 20.0,
            "profile": {"track_class": 7, "seed": 5}, "wheel_loads_n": loads, "noise_n": 50.0}),
        StatusCode::CREATED,
    )
    .await;
    let pairs = sim["signals"]["pairs"].as_array().expect("pairs");
    assert_eq!(pairs.len(), 12, "six pairs on each rail");
    assert_eq!(pairs[0]["rail"], "left");
    assert_eq!(pairs[11]["rail"], "right");
    // The passage's own readings are the two rails' sums.
    for j in 0..2 {
        let l = numbers(&sim["rails"]["left"]["pair_readings_n"][j]);
        let r = numbers(&sim["rails"]["right"]["pair_readings_n"][j]);
        let both = numbers(&sim["pair_readings_n"][j]);
        for ((a, b), s) in l.iter().zip(&r).zip(&both) {
            assert!((a + b - s).abs() <= 1e-9 * s.abs(), "{a} + {b} vs {s}");
        }
    }

    let est = post_ok(
        &svc,
        "/v1/estimates",
        json!({"calibration_id": cal, "simulation_id": sim["id"], "site_id": site}),
        StatusCode::CREATED,
    )
    .await;
    for (j, axle) in est["axles"].as_array().expect("axles").iter().enumerate() {
        let (ql, qr) = (loads[2 * j], loads[2 * j + 1]);
        for (side, q) in [("left", ql), ("right", qr)] {
            let w = &axle["wheels"][side];
            let (lo, hi) = (w["min_n"].as_f64().unwrap(), w["max_n"].as_f64().unwrap());
            assert!(
                lo <= q && q <= hi,
                "axle {j} {side}: [{lo}, {hi}] misses {q}: {est}"
            );
        }
        let d = &axle["side_to_side"];
        let (lo, hi) = (d["min_n"].as_f64().unwrap(), d["max_n"].as_f64().unwrap());
        assert!(
            lo <= ql - qr && ql - qr <= hi,
            "axle {j}: ΔQ [{lo}, {hi}] misses {}",
            ql - qr
        );
        let ratio = d["ratio"].as_f64().unwrap();
        assert!((ratio - 0.12).abs() < 0.06, "axle {j}: ratio {ratio}");
    }
    let stored = svc
        .get(&format!("/v1/estimates/{}", est["id"].as_str().unwrap()))
        .await;
    assert_eq!(stored.0, StatusCode::OK);
    assert_eq!(stored.1, est);

    // A catalogue vehicle without roll data cannot run at a two-rail site: refused naming it.
    let mut def = serde_json::to_value(wagon.def()).expect("json");
    def["name"] = json!("no-roll-wagon");
    def["bodies"][0]
        .as_object_mut()
        .expect("body")
        .remove("roll_inertia_kg_m2");
    let veh = post_ok(&svc, "/v1/vehicles", def, StatusCode::CREATED).await;
    let (s, _, b) = svc
        .post(
            "/v1/simulations",
            json!({"site_id": site, "vehicle": veh["id"], "speed_mps": 20.0,
                "profile": {"track_class": 7, "seed": 5}}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");
    assert!(
        b["field"]
            .as_str()
            .is_some_and(|f| f.ends_with("roll_inertia_kg_m2")),
        "{b}"
    );
    // An imbalance limit that is not a ratio above 1.
    let (s, _, b) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": cal, "simulation_id": sim["id"],
                "wheel_load_ratio_limit": 0.8}),
        )
        .await;
    assert!(s.is_client_error(), "{s} {b}");
    assert_eq!(b["field"], "wheel_load_ratio_limit", "{b}");
    svc.stop().await;
}
