//! radd-tui's integration tests: the screen drawn headless, the feed, the soak, in one
//! test binary (one link of the whole dependency tree, not one per file).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../../radd-core/tests/common/mod.rs"]
mod common;

mod soak;
mod tui_feed;
mod tui_plot;
mod tui_snapshots;
