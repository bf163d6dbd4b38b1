//! `railwim serve`: the REST service (docs/interface.md).

use railwim::service::http::{
    DEFAULT_BODY_TIMEOUT_MS, DEFAULT_HEADER_TIMEOUT_MS, DEFAULT_IDLE_TIMEOUT_MS, MAX_HEADER_BYTES,
    MAX_HEADERS, MAX_URI_BYTES,
};
use railwim::service::jobs::{QueueConfig, budget};
use railwim::service::retention::MAX_RETAIN_DAYS;
use railwim::service::{
    DEFAULT_MAX_QUEUED, ServeConfig, extract::DEFAULT_MAX_BODY_BYTES, run as serve,
};

use super::Failure;

/// The most calibration workers one service runs.
pub const MAX_WORKERS: usize = 64;

/// Runs the REST service until interrupted.
#[derive(clap::Args)]
#[command(after_help = environment_help())]
pub struct Args {
    /// Database URL: sqlite://FILE (created and migrated at start) or postgres://USER@HOST/DB
    /// (migrated at start; replicas may share it)
    #[arg(long, value_name = "URL", default_value = "sqlite://railwim.db")]
    db: String,
    /// Address to listen on
    #[arg(long, value_name = "HOST:PORT", default_value = "127.0.0.1:8080")]
    addr: String,
    /// Concurrent calibration workers, 1 to 64 [default: one per core]
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    workers: Option<usize>,
    /// Delete trains, simulations and estimates stored more than N days ago (1 to 36500), at
    /// start and hourly, and give the space back [default: keep everything]
    #[arg(long = "retain-days", value_name = "N", allow_hyphen_values = true)]
    retain_days: Option<i64>,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let workers = match a.workers {
        None => std::thread::available_parallelism().map_or(1, |n| n.get().min(MAX_WORKERS)),
        Some(n) if (1..=MAX_WORKERS).contains(&n) => n,
        Some(n) => {
            return Err(Failure(format!(
                "workers: must be 1 to {MAX_WORKERS} (got {n})"
            )));
        }
    };
    let retain_days = match a.retain_days {
        None => None,
        Some(d) if (1..=i64::from(MAX_RETAIN_DAYS)).contains(&d) => u32::try_from(d).ok(),
        Some(d) => {
            return Err(Failure(format!(
                "retain_days: must be 1 to {MAX_RETAIN_DAYS} days (got {d})"
            )));
        }
    };
    serve(ServeConfig {
        db_url: a.db,
        addr: a.addr,
        workers,
        retain_days,
    })
    .map_err(Failure)
}

/// What `serve --help` says after the flags: who may call, the limits and every variable the
/// server reads (docs/service.md, "Access", "Environment", "Hardening: hosts, headers,
/// time-outs").
fn environment_help() -> String {
    let q = QueueConfig::default();
    format!(
        "\
Access:
  With API keys (RAILWIM_API_KEYS and/or RAILWIM_API_KEYS_FILE) every route but /health,
  /openapi.json, /docs and the dashboard at / needs a key: `Authorization: Bearer KEY` or
  `X-API-Key: KEY`; a read key for GET, a write key for POST and DELETE.
  Without keys the server is open, so it serves loopback only: --addr must resolve to loopback
  addresses (127.0.0.1, ::1, localhost), and a request naming any other host in its Host header
  is answered 421.

Limits:
  Request target {MAX_URI_BYTES} bytes (414), {MAX_HEADERS} header fields and {MAX_HEADER_BYTES} bytes of them (431),
  body RAILWIM_MAX_BODY_BYTES (413), 120 s per request (503).

Environment:
  RAILWIM_API_KEYS           comma-separated `scope:KEY` or `scope:sha256:HEX` (scope read or write);
                             a key in clear has at least 16 characters
  RAILWIM_API_KEYS_FILE      a file of `scope KEY` or `scope sha256:HEX` lines (# comments)
  RAILWIM_HEADER_TIMEOUT_MS  a request's head, from its first byte to its end, then 408 and
                             close [default: {DEFAULT_HEADER_TIMEOUT_MS}]
  RAILWIM_BODY_TIMEOUT_MS    a request's body, from the end of its head to its end, then 408 and
                             close [default: {DEFAULT_BODY_TIMEOUT_MS}]
  RAILWIM_IDLE_TIMEOUT_MS    an open connection waiting for a request, to the end of its head,
                             then closed [default: {DEFAULT_IDLE_TIMEOUT_MS}]
                             (the time-outs take 100 to 3600000 ms)
  RAILWIM_MAX_BODY_BYTES     request body limit [default: {DEFAULT_MAX_BODY_BYTES}]
  RAILWIM_MAX_QUEUED         queued jobs (calibrations and studies) beyond which a submission is
                             a 429 [default: {DEFAULT_MAX_QUEUED}]
  RAILWIM_MAX_PAGE_BYTES     the most bytes a list's page holds [default: {page}]
  RAILWIM_MAX_CALIBRATION_WORK
                             a calibration's budget, profiles × speeds [default: {cal_work}]
  RAILWIM_MAX_LAYOUT_WORK    a layout study's budget, (profiles + trials) × layouts × speeds
                             × gaps [default: {layout_work}]
  RAILWIM_MAX_DOCUMENT_BYTES the most bytes a stored document may be predicted to take
                             [default: {doc}]
  RAILWIM_LEASE_MS           a running job's lease (replicas take over a lapsed one)
                             [default: {lease}]
  RAILWIM_SHUTDOWN_GRACE_MS  after SIGTERM, how long running jobs may finish before they are
                             re-queued [default: {grace}]
  RAILWIM_WEBHOOK_ALLOW      comma-separated `host` or `host:port` a webhook's url may name
                             [default: none, so no webhook can be made]
  RAILWIM_WEBHOOK_BACKOFF_MS, RAILWIM_WEBHOOK_GIVE_UP_MS, RAILWIM_WEBHOOK_LEASE_MS
                             the webhook deliveries' retry waits (comma-separated, the last
                             repeating), give-up age and lease; for tests [defaults: 1 s, 5 s,
                             30 s, 2 min, 10 min, then 30 min; 24 h; 30 s]
  RUST_LOG                   log filter, to stderr [default: info,sqlx=warn,tower_http=warn]
  RAILWIM_TEST_PROFILE_DELAY_MS, RAILWIM_TEST_PANIC_SEED
                             tests only, read only by a build with --features test-hooks",
        lease = q.lease.as_millis(),
        page = railwim::service::routes::MAX_PAGE_BYTES,
        cal_work = budget::CALIBRATION_WORK.default,
        layout_work = budget::LAYOUT_WORK.default,
        doc = budget::MAX_DOCUMENT_BYTES,
        grace = q.shutdown_grace.as_millis(),
    )
}
