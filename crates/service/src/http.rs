//! The HTTP face of `railwim serve` (docs/service.md, "Hardening: hosts, headers, time-outs"):
//! the accept loop with its three time-outs and graceful shutdown, and the middlewares every
//! answer passes: loopback host names only when there are no API keys, the request head's
//! limits, and the security headers.
//!
//! axum's own `serve` sets none of hyper's time-outs, so connections are served here with hyper's
//! HTTP/1 connection builder, as axum's `serve` does it (one task per connection, each told to
//! finish its open request and close on shutdown), plus:
//!
//! - the idle time-out: hyper's `header_read_timeout`, which runs from the moment a connection
//!   waits for a request (it opened, or the previous answer went out) to the end of that
//!   request's head;
//! - the header time-out: from the first byte of a request's head to its end, kept by
//!   [`ConnIo`], which sees the bytes; on expiry it answers `408` (problem+json) and closes;
//! - the body time-out: from the end of the head to the end of the body, a deadline on the
//!   body (tower-http's `DeadlineBody`); the handler's read fails and the answer is a `408`.
//!
//! hyper answers a head it cannot parse, or one over its own limits, by itself with an empty
//! body; [`ConnIo`] replaces that answer, the only one written while no request has reached the
//! router, with the same status as problem+json.

use std::convert::Infallible;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::task::{Context, Poll, ready};
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::extract::Request;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use http_body::Body as HttpBody;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpListener;
use tokio::time::Sleep;
use tower::ServiceExt;

use super::error::{ApiError, ProblemKind};

/// The longest request target (path and query) served; longer is a `414`.
pub const MAX_URI_BYTES: usize = 8 * 1024;
/// The most header fields a request may carry; more is a `431`.
pub const MAX_HEADERS: usize = 100;
/// The most bytes of header fields (names, values, `: ` and line ends); more is a `431`.
pub const MAX_HEADER_BYTES: usize = 32 * 1024;
/// hyper's own cap on header fields, above [`MAX_HEADERS`] so that the middleware answers
/// (problem+json) rather than hyper.
const HYPER_MAX_HEADERS: usize = 256;

/// The Content-Security-Policy of `/docs` (Swagger UI's vendored bundle): its own scripts and
/// style sheets, the inline styles its components set, its data: images, and this origin's API
/// for "Try it out".
pub const DOCS_CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; font-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'";
/// The Content-Security-Policy of the SVG pictures: nothing to load, their inline style only.
pub const SVG_CSP: &str = "default-src 'none'; style-src 'unsafe-inline'; frame-ancestors 'none'";
/// The Content-Security-Policy of every other answer (JSON): nothing to load or run, no framing.
pub const API_CSP: &str = "default-src 'none'; frame-ancestors 'none'";

/// The connection time-outs of `railwim serve`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timeouts {
    /// From the first byte of a request's head to its end (`RAILWIM_HEADER_TIMEOUT_MS`).
    pub header: Duration,
    /// From the end of a request's head to the end of its body (`RAILWIM_BODY_TIMEOUT_MS`).
    pub body: Duration,
    /// From the moment a connection waits for a request (opened, or the previous answer sent)
    /// to the end of that request's head (`RAILWIM_IDLE_TIMEOUT_MS`).
    pub idle: Duration,
}

/// Defaults of [`Timeouts`], in milliseconds: header, body, idle.
pub const DEFAULT_HEADER_TIMEOUT_MS: u64 = 10_000;
pub const DEFAULT_BODY_TIMEOUT_MS: u64 = 30_000;
pub const DEFAULT_IDLE_TIMEOUT_MS: u64 = 20_000;
/// Bounds of every time-out variable, in milliseconds.
const TIMEOUT_RANGE_MS: std::ops::RangeInclusive<u64> = 100..=3_600_000;

impl Default for Timeouts {
    fn default() -> Self {
        Self {
            header: Duration::from_millis(DEFAULT_HEADER_TIMEOUT_MS),
            body: Duration::from_millis(DEFAULT_BODY_TIMEOUT_MS),
            idle: Duration::from_millis(DEFAULT_IDLE_TIMEOUT_MS),
        }
    }
}

