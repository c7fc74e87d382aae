//! `radd score`: every row's ensemble verdict, as JSON lines.

use std::io::{self, BufWriter};
use std::sync::Arc;

use radd_core::StopToken;
use radd_core::judge::ensemble::{Model, Scorer};
use radd_core::judge::profile::Profile;
use radd_core::stream::for_each_row;

use super::outcome::{Outcome, judged};
use super::stream::{DEFAULT_GIVE_UP, Say, is_live, open_stream, report_note, summary};
use crate::cli::ScoreArgs;
use crate::report::json;

/// # Errors
/// The model or the source cannot be opened, or stdout cannot be written.
pub fn run(args: &ScoreArgs, stop: &StopToken) -> anyhow::Result<Outcome> {
    let model = match (&args.model, &args.profile) {
        (Some(path), _) => Arc::new(Model::load(path)?),
        (None, Some(path)) => Arc::clone(&Profile::load(path)?.model),
        (None, None) => {
            eprintln!(
                "radd: score needs an ensemble: --model FILE (from `radd train`) or --profile FILE (from `radd learn`)"
            );
            return Ok(Outcome::Failed);
        }
    };
    let rate = args.src.rate.unwrap_or_else(|| model.rows_per_second());
    let mut scorer = Scorer::new(model);
    let mut stream = open_stream(&args.src, rate, stop, Some(DEFAULT_GIVE_UP))?;
    let live = is_live(&args.src);
    let mut out = json::JsonlOut::new(BufWriter::new(io::stdout().lock()));
    let mut alerts = 0u64;
    let mut say = Say::stderr(args.src.problems.verbose);
    for_each_row(
        &mut stream,
        stop,
        |row| {
            let v = scorer.score(&row);
            alerts += u64::from(v.anomalous);
            out.write(&json::verdict_json(&row, &v)?)?;
            if live {
                out.flush()?;
            }
            Ok::<(), anyhow::Error>(())
        },
        |note| {
            report_note(&note, &mut say);
            Ok(())
        },
    )?;
    out.flush()?;
    summary(&stream, &mut say);
    eprintln!(
        "radd: {alerts} of {} rows anomalous by the ensemble",
        stream.rows()
    );
    Ok(judged(stream.rows(), alerts > 0))
}
