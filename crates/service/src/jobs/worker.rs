//! The workers of one process: each loops claim → run → finish, running the job (a calibration or
//! a study) on the blocking pool while it heartbeats; one more task sweeps orphaned jobs back into
//! the queue. What differs between the kinds is only how the stored request becomes work
//! ([`calibration_work`], [`study_work`]); claiming, heartbeats, cancellation, the shutdown grace
//! and storing the outcome are [`supervise`]'s, the same for both.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use tokio::sync::{broadcast, watch};
use tokio::task::JoinHandle;
use tokio::time::Instant;

use super::queue::{Claim, Queue};
use crate::api::{NormalizedCalibration, ProfileSource};
use crate::store::{JobKind, StoreEvent};
use railwim_model::vehicle::Vehicle;
use railwim_wim::band::{CalibrationDocument, calibrate_band_with};
use railwim_wim::calibration::calibrate_with_profiles;
use railwim_wim::study::StudyRequest;
use railwim_wim::{Progress, WimError};

/// Why a worker asked its job to stop.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StopReason {
    /// The process is shutting down: put the job back in the queue.
    Shutdown,
    /// The job was cancelled or its lease went to another worker: leave the row alone.
    Lost,
}

/// The worker tasks and the sweeper of one process.
pub struct Workers {
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<()>>,
}

