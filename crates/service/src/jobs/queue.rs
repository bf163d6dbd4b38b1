//! The queue's state machine, one process's view of it: submission (idempotent on the request),
//! cancellation, claims under a lease token, heartbeats, finishing, hand-back on shutdown and the
//! sweep of orphaned jobs. Each transition is one conditional write in the store.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use tokio::sync::Notify;

use super::QueueConfig;
use crate::api::{JobError, JobStatus};
use crate::ids::new_id;
use crate::store::{JobKind, NewJob, QueueCounts, Store, StoreError, StoreResult};

/// The queue as one process sees it.
pub struct Queue {
    pub store: Store,
    /// This process's lease owner name: unique per start, so that a restarted process never
    /// mistakes its predecessor's leases for its own.
    pub owner: String,
    pub cfg: QueueConfig,
    /// Wakes an idle worker when a job is queued here or re-queued by the sweep.
    pub(super) wake: Notify,
    /// Stop flags of the jobs this process is running, so that a DELETE stops its calibration at
    /// the next profile rather than at the next heartbeat.
    running: Mutex<HashMap<String, Arc<AtomicBool>>>,
}

/// A job claimed by a worker of this process.
pub struct Claim {
    pub id: String,
    /// What the job computes (how the worker reads `request`).
    pub kind: JobKind,
    /// The lease this claim holds: the process's owner name and a token of its own, so that two
    /// claims of one row (after a lease expired under a slow worker) never both pass as the holder.
    pub lease: String,
    /// The normalized request, JSON.
    pub request: String,
    /// The vehicle resolved at submission, JSON.
    pub vehicle_def: String,
}

/// The outcome of a submission.
pub enum Submitted {
    /// A new job (202).
    Created(String),
    /// The live job of the same request (200).
    Existing(String, JobStatus),
}

fn millis(d: std::time::Duration) -> i64 {
    i64::try_from(d.as_millis()).unwrap_or(i64::MAX)
}

impl Queue {
    pub fn new(store: Store, cfg: QueueConfig) -> Arc<Self> {
        Arc::new(Self {
            store,
            owner: new_id("worker"),
            cfg,
            wake: Notify::new(),
            running: Mutex::new(HashMap::new()),
        })
    }

    /// The live job of a request hash, if any.
    pub async fn live_job(&self, hash: &str) -> StoreResult<Option<(String, JobStatus)>> {
        Ok(self.store.live_job(hash).await?.map(|j| (j.id, j.status)))
    }

    /// Queues a job of `kind` unless a live job has the same hash (→ that one); `request` and
    /// `vehicle` are the JSON the worker will run, `steps` the total its progress counts to. The hash must hold the kind, so that two kinds never share
    /// one.
    pub async fn submit_job(
        &self,
        kind: JobKind,
        hash: &str,
        request: &str,
        vehicle: &str,
        steps: u64,
    ) -> StoreResult<Submitted> {
        // A live job can turn cancelled between our refused insert and the look-up; then the next
        // attempt inserts. Three rounds cover any interleaving short of a cancel storm.
        for _ in 0..3 {
            let id = new_id(kind.id_prefix());
            let job = NewJob {
                id: &id,
                kind,
                request_hash: hash,
                request,
                vehicle_def: vehicle,
                progress_total: i64::try_from(steps).unwrap_or(i64::MAX),
                created_ms: crate::clock::now_ms(),
            };
            if self.store.insert_job(&job).await? {
                self.wake.notify_one();
                return Ok(Submitted::Created(id));
            }
            if let Some((id, status)) = self.live_job(hash).await? {
                return Ok(Submitted::Existing(id, status));
            }
        }
        Err(StoreError {
            transient: None,
            detail: "the job kept changing under the submission".into(),
        })
    }

    /// Cancels a queued or running job of `kind`. `Ok(None)`: no such job of that kind;
    /// otherwise its status after.
    pub async fn cancel_of(&self, kind: JobKind, id: &str) -> StoreResult<Option<JobStatus>> {
        if self.store.cancel_job_of(kind, id).await? {
            // If this process runs it, stop it now; another process stops when the store tells it
            // (PostgreSQL's notification) or at its next heartbeat.
            self.stop_if_running(id);
            return Ok(Some(JobStatus::Cancelled));
        }
        self.store.job_status_of(kind, id).await
    }

