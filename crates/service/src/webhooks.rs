//! Webhook deliveries (docs/service.md "Events and webhooks"): the allow-list of hosts a webhook
//! may call, the signature, and the worker that delivers the outbox's events.
//!
//! The store writes each event with what caused it and one pending delivery per subscribed
//! webhook (`store::events`). The worker claims due deliveries under a lease (on PostgreSQL
//! `FOR UPDATE SKIP LOCKED`, so that replicas never take the same try), posts each on tokio's
//! blocking pool with a blocking client that follows no redirect, and writes the outcome under its
//! lease: delivered on a 2xx, else tried again after the next backoff until the event is
//! [`WebhookConfig::give_up`] old. A try cut short by a crash leaves its lease to expire; the
//! delivery is then tried again (at least once: the receiver may see an event id twice, never a
//! different body under one id).

use std::sync::Arc;
use std::time::Duration;

use hmac::{Hmac, KeyInit, Mac};
use sha2::Sha256;
use tokio::sync::Semaphore;
use tokio::task::JoinHandle;

use crate::clock::{now_ms, rfc3339};
use crate::ids::new_id;
use crate::store::{DeliveryOutcome, DeliveryWork, Store};

/// The hosts webhooks may call: `host` (any port) or `host:port` entries.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AllowList {
    entries: Vec<(String, Option<u16>)>,
}

/// A host as compared: lowercase, an IPv6 literal without its brackets.
fn plain_host(host: &str) -> String {
    host.trim_start_matches('[')
        .trim_end_matches(']')
        .to_ascii_lowercase()
}

impl AllowList {
    /// Parses `RAILWIM_WEBHOOK_ALLOW`'s value: comma-separated `host` or `host:port` (an IPv6
    /// literal in brackets, `[::1]:8080`); empty entries are skipped.
    pub fn parse(text: &str) -> Result<AllowList, String> {
        let mut entries = Vec::new();
        for raw in text.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let bad = || {
                format!(
                    "RAILWIM_WEBHOOK_ALLOW: {raw:?} is not a host or host:port (no scheme, no path)"
                )
            };
            if raw.contains(['/', '@', ' ', '?', '#']) {
                return Err(bad());
            }
            let (host, port) = if let Some(rest) = raw.strip_prefix('[') {
                let (h, after) = rest.split_once(']').ok_or_else(bad)?;
                match after {
                    "" => (h, None),
                    p => (h, Some(p.strip_prefix(':').ok_or_else(bad)?)),
                }
            } else {
                match raw.split_once(':') {
                    Some((h, p)) => (h, Some(p)),
                    None => (raw, None),
                }
            };
            let port = match port {
                Some(p) => Some(p.parse::<u16>().map_err(|_| bad())?),
                None => None,
            };
            if host.is_empty() {
                return Err(bad());
            }
            entries.push((plain_host(host), port));
        }
        Ok(AllowList { entries })
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    fn allows(&self, host: &str, port: u16) -> bool {
        let host = plain_host(host);
        self.entries
            .iter()
            .any(|(h, p)| *h == host && p.is_none_or(|p| p == port))
    }

