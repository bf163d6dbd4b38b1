//! The HTTP face's hardening (docs/service.md, "Hardening: hosts, headers, time-outs"):
//! in-process through the router for the host check, the security headers and the head's
//! limits; the real binary on loopback, over raw TCP, for what hyper does below the router (its
//! own refusals, the three time-outs, draining on SIGTERM); and `serve --help`.

use crate::common;

use std::collections::BTreeSet;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::Command;
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Request, StatusCode, header};
use common::http::Server;
use common::svc::oneshot;
use railwim::service::auth::Auth;
use railwim::service::http::{
    API_CSP, DOCS_CSP, MAX_HEADER_BYTES, MAX_HEADERS, MAX_URI_BYTES, SVG_CSP,
};
use railwim::service::routes::dashboard;
use railwim::service::{Options, ServiceHandle, app_with_options};
use serde_json::{Value, json};
use tower::ServiceExt;

const WRITE_KEY: &str = "writer-0123456789abcdef";

/// A service in-process on a fresh SQLite file, with or without keys.
struct Svc {
    router: Router,
    handle: ServiceHandle,
    _dir: tempfile::TempDir,
}

impl Svc {
    async fn start(keys: bool) -> Svc {
        let dir = tempfile::tempdir().expect("temp dir");
        let url = format!("sqlite://{}", dir.path().join("hardening.db").display());
        let mut auth = Auth::none();
        if keys {
            auth.add_list(&format!("write:{WRITE_KEY}"), "test")
                .unwrap();
        }
        let opts = Options {
            auth,
            ..Options::from_env_without_keys()
        };
        let (router, handle) = app_with_options(&url, 1, opts).await.expect("starts");
        Svc {
            router,
            handle,
            _dir: dir,
        }
    }

    async fn call(
        &self,
        method: &str,
        uri: &str,
        headers: &[(&str, &str)],
        body: Option<Value>,
    ) -> (StatusCode, HeaderMap, Vec<u8>) {
        oneshot(&self.router, method, uri, headers, body).await
    }
}

/// A problem+json answer of `status` with the `http` type; returns the document.
fn problem(status: StatusCode, headers: &HeaderMap, body: &[u8], want: u16) -> Value {
    assert_eq!(status.as_u16(), want, "{}", String::from_utf8_lossy(body));
    assert_eq!(headers[header::CONTENT_TYPE], "application/problem+json");
    let v: Value = serde_json::from_slice(body).expect("problem+json");
    assert_eq!(v["type"], "urn:railwim:problem:http", "{v}");
    assert_eq!(v["status"], want, "{v}");
    v
}

fn site() -> Value {
    json!({"name": "rebound", "track_class": 6,
        "layout": {"start_m": 25.0, "sleeper_spacing_m": 0.6, "pairs": 4}})
}

