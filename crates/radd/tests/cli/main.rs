//! The radd binary's tests: every subcommand run as a user runs it, with real files,
//! links and peers, in one test binary (one link of the whole dependency tree, not one
//! per file).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../../radd-core/tests/common/mod.rs"]
mod common;

mod check_live;
mod clocks;
mod dataflash_bad;
mod docs;
mod ensemble_cli;
mod fleet_example;
mod golden;
mod hangup;
mod holes;
mod ingest_bad_input;
mod junk_links;
mod live_tcp;
mod many_logs;
mod pipes;
mod profiles;
mod real_quad;
mod reconnect;
mod replay_dataflash;
mod report_html;
mod rules_check;
mod rules_latency_flight;
mod severity;
mod silence;
mod support;
mod tui_slider;
mod tui_tmux;
mod untrusted_text;
mod vehicle_lines;
mod watch_config;
mod watch_live;

/// The binary under test, run from the repository's root so the paths it is given are
/// the ones a user types there.
fn radd() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_radd"));
    c.current_dir(common::root());
    c
}
