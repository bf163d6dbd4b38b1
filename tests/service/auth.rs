//! Access control: API keys with `read` and `write` scopes. In-process for the
//! answers (401 with `WWW-Authenticate`, 403, open routes), and the real binary for what
//! `railwim serve` does with its environment: no keys → loopback only, a non-loopback address
//! refused with a one-line error; keys (in clear or as SHA-256, from the variable or a file) →
//! it listens anywhere and asks for them.

use crate::common;

use std::net::{SocketAddr, TcpListener};
use std::process::{Command, Stdio};
use std::time::Duration;

use axum::Router;
use axum::http::{HeaderMap, StatusCode, header};
use common::http::{Reply, request};
use common::svc::oneshot;
use railwim::service::auth::Auth;
use railwim::service::{Options, ServiceHandle, app_with_options};
use serde_json::{Value, json};

const READ_KEY: &str = "reader-0123456789abcdef";
const WRITE_KEY: &str = "writer-0123456789abcdef";

struct Svc {
    router: Router,
    handle: ServiceHandle,
    _dir: tempfile::TempDir,
}

impl Svc {
    async fn start() -> Svc {
        let dir = tempfile::tempdir().expect("temp dir");
        let url = format!("sqlite://{}", dir.path().join("auth.db").display());
        let mut auth = Auth::none();
        auth.add_list(&format!("read:{READ_KEY},write:{WRITE_KEY}"), "test")
            .unwrap();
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
        auth: Option<(&str, &str)>,
        body: Option<Value>,
    ) -> (StatusCode, HeaderMap, Vec<u8>) {
        let headers: Vec<(&str, &str)> = auth.into_iter().collect();
        oneshot(&self.router, method, uri, &headers, body).await
    }
}

fn bearer(key: &str) -> Option<(&'static str, String)> {
    Some(("authorization", format!("Bearer {key}")))
}

fn problem(status: StatusCode, headers: &HeaderMap, body: &[u8], want: u16, kind: &str) {
    assert_eq!(status.as_u16(), want, "{}", String::from_utf8_lossy(body));
    assert_eq!(headers[header::CONTENT_TYPE], "application/problem+json");
    let v: Value = serde_json::from_slice(body).unwrap();
    assert_eq!(v["type"], format!("urn:railwim:problem:{kind}"), "{v}");
    assert_eq!(v["status"], want);
}

