//! The physics' integration tests, one binary: the engine against closed-form and residue
//! solutions (`physics`) and against the paper's figures (`golden`).

#[path = "../common/mod.rs"]
mod common;

mod golden;
mod physics;
