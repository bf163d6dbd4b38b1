//! The REST service end to end, in-process: the router driven with `tower::ServiceExt::oneshot`
//! over a real SQLite file in a temp dir, with real workers running the calibrations.

// Without the `test-hooks` feature the tests that need a hook are left out, and with them some
// of the helpers only they use.
#![cfg_attr(not(feature = "test-hooks"), allow(dead_code, unused_imports))]

use crate::common;

use std::time::Duration;

use axum::body::Body;
use axum::http::{Method, Request, StatusCode, header};
use common::svc::Svc;
use railwim::service::openapi_json;
use serde_json::{Value, json};
use tower::ServiceExt;

fn calibration(seed: u64, profiles: u32) -> Value {
    json!({"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40.0, "profiles": profiles, "seed": seed})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn walk_through_calibrate_simulate_estimate() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(2, 0).await;

    let (s, h, acc) = svc.post("/v1/calibrations", calibration(1, 50)).await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let id = acc["id"].as_str().expect("id").to_string();
    assert_eq!(acc["status"], "queued");
    assert_eq!(
        h[header::LOCATION],
        format!("/v1/calibrations/{id}").as_str()
    );

    let job = svc.wait_for(&id, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["progress"], json!({"done": 50, "total": 50}));
    let result = &job["result"];
    for f in [
        "method",
        "vehicle",
        "speed_mps",
        "track_class",
        "profiles",
        "unsprung_mass_kg",
        "static_n",
    ] {
        assert!(!result[f].is_null(), "result lacks {f}: {result}");
    }
    for f in ["mean_n", "std_n", "p_dyn_n", "samples_n"] {
        assert!(result[f].is_array(), "result lacks {f}");
    }
    assert_eq!(result["samples_n"][0].as_array().map(Vec::len), Some(50));
    assert_eq!(
        job["request"]["method"], "vehicle",
        "defaults are filled in"
    );

    // The same request again, with a default spelt out, is the same job.
    let (s, _, again) = svc
        .post(
            "/v1/calibrations",
            json!({"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": 50, "seed": 1,
                   "method": "vehicle", "site": {"pairs": 6}}),
        )
        .await;
    assert_eq!(s, StatusCode::OK, "{again}");
    assert_eq!(again["id"], id.as_str());
    assert_eq!(again["status"], "succeeded");

    let (s, h, sim) = svc
        .post(
            "/v1/simulations",
            json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profile": {"track_class": 7, "seed": 3}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{sim}");
    let sim_id = sim["id"].as_str().expect("sim id").to_string();
    assert_eq!(
        h[header::LOCATION],
        format!("/v1/simulations/{sim_id}").as_str()
    );
    for f in [
        "speed_mps",
        "vehicle",
        "unsprung_mass_kg",
        "static_axle_loads_n",
        "contact_force",
        "pair_readings_n",
        "signals",
    ] {
        assert!(!sim[f].is_null(), "simulation lacks {f}");
    }
    let (s, stored) = svc.get(&format!("/v1/simulations/{sim_id}")).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(stored, sim);

    // The passage posted as it came back (a `simulate` output).
    let mut passage = sim.clone();
    if let Some(o) = passage.as_object_mut() {
        o.remove("id");
    }
    let (s, h, est) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": id, "passage": passage, "confidence": 0.9, "line_category": "C"}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{est}");
    let est_id = est["id"].as_str().expect("estimate id").to_string();
    assert_eq!(
        h[header::LOCATION],
        format!("/v1/estimates/{est_id}").as_str()
    );
    assert_eq!(est["confidence"], 0.9);
    let axles = est["axles"].as_array().expect("axles");
    assert_eq!(axles.len(), 4);
    for a in axles {
        let (lo, mid, hi) = (
            a["min_n"].as_f64().unwrap(),
            a["estimate_n"].as_f64().unwrap(),
            a["max_n"].as_f64().unwrap(),
        );
        assert!(lo < mid && mid < hi, "{a}");
        // The Alfa Pendular's axles are 130 kN: a class-7 passage estimates within a few %.
        assert!((mid - 130_000.0).abs() < 6_000.0, "{a}");
    }
    assert!(est["vehicle"]["estimate_n"].as_f64().is_some());

    // By simulation id: the same readings, the same estimate.
    let (s, _, est2) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": id, "simulation_id": sim_id, "confidence": 0.9, "line_category": "C"}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{est2}");
    assert_eq!(est2["axles"], est["axles"]);

    // Stored exactly as returned, byte for byte.
    let (s, _, bytes) = svc
        .raw(
            Request::get(format!("/v1/estimates/{est_id}"))
                .body(Body::empty())
                .unwrap(),
        )
        .await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(serde_json::from_slice::<Value>(&bytes).unwrap(), est);
    let (s, list) = svc.get("/v1/estimates?limit=1").await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(list["items"][0], est);
    let cursor = list["next_cursor"].as_str().expect("a second page");
    let (_, page2) = svc
        .get(&format!("/v1/estimates?limit=1&cursor={cursor}"))
        .await;
    assert_eq!(page2["items"][0], est2);
    assert!(page2.get("next_cursor").is_none());

    // A full EN 15528 class, as a train takes it: the axles are checked against its letter, and
    // the mass per metre a single vehicle cannot know is said to be unchecked.
    let (s, _, est3) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": id, "simulation_id": sim_id, "confidence": 0.9, "line_category": "D4"}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{est3}");
    for (a, b) in est3["axles"]
        .as_array()
        .unwrap()
        .iter()
        .zip(est2["axles"].as_array().unwrap())
    {
        assert_eq!(a["limit"]["category"], "D", "{a}");
        assert_eq!(a["estimate_n"], b["estimate_n"]);
    }
    let unchecked: Vec<&Value> = est3["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| w["code"] == "length_over_buffers_unknown")
        .collect();
    assert_eq!(unchecked.len(), 1, "{}", est3["warnings"]);
    assert!(
        !est2["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w["code"] == "length_over_buffers_unknown"),
        "a class without the digit has nothing unchecked"
    );

    // Deleted, an estimate is gone. The simulation it was weighed from can go too: the estimates
    // made from it stay as they were returned.
    let est3_id = est3["id"].as_str().expect("id");
    assert_eq!(
        svc.delete(&format!("/v1/estimates/{est3_id}")).await.0,
        StatusCode::NO_CONTENT
    );
    assert_eq!(
        svc.get(&format!("/v1/estimates/{est3_id}")).await.0,
        StatusCode::NOT_FOUND
    );
    assert_eq!(
        svc.delete(&format!("/v1/simulations/{sim_id}")).await.0,
        StatusCode::NO_CONTENT
    );
    let est2_id = est2["id"].as_str().expect("id");
    assert_eq!(
        svc.get(&format!("/v1/estimates/{est2_id}")).await,
        (StatusCode::OK, est2.clone())
    );
    let (s, _, gone) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": id, "simulation_id": sim_id}),
        )
        .await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{gone}");

    let (s, list) = svc.get("/v1/calibrations").await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(list["items"].as_array().map(Vec::len), Some(1));
    assert!(
        list["items"][0].get("result").is_none(),
        "lists leave results out"
    );

    let (s, health) = svc.get("/health").await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(health["status"], "ok");
    assert_eq!(health["queue"], json!({"queued": 0, "running": 0}));
    svc.stop().await;
}

