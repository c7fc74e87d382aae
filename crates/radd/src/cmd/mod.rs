//! One module per subcommand; [`run`] dispatches to them. What several share is in
//! [`stream`] (opening and judging a stream) and [`outcome`] (the exit code).

pub mod batch;
pub mod check;
pub mod eval;
pub mod learn;
pub mod mine;
pub mod outcome;
pub mod replay;
pub mod report;
pub mod rows;
pub mod rules;
pub mod score;
pub mod stream;
pub mod train;
pub mod view;
pub mod watch;

use radd_core::StopToken;

pub use outcome::{Outcome, exit_code};

use crate::cli::{Cli, Command, RulesCommand};

/// Runs the subcommand.
///
/// # Errors
/// Whatever the subcommand could not do.
pub fn run(cli: Cli, matches: &clap::ArgMatches, stop: &StopToken) -> anyhow::Result<Outcome> {
    match cli.command {
        Command::Rows(args) => rows::run(&args, stop),
        Command::View(args) => view::view(args, radd_tui::Mode::Review, stop),
        Command::Tail(args) => view::view(args, radd_tui::Mode::Live, stop),
        Command::Demo(args) => view::demo(&args, stop),
        Command::Replay(args) => replay::run(&args, stop),
        Command::Watch(args) => match matches.subcommand_matches("watch") {
            Some(m) => watch::run(args, m, stop),
            None => Err(anyhow::anyhow!("internal: no arguments for watch")),
        },
        Command::Check(args) => check::run(&args, stop),
        Command::Report(args) => report::run(&args, stop),
        Command::Eval(args) => eval::run(&args),
        Command::Rules(RulesCommand::Lint { files }) => Ok(rules::lint(&files)),
        Command::Mine(args) => mine::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Learn(args) => learn::run(&args),
        Command::Score(args) => score::run(&args, stop),
    }
}
