//! The PostgreSQL engine: opening (pool, migrations from `migrations/postgres/`), the listener
//! that turns `NOTIFY railwim_jobs` into [`StoreEvent`]s, the classification of its errors by
//! SQLSTATE, and all of its SQL. As in the SQLite engine, statements are static text or built with
//! `format!` from the names of the closed [`Table`] and [`Field`] (under `sqlx::AssertSqlSafe`);
//! values are always bound, never spliced.
//!
//! Where it differs from SQLite (docs/service.md "PostgreSQL"):
//! - a claim takes the oldest queued row `FOR UPDATE SKIP LOCKED`, so replicas claiming at once
//!   take different rows and never wait for each other;
//! - lease times are the database's clock, so replicas on machines whose clocks disagree still
//!   agree on which lease has expired;
//! - each insert into a paged table first takes a transaction-scoped advisory lock of that table,
//!   so rows become visible in `seq` order and a cursor never steps over a row that commits late;
//! - documents are inserted by one writer task per process that commits whatever inserts are
//!   waiting in one transaction (group commit, `store::group`, as on SQLite): the table lock is held through a commit's WAL
//!   flush, so one row per commit would cap a replica at one row per flush (about 300/s here).

use std::str::FromStr;
use std::time::Duration;

use sqlx::postgres::{PgArguments, PgConnectOptions, PgListener, PgPoolOptions};
use sqlx::query::Query;
use sqlx::{PgPool, Postgres};
use tokio::sync::broadcast;
use tokio::task::JoinHandle;

use super::group::{GroupCommit, GroupWriter, PendingInsert};
use super::{ClaimedJob, JobKind, JobStatus, NewJob, StoreError, StoreEvent, StoreResult, Table};

/// The channel the `jobs` trigger notifies (migrations/postgres/0001_init.sql).
pub const CHANNEL: &str = "railwim_jobs";

/// Connections per replica: enough for the request handlers, the workers' heartbeats and the
/// listener; PostgreSQL's default `max_connections` (100) admits several replicas of this.
pub const POOL_SIZE: u32 = 16;

/// The database's clock, in Unix milliseconds: every replica compares leases against one clock.
pub(super) const NOW_MS: &str = "(floor(extract(epoch from clock_timestamp()) * 1000))::bigint";

/// What a PostgreSQL error means for the client: `Some(cause)` when it is a condition of the
/// machine or the server that may go away (SQLSTATE classes 08 connection, 53 insufficient
/// resources, 57P admin shutdown / cannot connect now, 58 system error, 40 serialization or
/// deadlock, `25006` read-only transaction, `55P03` lock not available, `57014` statement
/// cancelled), or a pool or socket failure; `None` for a fault of the service (a constraint, a
/// type mismatch, a syntax error).
pub fn transient_cause(e: &sqlx::Error) -> Option<&'static str> {
    match e {
        sqlx::Error::Database(db) => {
            let code = db.code()?;
            match (code.get(..2)?, code.as_ref()) {
                (_, "53100") => Some("disk full"),
                (_, "53200") => Some("out of memory"),
                (_, "53300") => Some("too many connections"),
                ("53", _) => Some("insufficient resources"),
                (_, "25006") => Some("read-only"),
                ("08", _) => Some("connection lost"),
                (_, "57014") => Some("busy"),
                ("57", _) => Some("database server shutting down or starting"),
                ("58", _) => Some("I/O error"),
                ("40", _) | (_, "55P03") => Some("busy"),
                _ => None,
            }
        }
        sqlx::Error::PoolTimedOut => Some("busy"),
        sqlx::Error::PoolClosed => Some("shutting down"),
        sqlx::Error::Io(_) => Some("I/O error"),
        sqlx::Error::Tls(_) => Some("connection lost"),
        _ => None,
    }
}

/// A PostgreSQL error as a [`StoreError`].
pub fn classify(e: sqlx::Error) -> StoreError {
    StoreError {
        transient: transient_cause(&e),
        detail: format!("storage: {e}"),
    }
}

/// The PostgreSQL store: a pool, the listener task that feeds [`PgStore::subscribe`], and the
/// writer task that group-commits document inserts.
pub struct PgStore {
    pool: PgPool,
    events: broadcast::Sender<StoreEvent>,
    listener: Option<JoinHandle<()>>,
    writer: GroupWriter,
}

