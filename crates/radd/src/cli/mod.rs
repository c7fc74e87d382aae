//! The command line: every subcommand's arguments as clap sees them, and the checks clap
//! cannot make itself ([`parse_checked`]).

pub mod config;
pub mod parse;

use std::path::PathBuf;

use clap::error::ErrorKind;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use radd_core::judge::engine::{EngineConfig, Judge};
use radd_core::judge::rules::mine::MineConfig;
use radd_core::judge::severity::Severity;
use radd_core::judge::window::{self, WindowConfig, WindowError, WindowLength};
use radd_core::telemetry::DEFAULT_RATE_HZ;

use crate::notify::{DEFAULT_COMPID, DEFAULT_HOOK_TIMEOUT, DEFAULT_SYSID, Notify};
use crate::report::Format;
use parse::ReconnectFor;

#[derive(Parser)]
#[command(name = "radd", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Print the fixed-rate rows of a log or a live link, each with its mission phase.
    Rows(RowsArgs),
    /// Browse a recorded log (tlog, DataFlash .bin, CSV) judged row by row, in the terminal.
    View(ViewArgs),
    /// Watch a live link (or a log still being written) judged row by row, in the terminal.
    Tail(ViewArgs),
    /// Open a bundled fault flight (motor failure and crash) with the bundled rules and model.
    Demo(DemoArgs),
    /// Judge every row of a log or a live link and report alerts (exit 1 when one was raised).
    Check(CheckArgs),
    /// Judge a log as `check` does and write one self-contained HTML file: the flight,
    /// each alert with plots of the signals behind it, a whole-flight overview (exit 1
    /// when an alert was raised).
    Report(ReportArgs),
    /// Measure radd on labelled flights: per-row recall, precision, F1, false alarms,
    /// time to alert, and the ablation (rules only, ensemble only, each model alone).
    Eval(EvalArgs),
    /// Serve a recorded flight (.tlog, or DataFlash .bin turned into MAVLink) as a live
    /// MAVLink stream, e.g. for `radd tail`.
    Replay(ReplayArgs),
    /// Run headless on a live link (the companion-computer daemon): alerts go out as
    /// STATUSTEXT, to a command and to a JSON-lines file (exit 1 when one was raised).
    Watch(WatchArgs),
    /// Work with rules files.
    #[command(subcommand)]
    Rules(RulesCommand),
    /// Mine range rules from normal flights with Apriori.
    Mine(MineArgs),
    /// Train the five-model ensemble on logs of normal flights and save it.
    Train(TrainArgs),
    /// Learn a vehicle profile from normal flights of one vehicle: range rules mined from
    /// them and the ensemble trained on them, in one file for `--profile`.
    Learn(LearnArgs),
    /// Judge every row with the five-model ensemble and print the verdicts (JSON lines).
    Score(ScoreArgs),
}

