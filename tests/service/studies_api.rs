//! The engineering studies as service jobs (`/v1/studies`), in-process over a real SQLite file
//! with real workers: a study runs to success with its progress counted in its steps and its
//! report the library's own for the same spec (the second method: the library called directly);
//! the same request is the same job; a running or queued study cancels; bad input is a 422 naming
//! the field and stores nothing; calibrations and studies are apart in their lists and by id; and
//! the real binary killed mid-study finishes it after a restart. `pg::studies_api` (tests/service/pg/) runs the
//! same tests on PostgreSQL (tests/common/pg.rs).

// Without the `test-hooks` feature the tests that need a hook are left out, and with them some
// of the helpers only they use.
#![cfg_attr(not(feature = "test-hooks"), allow(dead_code, unused_imports))]

use crate::common;

use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{Method, Request, StatusCode, header};
use common::svc::Svc;
use railwim::wim::no_progress;
use railwim::wim::study::{StudyReport, StudyRequest};
use serde_json::{Value, json};

/// A small sensitivity study: 2 speeds × 2 classes × 1 train × 2 contact levels × 1 railpad = 8
/// cells, two passage set-ups.
fn small_sensitivity(seed: u64) -> Value {
    json!({"kind": "sensitivity", "speeds_mps": [20.0, 40.0], "track_classes": [4, 7],
           "trains": ["alfa-pendular"], "contact": ["est", "din+"],
           "railpad_stiffness_kn_per_mm": [100.0], "railpad_damping_kns_per_m": [20.0],
           "profiles": 1, "seed": seed})
}

/// A small layout study: the freight wagon on class 6 at 15 m/s, layouts of up to 4 pairs in 12
/// cribs, 8 calibration and 16 held-out profiles.
fn small_layout(seed: u64) -> Value {
    json!({"kind": "layout", "vehicle": "freight-wagon", "track_class": 6, "speeds_mps": [15.0],
           "max_pairs": 4, "max_cribs": 12, "profiles": 8, "trials": 16, "seed": seed})
}

/// What the library computes for a request body, as the JSON a job stores.
fn library_report(body: &Value) -> Value {
    let request: StudyRequest = serde_json::from_value(body.clone()).expect("a study request");
    let report: StudyReport = request.run(&no_progress).expect("the library runs it");
    serde_json::to_value(report).expect("JSON")
}

