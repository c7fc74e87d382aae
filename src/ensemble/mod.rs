//! The five-model ensemble (issue 9): k-means, DBSCAN, OPTICS, LOF and a one-class SVM,
//! each fitted on rows of normal flights and judging every new row on its own against
//! the trained model (novelty detection), then a weighted vote.
//!
//! ```no_run
//! # use radd::ensemble::Model;
//! # fn rows() -> Vec<radd::telemetry::Row> { Vec::new() }
//! let model = Model::builtin();
//! let mut scorer = model.scorer();
//! for row in rows() {
//!     let verdict = scorer.score(&row);
//!     println!("{}", verdict.explain());
//! }
//! ```

pub mod dbscan;
pub mod detector;
pub mod eval;
pub mod features;
pub mod kmeans;
pub mod lof;
pub mod model;
pub mod ocsvm;
pub mod optics;
pub mod scaler;
pub mod vote;

use std::path::Path;

pub use detector::Detector;
pub use features::{EXTENDED, Feature, PAPER};
pub use model::{Flight, Model, ModelError, Scorer, TrainConfig, TrainError};
pub use vote::{Verdict, Vote, VoteConfig};

use crate::ingest::{self, OpenOptions};
use crate::pipeline::{Item, RowStream};
use crate::telemetry::AssemblerConfig;

/// Reads a log into rows (1 Hz), through the same reader every command uses. Problems in
/// the input are counted, not fatal; a log with no rows is an error.
pub fn read_flight(path: &Path) -> anyhow::Result<Flight> {
    let source = ingest::open(&path.to_string_lossy(), &OpenOptions::default())?;
    let mut stream = RowStream::new(source, AssemblerConfig { rate_hz: 1.0 });
    let mut rows = Vec::new();
    for item in stream.by_ref() {
        if let Item::Row(r) = item {
            rows.push(*r);
        }
    }
    if rows.is_empty() {
        anyhow::bail!("{}: no rows", path.display());
    }
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    Ok(Flight { name, rows })
}