impl Drop for PgStore {
    fn drop(&mut self) {
        if let Some(t) = self.listener.take() {
            t.abort();
        }
    }
}

/// Inserts `rows` of one table under the table's insert lock, in one statement on `conn`: the
/// lock (`pg_advisory_xact_lock`, held until the commit) is a CTE that every inserted row joins,
/// so it is taken before any row draws its `seq`, and the rows come as arrays (`UNNEST`), so a
/// group of any size is one round trip to the server instead of one per row plus the lock's.
async fn insert_rows(
    conn: &mut sqlx::PgConnection,
    table: Table,
    rows: &[&PendingInsert],
) -> Result<(), sqlx::Error> {
    let name = table.name();
    let [a, b] = table.columns();
    let sql = format!(
        "WITH locked AS (SELECT pg_advisory_xact_lock($1)) \
         INSERT INTO {name} (id, {a}, {b}, created_ms) \
         SELECT r.id, r.a, r.b, r.created_ms FROM locked, \
           UNNEST($2::text[], $3::text[], $4::text[], $5::int8[]) AS r (id, a, b, created_ms)"
    );
    let column =
        |i: usize| -> Vec<Option<&str>> { rows.iter().map(|r| r.texts[i].as_deref()).collect() };
    sqlx::query(sqlx::AssertSqlSafe(sql))
        .bind(insert_lock(table))
        .bind(rows.iter().map(|r| r.id.as_str()).collect::<Vec<_>>())
        .bind(column(0))
        .bind(column(1))
        .bind(rows.iter().map(|r| r.created_ms).collect::<Vec<_>>())
        .execute(conn)
        .await?;
    Ok(())
}

/// One transaction for `group`: a group of one table without events or passages (the common case: a run of
/// estimates) is one statement, its own transaction; rows of several tables are inserted table by table in a
/// fixed order (so two replicas' groups never wait on each other in a cycle) in one transaction.
async fn commit_group(pool: &PgPool, group: &[PendingInsert]) -> Result<(), sqlx::Error> {
    let mut tables: Vec<Table> = group.iter().map(|p| p.table).collect();
    tables.sort_by_key(|t| insert_lock(*t));
    tables.dedup();
    let rows_of = |table: Table| -> Vec<&PendingInsert> {
        group.iter().filter(|p| p.table == table).collect()
    };
    let mut events: Vec<super::NewEvent> = group.iter().flat_map(|p| p.events.clone()).collect();
    let plain = events.is_empty()
        && group
            .iter()
            .all(|p| p.passages.is_empty() && p.drift.is_none());
    if let ([table], true) = (&tables[..], plain) {
        let mut conn = pool.acquire().await?;
        return insert_rows(&mut conn, *table, &rows_of(*table)).await;
    }
    let mut tx = pool.begin().await?;
    for table in tables {
        insert_rows(&mut tx, table, &rows_of(table)).await?;
    }
    // The reference passages the trains hold (`store::drift`), after their trains, each train's
    // monitor event decided on what is stored by then: the trains' insert lock, taken above,
    // keeps every other train's transaction out until this one commits.
    for p in group {
        if let Some(check) = &p.drift {
            let stored = super::drift::read_passages_pg(&mut tx, &check.site_id).await?;
            events.extend((check.decide)(&stored));
        }
        super::drift::write_passages_pg(&mut tx, &p.passages).await?;
    }
    // The events the rows cause, and their deliveries, in the same transaction.
    super::events::write_events_pg(&mut tx, &events).await?;
    tx.commit().await
}

/// PostgreSQL's group commit: [`commit_group`] on the pool.
struct PgGroup(PgPool);

impl GroupCommit for PgGroup {
    fn commit(
        &self,
        group: &[PendingInsert],
    ) -> impl std::future::Future<Output = Result<(), sqlx::Error>> + Send {
        commit_group(&self.0, group)
    }
}

/// A key of a table's insert lock (`pg_advisory_xact_lock`): one per paged table, in a range of
/// its own so that it meets no other user of advisory locks by chance.
fn insert_lock(table: Table) -> i64 {
    const BASE: i64 = 0x7261_696c_0000; // "rail"
    BASE + match table {
        Table::Vehicles => 1,
        Table::Simulations => 2,
        Table::Estimates => 3,
        Table::Sites => 4,
        Table::Trains => 5,
    }
}

