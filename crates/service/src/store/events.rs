//! Events (the outbox) and webhooks, the store's half (docs/service.md "Events and webhooks").
//!
//! An event is written in the same transaction as what caused it: a train's row (the group commit
//! of `store::group` carries a train's events with it) or a job's final state (the engines'
//! `finish_job` and `requeue_expired`). The same transaction writes one pending delivery per
//! webhook subscribed to the event at that moment ([`FAN_OUT`]), so that an event is never lost
//! between its cause and its deliveries, and never written for a cause that rolled back. The
//! worker that delivers them is `crate::webhooks`; a delivery's state (due time, lease, the tries'
//! outcomes) is in its row, so that it survives a crash.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::{Engine, JobKind, Store, StoreResult};
use crate::ids::new_id;

/// What an event says happened
/// (docs/service.md "Events and webhooks").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
pub enum EventType {
    /// A vehicle (or one of its axles) of a stored train judged `over` the line category.
    #[serde(rename = "train.overloaded")]
    TrainOverloaded,
    /// A vehicle of a stored train judged badly loaded side to side (`over` the ratio limit).
    #[serde(rename = "train.badly_loaded")]
    TrainBadlyLoaded,
    /// A wheel flat at an alarm level (`plan` or `stop`) in a stored train.
    #[serde(rename = "wheel.flat")]
    WheelFlat,
    /// A site's drift monitor turned `drifting` (a train's reference passage tripped it).
    #[serde(rename = "site.drifting")]
    SiteDrifting,
    /// A job (a calibration or a study) ended failed.
    #[serde(rename = "job.failed")]
    JobFailed,
}

impl EventType {
    pub const ALL: [EventType; 5] = [
        EventType::TrainOverloaded,
        EventType::TrainBadlyLoaded,
        EventType::WheelFlat,
        EventType::SiteDrifting,
        EventType::JobFailed,
    ];

    /// Its name, as serialized and stored.
    pub const fn as_str(self) -> &'static str {
        match self {
            EventType::TrainOverloaded => "train.overloaded",
            EventType::TrainBadlyLoaded => "train.badly_loaded",
            EventType::WheelFlat => "wheel.flat",
            EventType::SiteDrifting => "site.drifting",
            EventType::JobFailed => "job.failed",
        }
    }

    /// Its bit in a webhook's `event_mask` (migration 0007).
    pub const fn bit(self) -> i64 {
        match self {
            EventType::TrainOverloaded => 1,
            EventType::TrainBadlyLoaded => 2,
            EventType::WheelFlat => 4,
            EventType::SiteDrifting => 8,
            EventType::JobFailed => 16,
        }
    }
}

/// An event to write with what caused it.
#[derive(Debug, Clone, PartialEq)]
pub struct NewEvent {
    pub id: String,
    pub kind: EventType,
    pub site_id: Option<String>,
    /// JSON.
    pub data: String,
    pub created_ms: i64,
}

impl NewEvent {
    /// A new event (`evt_…`) of `kind` at `created_ms`.
    pub fn new(
        kind: EventType,
        site_id: Option<&str>,
        data: &serde_json::Value,
        created_ms: i64,
    ) -> Self {
        Self {
            id: new_id("evt"),
            kind,
            site_id: site_id.map(str::to_string),
            data: data.to_string(),
            created_ms,
        }
    }
}

/// The event of a job that ended failed: its id, kind, site (if its request named one) and why.
pub(super) fn job_failed(
    id: &str,
    kind: JobKind,
    site_id: Option<&str>,
    error: Option<&str>,
    created_ms: i64,
) -> NewEvent {
    let error: serde_json::Value = error
        .and_then(|e| serde_json::from_str(e).ok())
        .unwrap_or(serde_json::Value::Null);
    let mut data = serde_json::json!({"job_id": id, "kind": kind.as_str(), "error": error});
    if let Some(site) = site_id {
        data["site_id"] = site.into();
    }
    NewEvent::new(EventType::JobFailed, site_id, &data, created_ms)
}

const INSERT_EVENT: &str =
    "INSERT INTO events (id, type, site_id, data, created_ms) VALUES ($1, $2, $3, $4, $5)";

