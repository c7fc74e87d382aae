//! `radd eval`: the method measured on a manifest of labelled flights.

use std::io::{self, Write};

use radd_core::eval;
use radd_core::judge::engine::{Judge, judge_file};

use super::outcome::Outcome;
use crate::cli::{EvalArgs, EvalFormat};

/// # Errors
/// Bad window settings, a manifest that cannot be used, a flight that cannot be judged,
/// or stdout cannot be written.
pub fn run(args: &EvalArgs) -> anyhow::Result<Outcome> {
    let cfg = args.judge.engine_config(args.rate)?;
    let (manifest, base) = eval::load_manifest(&args.manifest)?;
    // The variants "each model alone" are the detectors of the model that judges.
    let models = Judge::new(&cfg)?.model_names();
    let report = eval::evaluate(
        &manifest,
        &base,
        cfg.window,
        1.0 / args.rate,
        &models,
        |path| judge_file(path, &cfg, args.rate, |p| eprintln!("radd: {p}")),
    )?;
    let mut out = io::stdout().lock();
    match args.format {
        EvalFormat::Table => write!(out, "{}", eval::render_table(&report))?,
        EvalFormat::Json => writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?,
    }
    Ok(Outcome::Fine)
}
