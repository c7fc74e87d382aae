//! `radd eval`: the method measured on a manifest of labelled flights.

use std::io::{self, Write};

use radd_core::eval;
use radd_core::judge::engine::judge_file;
use radd_core::source::input::display_name;
use radd_core::source::{OpenOptions, open_file};

use super::outcome::Outcome;
use super::stream::rate_for;
use crate::cli::{EvalArgs, EvalFormat};

/// # Errors
/// Bad window settings, a manifest that cannot be used (or mixes CSV rows with logs radd
/// makes rows of), a flight that cannot be judged, or stdout cannot be written.
pub fn run(args: &EvalArgs) -> anyhow::Result<Outcome> {
    let (manifest, base) = eval::load_manifest(&args.manifest)?;
    let judge = args.judge.judge()?;
    let rate = rate_for(args.rate, Some(&judge));
    // One window for every flight, so its rows must be of one length: a CSV's own rows
    // (one a second) or the rows radd makes at `rate`.
    let mut own = None;
    for entry in &manifest.flights {
        let path = base.join(&entry.file);
        let this = open_file(&path, &OpenOptions::default())?.own_rows_per_second();
        match own {
            None => own = Some(this),
            Some(first) if first != this => anyhow::bail!(
                "{}: {}: the manifest mixes CSV files (rows of their own) with logs radd makes rows of; evaluate them in separate manifests",
                display_name(&args.manifest),
                display_name(&entry.file)
            ),
            Some(_) => {}
        }
    }
    let row_rate = own.flatten().unwrap_or(rate);
    let cfg = args
        .judge
        .engine_config(row_rate, judge.model_rows_per_second())?;
    // The variants "each model alone" are the detectors of the model that judges.
    let models = judge.model_names();
    let report = eval::evaluate(
        &manifest,
        &base,
        cfg.window,
        1.0 / row_rate,
        &models,
        |path| judge_file(path, &cfg, rate, |p| eprintln!("radd: {p}")),
    )?;
    let mut out = io::stdout().lock();
    match args.format {
        EvalFormat::Table => write!(out, "{}", eval::render_table(&report))?,
        EvalFormat::Json => writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?,
    }
    Ok(Outcome::Fine)
}
