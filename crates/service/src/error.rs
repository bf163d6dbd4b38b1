//! problem+json errors (RFC 9457). Every error the service returns goes through [`ApiError`], so
//! no handler can answer a user's mistake with a bare 500 or a plain-text body.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::store::StoreError;
use railwim_model::InvalidInput;
use railwim_wim::WimError;

pub const PROBLEM_JSON: &str = "application/problem+json";

/// An RFC 9457 problem document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({
    "type": "urn:railwim:problem:invalid-value",
    "title": "Invalid value",
    "status": 422,
    "detail": "must be 1 to 8 (got 9)",
    "field": "track_class"
}))]
pub struct Problem {
    /// A URI naming the kind of problem (`urn:railwim:problem:…`, listed in docs/service.md).
    #[serde(rename = "type")]
    pub kind: String,
    /// Short summary of the kind of problem.
    pub title: String,
    /// The HTTP status code.
    pub status: u16,
    /// What went wrong in this request.
    pub detail: String,
    /// The offending field as a dotted path (`track.rail.inertia_m4`, `axle_loads_n[1]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// On a `409` from `POST /v1/estimates` by `site_id` when no calibration of the site covers
    /// the passage: the `POST /v1/calibrations` body that would cover it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub calibration_request: Option<serde_json::Value>,
}

/// The kinds of problem the service answers. Each kind fixes its status, its `type` URI and its
/// title: the responses and the OpenAPI document both read them from here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProblemKind {
    /// 400: the body is not well-formed JSON.
    MalformedJson,
    /// 400: a query parameter is not acceptable.
    InvalidParameter,
    /// 401: no API key, or one that is not configured.
    Unauthorized,
    /// 403: a valid key without the scope this request needs.
    Forbidden,
    /// 404: no such id or route.
    NotFound,
    /// 405: the route does not take that method.
    MethodNotAllowed,
    /// 409: the resource is not in a state that allows the request.
    Conflict,
    /// 413: the body is over the limit.
    BodyTooLarge,
    /// 415: the body is not JSON.
    UnsupportedMediaType,
    /// 422: well-formed JSON with a value of the wrong type, missing, unknown or out of range.
    InvalidValue,
    /// 429: the calibration queue is full.
    QueueFull,
    /// 500: a fault of the service.
    Internal,
    /// 503: the store refused a write for a reason that goes away.
    StorageUnavailable,
    /// 503: the store does not answer (health).
    Unavailable,
    /// 503: the request took longer than [`super::REQUEST_TIMEOUT`].
    Timeout,
    /// Any other 4xx/5xx (axum's own rejections), turned into problem+json by the safety net.
    Http(StatusCode),
}

impl ProblemKind {
    pub fn status(self) -> StatusCode {
        match self {
            Self::MalformedJson | Self::InvalidParameter => StatusCode::BAD_REQUEST,
            Self::Unauthorized => StatusCode::UNAUTHORIZED,
            Self::Forbidden => StatusCode::FORBIDDEN,
            Self::NotFound => StatusCode::NOT_FOUND,
            Self::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            Self::Conflict => StatusCode::CONFLICT,
            Self::BodyTooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            Self::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Self::InvalidValue => StatusCode::UNPROCESSABLE_ENTITY,
            Self::QueueFull => StatusCode::TOO_MANY_REQUESTS,
            Self::Internal => StatusCode::INTERNAL_SERVER_ERROR,
            Self::StorageUnavailable | Self::Unavailable | Self::Timeout => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            Self::Http(status) => status,
        }
    }

    /// The last part of the `type` URI (listed in docs/service.md).
    pub fn slug(self) -> &'static str {
        match self {
            Self::MalformedJson => "malformed-json",
            Self::InvalidParameter => "invalid-parameter",
            Self::Unauthorized => "unauthorized",
            Self::Forbidden => "forbidden",
            Self::NotFound => "not-found",
            Self::MethodNotAllowed => "method-not-allowed",
            Self::Conflict => "conflict",
            Self::BodyTooLarge => "body-too-large",
            Self::UnsupportedMediaType => "unsupported-media-type",
            Self::InvalidValue => "invalid-value",
            Self::QueueFull => "queue-full",
            Self::Internal => "internal",
            Self::StorageUnavailable => "storage-unavailable",
            Self::Unavailable => "unavailable",
            Self::Timeout => "timeout",
            Self::Http(_) => "http",
        }
    }

    /// The problem's `type`: `urn:railwim:problem:<slug>`.
    pub fn problem_type(self) -> String {
        format!("urn:railwim:problem:{}", self.slug())
    }

    pub fn title(self) -> &'static str {
        match self {
            Self::MalformedJson => "Malformed JSON",
            Self::InvalidParameter => "Invalid parameter",
            Self::Unauthorized => "Unauthorized",
            Self::Forbidden => "Forbidden",
            Self::NotFound => "Not found",
            Self::MethodNotAllowed => "Method not allowed",
            Self::Conflict => "Conflict",
            Self::BodyTooLarge => "Request body too large",
            Self::UnsupportedMediaType => "Unsupported media type",
            Self::InvalidValue => "Invalid value",
            Self::QueueFull => "Too many queued jobs",
            Self::Internal => "Internal error",
            Self::StorageUnavailable => "Storage unavailable",
            Self::Unavailable => "Service unavailable",
            Self::Timeout => "Request timed out",
            Self::Http(_) => "Request refused",
        }
    }

    /// Seconds for the `Retry-After` header, for the kinds that send one.
    pub fn retry_after(self) -> Option<u32> {
        match self {
            Self::QueueFull => Some(QUEUE_FULL_RETRY_S),
            Self::StorageUnavailable | Self::Timeout => Some(STORAGE_RETRY_S),
            _ => None,
        }
    }

    /// Whether the response carries `WWW-Authenticate: Bearer`.
    pub fn challenges(self) -> bool {
        self == Self::Unauthorized
    }
}