#[cfg(feature = "test-hooks")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn twenty_concurrent_identical_submissions_make_one_job() {
    if common::pg::skipped() {
        return;
    }
    // Slow profiles keep the job live while the submissions race.
    let svc = Svc::start(1, 5).await;
    let mut tasks = Vec::new();
    for _ in 0..20 {
        let router = svc.router.clone();
        tasks.push(tokio::spawn(async move {
            let req = Request::post("/v1/calibrations")
                .header(header::CONTENT_TYPE, "application/json")
                .body(Body::from(calibration(7, 20).to_string()))
                .unwrap();
            let res = router.oneshot(req).await.unwrap();
            let status = res.status();
            let body = axum::body::to_bytes(res.into_body(), usize::MAX)
                .await
                .unwrap();
            (status, serde_json::from_slice::<Value>(&body).unwrap())
        }));
    }
    let mut ids = std::collections::BTreeSet::new();
    let (mut created, mut existing) = (0, 0);
    for t in tasks {
        let (status, body) = t.await.unwrap();
        match status {
            StatusCode::ACCEPTED => created += 1,
            StatusCode::OK => existing += 1,
            other => panic!("unexpected {other}: {body}"),
        }
        ids.insert(body["id"].as_str().unwrap().to_string());
    }
    assert_eq!((created, existing), (1, 19));
    assert_eq!(ids.len(), 1, "{ids:?}");
    let (_, list) = svc.get("/v1/calibrations?limit=500").await;
    assert_eq!(list["items"].as_array().map(Vec::len), Some(1), "{list}");
    svc.stop().await;
}

