//! `radd check LOG...` / `radd check DIR`: many logs judged at once, one per core, each
//! told in one line (or its JSON records, each naming its file) in the order given, and a
//! total. A log that cannot be read is said so in its line; the others are judged all
//! the same.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde_json::json;

use radd_core::StopToken;
use radd_core::judge::engine::Judge;
use radd_core::judge::window::{Alert, AlertState, SeverityFilter};
use radd_core::source::{FileKind, sniff};
use radd_core::telemetry::Phase;
use radd_core::text::{count, sanitize};
use radd_tui::format::fmt_t;

use super::outcome::{EXIT_ALERT, EXIT_ERROR, Outcome};
use super::stream::{DEFAULT_GIVE_UP, Judgement, Say, judge_stream, open_judged_with};
use crate::cli::{CheckArgs, SourceArgs};
use crate::report::json::JsonlOut;
use crate::report::{Format, Sink, csv};

/// What one log came to.
struct LogReport {
    file: String,
    /// `None`: the log could not be opened (the reason is in `error`).
    facts: Option<LogFacts>,
    error: Option<String>,
    /// The log's JSON records, each naming its file (`--format jsonl`).
    records: Vec<u8>,
    /// What the log's stream said for people: problems, vehicle, armed evidence.
    said: Vec<String>,
}

struct LogFacts {
    vehicle: String,
    rows: u64,
    /// Flight time covered by the rows (s).
    duration: f64,
    /// Each phase once, in the order first seen.
    phases: Vec<Phase>,
    /// Every alert once, as it ended (cleared, or open at the end of the log).
    alerts: Vec<(Alert, AlertState)>,
}

impl LogReport {
    fn exit(&self) -> u8 {
        match &self.facts {
            Some(f) if f.rows > 0 && !f.alerts.is_empty() => EXIT_ALERT,
            Some(f) if f.rows > 0 => 0,
            _ => EXIT_ERROR,
        }
    }
}

/// Whether `check`'s arguments ask for many logs: more than one, a directory, or
/// `--per-log`.
pub fn wants_batch(args: &CheckArgs) -> bool {
    args.per_log || !args.more.is_empty() || Path::new(&args.src.source).is_dir()
}

/// # Errors
/// The engine cannot be set up, a link is named among logs, or stdout cannot be written.
pub fn run(args: &CheckArgs, stop: &StopToken) -> anyhow::Result<Outcome> {
    // Rules and model read once; each log is judged by a fresh clone of them, with a
    // window counted in that log's rows (a CSV's are its own).
    let judge = args.judge.judge()?;
    let mut named = vec![PathBuf::from(&args.src.source)];
    named.extend(args.more.iter().cloned());
    let Found { logs, unreadable } = find_logs(&named)?;
    let jobs = args.jobs.map_or(0, std::num::NonZeroUsize::get);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build()?;
    let progress = if io::stderr().is_terminal() {
        ProgressBar::new(logs.len() as u64).with_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} logs {elapsed} {wide_msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        )
    } else {
        ProgressBar::hidden()
    };
    let t0 = Instant::now();
    let mut out = BufWriter::new(io::stdout().lock());
    if args.format == Format::Csv {
        let mut w = csv::CsvOut::new(&mut out);
        w.record(&log_csv_header())?;
        w.flush()?;
    }
    let mut total = Total::default();
    for (file, why) in &unreadable {
        let report = LogReport {
            file: file.clone(),
            facts: None,
            error: Some(why.clone()),
            records: Vec::new(),
            said: Vec::new(),
        };
        emit(&mut out, args.format, &report, &mut total)?;
    }
    let (tx, rx) = mpsc::channel::<(usize, LogReport)>();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let (logs, judge) = (&logs, &judge);
        scope.spawn(move || {
            pool.install(|| {
                logs.par_iter()
                    .enumerate()
                    .for_each_with(tx, |tx, (i, path)| {
                        if !stop.is_stopped() {
                            let _ = tx.send((i, judge_log(path, args, judge.clone(), stop)));
                        }
                    });
            });
        });
        // Reports come as logs finish; they are told in the order the logs were named.
        let mut waiting = BTreeMap::new();
        let mut next = 0;
        for (i, report) in rx {
            progress.inc(1);
            progress.set_message(sanitize(&report.file));
            waiting.insert(i, report);
            while let Some(report) = waiting.remove(&next) {
                progress.suspend(|| emit(&mut out, args.format, &report, &mut total))?;
                next += 1;
            }
        }
        Ok(())
    })?;
    progress.finish_and_clear();
    total.seconds = t0.elapsed().as_secs_f64();
    write_total(&mut out, args.format, &total)?;
    out.flush()?;
    Ok(total.outcome())
}

