//! The calibration job queue: rows of the `jobs` table are both the REST resource and the work.
//!
//! A worker claims the oldest queued row with one `UPDATE … RETURNING` (SQLite serializes
//! writers, so two workers can never claim the same row), runs the calibration on the blocking
//! pool, and every heartbeat writes its progress and pushes its lease forward. Every write of a
//! worker is conditioned on `status = 'running' AND lease_owner = me`: when the row was cancelled
//! or its lease was taken over, the write touches nothing and the worker stops. A sweep puts rows
//! whose lease expired (their process died) back in the queue.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use sqlx::SqlitePool;
use tokio::sync::{Notify, watch};
use tokio::task::JoinHandle;
use tokio::time::Instant;

use super::api::{CalibrationJob, JobError, JobProgress, JobStatus, NormalizedCalibration};
use super::db::{new_id, now_ms, rfc3339};
use crate::model::vehicle::VehicleDef;
use crate::wim::WimError;
use crate::wim::calibration::{Calibration, CalibrationSpec, calibrate};

/// Timings of the queue. Defaults suit production; tests shorten them through the environment
/// variables named in docs/service.md.
#[derive(Debug, Clone)]
pub struct QueueConfig {
    /// A running job whose lease is this old is presumed orphaned (its process died).
    pub lease: Duration,
    /// How often a worker renews its lease and writes progress.
    pub heartbeat: Duration,
    /// How often expired leases are swept back into the queue.
    pub sweep: Duration,
    /// How often an idle worker looks for work it was not told about (jobs queued by another
    /// process on the same database, or re-queued by the sweep of one).
    pub poll: Duration,
    /// On shutdown, how long running calibrations may go on before they are stopped and re-queued.
    pub shutdown_grace: Duration,
    /// A job taken up this many times without finishing (it keeps killing its process) fails.
    pub max_attempts: i64,
    /// Test hook: sleep this long after every profile, so that a job is surely mid-run when a
    /// test kills or cancels it. Zero in production.
    pub profile_delay: Duration,
    /// Test hook: a calibration with this seed panics in its worker after its first profile, so
    /// that a test can show a panic fails the job and nothing else. `None` in production.
    pub panic_seed: Option<u64>,
}

impl Default for QueueConfig {
    fn default() -> Self {
        Self {
            lease: Duration::from_secs(10),
            heartbeat: Duration::from_secs(1),
            sweep: Duration::from_secs(2),
            poll: Duration::from_secs(1),
            shutdown_grace: Duration::from_secs(5),
            max_attempts: 5,
            profile_delay: Duration::ZERO,
            panic_seed: None,
        }
    }
}

fn env_ms(name: &str) -> Option<Duration> {
    std::env::var(name)
        .ok()?
        .trim()
        .parse::<u64>()
        .ok()
        .map(Duration::from_millis)
}

impl QueueConfig {
    /// Defaults, overridden by `RAILWIM_LEASE_MS`, `RAILWIM_SHUTDOWN_GRACE_MS` and
    /// `RAILWIM_TEST_PROFILE_DELAY_MS`.
    pub fn from_env() -> Self {
        let mut c = Self::default();
        if let Some(lease) = env_ms("RAILWIM_LEASE_MS").filter(|d| d.as_millis() >= 300) {
            c.lease = lease;
            // Three heartbeats per lease: one late heartbeat never loses a live job.
            c.heartbeat = c.heartbeat.min(lease / 3);
            c.sweep = c.sweep.min(lease / 2);
        }
        if let Some(g) = env_ms("RAILWIM_SHUTDOWN_GRACE_MS") {
            c.shutdown_grace = g;
        }
        if let Some(d) = env_ms("RAILWIM_TEST_PROFILE_DELAY_MS") {
            c.profile_delay = d.min(Duration::from_secs(10));
        }
        c.panic_seed = std::env::var("RAILWIM_TEST_PANIC_SEED")
            .ok()
            .and_then(|s| s.trim().parse().ok());
        c
    }
}