impl Workers {
    /// Sweeps once (jobs orphaned by a previous process whose lease ran out), then starts `n`
    /// workers and the periodic sweep.
    pub async fn start(
        queue: Arc<Queue>,
        n: usize,
    ) -> Result<Self, super::super::store::StoreError> {
        queue.sweep().await?;
        let (stop, rx) = watch::channel(false);
        let mut tasks = Vec::with_capacity(n + 1);
        for _ in 0..n.max(1) {
            let (q, mut rx) = (queue.clone(), rx.clone());
            tasks.push(tokio::spawn(async move { worker_loop(q, &mut rx).await }));
        }
        if let Some(events) = queue.store.subscribe() {
            let (q, mut rx) = (queue.clone(), rx.clone());
            tasks.push(tokio::spawn(async move {
                follow_events(q, events, &mut rx).await
            }));
        }
        let (q, mut rx) = (queue.clone(), rx.clone());
        tasks.push(tokio::spawn(async move {
            let mut tick = tokio::time::interval(q.cfg.sweep);
            loop {
                tokio::select! {
                    _ = tick.tick() => {
                        if let Err(e) = q.sweep().await {
                            tracing::warn!(error = %e, "lease sweep failed");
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

/// Acts on what other processes on the same database did: a queued job wakes an idle worker, a
/// cancelled one that runs here stops at its next profile. Polling and heartbeats stay as the
/// fallback for anything missed.
async fn follow_events(
    q: Arc<Queue>,
    mut events: broadcast::Receiver<StoreEvent>,
    shutdown: &mut watch::Receiver<bool>,
) {
    loop {
        tokio::select! {
            ev = events.recv() => match ev {
                Ok(StoreEvent::JobQueued) => q.wake.notify_one(),
                Ok(StoreEvent::JobCancelled(id)) => q.stop_if_running(&id),
                Ok(StoreEvent::Resync) | Err(broadcast::error::RecvError::Lagged(_)) => {
                    q.wake.notify_waiters();
                }
                Err(broadcast::error::RecvError::Closed) => return,
            },
            _ = shutdown.changed() => return,
        }
    }
}

async fn worker_loop(q: Arc<Queue>, shutdown: &mut watch::Receiver<bool>) {
    loop {
        if *shutdown.borrow() {
            return;
        }
        match q.claim().await {
            Ok(Some(job)) => run_job(&q, job, shutdown).await,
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

/// What the test hooks do after each step (a build with the `test-hooks` feature only).
#[cfg(feature = "test-hooks")]
#[derive(Clone, Copy)]
struct Hooks {
    delay: Duration,
    panic: bool,
}

#[cfg(feature = "test-hooks")]
impl Hooks {
    fn after_step(self, done: usize) {
        if self.panic && done > 0 {
            panic!("RAILWIM_TEST_PANIC_SEED: a panic inside the calibration, as asked");
        }
        if !self.delay.is_zero() && done > 0 {
            std::thread::sleep(self.delay);
        }
    }
}

/// A job's computation, run on the blocking pool: given the progress callback, the result as the
/// JSON to store.
type Work = Box<dyn FnOnce(Progress<'_>) -> Result<String, WimError> + Send>;

/// A result as the JSON to store; a result that cannot be written is the job's failure.
/// A result as the JSON stored for it, read back once as its own type: JSON has no NaN or
/// infinity (serde_json writes them as `null`), so a non-finite number fails the job here rather
/// than store a result that every later `GET` could not read.
fn to_json<T: serde::Serialize + serde::de::DeserializeOwned>(
    value: &T,
) -> Result<String, WimError> {
    let unstorable = |e: serde_json::Error| {
        WimError::Invalid(railwim_model::InvalidInput::new(
            "",
            format!("the result cannot be stored: {e}"),
        ))
    };
    let json = serde_json::to_string(value).map_err(unstorable)?;
    serde_json::from_str::<T>(&json).map_err(|e| {
        unstorable(serde_json::Error::io(std::io::Error::other(format!(
            "a number that is not finite (written as null): {e}"
        ))))
    })?;
    Ok(json)
}

async fn run_job(q: &Arc<Queue>, job: Claim, shutdown: &mut watch::Receiver<bool>) {
    let prepared = match job.kind {
        JobKind::Calibration => calibration_work(q, &job).await,
        JobKind::Study => study_work(q, &job).await,
    };
    if let Some((work, panic)) = prepared {
        supervise(q, job, work, panic, shutdown).await;
    }
}

/// A calibration's work from its stored request and vehicle (and the site it names), and whether
/// the panic hook is for it; `None` when the job was failed or handed back instead.
async fn calibration_work(q: &Arc<Queue>, job: &Claim) -> Option<(Work, bool)> {
    let stored = serde_json::from_str::<NormalizedCalibration>(&job.request)
        .and_then(|r| serde_json::from_str::<Vehicle>(&job.vehicle_def).map(|v| (r, v)));
    let (request, vehicle) = match stored {
        Ok(s) => s,
        Err(e) => {
            let message = format!("the stored request cannot be read: {e}");
            q.fail(job, message, None).await;
            return None;
        }
    };
    // A site calibration runs on the site's measured profile: read the site the request named
    // (sites are immutable, so it is the one the submission checked).
    let site = match (&request.site_id, request.profile_source) {
        (Some(id), ProfileSource::Measured) => match q.store.site(id).await {
            Ok(Some(doc)) => Some(doc),
            Ok(None) => {
                let message = format!("the site {id:?} is not in the store");
                q.fail(job, message, Some("site_id".into())).await;
                return None;
            }
            Err(e) if e.transient.is_none() => {
                // Not a condition that goes away (the stored site cannot be read): retrying
                // would only fail again.
                let message = format!("the stored site {id:?} cannot be read: {e}");
                q.fail(job, message, Some("site_id".into())).await;
                return None;
            }
            Err(e) => {
                // The store is unwell: hand the job back rather than fail it.
                tracing::warn!(job = %job.id, error = %e, "site read failed; job re-queued");
                q.requeue(job).await;
                return None;
            }
        },
        _ => None,
    };
    let built = request
        .spec(vehicle)
        .and_then(|spec| request.profiles(site.as_ref()).map(|source| (spec, source)));
    let (spec, source) = match built {
        Ok(s) => s,
        Err(e) => {
            q.fail(job, e.message, Some(e.field)).await;
            return None;
        }
    };
    #[cfg(feature = "test-hooks")]
    let panic = q.cfg.panic_seed.is_some_and(|s| s == spec.seed);
    #[cfg(not(feature = "test-hooks"))]
    let panic = false;
    let band = request.speeds_mps;
    tracing::info!(job = %job.id, profiles = spec.profiles, "calibration started");
    // One job per request: a band runs every speed, progress counting over speeds × profiles.
    let work: Work = Box::new(move |progress| match band {
        Some(speeds) => calibrate_band_with(&spec, &speeds, &source, progress)
            .and_then(|b| to_json(&CalibrationDocument::from(b))),
        None => calibrate_with_profiles(&spec, &source, progress)
            .and_then(|c| to_json(&CalibrationDocument::from(c))),
    });
    Some((work, panic))
}

/// A study's work from its stored request (checked again: the job runs what the library accepts
/// today); `None` when the job was failed instead.
async fn study_work(q: &Arc<Queue>, job: &Claim) -> Option<(Work, bool)> {
    let request = match serde_json::from_str::<StudyRequest>(&job.request) {
        Ok(r) => r,
        Err(e) => {
            let message = format!("the stored request cannot be read: {e}");
            q.fail(job, message, None).await;
            return None;
        }
    };
    tracing::info!(job = %job.id, kind = request.kind(), steps = request.steps(), "study started");
    let work: Work = Box::new(move |progress| request.run(progress).and_then(|r| to_json(&r)));
    Some((work, false))
}

/// Runs `work` on the blocking pool while heartbeating, and stores its outcome: succeeded with
/// its JSON, failed saying why, nothing when the job was cancelled or taken over, re-queued when
/// the shutdown grace ran out.
async fn supervise(
    q: &Arc<Queue>,
    job: Claim,
    work: Work,
    #[cfg_attr(not(feature = "test-hooks"), allow(unused_variables))] panic: bool,
    shutdown: &mut watch::Receiver<bool>,
) {
    let noun = job.kind.as_str();
    let done = Arc::new(AtomicUsize::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    q.track(&job.id, stop.clone());
    #[cfg(feature = "test-hooks")]
    let hooks = Hooks {
        delay: q.cfg.profile_delay,
        panic,
    };
    let (done_w, stop_w) = (done.clone(), stop.clone());
    // The work is CPU-bound (rayon over profiles or cells): never on a tokio worker thread. A
    // panic inside it (rayon passes it up to this closure) ends the blocking task with a
    // JoinError below, never the process.
    let mut task = tokio::task::spawn_blocking(move || {
        let progress = move |d: usize, _total: usize| {
            // Steps finish on several threads: the count only grows.
            done_w.fetch_max(d, Ordering::Relaxed);
            #[cfg(feature = "test-hooks")]
            hooks.after_step(d);
            !stop_w.load(Ordering::Relaxed)
        };
        work(&progress)
    });
    let mut tick = tokio::time::interval(q.cfg.heartbeat);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tick.tick().await;
    let far = Instant::now() + Duration::from_secs(86_400 * 365);
    let mut grace_end = if *shutdown.borrow_and_update() {
        Some(Instant::now() + q.cfg.shutdown_grace)
    } else {
        None
    };
    let mut reason: Option<StopReason> = None;
    let outcome = loop {
        tokio::select! {
            r = &mut task => break r,
            _ = tick.tick() => {
                match q.heartbeat(&job, done.load(Ordering::Relaxed)).await {
                    Ok(true) => {}
                    Ok(false) => {
                        stop.store(true, Ordering::Relaxed);
                        reason.get_or_insert(StopReason::Lost);
                    }
                    Err(e) => tracing::warn!(job = %job.id, error = %e, "heartbeat failed"),
                }
            }
            _ = shutdown.changed(), if grace_end.is_none() => {
                grace_end = Some(Instant::now() + q.cfg.shutdown_grace);
            }
            _ = tokio::time::sleep_until(grace_end.unwrap_or(far)), if grace_end.is_some() && reason.is_none() => {
                tracing::info!(job = %job.id, "shutdown grace over: stopping the {noun} to re-queue it");
                stop.store(true, Ordering::Relaxed);
                reason = Some(StopReason::Shutdown);
            }
        }
    };
    q.untrack(&job.id);
    match outcome {
        Ok(Ok(json)) => {
            if reason == Some(StopReason::Lost) {
                return;
            }
            q.succeed(&job, &json).await;
            tracing::info!(job = %job.id, "{noun} succeeded");
        }
        Ok(Err(WimError::Cancelled)) => match reason {
            Some(StopReason::Shutdown) => {
                q.requeue(&job).await;
                tracing::info!(job = %job.id, "{noun} re-queued for the next start");
            }
            _ => tracing::info!(job = %job.id, "{noun} stopped: cancelled"),
        },
        Ok(Err(WimError::Invalid(e))) => {
            q.fail(&job, e.message, Some(e.field).filter(|f| !f.is_empty()))
                .await;
        }
        Err(e) => {
            // A panic inside the library: fail the job rather than retry it forever. The panic's
            // text is logged; the job says what happened without internals.
            let what = if e.is_panic() {
                format!("the {noun} panicked")
            } else {
                format!("the {noun} task was aborted")
            };
            tracing::error!(job = %job.id, error = %e, "{what}");
            q.fail(
                &job,
                format!("internal error while computing the {noun}: {what} (logged); the job will not be retried"),
                None,
            )
            .await;
        }
    }
}