async fn wait_for_study(svc: &Svc, id: &str, states: &[&str]) -> Value {
    let mut stall = common::Stall::default();
    loop {
        let (s, job) = svc.get(&format!("/v1/studies/{id}")).await;
        assert_eq!(s, StatusCode::OK, "{job}");
        if states.contains(&job["status"].as_str().unwrap_or("")) {
            return job;
        }
        stall.watch(common::job_state(&job), &format!("study {id}"));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Posts a study that must be accepted; its id.
async fn submit(svc: &Svc, body: Value) -> String {
    let (s, h, acc) = svc.post("/v1/studies", body).await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let id = acc["id"].as_str().expect("id").to_string();
    assert!(id.starts_with("std_"), "{id}");
    assert_eq!(acc["status"], "queued");
    assert_eq!(h[header::LOCATION], format!("/v1/studies/{id}").as_str());
    id
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sensitivity_study_runs_as_a_job_and_reports_what_the_library_does() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let body = small_sensitivity(3);
    let id = submit(&svc, body.clone()).await;
    let job = wait_for_study(&svc, &id, &["succeeded", "failed", "cancelled"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    // Progress counts the study's cells: 2 × 2 × 1 × 2 × 1 × 1.
    assert_eq!(job["progress"], json!({"done": 8, "total": 8}));
    assert_eq!(job["attempts"], 1);
    assert_eq!(job["request"]["kind"], "sensitivity");
    // The second method: the library run on the same spec, byte for byte the same report.
    let expected = library_report(&body);
    assert_eq!(job["result"], expected);
    assert_eq!(job["result"]["kind"], "sensitivity");
    assert_eq!(job["result"]["rows"].as_array().map(Vec::len), Some(8));

    // The same request again, with defaults spelt out and numbers written otherwise, is the same
    // job: 200, not a second run.
    let mut again = body.clone();
    again["speeds_mps"] = json!([20, 40]);
    again["track"] = json!({});
    let (s, h, acc) = svc.post("/v1/studies", again).await;
    assert_eq!(s, StatusCode::OK, "{acc}");
    assert_eq!(acc["id"], id.as_str());
    assert_eq!(acc["status"], "succeeded");
    assert_eq!(h[header::LOCATION], format!("/v1/studies/{id}").as_str());
    // Another seed is another study.
    let other = submit(&svc, small_sensitivity(4)).await;
    assert_ne!(other, id);
    let j = wait_for_study(&svc, &other, &["succeeded", "failed"]).await;
    assert_eq!(j["status"], "succeeded", "{j}");
    assert_ne!(j["result"]["rows"], job["result"]["rows"]);

    // The list pages like the others, without reports, in submission order.
    let (s, page) = svc.get("/v1/studies?limit=1").await;
    assert_eq!(s, StatusCode::OK, "{page}");
    assert_eq!(page["items"].as_array().map(Vec::len), Some(1));
    assert_eq!(page["items"][0]["id"], id.as_str());
    assert!(page["items"][0].get("result").is_none());
    let cursor = page["next_cursor"].as_str().expect("a second page");
    let (_, page2) = svc
        .get(&format!("/v1/studies?limit=1&cursor={cursor}"))
        .await;
    assert_eq!(page2["items"][0]["id"], other.as_str());
    assert!(page2.get("next_cursor").is_none(), "{page2}");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_layout_study_runs_as_a_job_and_reports_what_the_library_does() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let body = small_layout(5);
    let id = submit(&svc, body.clone()).await;
    let job = wait_for_study(&svc, &id, &["succeeded", "failed", "cancelled"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["request"]["kind"], "layout");
    // Defaults are filled in the stored request.
    assert_eq!(job["request"]["target_half_width_rel"], 0.02);
    assert_eq!(job["request"]["confidence"], 0.95);
    // Progress counts passages and layouts: 1 speed × 1 gap × (8 + 16 + the candidate layouts).
    let request: StudyRequest = serde_json::from_value(body.clone()).expect("a study request");
    let steps = request.steps();
    let layouts = job["result"]["layouts"].as_array().map_or(0, Vec::len);
    assert!(layouts > 4, "{layouts} layouts");
    assert_eq!(steps, 8 + 16 + layouts);
    assert_eq!(job["progress"], json!({"done": steps, "total": steps}));
    // The second method: the library run on the same spec, the same report.
    assert_eq!(job["result"], library_report(&body));
    assert_eq!(job["result"]["kind"], "layout");
    // Every number of the report is a number (no NaN written as null) and every row is a layout
    // of the request's bounds.
    for row in job["result"]["layouts"].as_array().into_iter().flatten() {
        for key in [
            "half_width_rel",
            "predicted_half_width_rel",
            "analytic_half_width_rel",
            "coverage",
        ] {
            assert!(
                row[key].as_f64().is_some_and(f64::is_finite),
                "{key} in {row}"
            );
        }
        let cribs = row["cribs"].as_array().expect("cribs");
        assert!((1..=4).contains(&cribs.len()), "{row}");
        assert!(
            cribs.iter().all(|c| c.as_u64().is_some_and(|c| c < 12)),
            "{row}"
        );
    }
    for d in job["result"]["dynamics"].as_array().into_iter().flatten() {
        assert!(
            d["every_crib_half_width_rel"]
                .as_f64()
                .is_some_and(f64::is_finite),
            "{d}"
        );
    }
    // The same request again is the same job; a layout and a sensitivity study never share one.
    let (s, _, acc) = svc.post("/v1/studies", body.clone()).await;
    assert_eq!(
        (s, acc["id"].as_str()),
        (StatusCode::OK, Some(id.as_str())),
        "{acc}"
    );
    svc.stop().await;
}

/// A layout study of a catalogue vehicle (its `veh_…` id, as a calibration takes it) runs on the
/// catalogue's definition: the stored request holds the definition, the report is the library's
/// for that vehicle given inline (the second method), and naming the id or giving the vehicle
/// inline is the same job. An id the catalogue does not hold is a 422 naming `vehicle`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_layout_study_of_a_catalogue_vehicle_runs_on_its_definition() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    // The freight wagon's definition under a name of its own: the report names the vehicle it ran.
    let (s, entry) = svc.get("/v1/vehicles/freight-wagon").await;
    assert_eq!(s, StatusCode::OK, "{entry}");
    let mut def = entry;
    let fields = def.as_object_mut().expect("an object");
    fields.remove("id");
    fields.remove("preset");
    fields.insert("name".into(), json!("my-wagon"));
    let (s, _, posted) = svc.post("/v1/vehicles", def.clone()).await;
    assert_eq!(s, StatusCode::CREATED, "{posted}");
    let vehicle_id = posted["id"].as_str().expect("id").to_string();

    let mut by_id = small_layout(7);
    by_id["vehicle"] = json!(vehicle_id);
    let id = submit(&svc, by_id.clone()).await;
    let job = wait_for_study(&svc, &id, &["succeeded", "failed", "cancelled"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["request"]["vehicle"]["name"], "my-wagon", "{job}");
    assert_eq!(job["result"]["vehicle"], "my-wagon");
    let mut inline = small_layout(7);
    inline["vehicle"] = def;
    assert_eq!(job["result"], library_report(&inline));
    // The id again, and the same vehicle inline: the same job.
    for body in [by_id, inline] {
        let (s, _, acc) = svc.post("/v1/studies", body).await;
        assert_eq!(
            (s, acc["id"].as_str()),
            (StatusCode::OK, Some(id.as_str())),
            "{acc}"
        );
    }
    let mut unknown = small_layout(7);
    unknown["vehicle"] = json!("veh_00000000000000000000000000000000");
    let (s, _, problem) = svc.post("/v1/studies", unknown).await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{problem}");
    assert_eq!(problem["field"], "vehicle", "{problem}");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn calibrations_and_studies_are_apart() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let study = submit(&svc, small_sensitivity(5)).await;
    let (s, _, cal) = svc
        .post(
            "/v1/calibrations",
            json!({"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40.0, "profiles": 2}),
        )
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{cal}");
    let cal = cal["id"].as_str().unwrap().to_string();
    assert!(cal.starts_with("cal_"));
    let job = wait_for_study(&svc, &study, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let c = svc.wait_for(&cal, &["succeeded", "failed"]).await;
    assert_eq!(c["status"], "succeeded", "{c}");

    let ids = |list: &Value| -> Vec<String> {
        list["items"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["id"].as_str().unwrap().to_string())
            .collect()
    };
    let (_, cals) = svc.get("/v1/calibrations").await;
    assert_eq!(ids(&cals), std::slice::from_ref(&cal));
    let (_, studies) = svc.get("/v1/studies").await;
    assert_eq!(ids(&studies), std::slice::from_ref(&study));
    // Each resource knows its own ids only.
    for (uri, what) in [
        (format!("/v1/calibrations/{study}"), "calibration"),
        (format!("/v1/studies/{cal}"), "study"),
    ] {
        let (s, p) = svc.get(&uri).await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{uri}: {p}");
        assert!(p["detail"].as_str().unwrap().contains(what), "{p}");
        let (s, _, p) = svc.call(Method::DELETE, &uri, None).await;
        assert_eq!(s, StatusCode::NOT_FOUND, "DELETE {uri}: {p}");
    }
    // A study is no calibration to weigh with.
    let (s, _, p) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": study, "passage": {"speed_mps": 40.0, "pair_readings_n": [[1.3e5, 1.3e5]]}}),
        )
        .await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{p}");
    // Both kinds are in the one queue the health check counts, and it is empty now.
    let (_, health) = svc.get("/health").await;
    assert_eq!(health["queue"], json!({"queued": 0, "running": 0}));
    svc.stop().await;
}

#[cfg(feature = "test-hooks")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn studies_cancel_running_and_queued() {
    if common::pg::skipped() {
        return;
    }
    // One worker, 400 ms after each class of a set-up (3 cells): a 36-cell study runs for seconds.
    let svc = Svc::start(1, 400).await;
    let mut slow = small_sensitivity(11);
    slow["speeds_mps"] = json!([10.0, 20.0, 30.0, 40.0]);
    slow["track_classes"] = json!([2, 4, 7]);
    slow["contact"] = json!(["est", "din+", "din-"]);
    slow["trains"] = json!(["alfa-pendular"]);
    let a = submit(&svc, slow.clone()).await;
    slow["seed"] = json!(12);
    let b = submit(&svc, slow.clone()).await;

    // a runs, b waits behind it.
    let mut stall = common::Stall::default();
    loop {
        let (_, job) = svc.get(&format!("/v1/studies/{a}")).await;
        if job["status"] == "running" && job["progress"]["done"].as_i64().unwrap_or(0) > 0 {
            assert_eq!(job["progress"]["total"], 36);
            break;
        }
        stall.watch(common::job_state(&job), "the job");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (_, jb) = svc.get(&format!("/v1/studies/{b}")).await;
    assert_eq!(jb["status"], "queued");
    let (s, _, cb) = svc
        .call(Method::DELETE, &format!("/v1/studies/{b}"), None)
        .await;
    assert_eq!(
        (s, cb["status"].as_str()),
        (StatusCode::OK, Some("cancelled")),
        "{cb}"
    );
    let (s, _, ca) = svc
        .call(Method::DELETE, &format!("/v1/studies/{a}"), None)
        .await;
    assert_eq!(
        (s, ca["status"].as_str()),
        (StatusCode::OK, Some("cancelled")),
        "{ca}"
    );
    // Again: still cancelled, not an error.
    let (s, _, again) = svc
        .call(Method::DELETE, &format!("/v1/studies/{a}"), None)
        .await;
    assert_eq!(
        (s, again["status"].as_str()),
        (StatusCode::OK, Some("cancelled"))
    );

    // The worker is free again: a one-cell study runs to the end after the cancelled one stopped.
    let mut tiny = small_sensitivity(13);
    tiny["speeds_mps"] = json!([40.0]);
    tiny["track_classes"] = json!([7]);
    tiny["contact"] = json!(["est"]);
    let c = submit(&svc, tiny.clone()).await;
    let jc = wait_for_study(&svc, &c, &["succeeded", "failed"]).await;
    assert_eq!(jc["status"], "succeeded", "{jc}");
    assert_eq!(jc["result"], library_report(&tiny));
    let (_, ja) = svc.get(&format!("/v1/studies/{a}")).await;
    assert_eq!(
        ja["status"], "cancelled",
        "never overwritten by a late report: {ja}"
    );
    assert!(ja["progress"]["done"].as_i64().unwrap() < 36, "{ja}");
    assert!(ja.get("result").is_none());
    let (_, jb) = svc.get(&format!("/v1/studies/{b}")).await;
    assert!(
        jb.get("started_at").is_none(),
        "the queued study never started: {jb}"
    );

    // A finished study cannot be cancelled; a cancelled request submitted again is a new job.
    let (s, _, p) = svc
        .call(Method::DELETE, &format!("/v1/studies/{c}"), None)
        .await;
    assert_eq!(s, StatusCode::CONFLICT, "{p}");
    let (s, _, renewed) = svc.post("/v1/studies", slow).await;
    assert_eq!(s, StatusCode::ACCEPTED, "{renewed}");
    assert_ne!(renewed["id"], b.as_str());
    svc.call(
        Method::DELETE,
        &format!("/v1/studies/{}", renewed["id"].as_str().unwrap()),
        None,
    )
    .await;
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_studies_are_422s_naming_the_field_and_store_nothing() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let with = |key: &str, value: Value| {
        let mut b = small_sensitivity(0);
        b[key] = value;
        b
    };
    let layout_with = |key: &str, value: Value| {
        let mut b = small_layout(0);
        b[key] = value;
        b
    };
    let cases: Vec<(Value, u16, Option<&str>)> = vec![
        (json!({"speeds_mps": [20.0]}), 422, Some("kind")),
        (json!({"kind": "guess"}), 422, Some("kind")),
        (json!({"kind": 3}), 422, Some("kind")),
        (json!([1, 2]), 422, None),
        (
            with("speeds_mps", json!([20.0, 40.0, -5.0])),
            422,
            Some("speeds_mps[2]"),
        ),
        (
            with("speeds_mps", json!([20.0, 20.0])),
            422,
            Some("speeds_mps[1]"),
        ),
        (
            with("speeds_mps", json!([20.0, 1e4])),
            422,
            Some("speeds_mps[1]"),
        ),
        (with("speeds_mps", json!("fast")), 422, Some("speeds_mps")),
        // Above 2^53 − 1: a JavaScript client could not read it back exactly.
        (
            with("seed", json!(9_007_199_254_740_992_u64)),
            422,
            Some("seed"),
        ),
        (with("speeds_mps", json!([])), 422, Some("speeds_mps")),
        (
            with("track_classes", json!([4, 9])),
            422,
            Some("track_classes[1]"),
        ),
        (with("trains", json!(["tgv"])), 422, Some("trains[0]")),
        (with("contact", json!(["soft"])), 422, Some("contact[0]")),
        (
            with("railpad_stiffness_kn_per_mm", json!([0.0])),
            422,
            Some("railpad_stiffness_kn_per_mm[0]"),
        ),
        (
            with("railpad_damping_kns_per_m", json!([-1.0])),
            422,
            Some("railpad_damping_kns_per_m[0]"),
        ),
        (with("profiles", json!(0)), 422, Some("profiles")),
        (
            with("track", json!({"rail": {"inertia_m4": -1.0}})),
            422,
            Some("track.rail.inertia_m4"),
        ),
        (with("oops", json!(1)), 422, Some("oops")),
        (layout_with("max_cribs", json!(1)), 422, Some("max_cribs")),
        (layout_with("max_pairs", json!(0)), 422, Some("max_pairs")),
        (layout_with("vehicle", json!("tgv")), 422, Some("vehicle")),
        (
            layout_with("speeds_mps", json!([15.0, -1.0])),
            422,
            Some("speeds_mps[1]"),
        ),
        (
            layout_with("seed", json!(9_007_199_254_740_992_u64)),
            422,
            Some("seed"),
        ),
        // 1 speed × 1 gap × (8 + 100,000) passages: more than one study solves.
        (layout_with("trials", json!(100_000)), 422, Some("trials")),
        (
            layout_with("target_half_width_rel", json!(0.0)),
            422,
            Some("target_half_width_rel"),
        ),
        (
            layout_with("track_classes", json!([4])),
            422,
            Some("track_classes"),
        ),
    ];
    let mut failures = Vec::new();
    for (body, status, field) in &cases {
        let req = Request::post("/v1/studies")
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(body.to_string()))
            .unwrap();
        let (s, headers, bytes) = svc.raw(req).await;
        let problem: Value = serde_json::from_slice(&bytes).unwrap_or(Value::Null);
        let ok = s.as_u16() == *status
            && headers[header::CONTENT_TYPE] == "application/problem+json"
            && problem["status"] == *status
            && field.is_none_or(|f| problem["field"] == f);
        if !ok {
            failures.push(format!("{body} → {s} {problem}"));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    // Malformed JSON is a 400, a body that is not JSON a 415.
    let req = Request::post("/v1/studies")
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(r#"{"kind": "sensitivity","#))
        .unwrap();
    assert_eq!(svc.raw(req).await.0, StatusCode::BAD_REQUEST);
    let req = Request::post("/v1/studies")
        .header(header::CONTENT_TYPE, "text/plain")
        .body(Body::from(small_sensitivity(0).to_string()))
        .unwrap();
    assert_eq!(svc.raw(req).await.0, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    let (s, p) = svc.get("/v1/studies/std_nope").await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{p}");
    let (s, p) = svc.get("/v1/studies?limit=0").await;
    assert_eq!(
        (s, p["field"].as_str()),
        (StatusCode::BAD_REQUEST, Some("limit"))
    );
    // Nothing above was stored.
    let (_, list) = svc.get("/v1/studies").await;
    assert_eq!(list["items"], json!([]), "{list}");
    svc.stop().await;
}

/// The real binary killed (SIGKILL) while a study runs, then started again on the same database:
/// the study's lease expires, it is taken up again and its report is the library's.
#[cfg(feature = "test-hooks")]
#[test]
fn a_study_killed_mid_run_finishes_after_a_restart() {
    if common::pg::skipped() {
        return;
    }
    use common::http::Server;
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "studies_restart.db");
    let mut body = small_sensitivity(21);
    body["speeds_mps"] = json!([10.0, 20.0, 30.0, 40.0]);
    let first = Server::start_url(
        &db,
        1,
        &[("RAILWIM_TEST_PROFILE_DELAY_MS", "600")],
        &dir.path().join("first.log"),
    );
    let (s, acc) = first.post("/v1/studies", body.clone());
    assert_eq!(s, 202, "{acc}");
    let id = acc["id"].as_str().unwrap().to_string();
    let mut stall = common::Stall::default();
    loop {
        let job = first.get_ok(&format!("/v1/studies/{id}"));
        if job["status"] == "running" && job["progress"]["done"].as_i64().unwrap_or(0) > 0 {
            break;
        }
        stall.watch(common::job_state(&job), "the job");
        std::thread::sleep(Duration::from_millis(10));
    }
    first.kill();
    let second = Server::start_url(
        &db,
        1,
        &[("RAILWIM_TEST_PROFILE_DELAY_MS", "0")],
        &dir.path().join("second.log"),
    );
    let mut stall = common::Stall::default();
    let job = loop {
        let job = second.get_ok(&format!("/v1/studies/{id}"));
        if ["succeeded", "failed", "cancelled"].contains(&job["status"].as_str().unwrap_or("")) {
            break job;
        }
        stall.watch(common::job_state(&job), "the job");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(job["status"], "succeeded", "{job}");
    assert!(job["attempts"].as_i64().unwrap() >= 2, "{job}");
    assert_eq!(job["progress"], json!({"done": 16, "total": 16}));
    assert_eq!(job["result"], library_report(&body));
    second.kill();
}

/// How long the default grid takes as a job (the full factorial, 1,728 cells), run by hand
/// (`-- --ignored --nocapture`): it asserts that the job succeeds with every cell done, and prints
/// the time (no time limit: the machines are noisy).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "heavy: a measurement of the default grid's run time (docs/studies.md)"]
async fn measure_the_default_sensitivity_grid_as_a_job() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let t0 = Instant::now();
    let id = submit(&svc, json!({"kind": "sensitivity"})).await;
    let job = loop {
        let (_, job) = svc.get(&format!("/v1/studies/{id}")).await;
        if ["succeeded", "failed"].contains(&job["status"].as_str().unwrap_or("")) {
            break job;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["progress"], json!({"done": 1728, "total": 1728}));
    eprintln!(
        "default sensitivity grid as a job: {:.1} s from submission to success ({} → {})",
        t0.elapsed().as_secs_f64(),
        job["started_at"],
        job["finished_at"]
    );
    svc.stop().await;
}