impl Timeouts {
    /// `RAILWIM_HEADER_TIMEOUT_MS`, `RAILWIM_BODY_TIMEOUT_MS`, `RAILWIM_IDLE_TIMEOUT_MS`; a value
    /// that is not a whole number of milliseconds from 100 to 3,600,000 is an error naming the
    /// variable.
    pub fn from_env() -> Result<Self, String> {
        let var = |name: &str| std::env::var(name).ok();
        Self::from_vars(var)
    }

    /// [`Timeouts::from_env`] reading the variables through `var`.
    pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> Result<Self, String> {
        let ms = |name: &str, default: u64| -> Result<Duration, String> {
            let Some(text) = var(name).filter(|t| !t.trim().is_empty()) else {
                return Ok(Duration::from_millis(default));
            };
            text.trim()
                .parse::<u64>()
                .ok()
                .filter(|n| TIMEOUT_RANGE_MS.contains(n))
                .map(Duration::from_millis)
                .ok_or_else(|| {
                    format!(
                        "{name}: must be a whole number of milliseconds from {} to {} (got {text:?})",
                        TIMEOUT_RANGE_MS.start(),
                        TIMEOUT_RANGE_MS.end()
                    )
                })
        };
        Ok(Self {
            header: ms("RAILWIM_HEADER_TIMEOUT_MS", DEFAULT_HEADER_TIMEOUT_MS)?,
            body: ms("RAILWIM_BODY_TIMEOUT_MS", DEFAULT_BODY_TIMEOUT_MS)?,
            idle: ms("RAILWIM_IDLE_TIMEOUT_MS", DEFAULT_IDLE_TIMEOUT_MS)?,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Middlewares

/// Whether a `Host` value (or a URI's authority) names this machine's loopback: `localhost`,
/// an IPv4 address in 127.0.0.0/8, or `[::1]`, each with or without a port.
pub fn is_loopback_host(host: &str) -> bool {
    // A port may be empty (RFC 3986, `authority`), else up to five digits.
    let port_ok = |p: &str| p.len() <= 5 && p.bytes().all(|b| b.is_ascii_digit());
    let host = host.trim();
    if let Some(rest) = host.strip_prefix('[') {
        let Some((ip, after)) = rest.split_once(']') else {
            return false;
        };
        let port = match after.strip_prefix(':') {
            Some(p) => p,
            None if after.is_empty() => "",
            None => return false,
        };
        return port_ok(port)
            && ip
                .parse::<std::net::Ipv6Addr>()
                .is_ok_and(|ip| ip.is_loopback());
    }
    let (name, port) = host.split_once(':').unwrap_or((host, ""));
    let name = name.strip_suffix('.').unwrap_or(name);
    port_ok(port)
        && (name.eq_ignore_ascii_case("localhost")
            || name
                .parse::<std::net::Ipv4Addr>()
                .is_ok_and(|ip| ip.is_loopback()))
}

/// The host a request names, when it is not loopback: its URI's authority (absolute form)
/// and its `Host` header must both be loopback names; more than one `Host` is refused. A
/// request with no `Host` at all (HTTP/1.0) passes: a browser always sends one.
fn foreign_host(req: &Request) -> Option<String> {
    const SHOWN: usize = 200;
    let shown = |s: &str| s.chars().take(SHOWN).collect::<String>();
    if let Some(authority) = req.uri().authority()
        && !is_loopback_host(authority.as_str())
    {
        return Some(shown(authority.as_str()));
    }
    let mut hosts = req.headers().get_all(header::HOST).iter();
    let first = hosts.next()?;
    if hosts.next().is_some() {
        return Some("more than one Host header".to_string());
    }
    match first.to_str() {
        Ok(h) if is_loopback_host(h) => None,
        Ok(h) => Some(shown(h)),
        Err(_) => Some(shown(&String::from_utf8_lossy(first.as_bytes()))),
    }
}

/// Middleware of a server without API keys: a request naming any host but loopback is a `421`
/// (a page on a DNS-rebound name reaching 127.0.0.1 sends its own name).
pub async fn loopback_hosts_only(req: Request, next: Next) -> Response {
    match foreign_host(&req) {
        Some(host) => ApiError::misdirected_host(&host).into_response(),
        None => next.run(req).await,
    }
}

/// Middleware: the request head's limits ([`MAX_URI_BYTES`], [`MAX_HEADERS`],
/// [`MAX_HEADER_BYTES`]), answered `414` and `431` as problem+json.
pub async fn head_limits(req: Request, next: Next) -> Response {
    let uri = req.uri();
    let target = uri.scheme_str().map_or(0, |s| s.len() + 3)
        + uri.authority().map_or(0, |a| a.as_str().len())
        + uri.path_and_query().map_or(0, |p| p.as_str().len());
    if target > MAX_URI_BYTES {
        return ApiError::uri_too_long(target, MAX_URI_BYTES).into_response();
    }
    let fields = req.headers().len();
    if fields > MAX_HEADERS {
        return ApiError::headers_too_large(format!(
            "the request has {fields} header fields, over the limit of {MAX_HEADERS}"
        ))
        .into_response();
    }
    let bytes = header_bytes(req.headers());
    if bytes > MAX_HEADER_BYTES {
        return ApiError::headers_too_large(format!(
            "the request's header fields are {bytes} bytes, over the limit of {MAX_HEADER_BYTES}"
        ))
        .into_response();
    }
    next.run(req).await
}

/// The bytes of the header fields as sent: `name: value\r\n` each.
fn header_bytes(headers: &HeaderMap) -> usize {
    headers
        .iter()
        .map(|(k, v)| k.as_str().len() + v.len() + 4)
        .sum()
}

/// Middleware: the security headers of every answer ([`harden`]).
pub async fn security_headers(req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let docs = path == "/docs" || path.starts_with("/docs/");
    let mut res = next.run(req).await;
    harden(res.headers_mut(), docs);
    res
}

/// `X-Content-Type-Options: nosniff` always; `Cache-Control: no-store` and a
/// Content-Security-Policy unless the answer has its own (the dashboard's): [`DOCS_CSP`] for
/// `/docs`, [`SVG_CSP`] for pictures, [`API_CSP`] for the rest.
pub fn harden(h: &mut HeaderMap, docs: bool) {
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    if !h.contains_key(header::CACHE_CONTROL) {
        h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    }
    if !h.contains_key(header::CONTENT_SECURITY_POLICY) {
        let svg = h
            .get(header::CONTENT_TYPE)
            .is_some_and(|v| v.as_bytes().starts_with(b"image/svg+xml"));
        let csp = if docs {
            DOCS_CSP
        } else if svg {
            SVG_CSP
        } else {
            API_CSP
        };
        h.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(csp),
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The accept loop

/// Serves `router` on `listener` until `shutdown` resolves; then accepts no more connections,
/// lets each open request finish (idle connections close at once) and returns when every
/// connection has closed.
pub async fn serve(
    mut listener: TcpListener,
    router: Router,
    timeouts: Timeouts,
    shutdown: impl Future<Output = ()> + Send + 'static,
) {
    let graceful = hyper_util::server::graceful::GracefulShutdown::new();
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let (stream, remote) = tokio::select! {
            // axum's listener: a failed accept is logged and retried.
            conn = axum::serve::Listener::accept(&mut listener) => conn,
            () = &mut shutdown => break,
        };
        tracing::trace!(%remote, "connection accepted");
        let phase = Arc::new(AtomicU8::new(WAITING));
        let io = ConnIo::new(stream, phase.clone(), timeouts.header);
        let router = router.clone();
        let service = hyper::service::service_fn(move |req: Request<hyper::body::Incoming>| {
            handle(router.clone(), phase.clone(), timeouts.body, req)
        });
        let mut builder = hyper::server::conn::http1::Builder::new();
        builder
            .timer(TokioTimer::new())
            .header_read_timeout(timeouts.idle)
            .max_headers(HYPER_MAX_HEADERS);
        let conn = graceful.watch(builder.serve_connection(TokioIo::new(io), service));
        tokio::spawn(async move {
            if let Err(e) = conn.await {
                tracing::debug!(%remote, error = %e, "connection closed");
            }
        });
    }
    drop(listener);
    graceful.shutdown().await;
}

/// One request of a connection: its body under the body deadline, then the router; a body
/// that missed the deadline makes the answer a `408`. A body not read to its end (missed, or
/// left unread by its route) closes the connection after the answer: the next bytes on it would
/// be the rest of the body, not a request. The answer's body keeps the connection's phase at
/// "request" until hyper drops it (sent or abandoned).
async fn handle(
    router: Router,
    phase: Arc<AtomicU8>,
    body_timeout: Duration,
    req: Request<hyper::body::Incoming>,
) -> Result<Response, Infallible> {
    phase.store(REQUEST, Ordering::SeqCst);
    let missed = Arc::new(AtomicBool::new(false));
    let ended = Arc::new(AtomicBool::new(false));
    let req = req.map(|incoming| {
        Body::new(RequestBody {
            ended: {
                ended.store(incoming.is_end_stream(), Ordering::SeqCst);
                ended.clone()
            },
            missed: missed.clone(),
            inner: Box::pin(tower_http::timeout::DeadlineBody::new(
                body_timeout,
                incoming,
            )),
        })
    });
    let docs = req.uri().path().starts_with("/docs");
    let res = match router.oneshot(req).await {
        Ok(res) => res,
        Err(never) => match never {},
    };
    let mut res = if missed.load(Ordering::SeqCst) {
        let mut late = ApiError::body_timeout(body_timeout).into_response();
        harden(late.headers_mut(), docs);
        late
    } else {
        res
    };
    if !ended.load(Ordering::SeqCst) {
        res.headers_mut()
            .insert(header::CONNECTION, HeaderValue::from_static("close"));
    }
    let guard = PhaseGuard(phase);
    Ok(res.map(move |body| {
        Body::new(AnswerBody {
            inner: body,
            _in_flight: guard,
        })
    }))
}

/// An answer's body holding the connection's phase at "request" until hyper drops it; its size
/// is the inner body's, so an answer of known length keeps its `Content-Length`.
struct AnswerBody {
    inner: Body,
    _in_flight: PhaseGuard,
}

impl HttpBody for AnswerBody {
    type Data = axum::body::Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<Self::Data>, Self::Error>>> {
        Pin::new(&mut self.inner).poll_frame(cx)
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

/// A request's body under its deadline, telling [`handle`] whether it was read to its end and
/// whether it missed the deadline.
struct RequestBody {
    inner: Pin<Box<tower_http::timeout::DeadlineBody<hyper::body::Incoming>>>,
    ended: Arc<AtomicBool>,
    missed: Arc<AtomicBool>,
}

impl HttpBody for RequestBody {
    type Data = axum::body::Bytes;
    type Error = axum::BoxError;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<Self::Data>, Self::Error>>> {
        let frame = ready!(self.inner.as_mut().poll_frame(cx));
        match &frame {
            None => self.ended.store(true, Ordering::SeqCst),
            Some(Ok(_)) if self.inner.is_end_stream() => self.ended.store(true, Ordering::SeqCst),
            Some(Err(e)) if e.is::<tower_http::timeout::TimeoutError>() => {
                self.missed.store(true, Ordering::SeqCst)
            }
            Some(_) => {}
        }
        Poll::Ready(frame)
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

/// Where a connection is: waiting for a request, reading its head, or serving it.
const WAITING: u8 = 0;
const HEAD: u8 = 1;
const REQUEST: u8 = 2;

/// Puts the connection back to waiting when the answer's body is dropped.
struct PhaseGuard(Arc<AtomicU8>);

impl Drop for PhaseGuard {
    fn drop(&mut self) {
        self.0.store(WAITING, Ordering::SeqCst);
    }
}

/// A connection's socket as hyper sees it: it starts the header time-out at the first byte of a
/// request's head and, on expiry, answers `408` and fails the read (hyper closes); and it
/// replaces hyper's own empty error answers with problem+json.
struct ConnIo<S> {
    inner: S,
    phase: Arc<AtomicU8>,
    header_timeout: Duration,
    deadline: Option<Pin<Box<Sleep>>>,
    /// An answer written in hyper's place and how much of it is out; once set, hyper's own
    /// bytes are dropped (it closes the connection after such an answer).
    replacement: Option<(Vec<u8>, usize)>,
}

impl<S> ConnIo<S> {
    fn new(inner: S, phase: Arc<AtomicU8>, header_timeout: Duration) -> Self {
        Self {
            inner,
            phase,
            header_timeout,
            deadline: None,
            replacement: None,
        }
    }
}

/// The status of an answer hyper wrote by itself (a head it could not parse or that is over its
/// limits): a status line with a 4xx or 5xx, then header fields with `content-length: 0` and no
/// content type, the whole answer in one write.
fn own_error_status(buf: &[u8]) -> Option<StatusCode> {
    if buf.len() > 512
        || !(buf.starts_with(b"HTTP/1.1 ") || buf.starts_with(b"HTTP/1.0 "))
        || !buf.ends_with(b"\r\n\r\n")
    {
        return None;
    }
    let head = String::from_utf8_lossy(buf).to_ascii_lowercase();
    if !head.contains("\r\ncontent-length: 0\r\n") || head.contains("\r\ncontent-type:") {
        return None;
    }
    let status = StatusCode::from_bytes(buf.get(9..12)?).ok()?;
    (status.is_client_error() || status.is_server_error()).then_some(status)
}

/// A complete HTTP/1.1 answer with a problem+json body that closes the connection.
fn problem_answer(status: StatusCode, detail: String) -> Vec<u8> {
    let body = serde_json::to_vec(&ApiError::new(ProblemKind::Http(status), detail).problem())
        .unwrap_or_default();
    let mut out = format!(
        "HTTP/1.1 {} {}\r\ncontent-type: {}\r\ncontent-length: {}\r\nconnection: close\r\nx-content-type-options: nosniff\r\ncache-control: no-store\r\ncontent-security-policy: {API_CSP}\r\n\r\n",
        status.as_str(),
        status.canonical_reason().unwrap_or(""),
        super::error::PROBLEM_JSON,
        body.len()
    )
    .into_bytes();
    out.extend_from_slice(&body);
    out
}

/// What hyper's own error answers mean, as the problem's detail.
fn own_error_detail(status: StatusCode) -> String {
    match status {
        StatusCode::BAD_REQUEST => {
            "the request is not well-formed HTTP/1.1: its request line or a header field could not be parsed".to_string()
        }
        StatusCode::URI_TOO_LONG => {
            format!("the request target is over the 65534 bytes the server reads (the limit is {MAX_URI_BYTES})")
        }
        StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE => format!(
            "the request's head is over what the server reads ({HYPER_MAX_HEADERS} header fields, about 400 KiB); the limits are {MAX_HEADERS} header fields and {MAX_HEADER_BYTES} bytes of them"
        ),
        other => other
            .canonical_reason()
            .unwrap_or("request refused")
            .to_lowercase(),
    }
}

impl<S: AsyncWrite + Unpin> ConnIo<S> {
    /// Writes out the replacement answer, if there is one.
    fn poll_replacement(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        while let Some((bytes, at)) = self.replacement.as_mut()
            && *at < bytes.len()
        {
            let n = ready!(Pin::new(&mut self.inner).poll_write(cx, &bytes[*at..]))?;
            if n == 0 {
                return Poll::Ready(Err(io::ErrorKind::WriteZero.into()));
            }
            *at += n;
        }
        Poll::Ready(Ok(()))
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin> AsyncRead for ConnIo<S> {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let res = Pin::new(&mut this.inner).poll_read(cx, buf);
        match this.phase.load(Ordering::SeqCst) {
            REQUEST => {
                this.deadline = None;
                return res;
            }
            WAITING => {
                if matches!(res, Poll::Ready(Ok(()))) && buf.filled().len() > before {
                    this.phase.store(HEAD, Ordering::SeqCst);
                    this.deadline = Some(Box::pin(tokio::time::sleep(this.header_timeout)));
                }
                return res;
            }
            _ => {}
        }
        let expired = this
            .deadline
            .as_mut()
            .is_some_and(|d| d.as_mut().poll(cx).is_ready());
        if !expired {
            return res;
        }
        // Best effort: the answer is small and the socket's buffer empty, else it is dropped.
        let late = problem_answer(
            StatusCode::REQUEST_TIMEOUT,
            format!(
                "the request's head did not arrive within {} ms",
                this.header_timeout.as_millis()
            ),
        );
        let _ = Pin::new(&mut this.inner).poll_write(cx, &late);
        this.replacement = Some((Vec::new(), 0));
        Poll::Ready(Err(io::Error::new(
            io::ErrorKind::TimedOut,
            "the request's head did not arrive within the header time-out",
        )))
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin> AsyncWrite for ConnIo<S> {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        if this.replacement.is_none()
            && this.phase.load(Ordering::SeqCst) == HEAD
            && let Some(status) = own_error_status(buf)
        {
            this.replacement = Some((problem_answer(status, own_error_detail(status)), 0));
        }
        if this.replacement.is_some() {
            ready!(this.poll_replacement(cx))?;
            return Poll::Ready(Ok(buf.len()));
        }
        Pin::new(&mut this.inner).poll_write(cx, buf)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        // While a head is read, the only answer hyper can write is its own error answer: take
        // the writes one buffer at a time so that it is seen whole.
        if this.replacement.is_some() || this.phase.load(Ordering::SeqCst) == HEAD {
            let first = bufs
                .iter()
                .find(|b| !b.is_empty())
                .map_or(&[][..], |b| &b[..]);
            return Pin::new(this).poll_write(cx, first);
        }
        Pin::new(&mut this.inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        ready!(this.poll_replacement(cx))?;
        Pin::new(&mut this.inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        ready!(this.poll_replacement(cx))?;
        Pin::new(&mut this.inner).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_host_names() {
        for ok in [
            "127.0.0.1",
            "127.0.0.1:8080",
            "localhost",
            "LocalHost:80",
            "localhost.",
            "[::1]",
            "[::1]:8080",
            "[0:0:0:0:0:0:0:1]:1",
            "127.1.2.3:9",
        ] {
            assert!(is_loopback_host(ok), "{ok}");
        }
        for bad in [
            "evil.example",
            "evil.example:8080",
            "localhost.evil.example",
            "127.0.0.1.evil.example",
            "10.0.0.1",
            "0.0.0.0",
            "[::2]",
            "[::1",
            "::1",
            "localhost:80:80",
            "localhost:http",
            "127.0.0.1:123456",
            "",
        ] {
            assert!(!is_loopback_host(bad), "{bad}");
        }
    }

    #[test]
    fn hypers_own_answers_are_recognised() {
        let own = b"HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\ndate: Wed, 23 Dec 2026 21:00:00 GMT\r\n\r\n";
        assert_eq!(own_error_status(own), Some(StatusCode::BAD_REQUEST));
        let ours = problem_answer(StatusCode::BAD_REQUEST, "x".into());
        assert_eq!(
            own_error_status(&ours),
            None,
            "a problem answer is not hyper's"
        );
        assert_eq!(
            own_error_status(b"HTTP/1.1 200 OK\r\ncontent-length: 0\r\n\r\n"),
            None
        );
        assert_eq!(own_error_status(b"{\"HTTP/1.1 400\"}"), None);
    }

    #[test]
    fn timeouts_from_variables() {
        let none = Timeouts::from_vars(|_| None).unwrap();
        assert_eq!(none, Timeouts::default());
        let set = Timeouts::from_vars(|n| (n == "RAILWIM_BODY_TIMEOUT_MS").then(|| "1500".into()))
            .unwrap();
        assert_eq!(set.body, Duration::from_millis(1500));
        assert_eq!(set.header, Duration::from_millis(DEFAULT_HEADER_TIMEOUT_MS));
        for bad in ["0", "99", "3600001", "1.5", "ten", "-1"] {
            let e = Timeouts::from_vars(|n| (n == "RAILWIM_IDLE_TIMEOUT_MS").then(|| bad.into()))
                .unwrap_err();
            assert!(e.starts_with("RAILWIM_IDLE_TIMEOUT_MS: "), "{e}");
            assert!(e.contains(bad), "{e}");
        }
    }
}