/// One pending delivery, due at once, per webhook subscribed to the event's type (and, for a
/// webhook of one site, of that site).
const FAN_OUT: &str = "INSERT INTO webhook_deliveries (webhook_id, event_id, state, next_ms, created_ms) \
     SELECT id, $1, 'pending', $2, $2 FROM webhooks \
     WHERE (event_mask & $3) <> 0 AND (site_id IS NULL OR site_id = $4)";

/// Writes `events` and their deliveries on a connection of either engine (inside the transaction
/// of what caused them): the SQL is written once, compiled per engine.
macro_rules! events_writer {
    ($name:ident, $conn:ty) => {
        pub(super) async fn $name(
            conn: &mut $conn,
            events: &[NewEvent],
        ) -> Result<(), sqlx::Error> {
            for e in events {
                sqlx::query(INSERT_EVENT)
                    .bind(&e.id)
                    .bind(e.kind.as_str())
                    .bind(e.site_id.as_deref())
                    .bind(&e.data)
                    .bind(e.created_ms)
                    .execute(&mut *conn)
                    .await?;
                sqlx::query(FAN_OUT)
                    .bind(&e.id)
                    .bind(e.created_ms)
                    .bind(e.kind.bit())
                    .bind(e.site_id.as_deref())
                    .execute(&mut *conn)
                    .await?;
            }
            Ok(())
        }
    };
}

events_writer!(write_events_sqlite, sqlx::SqliteConnection);
events_writer!(write_events_pg, sqlx::PgConnection);

/// A webhook to store.
#[derive(Debug, Clone)]
pub struct NewWebhook<'a> {
    pub id: &'a str,
    pub url: &'a str,
    /// The subscribed types, JSON array.
    pub events: &'a str,
    pub event_mask: i64,
    pub secret: &'a str,
    pub site_id: Option<&'a str>,
    pub created_ms: i64,
}

/// A stored webhook, without its secret.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct WebhookRow {
    pub seq: i64,
    pub id: String,
    pub url: String,
    /// JSON array.
    pub events: String,
    pub site_id: Option<String>,
    pub created_ms: i64,
}

/// A delivery as listed.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct DeliveryRow {
    pub seq: i64,
    pub event_id: String,
    pub event_type: String,
    pub state: String,
    pub tries: i64,
    pub next_ms: Option<i64>,
    /// The tries' outcomes, JSON array.
    pub log: String,
    pub created_ms: i64,
}

/// What a claimed delivery's try needs: where, the key, the event, what was tried before.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct DeliveryWork {
    pub seq: i64,
    pub tries: i64,
    pub log: String,
    pub url: String,
    pub secret: String,
    pub event_id: String,
    pub event_type: String,
    pub event_data: String,
    pub event_created_ms: i64,
}

/// The outcome of one try, written if the lease is still held.
#[derive(Debug, Clone)]
pub struct DeliveryOutcome<'a> {
    /// `pending` (tried again after `retry_in_ms`), `delivered` or `failed` (given up).
    pub state: &'static str,
    pub retry_in_ms: Option<i64>,
    /// The tries' outcomes with this one, JSON array.
    pub log: &'a str,
}

impl Store {
    /// Wakes this process's delivery worker: events were committed.
    pub(super) fn events_written(&self) {
        self.outbox.notify_one();
    }

    /// Resolves when this process has committed events since the last call (the delivery worker
    /// waits on it between polls).
    pub async fn wait_for_events(&self) {
        self.outbox.notified().await;
    }

    pub async fn insert_webhook(&self, w: &NewWebhook<'_>) -> StoreResult<()> {
        on_pool!(self, write_pool, |pool| async {
            sqlx::query(
                "INSERT INTO webhooks (id, url, events, event_mask, secret, site_id, created_ms) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7)",
            )
            .bind(w.id)
            .bind(w.url)
            .bind(w.events)
            .bind(w.event_mask)
            .bind(w.secret)
            .bind(w.site_id)
            .bind(w.created_ms)
            .execute(pool)
            .await?;
            Ok(())
        })
    }

    /// Up to `limit` webhooks after position `after`, in the order they were made.
    pub async fn list_webhooks(&self, after: i64, limit: i64) -> StoreResult<Vec<WebhookRow>> {
        on_pool!(self, read_pool, |pool| sqlx::query_as(
            "SELECT seq, id, url, events, site_id, created_ms FROM webhooks WHERE seq > $1 \
             ORDER BY seq LIMIT $2"
        )
        .bind(after)
        .bind(limit)
        .fetch_all(pool))
    }

