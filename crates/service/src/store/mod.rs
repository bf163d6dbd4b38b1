//! The store: every row the service keeps, behind typed methods. Handlers and workers call these
//! and never see SQL.
//!
//! The seam between engines is [`Engine`]: [`Store`] is a cheap handle over
//! `Engine::Sqlite(SqliteStore)` or `Engine::Postgres(PgStore)` (docs/service.md, "The store" and
//! "PostgreSQL"). A statement on which the engines agree is written once, here: its text numbers
//! its parameters `$1`, `$2`, … (PostgreSQL's form, which SQLite also reads as the n-th
//! parameter), and [`on_pool!`] runs the one piece of code that binds and fetches on either
//! engine's pool, each engine's errors classified by its own rules. What the engines do
//! differently lives in their modules ([`sqlite`], [`postgres`]): opening and migrating, group
//! commits, the job queue's transitions (SQLite binds this process's clock and serializes its
//! writers; PostgreSQL reads the database's clock and claims `FOR UPDATE SKIP LOCKED`), and
//! giving space back; those are delegated by [`on_engine!`].

mod group;
pub mod postgres;
pub mod sqlite;
mod typed;

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use postgres::PgStore;
use sqlite::SqliteStore;
use tokio::sync::{Notify, broadcast};
pub use typed::{Job, StoredReadings, StoredVehicle};

// --- the job vocabulary the store keeps (the API's types too: `crate::api` re-exports them) ---

// A job's place in the queue's state machine (crates/service/src/jobs): queued → running → succeeded |
// failed | cancelled, running → queued again when its process stops or dies. Stored by its
// lowercase name in a TEXT column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema, sqlx::Type)]
#[serde(rename_all = "lowercase")]
#[sqlx(type_name = "TEXT", rename_all = "lowercase")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobStatus {
    /// Its name, serde's (the stored name is sqlx's lowercase of the same words).
    pub fn as_str(self) -> &'static str {
        railwim_model::variant::variant_name(&self)
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"done": 20, "total": 50}))]
pub struct JobProgress {
    /// Steps computed: a calibration's profiles (over all speeds of a band), a study's steps (the
    /// sensitivity study's cells; the layout study's passages and layouts).
    pub done: i64,
    /// Steps in the job: profiles (× speeds for a band) for a calibration, cells for a
    /// sensitivity study, speeds × gaps × (profiles + trials + layouts) for a layout study.
    pub total: i64,
}

/// Why a job failed.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({"message": "the vehicle is singular at 0.000 rad/s", "field": "vehicle"}))]
pub struct JobError {
    pub message: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

/// A store failure, classified by the engine: a condition of the machine that may go away (the
/// client should retry: 503) or a fault of the service (500).
#[derive(Debug)]
pub struct StoreError {
    /// `Some(cause)`: disk full, read-only, I/O error, busy, pool exhausted…
    pub transient: Option<&'static str>,
    /// The engine's own words (logged, never sent).
    pub detail: String,
}

impl std::fmt::Display for StoreError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.detail)
    }
}

impl std::error::Error for StoreError {}

pub type StoreResult<T> = Result<T, StoreError>;

/// What a job computes: the resource it belongs to (`/v1/calibrations` or `/v1/studies`). Both
/// kinds share one table and one queue; each resource sees its own kind only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, sqlx::Type)]
#[sqlx(type_name = "TEXT", rename_all = "lowercase")]
pub enum JobKind {
    Calibration,
    Study,
}

impl JobKind {
    /// The stored name (migration 0005), also how a message names one.
    pub const fn as_str(self) -> &'static str {
        match self {
            JobKind::Calibration => "calibration",
            JobKind::Study => "study",
        }
    }

    /// The prefix of its ids (`cal_…`, `std_…`).
    pub const fn id_prefix(self) -> &'static str {
        match self {
            JobKind::Calibration => "cal",
            JobKind::Study => "std",
        }
    }
}

/// A job as stored (`result` is `None` in lists, which do not read it).
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct JobRow {
    /// Paging position.
    pub seq: i64,
    pub id: String,
    pub status: JobStatus,
    pub progress_done: i64,
    pub progress_total: i64,
    /// The normalized request, JSON.
    pub request: String,
    /// The calibration, JSON, once succeeded.
    pub result: Option<String>,
    /// `{"message", "field"?}` JSON, once failed.
    pub error: Option<String>,
    pub attempts: i64,
    pub created_ms: i64,
    pub updated_ms: i64,
    pub started_ms: Option<i64>,
    pub finished_ms: Option<i64>,
}

