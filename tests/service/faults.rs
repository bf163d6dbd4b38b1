//! Faults and the queue cap:
//!
//! - the store refusing writes, as on a full or read-only disk, is a `503` problem with
//!   `Retry-After`, and the service recovers when the condition goes away. Root ignores file
//!   permissions, so the conditions are SQLite's own: `PRAGMA max_page_count` at the current size
//!   (SQLITE_FULL, "database or disk is full") and `PRAGMA query_only` (SQLITE_READONLY), set on
//!   every connection of the service's pools; and a real SQLITE_BUSY (a second connection holding
//!   the write lock) maps to 503 too, while a constraint violation stays a 500;
//! - a panic inside a calibration fails that job with a message and the server keeps serving
//!   (the real binary, `RAILWIM_TEST_PANIC_SEED`);
//! - SIGKILL at seeded random moments during a stream of concurrent submissions loses no
//!   acknowledged calibration, simulation or estimate (the real binary, several rounds);
//! - beyond `max_queued` queued calibrations a submission is a `429` with `Retry-After`.

// Without the `test-hooks` feature the tests that need a hook are left out, and with them some
// of the helpers only they use.
#![cfg_attr(not(feature = "test-hooks"), allow(dead_code, unused_imports))]

use crate::common;

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::Router;
use axum::http::{HeaderMap, Method, StatusCode, header};
use common::http::{Server, http};
use common::svc::{json_body, oneshot};
use railwim::service::jobs::QueueConfig;
use railwim::service::{Options, ServiceHandle, app_with_options};
use serde_json::{Value, json};

// ---------------------------------------------------------------------------------------------
// In-process service
// ---------------------------------------------------------------------------------------------

struct Svc {
    router: Router,
    handle: ServiceHandle,
    _dir: tempfile::TempDir,
}

impl Svc {
    async fn start(workers: usize, cfg: QueueConfig, max_queued: usize) -> Svc {
        let dir = tempfile::tempdir().expect("temp dir");
        let url = format!("sqlite://{}", dir.path().join("faults.db").display());
        let opts = Options {
            queue: cfg,
            max_queued,
            ..Options::from_env_without_keys()
        };
        let (router, handle) = app_with_options(&url, workers, opts)
            .await
            .expect("service starts");
        Svc {
            router,
            handle,
            _dir: dir,
        }
    }

    async fn call(
        &self,
        method: Method,
        uri: &str,
        body: Option<Value>,
    ) -> (StatusCode, HeaderMap, Value) {
        let (status, headers, bytes) = oneshot(&self.router, method.as_str(), uri, &[], body).await;
        (status, headers, json_body(uri, &bytes))
    }

    /// Runs `sql` on every connection of the service's pools (the readers and the writer): all
    /// of them are taken out at once, so each (idle or new) connection gets it, and none is
    /// created after (each pool is full).
    async fn on_every_connection(&self, sql: &str) {
        let pools = self.handle.store.sqlite_pools().expect("a SQLite store");
        let mut conns = Vec::new();
        for pool in pools {
            for _ in 0..pool.options().get_max_connections() {
                conns.push(pool.acquire().await.expect("connection"));
            }
        }
        for c in conns.iter_mut() {
            sqlx::query(sqlx::AssertSqlSafe(sql.to_string()))
                .execute(&mut **c)
                .await
                .unwrap_or_else(|e| panic!("{sql}: {e}"));
        }
    }

    async fn stop(self) {
        self.handle.shutdown().await;
    }
}

fn simulation(seed: u64) -> Value {
    json!({"vehicle": "freight-wagon", "speed_mps": 25.0, "profile": {"track_class": 6, "seed": seed}})
}

fn vehicle(name: &str) -> Value {
    json!({"name": name, "axles": [{"x_m": 0.0, "unsprung_mass_kg": 1500.0, "static_load_n": 150000.0}]})
}

