//! One set of rules on every route (docs/service.md "Queries", "Paging", "Errors", "Limits"), in
//! process against the router: a query parameter a route does not take is a 400 naming it,
//! whatever the body; a value that does not read names its parameter and says what it takes; a
//! 415 names the media types the route takes; list filters are honoured and forged cursors
//! refused on every list; a key given twice is a 422 naming it wherever a body is read; a
//! simulation or a record weighed at a site must be that site's; and a job over its budget is
//! refused before it is queued. `pg::queries` (tests/service/pg/) runs the same on PostgreSQL.

use crate::common;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use common::svc::{Svc, json_body};
use railwim::wim::logger::write_logger_csv;
use railwim::wim::simulation::Signals;
use serde_json::{Value, json};

/// `method uri` with a body of `content_type` (none when `None`) as raw text.
async fn send(
    svc: &Svc,
    method: &str,
    uri: &str,
    content_type: Option<&str>,
    body: &str,
) -> (StatusCode, Value) {
    let mut b = Request::builder().method(method).uri(uri);
    if let Some(ct) = content_type {
        b = b.header(header::CONTENT_TYPE, ct);
    }
    let req = b.body(Body::from(body.to_string())).expect("request");
    let (s, headers, bytes) = svc.raw(req).await;
    if s.is_client_error() {
        assert_eq!(
            headers
                .get(header::CONTENT_TYPE)
                .and_then(|v| v.to_str().ok()),
            Some("application/problem+json"),
            "{method} {uri}: {s}"
        );
    }
    (s, json_body(uri, &bytes))
}

/// Asserts a refusal: its status and the field it names.
fn refused(what: &str, got: (StatusCode, Value), status: u16, field: &str) -> Value {
    let (s, b) = got;
    assert_eq!(s.as_u16(), status, "{what}: {b}");
    assert_eq!(b["field"], field, "{what}: {b}");
    b
}

fn detail(b: &Value) -> &str {
    b["detail"].as_str().unwrap_or("")
}

async fn created(svc: &Svc, uri: &str, body: Value) -> Value {
    let (s, _, v) = svc.post(uri, body).await;
    assert!(s.is_success(), "{uri}: {s} {v}");
    v
}

async fn site(svc: &Svc, name: &str, pairs: u32) -> String {
    created(
        svc,
        "/v1/sites",
        json!({"name": name, "track_class": 7,
            "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": pairs, "gap_m": 0.25}}),
    )
    .await["id"]
        .as_str()
        .expect("site id")
        .to_string()
}