/// An error response; `IntoResponse` renders it as problem+json.
#[derive(Debug, Clone)]
pub struct ApiError {
    pub kind: ProblemKind,
    pub detail: String,
    pub field: Option<String>,
    /// See [`Problem::calibration_request`].
    pub calibration_request: Option<Box<serde_json::Value>>,
}

impl ApiError {
    pub fn new(kind: ProblemKind, detail: impl Into<String>) -> Self {
        Self {
            kind,
            detail: detail.into(),
            field: None,
            calibration_request: None,
        }
    }

    /// Adds the calibration request that would resolve the problem (a `409` of an estimate).
    pub fn with_calibration_request(mut self, body: serde_json::Value) -> Self {
        self.calibration_request = Some(Box::new(body));
        self
    }

    pub fn status(&self) -> StatusCode {
        self.kind.status()
    }

    pub fn retry_after(&self) -> Option<u32> {
        self.kind.retry_after()
    }

    /// 401: no API key, or one that is not configured.
    pub fn unauthorized(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::Unauthorized, detail)
    }

    /// 403: a valid key without the scope this request needs.
    pub fn forbidden(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::Forbidden, detail)
    }

    /// 429: the job queue (calibrations and studies, which wait in one queue) is full.
    pub fn queue_full(limit: usize) -> Self {
        Self::new(
            ProblemKind::QueueFull,
            format!("{limit} jobs (calibrations and studies) are already queued; retry later"),
        )
    }

    /// 503 with `Retry-After`: the store refused a write for a reason that goes away (disk full,
    /// read-only, I/O error, locked too long). The cause is logged.
    pub fn storage_unavailable(cause: &str, detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, cause, "store unavailable");
        Self::new(
            ProblemKind::StorageUnavailable,
            format!("the service's store cannot be written ({cause}); retry later"),
        )
    }

    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        let f = field.into();
        self.field = if f.is_empty() { None } else { Some(f) };
        self
    }

    /// 400: the body is not well-formed JSON.
    pub fn malformed_json(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::MalformedJson, detail)
    }

    /// 400: a query parameter is not acceptable.
    pub fn bad_parameter(field: &str, detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::InvalidParameter, detail).with_field(field)
    }

    /// 422: well-formed JSON with a value of the wrong type, missing, unknown or out of range.
    pub fn invalid(field: &str, detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::InvalidValue, detail).with_field(field)
    }

    pub fn not_found(what: &str, id: &str) -> Self {
        Self::new(ProblemKind::NotFound, format!("no {what} with id {id:?}"))
    }

    pub fn conflict(detail: impl Into<String>) -> Self {
        Self::new(ProblemKind::Conflict, detail)
    }

    pub fn too_large(limit: usize) -> Self {
        Self::new(
            ProblemKind::BodyTooLarge,
            format!("the body is over the limit of {limit} bytes"),
        )
    }

    pub fn unsupported_media_type(got: Option<&str>) -> Self {
        let detail = match got {
            Some(ct) => format!("the body must be application/json, not {ct:?}"),
            None => "the body must be application/json (no Content-Type was given)".to_string(),
        };
        Self::new(ProblemKind::UnsupportedMediaType, detail)
    }

    pub fn route_not_found(path: &str) -> Self {
        Self::new(ProblemKind::NotFound, format!("no route {path}"))
    }

    pub fn method_not_allowed() -> Self {
        Self::new(
            ProblemKind::MethodNotAllowed,
            "this route does not accept that method",
        )
    }

    pub fn timeout() -> Self {
        Self::new(
            ProblemKind::Timeout,
            "the request took too long; try again later",
        )
    }

    /// 503: the store does not answer (health checks tell "alive but not ready" from "dead").
    pub fn unavailable(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, "store unavailable");
        Self::new(
            ProblemKind::Unavailable,
            "the service's store does not answer",
        )
    }

    /// 500: a fault of the service (storage, a bug). The detail is logged, not sent: it may name
    /// internals.
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, "internal error");
        Self::new(
            ProblemKind::Internal,
            "the service failed to handle the request; it has been logged",
        )
    }

    // Refusals of the HTTP layer (docs/service.md, "Hardening: hosts, headers, time-outs"): kinds
    // of `Http(status)`, answered before any route runs.

    /// 421: without API keys only loopback host names are served (a DNS-rebound page sends
    /// its own name).
    pub fn misdirected_host(got: &str) -> Self {
        Self::new(
            ProblemKind::Http(StatusCode::MISDIRECTED_REQUEST),
            format!(
                "this server has no API keys and answers only loopback host names (127.0.0.1, localhost, [::1]); the Host header says {got:?}"
            ),
        )
        .with_field("Host")
    }

    /// 414: the request target (path and query) is over the limit.
    pub fn uri_too_long(len: usize, limit: usize) -> Self {
        Self::new(
            ProblemKind::Http(StatusCode::URI_TOO_LONG),
            format!("the request target is {len} bytes, over the limit of {limit}"),
        )
    }

    /// 431: too many header fields, or too many bytes of them.
    pub fn headers_too_large(detail: impl Into<String>) -> Self {
        Self::new(
            ProblemKind::Http(StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE),
            detail,
        )
    }

    /// 408: the body did not arrive within the body time-out (`RAILWIM_BODY_TIMEOUT_MS`).
    pub fn body_timeout(limit: std::time::Duration) -> Self {
        Self::new(
            ProblemKind::Http(StatusCode::REQUEST_TIMEOUT),
            format!(
                "the request body did not arrive within {} ms",
                limit.as_millis()
            ),
        )
    }

    pub fn problem(&self) -> Problem {
        Problem {
            kind: self.kind.problem_type(),
            title: self.kind.title().to_string(),
            status: self.kind.status().as_u16(),
            detail: self.detail.clone(),
            field: self.field.clone(),
            calibration_request: self.calibration_request.as_deref().cloned(),
        }
    }

    // --- strict requests (docs/service.md "Errors"): the media types a route takes ------------

    /// 415 naming the media types `route` (`POST /v1/trains`) takes and the one it was given.
    pub fn media_type_not_taken(route: &str, takes: &[&str], got: Option<&str>) -> Self {
        let takes = takes.join(" or ");
        let detail = match got {
            Some(ct) => format!("{route} takes {takes}, not {ct:?}"),
            None => format!("{route} takes {takes} (no Content-Type was given)"),
        };
        Self::new(ProblemKind::UnsupportedMediaType, detail)
    }
}

