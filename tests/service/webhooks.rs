//! Events and webhooks (docs/service.md "Events and webhooks"): the real `railwim serve` binary
//! delivering to a receiver of the test's own (a small HTTP server on a thread) that fails, hangs
//! and recovers as each test scripts it; the outbox and the claims on the store itself. On a
//! SQLite file here; `pg::webhooks` (tests/service/pg/) runs the same tests on PostgreSQL, and
//! the two-replica test runs on PostgreSQL only.
//!
//! No test measures time: each waits on progress ([`common::Stall`]), and the backoff is shortened
//! through `RAILWIM_WEBHOOK_BACKOFF_MS`.

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::http::{Server, request};
use serde_json::{Value, json};

const SECRET: &str = "the receiver's secret, 41 bytes of it....";

// --- the receiver ------------------------------------------------------------------------------

/// One request the receiver got.
#[derive(Debug, Clone)]
struct Got {
    path: String,
    headers: BTreeMap<String, String>,
    body: Vec<u8>,
}

impl Got {
    fn header(&self, name: &str) -> &str {
        self.headers.get(name).map_or("", String::as_str)
    }
    fn json(&self) -> Value {
        serde_json::from_slice(&self.body).expect("a delivery's body is JSON")
    }
}

/// What the receiver does with a request: answer this status, or hold it without answering until
/// the test releases it (then drop the connection).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Answer {
    Status(u16),
    Hold,
}

type Script = Box<dyn Fn(usize, &Got, &[Got]) -> Answer + Send>;

/// A receiver on a loopback port, one request at a time, keeping every request it got.
struct Receiver {
    addr: SocketAddr,
    got: Arc<Mutex<Vec<Got>>>,
    holding: Arc<AtomicBool>,
    release: Arc<AtomicBool>,
}

fn read_request(stream: &mut TcpStream) -> Option<Got> {
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .ok()?;
    let mut reader = BufReader::new(stream.try_clone().ok()?);
    let mut line = String::new();
    reader.read_line(&mut line).ok()?;
    let path = line.split_whitespace().nth(1)?.to_string();
    let mut headers = BTreeMap::new();
    loop {
        let mut h = String::new();
        reader.read_line(&mut h).ok()?;
        let h = h.trim_end();
        if h.is_empty() {
            break;
        }
        let (k, v) = h.split_once(':')?;
        headers.insert(k.trim().to_ascii_lowercase(), v.trim().to_string());
    }
    let len: usize = headers.get("content-length")?.parse().ok()?;
    let mut body = vec![0; len];
    reader.read_exact(&mut body).ok()?;
    Some(Got {
        path,
        headers,
        body,
    })
}

impl Receiver {
    fn start(script: Script) -> Receiver {
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
        let addr = listener.local_addr().expect("addr");
        let got: Arc<Mutex<Vec<Got>>> = Arc::default();
        let holding = Arc::new(AtomicBool::new(false));
        let release = Arc::new(AtomicBool::new(false));
        let (g, h, r) = (got.clone(), holding.clone(), release.clone());
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                let Ok(mut stream) = stream else { continue };
                let Some(req) = read_request(&mut stream) else {
                    continue;
                };
                let answer = {
                    let mut all = g.lock().expect("lock");
                    let answer = script(all.len(), &req, &all);
                    all.push(req);
                    answer
                };
                match answer {
                    Answer::Status(code) => {
                        let _ = write!(
                            stream,
                            "HTTP/1.1 {code} Scripted\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
                        );
                    }
                    Answer::Hold => {
                        h.store(true, Ordering::SeqCst);
                        while !r.load(Ordering::SeqCst) {
                            std::thread::sleep(Duration::from_millis(10));
                        }
                    }
                }
            }
        });
        Receiver {
            addr,
            got,
            holding,
            release,
        }
    }

    fn got(&self) -> Vec<Got> {
        self.got.lock().expect("lock").clone()
    }

    fn url(&self) -> String {
        format!("http://{}/hook", self.addr)
    }
}

// --- the checks --------------------------------------------------------------------------------

/// HMAC-SHA256 (RFC 2104) written out over SHA-256: the test's own, sharing no code with the
/// service's.
fn hmac_sha256_hex(key: &[u8], msg: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    let mut k = [0u8; 64];
    if key.len() > 64 {
        k[..32].copy_from_slice(&Sha256::digest(key));
    } else {
        k[..key.len()].copy_from_slice(key);
    }
    let pad = |x: u8| -> Vec<u8> { k.iter().map(|b| b ^ x).collect() };
    let inner = Sha256::new()
        .chain_update(pad(0x36))
        .chain_update(msg)
        .finalize();
    let outer = Sha256::new()
        .chain_update(pad(0x5c))
        .chain_update(inner)
        .finalize();
    outer.iter().map(|b| format!("{b:02x}")).collect()
}