/// The queue as one process sees it.
pub struct Queue {
    pub pool: SqlitePool,
    /// This process's lease owner name: unique per start, so that a restarted process never
    /// mistakes its predecessor's leases for its own.
    pub owner: String,
    pub cfg: QueueConfig,
    wake: Notify,
    /// Stop flags of the jobs this process is running, so that a DELETE stops its calibration at
    /// the next profile rather than at the next heartbeat.
    running: Mutex<HashMap<String, Arc<AtomicBool>>>,
}

struct Claimed {
    id: String,
    /// The lease this claim holds: the process's owner name and a token of its own, so that two
    /// claims of one row (after a lease expired under a slow worker) never both pass as the holder.
    lease: String,
    request: String,
    vehicle_def: String,
}

/// Why a worker asked its calibration to stop.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StopReason {
    /// The process is shutting down: put the job back in the queue.
    Shutdown,
    /// The job was cancelled or its lease went to another worker: leave the row alone.
    Lost,
}

pub const SELECT_JOB: &str = "SELECT id, status, progress_done, progress_total, request, result, error, attempts, \
     created_ms, updated_ms, started_ms, finished_ms FROM jobs";

pub type JobRow = (
    String,
    String,
    i64,
    i64,
    String,
    Option<String>,
    Option<String>,
    i64,
    i64,
    i64,
    Option<i64>,
    Option<i64>,
);

/// A row as the REST resource; `with_result` false leaves the (large) result out, as lists do.
pub fn job_from_row(row: JobRow, with_result: bool) -> Result<CalibrationJob, String> {
    let (
        id,
        status,
        done,
        total,
        request,
        result,
        error,
        attempts,
        created,
        updated,
        started,
        finished,
    ) = row;
    let status =
        JobStatus::parse(&status).ok_or_else(|| format!("job {id}: unknown status {status}"))?;
    let request: NormalizedCalibration =
        serde_json::from_str(&request).map_err(|e| format!("job {id}: stored request: {e}"))?;
    let result = match (with_result, result) {
        (true, Some(r)) => Some(
            serde_json::from_str::<Calibration>(&r)
                .map_err(|e| format!("job {id}: stored result: {e}"))?,
        ),
        _ => None,
    };
    // An error that is not the JSON form (written by hand, or by an older version) is kept as
    // its message.
    let error = error.map(|e| {
        serde_json::from_str::<JobError>(&e).unwrap_or(JobError {
            message: e,
            field: None,
        })
    });
    Ok(CalibrationJob {
        id,
        status,
        progress: JobProgress { done, total },
        request,
        result,
        error,
        attempts,
        created_at: rfc3339(created),
        updated_at: rfc3339(updated),
        started_at: started.map(rfc3339),
        finished_at: finished.map(rfc3339),
    })
}

/// The spec a job runs: the normalized request with the vehicle resolved at submission.
pub fn spec_of(req: &NormalizedCalibration, vehicle: VehicleDef) -> CalibrationSpec {
    CalibrationSpec {
        vehicle,
        axle_loads_n: req.axle_loads_n.clone(),
        track_class: req.track_class,
        speed_mps: req.speed_mps,
        profiles: req.profiles,
        seed: req.seed,
        method: req.method,
        site: req.site.clone(),
        track: req.track.clone(),
    }
}

/// The outcome of a submission.
pub enum Submitted {
    /// A new job (202).
    Created(String),
    /// The live job of the same request (200).
    Existing(String, JobStatus),
}

impl Queue {
    pub fn new(pool: SqlitePool, cfg: QueueConfig) -> Arc<Self> {
        Arc::new(Self {
            pool,
            owner: new_id("worker"),
            cfg,
            wake: Notify::new(),
            running: Mutex::new(HashMap::new()),
        })
    }