fn calibration() -> Value {
    json!({"vehicle": "freight-wagon", "track_class": 6, "speed_mps": 25.0, "profiles": 5, "seed": 1})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn keys_and_scopes() {
    let svc = Svc::start().await;
    // Open: liveness and the document.
    for uri in ["/health", "/openapi.json", "/docs/"] {
        let (s, _, _) = svc.call("GET", uri, None, None).await;
        assert_eq!(s, StatusCode::OK, "{uri}");
    }
    // No key: 401 with a challenge, on reads, writes and unknown routes alike.
    for (m, uri) in [
        ("GET", "/v1/track-classes"),
        ("GET", "/v1/calibrations"),
        ("POST", "/v1/calibrations"),
        ("DELETE", "/v1/calibrations/cal_0000"),
        ("GET", "/v1/nowhere"),
    ] {
        let (s, h, b) = svc.call(m, uri, None, None).await;
        problem(s, &h, &b, 401, "unauthorized");
        assert!(
            h[header::WWW_AUTHENTICATE]
                .to_str()
                .unwrap()
                .starts_with("Bearer"),
            "{m} {uri}"
        );
    }
    // A wrong key, or the right one in the wrong scheme: 401.
    let wrong = bearer("not-a-key-0123456789abcdef");
    let (s, h, b) = svc
        .call(
            "GET",
            "/v1/track-classes",
            wrong.as_ref().map(|(a, b)| (*a, b.as_str())),
            None,
        )
        .await;
    problem(s, &h, &b, 401, "unauthorized");
    let basic = format!("Basic {READ_KEY}");
    let (s, h, b) = svc
        .call(
            "GET",
            "/v1/track-classes",
            Some(("authorization", &basic)),
            None,
        )
        .await;
    problem(s, &h, &b, 401, "unauthorized");

    // read: GETs pass, writes are 403.
    let read = bearer(READ_KEY);
    let read = read.as_ref().map(|(a, b)| (*a, b.as_str()));
    let (s, _, _) = svc.call("GET", "/v1/track-classes", read, None).await;
    assert_eq!(s, StatusCode::OK);
    let (s, _, _) = svc
        .call("GET", "/v1/vehicles", Some(("x-api-key", READ_KEY)), None)
        .await;
    assert_eq!(s, StatusCode::OK, "X-API-Key works too");
    let (s, h, b) = svc
        .call("POST", "/v1/calibrations", read, Some(calibration()))
        .await;
    problem(s, &h, &b, 403, "forbidden");
    let (s, h, b) = svc
        .call("DELETE", "/v1/calibrations/cal_0000", read, None)
        .await;
    problem(s, &h, &b, 403, "forbidden");

    // write: everything.
    let write = bearer(WRITE_KEY);
    let write = write.as_ref().map(|(a, b)| (*a, b.as_str()));
    let (s, _, b) = svc
        .call("POST", "/v1/calibrations", write, Some(calibration()))
        .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{}", String::from_utf8_lossy(&b));
    let id = serde_json::from_slice::<Value>(&b).unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let (s, _, _) = svc
        .call("GET", &format!("/v1/calibrations/{id}"), write, None)
        .await;
    assert_eq!(s, StatusCode::OK);
    let (s, _, _) = svc
        .call("GET", &format!("/v1/calibrations/{id}"), read, None)
        .await;
    assert_eq!(s, StatusCode::OK);
    let (s, _, _) = svc
        .call(
            "GET",
            "/v1/calibrations",
            Some(("x-api-key", WRITE_KEY)),
            None,
        )
        .await;
    assert_eq!(s, StatusCode::OK);
    svc.handle.shutdown().await;
}

#[test]
fn openapi_declares_the_security_scheme() {
    let doc: Value = serde_json::from_str(&railwim::service::openapi_json()).unwrap();
    let schemes = &doc["components"]["securitySchemes"];
    assert_eq!(schemes["bearer"]["type"], "http");
    assert_eq!(schemes["bearer"]["scheme"], "bearer");
    assert_eq!(schemes["api_key"]["in"], "header");
    assert!(doc["paths"]["/health"]["get"]["security"].is_null());
    let post = &doc["paths"]["/v1/calibrations"]["post"];
    assert_eq!(post["security"][0]["bearer"], json!(["write"]));
    for code in ["401", "403", "429", "503"] {
        assert!(
            post["responses"][code].is_object(),
            "POST /v1/calibrations lacks {code}"
        );
    }
    assert!(post["responses"]["401"]["headers"]["WWW-Authenticate"].is_object());
    assert!(post["responses"]["429"]["headers"]["Retry-After"].is_object());
    let get = &doc["paths"]["/v1/calibrations/{id}"]["get"];
    assert_eq!(get["security"][0]["bearer"], json!(["read"]));
    assert!(get["responses"]["401"].is_object());
}

// ---------------------------------------------------------------------------------------------
// The binary and its environment
// ---------------------------------------------------------------------------------------------

fn free_port() -> u16 {
    TcpListener::bind("0.0.0.0:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

/// GET with an optional bearer key.
fn get(addr: SocketAddr, path: &str, key: Option<&str>) -> std::io::Result<Reply> {
    let auth = key.map(|k| format!("Bearer {k}"));
    let headers: Vec<(&str, &str)> = auth.iter().map(|a| ("authorization", a.as_str())).collect();
    request(addr, "GET", path, &headers, None)
}

fn serve(db: &std::path::Path, addr: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_railwim"));
    c.args(["serve", "--db", &format!("sqlite://{}", db.display())])
        .args(["--addr", addr, "--workers", "1"])
        .env_remove("RAILWIM_API_KEYS")
        .env_remove("RAILWIM_API_KEYS_FILE")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

#[test]
fn without_keys_a_network_address_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = serve(
        &dir.path().join("a.db"),
        &format!("0.0.0.0:{}", free_port()),
    )
    .output()
    .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    assert!(lines[0].contains("RAILWIM_API_KEYS"), "{err}");
    assert!(
        !dir.path().join("a.db").exists(),
        "refused before the store was touched"
    );
    // A bad key configuration is refused too, in one line naming the variable.
    let out = serve(&dir.path().join("b.db"), "127.0.0.1:0")
        .env("RAILWIM_API_KEYS", "admin:0123456789abcdef0123")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("RAILWIM_API_KEYS"), "{err}");
}

#[test]
fn with_keys_it_listens_on_the_network_and_asks_for_them() {
    let dir = tempfile::tempdir().unwrap();
    // One key hashed in a file, one in clear in the variable.
    let hashed = "file-key-0123456789abcdef";
    let file = dir.path().join("keys");
    let hex = railwim::service::ids::sha256_hex(hashed.as_bytes());
    std::fs::write(&file, format!("# railwim keys\nwrite sha256:{hex}\n")).unwrap();
    let port = free_port();
    let mut child = serve(&dir.path().join("k.db"), &format!("0.0.0.0:{port}"))
        .env("RAILWIM_API_KEYS", format!("read:{READ_KEY}"))
        .env("RAILWIM_API_KEYS_FILE", &file)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    while get(addr, "/health", None).map(|r| r.status).ok() != Some(200) {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the server exited: {st}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let r = get(addr, "/v1/track-classes", None).unwrap();
    assert_eq!(r.status, 401);
    let challenge = r
        .headers
        .get("www-authenticate")
        .map(|v| v.to_str().unwrap_or(""));
    assert!(
        challenge.is_some_and(|c| c.to_ascii_lowercase().starts_with("bearer")),
        "{challenge:?}"
    );
    assert_eq!(
        r.body["type"], "urn:railwim:problem:unauthorized",
        "{}",
        r.body
    );
    assert_eq!(
        get(addr, "/v1/track-classes", Some(READ_KEY))
            .unwrap()
            .status,
        200
    );
    assert_eq!(
        get(addr, "/v1/track-classes", Some(hashed)).unwrap().status,
        200
    );
    assert_eq!(
        get(addr, "/v1/track-classes", Some(&hex)).unwrap().status,
        401,
        "the hash is not a key"
    );
    child.kill().ok();
    child.wait().ok();
}