#[derive(clap::Args)]
pub struct ScoreArgs {
    #[command(flatten)]
    pub src: SourceArgs,
    /// A model made by `radd train`.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// A vehicle profile made by `radd learn`: its model scores the rows.
    #[arg(long, value_name = "FILE", conflicts_with = "model")]
    pub profile: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct LearnArgs {
    /// Logs of normal flights of one vehicle (.tlog, DataFlash .bin, CSV).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Where to write the profile (JSON).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub problems: Verbosity,
    /// Rows per second to learn at. The profile judges rows of this length; learnt from six
    /// flights or more (two held back to set its thresholds) it is judged at 5 rows/s by
    /// default, else at this rate.
    #[arg(long, default_value_t = radd_core::judge::profile::LEARN_RATE_HZ, value_parser = parse::rate)]
    pub rate: f64,
}

#[derive(Subcommand)]
pub enum RulesCommand {
    /// Validate rules files; errors name the file, line and column.
    Lint {
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

#[derive(clap::Args)]
pub struct MineArgs {
    /// Logs of normal flights (.tlog, CSV).
    #[arg(required = true)]
    pub logs: Vec<String>,
    /// Where to write the rules (TOML).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub problems: Verbosity,
    /// Smallest share of all rows a {phase, field bin} itemset needs to be frequent.
    #[arg(long, default_value_t = MineConfig::default().min_support)]
    pub min_support: f64,
    /// Smallest share of a phase's rows a rule must hold on. A phase is mined only when the
    /// share left out is a row at least (100 rows at 0.99): with fewer, the range would be
    /// the rows' extremes.
    #[arg(long, default_value_t = MineConfig::default().min_confidence)]
    pub min_confidence: f64,
    /// Widen each bound by this fraction of the mined range (plus a per-unit floor).
    #[arg(long, default_value_t = MineConfig::default().margin)]
    pub margin: f64,
    /// Absolute widening for one unit, e.g. `--floor rad=0.05` (repeatable; defaults: rad
    /// 0.02, rad/s 0.02, m/s 0.2, m/s/s 0.3, % 2, us 20, A 1, m 0.5, ratio 0.05).
    #[arg(long = "floor", value_name = "UNIT=VALUE")]
    pub floors: Vec<String>,
    /// Also widen each bound by this multiple of how far the most extreme flight reaches
    /// past the next one (an estimate of how far an unseen flight may go).
    #[arg(long, default_value_t = MineConfig::default().jackknife)]
    pub jackknife: f64,
    /// Mine a phase only when at least this many flights have rows in it.
    #[arg(long, default_value_t = MineConfig::default().min_flights)]
    pub min_flights: usize,
    /// Quantile bins per field and phase.
    #[arg(long, default_value_t = MineConfig::default().bins)]
    pub bins: usize,
    /// Comma-separated fields to mine (default: the mission-independent set).
    #[arg(long, value_delimiter = ',')]
    pub fields: Option<Vec<String>>,
}

#[derive(clap::Args)]
pub struct WatchArgs {
    #[command(flatten)]
    pub src: SourceArgs,
    #[command(flatten)]
    pub judge: JudgeArgs,
    /// Settings from a TOML file (keys as the flags, with `_`: on_alert, alerts_log, …);
    /// flags given on the command line win.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Where alerts go besides stdout: `statustext` sends them back over the link.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub notify: Vec<Notify>,
    /// System id of radd's STATUSTEXT (the vehicle's SYSID_THISMAV).
    #[arg(long, default_value_t = DEFAULT_SYSID)]
    pub sysid: u8,
    /// Component id of radd's STATUSTEXT (191: MAV_COMP_ID_ONBOARD_COMPUTER).
    #[arg(long, default_value_t = DEFAULT_COMPID)]
    pub compid: u8,
    /// Run `sh -c CMD` on each alert raised and cleared, the alert as JSON on stdin.
    #[arg(long, value_name = "CMD")]
    pub on_alert: Option<String>,
    /// Kill the --on-alert command after this many seconds.
    #[arg(long, value_name = "SECS", default_value_t = DEFAULT_HOOK_TIMEOUT.as_secs_f64())]
    pub on_alert_timeout: f64,
    /// Append each alert as a JSON line to FILE.
    #[arg(long, value_name = "FILE")]
    pub alerts_log: Option<PathBuf>,
    /// Pass on only alerts at least this serious (info, warning, critical), to every
    /// notifier; the exit code counts only those.
    #[arg(long, value_name = "SEVERITY", default_value = "info", value_parser = parse::severity)]
    pub min_severity: Severity,
}

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The log to serve. A .tlog goes out frame for frame as recorded. A DataFlash .bin
    /// goes out as the MAVLink messages its records map to (ATTITUDE, GLOBAL_POSITION_INT,
    /// VFR_HUD, GPS_RAW_INT, SYS_STATUS battery, …, HEARTBEAT with its mode and armed state,
    /// STATUSTEXT), from system 1 component 1, paced by TimeUS; fields the log lacks go out
    /// as MAVLink's "unknown" where it has one, else 0 (docs/guide/replay.md). `-` reads stdin
    /// (once: no `--loop`).
    pub log: PathBuf,
    /// Where to serve it: tcpin:ADDR:PORT (clients connect), udpout:HOST:PORT, …
    #[arg(long, default_value = "tcpin:127.0.0.1:5760")]
    pub serve: String,
    /// Playback speed: 1 is the flight's own pace.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Start again from the beginning when the log ends (until Ctrl-C).
    #[arg(long = "loop")]
    pub looped: bool,
}

#[derive(clap::Args, Clone)]
pub struct SourceArgs {
    /// A log file (.tlog, DataFlash .bin, CSV; `-` for stdin, or a pipe) or a link:
    /// tcp:HOST:PORT, tcpin:ADDR:PORT, udpin:ADDR:PORT, udpout:ADDR:PORT, serial:DEV:BAUD.
    pub source: String,
    /// Rows per second of a MAVLink link, tlog or DataFlash log (default: 5, or the rate a
    /// --model or --profile was learnt at if faster). A CSV's rows are its own, one a
    /// second.
    #[arg(long, value_parser = parse::rate)]
    pub rate: Option<f64>,
    /// Keep reading a log file that is still being written.
    #[arg(long)]
    pub follow: bool,
    /// Do not ask a live vehicle for message streams.
    #[arg(long)]
    pub no_request: bool,
    #[command(flatten)]
    pub problems: Verbosity,
    /// End a live link after it has been down this many seconds (`forever`: never).
    /// Default: `forever` for `tail` and `watch`, 10 for the others.
    #[arg(long, value_name = "SECONDS", value_parser = parse::reconnect_for)]
    pub reconnect_for: Option<ReconnectFor>,
    /// Seconds without the vehicle's HEARTBEAT, ATTITUDE or position (receiver time)
    /// before radd says it is silent (a critical alert in `check` and `watch`); also how
    /// long a live link may carry no valid MAVLink frame before it counts as down.
    /// 0 turns the silence alert off.
    #[arg(long, value_name = "SECONDS", default_value_t = radd_core::telemetry::watchdog::DEFAULT_SILENCE_S, value_parser = parse::silence)]
    pub silence: f64,
    /// The MAVLink system id of the vehicle to judge (default: the first system that
    /// sends autopilot heartbeats); other systems are reported and ignored.
    #[arg(long, value_name = "ID")]
    pub vehicle_sysid: Option<u8>,
}

#[derive(clap::Args)]
pub struct RowsArgs {
    #[command(flatten)]
    pub src: SourceArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = RowsFormat::Csv)]
    pub format: RowsFormat,
}