/// The insert lock of the jobs table (see [`insert_lock`]).
const JOBS_INSERT_LOCK: i64 = 0x7261_696c_0000 + 6;

impl PgStore {
    /// Connects to a `postgres://` URL, migrates the database (`migrations/postgres/`; sqlx
    /// serializes concurrent migrators with an advisory lock, so replicas may start together) and
    /// starts the listener.
    pub async fn open(db_url: &str) -> Result<Self, String> {
        // The URL may carry a password: errors name the option, never echo the URL.
        let opts = PgConnectOptions::from_str(db_url)
            .map_err(|e| format!("--db: not a PostgreSQL URL: {e}"))?
            .application_name("railwim");
        let pool = PgPoolOptions::new()
            .max_connections(POOL_SIZE)
            .min_connections(1)
            .acquire_timeout(Duration::from_secs(15))
            .idle_timeout(Some(Duration::from_secs(600)))
            .max_lifetime(Some(Duration::from_secs(1800)))
            .connect_with(opts)
            .await
            .map_err(|e| format!("--db: cannot connect to PostgreSQL: {e}"))?;
        sqlx::migrate!("../../migrations/postgres")
            .run(&pool)
            .await
            .map_err(|e| format!("--db: migration failed: {e}"))?;
        let mut listener = PgListener::connect_with(&pool)
            .await
            .map_err(|e| format!("--db: cannot listen for job notifications: {e}"))?;
        listener
            .listen(CHANNEL)
            .await
            .map_err(|e| format!("--db: LISTEN {CHANNEL}: {e}"))?;
        let (events, _) = broadcast::channel(1024);
        let task = tokio::spawn(listen_loop(listener, events.clone()));
        let writer = GroupWriter::start("PostgreSQL", PgGroup(pool.clone()), classify);
        Ok(Self {
            pool,
            events,
            listener: Some(task),
            writer,
        })
    }

    pub async fn close(&self) {
        if let Some(t) = &self.listener {
            t.abort();
        }
        self.writer.stop();
        self.pool.close().await;
    }

    pub fn pool(&self) -> &PgPool {
        &self.pool
    }

    /// Events of every replica on this database: jobs queued, jobs cancelled.
    pub fn subscribe(&self) -> broadcast::Receiver<StoreEvent> {
        self.events.subscribe()
    }

    /// The pool reads go to: the one pool.
    pub(super) fn read_pool(&self) -> &PgPool {
        &self.pool
    }

    /// The pool writes go to: the same pool.
    pub(super) fn write_pool(&self) -> &PgPool {
        &self.pool
    }

    /// Document inserts, group-committed by the writer task.
    pub(super) fn documents(&self) -> &GroupWriter {
        &self.writer
    }

    /// Runs a write and says how many rows it changed.
    async fn affected(&self, q: Query<'_, Postgres, PgArguments>) -> StoreResult<u64> {
        Ok(q.execute(&self.pool)
            .await
            .map_err(classify)?
            .rows_affected())
    }

    // --- space ---------------------------------------------------------------------------------

    /// Makes the space of deleted rows reusable now: a plain VACUUM of the retained tables, what
    /// autovacuum does later (it does not shrink the files; new rows reuse the space).
    pub async fn reclaim_space(&self) -> StoreResult<()> {
        sqlx::query("VACUUM trains, simulations, estimates")
            .execute(&self.pool)
            .await
            .map_err(classify)?;
        Ok(())
    }

    /// The database's size in bytes (`pg_database_size`).
    pub async fn size_bytes(&self) -> StoreResult<i64> {
        sqlx::query_scalar("SELECT pg_database_size(current_database())")
            .fetch_one(&self.pool)
            .await
            .map_err(classify)
    }

    // --- jobs of either kind: the queue's transitions -------------------------------------------

