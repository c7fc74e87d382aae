use std::io::{self, BufWriter, Write};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
    /// Work with rules files.
    #[command(subcommand)]
    Rules(RulesCommand),
    /// Mine range rules from normal flights with Apriori.
    Mine(MineArgs),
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
}

#[derive(clap::Args)]
struct RowsArgs {
    #[command(flatten)]
    src: SourceArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    format: Format,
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = ctrlc::set_handler(radd::request_stop) {
        eprintln!("radd: cannot catch Ctrl-C: {e}");
    }
    let result = match cli.command {
        Command::Rows(args) => cmd_rows(args),
        Command::Rules(RulesCommand::Lint { files }) => cmd_rules_lint(&files),
        Command::Mine(args) => cmd_mine(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            if let Some(io) = e.downcast_ref::<io::Error>() {
                if io.kind() == io::ErrorKind::BrokenPipe {
                    return ExitCode::SUCCESS;
                }
            }
            eprintln!("radd: {e:#}");
            ExitCode::from(EXIT_ERROR)
        }
    }
}

fn open_stream(src: &SourceArgs) -> anyhow::Result<RowStream> {
    let opts = OpenOptions { follow: src.follow, no_request: src.no_request };
    let source = ingest::open(&src.source, &opts)?;
    Ok(RowStream::new(source, AssemblerConfig { rate_hz: src.rate }))
}

fn report(item: &Item) {
    match item {
        Item::Problem(p) => eprintln!("radd: {p}"),
        Item::Connected(peer) => eprintln!("radd: connected to {peer}"),
        Item::Gap(reason) => eprintln!("radd: gap in the stream: {reason}"),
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

fn cmd_rows(args: RowsArgs) -> anyhow::Result<ExitCode> {
    let mut stream = open_stream(&args.src)?;
    let live = args.src.follow || ingest::live::is_address(&args.src.source);
    let mut out = BufWriter::new(io::stdout().lock());
    let mut csv = (args.format == Format::Csv).then(|| csv::Writer::from_writer(Vec::with_capacity(4096)));
    if let Some(w) = csv.as_mut() {
        w.write_record(output::csv_header())?;
    }
    while let Some(item) = stream.next() {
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
    Ok(if stream.rows() == 0 { ExitCode::from(EXIT_ERROR) } else { ExitCode::SUCCESS })
}

fn cmd_rules_lint(files: &[std::path::PathBuf]) -> anyhow::Result<ExitCode> {
    let mut bad = false;
    for f in files {
        match radd::rules::file::parse_file(f) {
            Ok(rules) => eprintln!("{}: {} rules, ok", f.display(), rules.len()),
            Err(e) => {
                bad = true;
                eprintln!("{e}");
            }
        }
    }
    if !bad && files.len() > 1 {
        // Ids must also be unique across the files checked together.
        if let Err(e) = radd::rules::RuleSet::load(files) {
            bad = true;
            eprintln!("{e}");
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