#[cfg(feature = "test-hooks")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancellation_of_running_and_queued_jobs() {
    if common::pg::skipped() {
        return;
    }
    // One worker, 40 ms per profile per rayon thread: a 200-profile job runs for seconds.
    let svc = Svc::start(1, 40).await;
    let (_, _, a) = svc.post("/v1/calibrations", calibration(11, 200)).await;
    let (_, _, b) = svc.post("/v1/calibrations", calibration(12, 200)).await;
    let (a, b) = (
        a["id"].as_str().unwrap().to_string(),
        b["id"].as_str().unwrap().to_string(),
    );

    // a runs, b waits behind it.
    let mut stall = common::Stall::default();
    loop {
        let (_, job) = svc.get(&format!("/v1/calibrations/{a}")).await;
        if job["status"] == "running" && job["progress"]["done"].as_i64().unwrap_or(0) > 0 {
            break;
        }
        stall.watch(common::job_state(&job), "the job");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (_, jb) = svc.get(&format!("/v1/calibrations/{b}")).await;
    assert_eq!(jb["status"], "queued");

    // Cancel the queued one: it never starts.
    let (s, _, cb) = svc
        .call(Method::DELETE, &format!("/v1/calibrations/{b}"), None)
        .await;
    assert_eq!(s, StatusCode::OK, "{cb}");
    assert_eq!(cb["status"], "cancelled");
    // Cancel the running one: it stops at its next profile and its worker moves on.
    let (s, _, ca) = svc
        .call(Method::DELETE, &format!("/v1/calibrations/{a}"), None)
        .await;
    assert_eq!(s, StatusCode::OK, "{ca}");
    assert_eq!(ca["status"], "cancelled");
    // Again: still cancelled, not an error.
    let (s, _, again) = svc
        .call(Method::DELETE, &format!("/v1/calibrations/{a}"), None)
        .await;
    assert_eq!(
        (s, again["status"].as_str()),
        (StatusCode::OK, Some("cancelled"))
    );

    // The worker is free again: a small job (one profile, the least docs/interface.md allows) runs to
    // the end.
    let (_, _, c) = svc.post("/v1/calibrations", calibration(13, 1)).await;
    let c = c["id"].as_str().unwrap().to_string();
    let jc = svc.wait_for(&c, &["succeeded", "failed"]).await;
    assert_eq!(jc["status"], "succeeded", "{jc}");
    let (_, ja) = svc.get(&format!("/v1/calibrations/{a}")).await;
    assert_eq!(
        ja["status"], "cancelled",
        "a cancelled job is never overwritten by its late result"
    );
    assert!(ja["progress"]["done"].as_i64().unwrap() < 200, "{ja}");
    assert!(ja.get("result").is_none());
    let (_, jb) = svc.get(&format!("/v1/calibrations/{b}")).await;
    assert_eq!(jb["status"], "cancelled");
    assert!(
        jb.get("started_at").is_none(),
        "the queued job never started: {jb}"
    );

    // A finished job cannot be cancelled.
    let (s, _, p) = svc
        .call(Method::DELETE, &format!("/v1/calibrations/{c}"), None)
        .await;
    assert_eq!(s, StatusCode::CONFLICT, "{p}");
    // An estimate against a cancelled calibration is a conflict too.
    let (s, _, p) = svc
        .post("/v1/estimates", json!({"calibration_id": a, "passage": {"speed_mps": 40.0, "pair_readings_n": [[1.3e5, 1.3e5]]}}))
        .await;
    assert_eq!(s, StatusCode::CONFLICT, "{p}");
    // Submitting a cancelled request again makes a new job.
    let (s, _, again) = svc.post("/v1/calibrations", calibration(12, 200)).await;
    assert_eq!(s, StatusCode::ACCEPTED, "{again}");
    assert_ne!(again["id"], b.as_str());
    svc.call(
        Method::DELETE,
        &format!("/v1/calibrations/{}", again["id"].as_str().unwrap()),
        None,
    )
    .await;
    svc.stop().await;
}