/// A job's id and status.
#[derive(Debug, Clone, PartialEq, sqlx::FromRow)]
pub struct JobRef {
    pub id: String,
    pub status: JobStatus,
}

/// What an estimate needs of a calibration job.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct JobOutcome {
    pub status: JobStatus,
    pub result: Option<String>,
}

/// A succeeded calibration of a site and train type (`Store::site_calibrations`).
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct SiteCalibrationRow {
    pub id: String,
    /// The normalized request, JSON: its speed or band says what it covers.
    pub request: String,
}

/// A job a worker has just claimed: what it runs.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct ClaimedJob {
    pub id: String,
    pub kind: JobKind,
    /// The normalized request, JSON.
    pub request: String,
    /// The vehicle resolved at submission, JSON.
    pub vehicle_def: String,
}

/// A new queued job.
#[derive(Debug, Clone)]
pub struct NewJob<'a> {
    pub id: &'a str,
    pub kind: JobKind,
    /// The idempotency key: at most one live job per hash.
    pub request_hash: &'a str,
    pub request: &'a str,
    pub vehicle_def: &'a str,
    pub progress_total: i64,
    pub created_ms: i64,
}

/// How many jobs wait and run.
#[derive(Debug, Clone, Copy, PartialEq, sqlx::FromRow)]
pub struct QueueCounts {
    pub queued: i64,
    pub running: i64,
}

/// A user vehicle as stored.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct VehicleRow {
    pub seq: i64,
    pub id: String,
    /// The `VehicleDef`, JSON.
    pub definition: String,
}

/// The filters of a list of trains (`GET /v1/trains`, `GET /v1/trains/export.csv`; docs/service.md
/// "Trains for people"), all of them applied together.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TrainFilter {
    /// Only the trains weighed at this site.
    pub site_id: Option<String>,
    /// Only the trains stored at or after this time (ms since the epoch).
    pub from_ms: Option<i64>,
    /// Only the trains stored at or before this time (ms since the epoch).
    pub to_ms: Option<i64>,
    /// Only the trains with any of these status bits (migration 0006: 1 over, 2 badly loaded,
    /// 4 a wheel flat); 0: no status filter.
    pub status_mask: i64,
}

impl TrainFilter {
    /// The WHERE terms beyond the position and the site, with `placeholder()` giving the next
    /// bound value's marker (`$n`), and the values to bind in that order: the time bounds
    /// always (unbounded as the extreme integers), the mask only when there is one.
    fn extra_terms(&self, mut placeholder: impl FnMut() -> String) -> (String, Vec<i64>) {
        let mut sql = format!(
            " AND created_ms >= {} AND created_ms <= {}",
            placeholder(),
            placeholder()
        );
        let mut values = vec![
            self.from_ms.unwrap_or(i64::MIN),
            self.to_ms.unwrap_or(i64::MAX),
        ];
        if self.status_mask != 0 {
            sql.push_str(&format!(" AND (status_flags & {}) <> 0", placeholder()));
            values.push(self.status_mask);
        }
        (sql, values)
    }
}

/// A response body stored verbatim, with its paging position.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct BodyRow {
    pub seq: i64,
    pub body: String,
}

impl BodyRow {
    /// The row with its old warnings as today's ([`typed::coded_warnings`]).
    fn coded(self) -> BodyRow {
        BodyRow {
            seq: self.seq,
            body: typed::coded_warnings(self.body),
        }
    }
}

/// The tables of stored documents: rows written once (an id, two text columns, a time), read back
/// by id and paged by `seq`. Closed, so the SQL an engine builds from these names never holds
/// text from a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table {
    Vehicles,
    Simulations,
    Estimates,
    Sites,
    Trains,
}

impl Table {
    pub const fn name(self) -> &'static str {
        match self {
            Table::Vehicles => "vehicles",
            Table::Simulations => "simulations",
            Table::Estimates => "estimates",
            Table::Sites => "sites",
            Table::Trains => "trains",
        }
    }

    /// The two text columns an insert writes, in the order it is given their values.
    pub const fn columns(self) -> [&'static str; 2] {
        match self {
            Table::Vehicles => ["name", "definition"],
            Table::Simulations => ["body", "readings"],
            Table::Estimates => ["calibration_id", "body"],
            Table::Sites => ["name", "body"],
            Table::Trains => ["site_id", "body"],
        }
    }
}

/// A text column of a document table that is read back by id or paged through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// A user vehicle's `VehicleDef`, JSON.
    VehicleDefinition,
    /// A simulation's response, verbatim.
    SimulationBody,
    /// A simulation's compact passage, what an estimate needs.
    SimulationReadings,
    /// An estimate's response, verbatim.
    EstimateBody,
    /// A site's response (its checked document plus `id`), verbatim.
    SiteBody,
    /// A train estimate's response, verbatim.
    TrainBody,
}

