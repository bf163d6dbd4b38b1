//! Three replicas of the real `railwim serve` binary on one PostgreSQL database (a throw-away
//! cluster, tests/common/pg.rs), a few hundred small calibrations and estimates spread over them by
//! concurrent clients, one replica SIGKILLed mid-run. Afterwards every acknowledged job and
//! estimate is there, every stored body is what its POST answered, identical submissions made one
//! job whichever replicas they reached, and each job was claimed exactly as often as its
//! `attempts` says and finished (its result stored) by exactly one claim, read from the three
//! replicas' logs. Without PostgreSQL installed this prints a loud SKIP, unless
//! `RAILWIM_REQUIRE_POSTGRES=1`.

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::http::{Server, http};
use serde_json::{Value, json};

/// Distinct calibration requests (seeds); each is submitted twice, to two different replicas.
const SEEDS: u64 = 150;
/// Estimates posted over the run.
const ESTIMATES: usize = 200;
/// Concurrent clients.
const CLIENTS: usize = 4;

fn calibration(seed: u64) -> Value {
    json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 25.0, "profiles": 3, "seed": seed})
}

/// The ids in the log lines of `message` (`… message job=cal_…`), counted.
fn log_counts(logs: &[String], message: &str) -> BTreeMap<String, usize> {
    let mut counts = BTreeMap::new();
    for line in logs.iter().flat_map(|l| l.lines()) {
        if !line.contains(message) {
            continue;
        }
        if let Some(rest) = line.split("job=").nth(1) {
            let id: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            *counts.entry(id).or_insert(0) += 1;
        }
    }
    counts
}

