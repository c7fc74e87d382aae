//! `radd view`, `radd tail` and `radd demo`: the terminal face.

use std::io::{self, IsTerminal};
use std::sync::Arc;

use radd_core::StopToken;
use radd_core::judge::engine::{EngineConfig, Judge};
use radd_core::judge::ensemble::Model;
use radd_core::judge::rules::RuleSet;
use radd_core::judge::window::{self, WindowConfig, WindowLength};
use radd_core::source::live::{self, LinkHandle};
use radd_core::stream::RowStream;
use radd_core::telemetry::AssemblerConfig;
use radd_tui::{Mode, Options, theme};

use super::outcome::Outcome;
use super::stream::{DEFAULT_GIVE_UP, open_stream, rate_for};
use crate::cli::{DemoArgs, TuiArgs, ViewArgs};

/// # Errors
/// The engine, the source or the terminal cannot be set up.
pub fn view(mut args: ViewArgs, mode: Mode, stop: &StopToken) -> anyhow::Result<Outcome> {
    if mode == Mode::Live && !live::is_address(&args.src.source) {
        // `tail` of a file follows it as it grows.
        args.src.follow = true;
    }
    let judge = judge_for(&args.tui, None)?;
    // `tail` waits for a vehicle that reboots or a link that comes back, for as long as
    // it takes; `view` of a link ends as `check` does.
    let give_up = match mode {
        Mode::Live => None,
        Mode::Review => Some(DEFAULT_GIVE_UP),
    };
    let stream = open_stream(
        &args.src,
        rate_for(args.src.rate, Some(&judge)),
        stop,
        give_up,
    )?;
    let options = tui_options(mode, &stream, stream.link(), &args.tui, &judge)?;
    let feed = radd_tui::judge_source(stream, stop.clone(), judge);
    radd_tui::run(options, &feed, stop)?;
    Ok(Outcome::Fine)
}

/// # Errors
/// The engine or the terminal cannot be set up.
pub fn demo(args: &DemoArgs, stop: &StopToken) -> anyhow::Result<Outcome> {
    // The bundled flight is of the SITL quadcopter the built-in model learnt: the one
    // vehicle that model votes on.
    let judge = judge_for(&args.tui, Some(Model::builtin()))?;
    let stream = RowStream::new(
        radd_tui::demo_source(),
        AssemblerConfig {
            rate_hz: rate_for(args.rate, Some(&judge)),
            ..AssemblerConfig::default()
        },
    );
    let options = tui_options(Mode::Review, &stream, None, &args.tui, &judge)?;
    let feed = radd_tui::judge_source(stream, stop.clone(), judge);
    radd_tui::run(options, &feed, stop)?;
    Ok(Outcome::Fine)
}

/// What judges rows for the screen: the same engine `radd check` runs. `demo_model`: the
/// model to vote when neither a model nor a profile is given.
fn judge_for(args: &TuiArgs, demo_model: Option<Arc<Model>>) -> anyhow::Result<Judge> {
    let cfg = EngineConfig {
        rules: args.rules.clone(),
        model: args.model.clone(),
        profile: args.profile.clone(),
        window: window::default_window(),
    };
    match demo_model {
        Some(model) if cfg.model.is_none() && cfg.profile.is_none() => {
            let rules = if cfg.rules.is_empty() {
                RuleSet::builtin()
            } else {
                RuleSet::load(&cfg.rules)?
            };
            Ok(Judge::with(rules, Some(model)))
        }
        _ => Ok(Judge::new(&cfg)?),
    }
}

fn tui_options(
    mode: Mode,
    stream: &RowStream,
    link: Option<LinkHandle>,
    args: &TuiArgs,
    judge: &Judge,
) -> anyhow::Result<Options> {
    if !io::stdout().is_terminal() {
        anyhow::bail!(
            "the viewer draws on a terminal and stdout is not one; `radd rows` writes rows to a pipe"
        );
    }
    if args.history == 0 {
        anyhow::bail!("--history must keep at least one row");
    }
    let window = WindowConfig::new(
        WindowLength::rows_or_default(args.window, stream.rows_per_second()),
        args.threshold,
        window::hysteresis_at(args.threshold, window::DEFAULT_HYSTERESIS),
    )?
    .with_paced_length(window::paced_rows(
        args.window,
        judge.model_rows_per_second(),
    ))?;
    let theme = theme::configured(args.theme.as_deref())?;
    Ok(Options {
        mode,
        source: stream.describe(),
        window,
        theme,
        no_color: theme::no_color_requested(),
        history: match mode {
            Mode::Review => usize::MAX,
            Mode::Live => args.history,
        },
        link,
        bell: mode == Mode::Live && !args.no_bell,
    })
}
