//! `radd watch`: the headless daemon on a live link. Every alert raised or cleared goes to
//! the notifiers ([`crate::notify`]); the exit code says whether one was raised.

use std::io;
use std::time::Duration;

use radd_core::StopToken;
use radd_core::judge::window::{AlertState, SeverityFilter};

use super::outcome::{Outcome, judged};
use super::stream::{Judgement, Say, judge_stream, open_judged, summary};
use crate::cli::WatchArgs;
use crate::cli::config::apply_watch_config;
use crate::notify::alerts_log::AlertsLog;
use crate::notify::hook::CommandHook;
use crate::notify::statustext::StatusText;
use crate::notify::stdout::Stdout;
use crate::notify::{AlertEvent, Notifiers, Notify, wall_now};

/// # Errors
/// Bad settings (flags or `--config`), the engine, the alerts log or the source cannot be
/// opened, `--notify statustext` on a file, or stdout cannot be written.
pub fn run(mut args: WatchArgs, m: &clap::ArgMatches, stop: &StopToken) -> anyhow::Result<Outcome> {
    apply_watch_config(&mut args, m)?;
    let t = args.on_alert_timeout;
    anyhow::ensure!(
        t.is_finite() && t > 0.0 && t <= 86_400.0,
        "--on-alert-timeout must be above 0 and at most 86400 seconds, not {t}"
    );
    // Opened before the link: a bad path is refused before anything is awaited.
    let alerts_log = args
        .alerts_log
        .as_deref()
        .map(AlertsLog::open)
        .transpose()?;
    // A daemon: a vehicle that reboots, a router that restarts, a radio that fades are
    // waited for, for as long as it takes (unless --reconnect-for says otherwise).
    let (mut engine, mut stream) = open_judged(&args.src, &args.judge, stop, None)?;
    let mut notifiers = Notifiers::default();
    if args.notify.contains(&Notify::Statustext) {
        let link = stream.link().ok_or_else(|| {
            anyhow::anyhow!(
                "--notify statustext needs a live link (tcp:, udpin:, …), not a file: {}",
                stream.describe()
            )
        })?;
        notifiers.add(StatusText::new(link, args.sysid, args.compid));
    }
    if let Some(log) = alerts_log {
        notifiers.add(log);
    }
    if let Some(cmd) = &args.on_alert {
        notifiers.add(CommandHook::start(
            cmd.clone(),
            Duration::from_secs_f64(t),
            |e| eprintln!("radd: {e}"),
        )?);
    }
    notifiers.add(Stdout::new(io::stdout().lock()));
    let mut raised = false;
    let mut last_recv = f64::NAN;
    let mut filter = SeverityFilter::new(args.min_severity);
    let mut say = Say::stderr(args.src.problems.verbose);
    judge_stream(&mut stream, &mut engine, stop, &mut say, |j| {
        let (change, recv_t) = match j {
            Judgement::Row(judged, change) => {
                last_recv = judged.row.recv_t;
                let Some(change) = change else {
                    return Ok(());
                };
                (change, judged.row.recv_t)
            }
            Judgement::Alert(change, recv_t) => {
                last_recv = recv_t;
                (change, recv_t)
            }
        };
        if !filter.pass(change.alert(), change.state()) {
            return Ok(());
        }
        raised |= change.state().sounds();
        let ev = AlertEvent {
            alert: change.alert(),
            state: change.state(),
            recv_t,
            wall_t: wall_now(),
        };
        notifiers.notify(&ev, |e| eprintln!("radd: {e}"))
    })?;
    for open in engine.finish() {
        if !filter.pass(&open, AlertState::Open) {
            continue;
        }
        let ev = AlertEvent {
            alert: &open,
            state: AlertState::Open,
            recv_t: last_recv,
            wall_t: wall_now(),
        };
        notifiers.notify(&ev, |e| eprintln!("radd: {e}"))?;
    }
    // Waits for queued hooks (each within its timeout) before the summary.
    drop(notifiers);
    summary(&stream, &mut say);
    if stream.link_lost() {
        // A watch exists to watch: a link gone for good is a failure a supervisor should
        // see (and restart), whatever was raised before (the alerts log has it).
        return Ok(Outcome::Failed);
    }
    Ok(judged(stream.rows(), raised))
}