/// Every kind of route: API reads and writes, an unknown route, the open ones, the dashboard.
const ROUTES: [(&str, &str); 9] = [
    ("GET", "/health"),
    ("GET", "/v1/sites"),
    ("POST", "/v1/sites"),
    ("GET", "/v1/nowhere"),
    ("GET", "/openapi.json"),
    ("GET", "/docs/"),
    ("GET", "/docs"),
    ("GET", "/"),
    ("GET", "/ui/dashboard.js"),
];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_keys_only_loopback_host_names_are_served() {
    let svc = Svc::start(false).await;
    for host in [
        "evil.example",
        "evil.example:8080",
        "127.0.0.1.evil.example",
        "localhost.evil.example",
        "10.1.2.3:8080",
    ] {
        for (m, uri) in ROUTES {
            let body = (m == "POST").then(site);
            let (s, h, b) = svc.call(m, uri, &[("host", host)], body).await;
            let v = problem(s, &h, &b, 421);
            assert_eq!(v["field"], "Host", "{m} {uri}: {v}");
            assert!(v["detail"].as_str().unwrap().contains(host), "{v}");
        }
    }
    // The absolute form names its host in the request line: that one counts too.
    let (s, h, b) = svc
        .call(
            "GET",
            "http://evil.example/v1/sites",
            &[("host", "localhost")],
            None,
        )
        .await;
    problem(s, &h, &b, 421);
    // Two Host headers: refused, whatever they say.
    let req = Request::builder()
        .uri("/v1/sites")
        .header("host", "localhost")
        .header("host", "evil.example")
        .body(Body::empty())
        .unwrap();
    let res = svc.router.clone().oneshot(req).await.unwrap();
    assert_eq!(res.status().as_u16(), 421);
    // Nothing of the refused POSTs was stored.
    let (s, _, b) = svc
        .call("GET", "/v1/sites", &[("host", "localhost")], None)
        .await;
    assert_eq!(s, StatusCode::OK);
    let v: Value = serde_json::from_slice(&b).unwrap();
    assert_eq!(v["items"], json!([]), "{v}");
    // Loopback names, with or without a port, and no Host at all (HTTP/1.0) are served.
    for host in [
        Some("127.0.0.1:8080"),
        Some("127.0.0.1"),
        Some("localhost"),
        Some("LOCALHOST:80"),
        Some("[::1]:8080"),
        Some("[::1]"),
        None,
    ] {
        let headers: Vec<(&str, &str)> = host.map(|h| ("host", h)).into_iter().collect();
        for (m, uri) in ROUTES {
            let body = (m == "POST").then(site);
            let (s, _, b) = svc.call(m, uri, &headers, body).await;
            let want = match (m, uri) {
                ("POST", _) => StatusCode::CREATED,
                (_, "/v1/nowhere") => StatusCode::NOT_FOUND,
                (_, "/docs") => StatusCode::SEE_OTHER,
                _ => StatusCode::OK,
            };
            assert_eq!(
                s,
                want,
                "{host:?} {m} {uri}: {}",
                String::from_utf8_lossy(&b)
            );
        }
    }
    svc.handle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_keys_the_key_decides_not_the_host() {
    let svc = Svc::start(true).await;
    let bearer = format!("Bearer {WRITE_KEY}");
    let (s, _, b) = svc
        .call(
            "POST",
            "/v1/sites",
            &[("host", "railwim.example:8080"), ("authorization", &bearer)],
            Some(site()),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{}", String::from_utf8_lossy(&b));
    let (s, _, _) = svc
        .call("GET", "/v1/sites", &[("host", "railwim.example")], None)
        .await;
    assert_eq!(s, StatusCode::UNAUTHORIZED);
    svc.handle.shutdown().await;
}

/// The security headers of one answer.
fn assert_hardened(h: &HeaderMap, csp: &str, what: &str) {
    assert_eq!(h[header::X_CONTENT_TYPE_OPTIONS], "nosniff", "{what}");
    assert_eq!(h[header::CONTENT_SECURITY_POLICY], csp, "{what}");
    assert!(
        h[header::CONTENT_SECURITY_POLICY]
            .to_str()
            .unwrap()
            .contains("frame-ancestors 'none'"),
        "{what}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_answer_carries_the_security_headers() {
    let svc = Svc::start(false).await;
    // API answers, errors and refusals included: nosniff, no-store, nothing to load.
    // (method, uri, headers, body, status)
    type Case<'a> = (
        &'a str,
        &'a str,
        &'a [(&'a str, &'a str)],
        Option<Value>,
        u16,
    );
    let cases: [Case; 6] = [
        ("GET", "/v1/sites", &[], None, 200),
        ("POST", "/v1/sites", &[], Some(site()), 201),
        ("GET", "/v1/sites/site_0000", &[], None, 404),
        ("GET", "/health", &[], None, 200),
        ("GET", "/openapi.json", &[], None, 200),
        ("GET", "/v1/sites", &[("host", "evil.example")], None, 421),
    ];
    for (m, uri, headers, body, want) in cases {
        let (s, h, _) = svc.call(m, uri, headers, body).await;
        assert_eq!(s.as_u16(), want, "{m} {uri}");
        assert_hardened(&h, API_CSP, uri);
        assert_eq!(h[header::CACHE_CONTROL], "no-store", "{m} {uri}");
    }
    // A picture: its own policy (inline style only).
    let (s, _, b) = svc
        .call(
            "POST",
            "/v1/simulations",
            &[],
            Some(json!({"vehicle": "freight-wagon", "speed_mps": 30.0,
                "profile": {"track_class": 7, "seed": 11}})),
        )
        .await;
    assert_eq!(s, StatusCode::CREATED, "{}", String::from_utf8_lossy(&b));
    let sim: Value = serde_json::from_slice(&b).unwrap();
    let uri = format!(
        "/v1/simulations/{}/signals.svg",
        sim["id"].as_str().unwrap()
    );
    let (s, h, b) = svc.call("GET", &uri, &[], None).await;
    assert_eq!(s, StatusCode::OK);
    assert!(
        h[header::CONTENT_TYPE]
            .to_str()
            .unwrap()
            .starts_with("image/svg+xml")
    );
    assert!(b.starts_with(b"<svg") || b.starts_with(b"<?xml"));
    assert_hardened(&h, SVG_CSP, &uri);
    assert_eq!(h[header::CACHE_CONTROL], "no-store");
    // Swagger UI: its page and its files.
    for uri in [
        "/docs/",
        "/docs/swagger-ui-bundle.js",
        "/docs/swagger-initializer.js",
    ] {
        let (s, h, _) = svc.call("GET", uri, &[], None).await;
        assert_eq!(s, StatusCode::OK, "{uri}");
        assert_hardened(&h, DOCS_CSP, uri);
    }
    // The dashboard keeps its own policy and cache rule, and sniffs nothing.
    for uri in ["/", dashboard::SCRIPT_PATH, dashboard::STYLE_PATH] {
        let (s, h, _) = svc.call("GET", uri, &[], None).await;
        assert_eq!(s, StatusCode::OK, "{uri}");
        assert_hardened(&h, dashboard::CSP, uri);
        assert_eq!(h[header::CACHE_CONTROL], "no-cache", "{uri}");
    }
    svc.handle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_heads_limits_answer_problem_json() {
    let svc = Svc::start(false).await;
    // A target one byte over the limit; one at the limit passes to the router (404).
    let path = |len: usize| format!("/v1/{}", "a".repeat(len - 4));
    let (s, h, b) = svc.call("GET", &path(MAX_URI_BYTES + 1), &[], None).await;
    let v = problem(s, &h, &b, 414);
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains(&MAX_URI_BYTES.to_string()),
        "{v}"
    );
    let (s, _, _) = svc.call("GET", &path(MAX_URI_BYTES), &[], None).await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    // One header field too many.
    let names: Vec<String> = (0..=MAX_HEADERS).map(|i| format!("x-extra-{i}")).collect();
    let many: Vec<(&str, &str)> = names.iter().map(|n| (n.as_str(), "1")).collect();
    let (s, h, b) = svc.call("GET", "/health", &many, None).await;
    problem(s, &h, &b, 431);
    let (s, _, _) = svc.call("GET", "/health", &many[..MAX_HEADERS], None).await;
    assert_eq!(s, StatusCode::OK);
    // Too many bytes in one field ("x-big: " and the line end count).
    let big = "b".repeat(MAX_HEADER_BYTES);
    let (s, h, b) = svc.call("GET", "/health", &[("x-big", &big)], None).await;
    let v = problem(s, &h, &b, 431);
    assert!(v["detail"].as_str().unwrap().contains("bytes"), "{v}");
    svc.handle.shutdown().await;
}

// -------------------------------------------------------------------------------------------
// The real server, over raw TCP.

/// An answer read off the socket: status, header fields (names in lowercase), body.
struct Raw {
    status: u16,
    headers: Vec<(String, String)>,
    body: Vec<u8>,
}

impl Raw {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// A problem+json answer of `status`; returns the document.
    fn problem(&self, status: u16) -> Value {
        assert_eq!(
            self.status,
            status,
            "{}",
            String::from_utf8_lossy(&self.body)
        );
        assert_eq!(
            self.header("content-type"),
            Some("application/problem+json")
        );
        let v: Value = serde_json::from_slice(&self.body).expect("problem+json");
        assert_eq!(v["status"], status, "{v}");
        assert_eq!(self.header("x-content-type-options"), Some("nosniff"));
        v
    }
}

/// Splits the answers in `bytes` (each with a Content-Length).
fn answers(mut bytes: &[u8]) -> Vec<Raw> {
    let mut out = Vec::new();
    while !bytes.is_empty() {
        let end = bytes
            .windows(4)
            .position(|w| w == b"\r\n\r\n")
            .unwrap_or_else(|| panic!("no end of head in {:?}", String::from_utf8_lossy(bytes)));
        let head = String::from_utf8_lossy(&bytes[..end]).to_string();
        let mut lines = head.split("\r\n");
        let status: u16 = lines.next().unwrap()[9..12].parse().unwrap();
        let headers: Vec<(String, String)> = lines
            .map(|l| {
                let (k, v) = l.split_once(':').unwrap();
                (k.trim().to_ascii_lowercase(), v.trim().to_string())
            })
            .collect();
        let len: usize = headers
            .iter()
            .find(|(k, _)| k == "content-length")
            .map_or(0, |(_, v)| v.parse().unwrap());
        let body = bytes[end + 4..end + 4 + len].to_vec();
        bytes = &bytes[end + 4 + len..];
        out.push(Raw {
            status,
            headers,
            body,
        });
    }
    out
}

/// A connection to `addr`. Its reads wait for the server; the read time-out is a guard against
/// a hung test, not a bound on the server's time-outs (the ones not under test are an hour).
fn connect(addr: SocketAddr) -> TcpStream {
    let s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(600))).unwrap();
    s
}

