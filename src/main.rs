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
