//! The handlers of the REST routes, one module per resource. Each validates its input fully
//! before storing anything, runs CPU work on the blocking pool, and answers errors through
//! [`ApiError`]. What they share is here.

pub mod calibrations;
pub mod catalogue;
pub mod dashboard;
pub mod estimates;
pub mod health;
pub mod jobs;
pub mod pictures;
pub mod references;
pub mod simulations;
pub mod sites;
pub mod studies;
pub mod trains;
pub mod webhooks;

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::error::{ApiError, ApiResult};
use super::extract::{Page, encode_cursor};
use super::store::BodyRow;

/// JSON text that is already serialized (a stored body), sent as is.
pub(crate) fn json_text(status: StatusCode, body: String, location: Option<&str>) -> Response {
    let mut res = (status, body).into_response();
    let h = res.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    if let Some(loc) = location.and_then(|l| HeaderValue::from_str(l).ok()) {
        h.insert(header::LOCATION, loc);
    }
    res
}

pub(crate) fn json_body<T: serde::Serialize>(
    status: StatusCode,
    value: &T,
    location: Option<&str>,
) -> ApiResult<Response> {
    let body = serde_json::to_string(value).map_err(ApiError::internal)?;
    Ok(json_text(status, body, location))
}

/// Deletes a stored document (a simulation, an estimate, a train): `204` with no body, or `404`
/// naming it. What was made from it stays (an estimate of a deleted simulation keeps its body).
pub(crate) async fn delete_document(
    s: &crate::AppState,
    table: crate::store::Table,
    what: &str,
    id: &str,
) -> ApiResult<Response> {
    if s.store.delete_document(table, id).await? {
        Ok(StatusCode::NO_CONTENT.into_response())
    } else {
        Err(ApiError::not_found(what, id))
    }
}

/// A stored body by id, sent as it was first returned; `what` names the resource in a 404.
pub(crate) fn stored_body(body: Option<String>, what: &str, id: &str) -> ApiResult<Response> {
    match body {
        Some(body) => Ok(json_text(StatusCode::OK, body, None)),
        None => Err(ApiError::not_found(what, id)),
    }
}

/// The most bytes a list's page holds (docs/service.md "Limits"): a page stops before the item
/// that would pass it, and gives its `next_cursor`; it holds at least one item, however large.
pub const MAX_PAGE_BYTES: usize = 4 * 1024 * 1024;

/// [`MAX_PAGE_BYTES`], or `RAILWIM_MAX_PAGE_BYTES` when it is set to a number.
pub(crate) fn max_page_bytes() -> usize {
    static BYTES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *BYTES.get_or_init(|| {
        std::env::var("RAILWIM_MAX_PAGE_BYTES")
            .ok()
            .and_then(|v| v.trim().parse().ok())
            .filter(|&b| b > 0)
            .unwrap_or(MAX_PAGE_BYTES)
    })
}

/// A page of items, each its position and its JSON text, spliced in verbatim (a list item is
/// byte for byte what its POST returned), from `items` fetched with one more than `limit`. The
/// page ends at `limit` items, or before the item that would take it past
/// [`max_page_bytes`]; when more items follow, the page's last position is the next page's
/// cursor.
pub(crate) fn page_of<'a>(items: impl IntoIterator<Item = (i64, &'a str)>, limit: u32) -> Response {
    json_text(
        StatusCode::OK,
        page_body(items, limit as usize, max_page_bytes()),
        None,
    )
}

/// The body of [`page_of`] with the cap given.
fn page_body<'a>(
    items: impl IntoIterator<Item = (i64, &'a str)>,
    limit: usize,
    cap: usize,
) -> String {
    let mut body = String::from("{\"items\":[");
    let (mut taken, mut last, mut more) = (0usize, 0i64, false);
    for (position, text) in items {
        if taken == limit || (taken > 0 && body.len() + 1 + text.len() > cap) {
            more = true;
            break;
        }
        if taken > 0 {
            body.push(',');
        }
        body.push_str(text);
        (taken, last) = (taken + 1, position);
    }
    body.push(']');
    if more {
        body.push_str(&format!(",\"next_cursor\":\"{}\"", encode_cursor(last)));
    }
    body.push('}');
    body
}

/// A page of stored bodies ([`page_of`]).
pub(crate) fn body_page(rows: &[BodyRow], limit: u32) -> Response {
    page_of(rows.iter().map(|r| (r.seq, r.body.as_str())), limit)
}

/// The position a document list pages after: the cursor checked against the table's positions
/// ([`Page::within`]), else `default`.
pub(crate) async fn checked_after(
    s: &super::AppState,
    table: super::store::Table,
    page: &Page,
    default: i64,
) -> ApiResult<i64> {
    if page.after.is_none() {
        return Ok(default);
    }
    let last = s.store.last_position(table).await?;
    page.within(1, last, default)
}

/// Runs CPU-bound library code on the blocking pool; a panic there is a 500, not a crash.
pub(crate) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> ApiResult<T> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| ApiError::internal(format!("blocking task: {e}")))
}

/// The largest seed the API takes: 2^53 − 1, the largest integer a JavaScript client (a
/// dashboard) reads back exactly from JSON.
pub const MAX_SEED: u64 = (1 << 53) - 1;

/// How many calibrations one weighing chooses from: a train's `calibration_ids` (1 to this), or
/// the newest of a site's calibrations that an estimate or a train looks through.
pub const MAX_CALIBRATIONS_CHOSEN_FROM: usize = 256;

pub(crate) fn check_seed(field: &str, seed: u64) -> Result<(), ApiError> {
    if seed > MAX_SEED {
        return Err(ApiError::invalid(
            field,
            format!("must be at most 2^53 − 1 = {MAX_SEED} (got {seed})"),
        ));
    }
    Ok(())
}

/// `?limit=&cursor=` as documented (the extractor is [`super::extract::Page`]; every list also
/// takes these two and, where it says so, `site_id`; any other parameter is a `400`).
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)]
pub struct PageParams {
    /// Items per page, 1 to 500 (default 50).
    #[param(minimum = 1, maximum = 500, example = 50)]
    limit: Option<u32>,
    /// `next_cursor` of the previous page; omitted (or empty) for the first page. Anything else
    /// (a position the list never reached, text) is a `400` naming `cursor`.
    #[param(example = "c12", pattern = "^(c-?[0-9]+)?$")]
    cursor: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_page_ends_at_its_limit_or_before_the_item_that_would_pass_its_cap() {
        let items = [(1, "[1]"), (2, "[22]"), (3, "[333]"), (4, "[4444]")];
        let page = |limit, cap| -> serde_json::Value {
            serde_json::from_str(&page_body(items.iter().copied(), limit, cap)).expect("JSON")
        };
        let all = page(10, 1 << 20);
        assert_eq!(
            all,
            serde_json::json!({"items": [[1], [22], [333], [4444]]})
        );
        assert_eq!(
            page(2, 1 << 20),
            serde_json::json!({"items": [[1], [22]], "next_cursor": "c2"})
        );
        // `{"items":[` is 10 bytes: [1],[22] make 18, [333] would make 24.
        assert_eq!(
            page(10, 23),
            serde_json::json!({"items": [[1], [22]], "next_cursor": "c2"})
        );
        assert_eq!(
            page(10, 24),
            serde_json::json!({"items": [[1], [22], [333]], "next_cursor": "c3"})
        );
        // At least one item, however small the cap.
        assert_eq!(
            page(10, 1),
            serde_json::json!({"items": [[1]], "next_cursor": "c1"})
        );
        assert_eq!(page_body(std::iter::empty(), 10, 1), "{\"items\":[]}");
    }
}
