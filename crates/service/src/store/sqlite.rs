//! The SQLite engine: opening (WAL, busy timeout, migrations), its one writer connection (with
//! document inserts group-committed on it, `store::group`) and its periodic WAL checkpoint, the
//! classification of its errors, and all of its SQL. Statements are static text or, for the
//! document tables, built with `format!` from the names of the closed [`Table`] and [`Field`]
//! (under `sqlx::AssertSqlSafe`); values are always bound, never spliced.

use std::str::FromStr;
use std::time::Duration;

use sqlx::query::Query;
use sqlx::sqlite::{
    SqliteArguments, SqliteAutoVacuum, SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions,
    SqliteSynchronous,
};
use sqlx::{Sqlite, SqlitePool};
use tokio::task::JoinHandle;

use super::group::{GroupCommit, GroupWriter, PendingInsert};
use super::{ClaimedJob, JobKind, JobStatus, NewJob, StoreError, StoreResult};
use crate::clock::now_ms;

/// How long a connection waits for another writer before giving up. Writes are short (one row),
/// so a wait this long means something is wrong rather than busy.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// How often the WAL is checkpointed, mostly off the writer connection ([`checkpoint_loop`]).
/// The WAL grows by what is written in this time (at 2,000 estimates/s one at a time, ~8 MiB:
/// each commit writes ~4 pages).
pub const CHECKPOINT_EVERY: Duration = Duration::from_millis(250);

/// SQLite's automatic checkpoint, run by the committing connection (the writer) once the WAL has
/// this many frames (pages of 4 KiB: 64 MiB, SQLite's default is 1,000): only a backstop for a
/// checkpoint task that falls behind.
pub const AUTOCHECKPOINT_FRAMES: u32 = 16_384;

/// The WAL's size, in frames (32 MiB), beyond which the writer's checkpoint is a TRUNCATE that
/// waits for readers rather than a PASSIVE one (readers kept the WAL from restarting).
pub const TRUNCATE_BEYOND_FRAMES: i64 = 8_192;

/// Connections of the read pool (GETs, look-ups inside POSTs).
pub const READERS: u32 = 8;

/// What a SQLite error means for the client: `Some(cause)` when it is a condition of the machine
/// (disk full, read-only, I/O, busy, pool exhausted) that may go away; `None` for a fault of the
/// service.
pub fn transient_cause(e: &sqlx::Error) -> Option<&'static str> {
    match e {
        sqlx::Error::Database(db) => {
            let code: i64 = db.code().and_then(|c| c.parse().ok())?;
            // Primary result codes (https://sqlite.org/rescode.html); extended codes keep the
            // primary one in their low byte.
            match code & 0xff {
                13 => Some("disk full"),
                8 => Some("read-only"),
                10 => Some("I/O error"),
                5 | 6 => Some("busy"),
                14 => Some("cannot open the database file"),
                7 => Some("out of memory"),
                _ => None,
            }
        }
        sqlx::Error::PoolTimedOut => Some("busy"),
        sqlx::Error::Io(_) => Some("I/O error"),
        _ => None,
    }
}

/// A SQLite error as a [`StoreError`].
pub fn classify(e: sqlx::Error) -> StoreError {
    StoreError {
        transient: transient_cause(&e),
        detail: format!("storage: {e}"),
    }
}

/// The SQLite store: a pool of readers, one writer connection, the checkpointer's connection and
/// the checkpoint task.
///
/// Every write goes through the one writer connection, so writers queue in the process (fairly,
/// in sqlx's pool) instead of in SQLite's busy handler, whose sleeps of up to 100 ms made the
/// tail latency of concurrent writes; and the periodic checkpoint copies the WAL back on its own
/// connection, finishing with a short one on the writer between two writes, so the WAL stays
/// bounded during a write burst without holding the writer through the copy
/// ([`checkpoint_loop`], docs/service.md "SQLite").
pub struct SqliteStore {
    pool: SqlitePool,
    writer: SqlitePool,
    checkpoint: Option<JoinHandle<()>>,
    /// Document inserts, group-committed on the writer connection (`store::group`).
    documents: GroupWriter,
}

/// SQLite's group commit: one transaction on the writer connection.
struct SqliteGroup(SqlitePool);

