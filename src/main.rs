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

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = ctrlc::set_handler(radd::request_stop) {
        eprintln!("radd: cannot catch Ctrl-C: {e}");
    }
    let result = match cli.command {
        Command::Rows(args) => cmd_rows(args),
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
    eprintln!("radd: {alerts} of {} rows anomalous by the ensemble", stream.rows());
    Ok(if stream.rows() == 0 {
        ExitCode::from(EXIT_ERROR)
    } else if alerts > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
