//! The real `railwim serve` binary killed and restarted on the same database: a calibration
//! running at SIGKILL finishes after the restart, no stored result is lost, and SIGTERM re-queues
//! what runs and exits cleanly. The tests' ureq client (tests/common/http.rs) talks to it. On a
//! SQLite file here; `pg::restart` (tests/service/pg/) runs the same tests on PostgreSQL (common/pg.rs).

use crate::common;

use std::process::Command;
use std::time::Duration;

use common::http::Server;
use serde_json::{Value, json};

/// Waits until every job has succeeded (a failed or cancelled one fails the test).
fn wait_all_succeeded(server: &Server, ids: &[String]) {
    for id in ids {
        let j = server.wait_status(id, &["succeeded", "failed", "cancelled"]);
        assert_eq!(j["status"], "succeeded", "{id} ended {j}");
    }
}

fn calibration(seed: u64, profiles: u32) -> Value {
    json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 25.0, "profiles": profiles, "seed": seed})
}

#[test]
fn sigkill_mid_run_then_restart_loses_nothing() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "restart.db");
    let log = dir.path().join("first.log");

    // One worker, 30 ms per profile on two rayon threads: six 80-profile jobs of about a second
    // each, so the kill lands mid-stream with jobs succeeded, one running, and the rest queued.
    let first = Server::start_url(&db, 1, &[("RAILWIM_TEST_PROFILE_DELAY_MS", "30")], &log);
    let mut ids = Vec::new();
    for seed in 0..6 {
        let (s, v) = first.post("/v1/calibrations", calibration(seed, 80));
        assert_eq!(s, 202, "{v}");
        ids.push(v["id"].as_str().unwrap().to_string());
    }
    // As soon as the first job has succeeded: a stored simulation and an estimate with it.
    first.wait_status(&ids[0], &["succeeded"]);
    let (s, sim) = first.post(
        "/v1/simulations",
        json!({"vehicle": "freight-wagon", "speed_mps": 25.0, "profile": {"track_class": 6, "seed": 9}}),
    );
    assert_eq!(s, 201, "{sim}");
    let (s, est) = first.post(
        "/v1/estimates",
        json!({"calibration_id": ids[0], "simulation_id": sim["id"]}),
    );
    assert_eq!(s, 201, "{est}");
    // Then the kill, the moment a job is seen running with some profiles done.
    let mut stall = common::Stall::default();
    let (done_before, running_id) = loop {
        let jobs: Vec<Value> = ids.iter().map(|id| first.job(id)).collect();
        let running = jobs
            .iter()
            .find(|j| j["status"] == "running" && j["progress"]["done"].as_i64().unwrap_or(0) > 0);
        if let Some(r) = running {
            let done: Vec<Value> = jobs
                .iter()
                .filter(|j| j["status"] == "succeeded")
                .cloned()
                .collect();
            break (done, r["id"].as_str().unwrap().to_string());
        }
        stall.watch(
            jobs.iter().map(common::job_state).collect::<Vec<_>>(),
            "no job ran",
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    // (Usually jobs are still queued behind it too; on a slow machine it may be the last one.
    // Either way every acknowledged job must reach succeeded after the restart.)
    first.kill();

    let second = Server::start_url(
        &db,
        1,
        &[("RAILWIM_TEST_PROFILE_DELAY_MS", "5")],
        &dir.path().join("second.log"),
    );
    // Every acknowledged job reaches succeeded; the one killed mid-run was taken up again.
    wait_all_succeeded(&second, &ids);
    let again = second.job(&running_id);
    assert!(again["attempts"].as_i64().unwrap() >= 2, "{again}");
    assert_eq!(again["progress"], json!({"done": 80, "total": 80}));
    // What was stored before the kill is still there, unchanged.
    for before in &done_before {
        let after = second.job(before["id"].as_str().unwrap());
        assert_eq!(after["result"], before["result"]);
        assert_eq!(after["finished_at"], before["finished_at"]);
    }
    assert_eq!(
        second.get_ok(&format!("/v1/simulations/{}", sim["id"].as_str().unwrap())),
        sim
    );
    assert_eq!(
        second.get_ok(&format!("/v1/estimates/{}", est["id"].as_str().unwrap())),
        est
    );
    let health = second.get_ok("/health");
    assert_eq!(health["queue"], json!({"queued": 0, "running": 0}));
    second.kill();
}

#[test]
fn sigterm_requeues_the_running_job_and_exits_cleanly() {
    if common::pg::skipped() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let db = common::pg::test_db(dir.path(), "term.db");
    let log = dir.path().join("term.log");
    // 400 profiles at 20 ms each on two rayon threads: seconds, far beyond the 300 ms grace.
    let mut server = Server::start_url(&db, 1, &[("RAILWIM_TEST_PROFILE_DELAY_MS", "20")], &log);
    let (s, v) = server.post("/v1/calibrations", calibration(42, 400));
    assert_eq!(s, 202, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    let mut stall = common::Stall::default();
    loop {
        let job = server.job(&id);
        if job["status"] == "running" {
            break;
        }
        stall.watch(common::job_state(&job), "the job never ran");
        std::thread::sleep(Duration::from_millis(10));
    }
    let pid = server.child.id().to_string();
    let term = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill -TERM");
    assert!(term.success());
    // Shutting down, the server writes its log (the re-queue, the close): it is watched.
    let mut stall = common::Stall::default();
    let status = loop {
        if let Some(st) = server.child.try_wait().expect("wait") {
            break st;
        }
        let written = std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0);
        stall.watch(written, "no exit after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "exit status {status}");
    let log_text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(log_text.contains("re-queued"), "{log_text}");

    // Restarted without the slowdown, the job runs again and finishes.
    let second = Server::start_url(
        &db,
        1,
        &[("RAILWIM_TEST_PROFILE_DELAY_MS", "0")],
        &dir.path().join("term2.log"),
    );
    wait_all_succeeded(&second, std::slice::from_ref(&id));
    assert_eq!(second.job(&id)["attempts"], 2);
    second.kill();
}

/// The kept databases of `tests/fixtures/upgrade/` (each made by `make.sh` there with the code of
/// its time, named after the newest migration it had), oldest first.
fn kept_databases() -> Vec<std::path::PathBuf> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/upgrade");
    let mut kept: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "sqlite"))
        .collect();
    kept.sort();
    kept
}

