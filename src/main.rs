use std::io::{self, BufWriter, Write};
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

use radd::ingest::{self, OpenOptions};
use radd::output::{self, Format};
use radd::pipeline::{Item, RowStream};
use radd::telemetry::AssemblerConfig;

/// radd watches ArduPilot telemetry for trouble: rules mined from normal flights plus a
/// five-model ensemble, row by row, with the reasons.
#[derive(Parser)]
#[command(name = "radd", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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
    /// Judge every row with the five-model ensemble and print the verdicts (JSON lines).
    Score(ScoreArgs),
}

#[derive(clap::Args)]
struct ScoreArgs {
    #[command(flatten)]
    src: SourceArgs,
    /// A model made by `radd train` (default: the one built in).
    #[arg(long)]
    model: Option<std::path::PathBuf>,
}

#[derive(Subcommand)]
enum RulesCommand {
    /// Validate rules files; errors name the file, line and column.
    Lint {
        #[arg(required = true)]
        files: Vec<std::path::PathBuf>,
    },
}

#[derive(clap::Args)]
struct MineArgs {
    /// Logs of normal flights (.tlog, CSV).
    #[arg(required = true)]
    logs: Vec<String>,
    /// Where to write the rules (TOML).
    #[arg(short, long)]
    output: std::path::PathBuf,
    /// Smallest share of all rows a {phase, field bin} itemset needs to be frequent.
    #[arg(long, default_value_t = radd::rules::mine::MineConfig::default().min_support)]
    min_support: f64,
    /// Smallest share of a phase's rows a rule must hold on.
    #[arg(long, default_value_t = radd::rules::mine::MineConfig::default().min_confidence)]
    min_confidence: f64,
    /// Widen each bound by this fraction of the mined range (plus a per-unit floor).
    #[arg(long, default_value_t = radd::rules::mine::MineConfig::default().margin)]
    margin: f64,
    /// Absolute widening for one unit, e.g. `--floor rad=0.05` (repeatable; defaults: rad
    /// 0.02, rad/s 0.02, m/s 0.2, m/s/s 0.3, % 2, us 20, A 1, m 0.5, ratio 0.05).
    #[arg(long = "floor", value_name = "UNIT=VALUE")]
    floors: Vec<String>,
    /// Also widen each bound by this multiple of how far the most extreme flight reaches
    /// past the next one (an estimate of how far an unseen flight may go).
    #[arg(long, default_value_t = radd::rules::mine::MineConfig::default().jackknife)]
    jackknife: f64,
    /// Mine a phase only when at least this many flights have rows in it.
    #[arg(long, default_value_t = radd::rules::mine::MineConfig::default().min_flights)]
    min_flights: usize,
    /// Quantile bins per field and phase.
    #[arg(long, default_value_t = radd::rules::mine::MineConfig::default().bins)]
    bins: usize,
    /// Comma-separated fields to mine (default: the mission-independent set).
    #[arg(long, value_delimiter = ',')]
    fields: Option<Vec<String>>,
}

#[derive(clap::Args)]
struct WatchArgs {
    #[command(flatten)]
    src: SourceArgs,
    #[command(flatten)]
    judge: JudgeArgs,
    /// Settings from a TOML file (keys as the flags, with `_`: on_alert, alerts_log, …);
    /// flags given on the command line win.
    #[arg(long, value_name = "FILE")]
    config: Option<std::path::PathBuf>,
    /// Where alerts go besides stdout: `statustext` sends them back over the link.
    #[arg(long, value_enum, value_delimiter = ',')]
    notify: Vec<radd::watch::Notify>,
    /// System id of radd's STATUSTEXT (the vehicle's SYSID_THISMAV).
    #[arg(long, default_value_t = radd::watch::DEFAULT_SYSID)]
    sysid: u8,
    /// Component id of radd's STATUSTEXT (191: MAV_COMP_ID_ONBOARD_COMPUTER).
    #[arg(long, default_value_t = radd::watch::DEFAULT_COMPID)]
    compid: u8,
    /// Run `sh -c CMD` on each alert raised and cleared, the alert as JSON on stdin.
    #[arg(long, value_name = "CMD")]
    on_alert: Option<String>,
    /// Kill the --on-alert command after this many seconds.
    #[arg(long, value_name = "SECS", default_value_t = radd::watch::DEFAULT_HOOK_TIMEOUT.as_secs_f64())]
    on_alert_timeout: f64,
    /// Append each alert as a JSON line to FILE.
    #[arg(long, value_name = "FILE")]
    alerts_log: Option<std::path::PathBuf>,
}