/// Every request the receiver got is a well-formed, signed delivery of one of `events` (id →
/// type), its headers matching its body, and all requests of one event carry the same bytes.
fn check_requests(got: &[Got], events: &BTreeMap<String, String>) {
    let mut bodies: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    for g in got {
        assert_eq!(g.path, "/hook");
        let body = g.json();
        let id = body["id"].as_str().expect("id").to_string();
        assert!(
            events.contains_key(&id),
            "an event the service never listed: {body}"
        );
        assert_eq!(body["type"], events[&id].as_str(), "{body}");
        assert_eq!(g.header("x-railwim-event-id"), id);
        assert_eq!(g.header("x-railwim-event"), events[&id]);
        assert_eq!(g.header("content-type"), "application/json");
        assert_eq!(
            g.header("x-railwim-signature"),
            format!("sha256={}", hmac_sha256_hex(SECRET.as_bytes(), &g.body)),
            "the signature verifies"
        );
        assert!(body["created_at"].is_string() && body["data"].is_object());
        if let Some(first) = bodies.get(&id) {
            assert_eq!(first, &g.body, "every try of {id} posts the same bytes");
        }
        bodies.insert(id, g.body.clone());
    }
}

fn text_of(reply: &common::http::Reply) -> String {
    reply.body.to_string()
}

fn post(server: &Server, path: &str, body: Value) -> Value {
    let (s, v) = server.post(path, body);
    assert!((200..300).contains(&s), "POST {path}: {s} {v}");
    v
}

/// A site, a calibration for it, and one simulated train of two wagons whose first is at 23 t an
/// axle: over category A's 16 t whatever its interval. Returns the site and the simulation.
fn site_and_heavy_simulation(server: &Server) -> (String, String) {
    let site = post(
        server,
        "/v1/sites",
        json!({"name": "hooks", "track_class": 7,
            "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 4, "gap_m": 0.25}}),
    )["id"]
        .as_str()
        .expect("site id")
        .to_string();
    let cal = post(
        server,
        "/v1/calibrations",
        json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 30.0, "profiles": 4, "seed": 1}),
    )["id"]
        .as_str()
        .expect("calibration id")
        .to_string();
    let job = server.wait_status(&cal, &["succeeded", "failed", "cancelled"]);
    assert_eq!(job["status"], "succeeded", "{job}");
    let sim = post(
        server,
        "/v1/simulations",
        json!({"site_id": site, "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 5},
            "train": {"vehicles": [
                {"vehicle": "freight-wagon", "axle_loads_n": [230000.0, 230000.0]},
                {"vehicle": "freight-wagon"}]}}),
    )["id"]
        .as_str()
        .expect("simulation id")
        .to_string();
    (site, sim)
}

/// A train weighed against `category` (none: nothing can be over).
fn train(server: &Server, site: &str, sim: &str, category: Option<&str>) -> Value {
    let mut req = json!({"site_id": site, "simulation_id": sim});
    if let Some(c) = category {
        req["line_category"] = json!(c);
    }
    post(server, "/v1/trains", req)
}

fn webhook(server: &Server, url: &str, events: &[&str]) -> String {
    let reply = request(
        server.addr,
        "POST",
        "/v1/webhooks",
        &[],
        Some(&json!({"url": url, "events": events, "secret": SECRET})),
    )
    .expect("POST /v1/webhooks");
    assert_eq!(reply.status, 201, "{}", reply.body);
    assert!(
        !text_of(&reply).contains(SECRET) && reply.body.get("secret").is_none(),
        "the secret is never echoed: {}",
        reply.body
    );
    reply.body["id"].as_str().expect("webhook id").to_string()
}

/// Every delivery of a webhook, whole (all pages).
fn deliveries(server: &Server, hook: &str) -> Vec<Value> {
    let mut out = Vec::new();
    let mut cursor = String::new();
    loop {
        let reply = request(
            server.addr,
            "GET",
            &format!("/v1/webhooks/{hook}/deliveries?limit=3{cursor}"),
            &[],
            None,
        )
        .expect("GET deliveries");
        assert_eq!(reply.status, 200, "{}", reply.body);
        assert!(!text_of(&reply).contains(SECRET));
        out.extend(
            reply.body["items"]
                .as_array()
                .expect("items")
                .iter()
                .cloned(),
        );
        match reply.body["next_cursor"].as_str() {
            Some(c) => cursor = format!("&cursor={c}"),
            None => return out,
        }
    }
}

/// Waits until `hook` has `n` deliveries, all delivered, for as long as they make progress.
fn wait_delivered(server: &Server, hook: &str, n: usize) -> Vec<Value> {
    let mut stall = common::Stall::default();
    loop {
        let all = deliveries(server, hook);
        if all.len() == n && all.iter().all(|d| d["state"] == "delivered") {
            return all;
        }
        assert!(
            all.iter().all(|d| d["state"] != "failed"),
            "a delivery was given up: {all:?}"
        );
        stall.watch(Value::Array(all), "deliveries");
        std::thread::sleep(Duration::from_millis(30));
    }
}

fn events_of(deliveries: &[Value]) -> BTreeMap<String, String> {
    deliveries
        .iter()
        .map(|d| {
            (
                d["event_id"].as_str().expect("event_id").to_string(),
                d["type"].as_str().expect("type").to_string(),
            )
        })
        .collect()
}

fn hook_env(receiver: &Receiver) -> Vec<(&'static str, String)> {
    vec![
        ("RAILWIM_WEBHOOK_ALLOW", receiver.addr.to_string()),
        ("RAILWIM_WEBHOOK_BACKOFF_MS", "50,100,200".to_string()),
    ]
}

