//! `GET /health`: liveness and the depth of the job queue.

use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;

use super::json_body;
use crate::AppState;
use crate::api::{Health, QueueDepth};
use crate::error::{ApiError, ApiResult};
use crate::extract::{ApiQuery, NoQuery};

/// Liveness and the depth of the job queue (calibrations and studies, of every process on the
/// database).
#[utoipa::path(get, path = "/health", tag = "service", operation_id = "health",
    responses((status = 200, description = "The service and its store answer", body = Health)))]
pub async fn health(State(s): State<AppState>, _: ApiQuery<NoQuery>) -> ApiResult<Response> {
    let depth = s.queue.depth().await.map_err(ApiError::unavailable)?;
    json_body(
        StatusCode::OK,
        &Health {
            status: "ok".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            workers: s.workers,
            queue: QueueDepth {
                queued: depth.queued,
                running: depth.running,
            },
        },
        None,
    )
}