/// What the arguments name: the logs, and the paths that could not be looked at, with why.
#[derive(Default)]
struct Found {
    logs: Vec<PathBuf>,
    unreadable: Vec<(String, String)>,
}

/// Files as given, directories searched (recursively, in name order) for files whose
/// first bytes are a log's.
fn find_logs(named: &[PathBuf]) -> anyhow::Result<Found> {
    let Found {
        mut logs,
        mut unreadable,
    } = Found::default();
    for path in named {
        let shown = path.display().to_string();
        if radd_core::source::live::is_address(&shown) || shown == "-" {
            anyhow::bail!(
                "{}: a link or stdin is judged on its own, not among other logs",
                sanitize(&shown)
            );
        }
        if !path.is_dir() {
            logs.push(path.clone());
            continue;
        }
        for entry in walkdir::WalkDir::new(path).sort_by_file_name() {
            match entry {
                Ok(e) if e.file_type().is_file() && looks_like_a_log(e.path()) => {
                    logs.push(e.into_path());
                }
                Ok(_) => {}
                Err(e) => {
                    let at = e.path().map_or(shown.clone(), |p| p.display().to_string());
                    unreadable.push((at, e.to_string()));
                }
            }
        }
    }
    Ok(Found { logs, unreadable })
}

/// A file in a searched directory counts when a reader knows its first bytes, and, for
/// text, when its CSV header names a column radd knows; others (notes, labels in JSON,
/// parameter files, pictures) are passed over.
fn looks_like_a_log(path: &Path) -> bool {
    let mut head = Vec::with_capacity(4096);
    File::open(path)
        .and_then(|f| f.take(4096).read_to_end(&mut head))
        .is_ok_and(|_| match sniff(&head) {
            Some(FileKind::Csv) => radd_core::source::csv::is_a_log(&head),
            kind => kind.is_some(),
        })
}

