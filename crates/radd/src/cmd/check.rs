//! `radd check`: judge every row of a log or a live link and report alerts.

use std::io::{self, BufWriter};

use radd_core::StopToken;
use radd_core::judge::window::{AlertState, SeverityFilter};

use super::outcome::{Outcome, judged};
use super::stream::{DEFAULT_GIVE_UP, Judgement, Say, is_live, judge_stream, open_judged, summary};
use crate::cli::CheckArgs;
use crate::report::Sink;

/// # Errors
/// The engine or the source cannot be opened, or stdout cannot be written.
pub fn run(args: &CheckArgs, stop: &StopToken) -> anyhow::Result<Outcome> {
    if super::batch::wants_batch(args) {
        return super::batch::run(args, stop);
    }
    let (mut engine, mut stream) =
        open_judged(&args.src, &args.judge, stop, Some(DEFAULT_GIVE_UP))?;
    let out = BufWriter::new(io::stdout().lock());
    let mut sink = Sink::new(out, args.format, args.alerts_only, is_live(&args.src))?;
    let mut raised = false;
    let mut filter = SeverityFilter::new(args.min_severity);
    let mut say = Say::stderr(args.src.problems.verbose);
    judge_stream(&mut stream, &mut engine, stop, &mut say, |j| {
        let change = match j {
            Judgement::Row(judged, change) => {
                sink.row(&judged)?;
                change
            }
            Judgement::Alert(change, _) => Some(change),
        };
        if let Some(change) = change.filter(|c| filter.pass(c.alert(), c.state())) {
            raised |= change.state().sounds();
            sink.alert(change.alert(), change.state())?;
        }
        sink.end_row()?;
        Ok(())
    })?;
    for open in engine.finish() {
        if filter.pass(&open, AlertState::Open) {
            sink.alert(&open, AlertState::Open)?;
        }
    }
    sink.flush()?;
    summary(&stream, &mut say);
    Ok(judged(stream.rows(), raised))
}
