//! The SQLite store: opening (WAL, busy timeout, migrations), ids and clocks.

use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use sha2::{Digest, Sha256};
use sqlx::SqlitePool;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};

/// How long a connection waits for another writer before giving up. Writes are short (one row),
/// so a wait this long means something is wrong rather than busy.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// How often the WAL is checkpointed and truncated (besides SQLite's automatic checkpoints).
pub const CHECKPOINT_EVERY: Duration = Duration::from_secs(10);

/// Opens (creating if missing) and migrates the database at a sqlx SQLite URL.
pub async fn open(db_url: &str) -> Result<SqlitePool, String> {
    let opts = SqliteConnectOptions::from_str(db_url)
        .map_err(|e| format!("--db {db_url}: {e}"))?
        .create_if_missing(true)
        // WAL: readers (GETs) never wait for the writer (a worker's heartbeat), and a commit
        // survives a SIGKILL of the process.
        .journal_mode(SqliteJournalMode::Wal)
        // NORMAL in WAL mode is durable against a process crash (only a power cut can lose the
        // last commits), at a fraction of FULL's fsyncs.
        .synchronous(SqliteSynchronous::Normal)
        .busy_timeout(BUSY_TIMEOUT)
        // After a checkpoint, SQLite truncates a WAL larger than this (64 MiB).
        .pragma("journal_size_limit", "67108864")
        .foreign_keys(true);
    // An in-memory database is private to its connection: one connection, kept open, or each
    // pooled connection would see an empty database of its own.
    let memory = db_url.contains(":memory:") || db_url.contains("mode=memory");
    let pool = SqlitePoolOptions::new()
        .max_connections(if memory { 1 } else { 8 })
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
        .connect_with(opts)
        .await
        .map_err(|e| format!("--db {db_url}: {e}"))?;
    sqlx::migrate!("./migrations")
        .run(&pool)
        .await
        .map_err(|e| format!("--db {db_url}: migration failed: {e}"))?;
    Ok(pool)
}

pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

static ID_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A new opaque id: `prefix_` + 20 hex digits of SHA-256 over (time, process, counter). Unique
/// without coordination; random-looking so that ids do not reveal counts or invite guessing
/// neighbours.
pub fn new_id(prefix: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let mut h = Sha256::new();
    h.update(nanos.to_le_bytes());
    h.update(std::process::id().to_le_bytes());
    h.update(ID_COUNTER.fetch_add(1, Ordering::Relaxed).to_le_bytes());
    h.update(prefix.as_bytes());
    format!("{prefix}_{}", &hex(&h.finalize())[..20])
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Unix milliseconds as RFC 3339 UTC (`2026-12-14T03:00:00.000Z`), without a date crate: civil
/// from days (H. Hinnant's algorithm).
pub fn rfc3339(ms: i64) -> String {
    let secs = ms.div_euclid(1000);
    let milli = ms.rem_euclid(1000);
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{milli:03}Z",
        sod / 3600,
        (sod / 60) % 60,
        sod % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_known_instants() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(rfc3339(951_782_400_123), "2000-02-29T00:00:00.123Z");
        assert_eq!(rfc3339(1_797_217_200_000), "2026-12-14T03:00:00.000Z");
    }

    #[test]
    fn ids_are_distinct() {
        let a = new_id("cal");
        let b = new_id("cal");
        assert_ne!(a, b);
        assert_eq!(a.len(), 24);
        assert!(a.starts_with("cal_"));
    }
}