fn judge_log(path: &Path, args: &CheckArgs, judge: Judge, stop: &StopToken) -> LogReport {
    let file = path.display().to_string();
    let failed = |error: String, said: Vec<String>| LogReport {
        file: file.clone(),
        facts: None,
        error: Some(error),
        records: Vec::new(),
        said,
    };
    let src = SourceArgs {
        source: file.clone(),
        follow: false,
        ..args.src.clone()
    };
    let (mut engine, mut stream) =
        match open_judged_with(&src, &args.judge, judge, stop, Some(DEFAULT_GIVE_UP)) {
            Ok(s) => s,
            Err(e) => return failed(format!("{e:#}"), Vec::new()),
        };
    let mut say = Say::keep(args.src.problems.verbose);
    let records = Vec::new();
    let sink = Sink::new(records, Format::Jsonl, args.alerts_only, false);
    let mut sink = match sink {
        Ok(s) => s.tagged(file.clone()),
        Err(e) => return failed(e.to_string(), Vec::new()),
    };
    let jsonl = args.format == Format::Jsonl;
    let mut filter = SeverityFilter::new(args.min_severity);
    let mut phases = Vec::new();
    let mut alerts = Vec::new();
    let (mut first_t, mut last_t) = (None, 0.0);
    let judged = judge_stream(&mut stream, &mut engine, stop, &mut say, |j| {
        let change = match j {
            Judgement::Row(judged, change) => {
                if !phases.contains(&judged.row.phase) {
                    phases.push(judged.row.phase);
                }
                first_t.get_or_insert(judged.row.t);
                last_t = judged.row.t;
                if jsonl {
                    sink.row(&judged)?;
                }
                change
            }
            Judgement::Alert(change, _) => Some(change),
        };
        if let Some(change) = change.filter(|c| filter.pass(c.alert(), c.state())) {
            if jsonl {
                sink.alert(change.alert(), change.state())?;
            }
            if change.state() == AlertState::Cleared {
                alerts.push((change.alert().clone(), AlertState::Cleared));
            }
        }
        Ok(())
    });
    if let Err(e) = judged {
        return failed(format!("{e:#}"), say.into_kept());
    }
    for open in engine.finish() {
        if filter.pass(&open, AlertState::Open) {
            if jsonl {
                let _ = sink.alert(&open, AlertState::Open);
            }
            alerts.push((open, AlertState::Open));
        }
    }
    for line in super::stream::armed_evidence_lines(&stream) {
        say.line(&line);
    }
    let stats = stream.stats();
    if stats.skipped_bytes > 0 || stats.bad_crc > 0 {
        say.line(&format!(
            "{file}: {} bytes skipped, {} bad CRC",
            stats.skipped_bytes, stats.bad_crc
        ));
    }
    let records = match sink.into_inner() {
        Ok(r) => r,
        Err(e) => return failed(e.to_string(), say.into_kept()),
    };
    LogReport {
        facts: Some(LogFacts {
            vehicle: stream.vehicle().describe(),
            rows: stream.rows(),
            duration: first_t.map_or(0.0, |t0| last_t - t0),
            phases,
            alerts,
        }),
        error: (stream.rows() == 0).then(|| "no rows: nothing radd can judge".to_string()),
        file,
        records,
        said: say.into_kept(),
    }
}

#[derive(Default)]
struct Total {
    logs: u64,
    alerted: u64,
    unreadable: u64,
    rows: u64,
    flight_seconds: f64,
    seconds: f64,
}

impl Total {
    fn outcome(&self) -> Outcome {
        if self.unreadable > 0 {
            Outcome::Failed
        } else if self.alerted > 0 {
            Outcome::Alert
        } else {
            Outcome::Fine
        }
    }
}

fn emit(out: &mut impl Write, format: Format, r: &LogReport, total: &mut Total) -> io::Result<()> {
    total.logs += 1;
    match r.exit() {
        EXIT_ERROR => total.unreadable += 1,
        EXIT_ALERT => total.alerted += 1,
        _ => {}
    }
    if let Some(f) = &r.facts {
        total.rows += f.rows;
        total.flight_seconds += f.duration;
    }
    let mut stderr = io::stderr().lock();
    for line in &r.said {
        // Lines about the log that do not name it get its name first.
        if line.contains(&r.file) {
            let _ = writeln!(stderr, "radd: {line}");
        } else {
            let _ = writeln!(stderr, "radd: {}: {line}", sanitize(&r.file));
        }
    }
    match format {
        Format::Table => writeln!(out, "{}", log_line(r)),
        Format::Jsonl => {
            out.write_all(&r.records)?;
            JsonlOut::new(&mut *out).write(&log_json(r))
        }
        Format::Csv => {
            let mut w = csv::CsvOut::new(&mut *out);
            w.record(&log_csv_record(r))?;
            w.flush()
        }
    }
}

fn phase_list(f: &LogFacts) -> String {
    f.phases
        .iter()
        .map(|p| p.name())
        .collect::<Vec<_>>()
        .join(" > ")
}

fn alert_words(a: &Alert) -> String {
    format!(
        "{} at {}: {}",
        a.severity.name(),
        fmt_t(a.start),
        sanitize(&a.headline())
    )
}