    /// The live job of a request hash, if any.
    pub async fn live_job(&self, hash: &str) -> Result<Option<(String, JobStatus)>, sqlx::Error> {
        let row: Option<(String, String)> = sqlx::query_as(
            "SELECT id, status FROM jobs WHERE request_hash = ? AND status IN ('queued', 'running', 'succeeded')",
        )
        .bind(hash)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.and_then(|(id, s)| JobStatus::parse(&s).map(|s| (id, s))))
    }

    /// Inserts a job unless a live one has the same hash. The unique partial index decides, so
    /// concurrent identical submissions make exactly one row.
    pub async fn submit(
        &self,
        hash: &str,
        request: &NormalizedCalibration,
        vehicle: &VehicleDef,
    ) -> Result<Submitted, sqlx::Error> {
        let request_json = serde_json::to_string(request).unwrap_or_default();
        let vehicle_json = serde_json::to_string(vehicle).unwrap_or_default();
        // A live job can turn cancelled between our failed insert and the look-up; then the next
        // attempt inserts. Three rounds cover any interleaving short of a cancel storm.
        for _ in 0..3 {
            let id = new_id("cal");
            let now = now_ms();
            let inserted = sqlx::query(
                "INSERT INTO jobs (id, request_hash, request, vehicle_def, status, progress_total, created_ms, updated_ms) \
                 VALUES (?, ?, ?, ?, 'queued', ?, ?, ?) ON CONFLICT DO NOTHING",
            )
            .bind(&id)
            .bind(hash)
            .bind(&request_json)
            .bind(&vehicle_json)
            .bind(i64::from(request.profiles))
            .bind(now)
            .bind(now)
            .execute(&self.pool)
            .await?
            .rows_affected();
            if inserted == 1 {
                self.wake.notify_one();
                return Ok(Submitted::Created(id));
            }
            if let Some((id, status)) = self.live_job(hash).await? {
                return Ok(Submitted::Existing(id, status));
            }
        }
        Err(sqlx::Error::Protocol(
            "the job kept changing under the submission".into(),
        ))
    }

    /// Cancels a queued or running job. `Ok(None)`: no such job; otherwise its status after.
    pub async fn cancel(&self, id: &str) -> Result<Option<JobStatus>, sqlx::Error> {
        let now = now_ms();
        let done = sqlx::query(
            "UPDATE jobs SET status = 'cancelled', lease_owner = NULL, lease_expires_ms = NULL, \
             finished_ms = ?, updated_ms = ? WHERE id = ? AND status IN ('queued', 'running')",
        )
        .bind(now)
        .bind(now)
        .bind(id)
        .execute(&self.pool)
        .await?
        .rows_affected();
        if done == 1 {
            // If this process runs it, stop it now; another process stops at its next heartbeat.
            if let Some(flag) = self.running.lock().ok().and_then(|m| m.get(id).cloned()) {
                flag.store(true, Ordering::Relaxed);
            }
            return Ok(Some(JobStatus::Cancelled));
        }
        let status: Option<(String,)> = sqlx::query_as("SELECT status FROM jobs WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(status.and_then(|(s,)| JobStatus::parse(&s)))
    }

    /// How many jobs wait in the queue (the partial index on status makes this cheap).
    pub async fn queued(&self) -> Result<i64, sqlx::Error> {
        let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM jobs WHERE status = 'queued'")
            .fetch_one(&self.pool)
            .await?;
        Ok(n)
    }

    pub async fn depth(&self) -> Result<(i64, i64), sqlx::Error> {
        sqlx::query_as(
            "SELECT COALESCE(SUM(status = 'queued'), 0), COALESCE(SUM(status = 'running'), 0) FROM jobs \
             WHERE status IN ('queued', 'running')",
        )
        .fetch_one(&self.pool)
        .await
    }

    /// Puts running jobs whose lease expired back in the queue (or fails them after too many
    /// attempts). Returns how many rows changed.
    pub async fn sweep(&self) -> Result<u64, sqlx::Error> {
        let now = now_ms();
        let error = serde_json::json!({
            "message": format!("abandoned: taken up {} times without finishing", self.cfg.max_attempts)
        })
        .to_string();
        let n = sqlx::query(
            "UPDATE jobs SET \
               status = CASE WHEN attempts >= ?1 THEN 'failed' ELSE 'queued' END, \
               error = CASE WHEN attempts >= ?1 THEN ?2 ELSE error END, \
               finished_ms = CASE WHEN attempts >= ?1 THEN ?3 ELSE NULL END, \
               lease_owner = NULL, lease_expires_ms = NULL, progress_done = 0, updated_ms = ?3 \
             WHERE status = 'running' AND lease_expires_ms < ?3",
        )
        .bind(self.cfg.max_attempts)
        .bind(&error)
        .bind(now)
        .execute(&self.pool)
        .await?
        .rows_affected();
        if n > 0 {
            tracing::info!(jobs = n, "re-queued calibrations whose lease expired");
            self.wake.notify_waiters();
        }
        Ok(n)
    }

    async fn claim(&self) -> Result<Option<Claimed>, sqlx::Error> {
        let now = now_ms();
        let lease = format!("{}/{}", self.owner, new_id("lease"));
        let row: Option<(String, String, String)> = sqlx::query_as(
            "UPDATE jobs SET status = 'running', lease_owner = ?1, lease_expires_ms = ?2, attempts = attempts + 1, \
               progress_done = 0, started_ms = COALESCE(started_ms, ?3), updated_ms = ?3 \
             WHERE seq = (SELECT seq FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1) AND status = 'queued' \
             RETURNING id, request, vehicle_def",
        )
        .bind(&lease)
        .bind(now + self.cfg.lease.as_millis() as i64)
        .bind(now)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(|(id, request, vehicle_def)| Claimed {
            id,
            lease,
            request,
            vehicle_def,
        }))
    }

    /// Renews the lease and writes progress; `false` when the row is no longer ours.
    async fn heartbeat(&self, job: &Claimed, done: usize) -> Result<bool, sqlx::Error> {
        let now = now_ms();
        let n = sqlx::query(
            "UPDATE jobs SET progress_done = ?, lease_expires_ms = ?, updated_ms = ? \
             WHERE id = ? AND status = 'running' AND lease_owner = ?",
        )
        .bind(done as i64)
        .bind(now + self.cfg.lease.as_millis() as i64)
        .bind(now)
        .bind(&job.id)
        .bind(&job.lease)
        .execute(&self.pool)
        .await?
        .rows_affected();
        Ok(n == 1)
    }

    async fn finish(
        &self,
        job: &Claimed,
        status: JobStatus,
        result: Option<String>,
        error: Option<String>,
    ) {
        let now = now_ms();
        let r = sqlx::query(
            "UPDATE jobs SET status = ?1, result = ?2, error = ?3, \
               progress_done = CASE WHEN ?1 = 'succeeded' THEN progress_total ELSE progress_done END, \
               lease_owner = NULL, lease_expires_ms = NULL, finished_ms = ?4, updated_ms = ?4 \
             WHERE id = ?5 AND status = 'running' AND lease_owner = ?6",
        )
        .bind(status.as_str())
        .bind(result)
        .bind(error)
        .bind(now)
        .bind(&job.id)
        .bind(&job.lease)
        .execute(&self.pool)
        .await;
        if let Err(e) = r {
            // The lease will expire and the job run again: nothing is lost but time.
            tracing::error!(job = %job.id, error = %e, "could not store the outcome of a calibration");
        }
    }

    async fn fail(&self, job: &Claimed, message: String, field: Option<String>) {
        let err = serde_json::to_string(&JobError { message, field }).ok();
        self.finish(job, JobStatus::Failed, None, err).await;
    }

    async fn requeue(&self, job: &Claimed) {
        let r = sqlx::query(
            "UPDATE jobs SET status = 'queued', lease_owner = NULL, lease_expires_ms = NULL, progress_done = 0, \
             updated_ms = ? WHERE id = ? AND status = 'running' AND lease_owner = ?",
        )
        .bind(now_ms())
        .bind(&job.id)
        .bind(&job.lease)
        .execute(&self.pool)
        .await;
        if let Err(e) = r {
            tracing::error!(job = %job.id, error = %e, "could not re-queue a calibration; its lease will expire");
        }
    }

    async fn run_job(self: &Arc<Self>, job: Claimed, shutdown: &mut watch::Receiver<bool>) {
        let spec = serde_json::from_str::<NormalizedCalibration>(&job.request).and_then(|r| {
            serde_json::from_str::<VehicleDef>(&job.vehicle_def).map(|v| spec_of(&r, v))
        });
        let spec = match spec {
            Ok(s) => s,
            Err(e) => {
                self.fail(
                    &job,
                    format!("the stored request cannot be read: {e}"),
                    None,
                )
                .await;
                return;
            }
        };
        tracing::info!(job = %job.id, profiles = spec.profiles, "calibration started");
        let done = Arc::new(AtomicUsize::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        if let Ok(mut m) = self.running.lock() {
            m.insert(job.id.clone(), stop.clone());
        }
        let delay = self.cfg.profile_delay;
        let panic_now = self.cfg.panic_seed.is_some_and(|s| s == spec.seed);
        let (done_w, stop_w) = (done.clone(), stop.clone());
        // The calibration is CPU-bound (rayon over profiles): never on a tokio worker thread.
        // A panic inside it (rayon passes it up to this closure) ends the blocking task with a
        // JoinError below, never the process.
        let mut task = tokio::task::spawn_blocking(move || {
            let progress = move |d: usize, _total: usize| {
                done_w.store(d, Ordering::Relaxed);
                if panic_now && d > 0 {
                    panic!("RAILWIM_TEST_PANIC_SEED: a panic inside the calibration, as asked");
                }
                if !delay.is_zero() && d > 0 {
                    std::thread::sleep(delay);
                }
                !stop_w.load(Ordering::Relaxed)
            };
            calibrate(&spec, &progress)
        });
        let mut tick = tokio::time::interval(self.cfg.heartbeat);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        tick.tick().await;
        let far = Instant::now() + Duration::from_secs(86_400 * 365);
        let mut grace_end = if *shutdown.borrow_and_update() {
            Some(Instant::now() + self.cfg.shutdown_grace)
        } else {
            None
        };
        let mut reason: Option<StopReason> = None;
        let outcome = loop {
            tokio::select! {
                r = &mut task => break r,
                _ = tick.tick() => {
                    match self.heartbeat(&job, done.load(Ordering::Relaxed)).await {
                        Ok(true) => {}
                        Ok(false) => {
                            stop.store(true, Ordering::Relaxed);
                            reason.get_or_insert(StopReason::Lost);
                        }
                        Err(e) => tracing::warn!(job = %job.id, error = %e, "heartbeat failed"),
                    }
                }
                _ = shutdown.changed(), if grace_end.is_none() => {
                    grace_end = Some(Instant::now() + self.cfg.shutdown_grace);
                }
                _ = tokio::time::sleep_until(grace_end.unwrap_or(far)), if grace_end.is_some() && reason.is_none() => {
                    tracing::info!(job = %job.id, "shutdown grace over: stopping the calibration to re-queue it");
                    stop.store(true, Ordering::Relaxed);
                    reason = Some(StopReason::Shutdown);
                }
            }
        };
        if let Ok(mut m) = self.running.lock() {
            m.remove(&job.id);
        }
        match outcome {
            Ok(Ok(cal)) => {
                if reason == Some(StopReason::Lost) {
                    return;
                }
                match serde_json::to_string(&cal) {
                    Ok(json) => {
                        self.finish(&job, JobStatus::Succeeded, Some(json), None)
                            .await;
                        tracing::info!(job = %job.id, "calibration succeeded");
                    }
                    Err(e) => {
                        self.fail(&job, format!("the result cannot be stored: {e}"), None)
                            .await;
                    }
                }
            }
            Ok(Err(WimError::Cancelled)) => match reason {
                Some(StopReason::Shutdown) => {
                    self.requeue(&job).await;
                    tracing::info!(job = %job.id, "calibration re-queued for the next start");
                }
                _ => tracing::info!(job = %job.id, "calibration stopped: cancelled"),
            },
            Ok(Err(WimError::Invalid(e))) => {
                self.fail(&job, e.message, Some(e.field).filter(|f| !f.is_empty()))
                    .await;
            }
            Err(e) => {
                // A panic inside the library: fail the job rather than retry it forever. The
                // panic's text is logged; the job says what happened without internals.
                let what = if e.is_panic() {
                    "the calibration panicked"
                } else {
                    "the calibration task was aborted"
                };
                tracing::error!(job = %job.id, error = %e, "{what}");
                self.fail(
                    &job,
                    format!("internal error while computing the calibration: {what} (logged); the job will not be retried"),
                    None,
                )
                .await;
            }
        }
    }
}

