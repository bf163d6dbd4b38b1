//! The REST service (DESIGN.md, top floor): axum routes, the SQLite job queue, problem+json
//! errors and the OpenAPI document. The only async code of the crate.

/// How `railwim serve` runs.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// sqlx SQLite URL, e.g. `sqlite://railwim.db` (created and migrated at start).
    pub db_url: String,
    /// HOST:PORT to listen on.
    pub addr: String,
    /// Concurrent calibrations (default: one per core).
    pub workers: usize,
}

/// Runs the service until SIGTERM or ctrl-c (blocking; builds its own tokio runtime).
pub fn run(_config: ServeConfig) -> Result<(), String> {
    Err("the service is being built".into())
}

/// The OpenAPI 3.1 document, pretty-printed (identical to the committed openapi/openapi.json).
pub fn openapi_json() -> String {
    "{}".into()
}
