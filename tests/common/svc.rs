//! One request through the service's router in-process (`tower::ServiceExt::oneshot`), for the
//! tests that do not need a real socket.

use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Method, Request, StatusCode, header};
use railwim::service::jobs::QueueConfig;
use railwim::service::{ServiceHandle, app_with};
use serde_json::Value;
use tower::ServiceExt;

/// Sends `method uri` with optional extra headers and a JSON body; returns status, headers, bytes.
pub async fn oneshot(
    router: &Router,
    method: &str,
    uri: &str,
    headers: &[(&str, &str)],
    body: Option<Value>,
) -> (StatusCode, HeaderMap, Vec<u8>) {
    let mut b = Request::builder().method(method).uri(uri);
    for (k, v) in headers {
        b = b.header(*k, *v);
    }
    let body = match body {
        Some(v) => {
            b = b.header(header::CONTENT_TYPE, "application/json");
            Body::from(v.to_string())
        }
        None => Body::empty(),
    };
    let res = router
        .clone()
        .oneshot(b.body(body).expect("request"))
        .await
        .expect("infallible");
    let (parts, body) = res.into_parts();
    let bytes = axum::body::to_bytes(body, usize::MAX).await.expect("body");
    (parts.status, parts.headers, bytes.to_vec())
}

/// The body as JSON (`null` when empty); a body that is not JSON fails the test.
pub fn json_body(uri: &str, bytes: &[u8]) -> Value {
    if bytes.is_empty() {
        Value::Null
    } else {
        serde_json::from_slice(bytes).unwrap_or_else(|e| panic!("{uri}: not JSON ({e}): {bytes:?}"))
    }
}

/// A service on a fresh database (a SQLite file in a temp dir, or a PostgreSQL database for a test
/// under `pg::`), driven in-process, with real workers.
pub struct Svc {
    pub router: Router,
    handle: Option<ServiceHandle>,
    _dir: tempfile::TempDir,
}

impl Svc {
    /// A service on a fresh database; `profile_delay_ms` slows every calibration profile so that a
    /// job is surely queued or running when the test acts on it.
    pub async fn start(workers: usize, profile_delay_ms: u64) -> Svc {
        let dir = tempfile::tempdir().expect("temp dir");
        // SQLite, or a fresh PostgreSQL database for a test under `pg::` (common/pg.rs).
        let url = super::pg::test_db(dir.path(), "api.db");
        #[allow(unused_mut)]
        let mut cfg = QueueConfig {
            heartbeat: Duration::from_millis(200),
            ..QueueConfig::default()
        };
        // The delay is a test hook: only a build with `--features test-hooks` has it.
        #[cfg(feature = "test-hooks")]
        {
            cfg.profile_delay = Duration::from_millis(profile_delay_ms);
        }
        #[cfg(not(feature = "test-hooks"))]
        assert_eq!(
            profile_delay_ms, 0,
            "a profile delay needs --features test-hooks"
        );
        let (router, handle) = app_with(&url, workers, cfg).await.expect("service starts");
        assert_eq!(
            handle.store.postgres_pool().is_some(),
            super::pg::on_postgres(),
            "the service runs on the engine this test binary is for"
        );
        Svc {
            router,
            handle: Some(handle),
            _dir: dir,
        }
    }

    pub async fn raw(&self, req: Request<Body>) -> (StatusCode, HeaderMap, Vec<u8>) {
        let res = self.router.clone().oneshot(req).await.expect("infallible");
        let (parts, body) = res.into_parts();
        let bytes = axum::body::to_bytes(body, usize::MAX).await.expect("body");
        (parts.status, parts.headers, bytes.to_vec())
    }

    pub async fn call(
        &self,
        method: Method,
        uri: &str,
        body: Option<Value>,
    ) -> (StatusCode, HeaderMap, Value) {
        let (status, headers, bytes) = oneshot(&self.router, method.as_str(), uri, &[], body).await;
        (status, headers, json_body(uri, &bytes))
    }

    /// The running service's store.
    pub fn store(&self) -> &railwim::service::store::Store {
        &self.handle.as_ref().expect("a running service").store
    }

    /// A `DELETE`: its status and body bytes (a `204` has none).
    pub async fn delete(&self, uri: &str) -> (StatusCode, Vec<u8>) {
        let (s, _, b) = self
            .raw(Request::delete(uri).body(Body::empty()).expect("request"))
            .await;
        (s, b)
    }

    pub async fn get(&self, uri: &str) -> (StatusCode, Value) {
        let (s, _, v) = self.call(Method::GET, uri, None).await;
        (s, v)
    }

    pub async fn post(&self, uri: &str, body: Value) -> (StatusCode, HeaderMap, Value) {
        self.call(Method::POST, uri, Some(body)).await
    }

    /// A site with six gauge pairs on each rail (docs/model.md §9), class 7: its stored document.
    pub async fn two_rail_site(&self) -> Value {
        let (s, _, site) = self
            .post(
                "/v1/sites",
                serde_json::json!({"name": "two rails", "track_class": 7,
                    "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6,
                        "gap_m": 0.25, "rails": "both"}}),
            )
            .await;
        assert_eq!(s, StatusCode::CREATED, "{site}");
        assert_eq!(site["layout"]["rails"], "both", "{site}");
        site
    }

    /// Polls a calibration until it reaches one of `states`, for as long as it makes progress
    /// ([`super::Stall`]).
    pub async fn wait_for(&self, id: &str, states: &[&str]) -> Value {
        let mut stall = super::Stall::default();
        loop {
            let (s, job) = self.get(&format!("/v1/calibrations/{id}")).await;
            assert_eq!(s, StatusCode::OK, "{job}");
            if states.contains(&job["status"].as_str().unwrap_or("")) {
                return job;
            }
            stall.watch(super::job_state(&job), id);
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    pub async fn stop(mut self) {
        if let Some(h) = self.handle.take() {
            h.shutdown().await;
        }
    }
}
