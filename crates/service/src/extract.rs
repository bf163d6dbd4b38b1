//! Request extraction with problem+json rejections: a JSON body extractor that names the field
//! serde stopped at, the body-size guard, and list paging.

use axum::body::Body;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{HeaderMap, header, request::Parts};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde::de::DeserializeOwned;

use super::AppState;
use super::error::ApiError;

/// Default request body limit (docs/interface.md: 16 MiB).
pub const DEFAULT_MAX_BODY_BYTES: usize = 16 * 1024 * 1024;

/// Rejects a request whose declared `Content-Length` is over the limit before its body is read
/// (a client sending 1 GB learns it at once, and we never buffer it).
pub async fn content_length_guard(
    state: axum::extract::State<AppState>,
    req: Request,
    next: Next,
) -> Response {
    if let Some(len) = declared_length(req.headers())
        && len > state.max_body_bytes as u64
    {
        return ApiError::too_large(state.max_body_bytes).into_response();
    }
    next.run(req).await
}

fn declared_length(headers: &HeaderMap) -> Option<u64> {
    headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|s| s.trim().parse().ok())
}

/// `application/json` or any `application/*+json`, parameters (charset) allowed.
pub(crate) fn is_json(content_type: &str) -> bool {
    let essence = content_type
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
}

/// The route a request is for, as its errors name it: `POST /v1/trains` (the route's pattern,
/// not the path with its ids).
pub(crate) fn route_of(
    method: &axum::http::Method,
    uri: &axum::http::Uri,
    ext: &axum::http::Extensions,
) -> String {
    let path = ext
        .get::<axum::extract::MatchedPath>()
        .map_or_else(|| uri.path().to_string(), |m| m.as_str().to_string());
    format!("{method} {path}")
}

/// The `Content-Type` a request declares (`None`: none; a value that is not text is named so).
pub(crate) fn content_type(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(header::CONTENT_TYPE)
        .map(|v| v.to_str().unwrap_or("(not text)"))
}

/// Bodies above this many bytes are parsed on tokio's blocking pool rather than on the request's
/// async thread (docs/service.md "Limits"; docs/validation.md "The service, measured"): a 15 MB
/// study takes about 0.45 s to parse, which would stall every other request that thread serves.
pub const BLOCKING_PARSE_BYTES: usize = 256 * 1024;

/// A JSON body. Rejections: 415 (not JSON, naming the media type the route takes), 413 (over the
/// limit, also for bodies without a `Content-Length`), 400 (not well-formed JSON), 422 (wrong
/// type, missing, unknown or duplicate field; the field is named from serde's path). A body over
/// [`BLOCKING_PARSE_BYTES`] is parsed on the blocking pool, with the same rejections.
pub struct ApiJson<T>(pub T);

impl<T: DeserializeOwned + Send + 'static> FromRequest<AppState> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        let bytes = JsonBytes::from_request(req, state).await?.0;
        parse_json_body(bytes).await.map(ApiJson)
    }
}

/// A JSON body's bytes, unparsed: the content type and the size checked as [`ApiJson`] checks
/// them.
pub struct JsonBytes(pub axum::body::Bytes);

impl FromRequest<AppState> for JsonBytes {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        let limit = state.max_body_bytes;
        match content_type(req.headers()) {
            Some(ct) if is_json(ct) => {}
            other => {
                let route = route_of(req.method(), req.uri(), req.extensions());
                return Err(ApiError::media_type_not_taken(
                    &route,
                    &["application/json"],
                    other,
                ));
            }
        }
        if declared_length(req.headers()).is_some_and(|len| len > limit as u64) {
            return Err(ApiError::too_large(limit));
        }
        read_limited(req.into_body(), limit).await.map(JsonBytes)
    }
}