fn assert_503(status: StatusCode, headers: &HeaderMap, body: &Value, what: &str) {
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{what}: {body}");
    assert_eq!(
        headers[header::CONTENT_TYPE],
        "application/problem+json",
        "{what}"
    );
    assert_eq!(
        body["type"], "urn:railwim:problem:storage-unavailable",
        "{what}"
    );
    assert_eq!(body["status"], 503, "{what}");
    let retry: u32 = headers[header::RETRY_AFTER]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!(retry >= 1, "{what}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn full_and_read_only_store_are_503_and_recover() {
    let svc = Svc::start(1, QueueConfig::default(), 100).await;
    let (s, _, before) = svc
        .call(Method::POST, "/v1/simulations", Some(simulation(1)))
        .await;
    assert_eq!(s, StatusCode::CREATED, "{before}");

    // Full: the file may not grow past its current size. A simulation (hundreds of kB of
    // signals) needs new pages.
    svc.on_every_connection("PRAGMA max_page_count = 1").await;
    for seed in 2..4 {
        let (s, h, v) = svc
            .call(Method::POST, "/v1/simulations", Some(simulation(seed)))
            .await;
        assert_503(s, &h, &v, "simulation on a full store");
        assert!(v["detail"].as_str().unwrap().contains("disk full"), "{v}");
    }
    // Reads still answer, and so does the liveness check.
    let (s, _, got) = svc
        .call(
            Method::GET,
            &format!("/v1/simulations/{}", before["id"].as_str().unwrap()),
            None,
        )
        .await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(got, before);
    let (s, _, health) = svc.call(Method::GET, "/health", None).await;
    assert_eq!(s, StatusCode::OK, "{health}");
    // Space returns: writes succeed again.
    svc.on_every_connection("PRAGMA max_page_count = 1073741823")
        .await;
    let (s, _, v) = svc
        .call(Method::POST, "/v1/simulations", Some(simulation(2)))
        .await;
    assert_eq!(s, StatusCode::CREATED, "after space returned: {v}");

    // Read-only: every write is SQLITE_READONLY.
    svc.on_every_connection("PRAGMA query_only = ON").await;
    let (s, h, v) = svc
        .call(Method::POST, "/v1/vehicles", Some(vehicle("ro")))
        .await;
    assert_503(s, &h, &v, "vehicle on a read-only store");
    assert!(v["detail"].as_str().unwrap().contains("read-only"), "{v}");
    let cal = json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 25.0, "profiles": 5, "seed": 3});
    let (s, h, v) = svc
        .call(Method::POST, "/v1/calibrations", Some(cal.clone()))
        .await;
    assert_503(s, &h, &v, "calibration on a read-only store");
    let (s, _, v) = svc.call(Method::GET, "/v1/calibrations", None).await;
    assert_eq!(s, StatusCode::OK, "{v}");
    assert_eq!(v["items"], json!([]), "nothing was queued");
    // Writable again: the same requests go through, and the calibration runs.
    svc.on_every_connection("PRAGMA query_only = OFF").await;
    let (s, _, v) = svc
        .call(Method::POST, "/v1/vehicles", Some(vehicle("rw")))
        .await;
    assert_eq!(s, StatusCode::CREATED, "{v}");
    let (s, _, acc) = svc.call(Method::POST, "/v1/calibrations", Some(cal)).await;
    assert_eq!(s, StatusCode::ACCEPTED, "{acc}");
    let id = acc["id"].as_str().unwrap().to_string();
    let mut stall = common::Stall::default();
    loop {
        let (_, _, j) = svc
            .call(Method::GET, &format!("/v1/calibrations/{id}"), None)
            .await;
        if j["status"] == "succeeded" {
            break;
        }
        assert!(j["status"] != "failed", "{j}");
        stall.watch(common::job_state(&j), &id);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    svc.stop().await;
}

