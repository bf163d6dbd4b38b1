//! The tests of `api`, `drift`, `queries`, `restart`, `retention`, `studies_api` and `webhooks` again, every service on
//! PostgreSQL: a test whose path starts with `pg::` runs on it (`common::pg::on_postgres`).

#[path = "../api.rs"]
mod api;
#[path = "../drift.rs"]
mod drift;
#[path = "../queries.rs"]
mod queries;
#[cfg(feature = "test-hooks")]
#[path = "../restart.rs"]
mod restart;
#[path = "../retention.rs"]
mod retention;
#[path = "../studies_api.rs"]
mod studies_api;
#[path = "../webhooks.rs"]
mod webhooks;

/// The engine is chosen by the test's path: a guard that the choice works.
#[test]
fn tests_here_run_on_postgres() {
    assert!(crate::common::pg::on_postgres());
}
