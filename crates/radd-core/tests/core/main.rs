//! radd-core's integration tests: sources, rows and phases, rules, the ensemble, eval,
//! in one test binary (one link of the whole dependency tree, not one per file).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../common/mod.rs"]
mod common;

mod alert_summaries;
mod dataflash_arming;
mod dataflash_features;
mod dataflash_real;
mod dataflash_sitl;
mod dataflash_units;
mod ensemble_detectors;
mod ensemble_fixtures;
mod ensemble_robustness;
mod eval_fixtures;
mod fuzz_regressions;
mod layers;
mod live_links;
mod live_serial;
mod paper_csv;
mod phases;
mod phases_flights;
mod profiles;
mod registry;
mod rules_mining;
mod signals_flights;
mod stream_speakers;
