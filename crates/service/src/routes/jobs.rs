//! What the two job resources, `/v1/calibrations` and `/v1/studies`, share: both are jobs of the
//! one queue (a `kind` apart), so a submission is queued once per request, capped by the queue's
//! length, cancelled, listed and read back from its stored row by the same code here; each route
//! module keeps only what is its own (its request's checks, its resource's types).

use axum::http::StatusCode;
use axum::response::Response;
use serde::de::DeserializeOwned;

use super::{blocking, json_body};
use crate::AppState;
use crate::api::{JobAccepted, JobError, JobProgress, JobStatus};
use crate::clock::rfc3339;
use crate::error::{ApiError, ApiResult};
use crate::extract::Page;
use crate::jobs::Submitted;
use crate::store::{JobKind, JobRow};

/// A job resource: its kind in the queue, the noun its messages use and its collection's path.
pub(crate) struct JobRoute {
    /// Its `as_str` ("calibration", "study") names the resource in a `404` or `409`'s detail.
    pub kind: JobKind,
    /// "/v1/calibrations": the `Location` of a job is this, `/`, its id.
    pub path: &'static str,
}

/// A stored job row read back: the parts every job resource has, with its request and (when
/// asked for and present) its result parsed as the resource's own types.
pub(crate) struct JobParts<Req, Res> {
    pub id: String,
    pub status: JobStatus,
    pub progress: JobProgress,
    pub request: Req,
    pub result: Option<Res>,
    pub error: Option<JobError>,
    pub attempts: i64,
    pub created_at: String,
    pub updated_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
}

/// A stored row as its parts; `with_result` false leaves the (large) result unread, as lists do.
/// A row that does not parse is the store's fault (its message names the job), not the caller's.
pub(crate) fn job_parts<Req: DeserializeOwned, Res: DeserializeOwned>(
    row: JobRow,
    with_result: bool,
) -> Result<JobParts<Req, Res>, String> {
    let id = row.id;
    let request: Req =
        serde_json::from_str(&row.request).map_err(|e| format!("job {id}: stored request: {e}"))?;
    let result = match (with_result, row.result) {
        (true, Some(r)) => Some(
            serde_json::from_str::<Res>(&r).map_err(|e| format!("job {id}: stored result: {e}"))?,
        ),
        _ => None,
    };
    // An error that is not the JSON form (written by hand, or by an older version) is kept as
    // its message.
    let error = row.error.map(|e| {
        serde_json::from_str::<JobError>(&e).unwrap_or(JobError {
            message: e,
            field: None,
        })
    });
    Ok(JobParts {
        id,
        status: row.status,
        progress: JobProgress {
            done: row.progress_done,
            total: row.progress_total,
        },
        request,
        result,
        error,
        attempts: row.attempts,
        created_at: rfc3339(row.created_ms),
        updated_at: rfc3339(row.updated_ms),
        started_at: row.started_ms.map(rfc3339),
        finished_at: row.finished_ms.map(rfc3339),
    })
}

impl JobRoute {
    /// `202` (queued) or `200` (the live job of the same request) with the job's `Location`.
    fn accepted(&self, status: StatusCode, id: String, job: JobStatus) -> ApiResult<Response> {
        let location = format!("{}/{id}", self.path);
        json_body(status, &JobAccepted { id, status: job }, Some(&location))
    }

    /// Queues a request whose idempotency key is `hash` and whose serialized form (every default
    /// filled in) is `request`, with `vehicle` beside it for the worker and `steps` the total its
    /// progress counts to. The same request again answers `200` with the live job before anything
    /// else; then a full queue is a `429`; then `check`, on the interactive pool, may refuse it
    /// (a `422` naming the field) before anything is stored.
    pub async fn submit(
        &self,
        s: &AppState,
        hash: &str,
        request: &str,
        vehicle: &str,
        steps: u64,
        check: impl FnOnce() -> Result<(), ApiError> + Send + 'static,
    ) -> ApiResult<Response> {
        if let Some((id, status)) = s.queue.live_job(hash).await? {
            return self.accepted(StatusCode::OK, id, status);
        }
        // A soft cap (concurrent submissions may pass it by a few), over both kinds, which wait in
        // the one queue: its length bounds how far behind the workers can fall and how much a
        // client can make the service owe.
        if s.queue.depth().await?.queued >= s.max_queued as i64 {
            return Err(ApiError::queue_full(s.max_queued));
        }
        let pool = s.interactive.clone();
        blocking(move || pool.install(check)).await??;
        match s
            .queue
            .submit_job(self.kind, hash, request, vehicle, steps)
            .await?
        {
            Submitted::Created(id) => self.accepted(StatusCode::ACCEPTED, id, JobStatus::Queued),
            Submitted::Existing(id, status) => self.accepted(StatusCode::OK, id, status),
        }
    }

    /// The stored row of job `id`, or a `404` naming the resource.
    pub async fn row(&self, s: &AppState, id: &str) -> ApiResult<JobRow> {
        s.store
            .job_of(self.kind, id)
            .await?
            .ok_or_else(|| ApiError::not_found(self.kind.as_str(), id))
    }

    /// A page of jobs in submission order, without their results, each as `resource` makes it
    /// (a page of [`super::page_of`]); of one site when `site_id` is given. The cursor must be a
    /// position this kind of job has reached.
    pub async fn list<T: serde::Serialize>(
        &self,
        s: &AppState,
        page: &Page,
        site_id: Option<&str>,
        resource: fn(JobRow, bool) -> Result<T, String>,
    ) -> ApiResult<Response> {
        let after = match page.after {
            None => 0,
            Some(_) => {
                let last = s.store.last_job_position(self.kind).await?;
                page.within(1, last, 0)?
            }
        };
        let rows = s
            .store
            .list_jobs_of(self.kind, site_id, after, i64::from(page.limit) + 1)
            .await?;
        let mut items = Vec::with_capacity(rows.len());
        for row in rows {
            let seq = row.seq;
            let item = resource(row, false).map_err(ApiError::internal)?;
            items.push((
                seq,
                serde_json::to_string(&item).map_err(ApiError::internal)?,
            ));
        }
        Ok(super::page_of(
            items.iter().map(|(p, t)| (*p, t.as_str())),
            page.limit,
        ))
    }

    /// Cancels job `id`: `Ok` once it is `cancelled` (now, or already); a `404` for no such job;
    /// a `409` for one that has already ended otherwise.
    pub async fn cancel(&self, s: &AppState, id: &str) -> ApiResult<()> {
        match s.queue.cancel_of(self.kind, id).await? {
            None => Err(ApiError::not_found(self.kind.as_str(), id)),
            Some(JobStatus::Cancelled) => Ok(()),
            Some(other) => Err(ApiError::conflict(format!(
                "{} {id} has already {}; only a queued or running job can be cancelled",
                self.kind.as_str(),
                other.as_str()
            ))),
        }
    }
}