async fn simulation(svc: &Svc, extra: Value) -> Value {
    let mut body = json!({"vehicle": "alfa-pendular", "speed_mps": 30.0,
        "profile": {"track_class": 7, "seed": 3}});
    if let (Some(o), Some(e)) = (body.as_object_mut(), extra.as_object()) {
        o.extend(e.clone());
    }
    created(svc, "/v1/simulations", body).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_parameters_and_unreadable_values_are_400s_naming_them_on_every_route() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let site_id = site(&svc, "queries", 4).await;
    let sim = simulation(&svc, json!({"site_id": site_id})).await;
    let signals: Signals = serde_json::from_value(sim["signals"].clone()).expect("signals");
    let csv = write_logger_csv(&signals);

    // The typo on a CSV body was a 201 with no line check; in JSON it was a 422.
    let typo = format!("/v1/trains?site_id={site_id}&line_categroy=D4");
    let b = refused(
        "typo, CSV",
        send(&svc, "POST", &typo, Some("text/csv"), &csv).await,
        400,
        "line_categroy",
    );
    assert!(detail(&b).contains("POST /v1/trains"), "{b}");
    assert!(
        detail(&b).contains("`line_category`"),
        "lists what it takes: {b}"
    );
    let body = json!({"site_id": site_id, "simulation_id": sim["id"]}).to_string();
    refused(
        "typo, JSON",
        send(&svc, "POST", &typo, Some("application/json"), &body).await,
        400,
        "line_categroy",
    );
    // A value that does not read names its parameter once and says what it takes.
    let lower = format!("/v1/trains?site_id={site_id}&line_category=d4");
    let b = refused(
        "lowercase category",
        send(&svc, "POST", &lower, Some("text/csv"), &csv).await,
        400,
        "line_category",
    );
    assert!(detail(&b).contains("A–E"), "{b}");
    assert!(!detail(&b).contains("line_category:"), "{b}");
    assert!(!detail(&b).contains("deserialize"), "{b}");
    let b = refused(
        "estimator",
        send(
            &svc,
            "POST",
            &format!("/v1/trains?site_id={site_id}&estimator=best"),
            Some("text/csv"),
            &csv,
        )
        .await,
        400,
        "estimator",
    );
    assert!(detail(&b).contains("`coherent`"), "{b}");
    refused(
        "confidence",
        send(
            &svc,
            "POST",
            &format!("/v1/trains?site_id={site_id}&confidence=high"),
            Some("text/csv"),
            &csv,
        )
        .await,
        400,
        "confidence",
    );
    // The quiet margin: a word is a 400, a travel outside 0–1000 m a 422, both naming it.
    refused(
        "quiet_m",
        send(
            &svc,
            "POST",
            &format!("/v1/trains?site_id={site_id}&quiet_m=long"),
            Some("text/csv"),
            &csv,
        )
        .await,
        400,
        "quiet_m",
    );
    refused(
        "quiet_m",
        send(
            &svc,
            "POST",
            &format!("/v1/trains?site_id={site_id}&quiet_m=-5"),
            Some("text/csv"),
            &csv,
        )
        .await,
        422,
        "quiet_m",
    );

    // Every route: lists, reads by id, pictures, the health check, submissions.
    let sim_id = sim["id"].as_str().expect("id");
    for (method, uri, field) in [
        ("GET", "/health?verbose=1".to_string(), "verbose"),
        ("GET", "/v1/track-classes?class=7".to_string(), "class"),
        ("GET", "/v1/vehicles?page=2".to_string(), "page"),
        ("GET", "/v1/vehicles/alfa-pendular?x=1".to_string(), "x"),
        ("GET", "/v1/sites?limit=5&sort=name".to_string(), "sort"),
        ("GET", format!("/v1/sites/{site_id}?x"), "x"),
        ("GET", "/v1/estimates?site_id=s".to_string(), "site_id"),
        ("GET", "/v1/studies?site_id=s".to_string(), "site_id"),
        (
            "GET",
            "/v1/trains?estimator=coherent".to_string(),
            "estimator",
        ),
        ("GET", "/v1/calibrations?vehicle=x".to_string(), "vehicle"),
        ("GET", format!("/v1/simulations/{sim_id}?full=1"), "full"),
        (
            "GET",
            format!("/v1/simulations/{sim_id}/signals.svg?speed_mps=3"),
            "speed_mps",
        ),
        (
            "GET",
            "/v1/calibrations/cal_x/histogram.svg?size=3".to_string(),
            "size",
        ),
        ("GET", "/v1/estimates?limit=1&limit=2".to_string(), "limit"),
        (
            "DELETE",
            "/v1/calibrations/cal_x?force=1".to_string(),
            "force",
        ),
    ] {
        let b = refused(&uri, send(&svc, method, &uri, None, "").await, 400, field);
        assert_eq!(b["type"], "urn:railwim:problem:invalid-parameter", "{b}");
    }
    // A submission's query is checked before its body.
    for uri in [
        "/v1/calibrations?dry_run=1",
        "/v1/simulations?dry_run=1",
        "/v1/estimates?dry_run=1",
        "/v1/studies?dry_run=1",
        "/v1/sites?dry_run=1",
        "/v1/vehicles?dry_run=1",
    ] {
        refused(
            uri,
            send(&svc, "POST", uri, Some("application/json"), "{}").await,
            400,
            "dry_run",
        );
    }
    // What a route takes still reads: a page, a picture's size, percent-encoding.
    let (s, b) = svc.get("/v1/sites?limit=1&cursor=").await;
    assert_eq!(s, StatusCode::OK, "{b}");
    let (s, _, _) = common::svc::oneshot(
        &svc.router,
        "GET",
        &format!("/v1/simulations/{sim_id}/signals.svg?width=300&height=%33%30%30"),
        &[],
        None,
    )
    .await;
    assert_eq!(s, StatusCode::OK);
    let (s, b) = svc.get(&format!("/v1/trains?site_id={site_id}")).await;
    assert_eq!((s, &b["items"]), (StatusCode::OK, &json!([])), "{b}");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_415_names_the_media_types_the_route_takes() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let site_id = site(&svc, "media", 4).await;
    // curl's default for --data: today a 400 about site_id, now a 415 naming both types.
    let uri = format!("/v1/trains?site_id={site_id}");
    for ct in [Some("application/x-www-form-urlencoded"), None] {
        let (s, b) = send(&svc, "POST", &uri, ct, "t_s,pair_0\n0,1\n").await;
        assert_eq!(s, StatusCode::UNSUPPORTED_MEDIA_TYPE, "{b}");
        assert!(
            detail(&b).contains("POST /v1/trains takes application/json or text/csv"),
            "{b}"
        );
    }
    let (s, b) = send(&svc, "POST", "/v1/sites", Some("text/plain"), "{}").await;
    assert_eq!(s, StatusCode::UNSUPPORTED_MEDIA_TYPE, "{b}");
    assert!(
        detail(&b).contains("POST /v1/sites takes application/json, not \"text/plain\""),
        "{b}"
    );
    let (s, b) = send(&svc, "POST", "/v1/studies", Some("text/csv"), "{}").await;
    assert_eq!(s, StatusCode::UNSUPPORTED_MEDIA_TYPE, "{b}");
    assert!(
        detail(&b).contains("POST /v1/studies takes application/json"),
        "{b}"
    );
    svc.stop().await;
}

