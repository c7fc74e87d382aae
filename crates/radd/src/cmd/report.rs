//! `radd report`: judge a log as `radd check` does and write one self-contained HTML
//! file with the flight, its alerts and the signals behind each.

use anyhow::Context;
use radd_core::StopToken;
use radd_core::judge::window::Change;
use radd_core::vehicle::Vehicle;

use super::outcome::{Outcome, judged};
use super::stream::{DEFAULT_GIVE_UP, Judgement, Say, judge_stream, open_judged, summary};
use crate::cli::ReportArgs;
use crate::report::html::{self, Report};

/// # Errors
/// The engine or the source cannot be opened, or the report cannot be written.
pub fn run(args: &ReportArgs, stop: &StopToken) -> anyhow::Result<Outcome> {
    let (mut engine, mut stream) =
        open_judged(&args.src, &args.judge, stop, Some(DEFAULT_GIVE_UP))?;
    let mut rows = Vec::new();
    let mut alerts = Vec::new();
    let mut say = Say::stderr(args.src.problems.verbose);
    judge_stream(&mut stream, &mut engine, stop, &mut say, |j| {
        let change = match j {
            Judgement::Row(judged, change) => {
                rows.push(judged);
                change
            }
            Judgement::Alert(change, _) => Some(change),
        };
        if let Some(Change::Cleared(a)) = change {
            alerts.push(a);
        }
        Ok(())
    })?;
    alerts.extend(engine.finish());
    alerts.sort_by(|a, b| a.onset.total_cmp(&b.onset));
    summary(&stream, &mut say);
    if rows.is_empty() {
        anyhow::bail!(
            "{}: no rows could be read; no report written",
            stream.describe()
        );
    }
    let source = stream.describe();
    let page = html::render(&Report {
        source: &source,
        vehicle: engine.judge.vehicle().map(Vehicle::describe),
        rows: &rows,
        alerts: &alerts,
        model: engine.judge.model().map(|m| &**m),
    });
    std::fs::write(&args.output, page)
        .with_context(|| format!("{}: cannot write the report", args.output.display()))?;
    say.line(&format!(
        "wrote {} ({})",
        args.output.display(),
        radd_core::text::count(alerts.len() as u64, "alert", "alerts")
    ));
    Ok(judged(rows.len() as u64, !alerts.is_empty()))
}
