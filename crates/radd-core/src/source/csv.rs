//! The paper's CSV rows (and radd's own `rows --format csv` output), mapped by column name.
//! Columns radd does not know are reported once and ignored; fields the file lacks stay
//! missing; a value that does not parse is reported with its line and column and left
//! missing, and the rest of the row is kept.

use std::collections::VecDeque;
use std::io::{self, BufRead, BufReader, Read};
use std::path::Path;
use std::sync::{Arc, Mutex};

use super::{Input, Source};
use crate::event::{Event, Location, Problem, SourceStats};
use crate::telemetry::{Field, Phase, Row};
use crate::vehicle::ArmedBy;

/// Longest line accepted; a longer one is reported and skipped without being buffered.
pub const MAX_RECORD_BYTES: usize = 1 << 20;

/// Hands the CSV parser whole lines of at most `max` bytes; a longer line is dropped as it
/// streams past (its line number noted), so a hostile file cannot make the parser buffer
/// it. Telemetry CSV has no quoted newlines, so a line is a record.
struct BoundedLines<R> {
    inner: BufReader<R>,
    max: usize,
    line: u64,
    pending: Vec<u8>,
    pos: usize,
    dropped: Arc<Mutex<Vec<(u64, usize)>>>,
}

impl<R: Read> BoundedLines<R> {
    /// Fills `pending` with the next acceptable line; false at end of input.
    fn next_line(&mut self) -> io::Result<bool> {
        self.pending.clear();
        self.pos = 0;
        loop {
            let buf = self.inner.fill_buf()?;
            if buf.is_empty() {
                return Ok(!self.pending.is_empty());
            }
            let (take, done) = match buf.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (buf.len(), false),
            };
            if self.pending.len() + take <= self.max {
                self.pending.extend_from_slice(&buf[..take]);
                self.inner.consume(take);
                if done {
                    self.line += 1;
                    return Ok(true);
                }
                continue;
            }
            // Too long: drop what was kept and everything up to the newline.
            let mut dropped = self.pending.len() + take;
            self.pending.clear();
            self.inner.consume(take);
            let mut finished = done;
            while !finished {
                let buf = self.inner.fill_buf()?;
                if buf.is_empty() {
                    break;
                }
                let (take, done) = match buf.iter().position(|&b| b == b'\n') {
                    Some(i) => (i + 1, true),
                    None => (buf.len(), false),
                };
                dropped += take;
                self.inner.consume(take);
                finished = done;
            }
            self.line += 1;
            if let Ok(mut d) = self.dropped.lock() {
                d.push((self.line, dropped));
            }
            // Keep line numbering intact for the parser: the dropped line becomes empty.
            self.pending.push(b'\n');
            return Ok(true);
        }
    }
}