/// Everything the server sends until it closes the connection.
fn read_to_close(s: &mut TcpStream) -> Vec<u8> {
    let mut out = Vec::new();
    let mut buf = [0u8; 8192];
    loop {
        match s.read(&mut buf) {
            Ok(0) => return out,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => return out,
            Err(e) => panic!("read: {e} (after {:?})", String::from_utf8_lossy(&out)),
        }
    }
}

/// Sends `request` on a new connection and reads until the server closes it.
fn exchange(addr: SocketAddr, request: &[u8]) -> Vec<u8> {
    let mut s = connect(addr);
    s.write_all(request).expect("write");
    read_to_close(&mut s)
}

const HOUR_MS: &str = "3600000";

/// The binary on a fresh database with these time-outs (milliseconds).
fn server(dir: &tempfile::TempDir, header: &str, body: &str, idle: &str) -> Server {
    Server::start(
        &dir.path().join("wim.db"),
        1,
        &[
            ("RAILWIM_HEADER_TIMEOUT_MS", header),
            ("RAILWIM_BODY_TIMEOUT_MS", body),
            ("RAILWIM_IDLE_TIMEOUT_MS", idle),
        ],
        &dir.path().join("serve.log"),
    )
}

#[test]
fn refusals_below_the_router_are_problem_json_too() {
    let dir = tempfile::tempdir().unwrap();
    let srv = server(&dir, HOUR_MS, HOUR_MS, HOUR_MS);
    // Not HTTP at all: hyper's own 400, rewritten.
    let r = answers(&exchange(srv.addr, b"NOT HTTP\x01\r\n\r\n"));
    assert_eq!(r.len(), 1);
    r[0].problem(400);
    // A target over our limit but under hyper's: the middleware's 414 on a real connection.
    let long = format!(
        "GET /v1/{} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
        "a".repeat(20_000)
    );
    let v = answers(&exchange(srv.addr, long.as_bytes()))[0].problem(414);
    assert!(v["detail"].as_str().unwrap().contains("8192"), "{v}");
    // Over hyper's own (65534 bytes): its 414, rewritten.
    let longer = format!(
        "GET /v1/{} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n",
        "a".repeat(70_000)
    );
    answers(&exchange(srv.addr, longer.as_bytes()))[0].problem(414);
    // 150 fields: over our limit, under hyper's; 300: over hyper's.
    for fields in [150, 300] {
        let mut req =
            String::from("GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n");
        for i in 0..fields {
            req.push_str(&format!("X-Extra-{i}: 1\r\n"));
        }
        req.push_str("\r\n");
        answers(&exchange(srv.addr, req.as_bytes()))[0].problem(431);
    }
    // A loopback request still works on the same server, and a foreign Host is a 421.
    let ok = answers(&exchange(
        srv.addr,
        b"GET /health HTTP/1.1\r\nHost: localhost:8080\r\nConnection: close\r\n\r\n",
    ));
    assert_eq!(ok[0].status, 200);
    assert_eq!(ok[0].header("cache-control"), Some("no-store"));
    let v = answers(&exchange(
        srv.addr,
        b"POST /v1/sites HTTP/1.1\r\nHost: evil.example\r\nContent-Type: application/json\r\nContent-Length: 2\r\nConnection: close\r\n\r\n{}",
    ))[0]
        .problem(421);
    assert_eq!(v["field"], "Host");
    // The container's health check: HTTP/1.0 with `Host: localhost`.
    let hc = answers(&exchange(
        srv.addr,
        b"GET /health HTTP/1.0\r\nHost: localhost\r\n\r\n",
    ));
    assert_eq!(hc[0].status, 200);
}