fn start(db: &str, env: &[(&'static str, String)], log: &std::path::Path) -> Server {
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    Server::start_url(db, 1, &env, log)
}

// --- the tests ---------------------------------------------------------------------------------

#[test]
fn a_receiver_that_fails_then_recovers_gets_every_event_signed_under_one_id() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks.db");
    // The first five requests fail (503), whichever events they carry; then every one succeeds.
    let receiver = Receiver::start(Box::new(|n, _, _| {
        Answer::Status(if n < 5 { 503 } else { 204 })
    }));
    let server = start(&db, &hook_env(&receiver), &dir.path().join("server.log"));
    let hook = webhook(
        &server,
        &receiver.url(),
        &["train.overloaded", "job.failed"],
    );
    // Subscribed to nothing that happens here: it gets no delivery.
    let quiet = webhook(
        &server,
        &receiver.url(),
        &["train.badly_loaded", "wheel.flat"],
    );

    let (site, sim) = site_and_heavy_simulation(&server);
    let over: Vec<Value> = (0..3)
        .map(|_| train(&server, &site, &sim, Some("A")))
        .collect();
    for t in &over {
        assert!(
            !t["overloads"]["over"].as_array().expect("over").is_empty(),
            "{}",
            t["overloads"]
        );
    }
    // Weighed without a line category: nothing is over, no event.
    let plain = train(&server, &site, &sim, None);

    let done = wait_delivered(&server, &hook, over.len());
    let events = events_of(&done);
    assert_eq!(events.len(), over.len(), "one event per overloaded train");
    assert!(events.values().all(|t| t == "train.overloaded"));
    let got = receiver.got();
    check_requests(&got, &events);
    // The receiver got every event, the failed tries included, and nothing else.
    let received: BTreeSet<String> = got
        .iter()
        .map(|g| g.json()["id"].as_str().unwrap_or("").to_string())
        .collect();
    assert_eq!(received, events.keys().cloned().collect::<BTreeSet<_>>());
    assert!(got.len() >= over.len() + 5, "{} requests", got.len());
    // Each event names its train and the wagon over; the train weighed without a category is not
    // among them.
    let trains: BTreeSet<&str> = over.iter().filter_map(|t| t["id"].as_str()).collect();
    for g in &got {
        let data = g.json()["data"].clone();
        assert!(
            trains.contains(data["train_id"].as_str().unwrap_or("")),
            "{data}"
        );
        assert_ne!(data["train_id"], plain["id"]);
        assert_eq!(data["site_id"], site.as_str());
        assert_eq!(data["vehicles"][0]["position"], 0, "{data}");
    }
    // The deliveries list each try: the failed ones with their status and a next time, then the
    // one that succeeded.
    let mut failed_tries = 0;
    for d in &done {
        let attempts = d["attempts"].as_array().expect("attempts");
        let last = attempts.last().expect("a try");
        assert_eq!(last["status_code"], 204, "{d}");
        for a in &attempts[..attempts.len() - 1] {
            assert_eq!(a["status_code"], 503, "{d}");
            assert!(a["next_attempt_at"].is_string(), "{d}");
            failed_tries += 1;
        }
        assert_eq!(d["tries"].as_u64(), Some(attempts.len() as u64), "{d}");
        assert!(d.get("next_attempt_at").is_none(), "{d}");
    }
    assert_eq!(failed_tries, 5);
    assert!(deliveries(&server, &quiet).is_empty());

    // The list shows both webhooks, without their secret; a deleted one is gone with its
    // deliveries.
    let list = request(server.addr, "GET", "/v1/webhooks", &[], None).expect("GET");
    assert_eq!(list.status, 200);
    assert!(!text_of(&list).contains(SECRET), "{}", list.body);
    assert_eq!(list.body["items"].as_array().map(Vec::len), Some(2));
    assert_eq!(list.body["items"][0]["id"], hook.as_str());
    let (s, _) = common::http::http(server.addr, "DELETE", &format!("/v1/webhooks/{hook}"), None)
        .expect("DELETE");
    assert_eq!(s, 204);
    let (s, v) = server.get(&format!("/v1/webhooks/{hook}/deliveries"));
    assert_eq!(s, 404, "{v}");
    let (s, _) = common::http::http(server.addr, "DELETE", &format!("/v1/webhooks/{hook}"), None)
        .expect("DELETE");
    assert_eq!(s, 404);
    server.kill();
}

#[test]
fn a_badly_loaded_train_is_delivered_to_its_sites_webhooks_only() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks-sides.db");
    let receiver = Receiver::start(Box::new(|_, _, _| Answer::Status(202)));
    let server = start(&db, &hook_env(&receiver), &dir.path().join("server.log"));
    let site = post(
        &server,
        "/v1/sites",
        json!({"name": "two rails", "track_class": 7,
            "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 6, "gap_m": 0.25, "rails": "both"}}),
    )["id"]
        .as_str()
        .expect("site id")
        .to_string();
    let other = post(
        &server,
        "/v1/sites",
        json!({"name": "elsewhere", "track_class": 7}),
    )["id"]
        .as_str()
        .expect("site id")
        .to_string();
    let subscribe = |site_id: &str| {
        let reply = request(
            server.addr,
            "POST",
            "/v1/webhooks",
            &[],
            Some(
                &json!({"url": receiver.url(), "events": ["train.badly_loaded"],
                "secret": SECRET, "site_id": site_id}),
            ),
        )
        .expect("POST /v1/webhooks");
        assert_eq!(reply.status, 201, "{}", reply.body);
        assert_eq!(reply.body["site_id"], site_id);
        reply.body["id"].as_str().expect("id").to_string()
    };
    let here = subscribe(&site);
    let there = subscribe(&other);
    let cal = post(
        &server,
        "/v1/calibrations",
        json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 20.0, "profiles": 12, "seed": 1}),
    )["id"]
        .as_str()
        .expect("calibration id")
        .to_string();
    let job = server.wait_status(&cal, &["succeeded", "failed", "cancelled"]);
    assert_eq!(job["status"], "succeeded", "{job}");
    // Two wagons of 160 kN an axle: the first loaded evenly, the second 60/40 side to side (a
    // wheel-load ratio of 1.5 against the default limit of 1.25).
    let wheels = |left: f64| {
        json!([
            left * 160e3,
            (1.0 - left) * 160e3,
            left * 160e3,
            (1.0 - left) * 160e3
        ])
    };
    let sim = post(
        &server,
        "/v1/simulations",
        json!({"site_id": site, "speed_mps": 20.0, "profile": {"track_class": 7, "seed": 4},
            "train": {"vehicles": [
                {"vehicle": "freight-wagon", "wheel_loads_n": wheels(0.5)},
                {"vehicle": "freight-wagon", "wheel_loads_n": wheels(0.6)}]}}),
    )["id"]
        .as_str()
        .expect("simulation id")
        .to_string();
    let t = train(&server, &site, &sim, None);
    assert_eq!(
        t["imbalances"]["over"][0]["position"], 1,
        "{}",
        t["imbalances"]
    );
    let done = wait_delivered(&server, &here, 1);
    let events = events_of(&done);
    assert!(events.values().all(|t| t == "train.badly_loaded"));
    let got = receiver.got();
    check_requests(&got, &events);
    assert_eq!(got.len(), 1);
    let data = got[0].json()["data"].clone();
    assert_eq!(data["train_id"], t["id"]);
    assert_eq!(
        data["vehicles"],
        json!([{"position": 1, "vehicle": "freight-wagon"}]),
        "{data}"
    );
    assert!(
        deliveries(&server, &there).is_empty(),
        "another site's webhook"
    );
    server.kill();
}