impl<R: Read> Read for BoundedLines<R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        if self.pos >= self.pending.len() && !self.next_line()? {
            return Ok(0);
        }
        let n = out.len().min(self.pending.len() - self.pos);
        out[..n].copy_from_slice(&self.pending[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

enum Column {
    /// A row field, and the factor that turns the column's unit into the field's.
    Field(Field, f64),
    Time,
    ClockTime,
    Mode,
    Phase,
    Armed,
    Ignored,
}

/// The factor from a column of the paper's CSV (a `time_stamp` column) to radd's unit.
/// The paper's recorder wrote most MAVLink values as sent — GLOBAL_POSITION_INT's
/// altitude in millimetres and velocities in cm/s, NAV_CONTROLLER_OUTPUT's desired
/// attitude in degrees — and the others (attitude, lat/lon, VFR_HUD) already scaled.
fn paper_unit(field: Field) -> f64 {
    match field {
        Field::RelativeAlt | Field::AltMsl => 1e-3,
        Field::Vx | Field::Vy | Field::Vz => 1e-2,
        Field::NavRoll | Field::NavPitch => std::f64::consts::PI / 180.0,
        _ => 1.0,
    }
}

/// Reads the CSV from any reader; a file is [`CsvSource`].
pub struct CsvReader<R> {
    origin: String,
    reader: csv::Reader<BoundedLines<R>>,
    dropped: Arc<Mutex<Vec<(u64, usize)>>>,
    columns: Vec<Column>,
    header_problem: Option<Problem>,
    stats: SourceStats,
    last_clock: Option<f64>,
    day_offset: f64,
    first_time: Option<f64>,
    record: csv::ByteRecord,
    finished: bool,
    pending: VecDeque<Event>,
    /// The file has an `armed` column; without one the armed state is read from the
    /// throttle.
    has_armed: bool,
}

pub type CsvSource = CsvReader<Input>;

impl CsvReader<Input> {
    pub fn open(path: &Path) -> io::Result<CsvSource> {
        CsvReader::new(super::input::display_name(path), Input::open(path)?)
    }
}

/// Whether a text that [`super::sniff`] took for CSV is a log: its header names a column
/// radd knows. Other comma-separated text (a JSON file, notes) is not.
pub fn is_a_log(head: &[u8]) -> bool {
    CsvReader::new(String::new(), head).is_ok()
}

impl<R: Read> CsvReader<R> {
    /// Reads the header from `input`; `origin` names the input in problems.
    pub fn new(origin: String, input: R) -> io::Result<CsvReader<R>> {
        let dropped = Arc::new(Mutex::new(Vec::new()));
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            // Fields are trimmed where they are parsed; trimming them here too costs
            // a pass over every record.
            .trim(csv::Trim::Headers)
            .buffer_capacity(64 * 1024)
            .from_reader(BoundedLines {
                inner: BufReader::with_capacity(64 * 1024, input),
                max: MAX_RECORD_BYTES,
                line: 0,
                pending: Vec::new(),
                pos: 0,
                dropped: dropped.clone(),
            });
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
        let papers = headers
            .iter()
            .any(|h| h == b"time_stamp" || h == b"timestamp");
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
                        Some(f) => Column::Field(f, if papers { paper_unit(f) } else { 1.0 }),
                        None => {
                            ignored.push(crate::text::sanitize(other));
                            Column::Ignored
                        }
                    },
                }
            })
            .collect::<Vec<_>>();
        if !columns.iter().any(|c| matches!(c, Column::Field(..))) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "not a telemetry log: the CSV header names no column radd knows (expected e.g. roll,pitch,yaw,…)",
            ));
        }
        let header_problem = (!ignored.is_empty()).then(|| Problem {
            origin: origin.clone(),
            at: Location::Line(1),
            what: format!("columns radd does not use: {}", ignored.join(", ")),
        });
        let has_armed = columns.iter().any(|c| matches!(c, Column::Armed));
        Ok(CsvReader {
            origin,
            reader,
            dropped,
            columns,
            header_problem,
            stats: SourceStats::default(),
            last_clock: None,
            day_offset: 0.0,
            first_time: None,
            record: csv::ByteRecord::new(),
            finished: false,
            pending: VecDeque::new(),
            has_armed,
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
            // Numbers, nearly every field of every row, straight from the bytes; anything
            // else, and a number the fast path refuses, takes the path below.
            if let Column::Field(f, scale) = col {
                match fast_float2::parse::<f64, _>(raw.trim_ascii()) {
                    Ok(v) if v.is_finite() => {
                        row.set(*f, v * scale);
                        continue;
                    }
                    _ if raw.trim_ascii().is_empty() => continue,
                    _ => {}
                }
            }
            let text = match std::str::from_utf8(raw) {
                Ok(valid) => std::borrow::Cow::Borrowed(valid),
                Err(_) => String::from_utf8_lossy(raw),
            };
            let text = text.trim();
            if text.is_empty() {
                continue;
            }
            match col {
                Column::Field(f, scale) => match text.parse::<f64>() {
                    Ok(v) if v.is_finite() => row.set(*f, v * scale),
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
                        .or(Some(false));
                    row.armed_by = Some(ArmedBy::Column);
                }
                Column::Ignored => {}
            }
        }
        self.record = record;
        if !self.has_armed {
            // ArduPilot reports 0 % throttle while disarmed, and spins the motors at
            // once when armed: without an armed column the throttle says it.
            if let Some(throttle) = row.get(Field::Throttle) {
                row.armed = Some(throttle > 0.0);
                row.armed_by = Some(ArmedBy::FlightData);
            }
        }
        (row, problems)
    }
}