/// Every migration of `migrations/` as sqlx records it: (version, description, SHA-384 of the
/// file), in order.
fn migrations_on_disk() -> Vec<(i64, String, Vec<u8>)> {
    use sha2::Digest;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations");
    let mut all: Vec<_> = std::fs::read_dir(&dir)
        .expect("migrations/")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "sql"))
        .map(|p| {
            let name = p.file_stem().unwrap().to_str().unwrap().to_string();
            let (version, description) = name.split_once('_').expect("NNNN_name.sql");
            let sql = std::fs::read_to_string(&p).expect("migration");
            (
                version.parse::<i64>().expect("a numbered migration"),
                description.replace('_', " "),
                sha2::Sha384::digest(sql.as_bytes()).to_vec(),
            )
        })
        .collect();
    all.sort();
    all
}

/// What `_sqlx_migrations` of a SQLite file records: (version, description, checksum, success).
fn migrations_applied(db: &std::path::Path) -> Vec<(i64, String, Vec<u8>, bool)> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async {
        let url = format!("sqlite://{}", db.display());
        let pool = sqlx::SqlitePool::connect(&url)
            .await
            .expect("open the copy");
        let rows = sqlx::query_as::<_, (i64, String, Vec<u8>, bool)>(
            "SELECT version, description, checksum, success FROM _sqlx_migrations ORDER BY version",
        )
        .fetch_all(&pool)
        .await
        .expect("_sqlx_migrations");
        pool.close().await;
        rows
    })
}