/// [`parse_json`] of a request body: on the request's thread when it is small, on the blocking
/// pool above [`BLOCKING_PARSE_BYTES`].
pub async fn parse_json_body<T: DeserializeOwned + Send + 'static>(
    bytes: axum::body::Bytes,
) -> Result<T, ApiError> {
    if bytes.len() <= BLOCKING_PARSE_BYTES {
        return parse_json(&bytes);
    }
    tokio::task::spawn_blocking(move || parse_json(&bytes))
        .await
        .map_err(|e| ApiError::internal(format!("blocking task: {e}")))?
}

/// A body read whole, refused past `limit` bytes (413).
pub(crate) async fn read_limited(body: Body, limit: usize) -> Result<axum::body::Bytes, ApiError> {
    axum::body::to_bytes(body, limit).await.map_err(|e| {
        // http-body-util's LengthLimitError is the only error that mentions the limit; anything
        // else is a broken connection or a malformed chunked body.
        let mut source: Option<&dyn std::error::Error> = Some(&e);
        while let Some(s) = source {
            if s.to_string().contains("length limit exceeded") {
                return ApiError::too_large(limit);
            }
            source = s.source();
        }
        ApiError::malformed_json(format!("the body could not be read: {e}"))
    })
}

/// Parses a JSON document, naming the field where serde stopped.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        // "." is the document itself and "?" a position serde could not name (an EOF).
        let field = if path == "." || path.contains('?') {
            String::new()
        } else {
            path
        };
        let inner = e.into_inner();
        // serde reports a missing or a duplicate field at its parent; name the field itself.
        let msg = inner.to_string();
        let field = match msg
            .strip_prefix("missing field `")
            .or_else(|| msg.strip_prefix("duplicate field `"))
            .and_then(|r| r.split('`').next())
        {
            Some(name) if field.is_empty() => name.to_string(),
            Some(name) => format!("{field}.{name}"),
            None => field,
        };
        match inner.classify() {
            serde_json::error::Category::Data => ApiError::invalid(&field, inner.to_string()),
            _ => ApiError::malformed_json(inner.to_string()).with_field(field),
        }
    })?;
    de.end()
        .map_err(|e| ApiError::malformed_json(e.to_string()))?;
    Ok(value)
}

// --- queries -------------------------------------------------------------------------------------

/// A query string read strictly (docs/service.md "Queries"): `T` lists every parameter its
/// route takes as an `Option<String>` field, with `#[serde(deny_unknown_fields)]`, and the
/// typed readers below turn each value into what it means. A parameter the route does not take
/// is a `400` naming it and listing those it takes; one given twice is a `400` naming it; a value
/// that does not read is a `400` naming its parameter and saying what it takes.
pub struct ApiQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        let route = route_of(&parts.method, &parts.uri, &parts.extensions);
        parse_query(&route, parts.uri.query().unwrap_or("")).map(ApiQuery)
    }
}

/// The query of a route that takes no parameters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoQuery {}

/// `%XX` and `+` decoded (application/x-www-form-urlencoded); `None` when the result is not
/// UTF-8.
pub(crate) fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match b[i] {
            b'+' => out.push(b' '),
            b'%' if i + 2 < b.len() => match (hex(b[i + 1]), hex(b[i + 2])) {
                (Some(h), Some(l)) => {
                    out.push((h * 16 + l) as u8);
                    i += 2;
                }
                _ => out.push(b'%'),
            },
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8(out).ok()
}

