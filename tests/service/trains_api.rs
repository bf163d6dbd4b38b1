//! Whole trains over REST, in-process (as tests/service/api.rs): a train simulated through
//! `POST /v1/simulations`, weighed by `POST /v1/trains` from the stored simulation, from its raw
//! signals as JSON and from the same record as a logger CSV body, each checked against the
//! library's own weighing of the same input; the stored train read back and listed by site,
//! newest first, paged; and the refusals, which store nothing.

use crate::common;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use common::svc::{Svc, json_body};
use railwim::model::vehicle::Vehicle;
use railwim::wim::band::CalibrationDocument;
use railwim::wim::estimate::EstimateOptions;
use railwim::wim::identify::Candidate;
use railwim::wim::logger::write_logger_csv;
use railwim::wim::simulation::Signals;
use railwim::wim::train::{TrainInput, estimate_train_input};
use serde_json::{Value, json};

async fn post_ok(svc: &Svc, uri: &str, body: Value, want: StatusCode) -> Value {
    let (s, _, v) = svc.post(uri, body).await;
    assert_eq!(s, want, "{uri}: {v}");
    v
}

async fn post_csv(svc: &Svc, uri: &str, csv: &str) -> (StatusCode, Value) {
    let req = Request::builder()
        .method("POST")
        .uri(uri)
        .header(header::CONTENT_TYPE, "text/csv")
        .body(Body::from(csv.to_string()))
        .expect("request");
    let (s, _, bytes) = svc.raw(req).await;
    (s, json_body(uri, &bytes))
}

/// A site, an Alfa Pendular band and a freight-wagon calibration on the same profiles (class 7,
/// seed 1, 6 profiles), and a four-vehicle train running down over it, simulated by the service.
struct Fixture {
    site: String,
    cals: Vec<String>,
    sim: Value,
}

async fn fixture(svc: &Svc) -> Fixture {
    let site = post_ok(
        svc,
        "/v1/sites",
        json!({"name": "trains", "track_class": 7,
            "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 4, "gap_m": 0.25}}),
        StatusCode::CREATED,
    )
    .await["id"]
        .as_str()
        .expect("site id")
        .to_string();
    let mut cals = Vec::new();
    for req in [
        json!({"site_id": site, "vehicle": "alfa-pendular", "speeds_mps": [25.0, 30.0, 35.0],
            "profiles": 6, "seed": 1}),
        json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 30.0, "profiles": 6,
            "seed": 1}),
    ] {
        let (s, _, acc) = svc.post("/v1/calibrations", req).await;
        assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
        let id = acc["id"].as_str().expect("id").to_string();
        let job = svc.wait_for(&id, &["succeeded", "failed"]).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        cals.push(id);
    }
    let sim = post_ok(
        svc,
        "/v1/simulations",
        json!({"site_id": site, "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 11},
            "noise_n": 50.0,
            "train": {"direction": "down", "vehicles": [
                {"vehicle": "alfa-pendular"},
                {"vehicle": "freight-wagon"},
                {"vehicle": "freight-wagon", "axle_loads_n": [160000.0, 170000.0], "gap_m": 6.0},
                {"vehicle": "freight-wagon"}]}}),
        StatusCode::CREATED,
    )
    .await;
    Fixture { site, cals, sim }
}

/// The library's weighing of `input` with the service's stored calibrations (the second method).
async fn library(svc: &Svc, cals: &[String], input: &TrainInput) -> Value {
    let mut docs = Vec::new();
    for id in cals {
        let (s, job) = svc.get(&format!("/v1/calibrations/{id}")).await;
        assert_eq!(s, StatusCode::OK);
        let doc: CalibrationDocument =
            serde_json::from_value(job["result"].clone()).expect("calibration document");
        docs.push(doc);
    }
    let vehicles: Vec<Vehicle> = ["alfa-pendular", "freight-wagon", "moving-mass"]
        .iter()
        .filter_map(|p| Vehicle::preset(p))
        .collect();
    let catalogue: Vec<Candidate> = vehicles
        .iter()
        .filter(|v| v.axles.len() > 1)
        .map(|v| Candidate::from_vehicle(v))
        .collect();
    let lookup = |name: &str| vehicles.iter().find(|v| v.name == name).cloned();
    let est = estimate_train_input(
        input,
        &docs,
        &catalogue,
        &lookup,
        &EstimateOptions::default(),
    )
    .expect("the library weighs the train");
    serde_json::to_value(est).expect("json")
}

