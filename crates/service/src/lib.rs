//! The REST service (docs/architecture.md, top floor): axum routes ([`routes`], one module per
//! resource), the store ([`store`], all SQL), the calibration job queue and its workers
//! ([`jobs`]), problem+json errors and the OpenAPI document. The only async code of the workspace.
//!
//! Choices where docs/interface.md is silent (ids, paging, idempotency, cancellation, leases, limits)
//! are written down in docs/service.md.

pub mod api;
pub mod auth;
pub mod cache;
pub mod clock;
pub mod drift;
pub mod error;
pub mod extract;
pub mod http;
pub mod ids;
pub mod jobs;
pub mod openapi;
pub mod retention;
pub mod routes;
pub mod store;
pub mod webhooks;

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::Request;
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use tokio::sync::Semaphore;

use auth::Auth;
use cache::DocumentCache;
use error::ApiError;
use jobs::{Queue, QueueConfig, Workers};
use railwim_wim::band::CalibrationDocument;
use railwim_wim::estimate::PassageDocument;
use store::Store;

/// How `railwim serve` runs.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Database URL: sqlx SQLite, e.g. `sqlite://railwim.db` (created and migrated at start), or
    /// PostgreSQL, `postgres://user@host/db` (migrated at start; several replicas may share it).
    pub db_url: String,
    /// HOST:PORT to listen on.
    pub addr: String,
    /// Concurrent calibrations (default: one per core).
    pub workers: usize,
    /// Delete trains, simulations and estimates older than this many days (`None`: keep all).
    pub retain_days: Option<u32>,
}

/// A request that takes longer than this is answered 503 (its blocking work, if any, runs on).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(120);

/// What every handler shares.
#[derive(Clone)]
pub struct AppState {
    pub store: Store,
    pub queue: Arc<Queue>,
    pub workers: usize,
    pub max_body_bytes: usize,
    /// Bounds the simulations computed at once (they run inside the request).
    pub simulation_permits: Arc<Semaphore>,
    /// The rayon pool of work a client waits for (submission checks, simulations). Calibrations
    /// run on rayon's global pool; the model's parallel loops inside a request would otherwise
    /// queue behind a large calibration's work and a POST would wait for it.
    pub interactive: Arc<rayon::ThreadPool>,
    /// Parsed succeeded calibrations by id (immutable once stored), single-speed or band, for
    /// fast estimates.
    pub calibrations: Arc<DocumentCache<CalibrationDocument>>,
    /// Parsed one-vehicle simulation passages by id (immutable once stored), for fast estimates
    /// by `simulation_id`.
    pub passages: Arc<DocumentCache<PassageDocument>>,
    /// Beyond this many queued jobs (calibrations and studies), a new submission is a 429.
    pub max_queued: usize,
    /// The webhooks' allow-list and timings (`webhooks`).
    pub webhooks: Arc<webhooks::WebhookConfig>,
}

/// Default cap on queued jobs, calibrations and studies together (`RAILWIM_MAX_QUEUED`).
pub const DEFAULT_MAX_QUEUED: usize = 100;

/// Everything [`app_with_options`] can be told besides the store and the workers.
#[derive(Debug, Clone)]
pub struct Options {
    pub queue: QueueConfig,
    /// API keys; [`Auth::none`] lets every request through.
    pub auth: Auth,
    /// Cap on queued calibrations.
    pub max_queued: usize,
    /// The webhooks' allow-list and timings.
    pub webhooks: webhooks::WebhookConfig,
}

impl Options {
    /// Queue timings and the queue cap from the environment, no API keys.
    pub fn from_env_without_keys() -> Self {
        Self {
            queue: QueueConfig::from_env(),
            auth: Auth::none(),
            max_queued: env_usize("RAILWIM_MAX_QUEUED")
                .filter(|n| *n >= 1)
                .unwrap_or(DEFAULT_MAX_QUEUED),
            // `run` refuses to start on a bad value; here (tests, embedders) it allows no host.
            webhooks: webhooks::WebhookConfig::from_env().unwrap_or_else(|e| {
                tracing::warn!(error = %e, "webhooks: no host allowed");
                webhooks::WebhookConfig::default()
            }),
        }
    }
}

