//! The paper's CSV rows (and radd's own `rows --format csv` output), mapped by column name.
//! Columns radd does not know are reported once and ignored; fields the file lacks stay
//! missing; a value that does not parse is reported with its line and column and left
//! missing, and the rest of the row is kept.

use std::fs::File;
use std::io::{self, BufReader};
use std::path::Path;

use super::{Event, Location, Problem, Source, SourceStats};
use crate::telemetry::{Field, Phase, Row};

/// Longest record accepted; a longer line is reported and skipped rather than buffered.
pub const MAX_RECORD_BYTES: usize = 1 << 20;

enum Column {
    Field(Field),
    Time,
    ClockTime,
    Mode,
    Phase,
    Armed,
    Ignored,
}

pub struct CsvSource {
    origin: String,
    reader: csv::Reader<BufReader<File>>,
    columns: Vec<Column>,
    header_problem: Option<Problem>,
    stats: SourceStats,
    last_clock: Option<f64>,
    day_offset: f64,
    first_time: Option<f64>,
    record: csv::ByteRecord,
    finished: bool,
    pending: Vec<Event>,
}

impl CsvSource {
    pub fn open(path: &Path) -> io::Result<CsvSource> {
        let origin = crate::text::sanitize(&path.display().to_string());
        let file = File::open(path)?;
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .trim(csv::Trim::All)
            .buffer_capacity(64 * 1024)
            .from_reader(BufReader::new(file));
        let headers = reader
            .byte_headers()
            .map_err(|e| {
                io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!("cannot read the CSV header: {e}"),
                )
            })?
            .clone();
        let mut ignored = Vec::new();
        let columns = headers
            .iter()
            .map(|h| {
                let name = String::from_utf8_lossy(h);
                match name.as_ref() {
                    "t" => Column::Time,
                    "time_stamp" | "timestamp" => Column::ClockTime,
                    "MODE" | "mode" => Column::Mode,
                    "PHASE" | "phase" => Column::Phase,
                    "armed" => Column::Armed,
                    other => match Field::from_name(other) {
                        Some(f) => Column::Field(f),
                        None => {
                            ignored.push(crate::text::sanitize(other));
                            Column::Ignored
                        }
                    },
                }
            })
            .collect::<Vec<_>>();
        if !columns.iter().any(|c| matches!(c, Column::Field(_))) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "the CSV header names no telemetry column radd knows (expected e.g. roll,pitch,yaw,…)",
            ));
        }
        let header_problem = (!ignored.is_empty()).then(|| Problem {
            origin: origin.clone(),
            at: Location::Line(1),
            what: format!("columns radd does not use: {}", ignored.join(", ")),
        });
        Ok(CsvSource {
            origin,
            reader,
            columns,
            header_problem,
            stats: SourceStats::default(),
            last_clock: None,
            day_offset: 0.0,
            first_time: None,
            record: csv::ByteRecord::new(),
            finished: false,
            pending: Vec::new(),
        })
    }

    fn problem(&self, line: u64, what: String) -> Event {
        Event::Problem(Problem {
            origin: self.origin.clone(),
            at: Location::Line(line),
            what,
        })
    }

    /// Wall-clock `HH:MM:SS` becomes seconds, counting on past midnight.
    fn clock_seconds(&mut self, s: &str) -> Option<f64> {
        let parts: Vec<&str> = s.split(':').collect();
        let secs = match parts.as_slice() {
            [h, m, sec] => {
                h.parse::<f64>().ok()? * 3600.0
                    + m.parse::<f64>().ok()? * 60.0
                    + sec.parse::<f64>().ok()?
            }
            [single] => single.parse::<f64>().ok()?,
            _ => return None,
        };
        if let Some(last) = self.last_clock {
            if secs + 12.0 * 3600.0 < last {
                self.day_offset += 86_400.0;
            }
        }
        self.last_clock = Some(secs);
        Some(secs + self.day_offset)
    }

    fn parse_record(&mut self, line: u64) -> (Row, Vec<Event>) {
        let mut problems = Vec::new();
        let mut row = Row::empty(f64::NAN);
        let record = std::mem::take(&mut self.record);
        if record.len() != self.columns.len() {
            problems.push(self.problem(
                line,
                format!(
                    "{} values where the header has {} columns",
                    record.len(),
                    self.columns.len()
                ),
            ));
        }
        for (i, raw) in record.iter().enumerate() {
            let Some(col) = self.columns.get(i) else {
                break;
            };
            let text = String::from_utf8_lossy(raw);
            let text = text.trim();
            if text.is_empty() {
                continue;
            }
            match col {
                Column::Field(f) => match text.parse::<f64>() {
                    Ok(v) if v.is_finite() => row.set(*f, v),
                    _ => problems.push(self.problem(
                        line,
                        format!(
                            "column {} ({}): `{}` is not a number",
                            i + 1,
                            f.name(),
                            crate::text::sanitize(text)
                        ),
                    )),
                },
                Column::Time => match text.parse::<f64>() {
                    Ok(v) if v.is_finite() => row.t = v,
                    _ => problems.push(self.problem(
                        line,
                        format!(
                            "column {} (t): `{}` is not a time",
                            i + 1,
                            crate::text::sanitize(text)
                        ),
                    )),
                },
                Column::ClockTime => match self.clock_seconds(text) {
                    Some(v) => row.t = v,
                    None => problems.push(self.problem(
                        line,
                        format!(
                            "column {} (time_stamp): `{}` is not HH:MM:SS",
                            i + 1,
                            crate::text::sanitize(text)
                        ),
                    )),
                },
                Column::Mode => row.mode = Some(crate::text::sanitize(text)),
                Column::Phase => match Phase::from_name(text) {
                    Some(p) => {
                        row.phase = p;
                        row.phase_given = true;
                    }
                    None => problems.push(self.problem(
                        line,
                        format!(
                            "column {} (PHASE): `{}` is not a phase",
                            i + 1,
                            crate::text::sanitize(text)
                        ),
                    )),
                },
                Column::Armed => {
                    row.armed = matches!(text, "1" | "true" | "True" | "TRUE")
                        .then_some(true)
                        .or(Some(false))
                }
                Column::Ignored => {}
            }
        }
        self.record = record;
        (row, problems)
    }
}