/// A seen flat is judged against its site's own `impact_limits_n`: the same wagon's record, weighed
/// at a site with low limits, is a `stop` flat and delivered as `wheel.flat`; weighed at a site
/// whose limits it does not reach, it is listed with alarm `none` and causes no event.
#[test]
fn a_flat_over_its_sites_limits_is_delivered_as_wheel_flat() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks-flats.db");
    let receiver = Receiver::start(Box::new(|_, _, _| Answer::Status(204)));
    let server = start(&db, &hook_env(&receiver), &dir.path().join("server.log"));
    let site = |name: &str, plan: f64, stop: f64| {
        post(
            &server,
            "/v1/sites",
            json!({"name": name, "track_class": 7, "impact_limits_n": {"plan": plan, "stop": stop}}),
        )["id"]
            .as_str()
            .expect("site id")
            .to_string()
    };
    let low = site("low limits", 20_000.0, 40_000.0);
    let high = site("high limits", 2.0e6, 3.0e6);
    let hook = webhook(&server, &receiver.url(), &["wheel.flat"]);
    let cal = post(
        &server,
        "/v1/calibrations",
        json!({"site_id": low, "vehicle": "freight-wagon", "speed_mps": 30.0, "profiles": 4, "seed": 1}),
    )["id"]
        .as_str()
        .expect("calibration id")
        .to_string();
    let job = server.wait_status(&cal, &["succeeded", "failed", "cancelled"]);
    assert_eq!(job["status"], "succeeded", "{job}");
    // A 60 mm flat on the leading axle, its strike moved onto the centre of the third pair.
    let sim = |angle: f64| {
        post(
            &server,
            "/v1/simulations",
            json!({"site_id": low, "speed_mps": 30.0, "profile": {"track_class": 7, "seed": 1},
                "support": "discrete",
                "train": {"vehicles": [{"vehicle": "freight-wagon",
                    "flats": [{"axle": 0, "length_m": 0.06, "angle_rad": angle}]}]}}),
        )
    };
    let first = sim(0.0);
    let x2 = first["signals"]["pairs"][2]["x_m"]
        .as_f64()
        .expect("the third pair's x_m");
    let angle = common::flat_angle_onto(&first, x2);
    let p = sim(angle);
    // The raw record (a simulation given by id is weighed from its readings: not assessed).
    let weigh = |site: &str| {
        post(
            &server,
            "/v1/trains",
            json!({"site_id": site, "calibration_ids": [cal], "signals": p["signals"]}),
        )
    };
    // The high-limit site first: had it caused an event, there would be two deliveries below.
    let quiet = weigh(&high);
    let alarmed = weigh(&low);
    let flat_of = |t: &Value| {
        let f = t["flats"].as_array().expect("a flats list");
        assert_eq!(f.len(), 1, "{t}");
        f[0].clone()
    };
    let (q, a) = (flat_of(&quiet), flat_of(&alarmed));
    assert_eq!(q["alarm"], "none", "{q}");
    assert_eq!(a["alarm"], "stop", "{a}");
    // The same record read the same way: one peak, judged against two sites' limits; below the
    // default stop limit of 350 kN, so the low site's limits made it a stop.
    let peak = a["peak_n"].as_f64().expect("peak_n");
    assert_eq!(q["peak_n"].as_f64(), Some(peak));
    let axle = alarmed["axles"][0]["estimate_n"]
        .as_f64()
        .expect("the axle's static estimate");
    assert!(peak - 0.5 * axle > 40_000.0, "{peak} over {axle}");

    let done = wait_delivered(&server, &hook, 1);
    let events = events_of(&done);
    assert!(events.values().all(|t| t == "wheel.flat"), "{events:?}");
    let got = receiver.got();
    check_requests(&got, &events);
    assert_eq!(got.len(), 1);
    let data = got[0].json()["data"].clone();
    assert_eq!(data["train_id"], alarmed["id"], "{data}");
    assert_eq!(data["site_id"], low.as_str(), "{data}");
    assert_eq!(
        (
            data["flats"][0]["position"].as_u64(),
            data["flats"][0]["axle"].as_u64(),
            data["flats"][0]["alarm"].as_str()
        ),
        (Some(0), Some(0), Some("stop")),
        "{data}"
    );
    assert_eq!(data["flats"][0]["peak_n"].as_f64(), Some(peak));
    // A single estimate of the same record judges the axle against the site it names too (an
    // estimate causes no event).
    for (site, alarm) in [(&low, "stop"), (&high, "none")] {
        let e = post(
            &server,
            "/v1/estimates",
            json!({"site_id": site, "calibration_id": cal, "passage": p["signals"]}),
        );
        let impact = &e["axles"][0]["impact"];
        assert_eq!(impact["alarm"], alarm, "{e}");
        assert_eq!(impact["peak_n"].as_f64(), Some(peak), "{e}");
    }
    // Limits a site may not set are refused naming them.
    for (limits, field) in [
        (
            json!({"plan": 300000.0, "stop": 200000.0}),
            "impact_limits_n.stop",
        ),
        (
            json!({"plan": -1.0, "stop": 200000.0}),
            "impact_limits_n.plan",
        ),
        (json!({"plan": 400000.0}), "impact_limits_n.stop"),
    ] {
        let (s, v) = server.post(
            "/v1/sites",
            json!({"name": "bad limits", "impact_limits_n": limits}),
        );
        assert_eq!(s, 422, "{v}");
        assert!(
            v["field"].as_str().unwrap_or("").starts_with(field),
            "{field}: {v}"
        );
    }
    server.kill();
}

