//! The tests of `tests/queries.rs` (strict queries, media types, filters and cursors, duplicate
//! keys, checked references, budgets) again, every service on PostgreSQL: a test binary whose
//! name ends in `_pg` starts each `Svc` on a fresh database of a throw-away cluster
//! (tests/common/pg.rs). Without PostgreSQL installed it prints a loud SKIP, unless
//! `RAILWIM_REQUIRE_POSTGRES=1`.

#[path = "queries.rs"]
mod queries;