impl Source for CsvSource {
    fn next_event(&mut self) -> Option<Event> {
        if let Some(p) = self.header_problem.take() {
            return Some(Event::Problem(p));
        }
        if let Some(ev) = self.pending.pop() {
            return Some(ev);
        }
        // Every arm returns: the loop only gives the early returns one shape.
        #[allow(clippy::never_loop)]
        loop {
            if self.finished {
                return None;
            }
            let line = self.reader.position().line() + 1;
            match self.reader.read_byte_record(&mut self.record) {
                Ok(false) => {
                    self.finished = true;
                    return None;
                }
                Ok(true) => {
                    self.stats.bytes = self.reader.position().byte();
                    if self.record.as_slice().len() > MAX_RECORD_BYTES {
                        return Some(self.problem(
                            line,
                            format!(
                                "a line of {} bytes is too long to be a telemetry row; skipped",
                                self.record.as_slice().len()
                            ),
                        ));
                    }
                    let (mut row, mut problems) = self.parse_record(line);
                    if row.t.is_nan() {
                        // No time column: rows are one period apart, as the paper's were.
                        row.t = self.stats.frames as f64;
                    }
                    let first = *self.first_time.get_or_insert(row.t);
                    row.t -= first;
                    self.stats.frames += 1;
                    problems.reverse();
                    self.pending = problems;
                    self.pending.insert(0, Event::Row(Box::new(row)));
                    return self.pending.pop();
                }
                Err(e) => {
                    self.stats.undecodable += 1;
                    if e.is_io_error() {
                        self.finished = true;
                    }
                    return Some(self.problem(line, format!("unreadable CSV: {e}")));
                }
            }
        }
    }

    fn describe(&self) -> String {
        self.origin.clone()
    }

    fn stats(&self) -> SourceStats {
        self.stats.clone()
    }
}