    /// Checks a webhook's url: `http://` (this build's client speaks no TLS: an `https://` url is
    /// refused, saying so), no user or password, a host on this list. `Err` says why, for a 422
    /// naming `url`.
    pub fn check_url(&self, url: &str) -> Result<(), String> {
        let uri: axum::http::Uri = url
            .parse()
            .map_err(|_| format!("{url:?} is not an absolute http:// URL"))?;
        match uri.scheme_str().map(str::to_ascii_lowercase).as_deref() {
            Some("http") => {}
            Some("https") => {
                return Err(
                    "https:// is not available: this build's webhook client speaks no TLS (docs/service.md \"Events and webhooks\"); use http:// to a listed host"
                        .into(),
                );
            }
            _ => return Err(format!("{url:?} is not an absolute http:// URL")),
        }
        let authority = uri
            .authority()
            .ok_or_else(|| format!("{url:?} has no host"))?;
        if authority.as_str().contains('@') {
            return Err("must not carry a user or password".into());
        }
        let host = authority.host();
        if host.is_empty() {
            return Err(format!("{url:?} has no host"));
        }
        // What follows the host: nothing (port 80) or `:` and a port, read strictly (the URI
        // parser takes any digits, and its `port()` would read `:99999` as no port).
        let port = match authority.as_str().strip_prefix(host) {
            Some("") => 80,
            Some(p) => p
                .strip_prefix(':')
                .and_then(|p| p.parse::<u16>().ok())
                .ok_or_else(|| format!("{url:?} has no valid port"))?,
            None => return Err(format!("{url:?} has no valid host")),
        };
        if !self.allows(host, port) {
            return Err(if self.is_empty() {
                format!(
                    "host {host:?} is not allowed: RAILWIM_WEBHOOK_ALLOW lists no host, so no webhook can be made"
                )
            } else {
                format!("host {host:?} (port {port}) is not in RAILWIM_WEBHOOK_ALLOW")
            });
        }
        Ok(())
    }
}

/// How webhooks are delivered. Defaults suit production; tests shorten the backoff and the lease
/// through the environment variables of docs/service.md.
#[derive(Debug, Clone)]
pub struct WebhookConfig {
    /// `RAILWIM_WEBHOOK_ALLOW`.
    pub allow: AllowList,
    /// The wait after the 1st, 2nd, … failed try; the last one repeats.
    pub backoff: Vec<Duration>,
    /// A delivery not made this long after its event is given up (`failed`).
    pub give_up: Duration,
    /// A claimed try is presumed dead (its process died) after this long and tried again.
    pub lease: Duration,
    /// One try's time-out (connect, send, answer): 10 s, or half the lease if that is shorter,
    /// so that a try always ends before its lease does.
    pub timeout: Duration,
    /// How often the worker looks for due deliveries it was not told about (retries, other
    /// replicas' events).
    pub poll: Duration,
    /// Tries in flight at once per process.
    pub concurrency: usize,
}

/// The production backoff: about 1 s, 5 s, 30 s, 2 min, 10 min, then every 30 min.
pub const BACKOFF: [Duration; 6] = [
    Duration::from_secs(1),
    Duration::from_secs(5),
    Duration::from_secs(30),
    Duration::from_secs(120),
    Duration::from_secs(600),
    Duration::from_secs(1800),
];

impl Default for WebhookConfig {
    fn default() -> Self {
        Self {
            allow: AllowList::default(),
            backoff: BACKOFF.to_vec(),
            give_up: Duration::from_secs(24 * 3600),
            lease: Duration::from_secs(30),
            timeout: Duration::from_secs(10),
            poll: Duration::from_secs(1),
            concurrency: 8,
        }
    }
}

fn env_ms(name: &str) -> Result<Option<Duration>, String> {
    match std::env::var(name) {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<u64>()
            .map(|ms| Some(Duration::from_millis(ms)))
            .map_err(|_| format!("{name}: {v:?} is not a number of milliseconds")),
        _ => Ok(None),
    }
}

impl WebhookConfig {
    /// Defaults, with `RAILWIM_WEBHOOK_ALLOW` and the test knobs `RAILWIM_WEBHOOK_BACKOFF_MS`
    /// (comma-separated waits, the last repeating), `RAILWIM_WEBHOOK_GIVE_UP_MS` and
    /// `RAILWIM_WEBHOOK_LEASE_MS`.
    pub fn from_env() -> Result<Self, String> {
        let mut c = Self {
            allow: AllowList::parse(&std::env::var("RAILWIM_WEBHOOK_ALLOW").unwrap_or_default())?,
            ..Self::default()
        };
        if let Ok(v) = std::env::var("RAILWIM_WEBHOOK_BACKOFF_MS")
            && !v.trim().is_empty()
        {
            let waits: Result<Vec<Duration>, _> = v
                .split(',')
                .map(|w| w.trim().parse::<u64>().map(Duration::from_millis))
                .collect();
            c.backoff = waits
                .ok()
                .filter(|w| !w.is_empty())
                .ok_or_else(|| format!("RAILWIM_WEBHOOK_BACKOFF_MS: {v:?} is not a comma-separated list of milliseconds"))?;
        }
        if let Some(g) = env_ms("RAILWIM_WEBHOOK_GIVE_UP_MS")? {
            c.give_up = g;
        }
        if let Some(l) = env_ms("RAILWIM_WEBHOOK_LEASE_MS")? {
            c.lease = l.max(Duration::from_millis(200));
        }
        c.settle();
        Ok(c)
    }