/// How many of the input's problems radd says.
#[derive(clap::Args, Clone, Copy)]
pub struct Verbosity {
    /// Say every problem in the input with its place (byte, line), not the first of each
    /// kind and a count of the rest.
    #[arg(long, short = 'v')]
    pub verbose: bool,
}

/// What radd judges with, and the alert window.
#[derive(clap::Args)]
pub struct JudgeArgs {
    /// A rules file (TOML); repeat the flag for more than one. Default: the built-in
    /// multirotor and domain rules.
    #[arg(long, value_name = "FILE")]
    pub rules: Vec<PathBuf>,
    /// Trained ensemble model (JSON) from `radd train`. Default: no ensemble, the rules
    /// alone judge.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// A vehicle profile from `radd learn`: its rules are checked besides the defaults and
    /// its model votes, while the vehicle is the one it was learnt on.
    #[arg(long, value_name = "FILE", conflicts_with = "model")]
    pub profile: Option<PathBuf>,
    /// Window length: rows (`5`), or seconds (`2s`: the same time at any --rate).
    /// Default: 2 s, and at least 5 rows (5 rows at 1 row/s).
    #[arg(long, value_parser = WindowLength::parse)]
    pub window: Option<WindowLength>,
    /// Share of anomalous rows in the window that raises an alert.
    #[arg(long, default_value_t = window::DEFAULT_THRESHOLD)]
    pub threshold: f64,
    /// An alert clears when the share drops below threshold minus this (default: 0.3,
    /// or half the threshold when that is less).
    #[arg(long)]
    pub hysteresis: Option<f64>,
}