    pub async fn webhook(&self, id: &str) -> StoreResult<Option<WebhookRow>> {
        on_pool!(self, read_pool, |pool| sqlx::query_as(
            "SELECT seq, id, url, events, site_id, created_ms FROM webhooks WHERE id = $1"
        )
        .bind(id)
        .fetch_optional(pool))
    }

    /// The newest webhook's position (`None`: there is none), for a list's cursor check.
    pub async fn last_webhook_position(&self) -> StoreResult<Option<i64>> {
        on_pool!(self, read_pool, |pool| sqlx::query_scalar(
            "SELECT MAX(seq) FROM webhooks"
        )
        .fetch_one(pool))
    }

    /// Deletes a webhook and its deliveries; whether there was one.
    pub async fn delete_webhook(&self, id: &str) -> StoreResult<bool> {
        let rows = on_pool!(self, write_pool, |pool| async {
            let done = sqlx::query("DELETE FROM webhooks WHERE id = $1")
                .bind(id)
                .execute(pool)
                .await?;
            Ok(done.rows_affected())
        })?;
        Ok(rows > 0)
    }

    /// Up to `limit` deliveries of a webhook after position `after`, in the order they were made.
    pub async fn list_deliveries(
        &self,
        webhook_id: &str,
        after: i64,
        limit: i64,
    ) -> StoreResult<Vec<DeliveryRow>> {
        on_pool!(self, read_pool, |pool| sqlx::query_as(
            "SELECT d.seq, d.event_id, e.type AS event_type, d.state, d.tries, d.next_ms, d.log, \
               d.created_ms \
             FROM webhook_deliveries d JOIN events e ON e.id = d.event_id \
             WHERE d.webhook_id = $1 AND d.seq > $2 ORDER BY d.seq LIMIT $3"
        )
        .bind(webhook_id)
        .bind(after)
        .bind(limit)
        .fetch_all(pool))
    }

    /// The newest delivery's position of a webhook, for a list's cursor check.
    pub async fn last_delivery_position(&self, webhook_id: &str) -> StoreResult<Option<i64>> {
        on_pool!(self, read_pool, |pool| sqlx::query_scalar(
            "SELECT MAX(seq) FROM webhook_deliveries WHERE webhook_id = $1"
        )
        .bind(webhook_id)
        .fetch_one(pool))
    }

    /// Claims up to `limit` due deliveries no live lease holds, under `lease` for `lease_ms`
    /// (each claim counts a try); their positions. On PostgreSQL `FOR UPDATE SKIP LOCKED` and the
    /// database's clock, so that replicas claiming at once take different rows.
    pub async fn claim_deliveries(
        &self,
        lease: &str,
        lease_ms: i64,
        limit: i64,
    ) -> StoreResult<Vec<i64>> {
        on_engine!(self, s => s.claim_deliveries(lease, lease_ms, limit).await)
    }

    /// What the try of a claimed delivery needs (`None`: its webhook or event is gone).
    pub async fn delivery_work(&self, seq: i64) -> StoreResult<Option<DeliveryWork>> {
        on_pool!(self, read_pool, |pool| {
            sqlx::query_as(
            "SELECT d.seq, d.tries, d.log, w.url, w.secret, e.id AS event_id, e.type AS event_type, \
               e.data AS event_data, e.created_ms AS event_created_ms \
             FROM webhook_deliveries d JOIN webhooks w ON w.id = d.webhook_id \
               JOIN events e ON e.id = d.event_id WHERE d.seq = $1"
        )
        .bind(seq)
        .fetch_optional(pool)
        })
    }

    /// Writes a try's outcome and frees the lease, if `lease` still holds the delivery; whether
    /// it did.
    pub async fn finish_delivery(
        &self,
        seq: i64,
        lease: &str,
        outcome: &DeliveryOutcome<'_>,
    ) -> StoreResult<bool> {
        on_engine!(self, s => s.finish_delivery(seq, lease, outcome).await)
    }

    /// Deletes the events (and so their deliveries) written before `before_ms`; how many.
    pub async fn delete_events_before(&self, before_ms: i64) -> StoreResult<u64> {
        on_pool!(self, write_pool, |pool| async {
            let done = sqlx::query("DELETE FROM events WHERE created_ms < $1")
                .bind(before_ms)
                .execute(pool)
                .await?;
            Ok(done.rows_affected())
        })
    }
}