/// Reads `query` (without its `?`) as `T` for `route` (named in the messages).
pub fn parse_query<T: DeserializeOwned>(route: &str, query: &str) -> Result<T, ApiError> {
    let mut map = serde_json::Map::new();
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        let (Some(key), Some(value)) = (percent_decode(key), percent_decode(value)) else {
            return Err(ApiError::bad_parameter(
                "query",
                format!("{pair:?} is not UTF-8 text once decoded"),
            ));
        };
        if map.contains_key(&key) {
            return Err(ApiError::bad_parameter(
                &key,
                "is given twice: give each parameter once",
            ));
        }
        map.insert(key, serde_json::Value::String(value));
    }
    T::deserialize(serde_json::Value::Object(map)).map_err(|e| {
        let msg = e.to_string();
        let unknown = msg
            .strip_prefix("unknown field `")
            .and_then(|r| r.split_once('`'));
        match unknown {
            Some((name, rest)) => {
                let takes = match rest.trim_start_matches(", ") {
                    r if r.starts_with("there are no fields") => "it takes none".to_string(),
                    r => {
                        let list = r
                            .trim_start_matches("expected one of ")
                            .trim_start_matches("expected ");
                        format!("it takes {list}")
                    }
                };
                ApiError::bad_parameter(name, format!("is not a parameter of {route}: {takes}"))
            }
            None => ApiError::bad_parameter("query", msg),
        }
    })
}

/// A parameter's value as a finite number; `what` says what it takes (named in the refusal).
pub fn query_number(field: &str, value: Option<&str>, what: &str) -> Result<Option<f64>, ApiError> {
    let Some(v) = value else { return Ok(None) };
    match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(Some(x)),
        _ => Err(ApiError::bad_parameter(
            field,
            format!("must be {what} (got {v:?})"),
        )),
    }
}

/// A parameter's value as one of a type's words (an enum, a line category), read as the same
/// word in a JSON body is: the refusal says what the type takes.
pub fn query_word<T: DeserializeOwned>(
    field: &str,
    value: Option<&str>,
) -> Result<Option<T>, ApiError> {
    let Some(v) = value else { return Ok(None) };
    serde_json::from_value(serde_json::Value::String(v.to_string()))
        .map(Some)
        .map_err(|e| {
            let msg = e.to_string();
            // serde's words for an enum: "unknown variant `x`, expected one of `a`, `b`"; a
            // type's own check says "field: what it takes".
            let detail = match msg.split_once(", expected ") {
                Some((_, list)) if msg.starts_with("unknown variant") => {
                    format!("must be {list} (got {v:?})")
                }
                _ => msg
                    .strip_prefix(&format!("{field}: "))
                    .unwrap_or(&msg)
                    .to_string(),
            };
            ApiError::bad_parameter(field, detail)
        })
}

/// `?limit=&cursor=` of the list endpoints, read; the cursor is checked against the list
/// ([`Page::within`]) by each route, which knows the list's positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Page {
    pub limit: u32,
    /// Return items strictly after this position (`None`: from the start).
    pub after: Option<i64>,
}

pub const DEFAULT_LIMIT: u32 = 50;
pub const MAX_LIMIT: u32 = 500;

/// The query of a list: its paging.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PageQuery {
    limit: Option<String>,
    cursor: Option<String>,
}

/// The query of a list that takes a site filter.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SitePageQuery {
    limit: Option<String>,
    cursor: Option<String>,
    site_id: Option<String>,
}

impl Page {
    /// A page from the values of `limit` and `cursor`.
    pub fn new(limit: Option<&str>, cursor: Option<&str>) -> Result<Page, ApiError> {
        let limit = limit_param(limit, DEFAULT_LIMIT, MAX_LIMIT)?;
        let after = match cursor {
            // An empty cursor is the first page, as an absent one.
            None | Some("") => None,
            Some(value) => Some(decode_cursor(value).ok_or_else(bad_cursor)?),
        };
        Ok(Page { limit, after })
    }

    /// The position to page after, checked against the list's positions: a cursor must be a
    /// position from `first` to `last` (`None`: the list is empty), as only those can have been
    /// returned (docs/service.md "Paging"); `default` when no cursor was given.
    pub fn within(&self, first: i64, last: Option<i64>, default: i64) -> Result<i64, ApiError> {
        match self.after {
            None => Ok(default),
            Some(p) if last.is_some_and(|l| (first..=l).contains(&p)) => Ok(p),
            Some(_) => Err(bad_cursor()),
        }
    }
}