#[derive(clap::Args)]
pub struct CheckArgs {
    #[command(flatten)]
    pub src: SourceArgs,
    #[command(flatten)]
    pub judge: JudgeArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// Print only alerts, not every row.
    #[arg(long)]
    pub alerts_only: bool,
    /// Report only alerts at least this serious (info, warning, critical); the exit code
    /// counts only those.
    #[arg(long, value_name = "SEVERITY", default_value = "info", value_parser = parse::severity)]
    pub min_severity: Severity,
    /// More logs, or directories searched for logs (recognised by their first bytes).
    /// Many logs are judged in parallel: one line each (`--format jsonl`: every record
    /// names its file) and a total; exit 1 if any alerted, 2 if any could not be read.
    #[arg(value_name = "MORE")]
    pub more: Vec<PathBuf>,
    /// Logs judged at once (default: one per core).
    #[arg(long, value_name = "N")]
    pub jobs: Option<std::num::NonZeroUsize>,
    /// One line per log and a total even for a single log, as for many: for scripts and
    /// batch jobs that hand radd any number of logs.
    #[arg(long)]
    pub per_log: bool,
}

#[derive(clap::Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub src: SourceArgs,
    #[command(flatten)]
    pub judge: JudgeArgs,
    /// Where to write the report (HTML).
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EvalFormat {
    Table,
    Json,
}

#[derive(clap::Args)]
pub struct EvalArgs {
    /// A TOML manifest of flights, each normal or with fault windows (see fixtures/manifest.toml).
    pub manifest: PathBuf,
    #[command(flatten)]
    pub judge: JudgeArgs,
    /// Rows per second of every flight (default: 5, or the rate a --model or --profile was
    /// learnt at if faster). A CSV's rows are its own, one a second.
    #[arg(long, value_parser = parse::rate)]
    pub rate: Option<f64>,
    #[arg(long, value_enum, default_value_t = EvalFormat::Table)]
    pub format: EvalFormat,
}

#[derive(clap::Args)]
pub struct TuiArgs {
    /// Rules file(s) (TOML).
    #[arg(long)]
    pub rules: Vec<PathBuf>,
    /// Trained ensemble model from `radd train` (default: none, except the demo's own).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// A vehicle profile from `radd learn`: its rules and model, while the vehicle is the
    /// one it was learnt on.
    #[arg(long, value_name = "FILE", conflicts_with = "model")]
    pub profile: Option<PathBuf>,
    /// Window length: rows (`5`), or seconds (`2s`); keys `<` `>` change it. Default:
    /// 2 s, and at least 5 rows.
    #[arg(long, value_parser = WindowLength::parse)]
    pub window: Option<WindowLength>,
    /// Share of anomalous rows in the window that raises an alert (keys `[` `]`).
    #[arg(long, default_value_t = window::DEFAULT_THRESHOLD)]
    pub threshold: f64,
    /// Theme: dark, light, high-contrast, colorblind, or a path to a TOML file
    /// (else $RADD_THEME, else `theme` in ~/.config/radd/tui.toml).
    #[arg(long)]
    pub theme: Option<String>,
    /// Rows a live view keeps; older rows are dropped (and counted).
    #[arg(long, default_value_t = radd_tui::app::DEFAULT_HISTORY)]
    pub history: usize,
    /// Do not ring the terminal's bell when a live view raises a new alert.
    #[arg(long)]
    pub no_bell: bool,
}

#[derive(clap::Args)]
pub struct ViewArgs {
    #[command(flatten)]
    pub src: SourceArgs,
    #[command(flatten)]
    pub tui: TuiArgs,
}

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Rows per second (default: 5).
    #[arg(long, value_parser = parse::rate)]
    pub rate: Option<f64>,
    #[command(flatten)]
    pub tui: TuiArgs,
}

