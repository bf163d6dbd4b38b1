//! Reference vehicles and the drift monitor over REST, in-process (docs/service.md "Reference
//! vehicles and drift"): references checked, stored, listed and deleted; the passages of a site
//! calibration's train type, each checked against its own train's estimate and a CUSUM computed
//! here from the definition; a 1 % gain change flagged with one `site.drifting` event in the
//! outbox; a deleted train's passage kept; tags; a new calibration resetting the monitor.
//! `pg::drift` runs the same on PostgreSQL.

use crate::common;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use common::svc::Svc;
use railwim::model::unevenness::UniformStream;
use railwim::model::vehicle::Vehicle;
use railwim::service::store::{DriftCheck, EventType, NewDriftPassage, NewEvent, NewWebhook};
use railwim::wim::logger::write_logger_csv;
use railwim::wim::simulation::Signals;
use serde_json::{Value, json};

/// A site, and a site calibration of the freight wagon at 30 m/s (6 profiles of seed `seed`).
async fn site_with_calibration(svc: &Svc) -> String {
    let (s, _, site) = svc
        .post(
            "/v1/sites",
            json!({"name": "drift", "track_class": 7,
                "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 4, "gap_m": 0.25}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{site}");
    let site = site["id"].as_str().expect("id").to_string();
    calibrate(svc, &site, 1).await;
    site
}

async fn calibrate(svc: &Svc, site: &str, seed: u64) {
    let (s, _, acc) = svc
        .post(
            "/v1/calibrations",
            json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 30.0,
                "profiles": 6, "seed": seed}),
        )
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let id = acc["id"].as_str().expect("id").to_string();
    let job = svc.wait_for(&id, &["succeeded", "failed"]).await;
    assert_eq!(job["status"], "succeeded", "{job}");
}

