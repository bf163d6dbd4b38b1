//! A tiny HTTP/1.1 client over `std::net::TcpStream`, for the tests that drive the real binary.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// One request on a fresh connection (`Connection: close`); returns (status, body).
pub fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&Value>,
) -> std::io::Result<(u16, Value)> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(2))?;
    s.set_read_timeout(Some(Duration::from_secs(30)))?;
    let payload = body.map(Value::to_string).unwrap_or_default();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n");
    if body.is_some() {
        req.push_str(&format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            payload.len()
        ));
    }
    req.push_str("\r\n");
    req.push_str(&payload);
    s.write_all(req.as_bytes())?;
    let mut r = BufReader::new(s);
    let mut status_line = String::new();
    r.read_line(&mut status_line)?;
    let status: u16 = status_line
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| std::io::Error::other(format!("bad status line {status_line:?}")))?;
    let mut len = None;
    loop {
        let mut line = String::new();
        if r.read_line(&mut line)? == 0 {
            return Err(std::io::Error::other("connection closed in the headers"));
        }
        let line = line.trim_end();
        if line.is_empty() {
            break;
        }
        if let Some((k, v)) = line.split_once(':')
            && k.eq_ignore_ascii_case("content-length")
        {
            len = v.trim().parse::<usize>().ok();
        }
    }
    let mut buf = Vec::new();
    match len {
        Some(n) => {
            buf.resize(n, 0);
            r.read_exact(&mut buf)?;
        }
        None => {
            r.read_to_end(&mut buf)?;
        }
    }
    let v = if buf.is_empty() {
        Value::Null
    } else {
        serde_json::from_slice(&buf).map_err(std::io::Error::other)?
    };
    Ok((status, v))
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
    /// Starts the binary on `db` and waits until /health answers.
    pub fn start(db: &Path, workers: usize, env: &[(&str, &str)], log: &Path) -> Server {
        let addr = free_addr();
        let log = std::fs::File::create(log).expect("log file");
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_railwim"));
        cmd.args(["serve", "--db", &format!("sqlite://{}", db.display())])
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
        let s = Server { child, addr };
        let t0 = Instant::now();
        while http(addr, "GET", "/health", None).map(|r| r.0).ok() != Some(200) {
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the server did not come up"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        s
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

    pub fn wait_status(&self, id: &str, states: &[&str], timeout: Duration) -> Value {
        let t0 = Instant::now();
        loop {
            let (s, j) = self.get(&format!("/v1/calibrations/{id}"));
            assert_eq!(s, 200, "{j}");
            if states.contains(&j["status"].as_str().unwrap_or("")) {
                return j;
            }
            assert!(t0.elapsed() < timeout, "{id} stuck: {j}");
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