impl GroupCommit for SqliteGroup {
    async fn commit(&self, group: &[PendingInsert]) -> Result<(), sqlx::Error> {
        let mut tx = self.0.begin().await?;
        for r in group {
            let name = r.table.name();
            let [a, b] = r.table.columns();
            let [text_a, text_b] = &r.texts;
            sqlx::query(sqlx::AssertSqlSafe(format!(
                "INSERT INTO {name} (id, {a}, {b}, created_ms) VALUES (?, ?, ?, ?)"
            )))
            .bind(&r.id)
            .bind(text_a.as_deref())
            .bind(text_b.as_deref())
            .bind(r.created_ms)
            .execute(&mut *tx)
            .await?;
            let mut events = r.events.clone();
            if let Some(check) = &r.drift {
                let stored = super::drift::read_passages_sqlite(&mut tx, &check.site_id).await?;
                events.extend((check.decide)(&stored));
            }
            super::events::write_events_sqlite(&mut tx, &events).await?;
            super::drift::write_passages_sqlite(&mut tx, &r.passages).await?;
        }
        tx.commit().await
    }
}

impl Drop for SqliteStore {
    fn drop(&mut self) {
        if let Some(t) = self.checkpoint.take() {
            t.abort();
        }
    }
}

/// `PRAGMA auto_vacuum`'s value for INCREMENTAL.
const INCREMENTAL_AUTO_VACUUM: i64 = 2;

impl SqliteStore {
    /// Opens (creating if missing) and migrates the database at a sqlx SQLite URL, and starts the
    /// periodic WAL checkpoint (on a tokio runtime).
    pub async fn open(db_url: &str) -> Result<Self, String> {
        let opts = SqliteConnectOptions::from_str(db_url)
            .map_err(|e| format!("--db {db_url}: {e}"))?
            .create_if_missing(true)
            // WAL: readers (GETs) never wait for the writer (a worker's heartbeat), and a commit
            // survives a SIGKILL of the process.
            .journal_mode(SqliteJournalMode::Wal)
            // NORMAL in WAL mode is durable against a process crash (only a power cut can lose
            // the last commits), at a fraction of FULL's fsyncs.
            .synchronous(SqliteSynchronous::Normal)
            // Incremental auto-vacuum, so that deleted rows' pages can be given back to the file
            // system (`reclaim_space`); a new database takes it before its first table, one made
            // before it by one full VACUUM below.
            .auto_vacuum(SqliteAutoVacuum::Incremental)
            .busy_timeout(BUSY_TIMEOUT)
            // After a checkpoint, SQLite truncates a WAL larger than this (64 MiB).
            .pragma("journal_size_limit", "67108864")
            .pragma("wal_autocheckpoint", AUTOCHECKPOINT_FRAMES.to_string())
            .foreign_keys(true);
        // An in-memory database is private to its connection: one connection, kept open, or each
        // pooled connection would see an empty database of its own.
        let memory = db_url.contains(":memory:") || db_url.contains("mode=memory");
        let pool_of = |n: u32| {
            SqlitePoolOptions::new()
                .max_connections(n)
                .idle_timeout(if memory {
                    None
                } else {
                    Some(Duration::from_secs(600))
                })
                .max_lifetime(if memory {
                    None
                } else {
                    Some(Duration::from_secs(1800))
                })
                .min_connections(1)
                .acquire_timeout(Duration::from_secs(15))
        };
        let writer = pool_of(1)
            .connect_with(opts.clone())
            .await
            .map_err(|e| format!("--db {db_url}: {e}"))?;
        sqlx::migrate!("../../migrations")
            .run(&writer)
            .await
            .map_err(|e| format!("--db {db_url}: migration failed: {e}"))?;
        // A database made before incremental auto-vacuum keeps its old mode until one full
        // VACUUM (outside a transaction) rebuilds it: once, here.
        let mode: i64 = sqlx::query_scalar("PRAGMA auto_vacuum")
            .fetch_one(&writer)
            .await
            .map_err(|e| format!("--db {db_url}: {e}"))?;
        if mode != INCREMENTAL_AUTO_VACUUM {
            tracing::info!(
                db = db_url,
                "switching the database to incremental auto-vacuum (one VACUUM)"
            );
            sqlx::query("VACUUM")
                .execute(&writer)
                .await
                .map_err(|e| format!("--db {db_url}: VACUUM: {e}"))?;
        }
        let pool = if memory {
            writer.clone()
        } else {
            pool_of(READERS)
                .connect_with(opts.clone())
                .await
                .map_err(|e| format!("--db {db_url}: {e}"))?
        };
        let checkpoint = if memory {
            None
        } else {
            let checkpointer = pool_of(1)
                .connect_with(opts)
                .await
                .map_err(|e| format!("--db {db_url}: {e}"))?;
            Some(tokio::spawn(checkpoint_loop(checkpointer, writer.clone())))
        };
        let documents = GroupWriter::start("SQLite", SqliteGroup(writer.clone()), classify);
        Ok(Self {
            pool,
            writer,
            checkpoint,
            documents,
        })
    }