#[derive(clap::Args)]
struct ReplayArgs {
    /// The log to serve. A .tlog goes out frame for frame as recorded. A DataFlash .bin
    /// goes out as the MAVLink messages its records map to (ATTITUDE, GLOBAL_POSITION_INT,
    /// VFR_HUD, GPS_RAW_INT, SYS_STATUS battery, …, HEARTBEAT with its mode and armed state,
    /// STATUSTEXT), from system 1 component 1, paced by TimeUS; fields the log lacks go out
    /// as MAVLink's "unknown" where it has one, else 0 (see the README).
    log: std::path::PathBuf,
    /// Where to serve it: tcpin:ADDR:PORT (clients connect), udpout:HOST:PORT, …
    #[arg(long, default_value = "tcpin:127.0.0.1:5760")]
    serve: String,
    /// Playback speed: 1 is the flight's own pace.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Start again from the beginning when the log ends (until Ctrl-C).
    #[arg(long = "loop")]
    looped: bool,
}

#[derive(clap::Args)]
struct SourceArgs {
    /// A log file (.tlog, DataFlash .bin, CSV) or a link: tcp:HOST:PORT, tcpin:ADDR:PORT,
    /// udpin:ADDR:PORT, udpout:ADDR:PORT, serial:DEV:BAUD.
    source: String,
    /// Rows per second.
    #[arg(long, default_value_t = 1.0, value_parser = parse_rate)]
    rate: f64,
    /// Keep reading a log file that is still being written.
    #[arg(long)]
    follow: bool,
    /// Do not ask a live vehicle for message streams.
    #[arg(long)]
    no_request: bool,
    /// End a live link after it has been down this many seconds (`forever`: never).
    #[arg(long, value_name = "SECONDS", default_value = "10", value_parser = parse_reconnect_for)]
    reconnect_for: ReconnectFor,
}

#[derive(Clone, Copy)]
struct ReconnectFor(Option<std::time::Duration>);

fn parse_reconnect_for(s: &str) -> Result<ReconnectFor, String> {
    if s == "forever" {
        return Ok(ReconnectFor(None));
    }
    let v: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds (or `forever`)"))?;
    if v.is_finite() && (0.0..=1e6).contains(&v) {
        Ok(ReconnectFor(Some(std::time::Duration::from_secs_f64(v))))
    } else {
        Err("give 0 to 1000000 seconds, or `forever`".into())
    }
}

#[derive(clap::Args)]
struct RowsArgs {
    #[command(flatten)]
    src: SourceArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    format: Format,
}

/// What radd judges with, and the alert window.
#[derive(clap::Args)]
struct JudgeArgs {
    /// Rules file(s) (TOML); default: the built-in copter and domain rules.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    rules: Vec<std::path::PathBuf>,
    /// Trained ensemble model (JSON); default: the built-in model.
    #[arg(long, value_name = "FILE")]
    model: Option<std::path::PathBuf>,
    /// Window length in rows.
    #[arg(long, default_value_t = radd::decide::DEFAULT_WINDOW)]
    window: usize,
    /// Share of anomalous rows in the window that raises an alert.
    #[arg(long, default_value_t = radd::decide::DEFAULT_THRESHOLD)]
    threshold: f64,
    /// An alert clears when the share drops below threshold minus this.
    #[arg(long, default_value_t = radd::decide::DEFAULT_HYSTERESIS)]
    hysteresis: f64,
}

impl JudgeArgs {
    fn engine_config(&self) -> anyhow::Result<radd::engine::EngineConfig> {
        let window = radd::decide::WindowConfig::new(self.window, self.threshold, self.hysteresis)
            .map_err(anyhow::Error::msg)?;
        Ok(radd::engine::EngineConfig {
            rules: self.rules.clone(),
            model: self.model.clone(),
            window,
        })
    }
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum CheckFormat {
    Table,
    Jsonl,
    Csv,
}

#[derive(clap::Args)]
struct CheckArgs {
    #[command(flatten)]
    src: SourceArgs,
    #[command(flatten)]
    judge: JudgeArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = CheckFormat::Table)]
    format: CheckFormat,
    /// Print only alerts, not every row.
    #[arg(long)]
    alerts_only: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum EvalFormat {
    Table,
    Json,
}