impl<R: Read + Send> Source for CsvReader<R> {
    /// The paper's rows, one a second: a window in seconds counts them so.
    fn own_rows_per_second(&self) -> Option<f64> {
        Some(1.0)
    }

    fn next_event(&mut self) -> Option<Event> {
        if let Some(p) = self.header_problem.take() {
            return Some(Event::Problem(p));
        }
        if let Ok(mut d) = self.dropped.lock() {
            for (line, len) in d.drain(..) {
                self.pending.push_back(Event::Problem(Problem {
                    origin: self.origin.clone(),
                    at: Location::Line(line),
                    what: format!("a line of {len} bytes is too long to be a telemetry row (limit {MAX_RECORD_BYTES}); skipped"),
                }));
            }
        }
        if let Some(ev) = self.pending.pop_front() {
            return Some(ev);
        }
        if self.finished {
            return None;
        }
        let line_before = self.reader.position().line();
        let read = self.reader.read_byte_record(&mut self.record);
        let line = self
            .record
            .position()
            .map_or(line_before, csv::Position::line);
        match read {
            Ok(false) => {
                self.finished = true;
                None
            }
            Ok(true) => {
                self.stats.bytes = self.reader.position().byte();
                if self.record.as_slice().len() > MAX_RECORD_BYTES {
                    let len = self.record.as_slice().len();
                    return Some(self.problem(
                        line,
                        format!("a line of {len} bytes is too long to be a telemetry row; skipped"),
                    ));
                }
                let (mut row, problems) = self.parse_record(line);
                if row.t.is_nan() {
                    // No time column: rows are one period apart, as the paper's were.
                    row.t = self.stats.frames as f64;
                }
                let first = *self.first_time.get_or_insert(row.t);
                row.t -= first;
                self.stats.frames += 1;
                self.pending.extend(problems);
                Some(Event::Row(Box::new(row)))
            }
            Err(e) => {
                self.stats.undecodable += 1;
                if e.is_io_error() {
                    self.finished = true;
                }
                Some(self.problem(line, format!("unreadable CSV: {e}")))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A number column reads every way of writing a number as std's parser does, and
    /// refuses what it refuses, whichever path the text takes.
    #[test]
    fn numbers_read_as_std_reads_them() {
        let texts = [
            "0.5",
            " 0.5 ",
            "-1e3",
            "+2.5",
            ".5",
            "1.",
            "1e-7",
            "12345678901234567890",
            "0.1000000000000000055511151231257827",
            "4.9e-324",
            "1e309",
            "inf",
            "NaN",
            "x",
            "1,5",
            "0x10",
            "1e",
            "\u{a0}0.7",
            "٣",
        ];
        let mut csv = String::from("t,roll\n");
        for (i, t) in texts.iter().enumerate() {
            csv.push_str(&format!("{i},\"{t}\"\n"));
        }
        let mut reader = CsvReader::new("test.csv".into(), csv.as_bytes()).expect("header");
        let mut got = Vec::new();
        while let Some(ev) = reader.next_event() {
            if let Event::Row(row) = ev {
                got.push(row.get(Field::Roll));
            }
        }
        let want: Vec<Option<f64>> = texts
            .iter()
            .map(|t| t.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        assert_eq!(got, want);
    }
}