    pub async fn close(&self) {
        if let Some(t) = &self.checkpoint {
            t.abort();
        }
        self.documents.stop();
        self.pool.close().await;
        self.writer.close().await;
    }

    /// The read pool and the writer, for tests that set a limit on every connection.
    pub fn pools(&self) -> [&SqlitePool; 2] {
        [&self.pool, &self.writer]
    }

    /// The pool reads go to.
    pub(super) fn read_pool(&self) -> &SqlitePool {
        &self.pool
    }

    /// The one writer connection every write goes through.
    pub(super) fn write_pool(&self) -> &SqlitePool {
        &self.writer
    }

    /// Document inserts, group-committed on the writer.
    pub(super) fn documents(&self) -> &GroupWriter {
        &self.documents
    }

    /// Runs a write on the writer connection and says how many rows it changed.
    async fn affected(&self, q: Query<'_, Sqlite, SqliteArguments>) -> StoreResult<u64> {
        Ok(q.execute(&self.writer)
            .await
            .map_err(classify)?
            .rows_affected())
    }

    // --- space ---------------------------------------------------------------------------------

    /// Gives the pages of deleted rows back to the file system: the database is in incremental
    /// auto-vacuum mode ([`SqliteStore::open`]), so this moves the free pages to the end and
    /// truncates them, and the checkpoint that follows shrinks the file.
    pub async fn reclaim_space(&self) -> StoreResult<()> {
        sqlx::query("PRAGMA incremental_vacuum")
            .execute(&self.writer)
            .await
            .map_err(classify)?;
        sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
            .execute(&self.writer)
            .await
            .map_err(classify)?;
        Ok(())
    }

    /// The database's size in bytes: its pages (free ones included) times the page size.
    pub async fn size_bytes(&self) -> StoreResult<i64> {
        let pages: i64 = sqlx::query_scalar("PRAGMA page_count")
            .fetch_one(&self.writer)
            .await
            .map_err(classify)?;
        let size: i64 = sqlx::query_scalar("PRAGMA page_size")
            .fetch_one(&self.writer)
            .await
            .map_err(classify)?;
        Ok(pages * size)
    }

    // --- jobs of either kind: the queue's transitions -------------------------------------------

    pub async fn insert_job(&self, job: &NewJob<'_>) -> StoreResult<bool> {
        // The unique partial index `jobs_one_live_per_request` decides: a conflicting insert
        // touches nothing.
        let q = sqlx::query(
            "INSERT INTO jobs (id, kind, request_hash, request, vehicle_def, status, progress_total, created_ms, updated_ms) \
             VALUES (?1, ?7, ?2, ?3, ?4, 'queued', ?5, ?6, ?6) ON CONFLICT DO NOTHING",
        )
        .bind(job.id)
        .bind(job.request_hash)
        .bind(job.request)
        .bind(job.vehicle_def)
        .bind(job.progress_total)
        .bind(job.created_ms)
        .bind(job.kind.as_str());
        Ok(self.affected(q).await? == 1)
    }

    pub async fn cancel_job(&self, kind: JobKind, id: &str) -> StoreResult<bool> {
        let q = sqlx::query(
            "UPDATE jobs SET status = 'cancelled', lease_owner = NULL, lease_expires_ms = NULL, \
             finished_ms = ?1, updated_ms = ?1 WHERE id = ?2 AND kind = ?3 AND status IN ('queued', 'running')",
        )
        .bind(now_ms())
        .bind(id)
        .bind(kind.as_str());
        Ok(self.affected(q).await? == 1)
    }