/// A running service's background half: the workers and the store.
pub struct ServiceHandle {
    pub store: Store,
    pub queue: Arc<Queue>,
    workers: Workers,
    /// The webhook delivery worker and the events' retention.
    background: Vec<tokio::task::JoinHandle<()>>,
}

impl ServiceHandle {
    /// Takes no new job; running ones get the grace period (see [`ServiceHandle::shutdown`]).
    pub fn begin_shutdown(&self) {
        self.workers.begin_shutdown();
    }

    /// Stops the workers (running calibrations finish within the grace period or go back to the
    /// queue) and closes the store.
    pub async fn shutdown(self) {
        // A try in flight ends on the blocking pool; its lease expires and the next start (or
        // another replica) tries it again.
        for task in &self.background {
            task.abort();
        }
        self.workers.shutdown().await;
        self.store.close().await;
    }
}

fn env_usize(name: &str) -> Option<usize> {
    std::env::var(name).ok()?.trim().parse().ok()
}

/// Opens the store at `db_url`, starts `workers` calibration workers and builds the router.
/// Integration tests drive the router in-process (`tower::ServiceExt::oneshot`).
pub async fn app(db_url: &str, workers: usize) -> Result<(Router, ServiceHandle), String> {
    app_with(db_url, workers, QueueConfig::from_env()).await
}

/// [`app`] with explicit queue timings (no API keys; the queue cap from the environment).
pub async fn app_with(
    db_url: &str,
    workers: usize,
    cfg: QueueConfig,
) -> Result<(Router, ServiceHandle), String> {
    let opts = Options {
        queue: cfg,
        ..Options::from_env_without_keys()
    };
    app_with_options(db_url, workers, opts).await
}

/// [`app`] with everything explicit: queue timings, API keys, the queue cap.
pub async fn app_with_options(
    db_url: &str,
    workers: usize,
    opts: Options,
) -> Result<(Router, ServiceHandle), String> {
    let Options {
        queue: cfg,
        auth,
        max_queued,
        webhooks: hooks,
    } = opts;
    let workers = workers.max(1);
    let store = Store::open(db_url).await?;
    let queue = Queue::new(store.clone(), cfg);
    let running = Workers::start(queue.clone(), workers)
        .await
        .map_err(|e| format!("starting the workers: {e}"))?;
    let state = AppState {
        store: store.clone(),
        queue: queue.clone(),
        workers,
        max_body_bytes: env_usize("RAILWIM_MAX_BODY_BYTES")
            .unwrap_or(extract::DEFAULT_MAX_BODY_BYTES),
        simulation_permits: Arc::new(Semaphore::new(cores())),
        interactive: Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(cores())
                .thread_name(|i| format!("railwim-interactive-{i}"))
                .build()
                .map_err(|e| format!("rayon pool: {e}"))?,
        ),
        calibrations: Arc::default(),
        passages: Arc::default(),
        max_queued: max_queued.max(1),
        webhooks: Arc::new(hooks.clone()),
    };
    let background = vec![
        webhooks::start(store.clone(), hooks),
        tokio::spawn(retention::run_events(store.clone())),
    ];
    Ok((
        router(state, Arc::new(auth)),
        ServiceHandle {
            store,
            queue,
            workers: running,
            background,
        },
    ))
}

fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2)
}

async fn timeout(req: Request, next: Next) -> Response {
    match tokio::time::timeout(REQUEST_TIMEOUT, next.run(req)).await {
        Ok(res) => res,
        Err(_) => ApiError::timeout().into_response(),
    }
}