/// A calibration that fails in its worker (the `test-hooks` panic seed) is delivered as
/// `job.failed`, end to end.
#[cfg(feature = "test-hooks")]
#[test]
fn a_failed_calibration_is_delivered_as_job_failed() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks-failed.db");
    let receiver = Receiver::start(Box::new(|_, _, _| Answer::Status(200)));
    let mut env = hook_env(&receiver);
    env.push(("RAILWIM_TEST_PANIC_SEED", "666".into()));
    let server = start(&db, &env, &dir.path().join("server.log"));
    let hook = webhook(&server, &receiver.url(), &["job.failed"]);
    let id = post(
        &server,
        "/v1/calibrations",
        json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 25.0, "profiles": 5, "seed": 666}),
    )["id"]
        .as_str()
        .expect("id")
        .to_string();
    let job = server.wait_status(&id, &["failed", "succeeded"]);
    assert_eq!(job["status"], "failed", "{job}");
    let done = wait_delivered(&server, &hook, 1);
    let events = events_of(&done);
    let got = receiver.got();
    check_requests(&got, &events);
    let data = got[0].json()["data"].clone();
    assert_eq!(data["job_id"], id.as_str(), "{data}");
    assert_eq!(data["kind"], "calibration");
    assert_eq!(data["error"], job["error"], "{data}");
    server.kill();
}

#[test]
fn deliveries_pending_at_a_sigkill_are_delivered_after_the_restart() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks-kill.db");
    // The first request is answered 503; the second is held unanswered until the server is
    // killed (a try in flight at the kill); every later one succeeds.
    let receiver = Receiver::start(Box::new(|n, _, _| match n {
        0 => Answer::Status(503),
        1 => Answer::Hold,
        _ => Answer::Status(200),
    }));
    let mut env = hook_env(&receiver);
    // A short lease, so that the try in flight at the kill is taken up again soon after the
    // restart; a long wait after the first failure, so that it is still pending at the kill.
    env.push(("RAILWIM_WEBHOOK_LEASE_MS", "1500".into()));
    env.retain(|(k, _)| *k != "RAILWIM_WEBHOOK_BACKOFF_MS");
    env.push(("RAILWIM_WEBHOOK_BACKOFF_MS", "200".into()));
    let first = start(&db, &env, &dir.path().join("first.log"));
    let hook = webhook(&first, &receiver.url(), &["train.overloaded"]);
    let (site, sim) = site_and_heavy_simulation(&first);
    for _ in 0..3 {
        train(&first, &site, &sim, Some("A"));
    }
    // The kill, the moment a try is in flight (held by the receiver).
    let mut stall = common::Stall::default();
    while !receiver.holding.load(Ordering::SeqCst) {
        stall.watch(receiver.got().len(), "the receiver holds no try");
        std::thread::sleep(Duration::from_millis(10));
    }
    first.kill();
    receiver.release.store(true, Ordering::SeqCst);
    let held = receiver.got()[1].json()["id"]
        .as_str()
        .expect("id")
        .to_string();

    let second = start(&db, &env, &dir.path().join("second.log"));
    let done = wait_delivered(&second, &hook, 3);
    let events = events_of(&done);
    let got = receiver.got();
    check_requests(&got, &events);
    let received: BTreeSet<String> = got
        .iter()
        .map(|g| g.json()["id"].as_str().unwrap_or("").to_string())
        .collect();
    assert_eq!(received, events.keys().cloned().collect::<BTreeSet<_>>());
    // The try cut short by the kill counts, with no outcome; its event came again, same id.
    let again = got
        .iter()
        .filter(|g| g.json()["id"] == held.as_str())
        .count();
    assert!(again >= 2, "{held} was posted {again} times");
    let d = done
        .iter()
        .find(|d| d["event_id"] == held.as_str())
        .expect("the held event's delivery");
    let attempts = d["attempts"].as_array().expect("attempts").len() as u64;
    assert!(d["tries"].as_u64().unwrap_or(0) > attempts, "{d}");
    second.kill();
}