#[test]
fn three_replicas_one_killed_lose_nothing_and_run_each_job_once() {
    if common::pg::skipped_without_postgres() {
        return;
    }
    let url = common::pg::fresh_database("replicas");
    let dir = tempfile::tempdir().expect("temp dir");
    let logs: Vec<_> = (0..3)
        .map(|i| dir.path().join(format!("replica{i}.log")))
        .collect();
    // One worker each; 40 ms per profile so that calibrations are mid-run when the kill comes.
    let env = [
        ("RAILWIM_TEST_PROFILE_DELAY_MS", "40"),
        ("RAILWIM_MAX_QUEUED", "10000"),
        ("RUST_LOG", "info,sqlx=warn,tower_http=warn"),
    ];
    let mut replicas: Vec<Option<Server>> = logs
        .iter()
        .map(|log| Some(Server::start_url(&url, 1, &env, log)))
        .collect();
    let addrs: Vec<SocketAddr> = replicas.iter().flatten().map(|s| s.addr).collect();

    // What the estimates use: a calibration and a simulation, made on replica 0.
    let first = replicas[0].as_ref().expect("replica 0");
    let (s, cal) = first.post("/v1/calibrations", calibration(10_000));
    assert_eq!(s, 202, "{cal}");
    let cal_id = cal["id"].as_str().unwrap().to_string();
    let (s, sim) = first.post(
        "/v1/simulations",
        json!({"vehicle": "freight-wagon", "speed_mps": 25.0, "profile": {"track_class": 6, "seed": 9}}),
    );
    assert_eq!(s, 201, "{sim}");
    let sim_id = sim["id"].as_str().unwrap().to_string();
    first.wait_status(&cal_id, &["succeeded"]);

    // The clients: each takes the next piece of work and sends it to the next live replica; an
    // answer that never came (the killed replica) acknowledges nothing.
    let next = Arc::new(AtomicUsize::new(0));
    let killed = Arc::new(AtomicBool::new(false));
    let acked_jobs = Arc::new(Mutex::new(Vec::<(u64, String)>::new()));
    let acked_estimates = Arc::new(Mutex::new(Vec::<Value>::new()));
    let total = 2 * SEEDS as usize + ESTIMATES;
    let clients: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (next, killed) = (next.clone(), killed.clone());
            let (acked_jobs, acked_estimates) = (acked_jobs.clone(), acked_estimates.clone());
            let (addrs, cal_id, sim_id) = (addrs.clone(), cal_id.clone(), sim_id.clone());
            std::thread::spawn(move || {
                let mut refused = 0;
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= total {
                        return refused;
                    }
                    // Replica 2 is the one killed: after the kill, its share goes to the others.
                    let mut r = (i + c) % 3;
                    if r == 2 && killed.load(Ordering::Relaxed) {
                        r = i % 2;
                    }
                    // Every third piece is an estimate; the rest are calibrations, each seed sent
                    // twice, to two different replicas (i and i + 1 land on neighbours).
                    if i % 3 == 2 && i / 3 < ESTIMATES {
                        let body = json!({"calibration_id": cal_id, "simulation_id": sim_id});
                        match http(addrs[r], "POST", "/v1/estimates", Some(&body)) {
                            Ok((201, v)) => acked_estimates.lock().unwrap().push(v),
                            Ok((s, v)) => panic!("estimate on replica {r}: {s} {v}"),
                            Err(_) => refused += 1,
                        }
                    } else {
                        let seed = (i as u64 / 2) % SEEDS;
                        match http(
                            addrs[r],
                            "POST",
                            "/v1/calibrations",
                            Some(&calibration(seed)),
                        ) {
                            Ok((200 | 202, v)) => acked_jobs
                                .lock()
                                .unwrap()
                                .push((seed, v["id"].as_str().unwrap().to_string())),
                            Ok((s, v)) => panic!("calibration on replica {r}: {s} {v}"),
                            Err(_) => refused += 1,
                        }
                    }
                }
            })
        })
        .collect();

    // The kill: once a quarter of the work is acknowledged, the moment replica 2 is running a
    // calibration (it logged more starts than successes).
    let mut stall = common::Stall::default();
    loop {
        let acked = acked_jobs.lock().unwrap().len() + acked_estimates.lock().unwrap().len();
        let log = std::fs::read_to_string(&logs[2]).unwrap_or_default();
        if acked >= total / 4
            && log.matches("calibration started").count()
                > log.matches("calibration succeeded").count()
        {
            break;
        }
        // A liveness guard, not a timing bound: it trips only when nothing is acknowledged for
        // a long while (a machine loaded by a parallel build, load average 11.7, took over 120 s
        // to get a quarter of the work through).
        stall.watch(acked, "the run never got going");
        std::thread::sleep(Duration::from_millis(5));
    }
    killed.store(true, Ordering::Relaxed);
    replicas[2].take().expect("replica 2").kill();
    let refused: usize = clients.into_iter().map(|c| c.join().expect("client")).sum();

    let acked_jobs = acked_jobs.lock().unwrap().clone();
    let acked_estimates = acked_estimates.lock().unwrap().clone();
    assert!(
        acked_jobs.len() + acked_estimates.len() + refused == total,
        "every piece of work was answered or refused"
    );
    // Identical submissions made one job, whichever replicas they reached.
    let mut job_of_seed: BTreeMap<u64, String> = BTreeMap::new();
    for (seed, id) in &acked_jobs {
        let known = job_of_seed.entry(*seed).or_insert_with(|| id.clone());
        assert_eq!(known, id, "seed {seed} made two jobs");
    }
    let jobs: BTreeSet<String> = job_of_seed.values().cloned().collect();

    // Every acknowledged job succeeds on the two replicas left (replica 2's running job is
    // re-queued when its lease expires).
    let live = replicas[0].as_ref().expect("replica 0");
    for id in &jobs {
        let j = live.wait_status(id, &["succeeded", "failed", "cancelled"]);
        assert_eq!(j["status"], "succeeded", "{id}: {j}");
    }
    // Every acknowledged estimate is stored as its POST answered it, on either replica.
    for (k, est) in acked_estimates.iter().enumerate() {
        let id = est["id"].as_str().unwrap();
        let on = replicas[k % 2].as_ref().expect("replica");
        assert_eq!(&on.get_ok(&format!("/v1/estimates/{id}")), est);
    }
    // The lists agree: every job once, every estimate once.
    let mut listed_jobs = Vec::new();
    let mut cursor = String::new();
    loop {
        let page = live.get_ok(&format!("/v1/calibrations?limit=500{cursor}"));
        for item in page["items"].as_array().unwrap() {
            listed_jobs.push(item["id"].as_str().unwrap().to_string());
        }
        match page["next_cursor"].as_str() {
            Some(c) => cursor = format!("&cursor={c}"),
            None => break,
        }
    }
    let listed: BTreeSet<String> = listed_jobs.iter().cloned().collect();
    assert_eq!(listed.len(), listed_jobs.len(), "a job listed twice");
    assert!(jobs.is_subset(&listed));
    // Each job was claimed as often as its attempts say, and finished by exactly one claim.
    let texts: Vec<String> = logs
        .iter()
        .map(|l| std::fs::read_to_string(l).unwrap_or_default())
        .collect();
    let started = log_counts(&texts, "calibration started");
    let succeeded = log_counts(&texts, "calibration succeeded");
    // (The killed replica, one worker, may have claimed a job and died before logging it, or
    // stored a result and died before logging that: at most one line of each is missing.)
    let (mut retried, mut unlogged_claims, mut unlogged_results) = (0, 0, 0);
    for id in jobs.iter().chain(std::iter::once(&cal_id)) {
        let j = live.job(id);
        let attempts = j["attempts"].as_u64().unwrap() as usize;
        let claims = started.get(id).copied().unwrap_or(0);
        assert!(claims <= attempts, "{id} logged {claims} claims: {j}");
        unlogged_claims += attempts - claims;
        let results = succeeded.get(id).copied().unwrap_or(0);
        assert!(results <= 1, "{id} finished {results} times: {j}");
        unlogged_results += 1 - results;
        retried += usize::from(attempts > 1);
    }
    assert!(unlogged_claims <= 1, "{unlogged_claims} claims not logged");
    // The kill landed mid-run: the job replica 2 was running went to another replica.
    assert!(retried >= 1, "no job was running on the killed replica");
    assert!(
        unlogged_results <= 1,
        "{unlogged_results} results not logged"
    );
    let health = live.get_ok("/health");
    assert_eq!(health["queue"], json!({"queued": 0, "running": 0}));
    eprintln!(
        "replicas: {} jobs ({} submissions, {retried} run again after the kill), {} estimates acknowledged, {refused} requests refused by the killed replica",
        jobs.len(),
        acked_jobs.len(),
        acked_estimates.len()
    );
}
