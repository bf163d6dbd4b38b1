//! Estimate requests per second and latency (p50/p99) of the REST service over loopback, at rest
//! and while two calibrations run. `cargo bench --bench service`; bounded in count and time.
//!
//! The server is the real router (`railwim::service::app`) on a temp SQLite file, served by axum
//! on 127.0.0.1; the load comes from a few client threads, each a ureq agent on a keep-alive connection,
//! posting the same small estimate request (a passage given by its readings) back to back.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

const CLIENTS: usize = 4;
const MAX_REQUESTS: usize = 20_000;
const MAX_TIME: Duration = Duration::from_secs(6);

/// One client: a ureq agent of its own, whose pool keeps its connection alive between calls.
struct Conn {
    agent: ureq::Agent,
    addr: SocketAddr,
}

impl Conn {
    fn open(addr: SocketAddr) -> Conn {
        let agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .build()
            .new_agent();
        Conn { agent, addr }
    }

    fn call(&mut self, method: &str, path: &str, body: Option<&str>) -> (u16, Vec<u8>) {
        self.call_as(method, path, "application/json", body)
    }

    fn call_as(
        &mut self,
        method: &str,
        path: &str,
        content_type: &str,
        body: Option<&str>,
    ) -> (u16, Vec<u8>) {
        let req = ureq::http::Request::builder()
            .method(method)
            .uri(format!("http://{}{path}", self.addr))
            .header("content-type", content_type)
            .body(body.unwrap_or("").to_string())
            .expect("request");
        let mut res = self.agent.run(req).expect("answer");
        let bytes = res
            .body_mut()
            .with_config()
            .limit(u64::MAX)
            .read_to_vec()
            .expect("body");
        (res.status().as_u16(), bytes)
    }

    fn json(&mut self, method: &str, path: &str, body: Option<&Value>) -> (u16, Value) {
        let b = body.map(Value::to_string);
        let (s, bytes) = self.call(method, path, b.as_deref());
        (s, serde_json::from_slice(&bytes).unwrap_or(Value::Null))
    }
}

struct Figures {
    requests: usize,
    rps: f64,
    p50_ms: f64,
    p99_ms: f64,
    max_ms: f64,
}

/// `CLIENTS` threads post `body` until `MAX_REQUESTS` in all or `MAX_TIME`.
fn load(addr: SocketAddr, body: &str) -> Figures {
    let t0 = Instant::now();
    let per_client = MAX_REQUESTS / CLIENTS;
    let threads: Vec<_> = (0..CLIENTS)
        .map(|_| {
            let body = body.to_string();
            std::thread::spawn(move || {
                let mut c = Conn::open(addr);
                let mut lat = Vec::with_capacity(per_client);
                while lat.len() < per_client && t0.elapsed() < MAX_TIME {
                    let t = Instant::now();
                    let (s, _) = c.call("POST", "/v1/estimates", Some(&body));
                    assert_eq!(s, 201, "estimate failed");
                    lat.push(t.elapsed());
                }
                lat
            })
        })
        .collect();
    let mut lat: Vec<Duration> = threads
        .into_iter()
        .flat_map(|t| t.join().expect("client"))
        .collect();
    let wall = t0.elapsed();
    lat.sort();
    let pct = |p: f64| lat[((lat.len() as f64 - 1.0) * p).round() as usize].as_secs_f64() * 1e3;
    Figures {
        requests: lat.len(),
        rps: lat.len() as f64 / wall.as_secs_f64(),
        p50_ms: pct(0.5),
        p99_ms: pct(0.99),
        max_ms: pct(1.0),
    }
}

/// Median and max of `n` sequential calls of `f` (ms).
fn time_calls(n: usize, mut f: impl FnMut(usize)) -> (f64, f64) {
    let mut lat: Vec<f64> = (0..n)
        .map(|i| {
            let t = Instant::now();
            f(i);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    lat.sort_by(f64::total_cmp);
    (lat[n / 2], lat[n - 1])
}

/// Latency of submitting new calibrations (validated with the model's set-up before queueing)
/// and of synchronous simulations; `salt` keeps the requests new.
fn interactive(c: &mut Conn, salt: u64) -> ((f64, f64), (f64, f64)) {
    let mut submitted = Vec::new();
    let submit = time_calls(10, |i| {
        let req = json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 30.0, "profiles": 2,
                         "seed": salt + i as u64});
        let (s, acc) = c.json("POST", "/v1/calibrations", Some(&req));
        assert_eq!(s, 202, "{acc}");
        submitted.push(acc["id"].as_str().unwrap_or_default().to_string());
    });
    let simulate = time_calls(5, |i| {
        let req = json!({"vehicle": "alfa-pendular", "speed_mps": 40.0,
                         "profile": {"track_class": 7, "seed": salt + i as u64}});
        let (s, _) = c.json("POST", "/v1/simulations", Some(&req));
        assert_eq!(s, 201);
    });
    for id in submitted {
        c.json("DELETE", &format!("/v1/calibrations/{id}"), None);
    }
    (submit, simulate)
}

