//! CPU time (not wall time) of scoring one row, for machines where other jobs share the
//! cores and criterion's wall-clock figures are inflated:
//! `cargo run --release --example ensemble_cpu_time`. Linux only (reads
//! /proc/thread-self/stat, 10 ms ticks, so many rows are scored).

#[path = "../benches/common/mod.rs"]
mod common;

use std::path::PathBuf;

use radd::ensemble::{Model, read_flight};
use radd::telemetry::Phase;

use common::cpu_seconds;

fn main() -> anyhow::Result<()> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/sitl");
    let rows: Vec<_> = read_flight(&dir.join("normal_04.tlog"))?
        .rows
        .into_iter()
        .filter(|r| r.phase != Phase::Initialisation)
        .collect();
    let model = Model::builtin_ref();
    let mut scorer = model.scorer();
    let n = 200_000;
    let mut flagged = 0;
    let t = cpu_seconds();
    for i in 0..n {
        flagged += usize::from(scorer.score(&rows[i % rows.len()]).anomalous);
    }
    let per_row = (cpu_seconds() - t) / n as f64 * 1e6;
    println!(
        "built-in model ({} reference rows, {} support vectors): {per_row:.2} µs CPU per airborne row ({flagged} flagged)",
        model.reference.len(),
        model.ocsvm.coef.len()
    );
    Ok(())
}
