//! Reference vehicles and their passages (docs/service.md "Reference vehicles and drift"), the
//! store's half. A passage is written in the same transaction as the train it was weighed in (the
//! group commit of `store::group` carries it with the train's row, as it carries events), and has
//! its own row, so that deleting the train keeps it. Deleting a reference deletes its passages in
//! the same transaction.

use super::{Engine, Store, StoreResult};

/// A reference passage to write with its train.
#[derive(Debug, Clone, PartialEq)]
pub struct NewDriftPassage {
    pub site_id: String,
    pub reference_id: String,
    pub train_id: String,
    /// The vehicle's place in the train.
    pub position: i64,
    /// The train's `recorded_at`, else its stored time (ms since the epoch).
    pub at_ms: i64,
    pub estimate_n: f64,
    pub known_n: f64,
    pub uncertainty_rel: f64,
    pub residual_rel: f64,
    pub z: f64,
    pub created_ms: i64,
}

/// A stored passage, as the monitor reads it.
#[derive(Debug, Clone, PartialEq, sqlx::FromRow)]
pub struct DriftPassageRow {
    pub seq: i64,
    pub reference_id: String,
    pub train_id: String,
    pub position: i64,
    pub at_ms: i64,
    pub estimate_n: f64,
    pub known_n: f64,
    pub uncertainty_rel: f64,
    pub residual_rel: f64,
    pub z: f64,
    pub created_ms: i64,
}

impl NewDriftPassage {
    /// The row it becomes, at position `seq` (a passage not yet stored is after every stored one).
    pub fn as_row(&self, seq: i64) -> DriftPassageRow {
        DriftPassageRow {
            seq,
            reference_id: self.reference_id.clone(),
            train_id: self.train_id.clone(),
            position: self.position,
            at_ms: self.at_ms,
            estimate_n: self.estimate_n,
            known_n: self.known_n,
            uncertainty_rel: self.uncertainty_rel,
            residual_rel: self.residual_rel,
            z: self.z,
            created_ms: self.created_ms,
        }
    }
}

/// A stored reference vehicle: its body verbatim, with what a train's passages are matched by.
#[derive(Debug, Clone, PartialEq, sqlx::FromRow)]
pub struct ReferenceRow {
    pub seq: i64,
    pub id: String,
    pub vehicle: String,
    pub tag: Option<String>,
    /// The response JSON, verbatim.
    pub body: String,
}

/// A reference to store.
#[derive(Debug, Clone)]
pub struct NewReference<'a> {
    pub id: &'a str,
    pub site_id: &'a str,
    pub vehicle: &'a str,
    pub tag: Option<&'a str>,
    pub body: &'a str,
    pub created_ms: i64,
}

const INSERT_PASSAGE: &str = "INSERT INTO drift_passages (site_id, reference_id, train_id, position, \
     at_ms, estimate_n, known_n, uncertainty_rel, residual_rel, z, created_ms) \
     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)";

/// Writes `passages` on a connection of either engine (inside the transaction of their train):
/// the SQL is written once, compiled per engine.
macro_rules! passages_writer {
    ($name:ident, $conn:ty) => {
        pub(super) async fn $name(
            conn: &mut $conn,
            passages: &[NewDriftPassage],
        ) -> Result<(), sqlx::Error> {
            for p in passages {
                sqlx::query(INSERT_PASSAGE)
                    .bind(&p.site_id)
                    .bind(&p.reference_id)
                    .bind(&p.train_id)
                    .bind(p.position)
                    .bind(p.at_ms)
                    .bind(p.estimate_n)
                    .bind(p.known_n)
                    .bind(p.uncertainty_rel)
                    .bind(p.residual_rel)
                    .bind(p.z)
                    .bind(p.created_ms)
                    .execute(&mut *conn)
                    .await?;
            }
            Ok(())
        }
    };
}

passages_writer!(write_passages_sqlite, sqlx::SqliteConnection);
passages_writer!(write_passages_pg, sqlx::PgConnection);

const SITE_PASSAGES: &str = "SELECT seq, reference_id, train_id, position, at_ms, estimate_n, \
     known_n, uncertainty_rel, residual_rel, z, created_ms \
     FROM drift_passages WHERE site_id = $1 ORDER BY at_ms, seq";