/// A `limit` parameter: `default` when absent, else an integer from 1 to `max` (a `400` naming
/// `limit` otherwise). Lists and the train export read it alike.
pub fn limit_param(value: Option<&str>, default: u32, max: u32) -> Result<u32, ApiError> {
    let Some(value) = value else {
        return Ok(default);
    };
    value
        .parse::<u32>()
        .ok()
        .filter(|l| (1..=max).contains(l))
        .ok_or_else(|| {
            ApiError::bad_parameter(
                "limit",
                format!("must be an integer from 1 to {max} (got {value:?})"),
            )
        })
}

fn bad_cursor() -> ApiError {
    ApiError::bad_parameter(
        "cursor",
        "is not a cursor this service returned for this list: give the next_cursor of a page, or none for the first page",
    )
}

impl<S: Send + Sync> FromRequestParts<S> for Page {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let ApiQuery(q) = ApiQuery::<PageQuery>::from_request_parts(parts, state).await?;
        Page::new(q.limit.as_deref(), q.cursor.as_deref())
    }
}

/// A list's paging and its `?site_id=` filter.
#[derive(Debug, Clone, PartialEq)]
pub struct SitePage {
    pub page: Page,
    pub site_id: Option<String>,
}

impl<S: Send + Sync> FromRequestParts<S> for SitePage {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let ApiQuery(q) = ApiQuery::<SitePageQuery>::from_request_parts(parts, state).await?;
        Ok(SitePage {
            page: Page::new(q.limit.as_deref(), q.cursor.as_deref())?,
            site_id: q.site_id,
        })
    }
}

/// Cursors are opaque to clients: `c` + the position of the last item returned, so that a
/// client cannot mistake them for ids or do arithmetic on them.
pub fn encode_cursor(position: i64) -> String {
    format!("c{position}")
}

