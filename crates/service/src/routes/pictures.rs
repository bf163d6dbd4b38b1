//! What every picture route shares (docs/plots.md): the documented `?width=&height=`, the
//! strict reading of a picture's query, and the SVG response.

use axum::http::StatusCode;
use axum::response::Response;

use crate::error::{ApiError, ApiResult};
use crate::extract::percent_decode;

/// `?width=&height=` of the pictures, as documented (read by [`railwim_plot::PlotQuery`]).
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)]
pub struct PlotParams {
    /// The picture's width in pixels, 200 to 4000 (default 800).
    #[param(minimum = 200, maximum = 4000, example = 800)]
    width: Option<u32>,
    /// The picture's height in pixels, 200 to 4000 (default 500).
    #[param(minimum = 200, maximum = 4000, example = 500)]
    height: Option<u32>,
}

/// The parameters a picture takes (its values read by [`plot_query`]): any other is a `400`.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
pub struct PictureKeys {
    width: Option<String>,
    height: Option<String>,
}

/// A picture's query parameters; one that is not acceptable is a 400 naming it.
/// The values are read percent-decoded, as every query's are (`height=%33%30%30` is 300).
pub(crate) fn plot_query(uri: &axum::http::Uri) -> ApiResult<railwim_plot::PlotQuery> {
    let decoded = uri
        .query()
        .unwrap_or("")
        .split('&')
        .map(|pair| {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            match (percent_decode(k), percent_decode(v)) {
                (Some(k), Some(v)) if pair.contains('=') => format!("{k}={v}"),
                (Some(k), Some(_)) => k,
                _ => pair.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("&");
    railwim_plot::PlotQuery::parse(&decoded)
        .map_err(|e| ApiError::bad_parameter(&e.field, e.message))
}

/// An SVG picture as the response.
pub(crate) fn svg_response(svg: String) -> Response {
    use axum::http::{HeaderValue, header};
    use axum::response::IntoResponse;
    let mut res = (StatusCode::OK, svg).into_response();
    res.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("image/svg+xml"),
    );
    res
}