#[derive(clap::Args)]
pub struct TrainArgs {
    /// Logs of normal flights. Every --holdout-th of them sets the thresholds.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Where to write the model (JSON).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub problems: Verbosity,
    /// `paper`, `extended`, or a comma-separated list of feature names.
    #[arg(long, default_value = "extended")]
    pub features: String,
    /// Do not standardise the features.
    #[arg(long)]
    pub raw: bool,
    /// Also train on INITIALISATION rows (on the ground, disarmed).
    #[arg(long)]
    pub include_initialisation: bool,
    /// Hold back every n-th log to set the thresholds (0: from the training rows).
    #[arg(long, default_value_t = 3)]
    pub holdout: usize,
    /// Quantile of the held-back scores that becomes each threshold.
    #[arg(long, default_value_t = 0.99)]
    pub quantile: f64,
    /// Votes needed for an anomaly.
    #[arg(long, default_value_t = 3.0)]
    pub quorum: f64,
    /// Vote weights of k-means, DBSCAN, OPTICS, LOF, OCSVM: five numbers, comma- or
    /// space-separated (`1,1,1,1,1` or `1 1 1 1 1`).
    #[arg(long, value_name = "W", value_delimiter = ',', num_args = 1..=5, action = clap::ArgAction::Set)]
    pub weights: Option<Vec<f64>>,
    /// Clusters for k-means (default: the elbow).
    #[arg(long)]
    pub k: Option<usize>,
    /// DBSCAN radius (default: the knee of the k-distances).
    #[arg(long)]
    pub eps: Option<f64>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Output formats of `radd rows`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RowsFormat {
    Csv,
    Jsonl,
}

impl JudgeArgs {
    /// The judge the arguments name, its window settings checked too (the window's rows
    /// wait for the rate of the source).
    ///
    /// # Errors
    /// The window settings are out of range, or the rules, model or profile cannot be read.
    pub fn judge(&self) -> anyhow::Result<Judge> {
        Ok(Judge::new(&self.engine_config(DEFAULT_RATE_HZ, None)?)?)
    }

    /// The window in rows at `rate_hz` rows per second, and in the rows of the judge's
    /// model (`model_rate_hz`) for the evidence it judges at its own pace.
    ///
    /// # Errors
    /// The window settings are out of range.
    pub fn engine_config(
        &self,
        rate_hz: f64,
        model_rate_hz: Option<f64>,
    ) -> Result<EngineConfig, WindowError> {
        let window = WindowConfig::new(
            WindowLength::rows_or_default(self.window, rate_hz),
            self.threshold,
            self.hysteresis.unwrap_or_else(|| {
                window::hysteresis_at(self.threshold, window::DEFAULT_HYSTERESIS)
            }),
        )?
        .with_paced_length(window::paced_rows(self.window, model_rate_hz))?;
        Ok(EngineConfig {
            rules: self.rules.clone(),
            model: self.model.clone(),
            profile: self.profile.clone(),
            window,
        })
    }
}

impl TrainArgs {
    /// The five vote weights, however they were written.
    pub fn weights(&self) -> Option<[f64; 5]> {
        self.weights.as_deref().and_then(|w| w.try_into().ok())
    }
}

/// Parses the process's arguments, exiting as clap does (usage, exit code 2) on a mistake,
/// including the ones clap's attributes cannot express. Returns the matches too: the watch
/// config needs to know which values came from the command line.
pub fn parse_checked() -> (Cli, clap::ArgMatches) {
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if let Err(e) = cli.check() {
        e.exit();
    }
    (cli, matches)
}

impl Cli {
    /// What clap cannot check by itself.
    ///
    /// # Errors
    /// A clap error naming the argument.
    pub fn check(&self) -> Result<(), clap::Error> {
        if let Command::Train(t) = &self.command {
            if let Some(w) = &t.weights {
                if w.len() != 5 {
                    return Err(Cli::command().error(
                        ErrorKind::WrongNumberOfValues,
                        format!(
                            "--weights takes five numbers (k-means, DBSCAN, OPTICS, LOF, OCSVM), not {}",
                            w.len()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}