fn router(state: AppState, auth: Arc<Auth>) -> Router {
    use axum::routing::{get as g, post};
    use routes::{
        calibrations, catalogue, estimates, health, references, simulations, sites, studies,
        trains, webhooks,
    };
    let api = Router::new()
        .route("/health", g(health::health))
        .route("/v1/track-classes", g(catalogue::track_classes))
        .route(
            "/v1/vehicles",
            g(catalogue::list_vehicles).post(catalogue::create_vehicle),
        )
        .route("/v1/vehicles/{id}", g(catalogue::get_vehicle))
        .route(
            "/v1/calibrations",
            g(calibrations::list_calibrations).post(calibrations::create_calibration),
        )
        .route(
            "/v1/calibrations/{id}",
            g(calibrations::get_calibration).delete(calibrations::cancel_calibration),
        )
        .route(
            "/v1/calibrations/{id}/histogram.svg",
            g(calibrations::calibration_histogram),
        )
        .route("/v1/simulations", post(simulations::create_simulation))
        .route(
            "/v1/simulations/{id}",
            g(simulations::get_simulation).delete(simulations::delete_simulation),
        )
        .route(
            "/v1/simulations/{id}/signals.svg",
            g(simulations::simulation_signals),
        )
        .route(
            "/v1/estimates",
            g(estimates::list_estimates).post(estimates::create_estimate),
        )
        .route(
            "/v1/estimates/{id}",
            g(estimates::get_estimate).delete(estimates::delete_estimate),
        )
        .route(
            "/v1/estimates/{id}/intervals.svg",
            g(estimates::estimate_intervals),
        )
        .route("/v1/sites", g(sites::list_sites).post(sites::create_site))
        .route("/v1/sites/{id}", g(sites::get_site))
        .route(
            "/v1/sites/{id}/references",
            g(references::list_references).post(references::create_reference),
        )
        .route(
            "/v1/sites/{id}/references/{ref_id}",
            axum::routing::delete(references::delete_reference),
        )
        .route("/v1/sites/{id}/drift", g(references::get_drift))
        .route(
            "/v1/trains",
            g(trains::list_trains).post(trains::create_train),
        )
        .route("/v1/trains/export.csv", g(trains::export_trains))
        .route(
            "/v1/trains/{id}",
            g(trains::get_train).delete(trains::delete_train),
        )
        .route("/v1/trains/{id}/intervals.svg", g(trains::train_intervals))
        .route(
            "/v1/studies",
            g(studies::list_studies).post(studies::create_study),
        )
        .route(
            "/v1/studies/{id}",
            g(studies::get_study).delete(studies::cancel_study),
        )
        .route("/v1/studies/{id}/plot.svg", g(studies::study_plot))
        .route(
            "/v1/webhooks",
            g(webhooks::list_webhooks).post(webhooks::create_webhook),
        )
        .route(
            "/v1/webhooks/{id}",
            axum::routing::delete(webhooks::delete_webhook),
        )
        .route("/v1/webhooks/{id}/deliveries", g(webhooks::list_deliveries))
        .route("/openapi.json", get(openapi_handler))
        .fallback(|req: Request| async move { ApiError::route_not_found(req.uri().path()) })
        .method_not_allowed_fallback(|| async { ApiError::method_not_allowed() })
        .layer(middleware::from_fn_with_state(
            state.clone(),
            extract::content_length_guard,
        ))
        // Outside the body guard: an unauthenticated client learns nothing but 401.
        .layer(middleware::from_fn_with_state(
            auth.clone(),
            auth::require_key,
        ))
        .layer(middleware::from_fn(error::problem_safety_net))
        .layer(middleware::from_fn(timeout))
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .with_state(state);
    // Swagger UI from the vendored bundle: /docs works with no network. It reads /openapi.json,
    // served above from the same document as `railwim openapi`.
    let docs: Router = utoipa_swagger_ui::SwaggerUi::new("/docs")
        .config(utoipa_swagger_ui::Config::from("/openapi.json"))
        .into();
    // The dashboard at `/` (docs/dashboard.md): static files holding no data, open like /docs;
    // the page sends the operator's key with every API call it makes.
    let all = api
        .merge(docs)
        .merge(routes::dashboard::router())
        // docs/service.md, "Hardening: hosts, headers, time-outs": every route, the open ones
        // too, checks the head's limits, then (without keys) the host it is asked for; every
        // answer, these refusals included, gets the security headers.
        .layer(middleware::from_fn(http::head_limits));
    let all = if auth.is_enabled() {
        all
    } else {
        all.layer(middleware::from_fn(http::loopback_hosts_only))
    };
    all.layer(middleware::from_fn(http::security_headers))
}