/// Polls a job until it has finished, for as long as the server runs.
fn wait_job_while_alive(server: &mut Server, path: &str, log: &std::path::Path) -> Value {
    loop {
        let job = server.get_ok(path);
        if !matches!(job["status"].as_str(), Some("queued" | "running")) {
            return job;
        }
        server.assert_alive(log);
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The ids of a list's first page.
fn ids(server: &Server, path: &str) -> Vec<Value> {
    server.get_ok(path)["items"]
        .as_array()
        .expect("items")
        .iter()
        .map(|i| i["id"].clone())
        .collect()
}

/// The fields of a job that the upgrade must not change.
fn job_fields(job: &Value) -> Value {
    json!({
        "id": job["id"], "status": job["status"], "progress": job["progress"],
        "request": job["request"], "result": job["result"], "attempts": job["attempts"],
        "created_at": job["created_at"], "finished_at": job["finished_at"],
    })
}

/// A database made by the code before this change, kept as a fixture, migrates and serves
/// (docs/deploy.md "Upgrades"): the current binary starts on a copy of each kept database; every
/// stored object reads back `200` with the same ids, statuses and numbers (stored bodies byte for
/// byte, as the service promises); the lists still tell calibrations from studies; a new
/// calibration runs and a new estimate and train are stored; and `_sqlx_migrations` lists every
/// migration of `migrations/`, each succeeded, with the checksum of its file.
#[test]
fn a_kept_database_migrates_and_serves() {
    if common::pg::skipped() {
        return;
    }
    if common::pg::on_postgres() {
        // The kept databases are SQLite files; tests/service/restart.rs runs this test.
        return;
    }
    let kept = kept_databases();
    assert!(
        !kept.is_empty(),
        "no kept database in tests/fixtures/upgrade"
    );
    let expected_migrations = migrations_on_disk();
    for fixture in kept {
        let manifest: Value = serde_json::from_str(
            &std::fs::read_to_string(fixture.with_extension("json")).expect("its manifest"),
        )
        .expect("a JSON manifest");
        let dir = tempfile::tempdir().expect("temp dir");
        let db = dir.path().join("upgrade.db");
        std::fs::copy(&fixture, &db).expect("copy the kept database");
        let log = dir.path().join("upgrade.log");
        let mut server =
            Server::start_url_while_alive(&format!("sqlite://{}", db.display()), 1, &[], &log);
        let name = fixture.display();
        let id = |what: &str| manifest[what]["id"].as_str().unwrap().to_string();
        let (site, cal, study, sim, est, trn) = (
            id("site"),
            id("calibration"),
            id("study"),
            id("simulation"),
            id("estimate"),
            id("train"),
        );

        // Stored bodies are returned byte for byte: the same JSON as before the upgrade.
        assert_eq!(
            server.get_ok(&format!("/v1/sites/{site}")),
            manifest["site"],
            "{name}"
        );
        assert_eq!(
            server.get_ok(&format!("/v1/estimates/{est}")),
            manifest["estimate"],
            "{name}"
        );
        assert_eq!(
            server.get_ok(&format!("/v1/trains/{trn}")),
            manifest["train"],
            "{name}"
        );
        // Key fields of the rest.
        let vehicle = server.get_ok(&format!("/v1/vehicles/{}", id("vehicle")));
        for field in ["id", "name", "bodies", "suspensions", "axles"] {
            assert_eq!(
                vehicle[field], manifest["vehicle"][field],
                "{name}: {field}"
            );
        }
        let job = server.job(&cal);
        assert_eq!(job["status"], "succeeded", "{name}: {job}");
        assert_eq!(
            job_fields(&job),
            job_fields(&manifest["calibration"]),
            "{name}"
        );
        let job = server.get_ok(&format!("/v1/studies/{study}"));
        assert_eq!(job["status"], "succeeded", "{name}: {job}");
        // Its warnings were stored as strings: they are served as `unclassified` objects.
        assert_eq!(
            job_fields(&job),
            job_fields(&coded_warnings(&manifest["study"])),
            "{name}"
        );
        let s = server.get_ok(&format!("/v1/simulations/{sim}"));
        let key = &manifest["simulation"];
        for field in ["id", "site_id", "vehicle"] {
            assert_eq!(s[field], key[field], "{name}: {field}");
        }
        for field in ["speed_mps", "pair_readings_n", "static_axle_loads_n"] {
            assert!(
                key[field].is_array() || key[field].is_number(),
                "{name}: {field}"
            );
            assert_eq!(s[field], key[field], "{name}: {field}");
        }
        // The lists: each kind in its own, the site's train by the site's index.
        assert_eq!(ids(&server, "/v1/calibrations"), vec![json!(cal)], "{name}");
        assert_eq!(ids(&server, "/v1/studies"), vec![json!(study)], "{name}");
        assert_eq!(ids(&server, "/v1/estimates"), vec![json!(est)], "{name}");
        assert_eq!(
            ids(&server, &format!("/v1/trains?site_id={site}")),
            vec![json!(trn)]
        );
        assert_eq!(ids(&server, "/v1/sites"), vec![json!(site)], "{name}");

        // New writes: a calibration runs, an estimate and a train are stored with it.
        let (s, v) = server.post(
            "/v1/calibrations",
            json!({"site_id": site, "vehicle": "freight-wagon", "speed_mps": 30.0,
                   "profiles": 2, "seed": 2}),
        );
        assert_eq!(s, 202, "{name}: {v}");
        let new_cal = v["id"].as_str().unwrap().to_string();
        let done = wait_job_while_alive(&mut server, &format!("/v1/calibrations/{new_cal}"), &log);
        assert_eq!(done["status"], "succeeded", "{name}: {done}");
        let (s, e) = server.post(
            "/v1/estimates",
            json!({"site_id": site, "calibration_id": new_cal, "simulation_id": sim}),
        );
        assert_eq!(s, 201, "{name}: {e}");
        assert_eq!(
            server.get_ok(&format!("/v1/estimates/{}", e["id"].as_str().unwrap())),
            e
        );
        let (s, t) = server.post(
            "/v1/trains",
            json!({"calibration_ids": [new_cal], "simulation_id": sim}),
        );
        assert_eq!(s, 201, "{name}: {t}");
        assert_eq!(
            ids(&server, &format!("/v1/trains?site_id={site}")).len(),
            1,
            "{name}"
        );
        assert_eq!(ids(&server, "/v1/trains").len(), 2, "{name}");
        server.kill();

        // Every migration of migrations/, in order, applied and matching its file.
        let applied = migrations_applied(&db);
        let listed: Vec<_> = applied
            .iter()
            .map(|(v, d, c, _)| (*v, d.clone(), c.clone()))
            .collect();
        assert_eq!(listed, expected_migrations, "{name}: _sqlx_migrations");
        assert!(applied.iter().all(|m| m.3), "{name}: a migration failed");
    }
}

/// `v` with every warning string of a row stored before warnings had codes as the service serves
/// it: `{"code": "unclassified", "message": the string}` (docs/interface.md "Warnings").
fn coded_warnings(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .map(|(k, x)| {
                    let x = match (k.as_str(), x) {
                        ("warnings", Value::Array(ws)) => Value::Array(
                            ws.iter()
                                .map(|w| match w {
                                    Value::String(t) => {
                                        serde_json::json!({"code": "unclassified", "message": t})
                                    }
                                    other => other.clone(),
                                })
                                .collect(),
                        ),
                        _ => coded_warnings(x),
                    };
                    (k.clone(), x)
                })
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(coded_warnings).collect()),
        other => other.clone(),
    }
}