/// A site's stored passages read on a connection of either engine (inside a train's
/// transaction, where [`DriftCheck`] decides on its event).
macro_rules! passages_reader {
    ($name:ident, $conn:ty) => {
        pub(super) async fn $name(
            conn: &mut $conn,
            site_id: &str,
        ) -> Result<Vec<DriftPassageRow>, sqlx::Error> {
            sqlx::query_as(SITE_PASSAGES)
                .bind(site_id)
                .fetch_all(&mut *conn)
                .await
        }
    };
}

passages_reader!(read_passages_sqlite, sqlx::SqliteConnection);
passages_reader!(read_passages_pg, sqlx::PgConnection);

/// What a train's new reference passages do to its site's monitor, decided inside the train's
/// transaction from the passages stored by then (after the trains' insert lock on PostgreSQL;
/// SQLite has one writer): the `site.drifting` event when they take the monitor to `drifting`.
/// Decided before the transaction instead, two trains of one site stored at once (one group
/// commit, or two replicas) could each miss the other's passages, and the event be lost.
pub struct DriftCheck {
    pub site_id: String,
    pub decide: DriftDecision,
}

/// From the site's stored passages, the event a train's passages cause, if any.
pub type DriftDecision = Box<dyn Fn(&[DriftPassageRow]) -> Option<super::NewEvent> + Send + Sync>;

impl std::fmt::Debug for DriftCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DriftCheck")
            .field("site_id", &self.site_id)
            .finish_non_exhaustive()
    }
}

/// The most references one site keeps (a site sees a handful of test vehicles).
pub const MAX_REFERENCES_PER_SITE: i64 = 100;

impl Store {
    pub async fn insert_reference(&self, r: &NewReference<'_>) -> StoreResult<()> {
        on_pool!(self, write_pool, |pool| async {
            sqlx::query(
                "INSERT INTO reference_vehicles (id, site_id, vehicle, tag, body, created_ms) \
                 VALUES ($1, $2, $3, $4, $5, $6)",
            )
            .bind(r.id)
            .bind(r.site_id)
            .bind(r.vehicle)
            .bind(r.tag)
            .bind(r.body)
            .bind(r.created_ms)
            .execute(pool)
            .await?;
            Ok(())
        })
    }

    /// A site's references (up to [`MAX_REFERENCES_PER_SITE`]), in the order they were made.
    pub async fn references(&self, site_id: &str) -> StoreResult<Vec<ReferenceRow>> {
        on_pool!(self, read_pool, |pool| sqlx::query_as(
            "SELECT seq, id, vehicle, tag, body FROM reference_vehicles WHERE site_id = $1 \
             ORDER BY seq LIMIT $2"
        )
        .bind(site_id)
        .bind(MAX_REFERENCES_PER_SITE)
        .fetch_all(pool))
    }

    /// Deletes a site's reference and its passages, in one transaction; whether there was one.
    pub async fn delete_reference(&self, site_id: &str, id: &str) -> StoreResult<bool> {
        let rows = on_pool!(self, write_pool, |pool| async {
            let mut tx = pool.begin().await?;
            let done = sqlx::query("DELETE FROM reference_vehicles WHERE site_id = $1 AND id = $2")
                .bind(site_id)
                .bind(id)
                .execute(&mut *tx)
                .await?;
            sqlx::query("DELETE FROM drift_passages WHERE site_id = $1 AND reference_id = $2")
                .bind(site_id)
                .bind(id)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(done.rows_affected())
        })?;
        Ok(rows > 0)
    }

    /// A site's passages of its references, in the order they were recorded (the train's
    /// `recorded_at`, then the order they were stored).
    pub async fn drift_passages(&self, site_id: &str) -> StoreResult<Vec<DriftPassageRow>> {
        // `drift_passages_by_site` (migration 0008) serves this.
        on_pool!(self, read_pool, |pool| sqlx::query_as(SITE_PASSAGES)
            .bind(site_id)
            .fetch_all(pool))
    }

    /// When the newest succeeded calibration of site `site_id` for the train type `vehicle`
    /// finished (ms since the epoch; `None`: there is none): a reference's baseline starts at it.
    pub async fn newest_site_calibration_ms(
        &self,
        site_id: &str,
        vehicle: &str,
    ) -> StoreResult<Option<i64>> {
        // `jobs_by_site_vehicle` (migration 0003) serves this.
        on_pool!(self, read_pool, |pool| sqlx::query_scalar(
            "SELECT MAX(finished_ms) FROM jobs WHERE site_id = $1 AND vehicle = $2 \
             AND status = 'succeeded' AND kind = 'calibration'"
        )
        .bind(site_id)
        .bind(vehicle)
        .fetch_one(pool))
    }
}