impl Field {
    pub const fn table(self) -> Table {
        match self {
            Field::VehicleDefinition => Table::Vehicles,
            Field::SimulationBody | Field::SimulationReadings => Table::Simulations,
            Field::EstimateBody => Table::Estimates,
            Field::SiteBody => Table::Sites,
            Field::TrainBody => Table::Trains,
        }
    }

    pub const fn column(self) -> &'static str {
        match self {
            Field::VehicleDefinition => "definition",
            Field::SimulationBody | Field::EstimateBody | Field::SiteBody | Field::TrainBody => {
                "body"
            }
            Field::SimulationReadings => "readings",
        }
    }
}

/// What another process on the same database did that this one's workers want to know at once
/// rather than at their next poll or heartbeat (PostgreSQL's `LISTEN`/`NOTIFY`; SQLite has none).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StoreEvent {
    /// A job was queued (submitted, handed back or re-queued by a sweep).
    JobQueued,
    /// The job of this id was cancelled.
    JobCancelled(String),
    /// Notifications may have been missed (the listener reconnected): look at the queue again.
    Resync,
}

/// The engines a [`Store`] can run on.
enum Engine {
    Sqlite(SqliteStore),
    Postgres(PgStore),
}

/// The service's store: a cheap, cloneable handle.
#[derive(Clone)]
pub struct Store {
    engine: Arc<Engine>,
    /// Notified when this process commits events (`events::Store::wait_for_events`).
    outbox: Arc<Notify>,
}

/// Calls the same method on whichever engine the store runs on.
macro_rules! on_engine {
    ($self:ident, $s:ident => $call:expr) => {
        match &*$self.engine {
            Engine::Sqlite($s) => $call,
            Engine::Postgres($s) => $call,
        }
    };
}

/// Runs one statement, written once, on whichever engine the store runs on: `$pool` is that
/// engine's pool for reads (`read_pool`) or writes (`write_pool`); the body is an unawaited sqlx
/// future, compiled once per engine, and its error is classified by that engine's rules.
macro_rules! on_pool {
    ($self:ident, $which:ident, |$pool:ident| $body:expr) => {
        match &*$self.engine {
            Engine::Sqlite(s) => {
                let $pool = s.$which();
                $body.await.map_err($crate::store::sqlite::classify)
            }
            Engine::Postgres(s) => {
                let $pool = s.$which();
                $body.await.map_err($crate::store::postgres::classify)
            }
        }
    };
}

// Events and webhooks, reference vehicles and their passages: after the macros, which they use.
mod drift;
mod events;
pub use drift::{
    DriftCheck, DriftPassageRow, MAX_REFERENCES_PER_SITE, NewDriftPassage, NewReference,
    ReferenceRow,
};
pub use events::{
    DeliveryOutcome, DeliveryRow, DeliveryWork, EventType, NewEvent, NewWebhook, WebhookRow,
};

/// The columns of a [`JobRow`]; lists read `NULL` for the (large) result.
const JOB_COLUMNS: &str = "seq, id, status, progress_done, progress_total, request, result, error, \
     attempts, created_ms, updated_ms, started_ms, finished_ms";
const JOB_COLUMNS_NO_RESULT: &str = "seq, id, status, progress_done, progress_total, request, \
     CAST(NULL AS TEXT) AS result, error, attempts, created_ms, updated_ms, started_ms, finished_ms";

impl Store {
    /// Opens (creating and migrating if needed) the store at a database URL: `postgres://` or
    /// `postgresql://` is PostgreSQL, anything else a sqlx SQLite URL (`sqlite://file`,
    /// `sqlite::memory:`).
    pub async fn open(db_url: &str) -> Result<Store, String> {
        let engine = if is_postgres_url(db_url) {
            Engine::Postgres(PgStore::open(db_url).await?)
        } else {
            Engine::Sqlite(SqliteStore::open(db_url).await?)
        };
        Ok(Store {
            engine: Arc::new(engine),
            outbox: Arc::new(Notify::new()),
        })
    }

    /// Events from other processes on the same database (`None`: the engine has none, and the
    /// workers rely on polling alone).
    pub fn subscribe(&self) -> Option<broadcast::Receiver<StoreEvent>> {
        match &*self.engine {
            Engine::Sqlite(_) => None,
            Engine::Postgres(s) => Some(s.subscribe()),
        }
    }