    /// The derived timings: the time-out within the lease, the poll no longer than the shortest
    /// wait (a retry is not late by more than a poll).
    fn settle(&mut self) {
        self.timeout = Duration::from_secs(10).min(self.lease / 2);
        let shortest = self.backoff.iter().min().copied().unwrap_or(self.poll);
        self.poll = Duration::from_secs(1)
            .min(shortest)
            .max(Duration::from_millis(20));
    }

    /// The wait after the `tries`-th failed try (1-based).
    fn wait_after(&self, tries: i64) -> Duration {
        let i = usize::try_from(tries.max(1) - 1).unwrap_or(usize::MAX);
        self.backoff
            .get(i)
            .or(self.backoff.last())
            .copied()
            .unwrap_or(Duration::from_secs(1800))
    }
}

/// `sha256=` and the hex HMAC-SHA256 of `body` under `secret`: the `X-Railwim-Signature` header.
pub fn signature(secret: &str, body: &[u8]) -> String {
    // HMAC takes a key of any length.
    let mut mac = match Hmac::<Sha256>::new_from_slice(secret.as_bytes()) {
        Ok(m) => m,
        Err(_) => return String::new(),
    };
    mac.update(body);
    let tag = mac.finalize().into_bytes();
    let hex: String = tag.iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256={hex}")
}

/// The body of a delivery: the same bytes at every try of an event.
pub fn delivery_body(work: &DeliveryWork) -> String {
    let text = |s: &str| serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into());
    // `data` is JSON the store wrote (store::events::NewEvent): spliced as it is.
    format!(
        "{{\"id\":{},\"type\":{},\"created_at\":{},\"data\":{}}}",
        text(&work.event_id),
        text(&work.event_type),
        text(&rfc3339(work.event_created_ms)),
        work.event_data
    )
}

/// What one try answered: the status, or why there is none.
type TryResult = Result<u16, String>;

fn agent(timeout: Duration) -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        // A redirect is an answer like any other non-2xx: never followed, so a listed host cannot
        // send the delivery (and its signature) to one that is not.
        .max_redirects(0)
        // Straight to the listed host, never through a proxy from the environment.
        .proxy(None)
        .timeout_global(Some(timeout))
        .user_agent(concat!("railwim/", env!("CARGO_PKG_VERSION")))
        .build()
        .new_agent()
}

/// One try of `work` (blocking): the allow-list checked again, then the POST.
fn try_once(agent: &ureq::Agent, allow: &AllowList, work: &DeliveryWork) -> TryResult {
    allow.check_url(&work.url)?;
    let body = delivery_body(work);
    let res = agent
        .post(&work.url)
        .header("Content-Type", "application/json")
        .header("X-Railwim-Event", &work.event_type)
        .header("X-Railwim-Event-Id", &work.event_id)
        .header(
            "X-Railwim-Signature",
            signature(&work.secret, body.as_bytes()),
        )
        .send(body.as_bytes())
        .map_err(|e| match e {
            ureq::Error::Timeout(_) => "timed out".to_string(),
            other => other.to_string(),
        })?;
    Ok(res.status().as_u16())
}

/// The most tries a delivery's log keeps (the newest): 24 h of the production backoff is ~52.
const LOG_KEPT: usize = 100;

