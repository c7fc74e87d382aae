//! `radd train`: the five-model ensemble fitted on normal flights and saved.

use radd_core::judge::ensemble::dbscan::DbscanDetector;
use radd_core::judge::ensemble::features::parse_feature_list;
use radd_core::judge::ensemble::kmeans::KMeansDetector;
use radd_core::judge::ensemble::model::MODELS;
use radd_core::judge::ensemble::{Model, TrainConfig, VoteConfig};
use radd_core::judge::profile::LEARN_RATE_HZ;
use radd_core::text::{count, sanitize};

use super::outcome::Outcome;
use super::stream::read_flights;
use crate::cli::TrainArgs;

/// # Errors
/// A bad feature list, a log that cannot be read, training that fails, or the model file
/// cannot be written.
pub fn run(args: &TrainArgs) -> anyhow::Result<Outcome> {
    let mut cfg = TrainConfig {
        features: parse_feature_list(&args.features)
            .map_err(|e| anyhow::anyhow!("--features: {e}"))?,
        standardise: !args.raw,
        include_initialisation: args.include_initialisation,
        holdout_every: args.holdout,
        quantile: args.quantile,
        seed: args.seed,
        ..TrainConfig::default()
    };
    cfg.vote = VoteConfig {
        quorum: args.quorum,
        ..VoteConfig::default()
    };
    if let Some(w) = args.weights() {
        cfg.vote.set_weights(&MODELS, &w);
    }
    cfg.set_params::<KMeansDetector>(|p| p.k = args.k)?;
    cfg.set_params::<DbscanDetector>(|p| p.eps = args.eps)?;
    let flights = read_flights(&args.logs, LEARN_RATE_HZ, args.problems.verbose)?;
    let command: Vec<String> = std::env::args().map(|a| sanitize(&a)).collect();
    let model = Model::train(&flights, &cfg, &command.join(" "))?;
    model.save(&args.output)?;
    let p = &model.provenance;
    eprintln!(
        "radd: trained on {} of {}, thresholds from {} of {}; wrote {}",
        count(p.rows as u64, "row", "rows"),
        count(p.flights.len() as u64, "flight", "flights"),
        count(p.calibration_rows as u64, "row", "rows"),
        count(
            p.calibration_flights.len() as u64,
            "held-back flight",
            "held-back flights"
        ),
        args.output.display()
    );
    let ignored = model.ignored_features();
    if !ignored.is_empty() {
        let names: Vec<_> = ignored.iter().map(|f| f.name()).collect();
        eprintln!(
            "radd: ignored (constant in every training row): {}",
            names.join(", ")
        );
    }
    Ok(Outcome::Fine)
}