    /// Stops the engine's background upkeep and closes its connections.
    pub async fn close(&self) {
        on_engine!(self, s => s.close().await)
    }

    /// The SQLite pools underneath (readers, then the one writer), for tests that inject faults
    /// into the engine itself.
    pub fn sqlite_pools(&self) -> Option<[&sqlx::SqlitePool; 2]> {
        match &*self.engine {
            Engine::Sqlite(s) => Some(s.pools()),
            Engine::Postgres(_) => None,
        }
    }

    /// The PostgreSQL pool underneath, for tests that look at the engine itself.
    pub fn postgres_pool(&self) -> Option<&sqlx::PgPool> {
        match &*self.engine {
            Engine::Sqlite(_) => None,
            Engine::Postgres(s) => Some(s.pool()),
        }
    }

    // --- stored documents: insert, read, list, delete ----------------------------------------

    /// Inserts a row of `table`: its id, its two text columns in [`Table::columns`] order, and
    /// its time; group-committed with whatever other inserts are waiting (`store::group`),
    /// returning once it is committed.
    async fn insert_document(
        &self,
        table: Table,
        id: &str,
        texts: [Option<&str>; 2],
        created_ms: i64,
    ) -> StoreResult<()> {
        on_engine!(self, s => s.documents().insert(table, id, texts, created_ms).await)
    }

    /// The text `field` of the row `id` of its table (a row's old warnings as today's,
    /// [`typed::coded_warnings`]).
    async fn text(&self, field: Field, id: &str) -> StoreResult<Option<String>> {
        let (name, column) = (field.table().name(), field.column());
        let sql = format!("SELECT {column} FROM {name} WHERE id = $1");
        let text: Option<String> = on_pool!(self, read_pool, |pool| sqlx::query_scalar(
            sqlx::AssertSqlSafe(sql.as_str())
        )
        .bind(id)
        .fetch_optional(pool))?;
        Ok(text.map(typed::coded_warnings))
    }

    /// Up to `limit` rows of `field`'s table after position `after`, in the order they were
    /// stored, as `seq`, `id` and `field`.
    async fn list_texts<R>(&self, field: Field, after: i64, limit: i64) -> StoreResult<Vec<R>>
    where
        R: for<'r> sqlx::FromRow<'r, sqlx::sqlite::SqliteRow>
            + for<'r> sqlx::FromRow<'r, sqlx::postgres::PgRow>
            + Send
            + Unpin,
    {
        let (name, column) = (field.table().name(), field.column());
        let sql =
            format!("SELECT seq, id, {column} FROM {name} WHERE seq > $1 ORDER BY seq LIMIT $2");
        on_pool!(self, read_pool, |pool| sqlx::query_as(sqlx::AssertSqlSafe(
            sql.as_str()
        ))
        .bind(after)
        .bind(limit)
        .fetch_all(pool))
    }

    /// The newest row's paging position in a document table (`None`: it is empty).
    pub async fn last_position(&self, table: Table) -> StoreResult<Option<i64>> {
        let sql = format!("SELECT MAX(seq) FROM {}", table.name());
        on_pool!(self, read_pool, |pool| sqlx::query_scalar(
            sqlx::AssertSqlSafe(sql.as_str())
        )
        .fetch_one(pool))
    }

    // --- deletion and retention ----------------------------------------------------------------

    /// Deletes the document `id` of `table` (a simulation, an estimate, a train); whether there
    /// was one.
    pub async fn delete_document(&self, table: Table, id: &str) -> StoreResult<bool> {
        let sql = format!("DELETE FROM {} WHERE id = $1", table.name());
        let rows = on_pool!(self, write_pool, |pool| async {
            let done = sqlx::query(sqlx::AssertSqlSafe(sql.as_str()))
                .bind(id)
                .execute(pool)
                .await?;
            Ok(done.rows_affected())
        })?;
        Ok(rows > 0)
    }

    /// Deletes the documents of `table` stored before `before_ms` (ms since the epoch); how many.
    pub async fn delete_older_than(&self, table: Table, before_ms: i64) -> StoreResult<u64> {
        let sql = format!("DELETE FROM {} WHERE created_ms < $1", table.name());
        let rows = on_pool!(self, write_pool, |pool| async {
            let done = sqlx::query(sqlx::AssertSqlSafe(sql.as_str()))
                .bind(before_ms)
                .execute(pool)
                .await?;
            Ok(done.rows_affected())
        })?;
        Ok(rows)
    }