async fn openapi_handler() -> Response {
    static DOC: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    let mut res = DOC.get_or_init(openapi_json).clone().into_response();
    res.headers_mut().insert(
        axum::http::header::CONTENT_TYPE,
        axum::http::HeaderValue::from_static("application/json"),
    );
    res
}

/// Resolves on SIGTERM (a container's stop; as PID 1 nothing else would handle it) or ctrl-c.
async fn shutdown_signal() {
    let ctrl_c = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = term => {}
    }
}

/// Runs the service until SIGTERM or ctrl-c (blocking; builds its own tokio runtime).
pub fn run(config: ServeConfig) -> Result<(), String> {
    // A subscriber may already be installed by the caller; then theirs is used.
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
                tracing_subscriber::EnvFilter::new("info,sqlx=warn,tower_http=warn")
            }),
        )
        .try_init();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("railwim")
        .build()
        .map_err(|e| format!("tokio runtime: {e}"))?;
    let auth = Auth::from_env()?;
    let timeouts = http::Timeouts::from_env()?;
    let hooks = webhooks::WebhookConfig::from_env()?;
    rt.block_on(async move {
        // Refuse an open server on a network before touching the store.
        let addrs: Vec<std::net::SocketAddr> = tokio::net::lookup_host(&config.addr)
            .await
            .map_err(|e| format!("--addr {}: {e}", config.addr))?
            .collect();
        if !auth.is_enabled() && addrs.iter().any(|a| !a.ip().is_loopback()) {
            return Err(format!(
                "--addr {}: refusing to listen beyond loopback without API keys; set RAILWIM_API_KEYS or RAILWIM_API_KEYS_FILE (docs/service.md), or listen on 127.0.0.1",
                config.addr
            ));
        }
        let keys = auth.len();
        let allowed = !hooks.allow.is_empty();
        let opts = Options {
            auth,
            webhooks: hooks,
            ..Options::from_env_without_keys()
        };
        if !allowed {
            tracing::info!("RAILWIM_WEBHOOK_ALLOW lists no host: no webhook can be made");
        }
        let (router, handle) = app_with_options(&config.db_url, config.workers, opts).await?;
        let listener = tokio::net::TcpListener::bind(&addrs[..])
            .await
            .map_err(|e| format!("--addr {}: {e}", config.addr))?;
        let local = listener.local_addr().map_err(|e| e.to_string())?;
        if keys == 0 {
            tracing::warn!(addr = %local, "no API keys configured: serving unauthenticated, on loopback only");
        } else {
            tracing::info!(keys, "API keys required (read for GET, write for POST and DELETE)");
        }
        // A PostgreSQL URL may hold a password: the log names the engine only.
        let db = if store::is_postgres_url(&config.db_url) {
            "postgres://…"
        } else {
            config.db_url.as_str()
        };
        tracing::info!(
            addr = %local,
            db,
            workers = config.workers,
            header_timeout_ms = timeouts.header.as_millis() as u64,
            body_timeout_ms = timeouts.body.as_millis() as u64,
            idle_timeout_ms = timeouts.idle.as_millis() as u64,
            "railwim serving"
        );
        let retention = config.retain_days.map(|days| {
            tracing::info!(retain_days = days, "retention: trains, simulations and estimates older than this are deleted, hourly");
            tokio::spawn(retention::run(handle.store.clone(), days))
        });
        let stopper = handle.workers.stopper();
        http::serve(listener, router, timeouts, async move {
            shutdown_signal().await;
            tracing::info!(
                "shutting down: no new connections; running calibrations finish or are re-queued"
            );
            // Workers stop claiming at once, while open requests drain.
            let _ = stopper.send(true);
        })
        .await;
        if let Some(r) = retention {
            r.abort();
        }
        handle.shutdown().await;
        tracing::info!("stopped");
        Ok(())
    })
}

/// The OpenAPI 3.1 document, pretty-printed (identical to the committed openapi/openapi.json).
pub fn openapi_json() -> String {
    openapi::json()
}