pub fn decode_cursor(s: &str) -> Option<i64> {
    s.strip_prefix('c')?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_media_types() {
        assert!(is_json("application/json"));
        assert!(is_json("Application/JSON; charset=utf-8"));
        assert!(is_json("application/merge-patch+json"));
        assert!(!is_json("text/plain"));
        assert!(!is_json("application/jsonx"));
    }

    #[test]
    fn parse_errors_name_the_field() {
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct Inner {
            b: u8,
        }
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct Outer {
            a: Inner,
        }
        let e = parse_json::<Outer>(br#"{"a": {"b": "x"}}"#).unwrap_err();
        assert_eq!(e.status().as_u16(), 422);
        assert_eq!(e.field.as_deref(), Some("a.b"));
        let e = parse_json::<Outer>(br#"{"a": {"b": 1}"#).unwrap_err();
        assert_eq!(e.status().as_u16(), 400);
        let e = parse_json::<Outer>(br#"{"a": {"b": 1}} x"#).unwrap_err();
        assert_eq!(e.status().as_u16(), 400);
    }

    #[derive(serde::Deserialize, Debug, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Q {
        site_id: Option<String>,
        limit: Option<String>,
    }

    #[test]
    fn queries_are_strict() {
        let q: Q = parse_query("GET /x", "site_id=a%20b+c&limit=").unwrap();
        assert_eq!(q.site_id.as_deref(), Some("a b c"));
        assert_eq!(q.limit.as_deref(), Some(""));
        let e = parse_query::<Q>("GET /x", "sitee=1").unwrap_err();
        assert_eq!(e.status().as_u16(), 400);
        assert_eq!(e.field.as_deref(), Some("sitee"));
        assert!(e.detail.contains("GET /x"), "{}", e.detail);
        assert!(
            e.detail.contains("it takes `site_id` or `limit`"),
            "{}",
            e.detail
        );
        let e = parse_query::<Q>("GET /x", "limit=1&limit=2").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("limit"));
        let e = parse_query::<NoQuery>("GET /y", "x").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("x"));
        assert!(e.detail.ends_with("it takes none"), "{}", e.detail);
        let e = parse_query::<Q>("GET /x", "site_id=%FF").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("query"));
        assert_eq!(percent_decode("100%"), Some("100%".into()));
        assert_eq!(percent_decode("%4"), Some("%4".into()));
    }

    #[test]
    fn query_values_name_their_parameter_and_what_it_takes() {
        use railwim_wim::estimate::{Estimator, LineClass};
        let e = query_word::<Estimator>("estimator", Some("best")).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("estimator"));
        assert!(e.detail.contains("`coherent`"), "{}", e.detail);
        let e = query_word::<LineClass>("line_category", Some("d4")).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("line_category"));
        assert!(e.detail.starts_with("must be an EN 15528"), "{}", e.detail);
        assert_eq!(
            query_word::<LineClass>("line_category", Some("D4"))
                .unwrap()
                .map(|c| c.to_string()),
            Some("D4".to_string())
        );
        assert_eq!(query_number("c", Some("0.5"), "x").unwrap(), Some(0.5));
        let e = query_number("c", Some("inf"), "a number").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("c"));
        assert_eq!(query_number("c", None, "x").unwrap(), None);
    }

    #[test]
    fn a_cursor_must_be_a_position_the_list_reached() {
        let p = |c: &str| Page::new(None, Some(c));
        assert_eq!(p("").unwrap().within(1, None, 7).unwrap(), 7);
        assert_eq!(p("c3").unwrap().within(1, Some(3), 0).unwrap(), 3);
        for (c, first, last) in [
            ("c4", 1, Some(3)),
            ("c0", 1, Some(3)),
            ("c-1", 1, Some(3)),
            ("c1", 1, None),
        ] {
            assert_eq!(
                p(c).unwrap()
                    .within(first, last, 0)
                    .unwrap_err()
                    .field
                    .as_deref(),
                Some("cursor"),
                "{c}"
            );
        }
        assert_eq!(p("c-1").unwrap().within(-2, Some(0), 0).unwrap(), -1);
        for bad in ["zz", "12", "c", "c1.5", "c99999999999999999999"] {
            assert_eq!(
                p(bad).unwrap_err().field.as_deref(),
                Some("cursor"),
                "{bad}"
            );
        }
        assert_eq!(
            Page::new(Some("0"), None).unwrap_err().field.as_deref(),
            Some("limit")
        );
    }

    #[tokio::test]
    async fn a_large_body_parses_as_a_small_one() {
        #[derive(serde::Deserialize, Debug, PartialEq)]
        #[serde(deny_unknown_fields)]
        struct Loads {
            loads_n: Vec<f64>,
        }
        for n in [3usize, 100_000] {
            let mut loads: Vec<String> = vec!["1.5".into(); n];
            let good = format!("{{\"loads_n\": [{}]}}", loads.join(","));
            assert_eq!(good.len() > BLOCKING_PARSE_BYTES, n > 3);
            let bytes = axum::body::Bytes::from(good.clone());
            let parsed: Loads = parse_json_body(bytes).await.unwrap();
            assert_eq!(parsed, parse_json::<Loads>(good.as_bytes()).unwrap());
            loads[n - 1] = "\"x\"".into();
            for bad in [
                format!("{{\"loads_n\": [{}]}}", loads.join(",")),
                format!("{{\"loads_n\": [1], \"loads_n\": [{}]}}", loads.join(",")),
                good[..good.len() - 1].to_string(),
            ] {
                let small = parse_json::<Loads>(bad.as_bytes()).unwrap_err();
                let large = parse_json_body::<Loads>(axum::body::Bytes::from(bad))
                    .await
                    .unwrap_err();
                assert_eq!(large.problem(), small.problem());
            }
        }
    }

    #[test]
    fn cursors_round_trip() {
        assert_eq!(decode_cursor(&encode_cursor(-2)), Some(-2));
        assert_eq!(decode_cursor("12"), None);
        assert_eq!(decode_cursor("cx"), None);
    }
}