    /// After deletions: SQLite gives the free pages back to the file system (incremental
    /// vacuum), PostgreSQL makes them reusable (VACUUM; its files do not shrink).
    pub async fn reclaim_space(&self) -> StoreResult<()> {
        on_engine!(self, s => s.reclaim_space().await)
    }

    /// The database's size in bytes.
    pub async fn size_bytes(&self) -> StoreResult<i64> {
        on_engine!(self, s => s.size_bytes().await)
    }

    // --- vehicles ------------------------------------------------------------------------------

    pub async fn insert_vehicle(
        &self,
        id: &str,
        name: &str,
        definition: &str,
        created_ms: i64,
    ) -> StoreResult<()> {
        self.insert_document(
            Table::Vehicles,
            id,
            [Some(name), Some(definition)],
            created_ms,
        )
        .await
    }

    /// The stored definition (JSON) of a user vehicle.
    async fn vehicle_definition(&self, id: &str) -> StoreResult<Option<String>> {
        self.text(Field::VehicleDefinition, id).await
    }

    /// Up to `limit` user vehicles after position `after`, in the order they were posted.
    async fn list_vehicles(&self, after: i64, limit: i64) -> StoreResult<Vec<VehicleRow>> {
        self.list_texts(Field::VehicleDefinition, after, limit)
            .await
    }

    // --- jobs: the resources ------------------------------------------------------------------
    // The `_of` forms take the kind; `job_outcome` is the calibrations' (an estimate reads its
    // calibration through it).

    /// The job `id` if it is of `kind`.
    async fn job_of(&self, kind: JobKind, id: &str) -> StoreResult<Option<JobRow>> {
        let sql = format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1 AND kind = $2");
        on_pool!(self, read_pool, |pool| sqlx::query_as(sqlx::AssertSqlSafe(
            sql.as_str()
        ))
        .bind(id)
        .bind(kind.as_str())
        .fetch_optional(pool))
    }

    /// Up to `limit` jobs of `kind` after position `after`, in submission order, without their
    /// results; of one site (the request's `site_id`) when `site_id` is given.
    async fn list_jobs_of(
        &self,
        kind: JobKind,
        site_id: Option<&str>,
        after: i64,
        limit: i64,
    ) -> StoreResult<Vec<JobRow>> {
        // The index `jobs_by_kind` (migration 0005) serves this; of one site,
        // `jobs_by_site_vehicle` (migration 0003) by its first column.
        let sql = match site_id {
            None => format!(
                "SELECT {JOB_COLUMNS_NO_RESULT} FROM jobs WHERE kind = $1 AND seq > $2 ORDER BY seq LIMIT $3"
            ),
            Some(_) => format!(
                "SELECT {JOB_COLUMNS_NO_RESULT} FROM jobs WHERE kind = $1 AND site_id = $4 AND seq > $2 ORDER BY seq LIMIT $3"
            ),
        };
        on_pool!(self, read_pool, |pool| {
            let q = sqlx::query_as(sqlx::AssertSqlSafe(sql.as_str()))
                .bind(kind.as_str())
                .bind(after)
                .bind(limit);
            match site_id {
                Some(site) => q.bind(site),
                None => q,
            }
            .fetch_all(pool)
        })
    }

    /// The newest job's paging position of `kind` (`None`: there is none): a list's cursors are
    /// checked against it.
    pub async fn last_job_position(&self, kind: JobKind) -> StoreResult<Option<i64>> {
        on_pool!(self, read_pool, |pool| sqlx::query_scalar(
            "SELECT MAX(seq) FROM jobs WHERE kind = $1"
        )
        .bind(kind.as_str())
        .fetch_one(pool))
    }

    pub async fn job_status_of(&self, kind: JobKind, id: &str) -> StoreResult<Option<JobStatus>> {
        on_pool!(self, read_pool, |pool| sqlx::query_scalar(
            "SELECT status FROM jobs WHERE id = $1 AND kind = $2"
        )
        .bind(id)
        .bind(kind.as_str())
        .fetch_optional(pool))
    }

    /// A calibration's status and result.
    async fn job_outcome(&self, id: &str) -> StoreResult<Option<JobOutcome>> {
        on_pool!(self, read_pool, |pool| sqlx::query_as(
            "SELECT status, result FROM jobs WHERE id = $1 AND kind = $2"
        )
        .bind(id)
        .bind(JobKind::Calibration.as_str())
        .fetch_optional(pool))
    }

    /// The live (queued, running or succeeded) job of a request hash.
    pub async fn live_job(&self, request_hash: &str) -> StoreResult<Option<JobRef>> {
        on_pool!(self, read_pool, |pool| {
            sqlx::query_as(
            "SELECT id, status FROM jobs WHERE request_hash = $1 AND status IN ('queued', 'running', 'succeeded')",
        )
        .bind(request_hash)
        .fetch_optional(pool)
        })
    }