    pub async fn claim_next(&self, lease: &str, lease_ms: i64) -> StoreResult<Option<ClaimedJob>> {
        // One statement: SQLite serializes writers, so two workers never claim the same row.
        let now = now_ms();
        sqlx::query_as(
            "UPDATE jobs SET status = 'running', lease_owner = ?1, lease_expires_ms = ?2, attempts = attempts + 1, \
               progress_done = 0, started_ms = COALESCE(started_ms, ?3), updated_ms = ?3 \
             WHERE seq = (SELECT seq FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1) AND status = 'queued' \
             RETURNING id, kind, request, vehicle_def",
        )
        .bind(lease)
        .bind(now + lease_ms)
        .bind(now)
        .fetch_optional(&self.writer)
        .await
        .map_err(classify)
    }

    pub async fn renew_lease(
        &self,
        id: &str,
        lease: &str,
        done: i64,
        lease_ms: i64,
    ) -> StoreResult<bool> {
        let now = now_ms();
        let q = sqlx::query(
            "UPDATE jobs SET progress_done = ?1, lease_expires_ms = ?2, updated_ms = ?3 \
             WHERE id = ?4 AND status = 'running' AND lease_owner = ?5",
        )
        .bind(done)
        .bind(now + lease_ms)
        .bind(now)
        .bind(id)
        .bind(lease);
        Ok(self.affected(q).await? == 1)
    }

    pub async fn finish_job(
        &self,
        id: &str,
        lease: &str,
        status: JobStatus,
        result: Option<&str>,
        error: Option<&str>,
    ) -> StoreResult<bool> {
        let now = now_ms();
        // With a failed job's `job.failed` event, in one transaction (store::events).
        let mut tx = self.writer.begin().await.map_err(classify)?;
        let done: Option<(String, JobKind, Option<String>)> = sqlx::query_as(
            "UPDATE jobs SET status = ?1, result = ?2, error = ?3, \
               progress_done = CASE WHEN ?1 = 'succeeded' THEN progress_total ELSE progress_done END, \
               lease_owner = NULL, lease_expires_ms = NULL, finished_ms = ?4, updated_ms = ?4 \
             WHERE id = ?5 AND status = 'running' AND lease_owner = ?6 \
             RETURNING id, kind, site_id",
        )
        .bind(status)
        .bind(result)
        .bind(error)
        .bind(now)
        .bind(id)
        .bind(lease)
        .fetch_optional(&mut *tx)
        .await
        .map_err(classify)?;
        let Some((id, kind, site)) = done else {
            return Ok(false);
        };
        if status == JobStatus::Failed {
            let event = super::events::job_failed(&id, kind, site.as_deref(), error, now);
            super::events::write_events_sqlite(&mut tx, &[event])
                .await
                .map_err(classify)?;
        }
        tx.commit().await.map_err(classify)?;
        Ok(true)
    }

    pub async fn requeue_job(&self, id: &str, lease: &str) -> StoreResult<bool> {
        let q = sqlx::query(
            "UPDATE jobs SET status = 'queued', lease_owner = NULL, lease_expires_ms = NULL, progress_done = 0, \
             updated_ms = ?1 WHERE id = ?2 AND status = 'running' AND lease_owner = ?3",
        )
        .bind(now_ms())
        .bind(id)
        .bind(lease);
        Ok(self.affected(q).await? == 1)
    }

    /// Returns how many jobs changed, and how many of them failed (each with its `job.failed`
    /// event, in the same transaction).
    pub async fn requeue_expired(&self, max_attempts: i64, error: &str) -> StoreResult<(u64, u64)> {
        let now = now_ms();
        let mut tx = self.writer.begin().await.map_err(classify)?;
        let changed: Vec<(String, JobKind, Option<String>, JobStatus)> = sqlx::query_as(
            "UPDATE jobs SET \
               status = CASE WHEN attempts >= ?1 THEN 'failed' ELSE 'queued' END, \
               error = CASE WHEN attempts >= ?1 THEN ?2 ELSE error END, \
               finished_ms = CASE WHEN attempts >= ?1 THEN ?3 ELSE NULL END, \
               lease_owner = NULL, lease_expires_ms = NULL, progress_done = 0, updated_ms = ?3 \
             WHERE status = 'running' AND lease_expires_ms < ?3 \
             RETURNING id, kind, site_id, status",
        )
        .bind(max_attempts)
        .bind(error)
        .bind(now)
        .fetch_all(&mut *tx)
        .await
        .map_err(classify)?;
        let events: Vec<_> = changed
            .iter()
            .filter(|c| c.3 == JobStatus::Failed)
            .map(|(id, kind, site, _)| {
                super::events::job_failed(id, *kind, site.as_deref(), Some(error), now)
            })
            .collect();
        super::events::write_events_sqlite(&mut tx, &events)
            .await
            .map_err(classify)?;
        tx.commit().await.map_err(classify)?;
        Ok((changed.len() as u64, events.len() as u64))
    }
}