    /// Asks this process's calibration of job `id`, if it runs one, to stop at its next profile.
    /// Its worker's next conditioned write then finds the job no longer its own.
    pub fn stop_if_running(&self, id: &str) {
        if let Some(flag) = self.running.lock().ok().and_then(|m| m.get(id).cloned()) {
            flag.store(true, Ordering::Relaxed);
        }
    }

    /// How many jobs wait and run.
    pub async fn depth(&self) -> StoreResult<QueueCounts> {
        self.store.queue_counts().await
    }

    /// Puts running jobs whose lease expired back in the queue (or fails them after too many
    /// attempts). Returns how many jobs changed.
    pub async fn sweep(&self) -> StoreResult<u64> {
        let error = serde_json::to_string(&JobError {
            message: format!(
                "abandoned: taken up {} times without finishing",
                self.cfg.max_attempts
            ),
            field: None,
        })
        .unwrap_or_default();
        let n = self
            .store
            .requeue_expired(self.cfg.max_attempts, &error)
            .await?;
        if n > 0 {
            tracing::info!(jobs = n, "re-queued jobs whose lease expired");
            self.wake.notify_waiters();
        }
        Ok(n)
    }

    /// queued → running: the oldest queued job, under a new lease token.
    pub async fn claim(&self) -> StoreResult<Option<Claim>> {
        let lease = format!("{}/{}", self.owner, new_id("lease"));
        let job = self
            .store
            .claim_next(&lease, millis(self.cfg.lease))
            .await?;
        Ok(job.map(|j| Claim {
            id: j.id,
            kind: j.kind,
            lease,
            request: j.request,
            vehicle_def: j.vehicle_def,
        }))
    }

    /// Renews the lease and writes progress; `false` when the job is no longer ours.
    pub async fn heartbeat(&self, job: &Claim, done: usize) -> StoreResult<bool> {
        let done = i64::try_from(done).unwrap_or(i64::MAX);
        self.store
            .renew_lease(&job.id, &job.lease, done, millis(self.cfg.lease))
            .await
    }

    /// running → succeeded with the result's JSON (a calibration, or a study's report).
    pub async fn succeed(&self, job: &Claim, result: &str) {
        self.finish(job, JobStatus::Succeeded, Some(result), None)
            .await;
    }

    /// running → failed, saying why.
    pub async fn fail(&self, job: &Claim, message: String, field: Option<String>) {
        let err = serde_json::to_string(&JobError { message, field }).ok();
        self.finish(job, JobStatus::Failed, None, err.as_deref())
            .await;
    }

    async fn finish(
        &self,
        job: &Claim,
        status: JobStatus,
        result: Option<&str>,
        error: Option<&str>,
    ) {
        let r = self
            .store
            .finish_job(&job.id, &job.lease, status, result, error)
            .await;
        if let Err(e) = r {
            // The lease will expire and the job run again: nothing is lost but time.
            tracing::error!(job = %job.id, error = %e, "could not store the outcome of a {}", job.kind.as_str());
        }
    }

    /// running → queued (a graceful shutdown hands the job to the next start).
    pub async fn requeue(&self, job: &Claim) {
        if let Err(e) = self.store.requeue_job(&job.id, &job.lease).await {
            tracing::error!(job = %job.id, error = %e, "could not re-queue a {}; its lease will expire", job.kind.as_str());
        }
    }

    /// Registers the stop flag of a job this process runs (see [`Queue::cancel_of`]).
    pub fn track(&self, id: &str, stop: Arc<AtomicBool>) {
        if let Ok(mut m) = self.running.lock() {
            m.insert(id.to_string(), stop);
        }
    }

    pub fn untrack(&self, id: &str) {
        if let Ok(mut m) = self.running.lock() {
            m.remove(id);
        }
    }
}