    /// Up to `limit` succeeded calibrations that named site `site_id` and train type `vehicle`
    /// (as the request gave it), newest first.
    async fn site_calibrations(
        &self,
        site_id: &str,
        vehicle: &str,
        limit: i64,
    ) -> StoreResult<Vec<SiteCalibrationRow>> {
        // The index `jobs_by_site_vehicle` (migration 0003) serves this.
        on_pool!(self, read_pool, |pool| {
            sqlx::query_as(
            "SELECT id, request FROM jobs WHERE site_id = $1 AND vehicle = $2 AND status = 'succeeded' \
             AND kind = 'calibration' ORDER BY seq DESC LIMIT $3",
        )
        .bind(site_id)
        .bind(vehicle)
        .bind(limit)
        .fetch_all(pool)
        })
    }

    pub async fn queue_counts(&self) -> StoreResult<QueueCounts> {
        // The index on (status, seq) makes this cheap.
        on_pool!(self, read_pool, |pool| sqlx::query_as(
            "SELECT COUNT(CASE WHEN status = 'queued' THEN 1 END) AS queued, \
                    COUNT(CASE WHEN status = 'running' THEN 1 END) AS running \
             FROM jobs WHERE status IN ('queued', 'running')",
        )
        .fetch_one(pool))
    }

    // --- jobs of either kind: the queue's transitions -------------------------------------------

    /// Inserts a queued job; `false` (nothing inserted) when a live job has the same hash. The
    /// engine decides atomically, so concurrent identical submissions make one row.
    pub async fn insert_job(&self, job: &NewJob<'_>) -> StoreResult<bool> {
        on_engine!(self, s => s.insert_job(job).await)
    }

    /// A job of `kind` queued | running → cancelled; `false` when there is no such job of that
    /// kind, or it is not (or no longer) queued or running.
    pub async fn cancel_job_of(&self, kind: JobKind, id: &str) -> StoreResult<bool> {
        on_engine!(self, s => s.cancel_job(kind, id).await)
    }

    /// queued → running for the oldest queued job, under `lease` until `lease_ms` from now.
    pub async fn claim_next(&self, lease: &str, lease_ms: i64) -> StoreResult<Option<ClaimedJob>> {
        on_engine!(self, s => s.claim_next(lease, lease_ms).await)
    }

    /// Writes progress and pushes the lease `lease_ms` from now; `false` when the job is no
    /// longer running under `lease` (cancelled, or taken over).
    pub async fn renew_lease(
        &self,
        id: &str,
        lease: &str,
        done: i64,
        lease_ms: i64,
    ) -> StoreResult<bool> {
        on_engine!(self, s => s.renew_lease(id, lease, done, lease_ms).await)
    }

    /// running → `status` (succeeded or failed) with its result or error, if still under `lease`.
    pub async fn finish_job(
        &self,
        id: &str,
        lease: &str,
        status: JobStatus,
        result: Option<&str>,
        error: Option<&str>,
    ) -> StoreResult<bool> {
        // A job that ends failed writes its `job.failed` event in the same transaction.
        let finished = on_engine!(self, s => s.finish_job(id, lease, status, result, error).await)?;
        if finished && status == JobStatus::Failed {
            self.events_written();
        }
        Ok(finished)
    }

    /// running → queued, if still under `lease` (a graceful shutdown hands the job on).
    pub async fn requeue_job(&self, id: &str, lease: &str) -> StoreResult<bool> {
        on_engine!(self, s => s.requeue_job(id, lease).await)
    }

    /// running jobs whose lease expired → queued, or → failed with `error` once taken up
    /// `max_attempts` times. Returns how many changed.
    /// A job failed this way writes its `job.failed` event in the same transaction.
    pub async fn requeue_expired(&self, max_attempts: i64, error: &str) -> StoreResult<u64> {
        let (changed, failed) =
            on_engine!(self, s => s.requeue_expired(max_attempts, error).await)?;
        if failed > 0 {
            self.events_written();
        }
        Ok(changed)
    }

    // --- simulations and estimates -------------------------------------------------------------

    pub async fn insert_simulation(
        &self,
        id: &str,
        body: &str,
        readings: &str,
        created_ms: i64,
    ) -> StoreResult<()> {
        self.insert_document(
            Table::Simulations,
            id,
            [Some(body), Some(readings)],
            created_ms,
        )
        .await
    }

