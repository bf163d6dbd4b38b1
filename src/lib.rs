//! railwim: weigh-in-motion of railway vehicles from wayside shear measurements.
//!
//! The floors are crates (docs/architecture.md): [`model`] is the physics (pure, synchronous),
//! [`wim`] the method of Pintão et al. (2022) and beyond, [`plot`] the pictures, [`service`] the
//! async REST service. Each uses only the crates below it. This library re-exports them under one
//! name for the `railwim` binary, the integration tests, the benchmarks and the examples.

pub use railwim_model as model;
pub use railwim_plot as plot;
pub use railwim_service as service;
pub use railwim_wim as wim;