    pub async fn insert_job(&self, job: &NewJob<'_>) -> StoreResult<bool> {
        // The unique partial index `jobs_one_live_per_request` decides: a conflicting insert
        // touches nothing (and waits for a concurrent insert of the same hash to commit or roll
        // back first, so two replicas never both insert).
        let q = sqlx::query(
            "INSERT INTO jobs (id, kind, request_hash, request, vehicle_def, status, progress_total, created_ms, updated_ms) \
             SELECT $1, $8, $2, $3, $4, 'queued', $5, $6, $6 FROM (SELECT pg_advisory_xact_lock($7)) AS l \
             ON CONFLICT DO NOTHING",
        )
        .bind(job.id)
        .bind(job.request_hash)
        .bind(job.request)
        .bind(job.vehicle_def)
        .bind(job.progress_total)
        .bind(job.created_ms)
        .bind(JOBS_INSERT_LOCK)
        .bind(job.kind.as_str());
        Ok(self.affected(q).await? == 1)
    }

    pub async fn cancel_job(&self, kind: JobKind, id: &str) -> StoreResult<bool> {
        let q = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET status = 'cancelled', lease_owner = NULL, lease_expires_ms = NULL, \
             finished_ms = {NOW_MS}, updated_ms = {NOW_MS} WHERE id = $1 AND kind = $2 AND status IN ('queued', 'running')"
        )))
        .bind(id)
        .bind(kind.as_str());
        Ok(self.affected(q).await? == 1)
    }

    pub async fn claim_next(&self, lease: &str, lease_ms: i64) -> StoreResult<Option<ClaimedJob>> {
        // The oldest queued row no other claim holds: replicas claiming at once skip each other's
        // rows instead of waiting for them, and no row is claimed twice.
        sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET status = 'running', lease_owner = $1, lease_expires_ms = {NOW_MS} + $2, \
               attempts = attempts + 1, progress_done = 0, started_ms = COALESCE(started_ms, {NOW_MS}), \
               updated_ms = {NOW_MS} \
             WHERE seq = (SELECT seq FROM jobs WHERE status = 'queued' ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED) \
               AND status = 'queued' \
             RETURNING id, kind, request, vehicle_def"
        )))
        .bind(lease)
        .bind(lease_ms)
        .fetch_optional(&self.pool)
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
        let q = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET progress_done = $1, lease_expires_ms = {NOW_MS} + $2, updated_ms = {NOW_MS} \
             WHERE id = $3 AND status = 'running' AND lease_owner = $4"
        )))
        .bind(done)
        .bind(lease_ms)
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
        // With a failed job's `job.failed` event, in one transaction (store::events).
        let mut tx = self.pool.begin().await.map_err(classify)?;
        let done: Option<(String, JobKind, Option<String>, i64)> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET status = $1, result = $2, error = $3, \
               progress_done = CASE WHEN $1 = 'succeeded' THEN progress_total ELSE progress_done END, \
               lease_owner = NULL, lease_expires_ms = NULL, finished_ms = {NOW_MS}, updated_ms = {NOW_MS} \
             WHERE id = $4 AND status = 'running' AND lease_owner = $5 \
             RETURNING id, kind, site_id, finished_ms"
        )))
        .bind(status.as_str())
        .bind(result)
        .bind(error)
        .bind(id)
        .bind(lease)
        .fetch_optional(&mut *tx)
        .await
        .map_err(classify)?;
        let Some((id, kind, site, at)) = done else {
            return Ok(false);
        };
        if status == JobStatus::Failed {
            let event = super::events::job_failed(&id, kind, site.as_deref(), error, at);
            super::events::write_events_pg(&mut tx, &[event])
                .await
                .map_err(classify)?;
        }
        tx.commit().await.map_err(classify)?;
        Ok(true)
    }

    pub async fn requeue_job(&self, id: &str, lease: &str) -> StoreResult<bool> {
        let q = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET status = 'queued', lease_owner = NULL, lease_expires_ms = NULL, progress_done = 0, \
             updated_ms = {NOW_MS} WHERE id = $1 AND status = 'running' AND lease_owner = $2"
        )))
        .bind(id)
        .bind(lease);
        Ok(self.affected(q).await? == 1)
    }

    /// Returns how many jobs changed, and how many of them failed (each with its `job.failed`
    /// event, in the same transaction).
    pub async fn requeue_expired(&self, max_attempts: i64, error: &str) -> StoreResult<(u64, u64)> {
        // Every replica sweeps; a row is changed by one of them (the others find it no longer
        // running, or skip it while it is locked).
        let mut tx = self.pool.begin().await.map_err(classify)?;
        let changed: Vec<(String, JobKind, Option<String>, String, i64)> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET \
               status = CASE WHEN attempts >= $1 THEN 'failed' ELSE 'queued' END, \
               error = CASE WHEN attempts >= $1 THEN $2 ELSE error END, \
               finished_ms = CASE WHEN attempts >= $1 THEN {NOW_MS} ELSE NULL END, \
               lease_owner = NULL, lease_expires_ms = NULL, progress_done = 0, updated_ms = {NOW_MS} \
             WHERE seq IN (SELECT seq FROM jobs WHERE status = 'running' AND lease_expires_ms < {NOW_MS} \
                           FOR UPDATE SKIP LOCKED) \
             RETURNING id, kind, site_id, status, updated_ms"
        )))
        .bind(max_attempts)
        .bind(error)
        .fetch_all(&mut *tx)
        .await
        .map_err(classify)?;
        let events: Vec<_> = changed
            .iter()
            .filter(|c| c.3 == JobStatus::Failed.as_str())
            .map(|(id, kind, site, _, at)| {
                super::events::job_failed(id, *kind, site.as_deref(), Some(error), *at)
            })
            .collect();
        super::events::write_events_pg(&mut tx, &events)
            .await
            .map_err(classify)?;
        tx.commit().await.map_err(classify)?;
        Ok((changed.len() as u64, events.len() as u64))
    }
}