#[test]
fn only_listed_hosts_are_webhook_urls_and_bad_input_names_its_field() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks-allow.db");
    let env = [(
        "RAILWIM_WEBHOOK_ALLOW",
        "127.0.0.1:9,hooks.example.org".to_string(),
    )];
    let server = start(&db, &env, &dir.path().join("server.log"));
    let ok = json!({"url": "http://hooks.example.org:8080/x", "events": ["job.failed"], "secret": SECRET});
    let with = |k: &str, v: Value| {
        let mut b = ok.clone();
        b[k] = v;
        b
    };
    let mut without_secret = ok.clone();
    without_secret
        .as_object_mut()
        .expect("object")
        .remove("secret");
    let cases: Vec<(Value, &str)> = vec![
        (with("url", json!("http://evil.example.org/x")), "url"),
        (with("url", json!("http://127.0.0.1:10/x")), "url"),
        (with("url", json!("http://127.0.0.1/x")), "url"),
        (with("url", json!("https://hooks.example.org/x")), "url"),
        (with("url", json!("ftp://hooks.example.org/x")), "url"),
        (with("url", json!("hooks.example.org")), "url"),
        (
            with("url", json!("http://user:pw@hooks.example.org/x")),
            "url",
        ),
        (with("url", json!(42)), "url"),
        (
            with(
                "url",
                json!(format!("http://hooks.example.org/{}", "a".repeat(3000))),
            ),
            "url",
        ),
        (with("events", json!([])), "events"),
        (with("events", json!(["train.exploded"])), "events[0]"),
        (
            with("events", json!(["job.failed", "job.failed"])),
            "events[1]",
        ),
        (with("secret", json!("short")), "secret"),
        (without_secret, "secret"),
        (with("site_id", json!("site_none")), "site_id"),
        (with("colour", json!("red")), "colour"),
    ];
    for (body, field) in cases {
        let reply = request(server.addr, "POST", "/v1/webhooks", &[], Some(&body)).expect("POST");
        assert_eq!(reply.status, 422, "{body}: {}", reply.body);
        assert_eq!(reply.body["field"], field, "{body}: {}", reply.body);
        assert!(!text_of(&reply).contains(SECRET), "{}", reply.body);
    }
    let reply = request(server.addr, "POST", "/v1/webhooks", &[], Some(&ok)).expect("POST");
    assert_eq!(reply.status, 201, "{}", reply.body);
    assert!(!text_of(&reply).contains(SECRET));
    let (s, v) = server.get("/v1/webhooks?limit=0");
    assert_eq!((s, v["field"].as_str()), (400, Some("limit")), "{v}");
    let (s, v) = server.get("/v1/webhooks?cursor=c99");
    assert_eq!((s, v["field"].as_str()), (400, Some("cursor")), "{v}");
    let (s, v) = server.get("/v1/webhooks/whk_none/deliveries");
    assert_eq!(s, 404, "{v}");
    server.kill();

    // Without RAILWIM_WEBHOOK_ALLOW no url is allowed.
    let none = start(&db, &[], &dir.path().join("none.log"));
    let reply = request(none.addr, "POST", "/v1/webhooks", &[], Some(&ok)).expect("POST");
    assert_eq!(reply.status, 422, "{}", reply.body);
    assert_eq!(reply.body["field"], "url");
    // The webhook made before is still listed; its host is checked again at every try.
    let (s, v) = none.get("/v1/webhooks");
    assert_eq!(s, 200);
    assert_eq!(v["items"].as_array().map(Vec::len), Some(1), "{v}");
    none.kill();
}

#[test]
fn a_host_no_longer_listed_gets_no_delivery() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks-unlisted.db");
    let receiver = Receiver::start(Box::new(|_, _, _| Answer::Status(204)));
    let first = start(&db, &hook_env(&receiver), &dir.path().join("first.log"));
    let hook = webhook(&first, &receiver.url(), &["train.overloaded"]);
    let (site, sim) = site_and_heavy_simulation(&first);
    first.kill();
    // Restarted with another host listed: the webhook stays, its tries are refused before any
    // connection.
    let env = [
        ("RAILWIM_WEBHOOK_ALLOW", "127.0.0.1:9".to_string()),
        ("RAILWIM_WEBHOOK_BACKOFF_MS", "50".to_string()),
    ];
    let second = start(&db, &env, &dir.path().join("second.log"));
    train(&second, &site, &sim, Some("A"));
    let mut stall = common::Stall::default();
    let d = loop {
        let all = deliveries(&second, &hook);
        if let Some(d) = all.first()
            && d["attempts"].as_array().is_some_and(|a| a.len() >= 2)
        {
            break d.clone();
        }
        stall.watch(Value::Array(all), "deliveries");
        std::thread::sleep(Duration::from_millis(30));
    };
    assert_eq!(d["state"], "pending", "{d}");
    let error = d["attempts"][0]["error"].as_str().unwrap_or("");
    assert!(error.contains("RAILWIM_WEBHOOK_ALLOW"), "{d}");
    assert!(receiver.got().is_empty(), "an unlisted host was called");
    second.kill();
}