impl From<InvalidInput> for ApiError {
    fn from(e: InvalidInput) -> Self {
        Self::invalid(&e.field, e.message)
    }
}

impl From<WimError> for ApiError {
    fn from(e: WimError) -> Self {
        match e {
            WimError::Invalid(i) => i.into(),
            WimError::Cancelled => Self::conflict("the operation was cancelled"),
        }
    }
}

/// `Retry-After` of a 429 (queue full), in seconds.
pub const QUEUE_FULL_RETRY_S: u32 = 10;
/// `Retry-After` of a 503 from the store, in seconds.
pub const STORAGE_RETRY_S: u32 = 5;

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        match e.transient {
            Some(cause) => Self::storage_unavailable(cause, e.detail),
            None => Self::internal(e.detail),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::to_vec(&self.problem()).unwrap_or_default();
        let mut res = (self.status(), body).into_response();
        res.headers_mut()
            .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
        if let Some(secs) = self.retry_after() {
            res.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(secs));
        }
        if self.kind.challenges() {
            res.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"railwim\""),
            );
        }
        res
    }
}

pub type ApiResult<T> = Result<T, ApiError>;

/// A safety net for errors the handlers never see: axum's own rejections (a path parameter that
/// is not UTF-8, for one) answer `text/plain`; this turns any 4xx/5xx that is not already
/// problem+json into one, keeping its status and its text as the detail.
pub async fn problem_safety_net(
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let res = next.run(req).await;
    let status = res.status();
    let is_problem = res
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(PROBLEM_JSON.as_bytes()));
    if !(status.is_client_error() || status.is_server_error()) || is_problem {
        return res;
    }
    let text = axum::body::to_bytes(res.into_body(), 4096)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_string())
        .unwrap_or_default();
    let title = status.canonical_reason().unwrap_or("Error");
    let detail = if text.is_empty() {
        title.to_lowercase()
    } else {
        text
    };
    ApiError::new(ProblemKind::Http(status), detail).into_response()
}