/// Turns the notifications of `railwim_jobs` into [`StoreEvent`]s. When the listener's connection
/// is lost (and re-established by sqlx), notifications sent meanwhile are gone: a
/// [`StoreEvent::Resync`] tells the workers to look at the queue as if a job had been queued.
async fn listen_loop(mut listener: PgListener, events: broadcast::Sender<StoreEvent>) {
    loop {
        match listener.try_recv().await {
            Ok(Some(n)) => {
                let ev = match n.payload().strip_prefix("cancelled:") {
                    Some(id) => StoreEvent::JobCancelled(id.to_string()),
                    None => StoreEvent::JobQueued,
                };
                let _ = events.send(ev);
            }
            Ok(None) => {
                tracing::warn!("job notifications: connection lost and re-established");
                let _ = events.send(StoreEvent::Resync);
            }
            Err(sqlx::Error::PoolClosed) => return,
            Err(e) => {
                // The pool could not give a connection: polling carries on meanwhile.
                tracing::warn!(error = %e, "job notifications unavailable; retrying in 1 s");
                tokio::time::sleep(Duration::from_secs(1)).await;
                let _ = events.send(StoreEvent::Resync);
            }
        }
    }
}

/// The webhook deliveries' claim and finish on PostgreSQL: `FOR UPDATE SKIP LOCKED` and the
/// database's clock, so that replicas claiming at once take different rows.
impl PgStore {
    pub(super) async fn claim_deliveries(
        &self,
        lease: &str,
        lease_ms: i64,
        limit: i64,
    ) -> StoreResult<Vec<i64>> {
        let now = NOW_MS;
        sqlx::query_scalar(sqlx::AssertSqlSafe(format!(
            "UPDATE webhook_deliveries SET lease_owner = $1, lease_expires_ms = {now} + $2, tries = tries + 1 \
             WHERE seq IN (SELECT seq FROM webhook_deliveries WHERE state = 'pending' AND next_ms <= {now} \
               AND (lease_expires_ms IS NULL OR lease_expires_ms < {now}) ORDER BY next_ms, seq LIMIT $3 \
               FOR UPDATE SKIP LOCKED) \
             RETURNING seq"
        )))
        .bind(lease)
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
        let now = NOW_MS;
        let done = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE webhook_deliveries SET state = $1, next_ms = {now} + $2, log = $3, lease_owner = NULL, \
               lease_expires_ms = NULL WHERE seq = $4 AND lease_owner = $5"
        )))
        .bind(o.state)
        .bind(o.retry_in_ms)
        .bind(o.log)
        .bind(seq)
        .bind(lease)
        .execute(self.write_pool())
        .await
        .map_err(classify)?;
        Ok(done.rows_affected() == 1)
    }
}