#[test]
fn a_partial_head_is_answered_408_and_closed() {
    let dir = tempfile::tempdir().unwrap();
    let srv = server(&dir, "1000", HOUR_MS, HOUR_MS);
    let mut s = connect(srv.addr);
    s.write_all(b"GET /v1/sites HTTP/1.1\r\nHo").unwrap();
    let r = answers(&read_to_close(&mut s));
    assert_eq!(r.len(), 1);
    let v = r[0].problem(408);
    assert!(v["detail"].as_str().unwrap().contains("1000 ms"), "{v}");
    assert_eq!(r[0].header("connection"), Some("close"));
}

#[test]
fn a_trickled_body_is_answered_408_and_closed() {
    let dir = tempfile::tempdir().unwrap();
    let srv = server(&dir, HOUR_MS, "1000", HOUR_MS);
    let mut s = connect(srv.addr);
    s.write_all(
        b"POST /v1/sites HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: 100000\r\n\r\n{",
    )
    .unwrap();
    // A byte now and then, until the server hangs up.
    let mut w = s.try_clone().unwrap();
    let trickle = std::thread::spawn(move || {
        while w.write_all(b" ").is_ok() {
            std::thread::sleep(Duration::from_millis(50));
        }
    });
    let r = answers(&read_to_close(&mut s));
    assert_eq!(r.len(), 1);
    let v = r[0].problem(408);
    assert!(v["detail"].as_str().unwrap().contains("body"), "{v}");
    drop(s);
    trickle.join().unwrap();
}

