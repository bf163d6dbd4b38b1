//! problem+json errors (RFC 9457). Every error the service returns goes through [`ApiError`], so
//! no handler can answer a user's mistake with a bare 500 or a plain-text body.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::model::InvalidInput;
use crate::wim::WimError;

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
}

/// An error response; `IntoResponse` renders it as problem+json.
#[derive(Debug, Clone)]
pub struct ApiError {
    pub status: StatusCode,
    pub kind: &'static str,
    pub title: &'static str,
    pub detail: String,
    pub field: Option<String>,
    /// Seconds for a `Retry-After` header (429, and 503 when the store is full, read-only or busy).
    pub retry_after: Option<u32>,
    /// Send `WWW-Authenticate: Bearer` (401).
    pub challenge: bool,
}

impl ApiError {
    fn new(
        status: StatusCode,
        kind: &'static str,
        title: &'static str,
        detail: impl Into<String>,
    ) -> Self {
        Self {
            status,
            kind,
            title,
            detail: detail.into(),
            field: None,
            retry_after: None,
            challenge: false,
        }
    }

    pub fn with_retry_after(mut self, seconds: u32) -> Self {
        self.retry_after = Some(seconds);
        self
    }

    /// 401: no API key, or one that is not configured.
    pub fn unauthorized(detail: impl Into<String>) -> Self {
        let mut e = Self::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "Unauthorized",
            detail,
        );
        e.challenge = true;
        e
    }

    /// 403: a valid key without the scope this request needs.
    pub fn forbidden(detail: impl Into<String>) -> Self {
        Self::new(StatusCode::FORBIDDEN, "forbidden", "Forbidden", detail)
    }

    /// 429: the calibration queue is full.
    pub fn queue_full(limit: usize) -> Self {
        Self::new(
            StatusCode::TOO_MANY_REQUESTS,
            "queue-full",
            "Too many queued calibrations",
            format!("{limit} calibrations are already queued; retry later"),
        )
        .with_retry_after(QUEUE_FULL_RETRY_S)
    }

    /// 503 with `Retry-After`: the store refused a write for a reason that goes away (disk full,
    /// read-only, I/O error, locked too long). The cause is logged.
    pub fn storage_unavailable(cause: &str, detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, cause, "store unavailable");
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "storage-unavailable",
            "Storage unavailable",
            format!("the service's store cannot be written ({cause}); retry later"),
        )
        .with_retry_after(STORAGE_RETRY_S)
    }

    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        let f = field.into();
        self.field = if f.is_empty() { None } else { Some(f) };
        self
    }

    /// 400: the body is not well-formed JSON.
    pub fn malformed_json(detail: impl Into<String>) -> Self {
        Self::new(
            StatusCode::BAD_REQUEST,
            "malformed-json",
            "Malformed JSON",
            detail,
        )
    }

    /// 400: a query parameter is not acceptable.
    pub fn bad_parameter(field: &str, detail: impl Into<String>) -> Self {
        Self::new(
            StatusCode::BAD_REQUEST,
            "invalid-parameter",
            "Invalid parameter",
            detail,
        )
        .with_field(field)
    }

    /// 422: well-formed JSON with a value of the wrong type, missing, unknown or out of range.
    pub fn invalid(field: &str, detail: impl Into<String>) -> Self {
        Self::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid-value",
            "Invalid value",
            detail,
        )
        .with_field(field)
    }

    pub fn not_found(what: &str, id: &str) -> Self {
        Self::new(
            StatusCode::NOT_FOUND,
            "not-found",
            "Not found",
            format!("no {what} with id {id:?}"),
        )
    }

    pub fn conflict(detail: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, "conflict", "Conflict", detail)
    }

    pub fn too_large(limit: usize) -> Self {
        Self::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "body-too-large",
            "Request body too large",
            format!("the body is over the limit of {limit} bytes"),
        )
    }

    pub fn unsupported_media_type(got: Option<&str>) -> Self {
        let detail = match got {
            Some(ct) => format!("the body must be application/json, not {ct:?}"),
            None => "the body must be application/json (no Content-Type was given)".to_string(),
        };
        Self::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported-media-type",
            "Unsupported media type",
            detail,
        )
    }

    pub fn route_not_found(path: &str) -> Self {
        Self::new(
            StatusCode::NOT_FOUND,
            "not-found",
            "Not found",
            format!("no route {path}"),
        )
    }

    pub fn method_not_allowed() -> Self {
        Self::new(
            StatusCode::METHOD_NOT_ALLOWED,
            "method-not-allowed",
            "Method not allowed",
            "this route does not accept that method",
        )
    }

    pub fn timeout() -> Self {
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "timeout",
            "Request timed out",
            "the request took too long; try again later",
        )
        .with_retry_after(STORAGE_RETRY_S)
    }

    /// 503: the store does not answer (health checks tell "alive but not ready" from "dead").
    pub fn unavailable(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, "store unavailable");
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "unavailable",
            "Service unavailable",
            "the service's store does not answer",
        )
    }

    /// 500: a fault of the service (storage, a bug). The detail is logged, not sent: it may name
    /// internals.
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        tracing::error!(error = %detail, "internal error");
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "Internal error",
            "the service failed to handle the request; it has been logged",
        )
    }

    pub fn problem(&self) -> Problem {
        Problem {
            kind: format!("urn:railwim:problem:{}", self.kind),
            title: self.title.to_string(),
            status: self.status.as_u16(),
            detail: self.detail.clone(),
            field: self.field.clone(),
        }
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

/// What a store error means for the client: `Some(cause)` when it is a condition of the machine
/// (disk full, read-only, I/O, busy, pool exhausted) that may go away, so 503 and retry; `None`
/// for a fault of the service (500).
pub fn transient_storage_cause(e: &sqlx::Error) -> Option<&'static str> {
    match e {
        sqlx::Error::Database(db) => {
            let code: i64 = db.code().and_then(|c| c.parse().ok())?;
            // Primary result codes (https://sqlite.org/rescode.html); extended codes keep the
            // primary one in their low byte.
            match code & 0xff {
                13 => Some("disk full"),
                8 => Some("read-only"),
                10 => Some("I/O error"),
                5 | 6 => Some("busy"),
                14 => Some("cannot open the database file"),
                7 => Some("out of memory"),
                _ => None,
            }
        }
        sqlx::Error::PoolTimedOut => Some("busy"),
        sqlx::Error::Io(_) => Some("I/O error"),
        _ => None,
    }
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        match transient_storage_cause(&e) {
            Some(cause) => Self::storage_unavailable(cause, format!("storage: {e}")),
            None => Self::internal(format!("storage: {e}")),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::to_vec(&self.problem()).unwrap_or_default();
        let mut res = (self.status, body).into_response();
        res.headers_mut()
            .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
        if let Some(secs) = self.retry_after {
            res.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(secs));
        }
        if self.challenge {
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
    ApiError::new(status, "http", "Request refused", detail).into_response()
}