/// The weighing part of a stored train (its own id, time and provenance removed).
fn weighing(stored: &Value) -> Value {
    let mut v = stored.clone();
    for k in [
        "id",
        "created_at",
        "site_id",
        "simulation_id",
        "calibration_ids",
    ] {
        if let Some(o) = v.as_object_mut() {
            o.remove(k);
        }
    }
    v
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_train_is_weighed_alike_from_a_simulation_json_signals_and_a_csv_record() {
    let svc = Svc::start(2, 0).await;
    let f = fixture(&svc).await;
    assert_eq!(f.sim["vehicle"], "train");
    assert_eq!(f.sim["direction"], "down");
    assert_eq!(f.sim["vehicles"].as_array().map(Vec::len), Some(4));
    let static_total: f64 = f.sim["static_axle_loads_n"]
        .as_array()
        .expect("loads")
        .iter()
        .filter_map(Value::as_f64)
        .sum();

    // By the stored simulation: its readings and vehicles, judged by the site's calibrations.
    let by_sim = post_ok(
        &svc,
        "/v1/trains",
        json!({"site_id": f.site, "simulation_id": f.sim["id"]}),
        StatusCode::CREATED,
    )
    .await;
    assert!(by_sim["id"].as_str().is_some_and(|i| i.starts_with("trn_")));
    let passage: TrainInput =
        serde_json::from_value(f.sim.clone()).expect("a simulated train is a train passage");
    // The site's calibrations are listed newest first: the same two, in that order.
    let mut newest_first = f.cals.clone();
    newest_first.reverse();
    assert_eq!(by_sim["calibration_ids"], json!(newest_first));
    assert_eq!(
        weighing(&by_sim),
        library(&svc, &newest_first, &passage).await
    );
    assert_eq!(by_sim["direction"], "down");
    // A passage has no record ends: every vehicle weighed is the whole train.
    assert_eq!(by_sim["train"]["complete"], true);
    assert_eq!(by_sim["train"]["weighed_vehicle_count"], 4);
    assert_eq!(by_sim["train"]["vehicle_count"], 4);
    assert_eq!(by_sim["train"]["axle_count"], 10);
    let (lo, hi) = (
        by_sim["train"]["min_n"].as_f64().expect("min"),
        by_sim["train"]["max_n"].as_f64().expect("max"),
    );
    assert!(
        lo < static_total && static_total < hi,
        "{lo} {static_total} {hi}"
    );

    // The raw record as JSON, with the calibrations named: axles, direction and vehicles are
    // found from the signals, and the answer is the library's on the same record.
    let signals: Signals = serde_json::from_value(f.sim["signals"].clone()).expect("signals");
    let by_json = post_ok(
        &svc,
        "/v1/trains",
        json!({"calibration_ids": f.cals, "signals": signals}),
        StatusCode::CREATED,
    )
    .await;
    assert_eq!(
        weighing(&by_json),
        library(&svc, &f.cals, &TrainInput::Signals(signals.clone())).await
    );
    let ids: Vec<&str> = by_json["vehicles"]
        .as_array()
        .expect("vehicles")
        .iter()
        .map(|v| v["vehicle"].as_str().unwrap_or("?"))
        .collect();
    assert_eq!(
        ids,
        [
            "alfa-pendular",
            "freight-wagon",
            "freight-wagon",
            "freight-wagon"
        ]
    );
    assert_eq!(by_json["vehicles"][2]["identification"], "identified");

    // The same record as a logger CSV body: the same answer as the JSON signals.
    let csv = write_logger_csv(&signals);
    let uri = format!(
        "/v1/trains?site_id={}&calibration_ids={},{}",
        f.site, f.cals[0], f.cals[1]
    );
    let (s, by_csv) = post_csv(&svc, &uri, &csv).await;
    assert_eq!(s, StatusCode::CREATED, "{by_csv}");
    assert_eq!(weighing(&by_csv), weighing(&by_json));

    // Stored as returned; listed newest first by site, paged.
    let id = by_csv["id"].as_str().expect("id");
    let (s, back) = svc.get(&format!("/v1/trains/{id}")).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(back, by_csv);
    let (s, page) = svc
        .get(&format!("/v1/trains?site_id={}&limit=1", f.site))
        .await;
    assert_eq!(s, StatusCode::OK, "{page}");
    assert_eq!(page["items"][0]["id"], by_csv["id"]);
    let cursor = page["next_cursor"].as_str().expect("a second page");
    let (_, rest) = svc
        .get(&format!("/v1/trains?site_id={}&cursor={cursor}", f.site))
        .await;
    // The JSON-signals train named no site: the site's list holds the CSV one and the first.
    let rest_ids: Vec<&Value> = rest["items"]
        .as_array()
        .expect("items")
        .iter()
        .map(|t| &t["id"])
        .collect();
    assert_eq!(rest_ids, [&by_sim["id"]]);
    let (_, all) = svc.get("/v1/trains").await;
    assert_eq!(all["items"].as_array().map(Vec::len), Some(3));
    assert_eq!(all["items"][1]["id"], by_json["id"]);

    // Deleted, a train is gone from its resource, the lists and the export.
    assert_eq!(
        svc.delete(&format!("/v1/trains/{id}")).await.0,
        StatusCode::NO_CONTENT
    );
    assert_eq!(
        svc.get(&format!("/v1/trains/{id}")).await.0,
        StatusCode::NOT_FOUND
    );
    let (_, all) = svc.get("/v1/trains").await;
    let left: Vec<&Value> = all["items"]
        .as_array()
        .expect("items")
        .iter()
        .map(|t| &t["id"])
        .collect();
    assert_eq!(left, [&by_json["id"], &by_sim["id"]]);
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_trains_are_refused_naming_the_field_and_nothing_is_stored() {
    let svc = Svc::start(2, 0).await;
    let f = fixture(&svc).await;
    let invalid = |s: StatusCode, body: &Value, field: &str| {
        assert!(s.is_client_error(), "{s} {body}");
        assert_eq!(body["field"], field, "{body}");
    };
    let good_csv = write_logger_csv(
        &serde_json::from_value::<Signals>(f.sim["signals"].clone()).expect("signals"),
    );

    // CSV: garbage, a missing site, a wrong column count, an empty body.
    let site_uri = format!("/v1/trains?site_id={}", f.site);
    let (s, b) = post_csv(&svc, &site_uri, "garbage\n1,2,3\n").await;
    invalid(s, &b, "csv.header");
    let (s, b) = post_csv(&svc, "/v1/trains", &good_csv).await;
    invalid(s, &b, "site_id");
    let two_columns: String = good_csv
        .lines()
        .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join("\n");
    let (s, b) = post_csv(&svc, &site_uri, &two_columns).await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");
    assert!(
        b["field"].as_str().is_some_and(|f| f.starts_with("csv")),
        "{b}"
    );
    let (s, b) = post_csv(&svc, &site_uri, "").await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");

    // JSON: two inputs, none, no calibrations, an unknown site, a calibration of another train
    // type only (the Alfa band cannot judge the wagons).
    let sim = f.sim["id"].clone();
    let signals = f.sim["signals"].clone();
    for (body, field) in [
        (
            json!({"site_id": f.site, "simulation_id": sim, "signals": signals}),
            "signals",
        ),
        (json!({"site_id": f.site}), "signals"),
        (json!({"simulation_id": sim}), "calibration_ids"),
        (
            json!({"site_id": "site_nope", "simulation_id": sim}),
            "site_id",
        ),
        (
            json!({"calibration_ids": [], "simulation_id": sim}),
            "calibration_ids",
        ),
        (
            json!({"site_id": f.site, "simulation_id": sim, "confidence": 1.5}),
            "confidence",
        ),
        (
            json!({"site_id": f.site, "passage": {"speed_mps": 30.0, "pair_readings_n": [[1.0]]}}),
            "passage",
        ),
    ] {
        let (s, _, b) = svc.post("/v1/trains", body.clone()).await;
        invalid(s, &b, field);
    }
    // A record at a site must be the site's; a vehicle list that runs past the axles; a weighing
    // parameter in the query of a JSON body.
    let mut moved = f.sim["signals"].clone();
    moved["pairs"][2]["x_m"] = json!(moved["pairs"][2]["x_m"].as_f64().unwrap_or(0.0) + 0.1);
    let (s, _, b) = svc
        .post("/v1/trains", json!({"site_id": f.site, "signals": moved}))
        .await;
    invalid(s, &b, "signals.pairs[2].x_m");
    let mut passage = f.sim.clone();
    passage["vehicles"] = json!([
        {"vehicle": "alfa-pendular", "first_axle": 0, "axle_count": 4},
        {"vehicle": "freight-wagon", "first_axle": 4, "axle_count": u64::MAX}
    ]);
    let (s, _, b) = svc
        .post("/v1/trains", json!({"site_id": f.site, "passage": passage}))
        .await;
    invalid(s, &b, "passage.vehicles[1].axle_count");
    let (s, _, b) = svc
        .post(
            &format!("/v1/trains?confidence=0.9&site_id={}", f.site),
            json!({"site_id": f.site, "simulation_id": sim}),
        )
        .await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{b}");
    assert_eq!(b["field"], "site_id", "{b}");
    // A train is not one vehicle: /v1/estimates refuses it, inline or stored.
    let (s, _, b) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": f.cals[1], "simulation_id": sim}),
        )
        .await;
    invalid(s, &b, "simulation_id");
    let (s, _, b) = svc
        .post(
            "/v1/estimates",
            json!({"calibration_id": f.cals[1], "passage": f.sim}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");
    assert!(
        b["detail"]
            .as_str()
            .is_some_and(|d| d.contains("whole train")),
        "{b}"
    );
    // Simulations: a vehicle and a train, loads beside a train, an unknown vehicle in one.
    let base = json!({"speed_mps": 30.0, "profile": {"track_class": 7, "seed": 1}});
    let with = |extra: Value| {
        let mut b = base.clone();
        if let (Some(o), Some(e)) = (b.as_object_mut(), extra.as_object()) {
            o.extend(e.clone());
        }
        b
    };
    let train = json!({"vehicles": [{"vehicle": "freight-wagon"}, {"vehicle": "no-such-wagon"}]});
    for (body, field) in [
        (
            with(json!({"vehicle": "freight-wagon", "train": train})),
            "train",
        ),
        (
            with(
                json!({"train": {"vehicles": [{"vehicle": "freight-wagon"}]}, "axle_loads_n": [1.0, 2.0]}),
            ),
            "axle_loads_n",
        ),
        (with(json!({"train": train})), "train.vehicles[1].vehicle"),
        (with(json!({})), "vehicle"),
        (
            with(
                json!({"train": {"vehicles": [{"vehicle": "freight-wagon"}, {"vehicle": "freight-wagon", "gap_m": -1.0}]}}),
            ),
            "train.vehicles[1].gap_m",
        ),
    ] {
        let (s, _, b) = svc.post("/v1/simulations", body).await;
        invalid(s, &b, field);
    }
    let (_, all) = svc.get("/v1/trains").await;
    assert_eq!(all["items"], json!([]), "a refused train was stored");
    svc.stop().await;
}

/// The sum of the weighed vehicles' `estimate_n` of a stored train, and how many there are.
fn weighed_sum(t: &Value) -> (f64, usize) {
    let v = t["vehicles"].as_array().expect("vehicles");
    let w: Vec<f64> = v.iter().filter_map(|v| v["estimate_n"].as_f64()).collect();
    (w.iter().sum(), w.len())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_train_with_an_uncalibrated_type_is_partly_weighed_and_one_with_none_refused_once() {
    let svc = Svc::start(2, 0).await;
    let f = fixture(&svc).await;
    // Only the Alfa band: the Alfa is weighed, the three wagons are not.
    let t = post_ok(
        &svc,
        "/v1/trains",
        json!({"site_id": f.site, "calibration_ids": [f.cals[0]], "simulation_id": f.sim["id"]}),
        StatusCode::CREATED,
    )
    .await;
    assert_eq!(t["train"]["complete"], false, "{t}");
    assert_eq!(t["train"]["vehicle_count"], 4);
    assert_eq!(t["train"]["weighed_vehicle_count"], 1);
    assert_eq!(t["train"]["axle_count"], 10);
    assert_eq!(t["train"]["weighed_axle_count"], 4);
    let (sum, n) = weighed_sum(&t);
    assert_eq!(n, 1);
    let total = t["train"]["estimate_n"].as_f64().expect("total");
    assert!((total - sum).abs() <= 1e-9 * sum, "{total} vs {sum}");
    assert!(t["vehicles"][0]["unweighed"].is_null(), "{t}");
    for p in 1..4 {
        let v = &t["vehicles"][p];
        assert!(v["estimate_n"].is_null() && v["min_n"].is_null(), "{v}");
        assert!(v["mean_axle_load_n"].is_null(), "{v}");
        assert_eq!(v["unweighed"]["reason"], "no_calibration", "{v}");
    }
    assert!((4..10).all(|i| t["axles"][i].is_null()), "{t}");
    // The unweighed vehicles are one warning listing them.
    let warned: Vec<&Value> = t["warnings"]
        .as_array()
        .expect("warnings")
        .iter()
        .filter(|w| w["code"] == "vehicle_unweighed")
        .collect();
    assert_eq!(warned.len(), 1, "{t}");
    assert_eq!(warned[0]["vehicles"], json!([1, 2, 3]), "{t}");
    assert!(
        warned[0]["message"]
            .as_str()
            .is_some_and(|m| m.starts_with("not weighed (freight-wagon)")),
        "{warned:?}"
    );
    // Its calibration request is one the service takes: for the site, a band over the speed.
    let req = t["vehicles"][1]["unweighed"]["calibration_request"].clone();
    assert_eq!(req["site_id"], f.site.as_str(), "{req}");
    assert_eq!(req["vehicle"], "freight-wagon", "{req}");
    assert!(
        req.get("site").is_none() && req.get("track_class").is_none(),
        "{req}"
    );
    let (s, _, acc) = svc.post("/v1/calibrations", req).await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");

    // Ten wagons and no calibration of theirs: one 422, each missing type once, short.
    let ten: Vec<Value> = (0..10)
        .map(|_| json!({"vehicle": "freight-wagon"}))
        .collect();
    let sim = post_ok(
        &svc,
        "/v1/simulations",
        json!({"site_id": f.site, "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 11},
            "train": {"vehicles": ten}}),
        StatusCode::CREATED,
    )
    .await;
    let (s, _, b) = svc
        .post(
            "/v1/trains",
            json!({"site_id": f.site, "calibration_ids": [f.cals[0]], "simulation_id": sim["id"]}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{b}");
    assert_eq!(b["field"], "calibration_ids", "{b}");
    let detail = b["detail"].as_str().expect("detail");
    assert_eq!(detail.matches("freight-wagon").count(), 1, "{detail}");
    assert!(detail.len() < 400, "{} chars: {detail}", detail.len());
    svc.stop().await;
}

/// A pseudo-random baseline of a few tens of newtons: a logger's quiet record.
fn quiet(n: usize, seed: u64) -> Vec<f64> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 60.0
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_record_cut_inside_a_vehicle_weighs_the_vehicles_inside_and_says_it_is_incomplete() {
    let svc = Svc::start(2, 0).await;
    let f = fixture(&svc).await;
    // Three wagons running up, the last one over category E (25 t per axle).
    let sim = post_ok(
        &svc,
        "/v1/simulations",
        json!({"site_id": f.site, "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 11},
            "noise_n": 30.0,
            "train": {"vehicles": [
                {"vehicle": "freight-wagon", "axle_loads_n": [150000.0, 150000.0]},
                {"vehicle": "freight-wagon", "axle_loads_n": [150000.0, 150000.0]},
                {"vehicle": "freight-wagon", "axle_loads_n": [300000.0, 300000.0]}]}}),
        StatusCode::CREATED,
    )
    .await;
    let signals: Signals = serde_json::from_value(sim["signals"].clone()).expect("signals");
    let uri = format!(
        "/v1/trains?site_id={}&calibration_ids={}&line_category=E",
        f.site, f.cals[1]
    );
    // The whole record, with a second of quiet record before and after it: complete, the last
    // wagon over.
    let rate = signals.sample_rate_hz;
    let pad = rate as usize;
    let mut padded = signals.clone();
    padded.t0_s -= pad as f64 / rate;
    for (p, pair) in padded.pairs.iter_mut().enumerate() {
        let mut v = quiet(pad, p as u64);
        v.extend(&pair.load_n);
        v.extend(quiet(pad, 100 + p as u64));
        pair.load_n = v;
    }
    let (s, whole) = post_csv(&svc, &uri, &write_logger_csv(&padded)).await;
    assert_eq!(s, StatusCode::CREATED, "{whole}");
    assert_eq!(whole["train"]["complete"], true, "{whole}");
    assert_eq!(whole["overloads"]["over"][0]["position"], 2, "{whole}");

    // Cut at a line end after the last wagon's first axle has left the site and before its
    // second reaches it.
    let s_m: Vec<f64> = serde_json::from_value(sim["axle_positions_m"].clone()).expect("axles");
    let xs: Vec<f64> = signals.pairs.iter().map(|p| p.x_m).collect();
    let (x_lo, x_hi) = (xs[0], xs[xs.len() - 1]);
    let v = 30.0;
    let na = s_m.len();
    let left = (x_hi + 0.5 - s_m[na - 2]) / v;
    let arrives = (x_lo - 0.5 - s_m[na - 1]) / v;
    assert!(left < arrives, "{left} {arrives}");
    let keep = ((0.5 * (left + arrives) - signals.t0_s) * rate) as usize;
    let mut cut = signals.clone();
    for pair in cut.pairs.iter_mut() {
        pair.load_n.truncate(keep);
    }
    let (s, t) = post_csv(&svc, &uri, &write_logger_csv(&cut)).await;
    assert_eq!(s, StatusCode::CREATED, "{t}");
    assert_eq!(t["train"]["complete"], false, "{t}");
    assert_eq!(t["train"]["vehicle_count"], 3, "{t}");
    assert_eq!(t["train"]["weighed_vehicle_count"], 2, "{t}");
    let last = &t["vehicles"][2];
    assert_eq!(last["unweighed"]["reason"], "cut_by_record", "{last}");
    assert!(last["estimate_n"].is_null(), "{last}");
    assert_eq!(last["axle_count"], 1, "{last}");
    assert!(t["axles"][4].is_null(), "{t}");
    let (sum, _) = weighed_sum(&t);
    let total = t["train"]["estimate_n"].as_f64().expect("total");
    assert!((total - sum).abs() <= 1e-9 * sum, "{total} vs {sum}");
    // The overloaded wagon is not in `over`, and the warnings say why: the train is incomplete.
    assert_eq!(t["overloads"]["over"], json!([]), "{t}");
    let warnings = t["warnings"].as_array().expect("warnings");
    let has = |code: &str| warnings.iter().any(|w| w["code"] == code);
    assert!(has("train_incomplete"), "{warnings:?}");
    assert!(
        warnings.iter().any(|w| w["code"] == "record_edge"
            && w["message"]
                .as_str()
                .is_some_and(|m| m.starts_with("the record ends"))),
        "{warnings:?}"
    );
    assert!(
        warnings.iter().any(|w| w["vehicles"]
            .as_array()
            .is_some_and(|v| v.contains(&json!(2)))),
        "{warnings:?}"
    );
    svc.stop().await;
}