/// One log in one line: file, vehicle, flight time, rows, phases, alerts, exit status.
fn log_line(r: &LogReport) -> String {
    let file = sanitize(&r.file);
    let Some(f) = r.facts.as_ref().filter(|f| f.rows > 0) else {
        let why = r.error.as_deref().unwrap_or("not read");
        return format!("{file}: not judged: {} [exit {EXIT_ERROR}]", sanitize(why));
    };
    let alerts = match f.alerts.len() {
        0 => "no alert".to_string(),
        n => format!(
            "{}: {}",
            count(n as u64, "alert", "alerts"),
            f.alerts
                .iter()
                .map(|(a, _)| alert_words(a))
                .collect::<Vec<_>>()
                .join(" | ")
        ),
    };
    format!(
        "{file}: {}, {}, {} rows, {}; {alerts} [exit {}]",
        sanitize(&f.vehicle),
        fmt_t(f.duration),
        f.rows,
        phase_list(f),
        r.exit()
    )
}

fn log_json(r: &LogReport) -> serde_json::Value {
    let facts = r.facts.as_ref();
    json!({
        "type": "log",
        "version": crate::report::json::JSON_SCHEMA_VERSION,
        "file": r.file,
        "vehicle": facts.map(|f| f.vehicle.as_str()),
        "rows": facts.map_or(0, |f| f.rows),
        "duration": facts.map(|f| f.duration),
        "phases": facts.map_or_else(Vec::new, |f| f.phases.iter().map(|p| p.name()).collect()),
        "alerts": facts.map_or_else(Vec::new, |f| f.alerts.iter().map(|(a, state)| json!({
            "state": state.name(),
            "severity": a.severity.name(),
            "start": a.start,
            "end": a.end,
            "summary": a.summary,
        })).collect()),
        "exit": r.exit(),
        "error": r.error,
    })
}

fn log_csv_header() -> Vec<String> {
    [
        "file", "vehicle", "duration", "rows", "phases", "alerts", "severity", "summary", "exit",
        "error",
    ]
    .map(String::from)
    .to_vec()
}

fn log_csv_record(r: &LogReport) -> Vec<String> {
    let facts = r.facts.as_ref();
    let worst = facts
        .and_then(|f| f.alerts.iter().map(|(a, _)| a.severity).max())
        .map_or("", |s| s.name());
    vec![
        sanitize(&r.file),
        facts.map(|f| f.vehicle.clone()).unwrap_or_default(),
        facts
            .map(|f| csv::format_num(f.duration))
            .unwrap_or_default(),
        facts.map_or(0, |f| f.rows).to_string(),
        facts.map(phase_list).unwrap_or_default(),
        facts.map_or(0, |f| f.alerts.len()).to_string(),
        worst.to_string(),
        facts
            .map(|f| {
                f.alerts
                    .iter()
                    .map(|(a, _)| alert_words(a))
                    .collect::<Vec<_>>()
                    .join(" | ")
            })
            .unwrap_or_default(),
        r.exit().to_string(),
        r.error.clone().unwrap_or_default(),
    ]
}

fn write_total(out: &mut impl Write, format: Format, t: &Total) -> io::Result<()> {
    match format {
        Format::Table => writeln!(
            out,
            "total: {} logs, {} alerted, {} not judged; {} rows, {} of flight, judged in {:.1} s",
            t.logs,
            t.alerted,
            t.unreadable,
            t.rows,
            fmt_t(t.flight_seconds),
            t.seconds
        ),
        Format::Jsonl => JsonlOut::new(&mut *out).write(&json!({
            "type": "total",
            "version": crate::report::json::JSON_SCHEMA_VERSION,
            "logs": t.logs,
            "alerted": t.alerted,
            "unreadable": t.unreadable,
            "rows": t.rows,
            "flight_seconds": t.flight_seconds,
            "seconds": t.seconds,
        })),
        // The CSV is one record per log; the total is the sum of its columns.
        Format::Csv => Ok(()),
    }
}