/// The calibrations a list answers, by id, every page followed.
async fn listed(svc: &Svc, uri: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cursor = String::new();
    loop {
        let sep = if uri.contains('?') { '&' } else { '?' };
        let (s, page) = svc.get(&format!("{uri}{sep}limit=1{cursor}")).await;
        assert_eq!(s, StatusCode::OK, "{page}");
        for item in page["items"].as_array().expect("items") {
            out.push(item["id"].as_str().expect("id").to_string());
        }
        match page["next_cursor"].as_str() {
            Some(c) => cursor = format!("&cursor={c}"),
            None => return out,
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn filters_are_honoured_and_forged_cursors_refused_on_every_list() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    // Empty lists: no cursor can have been returned.
    for list in [
        "/v1/sites",
        "/v1/estimates",
        "/v1/trains",
        "/v1/calibrations",
        "/v1/studies",
    ] {
        refused(
            list,
            send(&svc, "GET", &format!("{list}?cursor=c1"), None, "").await,
            400,
            "cursor",
        );
    }
    let a = site(&svc, "a", 4).await;
    let b = site(&svc, "b", 4).await;
    let mut ids = [Vec::new(), Vec::new(), Vec::new()];
    for (k, req) in [
        json!({"site_id": a, "vehicle": "freight-wagon", "speed_mps": 30.0, "profiles": 2}),
        json!({"site_id": b, "vehicle": "freight-wagon", "speed_mps": 30.0, "profiles": 2}),
        json!({"vehicle": "freight-wagon", "track_class": 7, "speed_mps": 30.0, "profiles": 2}),
        json!({"site_id": a, "vehicle": "freight-wagon", "speed_mps": 31.0, "profiles": 2}),
    ]
    .into_iter()
    .enumerate()
    {
        let id = created(&svc, "/v1/calibrations", req).await["id"]
            .as_str()
            .expect("id")
            .to_string();
        svc.wait_for(&id, &["succeeded"]).await;
        ids[[0, 1, 2, 0][k]].push(id);
    }
    assert_eq!(
        listed(&svc, &format!("/v1/calibrations?site_id={a}")).await,
        ids[0]
    );
    assert_eq!(
        listed(&svc, &format!("/v1/calibrations?site_id={b}")).await,
        ids[1]
    );
    assert_eq!(
        listed(&svc, "/v1/calibrations?site_id=site_none").await,
        Vec::<String>::new()
    );
    let all = listed(&svc, "/v1/calibrations").await;
    assert_eq!(all.len(), 4, "{all:?}");

    // Forged cursors on every list; the cursors a page gives still page.
    for list in ["/v1/sites", "/v1/calibrations", "/v1/vehicles"] {
        for cursor in ["c999999999", "c9223372036854775807", "zz", "c1x", "12", "c"] {
            let uri = format!("{list}?cursor={cursor}");
            refused(&uri, send(&svc, "GET", &uri, None, "").await, 400, "cursor");
        }
    }
    for list in ["/v1/sites", "/v1/calibrations"] {
        for cursor in ["c-1", "c0"] {
            let uri = format!("{list}?cursor={cursor}");
            refused(&uri, send(&svc, "GET", &uri, None, "").await, 400, "cursor");
        }
    }
    // The catalogue's presets stand before its stored vehicles: their positions are 0 and below.
    let (s, page) = svc.get("/v1/vehicles?limit=1").await;
    assert_eq!(s, StatusCode::OK, "{page}");
    let first = page["next_cursor"]
        .as_str()
        .expect("a second page")
        .to_string();
    let (s, page2) = svc
        .get(&format!("/v1/vehicles?limit=1&cursor={first}"))
        .await;
    assert_eq!(s, StatusCode::OK, "{page2}");
    assert_ne!(page["items"][0]["id"], page2["items"][0]["id"]);
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_key_given_twice_is_a_422_naming_it_in_every_body() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let json = Some("application/json");
    for (uri, body, field) in [
        (
            "/v1/studies",
            r#"{"kind": "layout", "kind": "sensitivity"}"#,
            "kind",
        ),
        (
            "/v1/studies",
            r#"{"kind": "sensitivity", "speeds_mps": [10.0], "speeds_mps": [20.0]}"#,
            "speeds_mps",
        ),
        (
            "/v1/studies",
            r#"{"kind": "sensitivity", "track": {"rail": {"inertia_m4": 1, "inertia_m4": 2}}}"#,
            "track.rail.inertia_m4",
        ),
        (
            "/v1/calibrations",
            r#"{"vehicle": "freight-wagon", "vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 30}"#,
            "vehicle",
        ),
        (
            "/v1/trains",
            r#"{"calibration_ids": ["cal_x"], "passage": {"sample_rate_hz": 5000, "sample_rate_hz": 100, "pairs": []}}"#,
            "passage.sample_rate_hz",
        ),
    ] {
        let b = refused(uri, send(&svc, "POST", uri, json, body).await, 422, field);
        assert!(detail(&b).contains("duplicate field"), "{b}");
    }
    let (_, studies) = svc.get("/v1/studies").await;
    assert_eq!(studies["items"], json!([]), "a refused study was queued");
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_simulation_or_a_record_weighed_at_a_site_must_be_that_sites() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let four = site(&svc, "four pairs", 4).await;
    let six = site(&svc, "six pairs", 6).await;
    let six_again = site(&svc, "six pairs again", 6).await;
    let at_four = simulation(&svc, json!({"site_id": four})).await;
    let at_six = simulation(&svc, json!({"site_id": six})).await;
    // Inline: the default site has six pairs at the same places; another track is softer.
    let inline = simulation(&svc, json!({})).await;
    let soft = simulation(
        &svc,
        json!({"track": {"railpad": {"stiffness_n_per_m": 1.0e8, "damping_ns_per_m": 5.0e4}}}),
    )
    .await;

    let no_cal = "cal_not_looked_at";
    for (sim, site_id, ok) in [
        (&at_four, &six, false),
        (&at_six, &four, false),
        (&at_six, &six, true),
        (&at_six, &six_again, true),
        (&inline, &six, true),
        (&inline, &four, false),
        (&soft, &six, false),
    ] {
        let id = &sim["id"];
        let (s, _, b) = svc
            .post(
                "/v1/trains",
                json!({"site_id": site_id, "simulation_id": id}),
            )
            .await;
        let (se, _, be) = svc
            .post(
                "/v1/estimates",
                json!({"site_id": site_id, "simulation_id": id, "calibration_id": no_cal}),
            )
            .await;
        if ok {
            // Past the check, each fails on what it needs next: a calibration.
            assert_eq!(b["field"], "calibration_ids", "{id} at {site_id}: {s} {b}");
            assert_ne!(be["field"], "simulation_id", "{id} at {site_id}: {se} {be}");
        } else {
            assert_eq!(
                (s, &b["field"]),
                (StatusCode::UNPROCESSABLE_ENTITY, &json!("simulation_id")),
                "{b}"
            );
            assert_eq!(
                (se, &be["field"]),
                (StatusCode::UNPROCESSABLE_ENTITY, &json!("simulation_id")),
                "{be}"
            );
        }
    }
    let (_, trains) = svc.get("/v1/trains").await;
    assert_eq!(trains["items"], json!([]));

    // A two-rail site's own record as JSON signals passes the record check, as its CSV does.
    let rails = svc.two_rail_site().await;
    let rails_id = rails["id"].as_str().expect("id");
    let sim = simulation(&svc, json!({"site_id": rails_id})).await;
    let signals = sim["signals"].clone();
    assert_eq!(signals["pairs"].as_array().map(Vec::len), Some(12));
    let (s, _, b) = svc
        .post(
            "/v1/trains",
            json!({"site_id": rails_id, "signals": signals}),
        )
        .await;
    assert_eq!(
        (s, &b["field"]),
        (StatusCode::UNPROCESSABLE_ENTITY, &json!("calibration_ids")),
        "{b}"
    );
    let csv =
        write_logger_csv(&serde_json::from_value::<Signals>(signals.clone()).expect("signals"));
    let (s, b) = send(
        &svc,
        "POST",
        &format!("/v1/trains?site_id={rails_id}"),
        Some("text/csv"),
        &csv,
    )
    .await;
    assert_eq!(
        (s, &b["field"]),
        (StatusCode::UNPROCESSABLE_ENTITY, &json!("calibration_ids")),
        "{b}"
    );
    // The right rail's third pair moved, or the rails' tags dropped: not the site's record.
    let mut moved = signals.clone();
    moved["pairs"][8]["x_m"] = json!(moved["pairs"][8]["x_m"].as_f64().unwrap_or(0.0) + 0.1);
    let (s, _, b) = svc
        .post("/v1/trains", json!({"site_id": rails_id, "signals": moved}))
        .await;
    assert_eq!(
        (s, &b["field"]),
        (
            StatusCode::UNPROCESSABLE_ENTITY,
            &json!("signals.pairs[8].x_m")
        ),
        "{b}"
    );
    assert!(detail(&b).contains("right rail"), "{b}");
    let mut untagged = signals.clone();
    for p in untagged["pairs"].as_array_mut().expect("pairs") {
        p.as_object_mut().expect("pair").remove("rail");
    }
    let (s, _, b) = svc
        .post(
            "/v1/trains",
            json!({"site_id": rails_id, "signals": untagged}),
        )
        .await;
    assert_eq!(
        (s, &b["field"]),
        (StatusCode::UNPROCESSABLE_ENTITY, &json!("signals.pairs")),
        "{b}"
    );
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_over_its_budget_is_refused_before_it_is_queued() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    // A calibration: 10,000 profiles at 20 speeds is the budget; at 21 it is over.
    let band = |n: usize| (0..n).map(|i| 10.0 + i as f64).collect::<Vec<f64>>();
    let (s, _, b) = svc
        .post(
            "/v1/calibrations",
            json!({"vehicle": "freight-wagon", "track_class": 7, "speeds_mps": band(21),
                "profiles": 10000}),
        )
        .await;
    assert_eq!(
        (s, &b["field"]),
        (StatusCode::UNPROCESSABLE_ENTITY, &json!("speeds_mps")),
        "{b}"
    );
    assert!(detail(&b).contains("210000"), "{b}");
    assert!(detail(&b).contains("RAILWIM_MAX_CALIBRATION_WORK"), "{b}");
    // At a two-rail site each wheel's samples are kept too: 10,000 profiles × 20 speeds × 2
    // axles × 3 is past the stored document's cap, named at the vehicle's axles.
    let rails = svc.two_rail_site().await;
    let (s, _, b) = svc
        .post(
            "/v1/calibrations",
            json!({"site_id": rails["id"], "vehicle": "freight-wagon", "speeds_mps": band(20),
                "profiles": 10000}),
        )
        .await;
    assert_eq!(
        (s, &b["field"]),
        (StatusCode::UNPROCESSABLE_ENTITY, &json!("vehicle")),
        "{b}"
    );
    assert!(detail(&b).contains("1200000 numbers"), "{b}");
    // The layout study the probe ran for tens of minutes: profiles and trials at their most.
    let (s, _, b) = svc
        .post(
            "/v1/studies",
            json!({"kind": "layout", "vehicle": "alfa-pendular", "track_class": 4,
                "speeds_mps": [10.0, 20.0, 30.0, 40.0, 50.0], "max_pairs": 64, "max_cribs": 199,
                "profiles": 10000, "trials": 10000}),
        )
        .await;
    // (profiles + trials) 20,000 × 737 candidate layouts (736 of the families and the
    // fewest pairs among cribs 0–198 that see every strike) is 14.7 million, under the budget; the
    // five speeds take it to 73.7 million: the refusal names the field where the product passes.
    assert!(detail(&b).contains("73700000"), "{b}");
    assert_eq!(
        (s, &b["field"]),
        (StatusCode::UNPROCESSABLE_ENTITY, &json!("speeds_mps")),
        "{b}"
    );
    assert!(detail(&b).contains("RAILWIM_MAX_LAYOUT_WORK"), "{b}");
    let (_, jobs) = svc.get("/v1/studies").await;
    assert_eq!(jobs["items"], json!([]));
    let (_, jobs) = svc.get("/v1/calibrations").await;
    assert_eq!(jobs["items"], json!([]));
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_large_body_is_refused_as_a_small_one_is() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    // The same mistake in a small body and in one over 256 KiB (parsed on the blocking pool).
    for n in [8usize, 40_000] {
        let mut loads = vec![json!(130000.0); n];
        loads[n - 3] = json!("heavy");
        let body = json!({"vehicle": "freight-wagon", "track_class": 7, "speed_mps": 30.0,
            "axle_loads_n": loads})
        .to_string();
        assert_eq!(body.len() > 256 * 1024, n > 8);
        let b = refused(
            "a string among the loads",
            send(
                &svc,
                "POST",
                "/v1/calibrations",
                Some("application/json"),
                &body,
            )
            .await,
            422,
            &format!("axle_loads_n[{}]", n - 3),
        );
        assert!(detail(&b).contains("invalid type"), "{b}");
        // Well typed: cut short it is not JSON (a 400); whole, the vehicle's two axles refuse
        // the loads' count.
        let loads = vec![json!(130000.0); n];
        let body = json!({"vehicle": "freight-wagon", "track_class": 7, "speed_mps": 30.0,
            "axle_loads_n": loads})
        .to_string();
        let (s, b) = send(
            &svc,
            "POST",
            "/v1/calibrations",
            Some("application/json"),
            &body[..body.len() - 1],
        )
        .await;
        assert_eq!(s, StatusCode::BAD_REQUEST, "{b}");
        refused(
            "too many loads",
            send(
                &svc,
                "POST",
                "/v1/calibrations",
                Some("application/json"),
                &body,
            )
            .await,
            422,
            "axle_loads_n",
        );
    }
    svc.stop().await;
}

/// `GET uri` as text: status, `Link` header, body.
async fn get_text(svc: &Svc, uri: &str) -> (StatusCode, Option<String>, String) {
    let req = Request::builder()
        .uri(uri)
        .body(Body::empty())
        .expect("request");
    let (s, headers, bytes) = svc.raw(req).await;
    let link = headers
        .get(header::LINK)
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    (s, link, String::from_utf8(bytes).expect("utf-8"))
}

/// The trains a list answers, whole, every page followed.
async fn trains_listed(svc: &Svc, query: &str) -> Vec<Value> {
    let mut out = Vec::new();
    let mut cursor = String::new();
    loop {
        let (s, page) = svc.get(&format!("/v1/trains?limit=2{query}{cursor}")).await;
        assert_eq!(s, StatusCode::OK, "{query}: {page}");
        out.extend(page["items"].as_array().expect("items").iter().cloned());
        match page["next_cursor"].as_str() {
            Some(c) => cursor = format!("&cursor={c}"),
            None => return out,
        }
    }
}

/// Which trains a filter keeps, as the test itself judges it.
type Keep = Box<dyn Fn(&Value) -> bool>;

fn ids_of(trains: &[Value]) -> Vec<&str> {
    trains.iter().filter_map(|t| t["id"].as_str()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trains_for_people_filter_by_site_time_and_status_and_export_as_csv() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let here = site(&svc, "people", 4).await;
    let there = site(&svc, "elsewhere", 4).await;
    for s in [&here, &there] {
        let cal = created(
            &svc,
            "/v1/calibrations",
            json!({"site_id": s, "vehicle": "freight-wagon", "speed_mps": 30.0, "profiles": 4, "seed": 1}),
        )
        .await["id"]
            .as_str()
            .expect("id")
            .to_string();
        let job = svc.wait_for(&cal, &["succeeded", "failed"]).await;
        assert_eq!(job["status"], "succeeded", "{job}");
    }
    // Two wagons, the first at 23.5 t an axle: over category A's 16 t whatever its interval, and
    // within E's 25 t only if the interval says so (it is not what is tested).
    let mut trains = Vec::new();
    for (s, category) in [
        (&here, Some("A")),
        (&here, Some("E")),
        (&here, None),
        (&there, Some("A")),
    ] {
        let sim = created(
            &svc,
            "/v1/simulations",
            json!({"site_id": s, "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 5},
                "train": {"vehicles": [
                    {"vehicle": "freight-wagon", "axle_loads_n": [230000.0, 230000.0]},
                    {"vehicle": "freight-wagon"}]}}),
        )
        .await;
        let mut req = json!({"site_id": s, "simulation_id": sim["id"]});
        if let Some(c) = category {
            req["line_category"] = json!(c);
        }
        trains.push(created(&svc, "/v1/trains", req).await);
    }
    let over = |t: &Value| {
        t["overloads"]["over"]
            .as_array()
            .is_some_and(|o| !o.is_empty())
    };
    assert!(
        over(&trains[0]) && over(&trains[3]),
        "{}",
        trains[0]["overloads"]
    );
    assert!(
        !over(&trains[2]),
        "weighed without a category: nothing is over"
    );

    // Every filter, against the same filter applied here to the whole list.
    let all = trains_listed(&svc, "").await;
    assert_eq!(all.len(), 4);
    let newest_first: Vec<&str> = trains
        .iter()
        .rev()
        .filter_map(|t| t["id"].as_str())
        .collect();
    assert_eq!(ids_of(&all), newest_first);
    let at = |t: &Value| t["created_at"].as_str().unwrap_or("").to_string();
    let from = at(&trains[1]);
    let to = at(&trains[2]);
    let cases: Vec<(String, Keep)> = vec![
        ("&status=over".into(), Box::new(over)),
        (
            "&status=badly_loaded".into(),
            Box::new(|t: &Value| {
                t["imbalances"]["over"]
                    .as_array()
                    .is_some_and(|o| !o.is_empty())
            }),
        ),
        ("&status=flat,over".into(), Box::new(over)),
        (format!("&site_id={here}&status=over"), {
            let here = here.clone();
            Box::new(move |t: &Value| over(t) && t["site_id"] == here.as_str())
        }),
        (format!("&from={from}"), {
            let from = from.clone();
            Box::new(move |t: &Value| at(t) >= from)
        }),
        (format!("&from={from}&to={to}"), {
            let (from, to) = (from.clone(), to.clone());
            Box::new(move |t: &Value| at(t) >= from && at(t) <= to)
        }),
        (
            "&to=1970-01-02T00:00:00%2B01:00".into(),
            Box::new(|_: &Value| false),
        ),
    ];
    for (query, keep) in &cases {
        let want: Vec<&str> = all
            .iter()
            .filter(|t| keep(t))
            .filter_map(|t| t["id"].as_str())
            .collect();
        assert_eq!(ids_of(&trains_listed(&svc, query).await), want, "{query}");
    }
    for (query, field) in [
        ("status=overloaded", "status"),
        ("status=over,", "status"),
        ("from=yesterday", "from"),
        ("to=2026-12-23", "to"),
        (&*format!("from={to}&to=1970-01-01T00:00:00Z"), "to"),
    ] {
        for route in ["/v1/trains", "/v1/trains/export.csv"] {
            let uri = format!("{route}?{query}");
            refused(&uri, send(&svc, "GET", &uri, None, "").await, 400, field);
        }
    }

    // The export: one row per vehicle, newest train first, masses in tonnes.
    let (s, link, csv) = get_text(&svc, "/v1/trains/export.csv").await;
    assert_eq!(s, StatusCode::OK, "{csv}");
    assert_eq!(link, None, "one answer holds four trains");
    let mut lines = csv.split("\r\n").filter(|l| !l.is_empty());
    assert_eq!(
        lines.next(),
        Some(
            "train_id,recorded_at,position,vehicle,estimate_t,min_t,max_t,line_check,side_to_side,flat_alarm"
        )
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let expected: usize = all
        .iter()
        .map(|t| t["vehicles"].as_array().map_or(0, Vec::len))
        .sum();
    assert_eq!(rows.len(), expected);
    let mut k = 0;
    for t in &all {
        for v in t["vehicles"].as_array().expect("vehicles") {
            let row = &rows[k];
            k += 1;
            assert_eq!(row.len(), 10, "{row:?}");
            assert_eq!(row[0], t["id"].as_str().expect("id"));
            assert_eq!(row[1], at(t));
            assert_eq!(row[2], v["position"].to_string());
            assert_eq!(row[3], v["vehicle"].as_str().unwrap_or(""));
            for (col, field) in [(4, "estimate_n"), (5, "min_n"), (6, "max_n")] {
                let tonnes: f64 = row[col].parse().expect("tonnes");
                let newtons = v[field].as_f64().expect("newtons");
                assert!(
                    (tonnes - newtons / 9806.65).abs() <= 5e-4,
                    "{row:?} {field}"
                );
            }
            assert_eq!(row[7], v["limit"]["status"].as_str().unwrap_or(""));
            assert_eq!(row[8], "", "a lumped site has no side-to-side verdict");
        }
    }
    let heavy = &rows[rows.len() - 2];
    assert_eq!(heavy[7], "over", "the first train's heavy wagon: {heavy:?}");

    // Paged by one train: the `Link` of each answer leads to the next, and the rows add up.
    let mut uri = "/v1/trains/export.csv?limit=1".to_string();
    let mut paged = Vec::new();
    for _ in 0..10 {
        let (s, link, part) = get_text(&svc, &uri).await;
        assert_eq!(s, StatusCode::OK, "{uri}: {part}");
        paged.extend(
            part.split("\r\n")
                .skip(1)
                .filter(|l| !l.is_empty())
                .map(str::to_string),
        );
        match link {
            Some(l) => {
                uri = l
                    .strip_prefix('<')
                    .and_then(|l| l.split_once(">; rel=\"next\""))
                    .map(|(u, _)| u.to_string())
                    .expect("a Link to the next answer");
            }
            None => break,
        }
    }
    let whole: Vec<String> = csv
        .split("\r\n")
        .skip(1)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect();
    assert_eq!(paged, whole);
    // Filtered as the list is.
    let (_, _, only_over) = get_text(
        &svc,
        &format!("/v1/trains/export.csv?status=over&site_id={here}"),
    )
    .await;
    let ids: std::collections::BTreeSet<&str> = only_over
        .split("\r\n")
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .filter(|id| !id.is_empty())
        .collect();
    assert_eq!(
        ids.into_iter().collect::<Vec<_>>(),
        vec![trains[0]["id"].as_str().expect("id")]
    );
    svc.stop().await;
}
