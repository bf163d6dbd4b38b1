//! Deleting stored documents, and retention (docs/deploy.md "Retention"), on both engines:
//! `pg::retention` runs the same on PostgreSQL.

use crate::common;
use axum::http::StatusCode;
use common::svc::Svc;
use railwim::service::clock::now_ms;
use railwim::service::retention::retain_before;
use serde_json::{Value, json};

/// A stored simulation of a freight wagon at a 20 kHz logger (a large body, as a site's are).
async fn simulation(svc: &Svc, seed: u64) -> String {
    let (s, _, v) = svc
        .post(
            "/v1/simulations",
            json!({"vehicle": "freight-wagon", "speed_mps": 30.0, "sample_rate_hz": 20000.0,
                "profile": {"track_class": 6, "seed": seed}}),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{v}");
    v["id"].as_str().expect("id").to_string()
}

fn problem(bytes: &[u8]) -> Value {
    serde_json::from_slice(bytes).expect("a problem+json body")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_deleted_document_is_gone_and_a_second_delete_is_a_404() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let id = simulation(&svc, 1).await;
    let uri = format!("/v1/simulations/{id}");
    let (s, body) = svc.delete(&uri).await;
    assert_eq!(s, StatusCode::NO_CONTENT);
    assert!(body.is_empty());
    assert_eq!(svc.get(&uri).await.0, StatusCode::NOT_FOUND);
    let (s, body) = svc.delete(&uri).await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    assert_eq!(
        problem(&body)["detail"],
        format!("no simulation with id \"{id}\"")
    );
    for (uri, what) in [
        ("/v1/estimates/est_nothing", "estimate"),
        ("/v1/trains/trn_nothing", "train"),
        ("/v1/simulations/sim_nothing", "simulation"),
    ] {
        let (s, body) = svc.delete(uri).await;
        assert_eq!(s, StatusCode::NOT_FOUND, "{uri}");
        assert!(
            problem(&body)["detail"]
                .as_str()
                .is_some_and(|d| d.starts_with(&format!("no {what} with id"))),
            "{uri}"
        );
    }
    // A list is not deleted whole.
    assert_eq!(
        svc.delete("/v1/simulations").await.0,
        StatusCode::METHOD_NOT_ALLOWED
    );
    svc.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn retention_deletes_what_is_older_and_gives_the_space_back() {
    if common::pg::skipped() {
        return;
    }
    let svc = Svc::start(1, 0).await;
    let store = svc.store();
    let empty = store.size_bytes().await.expect("size");
    let ids: Vec<String> = {
        let mut ids = Vec::new();
        for seed in 0..8 {
            ids.push(simulation(&svc, seed).await);
        }
        ids
    };
    let full = store.size_bytes().await.expect("size");
    assert!(full > empty, "{full} after 8 simulations, {empty} empty");
    // Nothing was stored more than an hour ago: nothing goes.
    let kept = retain_before(store, now_ms() - 3_600_000)
        .await
        .expect("pass");
    assert_eq!(kept.total(), 0);
    for id in &ids {
        assert_eq!(
            svc.get(&format!("/v1/simulations/{id}")).await.0,
            StatusCode::OK
        );
    }
    // Everything was stored before a minute from now: every simulation goes, and only they.
    let gone = retain_before(store, now_ms() + 60_000).await.expect("pass");
    assert_eq!(gone.0, [0, 8, 0]);
    for id in &ids {
        assert_eq!(
            svc.get(&format!("/v1/simulations/{id}")).await.0,
            StatusCode::NOT_FOUND
        );
    }
    let after = store.size_bytes().await.expect("size");
    if common::pg::on_postgres() {
        // PostgreSQL's files do not shrink; the freed space is reused: the same again takes
        // (nearly) no more room than the first time.
        for seed in 0..8 {
            simulation(&svc, seed).await;
        }
        let again = store.size_bytes().await.expect("size");
        eprintln!(
            "PostgreSQL: empty {empty}, 8 simulations {full}, after retention {after}, 8 again {again} bytes"
        );
        assert!(
            again - empty < (full - empty) * 3 / 2,
            "the space was not reused: {again} after the same again, {full} the first time, {empty} empty"
        );
    } else {
        eprintln!("SQLite: empty {empty}, 8 simulations {full}, after retention {after} bytes");
        assert!(
            after - empty < (full - empty) / 10,
            "the space was not given back: {after} after retention, {full} before, {empty} empty"
        );
    }
    svc.stop().await;
}