fn wait_succeeded(c: &mut Conn, id: &str) {
    let t0 = Instant::now();
    loop {
        let (_, j) = c.json("GET", &format!("/v1/calibrations/{id}"), None);
        if j["status"] == "succeeded" {
            return;
        }
        assert!(
            j["status"] != "failed" && t0.elapsed() < Duration::from_secs(120),
            "{j}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The site and the wagon calibration the train requests are weighed at.
struct TrainSite {
    site: String,
    cal_id: String,
}

fn train_site(c: &mut Conn) -> TrainSite {
    let (s, site) = c.json(
        "POST",
        "/v1/sites",
        Some(&json!({"name": "bench", "track_class": 7})),
    );
    assert_eq!(s, 201, "{site}");
    let site = site["id"].as_str().expect("site").to_string();
    let cal = json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 40.0, "profiles": 50, "seed": 1});
    let (s, acc) = c.json("POST", "/v1/calibrations", Some(&cal));
    assert_eq!(s, 202, "{acc}");
    let cal_id = acc["id"].as_str().expect("id").to_string();
    wait_succeeded(c, &cal_id);
    TrainSite { site, cal_id }
}

/// The logger artefacts of the second train request, every one at its typical size
/// (docs/validation.md "Field records"): offset, drift, hum, the 250 Hz low-pass, quantisation,
/// spikes, a dropout and a pair wired backwards.
fn bench_logger() -> Value {
    json!({"offset_n": 8000.0, "drift_n": 5000.0, "hum_n": 1000.0, "hum_hz": 50.0,
           "lowpass_hz": 250.0, "quantum_n": 50.0, "spikes": 5, "spike_n": 300000.0,
           "dropouts": [{"pair": 3, "ms": 40.0}], "flip_pairs": [2], "seed": 1})
}

/// `POST /v1/trains` with a logger CSV body: a 60-wagon freight train (120 axles, 655 m) at
/// 40 m/s, six pairs at 5 kHz, weighed at a site by a wagon calibration; sequential calls, so the
/// figure is one request's latency (parse, read, identify, weigh, store). `logger`: the record
/// simulated with those artefacts (`POST /v1/simulations` `"logger"`). Returns the axle count,
/// the CSV size (MB), p50/max (ms) and the weighed axles of the first answer.
fn train_csv_latency(
    c: &mut Conn,
    at: &TrainSite,
    logger: Option<Value>,
) -> (usize, f64, (f64, f64), usize) {
    let vehicles: Vec<Value> = (0..60)
        .map(|_| json!({"vehicle": "freight-wagon"}))
        .collect();
    let mut req = json!({"site_id": at.site, "speed_mps": 40.0, "profile": {"track_class": 7, "seed": 3},
                         "noise_n": 50.0, "train": {"vehicles": vehicles}});
    if let Some(l) = logger {
        req["logger"] = l;
    }
    let (s, sim) = c.json("POST", "/v1/simulations", Some(&req));
    assert_eq!(s, 201, "{sim}");
    let signals: railwim::wim::simulation::Signals =
        serde_json::from_value(sim["signals"].clone()).expect("signals");
    let csv = railwim::wim::logger::write_logger_csv(&signals);
    let path = format!(
        "/v1/trains?site_id={}&calibration_ids={}",
        at.site, at.cal_id
    );
    let mut weighed = 0;
    let latency = time_calls(10, |i| {
        let (s, body) = c.call_as("POST", &path, "text/csv", Some(&csv));
        assert_eq!(
            s,
            201,
            "{}",
            String::from_utf8_lossy(&body[..body.len().min(400)])
        );
        if i == 0 {
            let t: Value = serde_json::from_slice(&body).unwrap_or(Value::Null);
            weighed = t["train"]["weighed_axle_count"].as_u64().unwrap_or(0) as usize;
        }
    });
    let axles = sim["static_axle_loads_n"].as_array().map_or(0, Vec::len);
    (axles, csv.len() as f64 / 1e6, latency, weighed)
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing we need: skip then.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let url = format!("sqlite://{}", dir.path().join("bench.db").display());
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let (router, handle) = rt
        .block_on(railwim::service::app(&url, 2))
        .expect("service");
    let listener = rt
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    rt.spawn(async move { axum::serve(listener, router).await });

    let mut c = Conn::open(addr);
    let cal = json!({"vehicle": "alfa-pendular", "track_class": 7, "speed_mps": 40.0, "profiles": 50, "seed": 1});
    let (s, acc) = c.json("POST", "/v1/calibrations", Some(&cal));
    assert_eq!(s, 202, "{acc}");
    let cal_id = acc["id"].as_str().expect("id").to_string();
    wait_succeeded(&mut c, &cal_id);
    let (s, sim) = c.json(
        "POST",
        "/v1/simulations",
        Some(&json!({"vehicle": "alfa-pendular", "speed_mps": 40.0, "profile": {"track_class": 7, "seed": 3}})),
    );
    assert_eq!(s, 201);
    let body = json!({
        "calibration_id": cal_id,
        "passage": {"speed_mps": sim["speed_mps"], "pair_readings_n": sim["pair_readings_n"],
                    "unsprung_mass_kg": sim["unsprung_mass_kg"]},
    })
    .to_string();

    let rest = load(addr, &body);
    let rest_interactive = interactive(&mut c, 1_000);
    let train_at = train_site(&mut c);
    let train_clean = train_csv_latency(&mut c, &train_at, None);
    let train_logger = train_csv_latency(&mut c, &train_at, Some(bench_logger()));

    // Keep both workers busy for the whole run: a queue of large calibrations (one of 10,000
    // profiles takes a fraction of a second in release, so a hundred of them).
    let mut big = Vec::new();
    for seed in 100..200 {
        let req = json!({"vehicle": "alfa-pendular", "track_class": 5, "speed_mps": 45.0, "profiles": 10000,
                         "seed": seed, "method": "vehicle"});
        let (s, acc) = c.json("POST", "/v1/calibrations", Some(&req));
        assert_eq!(s, 202, "{acc}");
        big.push(acc["id"].as_str().expect("id").to_string());
    }
    let t0 = Instant::now();
    while c.json("GET", "/health", None).1["queue"]["running"] != 2 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the calibrations did not start"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let busy = load(addr, &body);
    let busy_interactive = interactive(&mut c, 2_000);
    let (_, health) = c.json("GET", "/health", None);
    let running_after = health["queue"]["running"].clone();
    let (_, list) = c.json("GET", "/v1/calibrations?limit=500", None);
    let finished_during = list["items"]
        .as_array()
        .map(|a| a.iter().filter(|j| j["status"] == "succeeded").count() - 1)
        .unwrap_or(0);
    for id in &big {
        c.json("DELETE", &format!("/v1/calibrations/{id}"), None);
    }

    for (name, (axles, mb, (p50, max), weighed)) in [
        ("clean record", train_clean),
        ("record with logger artefacts", train_logger),
    ] {
        println!(
            "POST /v1/trains, a {axles}-axle train as a {mb:.1} MB CSV body, {name}, at rest: p50 {p50:.0} ms, max {max:.0} ms (10 sequential calls; {weighed} axles weighed)"
        );
    }
    println!();
    println!(
        "estimate requests: POST /v1/estimates, {CLIENTS} keep-alive clients on loopback, 2 cores shared"
    );
    println!(
        "{:<34} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "", "requests", "req/s", "p50 ms", "p99 ms", "max ms"
    );
    for (name, f) in [("at rest", &rest), ("two calibrations running", &busy)] {
        println!(
            "{name:<34} {:>8} {:>9.0} {:>9.2} {:>9.2} {:>9.2}",
            f.requests, f.rps, f.p50_ms, f.p99_ms, f.max_ms
        );
    }
    println!(
        "\n{:<34} {:>22} {:>22}",
        "", "POST calibration p50/max", "POST simulation p50/max"
    );
    for (name, (sub, sim)) in [
        ("at rest", rest_interactive),
        ("two calibrations running", busy_interactive),
    ] {
        println!(
            "{name:<34} {:>13.1} / {:>6.1} {:>13.1} / {:>6.1}   ms",
            sub.0, sub.1, sim.0, sim.1
        );
    }
    println!(
        "(while loaded: 2 calibrations of 10,000 profiles running at start; {running_after} at end; {finished_during} finished during the run)"
    );
    rt.block_on(handle.shutdown());
}
