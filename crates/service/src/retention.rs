//! Retention (docs/deploy.md "Retention"): `serve --retain-days N` deletes the trains,
//! simulations and estimates stored more than N days ago, once at start and then every hour, and
//! gives the space back (SQLite: incremental vacuum, the file shrinks; PostgreSQL: VACUUM, the
//! space is reused). Calibrations, studies, sites and vehicles are kept: they are what the
//! site's weighing stands on. Several replicas may all run it: a deletion is idempotent.
//!
//! Events and their webhook deliveries are kept [`EVENT_RETAIN_DAYS`] days whatever
//! `--retain-days` says ([`run_events`], always on, hourly).

use std::time::Duration;

use crate::clock::now_ms;
use crate::store::{Store, StoreResult, Table};

/// How often a retention pass runs.
pub const RETENTION_PERIOD: Duration = Duration::from_secs(3600);

/// The longest retention `--retain-days` takes (100 years).
pub const MAX_RETAIN_DAYS: u32 = 36_500;

const DAY_MS: i64 = 86_400_000;

/// How long events and their deliveries are kept (docs/service.md "Events and webhooks").
pub const EVENT_RETAIN_DAYS: i64 = 30;

/// The tables retention deletes from.
pub const RETAINED: [Table; 3] = [Table::Trains, Table::Simulations, Table::Estimates];

/// What one pass deleted, per [`RETAINED`] table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Deleted(pub [u64; 3]);

impl Deleted {
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
}

/// Deletes what was stored before `before_ms` from the [`RETAINED`] tables, then gives the
/// space back.
pub async fn retain_before(store: &Store, before_ms: i64) -> StoreResult<Deleted> {
    let mut deleted = Deleted::default();
    for (i, table) in RETAINED.into_iter().enumerate() {
        deleted.0[i] = store.delete_older_than(table, before_ms).await?;
    }
    if deleted.total() > 0 {
        store.reclaim_space().await?;
    }
    Ok(deleted)
}

/// The retention loop of `serve --retain-days days`: a pass now, then every
/// [`RETENTION_PERIOD`]; a pass that fails is logged and tried again at the next.
pub async fn run(store: Store, days: u32) {
    let keep_ms = i64::from(days) * DAY_MS;
    loop {
        match retain_before(&store, now_ms() - keep_ms).await {
            Ok(d) if d.total() > 0 => {
                let [trains, simulations, estimates] = d.0;
                tracing::info!(
                    trains,
                    simulations,
                    estimates,
                    retain_days = days,
                    "retention: deleted what was stored before the retention period"
                );
            }
            Ok(_) => {}
            Err(e) => tracing::warn!(error = %e, "retention pass failed; trying again in an hour"),
        }
        tokio::time::sleep(RETENTION_PERIOD).await;
    }
}

/// Deletes the events (and so their deliveries) written before `before_ms`; how many.
pub async fn retain_events_before(store: &Store, before_ms: i64) -> StoreResult<u64> {
    store.delete_events_before(before_ms).await
}

/// The events' retention loop, run by every `serve`: a pass now, then every
/// [`RETENTION_PERIOD`], deleting what is older than [`EVENT_RETAIN_DAYS`].
pub async fn run_events(store: Store) {
    loop {
        match retain_events_before(&store, now_ms() - EVENT_RETAIN_DAYS * DAY_MS).await {
            Ok(0) => {}
            Ok(events) => tracing::info!(
                events,
                retain_days = EVENT_RETAIN_DAYS,
                "retention: deleted events (and their deliveries) past their 30 days"
            ),
            Err(e) => tracing::warn!(error = %e, "event retention failed; trying again in an hour"),
        }
        tokio::time::sleep(RETENTION_PERIOD).await;
    }
}
