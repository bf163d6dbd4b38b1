//! The dashboard at `/` (docs/dashboard.md), in-process with API keys configured: the page and
//! its assets answer without a key, byte for byte the committed files under web/static, with the
//! Content-Security-Policy; the API the page calls still asks for the key.

use crate::common;

use axum::http::{HeaderMap, StatusCode, header};
use common::svc::oneshot;
use railwim::service::auth::Auth;
use railwim::service::{Options, app_with_options};

const WRITE_KEY: &str = "writer-0123456789abcdef";

fn committed(name: &str) -> Vec<u8> {
    let path = format!("{}/web/static/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The CSP's directives as (name, sources).
fn directives(csp: &str) -> Vec<(String, Vec<String>)> {
    csp.split(';')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| {
            let mut w = d.split_whitespace().map(str::to_string);
            let name = w.next().unwrap_or_default();
            (name, w.collect())
        })
        .collect()
}

fn sources<'a>(d: &'a [(String, Vec<String>)], name: &str) -> &'a [String] {
    d.iter()
        .find(|(n, _)| n == name)
        .map(|(_, s)| s.as_slice())
        .unwrap_or_else(|| panic!("the CSP has no {name}"))
}

fn check_csp(headers: &HeaderMap) {
    let csp = headers
        .get(header::CONTENT_SECURITY_POLICY)
        .expect("a Content-Security-Policy header")
        .to_str()
        .expect("text");
    let d = directives(csp);
    assert_eq!(sources(&d, "default-src"), ["'self'"], "{csp}");
    assert_eq!(sources(&d, "script-src"), ["'self'"], "{csp}");
    assert_eq!(
        sources(&d, "img-src"),
        ["'self'", "blob:", "data:"],
        "{csp}"
    );
    assert_eq!(sources(&d, "object-src"), ["'none'"], "{csp}");
    assert!(
        !csp.contains("unsafe-inline") && !csp.contains("unsafe-eval"),
        "{csp}"
    );
    assert_eq!(headers[header::X_CONTENT_TYPE_OPTIONS], "nosniff");
}

/// The values of `attr="…"` in the page.
fn attribute_values(html: &str, attr: &str) -> Vec<String> {
    let pat = format!("{attr}=\"");
    html.match_indices(&pat)
        .filter_map(|(i, _)| {
            let rest = &html[i + pat.len()..];
            rest.find('"').map(|end| rest[..end].to_string())
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_and_its_assets_are_open_and_the_api_is_not() {
    let dir = tempfile::tempdir().expect("temp dir");
    let url = format!("sqlite://{}", dir.path().join("dash.db").display());
    let mut auth = Auth::none();
    auth.add_list(&format!("write:{WRITE_KEY}"), "test")
        .expect("key");
    let opts = Options {
        auth,
        ..Options::from_env_without_keys()
    };
    let (router, handle) = app_with_options(&url, 1, opts).await.expect("starts");

    // The page, without a key: the committed file, as HTML, under the CSP.
    let (s, h, body) = oneshot(&router, "GET", "/", &[], None).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    assert_eq!(h[header::CONTENT_TYPE], "text/html; charset=utf-8");
    check_csp(&h);
    assert_eq!(body, committed("index.html"));
    let html = String::from_utf8(body).expect("UTF-8");

    // No inline script: every <script> names its source (the CSP would refuse one without).
    let scripts = html.matches("<script").count();
    assert!(scripts >= 1, "the page loads a script");
    let srcs = attribute_values(&html, "src");
    assert_eq!(
        srcs.iter().filter(|s| s.ends_with(".js")).count(),
        scripts,
        "{srcs:?}"
    );

    // Every script and style sheet the page names is served without a key, with its type, byte
    // for byte the committed file.
    let hrefs = attribute_values(&html, "href");
    let mut assets: Vec<&String> = srcs.iter().chain(hrefs.iter()).collect();
    assets.retain(|a| a.starts_with('/'));
    assert_eq!(
        assets.len(),
        2,
        "one script and one style sheet: {assets:?}"
    );
    for path in assets {
        let (s, h, body) = oneshot(&router, "GET", path, &[], None).await;
        assert_eq!(s, StatusCode::OK, "{path}");
        let name = path.rsplit('/').next().expect("a file name");
        let want = if name.ends_with(".js") {
            "text/javascript; charset=utf-8"
        } else if name.ends_with(".css") {
            "text/css; charset=utf-8"
        } else {
            panic!("unexpected asset {path}")
        };
        assert_eq!(h[header::CONTENT_TYPE], want, "{path}");
        check_csp(&h);
        assert_eq!(body, committed(name), "{path}");
    }

    // The API still needs the key, and takes it.
    let (s, h, _) = oneshot(&router, "GET", "/v1/sites", &[], None).await;
    assert_eq!(s, StatusCode::UNAUTHORIZED);
    assert!(h.contains_key(header::WWW_AUTHENTICATE));
    let bearer = format!("Bearer {WRITE_KEY}");
    let (s, _, body) = oneshot(
        &router,
        "GET",
        "/v1/sites",
        &[("authorization", bearer.as_str())],
        None,
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
    // The assets are these files, not an open prefix: anything else under /ui/ is the API's
    // fallback, behind the key.
    let (s, _, _) = oneshot(&router, "GET", "/ui/other.js", &[], None).await;
    assert_eq!(s, StatusCode::UNAUTHORIZED);

    handle.shutdown().await;
}