/// The outbox on the store itself: a job that ends failed writes its event with its final state
/// (and only then), one delivery per subscribed webhook of the right site; claims exclude each
/// other; retention deletes events with their deliveries.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_job_writes_its_event_with_its_final_state() {
    use railwim::service::store::{
        DeliveryOutcome, EventType, JobKind, JobStatus, NewEvent, NewJob, NewWebhook, Store,
    };
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let url = common::pg::test_db(dir.path(), "outbox.db");
    let store = Store::open(&url).await.expect("store");
    let hook = |id: &'static str, mask: i64, site: Option<&'static str>| NewWebhook {
        id,
        url: "http://127.0.0.1:9/",
        events: "[]",
        event_mask: mask,
        secret: SECRET,
        site_id: site,
        created_ms: 1,
    };
    let failed = EventType::JobFailed.bit();
    for w in [
        hook("whk_all", failed, None),
        hook("whk_here", failed, Some("site_here")),
        hook("whk_there", failed, Some("site_there")),
        hook("whk_trains", EventType::TrainOverloaded.bit(), None),
    ] {
        store.insert_webhook(&w).await.expect("webhook");
    }
    let count = async |hook: &str| {
        store
            .list_deliveries(hook, 0, 100)
            .await
            .expect("list")
            .len()
    };
    let job = |id: &'static str, hash: &'static str| NewJob {
        id,
        kind: JobKind::Calibration,
        request_hash: hash,
        request: r#"{"site_id": "site_here"}"#,
        vehicle_def: "{}",
        progress_total: 1,
        created_ms: 2,
    };
    // A job finished under someone else's lease writes nothing; finished under its own, failed,
    // it writes one event, delivered to the webhooks of every site and of its own.
    assert!(store.insert_job(&job("cal_a", "ha")).await.expect("insert"));
    let claimed = store.claim_next("me", 60_000).await.expect("claim");
    assert_eq!(claimed.map(|c| c.id).as_deref(), Some("cal_a"));
    let error = r#"{"message": "the vehicle is singular"}"#;
    assert!(
        !store
            .finish_job("cal_a", "not me", JobStatus::Failed, None, Some(error))
            .await
            .expect("finish")
    );
    assert_eq!(count("whk_all").await, 0);
    assert!(
        store
            .finish_job("cal_a", "me", JobStatus::Failed, None, Some(error))
            .await
            .expect("finish")
    );
    assert_eq!(
        [
            count("whk_all").await,
            count("whk_here").await,
            count("whk_there").await,
            count("whk_trains").await
        ],
        [1, 1, 0, 0]
    );
    let d = &store
        .list_deliveries("whk_here", 0, 10)
        .await
        .expect("list")[0];
    assert_eq!(d.event_type, "job.failed");
    assert_eq!(d.state, "pending");
    let work = store
        .delivery_work(d.seq)
        .await
        .expect("work")
        .expect("the delivery");
    let data: Value = serde_json::from_str(&work.event_data).expect("JSON");
    assert_eq!(
        data,
        json!({"job_id": "cal_a", "kind": "calibration", "site_id": "site_here",
            "error": {"message": "the vehicle is singular"}})
    );
    // A job that succeeds writes none.
    assert!(store.insert_job(&job("cal_b", "hb")).await.expect("insert"));
    store.claim_next("me", 60_000).await.expect("claim");
    assert!(
        store
            .finish_job("cal_b", "me", JobStatus::Succeeded, Some("{}"), None)
            .await
            .expect("finish")
    );
    assert_eq!(count("whk_all").await, 1);
    // A job whose lease expired once too often fails in the sweep, with its event.
    assert!(store.insert_job(&job("cal_c", "hc")).await.expect("insert"));
    store.claim_next("me", -1000).await.expect("claim");
    assert_eq!(store.requeue_expired(1, error).await.expect("sweep"), 1);
    assert_eq!(count("whk_all").await, 2);

    // A train's events come with its row, and only the subscribed webhooks get them.
    let ev = NewEvent::new(
        EventType::TrainOverloaded,
        Some("site_there"),
        &json!({"train_id": "trn_a"}),
        3,
    );
    store
        .insert_train(
            "trn_a",
            Some("site_there"),
            "{}",
            3,
            vec![ev],
            Vec::new(),
            None,
        )
        .await
        .expect("train");
    assert_eq!([count("whk_trains").await, count("whk_all").await], [1, 2]);

    // Claims exclude each other until the lease is given back with the outcome.
    let mine = store
        .claim_deliveries("lease-1", 60_000, 10)
        .await
        .expect("claim");
    assert_eq!(mine.len(), 5, "every pending delivery is due");
    assert!(
        store
            .claim_deliveries("lease-2", 60_000, 10)
            .await
            .expect("claim")
            .is_empty()
    );
    let outcome = DeliveryOutcome {
        state: "pending",
        retry_in_ms: Some(0),
        log: "[]",
    };
    assert!(
        !store
            .finish_delivery(mine[0], "lease-2", &outcome)
            .await
            .expect("finish")
    );
    assert!(
        store
            .finish_delivery(mine[0], "lease-1", &outcome)
            .await
            .expect("finish")
    );
    assert_eq!(
        store
            .claim_deliveries("lease-2", 60_000, 10)
            .await
            .expect("claim"),
        [mine[0]]
    );

    // Retention: events older than the bound go, and their deliveries with them.
    assert_eq!(
        railwim::service::retention::retain_events_before(&store, i64::MAX)
            .await
            .expect("retention"),
        3
    );
    assert_eq!([count("whk_all").await, count("whk_trains").await], [0, 0]);
    store.close().await;
}