#[cfg(feature = "test-hooks")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn queue_cap_is_429_with_retry_after() {
    // One worker held on its first job for a while: the rest stay queued.
    let cfg = QueueConfig {
        profile_delay: Duration::from_millis(200),
        ..QueueConfig::default()
    };
    let svc = Svc::start(1, cfg, 3).await;
    let cal = |seed: u64| json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 25.0, "profiles": 20, "seed": seed});
    let mut accepted = Vec::new();
    let mut refused = None;
    for seed in 0..8 {
        let (s, h, v) = svc
            .call(Method::POST, "/v1/calibrations", Some(cal(seed)))
            .await;
        match s {
            StatusCode::ACCEPTED => accepted.push(v["id"].as_str().unwrap().to_string()),
            StatusCode::TOO_MANY_REQUESTS => {
                refused = Some((seed, h, v));
                break;
            }
            _ => panic!("{s}: {v}"),
        }
    }
    let (seed, h, v) = refused.expect("the queue cap was never reached");
    assert_eq!(h[header::CONTENT_TYPE], "application/problem+json");
    assert_eq!(v["type"], "urn:railwim:problem:queue-full", "{v}");
    assert!(
        h[header::RETRY_AFTER]
            .to_str()
            .unwrap()
            .parse::<u32>()
            .unwrap()
            >= 1
    );
    // 3 queued (and at most one running) when it refused.
    assert!((3..=4).contains(&accepted.len()), "{accepted:?}");
    // A submission already queued still answers 200 with its job: no new work.
    let (s, _, again) = svc
        .call(Method::POST, "/v1/calibrations", Some(cal(0)))
        .await;
    assert_eq!(s, StatusCode::OK, "{again}");
    // Cancelling queued jobs makes room.
    for id in &accepted {
        let (s, _, _) = svc
            .call(Method::DELETE, &format!("/v1/calibrations/{id}"), None)
            .await;
        assert_eq!(s, StatusCode::OK);
    }
    let (s, _, v) = svc
        .call(Method::POST, "/v1/calibrations", Some(cal(seed)))
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{v}");
    let (s, _, v) = svc
        .call(
            Method::DELETE,
            &format!("/v1/calibrations/{}", v["id"].as_str().unwrap()),
            None,
        )
        .await;
    assert_eq!(s, StatusCode::OK, "{v}");
    svc.stop().await;
}

// ---------------------------------------------------------------------------------------------
// The real binary
// ---------------------------------------------------------------------------------------------

fn calibration(seed: u64, profiles: u32) -> Value {
    json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 25.0, "profiles": profiles, "seed": seed})
}

#[cfg(feature = "test-hooks")]
#[test]
fn worker_panic_fails_the_job_and_the_server_keeps_serving() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("panic.db");
    let log = dir.path().join("panic.log");
    let server = Server::start(&db, 1, &[("RAILWIM_TEST_PANIC_SEED", "666")], &log);
    let (s, bad) = server.post("/v1/calibrations", calibration(666, 20));
    assert_eq!(s, 202, "{bad}");
    let bad_id = bad["id"].as_str().unwrap().to_string();
    let job = server.wait_status(&bad_id, &["failed", "succeeded"]);
    assert_eq!(job["status"], "failed", "{job}");
    let msg = job["error"]["message"].as_str().unwrap_or("");
    assert!(msg.contains("panicked"), "{job}");
    assert_eq!(job["attempts"], 1, "a panic is not retried: {job}");
    // The process is alive and its worker takes the next job.
    let (s, good) = server.post("/v1/calibrations", calibration(7, 20));
    assert_eq!(s, 202, "{good}");
    let job = server.wait_status(good["id"].as_str().unwrap(), &["failed", "succeeded"]);
    assert_eq!(job["status"], "succeeded", "{job}");
    let (s, sim) = server.post("/v1/simulations", simulation(3));
    assert_eq!(s, 201, "{sim}");
    let (s, health) = server.get("/health");
    assert_eq!(s, 200, "{health}");
    let mut server = server;
    assert!(
        server.child.try_wait().expect("wait").is_none(),
        "the server exited"
    );
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(text.contains("panicked"), "{text}");
    server.child.kill().ok();
}

/// A small deterministic generator (xorshift64*), so that the kill moments are the same on
/// every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// What clients got a 2xx for: id → the body of the answer.
#[derive(Default)]
struct Acked {
    calibrations: Vec<String>,
    simulations: HashMap<String, Value>,
    estimates: HashMap<String, Value>,
}

const ROUNDS: usize = 10;

