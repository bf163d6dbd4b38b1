//! `GET /`: the dashboard (docs/dashboard.md), a static page and its script and style sheet,
//! compiled into the binary from the committed files under web/static (the script is built ahead
//! of time from web/src with the client generated from openapi/openapi.json; nothing is built or
//! fetched at run time). They hold no data, so they are served without an API key, outside the
//! key layer like `/docs`; every API call the page makes sends the key the operator types in.

use axum::Router;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;

/// The page's Content-Security-Policy: only this origin's script, style and API; images also from
/// the blob: URLs the plots are shown through; no inline script or style, no framing.
pub const CSP: &str = "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'";

/// Where the script and the style sheet are served.
pub const SCRIPT_PATH: &str = "/ui/dashboard.js";
pub const STYLE_PATH: &str = "/ui/dashboard.css";

const INDEX_HTML: &str = include_str!("../../../../web/static/index.html");
const DASHBOARD_JS: &str = include_str!("../../../../web/static/dashboard.js");
const DASHBOARD_CSS: &str = include_str!("../../../../web/static/dashboard.css");

/// One static asset with its type and the headers every dashboard answer carries.
fn asset(body: &'static str, content_type: &'static str) -> Response {
    let mut res = (StatusCode::OK, body).into_response();
    let h = res.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CSP),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    // A new binary serves a new script: the browser asks again rather than keep an old one.
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    res
}

async fn index() -> Response {
    asset(INDEX_HTML, "text/html; charset=utf-8")
}

async fn script() -> Response {
    asset(DASHBOARD_JS, "text/javascript; charset=utf-8")
}

async fn style() -> Response {
    asset(DASHBOARD_CSS, "text/css; charset=utf-8")
}

/// The dashboard's routes, merged beside the API outside its key layer.
pub fn router() -> Router {
    Router::new()
        .route("/", get(index))
        .route(SCRIPT_PATH, get(script))
        .route(STYLE_PATH, get(style))
}