/// The worker tasks and the sweeper of one process.
pub struct Workers {
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<()>>,
}

impl Workers {
    /// Sweeps once (jobs orphaned by a previous process whose lease ran out), then starts `n`
    /// workers and the periodic sweep.
    pub async fn start(queue: Arc<Queue>, n: usize) -> Result<Self, sqlx::Error> {
        queue.sweep().await?;
        let (stop, rx) = watch::channel(false);
        let mut tasks = Vec::with_capacity(n + 1);
        for _ in 0..n.max(1) {
            let (q, mut rx) = (queue.clone(), rx.clone());
            tasks.push(tokio::spawn(async move { worker_loop(q, &mut rx).await }));
        }
        let (q, mut rx) = (queue.clone(), rx.clone());
        tasks.push(tokio::spawn(async move {
            let mut tick = tokio::time::interval(q.cfg.sweep);
            let mut last_checkpoint = std::time::Instant::now();
            loop {
                tokio::select! {
                    _ = tick.tick() => {
                        if let Err(e) = q.sweep().await {
                            tracing::warn!(error = %e, "lease sweep failed");
                        }
                        // Concurrent readers keep SQLite's automatic checkpoints from ever
                        // resetting the WAL, which then grows under sustained write load
                        // (measured: ~1 GiB in 10 s of estimates from 8 clients). A periodic
                        // TRUNCATE checkpoint resets it once the load lets it (seconds after a
                        // burst; not during one — docs/service.md).
                        if last_checkpoint.elapsed() >= crate::service::db::CHECKPOINT_EVERY {
                            last_checkpoint = std::time::Instant::now();
                            if let Err(e) = sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)").execute(&q.pool).await {
                                tracing::warn!(error = %e, "WAL checkpoint failed");
                            }
                        }
                    }
                    _ = rx.changed() => break,
                }
            }
        }));
        Ok(Self { stop, tasks })
    }

    /// Tells the workers to take no new job (running ones get the grace period).
    pub fn begin_shutdown(&self) {
        let _ = self.stop.send(true);
    }

    /// Stops the workers: running calibrations finish within the grace period or are re-queued.
    pub async fn shutdown(self) {
        self.begin_shutdown();
        for t in self.tasks {
            let _ = t.await;
        }
    }

    /// A handle that can begin the shutdown from elsewhere (a signal handler).
    pub fn stopper(&self) -> watch::Sender<bool> {
        self.stop.clone()
    }
}

async fn worker_loop(q: Arc<Queue>, shutdown: &mut watch::Receiver<bool>) {
    loop {
        if *shutdown.borrow() {
            return;
        }
        match q.claim().await {
            Ok(Some(job)) => q.run_job(job, shutdown).await,
            Ok(None) => {
                tokio::select! {
                    _ = q.wake.notified() => {}
                    _ = tokio::time::sleep(q.cfg.poll) => {}
                    _ = shutdown.changed() => {}
                }
            }
            Err(e) => {
                tracing::warn!(error = %e, "could not claim a job");
                tokio::select! {
                    _ = tokio::time::sleep(q.cfg.poll) => {}
                    _ = shutdown.changed() => {}
                }
            }
        }
    }
}
