//! What the two job resources, `/v1/calibrations` and `/v1/studies`, share: both are jobs of the
//! one queue (a `kind` apart), so a submission is queued once per request, capped by the queue's
//! length, cancelled, listed and read back from its stored row by the same code here; each route
//! module keeps only what is its own (its request's checks, its resource's types).

use axum::http::StatusCode;
use axum::response::Response;
use serde::de::DeserializeOwned;

use super::{blocking, json_body};
use crate::AppState;
use crate::api::{JobAccepted, JobStatus};
use crate::error::{ApiError, ApiResult};
use crate::extract::Page;
use crate::jobs::Submitted;
use crate::store::{Job, JobKind};

/// A job resource: its kind in the queue, the noun its messages use and its collection's path.
pub(crate) struct JobRoute {
    /// Its `as_str` ("calibration", "study") names the resource in a `404` or `409`'s detail.
    pub kind: JobKind,
    /// "/v1/calibrations": the `Location` of a job is this, `/`, its id.
    pub path: &'static str,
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

    /// Job `id` with its request and (with `with_result`) its result as the resource's types, or
    /// a `404` naming the resource.
    pub async fn job<Req, Res>(
        &self,
        s: &AppState,
        id: &str,
        with_result: bool,
    ) -> ApiResult<Job<Req, Res>>
    where
        Req: DeserializeOwned,
        Res: DeserializeOwned + Send + 'static,
    {
        s.store
            .job(self.kind, id, with_result)
            .await?
            .ok_or_else(|| ApiError::not_found(self.kind.as_str(), id))
    }

    /// A page of jobs in submission order, without their results, each as `resource` makes it
    /// (a page of [`super::page_of`]); of one site when `site_id` is given. The cursor must be a
    /// position this kind of job has reached.
    pub async fn list<Req, Res, T>(
        &self,
        s: &AppState,
        page: &Page,
        site_id: Option<&str>,
        resource: fn(Job<Req, Res>) -> T,
    ) -> ApiResult<Response>
    where
        Req: DeserializeOwned,
        Res: DeserializeOwned + Send + 'static,
        T: serde::Serialize,
    {
        let after = match page.after {
            None => 0,
            Some(_) => {
                let last = s.store.last_job_position(self.kind).await?;
                page.within(1, last, 0)?
            }
        };
        let jobs = s
            .store
            .jobs::<Req, Res>(self.kind, site_id, after, i64::from(page.limit) + 1)
            .await?;
        let mut items = Vec::with_capacity(jobs.len());
        for job in jobs {
            let seq = job.seq;
            items.push((
                seq,
                serde_json::to_string(&resource(job)).map_err(ApiError::internal)?,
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