#[derive(clap::Args)]
struct EvalArgs {
    /// A TOML manifest of flights, each normal or with fault windows (see fixtures/manifest.toml).
    manifest: std::path::PathBuf,
    #[command(flatten)]
    judge: JudgeArgs,
    /// Rows per second.
    #[arg(long, default_value_t = 1.0, value_parser = parse_rate)]
    rate: f64,
    #[arg(long, value_enum, default_value_t = EvalFormat::Table)]
    format: EvalFormat,
}

#[derive(clap::Args)]
struct TuiArgs {
    /// Rules file(s) (TOML).
    #[arg(long)]
    rules: Vec<std::path::PathBuf>,
    /// Trained ensemble model.
    #[arg(long)]
    model: Option<std::path::PathBuf>,
    /// Window length in rows (keys `<` `>` change it).
    #[arg(long, default_value_t = radd::decide::DEFAULT_WINDOW)]
    window: usize,
    /// Share of anomalous rows in the window that raises an alert (keys `[` `]`).
    #[arg(long, default_value_t = radd::decide::DEFAULT_THRESHOLD)]
    threshold: f64,
    /// Theme: dark, light, high-contrast, colorblind, or a path to a TOML file
    /// (else $RADD_THEME, else `theme` in ~/.config/radd/tui.toml).
    #[arg(long)]
    theme: Option<String>,
    /// Rows a live view keeps; older rows are dropped (and counted).
    #[arg(long, default_value_t = radd::tui::app::DEFAULT_HISTORY)]
    history: usize,
}

#[derive(clap::Args)]
struct ViewArgs {
    #[command(flatten)]
    src: SourceArgs,
    #[command(flatten)]
    tui: TuiArgs,
}

