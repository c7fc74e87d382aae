//! radd: runtime anomaly detection for ArduPilot drones.
//!
//! The flow: [`ingest`] turns files and links into events, [`telemetry`] turns events
//! into fixed-rate rows, [`phase`] tags each row with its mission phase.

pub mod decide;
pub mod engine;
pub mod ensemble;
pub mod eval;
pub mod files;
pub mod ingest;
pub mod output;
pub mod phase;
pub mod pipeline;
pub mod replay;
pub mod rules;
pub mod telemetry;
pub mod text;
pub mod tui;
pub mod watch;

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// Asks every long-running loop (follow mode, live links) to finish; set on Ctrl-C.
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