/// One bad request and what must come back.
struct Bad {
    method: Method,
    uri: &'static str,
    content_type: Option<&'static str>,
    body: String,
    status: u16,
    field: Option<&'static str>,
}

fn bad(uri: &'static str, body: &str, status: u16, field: Option<&'static str>) -> Bad {
    Bad {
        method: Method::POST,
        uri,
        content_type: Some("application/json"),
        body: body.to_string(),
        status,
        field,
    }
}

#[cfg(feature = "test-hooks")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_inputs_are_problem_json_4xx_never_500() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 40).await;
    // A calibration that stays queued or running for the whole test (cancelled at the end).
    let (_, _, slow) = svc.post("/v1/calibrations", calibration(99, 2000)).await;
    let slow_id = slow["id"].as_str().unwrap().to_string();
    let c = "/v1/calibrations";
    let readings = r#""passage": {"speed_mps": 40, "pair_readings_n": [[130000, 130000]]}"#;
    let estimate_unfinished = format!(r#"{{"calibration_id": "{slow_id}", {readings}}}"#);
    let cases = vec![
        // Malformed JSON.
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7"#,
            400,
            None,
        ),
        bad(c, r#"{"vehicle": "alfa-pendular",, }"#, 400, None),
        bad(c, "", 400, None),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40} trailing"#,
            400,
            None,
        ),
        // Non-finite numbers cannot be written in JSON: NaN, Infinity and overflowing literals.
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": NaN}"#,
            400,
            Some("speed_mps"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": Infinity}"#,
            400,
            Some("speed_mps"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 1e999}"#,
            400,
            Some("speed_mps"),
        ),
        // Wrong types, missing and unknown fields.
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": "seven", "speed_mps": 40}"#,
            422,
            Some("track_class"),
        ),
        bad(
            c,
            r#"{"vehicle": 5, "track_class": 7, "speed_mps": 40}"#,
            422,
            Some("vehicle"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "speed_mps": 40}"#,
            422,
            Some("track_class"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profile": 50}"#,
            422,
            Some("profile"),
        ),
        bad(c, r#"[1, 2, 3]"#, 422, None),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "track": {"rail": {"inertia_m4": "big"}}}"#,
            422,
            Some("track.rail.inertia_m4"),
        ),
        // Out of range.
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 9, "speed_mps": 40}"#,
            422,
            Some("track_class"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 0, "speed_mps": 40}"#,
            422,
            Some("track_class"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 300, "speed_mps": 40}"#,
            422,
            Some("track_class"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": -5}"#,
            422,
            Some("speed_mps"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 0}"#,
            422,
            Some("speed_mps"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 1e6}"#,
            422,
            Some("speed_mps"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": 0}"#,
            422,
            Some("profiles"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": 10001}"#,
            422,
            Some("profiles"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "profiles": -1}"#,
            422,
            Some("profiles"),
        ),
        // Positive but so slow that the model is singular: refused now, not a failed job later.
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 5e-324}"#,
            422,
            None,
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "seed": 9007199254740992}"#,
            422,
            Some("seed"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "seed": -1}"#,
            422,
            Some("seed"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "method": "magic"}"#,
            422,
            Some("method"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "method": "vehicle", "axle_loads_n": [1, 2]}"#,
            422,
            Some("axle_loads_n"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "axle_loads_n": [1e5, -1, 1e5, 1e5]}"#,
            422,
            Some("axle_loads_n[1]"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "track": {"rail": {"inertia_m4": -1}}}"#,
            422,
            Some("track.rail.inertia_m4"),
        ),
        bad(
            c,
            r#"{"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40, "site": {"pairs": 0}}"#,
            422,
            Some("site.pairs"),
        ),
        bad(
            c,
            r#"{"vehicle": "no-such-train", "track_class": 7, "speed_mps": 40}"#,
            422,
            Some("vehicle"),
        ),
        // Simulations.
        bad(
            "/v1/simulations",
            r#"{"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"track_class": 12}}"#,
            422,
            Some("profile.track_class"),
        ),
        bad(
            "/v1/simulations",
            r#"{"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"oops": 1}}"#,
            422,
            Some("profile"),
        ),
        bad(
            "/v1/simulations",
            r#"{"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"track_class": 7}, "sample_rate_hz": 1}"#,
            422,
            Some("sample_rate_hz"),
        ),
        bad(
            "/v1/simulations",
            r#"{"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"track_class": 7}, "noise_n": -1}"#,
            422,
            Some("noise_n"),
        ),
        bad(
            "/v1/simulations",
            r#"{"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"track_class": 7}, "wheel_loads_n": [1, 2]}"#,
            422,
            Some("wheel_loads_n"),
        ),
        bad(
            "/v1/simulations",
            r#"{"vehicle": "alfa-pendular", "speed_mps": 40, "profile": {"harmonics": [{"wavelength_m": 0, "amplitude_m": 0.001}]}}"#,
            422,
            Some("profile.harmonics[0].wavelength_m"),
        ),
        // Vehicles.
        bad(
            "/v1/vehicles",
            r#"{"name": "x", "axles": []}"#,
            422,
            Some("axles"),
        ),
        bad(
            "/v1/vehicles",
            r#"{"name": "x", "axles": [{"x_m": 0, "unsprung_mass_kg": -1, "static_load_n": 1e5}]}"#,
            422,
            None,
        ),
        bad(
            "/v1/vehicles",
            r#"{"name": "x", "wheels": 4, "axles": []}"#,
            422,
            Some("wheels"),
        ),
        // Estimates: unknown calibration, unfinished calibration, bad options and passages.
        bad(
            "/v1/estimates",
            &format!(r#"{{"calibration_id": "cal_nope", {readings}}}"#),
            404,
            None,
        ),
        bad(
            "/v1/estimates",
            &estimate_unfinished,
            409,
            Some("calibration_id"),
        ),
        bad(
            "/v1/estimates",
            &format!(r#"{{"calibration_id": "{slow_id}"}}"#),
            422,
            Some("passage"),
        ),
        bad(
            "/v1/estimates",
            &format!(r#"{{"calibration_id": "{slow_id}", "simulation_id": "sim_nope"}}"#),
            404,
            None,
        ),
        bad(
            "/v1/estimates",
            &format!(r#"{{"calibration_id": "{slow_id}", "passage": {{"speed_mps": 40}}}}"#),
            422,
            Some("passage"),
        ),
        bad(
            "/v1/estimates",
            &format!(r#"{{"calibration_id": "{slow_id}", {readings}, "estimator": "guess"}}"#),
            422,
            Some("estimator"),
        ),
        bad(
            "/v1/estimates",
            &format!(r#"{{"calibration_id": "{slow_id}", {readings}, "line_category": "Z"}}"#),
            422,
            Some("line_category"),
        ),
        // Wrong content type, and none.
        Bad {
            content_type: Some("text/plain"),
            ..bad(c, &calibration(1, 50).to_string(), 415, None)
        },
        Bad {
            content_type: None,
            ..bad(c, &calibration(1, 50).to_string(), 415, None)
        },
        // Unknown ids and routes, a method a route does not have.
        Bad {
            method: Method::GET,
            ..bad("/v1/calibrations/cal_nope", "", 404, None)
        },
        Bad {
            method: Method::DELETE,
            ..bad("/v1/calibrations/cal_nope", "", 404, None)
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/vehicles/veh_nope", "", 404, None)
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/estimates/est_nope", "", 404, None)
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/simulations/sim_nope", "", 404, None)
        },
        Bad {
            method: Method::GET,
            ..bad("/v2/anything", "", 404, None)
        },
        // axum's own rejection (a path parameter that is not UTF-8) is problem+json too.
        Bad {
            method: Method::GET,
            ..bad("/v1/calibrations/%FF", "", 400, None)
        },
        Bad {
            method: Method::PUT,
            ..bad("/v1/calibrations", "{}", 405, None)
        },
        // Paging.
        Bad {
            method: Method::GET,
            ..bad("/v1/calibrations?limit=0", "", 400, Some("limit"))
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/calibrations?limit=501", "", 400, Some("limit"))
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/estimates?limit=ten", "", 400, Some("limit"))
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/vehicles?limit=-1", "", 400, Some("limit"))
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/vehicles?limit=2.5", "", 400, Some("limit"))
        },
        Bad {
            method: Method::GET,
            ..bad("/v1/estimates?cursor=12", "", 400, Some("cursor"))
        },
    ];
    let mut failures = Vec::new();
    for case in &cases {
        let mut req = Request::builder().method(case.method.clone()).uri(case.uri);
        if let Some(ct) = case.content_type {
            req = req.header(header::CONTENT_TYPE, ct);
        }
        let (status, headers, body) = svc
            .raw(req.body(Body::from(case.body.clone())).unwrap())
            .await;
        let problem: Value = serde_json::from_slice(&body).unwrap_or(Value::Null);
        let ok = status.as_u16() == case.status
            && headers.get(header::CONTENT_TYPE).map(|v| v.as_bytes())
                == Some(b"application/problem+json")
            && problem["status"] == case.status
            && problem["type"]
                .as_str()
                .is_some_and(|t| t.starts_with("urn:railwim:problem:"))
            && problem["title"].is_string()
            && problem["detail"].is_string()
            && case.field.is_none_or(|f| problem["field"] == f);
        if !ok {
            failures.push(format!(
                "{} {} {:?} → {status} {problem}",
                case.method, case.uri, case.body
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );

    // Oversized bodies: judged from Content-Length before reading (the body here is tiny) …
    let req = Request::post(c)
        .header(header::CONTENT_TYPE, "application/json")
        .header(header::CONTENT_LENGTH, (16 * 1024 * 1024 + 1).to_string())
        .body(Body::from("{}"))
        .unwrap();
    let (status, headers, _) = svc.raw(req).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(headers[header::CONTENT_TYPE], "application/problem+json");
    // … and, without a Content-Length (chunked), by counting.
    let huge = vec![b' '; 16 * 1024 * 1024 + 1];
    let req = Request::post(c)
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(huge))
        .unwrap();
    let (status, _, _) = svc.raw(req).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);

    // Nothing above was stored: one job (the slow one), no vehicles beyond the presets.
    let (_, list) = svc.get("/v1/calibrations").await;
    assert_eq!(list["items"].as_array().map(Vec::len), Some(1), "{list}");
    let (_, vehicles) = svc.get("/v1/vehicles").await;
    assert_eq!(vehicles["items"].as_array().map(Vec::len), Some(3));
    svc.call(Method::DELETE, &format!("/v1/calibrations/{slow_id}"), None)
        .await;
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn catalogue_and_paging() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let (s, classes) = svc.get("/v1/track-classes").await;
    assert_eq!(s, StatusCode::OK);
    let items = classes["items"].as_array().expect("items");
    assert_eq!(items.len(), 8);
    assert_eq!(items[0]["a_m3_per_rad"], 660.079);
    assert_eq!(items[7]["std_m"], 0.0);
    let stds: Vec<f64> = items.iter().map(|c| c["std_m"].as_f64().unwrap()).collect();
    assert!(
        stds.windows(2).all(|w| w[0] > w[1]),
        "rougher classes have larger σ: {stds:?}"
    );

    let mut posted = Vec::new();
    for i in 0..4 {
        let mut def = json!({"name": format!("wheelset-{i}"),
                         "axles": [{"x_m": 0.0, "unsprung_mass_kg": 1500.0 + f64::from(i), "static_load_n": 150000.0}]});
        if i == 3 {
            def["length_over_buffers_m"] = json!(3.5);
        }
        let (s, h, v) = svc.post("/v1/vehicles", def).await;
        assert_eq!(s, StatusCode::CREATED, "{v}");
        // Everything the definition gave is read back, its length over buffers included.
        assert_eq!(
            v.get("length_over_buffers_m"),
            (i == 3).then(|| json!(3.5)).as_ref(),
            "{v}"
        );
        let id = v["id"].as_str().unwrap().to_string();
        assert_eq!(h[header::LOCATION], format!("/v1/vehicles/{id}").as_str());
        assert_eq!(v["preset"], false);
        let (s, got) = svc.get(&format!("/v1/vehicles/{id}")).await;
        assert_eq!((s, &got), (StatusCode::OK, &v));
        posted.push(id);
    }
    let (s, preset) = svc.get("/v1/vehicles/freight-wagon").await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(preset["preset"], true);

    // Pages of 2 walk the whole catalogue once: presets, then user vehicles in posting order.
    let mut seen = Vec::new();
    let mut uri = "/v1/vehicles?limit=2&cursor=".to_string();
    loop {
        let (s, page) = svc.get(&uri).await;
        assert_eq!(s, StatusCode::OK, "{page}");
        let items = page["items"].as_array().unwrap();
        assert!(items.len() <= 2);
        seen.extend(items.iter().map(|v| v["id"].as_str().unwrap().to_string()));
        match page["next_cursor"].as_str() {
            Some(c) => uri = format!("/v1/vehicles?limit=2&cursor={c}"),
            None => break,
        }
    }
    let mut expected: Vec<String> = ["alfa-pendular", "freight-wagon", "moving-mass"]
        .map(String::from)
        .to_vec();
    expected.extend(posted.iter().cloned());
    assert_eq!(seen, expected);

    // A user vehicle runs a calibration by its id.
    let (s, _, acc) = svc
        .post(
            "/v1/calibrations",
            json!({"vehicle": posted[0], "track_class": 5, "speed_mps": 30.0, "profiles": 10, "method": "vehicle"}),
        )
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let job = svc
        .wait_for(acc["id"].as_str().unwrap(), &["succeeded", "failed"])
        .await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["result"]["unsprung_mass_kg"], json!([1500.0]));
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_document_is_committed_served_and_browsable_offline() {
    if common::pg::skipped() {
        return;
    }
    let committed =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json"))
            .expect("openapi/openapi.json is committed");
    let current = openapi_json();
    assert!(
        committed == current,
        "openapi/openapi.json drifted from the code: regenerate it with `cargo run -- openapi > openapi/openapi.json`"
    );
    let doc: Value = serde_json::from_str(&current).expect("valid JSON");
    assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"));
    assert_eq!(
        doc["info"]["license"]["identifier"],
        env!("CARGO_PKG_LICENSE")
    );
    assert!(
        doc["info"]["description"]
            .as_str()
            .unwrap()
            .starts_with(env!("CARGO_PKG_DESCRIPTION"))
    );
    let paths = doc["paths"].as_object().unwrap();
    for (path, methods) in [
        ("/health", &["get"][..]),
        ("/v1/track-classes", &["get"]),
        ("/v1/vehicles", &["get", "post"]),
        ("/v1/vehicles/{id}", &["get"]),
        ("/v1/calibrations", &["get", "post"]),
        ("/v1/calibrations/{id}", &["get", "delete"]),
        ("/v1/simulations", &["post"]),
        ("/v1/estimates", &["get", "post"]),
        ("/v1/estimates/{id}", &["get"]),
    ] {
        for m in methods {
            let op = &paths[path][*m];
            assert!(op.is_object(), "{m} {path} is not documented");
            let responses = op["responses"].as_object().unwrap();
            for (code, r) in responses {
                if code.starts_with('4') || code.starts_with('5') {
                    let c = &r["content"]["application/problem+json"];
                    assert!(
                        c["example"].is_object(),
                        "{m} {path} {code} has no problem example"
                    );
                }
            }
            if *m == "post" {
                for code in ["400", "413", "415", "422"] {
                    assert!(
                        responses.contains_key(code),
                        "{m} {path} does not document {code}"
                    );
                }
            }
        }
    }
    // Every schema property and request body example is there for clients to generate from.
    let schemas = doc["components"]["schemas"].as_object().unwrap();
    for s in [
        "Problem",
        "CalibrationRequest",
        "CalibrationJob",
        "Calibration",
        "Passage",
        "Estimate",
        "StoredEstimate",
    ] {
        assert!(schemas.contains_key(s), "schema {s} missing");
    }

    let svc = Svc::start(1, 0).await;
    let (s, _, served) = svc
        .raw(Request::get("/openapi.json").body(Body::empty()).unwrap())
        .await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(String::from_utf8(served).unwrap(), current);
    // Swagger UI and its scripts come from the binary, not a CDN.
    let (s, _, page) = svc
        .raw(Request::get("/docs/").body(Body::empty()).unwrap())
        .await;
    assert_eq!(s, StatusCode::OK);
    let page = String::from_utf8(page).unwrap();
    assert!(
        page.contains("swagger-ui-bundle.js") && !page.contains("https://"),
        "{page}"
    );
    let (s, _, js) = svc
        .raw(
            Request::get("/docs/swagger-ui-bundle.js")
                .body(Body::empty())
                .unwrap(),
        )
        .await;
    assert_eq!(s, StatusCode::OK);
    assert!(js.len() > 100_000);
    let (s, _, init) = svc
        .raw(
            Request::get("/docs/swagger-initializer.js")
                .body(Body::empty())
                .unwrap(),
        )
        .await;
    assert_eq!(s, StatusCode::OK);
    assert!(String::from_utf8(init).unwrap().contains("/openapi.json"));
    svc.stop().await;
}