/// The outcome of a try as stored, and the delivery's next state.
fn outcome(
    cfg: &WebhookConfig,
    work: &DeliveryWork,
    result: &TryResult,
    at_ms: i64,
) -> (String, &'static str, Option<i64>) {
    let mut log: Vec<serde_json::Value> = serde_json::from_str(&work.log).unwrap_or_default();
    let mut entry = serde_json::json!({"at": rfc3339(at_ms)});
    let delivered = match result {
        Ok(code) => {
            entry["status_code"] = (*code).into();
            (200..300).contains(code)
        }
        Err(e) => {
            entry["error"] = e.as_str().into();
            false
        }
    };
    let (state, retry_in) = if delivered {
        ("delivered", None)
    } else {
        let wait = cfg.wait_after(work.tries);
        let wait_ms = i64::try_from(wait.as_millis()).unwrap_or(i64::MAX);
        let give_up_at = work
            .event_created_ms
            .saturating_add(i64::try_from(cfg.give_up.as_millis()).unwrap_or(i64::MAX));
        if at_ms.saturating_add(wait_ms) > give_up_at {
            ("failed", None)
        } else {
            entry["next_attempt_at"] = rfc3339(at_ms.saturating_add(wait_ms)).into();
            ("pending", Some(wait_ms))
        }
    };
    log.push(entry);
    if log.len() > LOG_KEPT {
        log.drain(..log.len() - LOG_KEPT);
    }
    (serde_json::Value::Array(log).to_string(), state, retry_in)
}

/// Starts the delivery worker of this process (on a tokio runtime); abort the handle to stop it
/// (a try in flight ends on the blocking pool; its lease expires and it is tried again).
pub fn start(store: Store, cfg: WebhookConfig) -> JoinHandle<()> {
    tokio::spawn(run(store, Arc::new(cfg)))
}

async fn run(store: Store, cfg: Arc<WebhookConfig>) {
    let permits = Arc::new(Semaphore::new(cfg.concurrency.max(1)));
    let agent = agent(cfg.timeout);
    let owner = new_id("hooks");
    let lease_ms = i64::try_from(cfg.lease.as_millis()).unwrap_or(i64::MAX);
    loop {
        let free = permits.available_permits();
        let claimed = if free == 0 {
            Vec::new()
        } else {
            let lease = format!("{owner}/{}", new_id("lease"));
            match store.claim_deliveries(&lease, lease_ms, free as i64).await {
                Ok(seqs) => seqs.into_iter().map(|s| (s, lease.clone())).collect(),
                Err(e) => {
                    tracing::warn!(error = %e, "webhooks: could not claim deliveries; trying again");
                    Vec::new()
                }
            }
        };
        let full = !claimed.is_empty() && claimed.len() == free;
        for (seq, lease) in claimed {
            let Ok(permit) = permits.clone().acquire_owned().await else {
                return;
            };
            let (store, cfg, agent) = (store.clone(), cfg.clone(), agent.clone());
            tokio::spawn(async move {
                deliver(&store, &cfg, &agent, seq, &lease).await;
                drop(permit);
            });
        }
        if full {
            // More may be due: claim again once a try ends.
            if let Ok(p) = permits.clone().acquire_owned().await {
                drop(p);
            }
            continue;
        }
        tokio::select! {
            _ = store.wait_for_events() => {}
            _ = tokio::time::sleep(cfg.poll) => {}
        }
    }
}