/// A one-wagon train simulated at the site: its passage (readings and vehicles).
async fn passage(svc: &Svc, site: &str) -> Value {
    let (s, _, sim) = svc
        .post(
            "/v1/simulations",
            json!({"site_id": site, "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 11},
                "train": {"vehicles": [{"vehicle": "freight-wagon"}]}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{sim}");
    sim
}

/// `passage` with every reading multiplied by `factor` (a gauge's gain, or a passage's scatter).
fn scaled(passage: &Value, factor: f64) -> Value {
    let mut p = passage.clone();
    for pair in p["pair_readings_n"].as_array_mut().expect("readings") {
        for r in pair.as_array_mut().expect("a pair's readings") {
            *r = json!(r.as_f64().expect("a reading") * factor);
        }
    }
    p
}

/// Weighs `passage` at the site, recorded at minute `minute` of a day; the stored train.
async fn weigh(svc: &Svc, site: &str, passage: Value, minute: u32, tags: Option<Value>) -> Value {
    let mut body = json!({"site_id": site, "passage": passage,
        "recorded_at": format!("2026-12-01T{:02}:{:02}:00Z", minute / 60, minute % 60)});
    if let Some(t) = tags {
        body["vehicle_tags"] = t;
    }
    let (s, _, train) = svc.post("/v1/trains", body).await;
    assert_eq!(s, StatusCode::CREATED, "{train}");
    train
}

async fn drift(svc: &Svc, site: &str) -> Value {
    let (s, d) = svc.get(&format!("/v1/sites/{site}/drift")).await;
    assert_eq!(s, StatusCode::OK, "{d}");
    d
}

/// The freight wagon's static axle loads (N): the reference's known loads.
fn wagon_loads() -> Vec<f64> {
    Vehicle::preset("freight-wagon")
        .expect("preset")
        .axles
        .iter()
        .map(|a| a.static_load_n)
        .collect()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn references_are_checked_stored_listed_and_deleted() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let (s, _, site) = svc
        .post(
            "/v1/sites",
            json!({"name": "refs", "track_class": 7,
                "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 4, "gap_m": 0.25}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED);
    let site = site["id"].as_str().expect("id").to_string();
    let uri = format!("/v1/sites/{site}/references");
    let loads = wagon_loads();
    // A known type's axle count is checked; each refusal names its field and stores nothing.
    for (body, field) in [
        (
            json!({"name": "w", "vehicle": "freight-wagon", "axle_loads_n": [1e5, 1e5, 1e5]}),
            "axle_loads_n",
        ),
        (
            json!({"name": "w", "vehicle": "freight-wagon", "axle_loads_n": loads, "uncertainty_rel": 0.2}),
            "uncertainty_rel",
        ),
        (
            json!({"name": "", "vehicle": "freight-wagon", "axle_loads_n": loads}),
            "name",
        ),
        (
            json!({"name": "w", "vehicle": "freight-wagon", "axle_loads_n": loads, "colour": "red"}),
            "colour",
        ),
    ] {
        let (s, _, p) = svc.post(&uri, body).await;
        assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{p}");
        assert_eq!(p["field"], field, "{p}");
    }
    let (s, _, p) = svc
        .post(
            "/v1/sites/site_nothing/references",
            json!({"name": "w", "vehicle": "freight-wagon", "axle_loads_n": loads}),
        )
        .await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{p}");
    assert_eq!(svc.get(&uri).await.1["items"], json!([]));

    let (s, h, r) = svc
        .post(
            &uri,
            json!({"name": "test wagon", "vehicle": "freight-wagon", "axle_loads_n": loads, "tag": "T1"}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{r}");
    assert!(h.contains_key("location"));
    let id = r["id"].as_str().expect("id").to_string();
    assert!(id.starts_with("ref_"), "{id}");
    assert_eq!(r["known_n"].as_f64(), Some(loads.iter().sum::<f64>()));
    assert_eq!(r["uncertainty_rel"], 0.005);
    assert_eq!(r["tag"], "T1");
    let (s, list) = svc.get(&uri).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(list["items"], json!([r]));
    let d = drift(&svc, &site).await;
    assert_eq!(d["status"], "insufficient");
    assert_eq!(d["passages"], 0);
    assert_eq!(
        svc.delete(&format!("{uri}/{id}")).await.0,
        StatusCode::NO_CONTENT
    );
    assert_eq!(
        svc.delete(&format!("{uri}/{id}")).await.0,
        StatusCode::NOT_FOUND
    );
    assert_eq!(svc.get(&uri).await.1["items"], json!([]));
    assert_eq!(
        svc.get("/v1/sites/site_nothing/drift").await.0,
        StatusCode::NOT_FOUND
    );
    svc.stop().await;
}

/// The two-sided CUSUM of the definition (docs/model.md §13), computed here over a series' z:
/// the first 20 of a reference its baseline (mean, sample sd), then S⁺ = max(0, S⁺ + u − k),
/// S⁻ = max(0, S⁻ − u − k), u = (z − mean) / sd.
fn cusum_of(zs: &[f64], k: f64) -> Vec<Option<(f64, f64)>> {
    let base = &zs[..20.min(zs.len())];
    let m = base.iter().sum::<f64>() / base.len() as f64;
    let sd = (base.iter().map(|z| (z - m).powi(2)).sum::<f64>() / (base.len() - 1) as f64).sqrt();
    let (mut hi, mut lo) = (0.0f64, 0.0f64);
    zs.iter()
        .enumerate()
        .map(|(i, z)| {
            if i < 20 {
                return None;
            }
            let u = (z - m) / sd;
            hi = (hi + u - k).max(0.0);
            lo = (lo - u - k).max(0.0);
            Some((hi, lo))
        })
        .collect()
}

/// The `site.drifting` decision is taken inside each train's transaction, on the passages stored
/// by then: two trains of one site stored at once, each with one passage, where only both
/// together trip the monitor, give exactly one event. (Decided before the transactions, each
/// would have missed the other's passage and neither written it.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trains_stored_at_once_decide_on_each_others_passages() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let store = svc.store();
    store
        .insert_webhook(&NewWebhook {
            id: "whk_once",
            url: "http://127.0.0.1:9/",
            events: "[\"site.drifting\"]",
            event_mask: EventType::SiteDrifting.bit(),
            secret: "a secret of thirty-two bytes or more....",
            site_id: Some("site_x"),
            created_ms: 1,
        })
        .await
        .expect("webhook");
    let passage = |train: &str| NewDriftPassage {
        site_id: "site_x".into(),
        reference_id: "ref_x".into(),
        train_id: train.into(),
        position: 0,
        at_ms: 1,
        estimate_n: 1e5,
        known_n: 1e5,
        uncertainty_rel: 0.005,
        residual_rel: 0.0,
        z: 0.0,
        created_ms: 1,
    };
    // The monitor trips on the second passage of the site, whichever train brings it.
    let check = |train: &'static str| DriftCheck {
        site_id: "site_x".into(),
        decide: Box::new(move |stored| {
            (stored.len() == 1).then(|| {
                NewEvent::new(
                    EventType::SiteDrifting,
                    Some("site_x"),
                    &json!({"train_id": train}),
                    1,
                )
            })
        }),
    };
    let (a, b) = tokio::join!(
        store.insert_train(
            "trn_x1",
            Some("site_x"),
            "{}",
            1,
            Vec::new(),
            vec![passage("trn_x1")],
            Some(check("trn_x1"))
        ),
        store.insert_train(
            "trn_x2",
            Some("site_x"),
            "{}",
            1,
            Vec::new(),
            vec![passage("trn_x2")],
            Some(check("trn_x2"))
        ),
    );
    a.expect("first train");
    b.expect("second train");
    let deliveries = store
        .list_deliveries("whk_once", 0, 10)
        .await
        .expect("deliveries");
    assert_eq!(deliveries.len(), 1, "{deliveries:?}");
    assert_eq!(
        store
            .drift_passages("site_x")
            .await
            .expect("passages")
            .len(),
        2
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_gain_change_is_flagged_with_one_site_drifting_event() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let site = site_with_calibration(&svc).await;
    let sim = passage(&svc, &site).await;
    let loads = wagon_loads();
    let known: f64 = loads.iter().sum();
    let (s, _, reference) = svc
        .post(
            &format!("/v1/sites/{site}/references"),
            json!({"name": "test wagon", "vehicle": "freight-wagon", "axle_loads_n": loads}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{reference}");
    let ref_id = reference["id"].as_str().expect("id").to_string();
    // A webhook of the site, subscribed to site.drifting: its deliveries are the outbox's events.
    svc.store()
        .insert_webhook(&NewWebhook {
            id: "whk_drift",
            url: "http://127.0.0.1:9/",
            events: "[\"site.drifting\"]",
            event_mask: EventType::SiteDrifting.bit(),
            secret: "a secret of thirty-two bytes or more....",
            site_id: Some(&site),
            created_ms: 1,
        })
        .await
        .expect("webhook");

    // Passages scattered by 0.4 % (as a site calibration's vehicle totals), recorded a minute
    // apart; the 20 of the baseline, then 10 more at the same gain.
    let mut noise = UniformStream::new(5, 0);
    let mut trains = Vec::new();
    for i in 0..30u32 {
        let f = 1.0 + 0.004 * noise.next_normal();
        trains.push(weigh(&svc, &site, scaled(&sim, f), i, None).await);
        let d = drift(&svc, &site).await;
        let want = if i < 19 { "insufficient" } else { "ok" };
        assert_eq!(d["status"], want, "after passage {i}: {d}");
    }
    // Then the gauges read 1 % high.
    let mut tripped_at = None;
    for i in 30..40u32 {
        let f = 1.01 * (1.0 + 0.004 * noise.next_normal());
        trains.push(weigh(&svc, &site, scaled(&sim, f), i, None).await);
        if drift(&svc, &site).await["status"] == "drifting" {
            tripped_at = Some(i);
            break;
        }
    }
    let tripped_at = tripped_at.expect("a 1 % gain change flagged within 10 passages");
    // Two passages more: still drifting, and no second event.
    for i in tripped_at + 1..tripped_at + 3 {
        let f = 1.01 * (1.0 + 0.004 * noise.next_normal());
        trains.push(weigh(&svc, &site, scaled(&sim, f), i, None).await);
    }
    let d = drift(&svc, &site).await;
    assert_eq!(d["status"], "drifting", "{d}");
    assert_eq!(
        d["since"],
        format!("2026-12-01T00:{tripped_at:02}:00.000Z"),
        "{d}"
    );
    let series = d["series"].as_array().expect("series");
    assert_eq!(series.len(), trains.len());
    assert_eq!(d["passages"], trains.len());
    assert_eq!(d["baseline_passages"], 20);

    // Each passage against its own train's estimate, from the definitions.
    let k_cusum = d["cusum_k"].as_f64().expect("k");
    let h_cusum = d["cusum_h"].as_f64().expect("h");
    let mut zs = Vec::new();
    for (p, t) in series.iter().zip(&trains) {
        let v = &t["vehicles"][0];
        assert_eq!(p["train_id"], t["id"]);
        assert_eq!(p["reference_id"], ref_id.as_str());
        assert_eq!(p["at"], t["recorded_at"]);
        let e = v["estimate_n"].as_f64().expect("weighed");
        let half = (v["max_n"].as_f64().unwrap() - v["min_n"].as_f64().unwrap()) / 2.0;
        let sigma = (half / v["k"].as_f64().unwrap()).hypot(0.005 * known);
        let z = p["z"].as_f64().unwrap();
        assert!(close(
            p["residual_rel"].as_f64().unwrap(),
            (e - known) / known,
            1e-12
        ));
        assert!(close(z, (e - known) / sigma, 1e-12), "{p}");
        zs.push(z);
    }
    for (i, (p, want)) in series.iter().zip(cusum_of(&zs, k_cusum)).enumerate() {
        match want {
            None => assert!(p["cusum_high"].is_null() && p["cusum_low"].is_null(), "{p}"),
            Some((hi, lo)) => {
                assert!(
                    close(p["cusum_high"].as_f64().unwrap(), hi, 1e-9),
                    "{i}: {p}"
                );
                assert!(
                    close(p["cusum_low"].as_f64().unwrap(), lo, 1e-9),
                    "{i}: {p}"
                );
                // It trips at the first passage past h, and not before.
                let past = hi > h_cusum || lo > h_cusum;
                assert_eq!(past && i as u32 >= tripped_at, past, "{i}: {p}");
                if i as u32 == tripped_at {
                    assert!(past);
                }
            }
        }
    }
    // The bias: the mean residual with its 95 % interval (t with n − 1, the reference's 0.5 %).
    let r: Vec<f64> = series
        .iter()
        .map(|p| p["residual_rel"].as_f64().unwrap())
        .collect();
    let n = r.len() as f64;
    let m = r.iter().sum::<f64>() / n;
    assert!(close(d["bias_rel"].as_f64().unwrap(), m, 1e-12));
    let (lo, hi) = (
        d["bias_min_rel"].as_f64().unwrap(),
        d["bias_max_rel"].as_f64().unwrap(),
    );
    assert!(lo < m && m < hi && hi - m > 1.96 * 0.005, "{d}");

    // One site.drifting event, in the outbox with its data.
    let deliveries = svc
        .store()
        .list_deliveries("whk_drift", 0, 10)
        .await
        .expect("deliveries");
    assert_eq!(deliveries.len(), 1, "{deliveries:?}");
    assert_eq!(deliveries[0].event_type, "site.drifting");
    let work = svc
        .store()
        .delivery_work(deliveries[0].seq)
        .await
        .expect("work")
        .expect("the delivery");
    let data: Value = serde_json::from_str(&work.event_data).expect("JSON");
    assert_eq!(data["site_id"], site.as_str());
    assert_eq!(data["train_id"], trains[tripped_at as usize]["id"]);
    assert_eq!(data["reference_id"], ref_id.as_str());
    assert_eq!(data["since"], d["since"]);

    // Deleting a train keeps its passage.
    let first = trains[0]["id"].as_str().unwrap();
    assert_eq!(
        svc.delete(&format!("/v1/trains/{first}")).await.0,
        StatusCode::NO_CONTENT
    );
    let after = drift(&svc, &site).await;
    assert_eq!(after["series"], d["series"]);

    // A new calibration of the type resets the monitor: a baseline to make again.
    calibrate(&svc, &site, 2).await;
    let reset = drift(&svc, &site).await;
    assert_eq!(reset["status"], "insufficient", "{reset}");
    assert_eq!(reset["passages"], 0);
    weigh(&svc, &site, scaled(&sim, 1.0), 100, None).await;
    let one = drift(&svc, &site).await;
    assert_eq!(one["passages"], 1);
    assert_eq!(one["baseline_passages"], 1);
    // Deleting the reference forgets its passages.
    assert_eq!(
        svc.delete(&format!("/v1/sites/{site}/references/{ref_id}"))
            .await
            .0,
        StatusCode::NO_CONTENT
    );
    assert_eq!(drift(&svc, &site).await["passages"], 0);
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tagged_reference_matches_only_its_tag_and_passages_follow_recorded_at() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let site = site_with_calibration(&svc).await;
    let sim = passage(&svc, &site).await;
    let loads = wagon_loads();
    let uri = format!("/v1/sites/{site}/references");
    let (_, _, tagged) = svc
        .post(
            &uri,
            json!({"name": "tagged", "vehicle": "freight-wagon", "axle_loads_n": loads, "tag": "T1"}),
        )
        .await;
    let tagged = tagged["id"].as_str().expect("id").to_string();
    // Only the tagged one: an untagged wagon is no passage of it.
    weigh(&svc, &site, scaled(&sim, 1.0), 10, None).await;
    weigh(&svc, &site, scaled(&sim, 1.0), 11, Some(json!(["T2"]))).await;
    assert_eq!(drift(&svc, &site).await["passages"], 0);
    let t1 = weigh(&svc, &site, scaled(&sim, 1.0), 12, Some(json!(["T1"]))).await;
    assert_eq!(t1["vehicle_tags"], json!(["T1"]));
    let (_, _, plain) = svc
        .post(
            &uri,
            json!({"name": "any wagon", "vehicle": "freight-wagon", "axle_loads_n": loads, "uncertainty_rel": 0.01}),
        )
        .await;
    let plain = plain["id"].as_str().expect("id").to_string();
    // Now an untagged wagon is a passage of the untagged reference; T1 still of its own. One
    // recorded earlier than the others comes first.
    weigh(&svc, &site, scaled(&sim, 1.0), 13, Some(json!([null]))).await;
    weigh(&svc, &site, scaled(&sim, 1.0), 14, Some(json!(["T1"]))).await;
    weigh(&svc, &site, scaled(&sim, 1.0), 5, None).await;
    let d = drift(&svc, &site).await;
    let got: Vec<(&str, &str)> = d["series"]
        .as_array()
        .expect("series")
        .iter()
        .map(|p| {
            (
                p["reference_id"].as_str().unwrap(),
                p["at"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            (plain.as_str(), "2026-12-01T00:05:00.000Z"),
            (tagged.as_str(), "2026-12-01T00:12:00.000Z"),
            (plain.as_str(), "2026-12-01T00:13:00.000Z"),
            (tagged.as_str(), "2026-12-01T00:14:00.000Z"),
        ]
    );
    // A train's tags must be one per vehicle, and its time RFC 3339.
    let (s, _, p) = svc
        .post(
            "/v1/trains",
            json!({"site_id": site, "passage": scaled(&sim, 1.0), "vehicle_tags": ["a", "b"]}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{p}");
    assert_eq!(p["field"], "vehicle_tags");
    let (s, _, p) = svc
        .post(
            "/v1/trains",
            json!({"site_id": site, "passage": scaled(&sim, 1.0), "recorded_at": "yesterday"}),
        )
        .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{p}");
    assert_eq!(p["field"], "recorded_at");
    assert_eq!(drift(&svc, &site).await["passages"], 4);

    // A logger's CSV file takes its tags and time as query parameters: the wagon is identified
    // from the record, and with tag T1 is a passage of the tagged reference.
    let signals: Signals = serde_json::from_value(sim["signals"].clone()).expect("signals");
    let csv = write_logger_csv(&signals);
    let post_csv = async |query: &str| {
        let req = Request::builder()
            .method("POST")
            .uri(format!("/v1/trains?site_id={site}&{query}"))
            .header(header::CONTENT_TYPE, "text/csv")
            .body(Body::from(csv.clone()))
            .expect("request");
        let (s, _, bytes) = svc.raw(req).await;
        (s, common::svc::json_body("/v1/trains", &bytes))
    };
    let (s, t) = post_csv("vehicle_tags=T1&recorded_at=2026-12-01T00:20:00Z").await;
    assert_eq!(s, StatusCode::CREATED, "{t}");
    assert_eq!(t["vehicles"][0]["identification"], "identified", "{t}");
    assert_eq!(t["vehicle_tags"], json!(["T1"]));
    assert_eq!(t["recorded_at"], "2026-12-01T00:20:00.000Z");
    let d = drift(&svc, &site).await;
    assert_eq!(d["passages"], 5);
    assert_eq!(d["series"][4]["reference_id"], tagged.as_str());
    assert_eq!(d["series"][4]["train_id"], t["id"]);
    let (s, p) = post_csv("vehicle_tags=T1&recorded_at=noon").await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{p}");
    assert_eq!(p["field"], "recorded_at");
    svc.stop().await;
}