#[cfg(feature = "test-hooks")]
#[test]
fn sigkill_at_random_moments_loses_no_acknowledged_job() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("kill.db");
    // No queue cap in the way: this test is about kills, and a slow machine may fall behind.
    let env = [
        ("RAILWIM_TEST_PROFILE_DELAY_MS", "2"),
        ("RAILWIM_MAX_QUEUED", "100000"),
    ];
    let t_start = Instant::now();

    // A calibration and a stored passage for the estimates of every round.
    let mut server = Server::start(&db, 2, &env, &dir.path().join("round0.log"));
    let (s, base) = server.post("/v1/calibrations", calibration(1_000_000, 10));
    assert_eq!(s, 202, "{base}");
    let base_id = base["id"].as_str().unwrap().to_string();
    server.wait_status(&base_id, &["succeeded"]);
    let (s, sim) = server.post("/v1/simulations", simulation(1));
    assert_eq!(s, 201, "{sim}");
    let sim_id = sim["id"].as_str().unwrap().to_string();

    let acked = Arc::new(Mutex::new(Acked::default()));
    let seeds = Arc::new(AtomicU64::new(1));
    let mut rng = Rng(0x5eed_0fc0_ffee);
    let mut survived = 0;
    for round in 1..=ROUNDS {
        let stop = Arc::new(AtomicBool::new(false));
        let addr = server.addr;
        let mut clients = Vec::new();
        // Two submitters of calibrations, one of simulations, one of estimates.
        for kind in ["calibration", "calibration", "simulation", "estimate"] {
            let (stop, acked, seeds) = (stop.clone(), acked.clone(), seeds.clone());
            let (base_id, sim_id) = (base_id.clone(), sim_id.clone());
            clients.push(std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let seed = seeds.fetch_add(1, Ordering::Relaxed);
                    let (path, body) = match kind {
                        "calibration" => {
                            ("/v1/calibrations", calibration(seed, 10 + seed as u32 % 20))
                        }
                        "simulation" => ("/v1/simulations", simulation(seed)),
                        _ => (
                            "/v1/estimates",
                            json!({"calibration_id": base_id, "simulation_id": sim_id}),
                        ),
                    };
                    match http(addr, "POST", path, Some(&body)) {
                        Ok((s, v)) if (200..300).contains(&s) => {
                            let id = v["id"].as_str().expect("an id").to_string();
                            let mut a = acked.lock().unwrap();
                            match kind {
                                "calibration" => a.calibrations.push(id),
                                "simulation" => {
                                    a.simulations.insert(id, v);
                                }
                                _ => {
                                    a.estimates.insert(id, v);
                                }
                            }
                        }
                        Ok((s, v)) => panic!("{path}: {s} {v}"),
                        // The kill: connection refused or cut. Not acknowledged, so not counted.
                        Err(_) => std::thread::sleep(Duration::from_millis(5)),
                    }
                    if kind == "estimate" {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                }
            }));
        }
        let at = Duration::from_millis(150 + rng.below(1_200));
        std::thread::sleep(at);
        // On a busy machine the first submission of a round may not be answered yet: the kill
        // waits for one more calibration than the rounds before acknowledged (progress, not a
        // time), so that every round kills a server with work in hand: `round` in all.
        let want = round;
        let mut waited = Duration::ZERO;
        while acked.lock().unwrap().calibrations.len() < want {
            assert!(
                waited < Duration::from_secs(600),
                "round {round}: no calibration acknowledged at all"
            );
            std::thread::sleep(Duration::from_millis(10));
            waited += Duration::from_millis(10);
        }
        server.kill();
        stop.store(true, Ordering::Relaxed);
        for c in clients {
            c.join().expect("client thread");
        }

        server = Server::start(&db, 2, &env, &dir.path().join(format!("round{round}.log")));
        let a = acked.lock().unwrap();
        for id in &a.calibrations {
            let (s, j) = server.get(&format!("/v1/calibrations/{id}"));
            assert_eq!(
                s, 200,
                "round {round}: acknowledged calibration {id} lost: {j}"
            );
            assert!(
                ["queued", "running", "succeeded"].contains(&j["status"].as_str().unwrap()),
                "round {round}: {j}"
            );
        }
        for (id, body) in &a.simulations {
            let (s, v) = server.get(&format!("/v1/simulations/{id}"));
            assert_eq!(s, 200, "round {round}: acknowledged simulation {id} lost");
            assert_eq!(&v, body, "round {round}: simulation {id} changed");
        }
        for (id, body) in &a.estimates {
            let (s, v) = server.get(&format!("/v1/estimates/{id}"));
            assert_eq!(s, 200, "round {round}: acknowledged estimate {id} lost");
            assert_eq!(&v, body, "round {round}: estimate {id} changed");
        }
        eprintln!(
            "round {round}: killed after {} ms; so far {} calibrations, {} simulations, {} estimates acknowledged, all there",
            at.as_millis(),
            a.calibrations.len(),
            a.simulations.len(),
            a.estimates.len()
        );
        survived += 1;
    }

    // Every acknowledged calibration finishes, killed mid-run or not.
    let a = acked.lock().unwrap();
    let mut retried = 0;
    for id in &a.calibrations {
        let j = server.wait_status(id, &["succeeded", "failed", "cancelled"]);
        assert_eq!(j["status"], "succeeded", "{j}");
        retried += usize::from(j["attempts"].as_i64().unwrap_or(0) >= 2);
    }
    assert!(
        a.calibrations.len() >= ROUNDS,
        "too few submissions to mean anything"
    );
    assert!(!a.simulations.is_empty() && !a.estimates.is_empty());
    eprintln!(
        "{survived} of {ROUNDS} kill-restart rounds survived with nothing lost: {} calibrations (all succeeded, {retried} of them killed mid-run and run again), {} simulations, {} estimates acknowledged, in {:.1} s",
        a.calibrations.len(),
        a.simulations.len(),
        a.estimates.len(),
        t_start.elapsed().as_secs_f64()
    );
    assert_eq!(survived, ROUNDS);
    server.kill();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn busy_and_read_only_errors_map_to_503_others_to_500() {
    use railwim::service::error::ApiError;
    use railwim::service::store::sqlite::{classify, transient_cause as transient_storage_cause};
    use sqlx::ConnectOptions;
    use sqlx::sqlite::SqliteConnectOptions;
    use std::str::FromStr;

    let dir = tempfile::tempdir().expect("temp dir");
    let url = format!("sqlite://{}", dir.path().join("busy.db").display());
    let opts = SqliteConnectOptions::from_str(&url)
        .unwrap()
        .create_if_missing(true)
        .busy_timeout(Duration::ZERO);
    let mut holder = opts.connect().await.unwrap();
    sqlx::query("CREATE TABLE t (x INTEGER UNIQUE)")
        .execute(&mut holder)
        .await
        .unwrap();
    sqlx::query("BEGIN EXCLUSIVE")
        .execute(&mut holder)
        .await
        .unwrap();
    let mut other = opts.connect().await.unwrap();
    // SQLITE_BUSY: another connection holds the write lock past the busy timeout.
    let busy = sqlx::query("INSERT INTO t VALUES (1)")
        .execute(&mut other)
        .await
        .unwrap_err();
    assert_eq!(transient_storage_cause(&busy), Some("busy"), "{busy}");
    let e = ApiError::from(classify(busy));
    assert_eq!(e.status(), StatusCode::SERVICE_UNAVAILABLE);
    assert!(e.retry_after().is_some());
    sqlx::query("COMMIT").execute(&mut holder).await.unwrap();
    // SQLITE_READONLY.
    sqlx::query("PRAGMA query_only = ON")
        .execute(&mut other)
        .await
        .unwrap();
    let ro = sqlx::query("INSERT INTO t VALUES (2)")
        .execute(&mut other)
        .await
        .unwrap_err();
    assert_eq!(transient_storage_cause(&ro), Some("read-only"), "{ro}");
    sqlx::query("PRAGMA query_only = OFF")
        .execute(&mut other)
        .await
        .unwrap();
    // A constraint is the service's own fault: 500, no Retry-After.
    sqlx::query("INSERT INTO t VALUES (3)")
        .execute(&mut other)
        .await
        .unwrap();
    let dup = sqlx::query("INSERT INTO t VALUES (3)")
        .execute(&mut other)
        .await
        .unwrap_err();
    assert_eq!(transient_storage_cause(&dup), None, "{dup}");
    let e = ApiError::from(classify(dup));
    assert_eq!(e.status(), StatusCode::INTERNAL_SERVER_ERROR);
    assert!(e.retry_after().is_none());
}