/// One claimed try: read what it needs, post, write the outcome under the lease.
async fn deliver(
    store: &Store,
    cfg: &Arc<WebhookConfig>,
    agent: &ureq::Agent,
    seq: i64,
    lease: &str,
) {
    let work = match store.delivery_work(seq).await {
        Ok(Some(w)) => w,
        // Its webhook was deleted meanwhile (and the delivery with it).
        Ok(None) => return,
        Err(e) => {
            tracing::warn!(delivery = seq, error = %e, "webhooks: could not read a claimed delivery; its lease will expire");
            return;
        }
    };
    let result = {
        let (agent, allow, work) = (agent.clone(), cfg.allow.clone(), work.clone());
        tokio::task::spawn_blocking(move || try_once(&agent, &allow, &work))
            .await
            .unwrap_or_else(|e| Err(format!("the try failed: {e}")))
    };
    let (log, state, retry_in_ms) = outcome(cfg, &work, &result, now_ms());
    let o = DeliveryOutcome {
        state,
        retry_in_ms,
        log: &log,
    };
    match store.finish_delivery(seq, lease, &o).await {
        Ok(true) => {
            if state != "delivered" {
                tracing::info!(event = %work.event_id, tries = work.tries, state, outcome = ?result, "webhook delivery not accepted");
            }
        }
        Ok(false) => {
            tracing::warn!(event = %work.event_id, "webhooks: the delivery is no longer this try's (its lease lapsed, or its webhook was deleted); the outcome is dropped")
        }
        Err(e) => {
            tracing::warn!(event = %work.event_id, error = %e, "webhooks: could not store a try's outcome; its lease will expire and it is tried again")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_allow_list_takes_hosts_and_ports() {
        let a = AllowList::parse(" hooks.example.org, 127.0.0.1:8080 ,[::1]:9000,,").unwrap();
        assert!(a.check_url("http://hooks.example.org/x").is_ok());
        assert!(a.check_url("http://HOOKS.example.org:1234/x?y=1").is_ok());
        assert!(a.check_url("http://127.0.0.1:8080/").is_ok());
        assert!(a.check_url("http://127.0.0.1:8081/").is_err());
        assert!(a.check_url("http://127.0.0.1/").is_err());
        assert!(a.check_url("http://[::1]:9000/").is_ok());
        assert!(a.check_url("http://evil.example.org/").is_err());
        assert!(a.check_url("http://u:p@hooks.example.org/").is_err());
        assert!(a.check_url("ftp://hooks.example.org/").is_err());
        assert!(a.check_url("https://hooks.example.org/").is_err());
        assert!(a.check_url("hooks.example.org").is_err());
        assert!(a.check_url("").is_err());
        assert!(a.check_url("http://hooks.example.org:99999/").is_err());
        assert!(a.check_url("http://hooks.example.org:/").is_err());
        assert!(a.check_url("http://[::1]/").is_err());
        let none = AllowList::parse("").unwrap();
        assert!(none.check_url("http://127.0.0.1:8080/").is_err());
        for bad in ["http://x", "x:port", "a/b", "[::1", ":80"] {
            assert!(AllowList::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_signature_is_rfc_4231s_hmac_sha256() {
        // RFC 4231, test case 2.
        assert_eq!(
            signature("Jefe", b"what do ya want for nothing?"),
            "sha256=5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
        );
    }

    #[test]
    fn the_backoff_repeats_its_last_wait_and_gives_up_after_a_day() {
        let cfg = WebhookConfig::default();
        let secs: Vec<u64> = (1..=8).map(|t| cfg.wait_after(t).as_secs()).collect();
        assert_eq!(secs, [1, 5, 30, 120, 600, 1800, 1800, 1800]);
        let work = |tries, created| DeliveryWork {
            seq: 1,
            tries,
            log: "[]".into(),
            url: "http://h/".into(),
            secret: "s".into(),
            event_id: "evt_1".into(),
            event_type: "job.failed".into(),
            event_data: "{}".into(),
            event_created_ms: created,
        };
        let (log, state, retry) = outcome(&cfg, &work(1, 0), &Ok(500), 1000);
        assert_eq!((state, retry), ("pending", Some(1000)));
        assert!(log.contains("\"status_code\":500"), "{log}");
        let (_, state, _) = outcome(&cfg, &work(3, 0), &Ok(204), 1000);
        assert_eq!(state, "delivered");
        let day = 24 * 3600 * 1000;
        let (log, state, retry) = outcome(&cfg, &work(40, 0), &Err("timed out".into()), day - 1000);
        assert_eq!((state, retry), ("failed", None));
        assert!(log.contains("timed out"), "{log}");
    }
}