#[test]
fn an_idle_keep_alive_connection_is_closed() {
    let dir = tempfile::tempdir().unwrap();
    let srv = server(&dir, HOUR_MS, HOUR_MS, "1000");
    let mut s = connect(srv.addr);
    s.write_all(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        .unwrap();
    // One answer, kept alive; then nothing until the server closes the idle connection.
    let r = answers(&read_to_close(&mut s));
    assert_eq!(r.len(), 1, "one answer, then the close");
    assert_eq!(r[0].status, 200);
    assert_ne!(r[0].header("connection"), Some("close"));
}

#[test]
fn sigterm_lets_an_open_request_finish() {
    let dir = tempfile::tempdir().unwrap();
    let mut srv = server(&dir, HOUR_MS, HOUR_MS, HOUR_MS);
    let body = site().to_string();
    let mut s = connect(srv.addr);
    write!(
        s,
        "POST /v1/sites HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: {}\r\nExpect: 100-continue\r\n\r\n",
        body.len()
    )
    .unwrap();
    // `100 Continue` comes when the handler reads the body: the request is open.
    let mut seen = Vec::new();
    let mut byte = [0u8; 1];
    while !seen.ends_with(b"\r\n\r\n") {
        assert_eq!(s.read(&mut byte).unwrap(), 1, "closed before 100 Continue");
        seen.push(byte[0]);
    }
    assert!(
        seen.starts_with(b"HTTP/1.1 100"),
        "{:?}",
        String::from_utf8_lossy(&seen)
    );
    let term = Command::new("kill")
        .args(["-TERM", &srv.child.id().to_string()])
        .status()
        .expect("kill -TERM");
    assert!(term.success());
    s.write_all(body.as_bytes()).unwrap();
    let r = answers(&read_to_close(&mut s));
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].status, 201, "{}", String::from_utf8_lossy(&r[0].body));
    let status = srv.child.wait().expect("wait");
    assert!(status.success(), "exit status {status}");
}

#[test]
fn serve_help_names_every_variable_and_the_loopback_rule() {
    let out = Command::new(env!("CARGO_BIN_EXE_railwim"))
        .args(["serve", "--help"])
        .output()
        .expect("railwim serve --help");
    assert!(out.status.success());
    let help = String::from_utf8(out.stdout).unwrap();
    // Every `RAILWIM_…` name the source reads, found in the source itself.
    let mut names = BTreeSet::new();
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut stack = vec![root.join("src"), root.join("crates")];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let text = std::fs::read_to_string(&path).unwrap();
                for (i, _) in text.match_indices("\"RAILWIM_") {
                    let name: String = text[i + 1..]
                        .chars()
                        .take_while(|c| c.is_ascii_uppercase() || *c == '_')
                        .collect();
                    names.insert(name);
                }
            }
        }
    }
    for expected in [
        "RAILWIM_API_KEYS",
        "RAILWIM_API_KEYS_FILE",
        "RAILWIM_HEADER_TIMEOUT_MS",
        "RAILWIM_BODY_TIMEOUT_MS",
        "RAILWIM_IDLE_TIMEOUT_MS",
    ] {
        assert!(
            names.contains(expected),
            "{expected} not found in the source"
        );
    }
    names.insert("RUST_LOG".to_string());
    for name in &names {
        assert!(
            help.contains(name.as_str()),
            "serve --help does not name {name}:\n{help}"
        );
    }
    for phrase in ["loopback", "421", "408", "Authorization: Bearer"] {
        assert!(
            help.contains(phrase),
            "serve --help does not say {phrase:?}:\n{help}"
        );
    }
}