    pub async fn simulation_body(&self, id: &str) -> StoreResult<Option<String>> {
        self.text(Field::SimulationBody, id).await
    }

    /// The compact passage of a stored simulation (JSON), what an estimate needs.
    async fn simulation_readings(&self, id: &str) -> StoreResult<Option<String>> {
        self.text(Field::SimulationReadings, id).await
    }

    pub async fn insert_estimate(
        &self,
        id: &str,
        calibration_id: &str,
        body: &str,
        created_ms: i64,
    ) -> StoreResult<()> {
        self.insert_document(
            Table::Estimates,
            id,
            [Some(calibration_id), Some(body)],
            created_ms,
        )
        .await
    }

    pub async fn estimate_body(&self, id: &str) -> StoreResult<Option<String>> {
        self.text(Field::EstimateBody, id).await
    }

    /// Up to `limit` estimate bodies after position `after`, in the order they were made.
    pub async fn list_estimates(&self, after: i64, limit: i64) -> StoreResult<Vec<BodyRow>> {
        let rows: Vec<BodyRow> = self.list_texts(Field::EstimateBody, after, limit).await?;
        Ok(rows.into_iter().map(BodyRow::coded).collect())
    }

    // --- sites ---------------------------------------------------------------------------------

    pub async fn insert_site(
        &self,
        id: &str,
        name: &str,
        body: &str,
        created_ms: i64,
    ) -> StoreResult<()> {
        self.insert_document(Table::Sites, id, [Some(name), Some(body)], created_ms)
            .await
    }

    /// A stored site's body (JSON: its document plus `id`).
    pub async fn site_body(&self, id: &str) -> StoreResult<Option<String>> {
        self.text(Field::SiteBody, id).await
    }

    /// Up to `limit` site bodies after position `after`, in the order they were posted.
    pub async fn list_sites(&self, after: i64, limit: i64) -> StoreResult<Vec<BodyRow>> {
        let rows: Vec<BodyRow> = self.list_texts(Field::SiteBody, after, limit).await?;
        Ok(rows.into_iter().map(BodyRow::coded).collect())
    }

    /// Up to `limit` succeeded calibrations that named site `site_id`, of any train type, newest
    /// first: the candidates a train weighed at the site picks from.
    pub async fn all_site_calibrations(
        &self,
        site_id: &str,
        limit: i64,
    ) -> StoreResult<Vec<SiteCalibrationRow>> {
        // The index `jobs_by_site_vehicle` (migration 0003) serves this by its first column.
        on_pool!(self, read_pool, |pool| sqlx::query_as(
            "SELECT id, request FROM jobs WHERE site_id = $1 AND status = 'succeeded' \
             AND kind = 'calibration' ORDER BY seq DESC LIMIT $2",
        )
        .bind(site_id)
        .bind(limit)
        .fetch_all(pool))
    }

    // --- trains --------------------------------------------------------------------------------

    /// Inserts a train with the events it causes (`events::NewEvent`) and the reference passages
    /// it holds (`drift::NewDriftPassage`), in one transaction.
    #[allow(clippy::too_many_arguments)]
    pub async fn insert_train(
        &self,
        id: &str,
        site_id: Option<&str>,
        body: &str,
        created_ms: i64,
        events: Vec<NewEvent>,
        passages: Vec<NewDriftPassage>,
        drift: Option<DriftCheck>,
    ) -> StoreResult<()> {
        let any = !events.is_empty() || drift.is_some();
        on_engine!(self, s => s.documents().insert_with_events(Table::Trains, id, [site_id, Some(body)], created_ms, events, passages, drift).await)?;
        if any {
            self.events_written();
        }
        Ok(())
    }

    /// A stored train estimate's body.
    pub async fn train_body(&self, id: &str) -> StoreResult<Option<String>> {
        self.text(Field::TrainBody, id).await
    }

    /// Up to `limit` train bodies stored before position `before`, newest first, that pass
    /// `filter`.
    pub async fn list_trains(
        &self,
        filter: &TrainFilter,
        before: i64,
        limit: i64,
    ) -> StoreResult<Vec<BodyRow>> {
        // `trains_by_site` (migration 0004) serves the per-site list; the primary key the rest.
        // The other filters are checked on the rows these walk, newest first.
        let mut n = 0;
        let mut next = || {
            n += 1;
            format!("${n}")
        };
        let site = if filter.site_id.is_some() {
            format!("site_id = {} AND ", next())
        } else {
            String::new()
        };
        let seq = next();
        let (extra, values) = filter.extra_terms(&mut next);
        let lim = next();
        let sql = format!(
            "SELECT seq, body FROM trains WHERE {site}seq < {seq}{extra} ORDER BY seq DESC LIMIT {lim}"
        );
        on_pool!(self, read_pool, |pool| {
            let mut q = sqlx::query_as(sqlx::AssertSqlSafe(sql.as_str()));
            if let Some(site) = &filter.site_id {
                q = q.bind(site);
            }
            q = q.bind(before);
            for v in &values {
                q = q.bind(*v);
            }
            q.bind(limit).fetch_all(pool)
        })
        .map(|rows: Vec<BodyRow>| rows.into_iter().map(BodyRow::coded).collect())
    }
}