/// Two replicas of the binary on one PostgreSQL database, both delivering: each try of each event
/// reaches the receiver once. The receiver fails every event's first try, so each event is tried
/// exactly twice, by whichever replica claims it.
#[test]
fn two_replicas_deliver_each_event_once_per_try() {
    // Always on PostgreSQL: run once, from the SQLite half's path (not again under `pg::`).
    if common::pg::on_postgres() || common::pg::skipped_without_postgres() {
        return;
    }
    let url = common::pg::fresh_database("hooks_replicas");
    let dir = tempfile::tempdir().expect("temp dir");
    let receiver = Receiver::start(Box::new(|_, g: &Got, before: &[Got]| {
        let id = g.header("x-railwim-event-id");
        let seen = before.iter().any(|b| b.header("x-railwim-event-id") == id);
        Answer::Status(if seen { 200 } else { 500 })
    }));
    let env = hook_env(&receiver);
    let a = start(&url, &env, &dir.path().join("a.log"));
    let b = start(&url, &env, &dir.path().join("b.log"));
    let hook = webhook(&a, &receiver.url(), &["train.overloaded"]);
    let (site, sim) = site_and_heavy_simulation(&a);
    const TRAINS: usize = 12;
    for i in 0..TRAINS {
        let server = if i % 2 == 0 { &a } else { &b };
        train(server, &site, &sim, Some("A"));
    }
    let done = wait_delivered(&b, &hook, TRAINS);
    let events = events_of(&done);
    let got = receiver.got();
    check_requests(&got, &events);
    let mut per_event: BTreeMap<String, usize> = BTreeMap::new();
    for g in &got {
        *per_event
            .entry(g.header("x-railwim-event-id").to_string())
            .or_default() += 1;
    }
    assert_eq!(per_event.len(), TRAINS);
    assert!(
        per_event.values().all(|&n| n == 2),
        "each event posted once per try: {per_event:?}"
    );
    for d in &done {
        assert_eq!(d["tries"], 2, "{d}");
        let codes: Vec<&Value> = d["attempts"]
            .as_array()
            .expect("attempts")
            .iter()
            .map(|a| &a["status_code"])
            .collect();
        assert_eq!(codes, [&json!(500), &json!(200)], "{d}");
    }
    a.kill();
    b.kill();
}

#[test]
fn webhooks_take_keys_as_every_route_does() {
    if common::pg::skipped() {
        return;
    }
    const READ: &str = "read-key-of-the-webhook-test";
    const WRITE: &str = "write-key-of-the-webhook-test";
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "hooks-keys.db");
    let env = [
        ("RAILWIM_WEBHOOK_ALLOW", "hooks.example.org".to_string()),
        ("RAILWIM_API_KEYS", format!("read:{READ},write:{WRITE}")),
    ];
    let server = start(&db, &env, &dir.path().join("server.log"));
    let body =
        json!({"url": "http://hooks.example.org/x", "events": ["job.failed"], "secret": SECRET});
    let call = |method: &str, path: &str, key: Option<&str>, body: Option<&Value>| {
        let auth = key.map(|k| format!("Bearer {k}"));
        let headers: Vec<(&str, &str)> = auth
            .as_deref()
            .map(|a| vec![("authorization", a)])
            .unwrap_or_default();
        let reply = request(server.addr, method, path, &headers, body).expect("request");
        assert!(!text_of(&reply).contains(SECRET), "{}", reply.body);
        reply
    };
    assert_eq!(call("POST", "/v1/webhooks", None, Some(&body)).status, 401);
    assert_eq!(
        call("POST", "/v1/webhooks", Some(READ), Some(&body)).status,
        403
    );
    let made = call("POST", "/v1/webhooks", Some(WRITE), Some(&body));
    assert_eq!(made.status, 201, "{}", made.body);
    let id = made.body["id"].as_str().expect("id").to_string();
    assert_eq!(call("GET", "/v1/webhooks", None, None).status, 401);
    assert_eq!(call("GET", "/v1/webhooks", Some(READ), None).status, 200);
    let deliveries = format!("/v1/webhooks/{id}/deliveries");
    assert_eq!(call("GET", &deliveries, Some(READ), None).status, 200);
    let one = format!("/v1/webhooks/{id}");
    assert_eq!(call("DELETE", &one, Some(READ), None).status, 403);
    assert_eq!(call("DELETE", &one, Some(WRITE), None).status, 204);
    server.kill();
}