/// The WAL checkpoint, every [`CHECKPOINT_EVERY`], mostly off the writer (docs/service.md
/// "SQLite").
///
/// 1. Two PASSIVE checkpoints on the checkpointer's own connection, while the writer goes on
///    committing (PASSIVE waits for nobody): the first copies what the last interval wrote back
///    into the database, the second what was committed during the first.
/// 2. A PASSIVE checkpoint on the writer connection, between two commits: a few milliseconds'
///    frames are left to copy; it reaches the WAL's end, so it also fsyncs the database (a
///    checkpoint that does not reach the end, as none from another connection does under
///    commits back to back, leaves that to the one that does), and the writer's next commit
///    restarts the WAL from its start: the WAL stays one interval's writes long.
///
/// Measured (docs/measurements.md): a TRUNCATE on the writer held every commit through the whole copy
/// and its fsyncs (p99 15 ms at 2,000 estimates/s), and so did SQLite's automatic checkpoint,
/// run by the committing connection every 1,000 frames (every ~130 ms at that rate); step 1
/// alone never let the WAL restart. The automatic checkpoint is therefore only a backstop
/// ([`AUTOCHECKPOINT_FRAMES`]). The database's fsync stays in step 2: syncing the file from
/// here would mean opening and closing a descriptor of it, and closing any descriptor of a file
/// drops every POSIX lock the process holds on it, SQLite's included. Readers of older
/// snapshots can still keep the WAL from restarting; once it has grown beyond
/// [`TRUNCATE_BEYOND_FRAMES`], step 2 is a TRUNCATE, which waits for them (milliseconds) and
/// resets it. A restarted WAL keeps its file's length (the next frames overwrite it, with no new
/// blocks to allocate); after an interval with no commit, a TRUNCATE on the idle writer gives
/// the space back.
async fn checkpoint_loop(checkpointer: SqlitePool, writer: SqlitePool) {
    let mut tick = tokio::time::interval(CHECKPOINT_EVERY);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tick.tick().await;
    let mut last_frames = 0;
    loop {
        tick.tick().await;
        if writer.is_closed() || checkpointer.is_closed() {
            return;
        }
        let first = checkpoint(&checkpointer, "PASSIVE").await.unwrap_or(0);
        if first > 0 && first == last_frames {
            // Nothing committed for a whole interval: the writer is idle, and a TRUNCATE on it
            // (waiting for nobody) gives the WAL file's space back after a burst.
            last_frames = checkpoint(&writer, "TRUNCATE").await.unwrap_or(first);
            continue;
        }
        let frames = checkpoint(&checkpointer, "PASSIVE").await.unwrap_or(0);
        last_frames = frames;
        let mode = if frames > TRUNCATE_BEYOND_FRAMES {
            "TRUNCATE"
        } else {
            "PASSIVE"
        };
        checkpoint(&writer, mode).await;
    }
}

/// One `wal_checkpoint` on `pool`'s connection: the WAL's frames, or `None` when it failed.
async fn checkpoint(pool: &SqlitePool, mode: &str) -> Option<i64> {
    // (busy, WAL frames, frames checkpointed): busy = 1 when readers kept it from finishing.
    match sqlx::query_as::<_, (i64, i64, i64)>(sqlx::AssertSqlSafe(format!(
        "PRAGMA wal_checkpoint({mode})"
    )))
    .fetch_one(pool)
    .await
    {
        Ok((busy, frames, done)) => {
            if busy != 0 || done < frames {
                tracing::debug!(
                    mode,
                    frames,
                    done,
                    "WAL checkpoint could not finish; next time"
                );
            }
            Some(frames)
        }
        Err(e) => {
            tracing::warn!(mode, error = %e, "WAL checkpoint failed");
            None
        }
    }
}