/// Whether a `--db` URL names a PostgreSQL database.
pub fn is_postgres_url(db_url: &str) -> bool {
    let lower = db_url.trim_start().to_ascii_lowercase();
    lower.starts_with("postgres://") || lower.starts_with("postgresql://")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_a_column_its_table_writes() {
        let fields = [
            Field::VehicleDefinition,
            Field::SimulationBody,
            Field::SimulationReadings,
            Field::EstimateBody,
            Field::SiteBody,
            Field::TrainBody,
        ];
        for f in fields {
            assert!(f.table().columns().contains(&f.column()), "{f:?}");
        }
    }

    /// Each typed method reads back what its insert wrote, in the column it was given for, and
    /// lists page by position.
    #[tokio::test]
    async fn documents_read_back_by_id_and_page_in_order() {
        let store = Store::open("sqlite::memory:").await.unwrap();
        store
            .insert_vehicle("veh_a", "A", r#"{"n":1}"#, 1)
            .await
            .unwrap();
        store
            .insert_vehicle("veh_b", "B", r#"{"n":2}"#, 2)
            .await
            .unwrap();
        assert_eq!(
            store.vehicle_definition("veh_b").await.unwrap().as_deref(),
            Some(r#"{"n":2}"#)
        );
        assert_eq!(store.vehicle_definition("veh_c").await.unwrap(), None);
        let all = store.list_vehicles(0, 10).await.unwrap();
        let ids: Vec<_> = all.iter().map(|v| v.id.as_str()).collect();
        assert_eq!(ids, ["veh_a", "veh_b"]);
        let rest = store.list_vehicles(all[0].seq, 10).await.unwrap();
        assert_eq!(rest.len(), 1);
        assert_eq!(rest[0].definition, r#"{"n":2}"#);
        assert_eq!(store.list_vehicles(0, 1).await.unwrap().len(), 1);

        store
            .insert_simulation("sim_a", "the body", "the readings", 3)
            .await
            .unwrap();
        assert_eq!(
            store.simulation_body("sim_a").await.unwrap().as_deref(),
            Some("the body")
        );
        assert_eq!(
            store.simulation_readings("sim_a").await.unwrap().as_deref(),
            Some("the readings")
        );

        // An estimate names a calibration job (a foreign key).
        let job = NewJob {
            id: "cal_a",
            kind: JobKind::Calibration,
            request_hash: "h",
            request: "{}",
            vehicle_def: "{}",
            progress_total: 1,
            created_ms: 4,
        };
        assert!(store.insert_job(&job).await.unwrap());
        store
            .insert_estimate("est_a", "cal_a", "estimate one", 5)
            .await
            .unwrap();
        store
            .insert_estimate("est_b", "cal_a", "estimate two", 6)
            .await
            .unwrap();
        assert!(
            store
                .insert_estimate("est_c", "cal_none", "orphan", 7)
                .await
                .is_err()
        );
        assert_eq!(
            store.estimate_body("est_a").await.unwrap().as_deref(),
            Some("estimate one")
        );
        let bodies: Vec<_> = store
            .list_estimates(0, 10)
            .await
            .unwrap()
            .into_iter()
            .map(|r| r.body)
            .collect();
        assert_eq!(bodies, ["estimate one", "estimate two"]);

        store
            .insert_site("site_a", "A", "site one", 8)
            .await
            .unwrap();
        store
            .insert_site("site_b", "B", "site two", 9)
            .await
            .unwrap();
        assert_eq!(
            store.site_body("site_b").await.unwrap().as_deref(),
            Some("site two")
        );
        assert_eq!(store.site_body("site_c").await.unwrap(), None);
        let first = store.list_sites(0, 1).await.unwrap();
        assert_eq!(first.len(), 1);
        assert_eq!(first[0].body, "site one");
        let rest = store.list_sites(first[0].seq, 10).await.unwrap();
        let bodies: Vec<_> = rest.into_iter().map(|r| r.body).collect();
        assert_eq!(bodies, ["site two"]);
        store.close().await;
    }
}