#[derive(clap::Args)]
struct DemoArgs {
    /// Rows per second.
    #[arg(long, default_value_t = 1.0, value_parser = parse_rate)]
    rate: f64,
    #[command(flatten)]
    tui: TuiArgs,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// Logs of normal flights. Every --holdout-th of them sets the thresholds.
    #[arg(required = true)]
    logs: Vec<std::path::PathBuf>,
    /// Where to write the model (JSON).
    #[arg(short, long)]
    output: std::path::PathBuf,
    /// `paper`, `extended`, or a comma-separated list of feature names.
    #[arg(long, default_value = "extended")]
    features: String,
    /// Do not standardise the features.
    #[arg(long)]
    raw: bool,
    /// Also train on INITIALISATION rows (on the ground, disarmed).
    #[arg(long)]
    include_initialisation: bool,
    /// Hold back every n-th log to set the thresholds (0: from the training rows).
    #[arg(long, default_value_t = 3)]
    holdout: usize,
    /// Quantile of the held-back scores that becomes each threshold.
    #[arg(long, default_value_t = 0.99)]
    quantile: f64,
    /// Votes needed for an anomaly.
    #[arg(long, default_value_t = 3.0)]
    quorum: f64,
    /// Vote weights of k-means, DBSCAN, OPTICS, LOF, OCSVM, comma-separated.
    #[arg(long, value_delimiter = ',', num_args = 5)]
    weights: Option<Vec<f64>>,
    /// Clusters for k-means (default: the elbow).
    #[arg(long)]
    k: Option<usize>,
    /// DBSCAN radius (default: the knee of the k-distances).
    #[arg(long)]
    eps: Option<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn parse_rate(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && v > 0.0 && v <= 1000.0 {
        Ok(v)
    } else {
        Err("the rate must be above 0 and at most 1000 rows per second".into())
    }
}

/// Exit codes: 0 fine, 1 an alert was raised (check), 2 an error.
const EXIT_ERROR: u8 = 2;
const EXIT_ALERT: u8 = 1;

fn main() -> ExitCode {
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if let Err(e) = ctrlc::set_handler(radd::request_stop) {
        eprintln!("radd: cannot catch Ctrl-C: {e}");
    }
    let result = match cli.command {
        Command::Rows(args) => cmd_rows(args),
        Command::View(args) => cmd_view(args, radd::tui::Mode::Review),
        Command::Tail(args) => cmd_view(args, radd::tui::Mode::Live),
        Command::Demo(args) => cmd_demo(args),
        Command::Replay(args) => cmd_replay(args),
        Command::Watch(args) => match matches.subcommand_matches("watch") {
            Some(m) => cmd_watch(args, m),
            None => Err(anyhow::anyhow!("internal: no arguments for watch")),
        },
        Command::Check(args) => cmd_check(args),
        Command::Eval(args) => cmd_eval(args),
        Command::Rules(RulesCommand::Lint { files }) => cmd_rules_lint(&files),
        Command::Mine(args) => cmd_mine(args),
        Command::Train(args) => cmd_train(args),
        Command::Score(args) => cmd_score(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            if let Some(io) = e.downcast_ref::<io::Error>() {
                if io.kind() == io::ErrorKind::BrokenPipe {
                    return ExitCode::SUCCESS;
                }
            }
            // Errors quote file paths and file contents: nothing may reach the terminal raw.
            eprintln!("radd: {}", radd::text::sanitize_lines(&format!("{e:#}")));
            ExitCode::from(EXIT_ERROR)
        }
    }
}

fn open_stream(src: &SourceArgs) -> anyhow::Result<RowStream> {
    let link = ingest::live::LinkOptions {
        give_up_after: src.reconnect_for.0,
        ..Default::default()
    };
    let opts = OpenOptions {
        follow: src.follow,
        no_request: src.no_request,
        link,
    };
    let source = ingest::open(&src.source, &opts)?;
    Ok(RowStream::new(
        source,
        AssemblerConfig { rate_hz: src.rate },
    ))
}

fn report(item: &Item) {
    match item {
        // Sources sanitise what they quote; this is the last line of defence on stderr.
        Item::Problem(p) => eprintln!("radd: {}", radd::text::sanitize(&p.to_string())),
        Item::Connected(peer) => eprintln!("radd: connected to {}", radd::text::sanitize(peer)),
        Item::Gap(reason) => eprintln!("radd: gap in the stream: {}", radd::text::sanitize(reason)),
        Item::Row(_) => {}
    }
}

fn summary(stream: &RowStream) {
    let s = stream.stats();
    eprintln!(
        "radd: {}: {} rows from {} frames ({} bad CRC, {} unknown, {} undecodable, {} bytes skipped)",
        stream.describe(),
        stream.rows(),
        s.frames,
        s.bad_crc,
        s.unknown,
        s.undecodable,
        s.skipped_bytes
    );
}

fn cmd_check(args: CheckArgs) -> anyhow::Result<ExitCode> {
    let cfg = args.judge.engine_config()?;
    let mut engine = radd::engine::Engine::new(&cfg)?;
    let mut stream = open_stream(&args.src)?;
    let live = args.src.follow || ingest::live::is_address(&args.src.source);
    let mut out = BufWriter::new(io::stdout().lock());
    let mut raised = false;
    let csv_rows = args.format == CheckFormat::Csv && !args.alerts_only;
    if csv_rows {
        write_csv_line(&mut out, &output::judged_csv_header())?;
    } else if args.format == CheckFormat::Csv {
        write_csv_line(
            &mut out,
            &[
                "state", "start", "end", "onset", "phases", "reasons", "rows",
            ]
            .map(String::from),
        )?;
    }
    let emit_alert = |out: &mut BufWriter<io::StdoutLock>,
                      alert: &radd::decide::Alert,
                      state: &str|
     -> io::Result<()> {
        match args.format {
            CheckFormat::Jsonl => output::write_jsonl(out, &output::alert_json(alert, state)),
            CheckFormat::Table => writeln!(out, "{}", output::alert_line(alert, state)),
            CheckFormat::Csv if args.alerts_only => {
                write_csv_line(out, &output::alert_csv_record(alert, state))
            }
            CheckFormat::Csv => {
                eprintln!("radd: {}", output::alert_line(alert, state));
                Ok(())
            }
        }
    };
    judge_stream(&mut stream, &mut engine, |judged, change| {
        if !args.alerts_only {
            match args.format {
                CheckFormat::Jsonl => output::write_jsonl(&mut out, &output::judged_json(&judged))?,
                CheckFormat::Table => writeln!(out, "{}", output::judged_line(&judged))?,
                CheckFormat::Csv => write_csv_line(&mut out, &output::judged_csv_record(&judged))?,
            }
        }
        match change {
            Some(radd::decide::Change::Raised(a)) => {
                raised = true;
                emit_alert(&mut out, &a, "raised")?;
            }
            Some(radd::decide::Change::Cleared(a)) => emit_alert(&mut out, &a, "cleared")?,
            None => {}
        }
        if live {
            out.flush()?;
        }
        Ok(())
    })?;
    if let Some(open) = engine.finish() {
        emit_alert(&mut out, &open, "open")?;
    }
    out.flush()?;
    summary(&stream);
    Ok(judged_exit_code(stream.rows(), raised))
}

/// Fills every setting not given on the command line from `--config`.
fn apply_watch_config(args: &mut WatchArgs, m: &clap::ArgMatches) -> anyhow::Result<()> {
    let Some(path) = &args.config else {
        return Ok(());
    };
    let cfg = radd::watch::WatchConfig::load(path)?;
    let from_file = |id: &str| m.value_source(id) != Some(clap::parser::ValueSource::CommandLine);
    let bad = |key: &str, e: String| anyhow::anyhow!("{}: {key}: {e}", path.display());
    macro_rules! take {
        ($key:literal, $field:expr, $value:expr) => {
            if from_file($key) {
                if let Some(v) = $value {
                    $field = v;
                }
            }
        };
    }
    take!("notify", args.notify, cfg.notify);
    take!("sysid", args.sysid, cfg.sysid);
    take!("compid", args.compid, cfg.compid);
    take!("on_alert", args.on_alert, cfg.on_alert.map(Some));
    take!(
        "on_alert_timeout",
        args.on_alert_timeout,
        cfg.on_alert_timeout
    );
    take!("alerts_log", args.alerts_log, cfg.alerts_log.map(Some));
    take!("rules", args.judge.rules, cfg.rules);
    take!("model", args.judge.model, cfg.model.map(Some));
    take!("window", args.judge.window, cfg.window);
    take!("threshold", args.judge.threshold, cfg.threshold);
    take!("hysteresis", args.judge.hysteresis, cfg.hysteresis);
    take!("no_request", args.src.no_request, cfg.no_request);
    let rate = cfg
        .rate
        .map(|r| parse_rate(&r.to_string()).map_err(|e| bad("rate", e)));
    take!("rate", args.src.rate, rate.transpose()?);
    let reconnect = cfg
        .reconnect_for
        .map(|r| parse_reconnect_for(&r.as_arg()).map_err(|e| bad("reconnect_for", e)));
    take!(
        "reconnect_for",
        args.src.reconnect_for,
        reconnect.transpose()?
    );
    Ok(())
}

fn cmd_watch(mut args: WatchArgs, m: &clap::ArgMatches) -> anyhow::Result<ExitCode> {
    use radd::watch::{AlertEvent, AlertsLog, CommandHook, Notifiers, Notify, StatusText};
    apply_watch_config(&mut args, m)?;
    let t = args.on_alert_timeout;
    anyhow::ensure!(
        t.is_finite() && t > 0.0 && t <= 86_400.0,
        "--on-alert-timeout must be above 0 and at most 86400 seconds, not {t}"
    );
    let cfg = args.judge.engine_config()?;
    let mut engine = radd::engine::Engine::new(&cfg)?;
    let mut notifiers = Notifiers::default();
    if let Some(path) = &args.alerts_log {
        notifiers.alerts_log = Some(AlertsLog::open(path)?);
    }
    let mut stream = open_stream(&args.src)?;
    if args.notify.contains(&Notify::Statustext) {
        let link = stream.link().ok_or_else(|| {
            anyhow::anyhow!(
                "--notify statustext needs a live link (tcp:, udpin:, …), not a file: {}",
                stream.describe()
            )
        })?;
        notifiers.statustext = Some(StatusText::new(link, args.sysid, args.compid));
    }
    if let Some(cmd) = &args.on_alert {
        notifiers.hook = Some(CommandHook::start(
            cmd.clone(),
            std::time::Duration::from_secs_f64(t),
            |e| eprintln!("radd: {e}"),
        )?);
    }
    let mut out = io::stdout().lock();
    let mut raised = false;
    let mut last_recv = f64::NAN;
    judge_stream(&mut stream, &mut engine, |judged, change| {
        last_recv = judged.row.recv_t;
        let (alert, state) = match &change {
            Some(radd::decide::Change::Raised(a)) => (a, "raised"),
            Some(radd::decide::Change::Cleared(a)) => (a, "cleared"),
            None => return Ok(()),
        };
        raised |= state == "raised";
        let ev = AlertEvent {
            alert,
            state,
            recv_t: judged.row.recv_t,
            wall_t: radd::watch::wall_now(),
        };
        notifiers.notify(&ev, |e| eprintln!("radd: {e}"));
        writeln!(out, "{}", output::alert_line(alert, state))?;
        out.flush()?;
        Ok(())
    })?;
    if let Some(open) = engine.finish() {
        let ev = AlertEvent {
            alert: &open,
            state: "open",
            recv_t: last_recv,
            wall_t: radd::watch::wall_now(),
        };
        notifiers.notify(&ev, |e| eprintln!("radd: {e}"));
        writeln!(out, "{}", output::alert_line(&open, "open"))?;
    }
    out.flush()?;
    // Waits for queued hooks (each within its timeout) before the summary.
    drop(notifiers);
    summary(&stream);
    Ok(judged_exit_code(stream.rows(), raised))
}

/// Judges every row of a stream, reporting what is not a row, until it ends or Ctrl-C:
/// the loop `check` and `watch` share.
fn judge_stream(
    stream: &mut RowStream,
    engine: &mut radd::engine::Engine,
    mut on_row: impl FnMut(radd::decide::Judged, Option<radd::decide::Change>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    for item in stream.by_ref() {
        if radd::stop_requested() {
            break;
        }
        let Item::Row(row) = item else {
            report(&item);
            continue;
        };
        let (judged, change) = engine.step(*row);
        on_row(judged, change)?;
    }
    Ok(())
}

/// 2 when nothing could be read, 1 when an alert was raised, else 0.
fn judged_exit_code(rows: u64, raised: bool) -> ExitCode {
    if rows == 0 {
        ExitCode::from(EXIT_ERROR)
    } else if raised {
        ExitCode::from(EXIT_ALERT)
    } else {
        ExitCode::SUCCESS
    }
}

fn write_csv_line(out: &mut impl Write, fields: &[String]) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::with_capacity(256));
    w.write_record(fields)?;
    out.write_all(&w.into_inner().map_err(|e| e.into_error())?)
}

