//! The HTTP client (ureq) of the tests that drive the real binary, and that binary as a child
//! process.

use std::net::{SocketAddr, TcpListener};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

use serde_json::Value;

/// One agent for every request: 4xx and 5xx are answers to look at, not errors.
fn agent() -> &'static ureq::Agent {
    static AGENT: OnceLock<ureq::Agent> = OnceLock::new();
    AGENT.get_or_init(|| {
        ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_connect(Some(Duration::from_secs(2)))
            .timeout_global(Some(Duration::from_secs(300)))
            .build()
            .new_agent()
    })
}

/// An answer: status, headers, and the body as JSON (`null` when empty).
pub struct Reply {
    pub status: u16,
    pub headers: ureq::http::HeaderMap,
    pub body: Value,
}

/// One request with optional extra headers and a JSON body.
pub fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Option<&Value>,
) -> std::io::Result<Reply> {
    let mut req = ureq::http::Request::builder()
        .method(method)
        .uri(format!("http://{addr}{path}"));
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let payload = match body {
        Some(v) => {
            req = req.header("content-type", "application/json");
            v.to_string()
        }
        None => String::new(),
    };
    let req = req.body(payload).map_err(std::io::Error::other)?;
    let mut res = agent().run(req).map_err(std::io::Error::other)?;
    let bytes = res
        .body_mut()
        .with_config()
        .limit(u64::MAX)
        .read_to_vec()
        .map_err(std::io::Error::other)?;
    let body = if bytes.is_empty() {
        Value::Null
    } else {
        serde_json::from_slice(&bytes).map_err(std::io::Error::other)?
    };
    Ok(Reply {
        status: res.status().as_u16(),
        headers: res.headers().clone(),
        body,
    })
}

/// One request; returns (status, body).
pub fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&Value>,
) -> std::io::Result<(u16, Value)> {
    request(addr, method, path, &[], body).map(|r| (r.status, r.body))
}

pub fn free_addr() -> SocketAddr {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr")
}

/// `railwim serve` run as a child process on a test database.
pub struct Server {
    pub child: Child,
    pub addr: SocketAddr,
}

impl Server {
    /// Starts the binary on the SQLite file `db` and waits until /health answers.
    pub fn start(db: &Path, workers: usize, env: &[(&str, &str)], log: &Path) -> Server {
        Self::start_url(&format!("sqlite://{}", db.display()), workers, env, log)
    }

    /// Starts the binary on the database at `db_url` (SQLite or PostgreSQL) and waits until
    /// /health answers.
    pub fn start_url(db_url: &str, workers: usize, env: &[(&str, &str)], log: &Path) -> Server {
        let mut s = Self::spawn(db_url, workers, env, log);
        // As long as the process lives it may still be starting (migrations on a busy machine):
        // wait on it, not on a clock.
        while http(s.addr, "GET", "/health", None).map(|r| r.0).ok() != Some(200) {
            if let Some(st) = s.child.try_wait().expect("the server's status") {
                panic!(
                    "the server exited before /health answered ({st}): {}",
                    std::fs::read_to_string(log).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        s
    }

    /// Starts the binary on the database at `db_url` and waits until /health answers for as long
    /// as the process runs (a start that migrates a large database takes what it takes); panics
    /// with its log if it exits first.
    pub fn start_url_while_alive(
        db_url: &str,
        workers: usize,
        env: &[(&str, &str)],
        log: &Path,
    ) -> Server {
        let mut s = Self::spawn(db_url, workers, env, log);
        while http(s.addr, "GET", "/health", None).map(|r| r.0).ok() != Some(200) {
            s.assert_alive(log);
            std::thread::sleep(Duration::from_millis(20));
        }
        s
    }

    /// Panics, with the server's log, if the process has exited.
    pub fn assert_alive(&mut self, log: &Path) {
        if let Some(status) = self.child.try_wait().expect("wait") {
            panic!(
                "the server exited ({status}):\n{}",
                std::fs::read_to_string(log).unwrap_or_default()
            );
        }
    }

    /// The binary started on `db_url`, not yet waited for.
    fn spawn(db_url: &str, workers: usize, env: &[(&str, &str)], log: &Path) -> Server {
        let addr = free_addr();
        let log = std::fs::File::create(log).expect("log file");
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_railwim"));
        cmd.args(["serve", "--db", db_url])
            .args([
                "--addr",
                &addr.to_string(),
                "--workers",
                &workers.to_string(),
            ])
            .env_remove("RAILWIM_API_KEYS")
            .env_remove("RAILWIM_API_KEYS_FILE")
            // A short lease so that a killed server's jobs are re-queued quickly after a restart.
            .env("RAILWIM_LEASE_MS", "1500")
            .env("RAILWIM_SHUTDOWN_GRACE_MS", "300")
            .stdout(Stdio::null())
            .stderr(log);
        for (k, v) in env {
            cmd.env(k, v);
        }
        let child = cmd.spawn().expect("spawn railwim serve");
        Server { child, addr }
    }

    pub fn get(&self, path: &str) -> (u16, Value) {
        http(self.addr, "GET", path, None).expect("GET")
    }

    /// GET that must answer 200.
    pub fn get_ok(&self, path: &str) -> Value {
        let (s, v) = self.get(path);
        assert_eq!(s, 200, "GET {path}: {v}");
        v
    }

    /// A calibration job as `GET /v1/calibrations/{id}` answers it.
    pub fn job(&self, id: &str) -> Value {
        self.get_ok(&format!("/v1/calibrations/{id}"))
    }

    pub fn post(&self, path: &str, body: Value) -> (u16, Value) {
        http(self.addr, "POST", path, Some(&body)).expect("POST")
    }

    /// Polls a calibration until it reaches one of `states`, for as long as it makes progress
    /// ([`super::Stall`]).
    pub fn wait_status(&self, id: &str, states: &[&str]) -> Value {
        let mut stall = super::Stall::default();
        loop {
            let (s, j) = self.get(&format!("/v1/calibrations/{id}"));
            assert_eq!(s, 200, "{j}");
            if states.contains(&j["status"].as_str().unwrap_or("")) {
                return j;
            }
            stall.watch(super::job_state(&j), id);
            std::thread::sleep(Duration::from_millis(30));
        }
    }

    pub fn kill(mut self) {
        self.child.kill().expect("SIGKILL");
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
