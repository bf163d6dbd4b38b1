//! Calibration jobs: the queue's state machine ([`queue`]) and the workers that run it
//! ([`worker`]). The rows themselves belong to the store.
//!
//! A job goes queued → running → succeeded | failed | cancelled. A worker claims the oldest
//! queued job under a lease token of its own, and every heartbeat writes its progress and pushes
//! the lease forward. Every write of a worker is conditioned on the job still running under its
//! token: when the job was cancelled or its lease was taken over, the write touches nothing and
//! the worker stops. A sweep puts jobs whose lease expired (their process died) back in the queue.

pub mod budget;
pub mod queue;
pub mod worker;

use std::time::Duration;

pub use queue::{Claim, Queue, Submitted};
pub use worker::Workers;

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
    /// test kills or cancels it.
    #[cfg(feature = "test-hooks")]
    pub profile_delay: Duration,
    /// Test hook: a calibration with this seed panics in its worker after its first profile, so
    /// that a test can show a panic fails the job and nothing else.
    #[cfg(feature = "test-hooks")]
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
            #[cfg(feature = "test-hooks")]
            profile_delay: Duration::ZERO,
            #[cfg(feature = "test-hooks")]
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
    /// Defaults, overridden by `RAILWIM_LEASE_MS` and `RAILWIM_SHUTDOWN_GRACE_MS` (and, in a
    /// build with the `test-hooks` feature, by the test hooks' variables).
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
        #[cfg(feature = "test-hooks")]
        {
            if let Some(d) = env_ms("RAILWIM_TEST_PROFILE_DELAY_MS") {
                c.profile_delay = d.min(Duration::from_secs(10));
            }
            c.panic_seed = std::env::var("RAILWIM_TEST_PANIC_SEED")
                .ok()
                .and_then(|s| s.trim().parse().ok());
        }
        c
    }
}