fn cmd_eval(args: EvalArgs) -> anyhow::Result<ExitCode> {
    let cfg = args.judge.engine_config()?;
    let (manifest, base) = radd::eval::load_manifest(&args.manifest)?;
    let models: Vec<String> = radd::ensemble::model::MODELS
        .iter()
        .map(|m| m.to_string())
        .collect();
    let report = radd::eval::evaluate(
        &manifest,
        &base,
        cfg.window,
        1.0 / args.rate,
        &models,
        |path| radd::engine::judge_file(path, &cfg, args.rate, |p| eprintln!("radd: {p}")),
    )?;
    let mut out = io::stdout().lock();
    match args.format {
        EvalFormat::Table => write!(out, "{}", radd::eval::render_table(&report))?,
        EvalFormat::Json => writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?,
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_replay(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    let opts = radd::replay::ReplayOptions {
        speed: args.speed,
        looped: args.looped,
    };
    let stats = radd::replay::serve(&args.log, &args.serve, opts, |note| {
        eprintln!("radd: {note}")
    })?;
    eprintln!(
        "radd: sent {} frames in {} pass(es); {} fell due with no client connected",
        stats.sent, stats.passes, stats.dropped
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_rows(args: RowsArgs) -> anyhow::Result<ExitCode> {
    let mut stream = open_stream(&args.src)?;
    let live = args.src.follow || ingest::live::is_address(&args.src.source);
    let mut out = BufWriter::new(io::stdout().lock());
    let mut csv =
        (args.format == Format::Csv).then(|| csv::Writer::from_writer(Vec::with_capacity(4096)));
    if let Some(w) = csv.as_mut() {
        w.write_record(output::csv_header())?;
    }
    for item in stream.by_ref() {
        if radd::stop_requested() {
            break;
        }
        let Item::Row(row) = item else {
            report(&item);
            continue;
        };
        match csv.as_mut() {
            Some(w) => {
                w.write_record(output::csv_record(&row))?;
                let buf = std::mem::replace(w, csv::Writer::from_writer(Vec::with_capacity(4096)));
                out.write_all(&buf.into_inner().map_err(|e| e.into_error())?)?;
            }
            None => output::write_jsonl(&mut out, &output::row_json(&row))?,
        }
        if live {
            out.flush()?;
        }
    }
    out.flush()?;
    summary(&stream);
    Ok(if stream.rows() == 0 {
        ExitCode::from(EXIT_ERROR)
    } else {
        ExitCode::SUCCESS
    })
}

/// Turns rows into judged rows for the screen: the same engine `radd check` runs.
fn judge_fn(
    args: &TuiArgs,
) -> anyhow::Result<impl FnMut(radd::telemetry::Row) -> radd::decide::Judged + Send + 'static> {
    let mut judge = radd::engine::Judge::new(&radd::engine::EngineConfig {
        rules: args.rules.clone(),
        model: args.model.clone(),
        window: radd::decide::default_window(),
    })?;
    Ok(move |row| judge.judge(row))
}

fn tui_options(
    mode: radd::tui::Mode,
    source: String,
    args: &TuiArgs,
) -> anyhow::Result<radd::tui::Options> {
    use std::io::IsTerminal;
    if !io::stdout().is_terminal() {
        anyhow::bail!(
            "the viewer draws on a terminal and stdout is not one; `radd rows` writes rows to a pipe"
        );
    }
    if args.history == 0 {
        anyhow::bail!("--history must keep at least one row");
    }
    let window = radd::decide::WindowConfig::new(
        args.window,
        args.threshold,
        radd::decide::DEFAULT_HYSTERESIS,
    )
    .map_err(anyhow::Error::msg)?;
    let theme = radd::tui::theme::configured(args.theme.as_deref()).map_err(anyhow::Error::msg)?;
    Ok(radd::tui::Options {
        mode,
        source,
        window,
        theme,
        no_color: radd::tui::theme::no_color_requested(),
        history: match mode {
            radd::tui::Mode::Review => usize::MAX,
            radd::tui::Mode::Live => args.history,
        },
    })
}

fn cmd_view(mut args: ViewArgs, mode: radd::tui::Mode) -> anyhow::Result<ExitCode> {
    if mode == radd::tui::Mode::Live && !ingest::live::is_address(&args.src.source) {
        // `tail` of a file follows it as it grows.
        args.src.follow = true;
    }
    let judge = judge_fn(&args.tui)?;
    let stream = open_stream(&args.src)?;
    let options = tui_options(mode, stream.describe(), &args.tui)?;
    let feed = radd::tui::judge_source(stream, judge);
    radd::tui::run(options, feed)?;
    Ok(ExitCode::SUCCESS)
}

fn cmd_demo(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let judge = judge_fn(&args.tui)?;
    let source = radd::tui::demo_source();
    let stream = RowStream::new(source, AssemblerConfig { rate_hz: args.rate });
    let options = tui_options(radd::tui::Mode::Review, stream.describe(), &args.tui)?;
    let feed = radd::tui::judge_source(stream, judge);
    radd::tui::run(options, feed)?;
    Ok(ExitCode::SUCCESS)
}

fn cmd_rules_lint(files: &[std::path::PathBuf]) -> anyhow::Result<ExitCode> {
    let mut bad = false;
    for f in files {
        match radd::rules::file::parse_file(f) {
            Ok(rules) => eprintln!(
                "{}: {} rules, ok",
                radd::text::sanitize(&f.display().to_string()),
                rules.len()
            ),
            Err(e) => {
                bad = true;
                eprintln!("{}", radd::text::sanitize_lines(&e.to_string()));
            }
        }
    }
    if !bad && files.len() > 1 {
        // Ids must also be unique across the files checked together.
        if let Err(e) = radd::rules::RuleSet::load(files) {
            bad = true;
            eprintln!("{}", radd::text::sanitize_lines(&e.to_string()));
        }
    }
    Ok(if bad {
        ExitCode::from(EXIT_ERROR)
    } else {
        ExitCode::SUCCESS
    })
}

fn cmd_mine(args: MineArgs) -> anyhow::Result<ExitCode> {
    use radd::rules::mine;
    let mut config = mine::MineConfig {
        bins: args.bins,
        min_support: args.min_support,
        min_confidence: args.min_confidence,
        margin: args.margin,
        jackknife: args.jackknife,
        min_flights: args.min_flights,
        ..Default::default()
    };
    for spec in &args.floors {
        let parsed = spec
            .split_once('=')
            .and_then(|(u, v)| v.trim().parse::<f64>().ok().map(|v| (u.trim(), v)));
        match parsed {
            Some((unit, v)) if v.is_finite() && v >= 0.0 => config.set_floor(unit, v),
            _ => {
                anyhow::bail!("--floor {spec}: expected UNIT=VALUE with VALUE >= 0, e.g. rad=0.05")
            }
        }
    }
    if let Some(names) = &args.fields {
        config.fields = names
            .iter()
            .map(|n| {
                radd::telemetry::Field::from_name(n)
                    .ok_or_else(|| anyhow::anyhow!("--fields: unknown field `{n}`"))
            })
            .collect::<anyhow::Result<_>>()?;
    }
    anyhow::ensure!(
        (0.0..=1.0).contains(&config.min_confidence),
        "--min-confidence must be within 0..1"
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&config.min_support),
        "--min-support must be within 0..1"
    );
    anyhow::ensure!(
        config.margin.is_finite() && config.margin >= 0.0,
        "--margin must be 0 or more"
    );
    anyhow::ensure!(
        config.jackknife.is_finite() && config.jackknife >= 0.0,
        "--jackknife must be 0 or more"
    );
    anyhow::ensure!(config.bins >= 1, "--bins must be at least 1");
    let mut flights = Vec::with_capacity(args.logs.len());
    for log in &args.logs {
        let flight = mine::read_flight(std::path::Path::new(log))?;
        for p in &flight.problems {
            eprintln!("radd: {p}");
        }
        anyhow::ensure!(!flight.rows.is_empty(), "{log}: no rows");
        flights.push(flight);
    }
    let command = mine::command_line(&args.logs, &args.output.display().to_string(), &config);
    let mined = mine::mine(&flights, &config, &command);
    let text = mine::to_toml(&mined);
    std::fs::write(&args.output, text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.output.display()))?;
    eprintln!(
        "radd: {} rules from {} flights written to {}",
        mined.rules.len(),
        flights.len(),
        args.output.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_train(args: TrainArgs) -> anyhow::Result<ExitCode> {
    use radd::ensemble::{Model, TrainConfig, VoteConfig, read_flight};
    let mut cfg = TrainConfig {
        features: radd::ensemble::features::parse_feature_list(&args.features)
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
    if let Some(w) = args.weights {
        cfg.vote.weights.copy_from_slice(&w);
    }
    cfg.kmeans.k = args.k;
    cfg.dbscan.eps = args.eps;
    let flights = args
        .logs
        .iter()
        .map(|p| read_flight(p))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let command: Vec<String> = std::env::args().map(|a| radd::text::sanitize(&a)).collect();
    let model = Model::train(&flights, &cfg, &command.join(" "))?;
    model.save(&args.output)?;
    let p = &model.provenance;
    eprintln!(
        "radd: trained on {} rows of {} flights, thresholds from {} rows of {} held-back flights; wrote {}",
        p.rows,
        p.flights.len(),
        p.calibration_rows,
        p.calibration_flights.len(),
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
    Ok(ExitCode::SUCCESS)
}

fn cmd_score(args: ScoreArgs) -> anyhow::Result<ExitCode> {
    use radd::ensemble::Model;
    let loaded = args.model.as_deref().map(Model::load).transpose()?;
    let model = loaded.as_ref().unwrap_or_else(|| Model::builtin_ref());
    let mut scorer = model.scorer();
    let mut stream = open_stream(&args.src)?;
    let live = args.src.follow || ingest::live::is_address(&args.src.source);
    let mut out = BufWriter::new(io::stdout().lock());
    let mut alerts = 0u64;
    for item in stream.by_ref() {
        if radd::stop_requested() {
            break;
        }
        let Item::Row(row) = item else {
            report(&item);
            continue;
        };
        let v = scorer.score(&row);
        alerts += u64::from(v.anomalous);
        let mut line = serde_json::Map::new();
        line.insert("t".into(), row.t.into());
        line.insert("phase".into(), row.phase.name().into());
        line.insert("explain".into(), v.explain().into());
        line.insert("verdict".into(), serde_json::to_value(&v)?);
        output::write_jsonl(&mut out, &line)?;
        if live {
            out.flush()?;
        }
    }
    out.flush()?;
    summary(&stream);
    eprintln!(
        "radd: {alerts} of {} rows anomalous by the ensemble",
        stream.rows()
    );
    Ok(if stream.rows() == 0 {
        ExitCode::from(EXIT_ERROR)
    } else if alerts > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