/// The webhook deliveries' claim and finish on SQLite (docs/service.md "Events and webhooks").
impl SqliteStore {
    pub(super) async fn claim_deliveries(
        &self,
        lease: &str,
        lease_ms: i64,
        limit: i64,
    ) -> StoreResult<Vec<i64>> {
        // One statement: SQLite serializes writers, so two claims never take the same row.
        let now = crate::clock::now_ms();
        sqlx::query_scalar(
            "UPDATE webhook_deliveries SET lease_owner = $1, lease_expires_ms = $2 + $3, tries = tries + 1 \
             WHERE seq IN (SELECT seq FROM webhook_deliveries WHERE state = 'pending' AND next_ms <= $2 \
               AND (lease_expires_ms IS NULL OR lease_expires_ms < $2) ORDER BY next_ms, seq LIMIT $4) \
             RETURNING seq",
        )
        .bind(lease)
        .bind(now)
        .bind(lease_ms)
        .bind(limit)
        .fetch_all(self.write_pool())
        .await
        .map_err(classify)
    }

    pub(super) async fn finish_delivery(
        &self,
        seq: i64,
        lease: &str,
        o: &super::events::DeliveryOutcome<'_>,
    ) -> StoreResult<bool> {
        let next = o
            .retry_in_ms
            .map(|d| crate::clock::now_ms().saturating_add(d));
        let done = sqlx::query(
            "UPDATE webhook_deliveries SET state = $1, next_ms = $2, log = $3, lease_owner = NULL, \
               lease_expires_ms = NULL WHERE seq = $4 AND lease_owner = $5",
        )
        .bind(o.state)
        .bind(next)
        .bind(o.log)
        .bind(seq)
        .bind(lease)
        .execute(self.write_pool())
        .await
        .map_err(classify)?;
        Ok(done.rows_affected() == 1)
    }
}

#[cfg(test)]
mod tests {
    use super::super::Table;
    use super::*;

    fn len(path: &std::path::Path) -> u64 {
        std::fs::metadata(path).map_or(0, |m| m.len())
    }

    /// Under commits back to back the checkpoint task keeps restarting the WAL, so the file stays
    /// near one interval's writes; once the writer is idle the file is truncated; and every row is
    /// there. Without the task, these commits (each appends at least three 4 KiB pages: the
    /// table's leaf, the id index's, `sqlite_sequence`) would grow the WAL past 64 MiB, where
    /// SQLite's automatic checkpoint (the backstop) would first restart it.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn the_wal_restarts_under_back_to_back_commits_and_is_truncated_when_idle() {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("wal.db");
        let wal = dir.path().join("wal.db-wal");
        let store = SqliteStore::open(&format!("sqlite://{}?mode=rwc", db.display()))
            .await
            .unwrap();
        let body = "x".repeat(1300);
        let rows = 6000;
        let mut peak = 0;
        for i in 0..rows {
            store
                .documents()
                .insert(
                    Table::Simulations,
                    &format!("sim_{i:05}"),
                    [Some(&body), Some("r")],
                    i,
                )
                .await
                .unwrap();
            if i % 25 == 0 {
                peak = peak.max(len(&wal));
                // At most ~5,000 commits/s, whatever the machine: the WAL between two restarts
                // is then ≤ ~1,250 commits' pages (~20 MiB), well under the bound below.
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
        }
        const MIB: u64 = 1 << 20;
        assert!(
            peak < 48 * MIB,
            "the WAL reached {} MiB during {rows} commits",
            peak / MIB
        );
        let mut idle = len(&wal);
        for _ in 0..100 {
            if idle == 0 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
            idle = len(&wal);
        }
        assert_eq!(
            idle, 0,
            "the WAL was not truncated once the writer was idle"
        );
        for i in [0, rows / 2, rows - 1] {
            let id = format!("sim_{i:05}");
            let text: Option<String> =
                sqlx::query_scalar("SELECT body FROM simulations WHERE id = $1")
                    .bind(&id)
                    .fetch_optional(store.read_pool())
                    .await
                    .unwrap();
            assert_eq!(text.as_deref(), Some(body.as_str()), "{id}");
        }
        eprintln!("WAL peak {} KiB over {rows} commits", peak / 1024);
        store.close().await;
    }
}
