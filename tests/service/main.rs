//! The two faces' integration tests, one binary: the REST service in process and as the real
//! binary (restarts, replicas), the command line, the pictures and the dashboard's routes.
//!
//! The tests of [`api`], [`drift`], [`queries`], [`restart`], [`retention`], [`studies_api`] and [`webhooks`] run twice: here on SQLite,
//! and again in [`pg`] on a fresh database of a throw-away PostgreSQL cluster
//! (tests/common/pg.rs). Where PostgreSQL is not installed, each test of [`pg`] says SKIPPED and
//! passes, unless `RAILWIM_REQUIRE_POSTGRES=1` (CI sets it), which makes that a failure.

#![allow(
    clippy::duplicate_mod,
    reason = "pg/ includes four of these modules again, to run the same tests on PostgreSQL"
)]

#[path = "../common/mod.rs"]
mod common;

mod api;
mod auth;
mod bands_api;
mod cli;
mod dashboard;
mod drift;
mod faults;
mod flats_api;
mod hardening;
mod plots;
mod queries;
mod rails_api;
mod replicas;
#[cfg(feature = "test-hooks")]
mod restart;
mod retention;
mod sites;
mod spread_sites;
mod studies_api;
mod trains_api;
mod webhooks;

mod pg;

#[test]
fn tests_outside_pg_run_on_sqlite() {
    assert!(!common::pg::on_postgres());
}
