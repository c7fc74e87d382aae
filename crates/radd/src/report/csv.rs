//! CSV: rows and judged rows (every field a column), and alerts.

use std::fmt::Write as _;
use std::io::{self, Write};

use radd_core::judge::matrix::Judged;
use radd_core::judge::window::{Alert, AlertState};
use radd_core::telemetry::{FIELDS, Row};

/// Shortest text that reads back as the same f64.
pub fn format_num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

/// CSV columns for rows: time, phase and state first, then every field in table order.
pub fn csv_header() -> Vec<String> {
    let mut cols: Vec<String> = [
        "t",
        "recv_t",
        "phase",
        "mode",
        "armed",
        "gap_before",
        "boot",
        "boot_t",
    ]
    .iter()
    .map(std::string::ToString::to_string)
    .collect();
    cols.extend(FIELDS.iter().map(|f| f.name.to_string()));
    cols.push("events".into());
    cols
}

/// Writes CSV records — rows, judged rows, alerts — into one writer, each number
/// formatted into one reused buffer: no String per field, no writer per line.
pub struct CsvOut<W: Write> {
    w: ::csv::Writer<W>,
    text: String,
}

impl<W: Write> CsvOut<W> {
    pub fn new(out: W) -> CsvOut<W> {
        CsvOut {
            w: ::csv::Writer::from_writer(out),
            text: String::with_capacity(64),
        }
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn record(&mut self, fields: &[String]) -> io::Result<()> {
        Ok(self.w.write_record(fields)?)
    }

    /// A row: the columns of [`csv_header`].
    ///
    /// # Errors
    /// `out` cannot be written.
    pub fn row(&mut self, row: &Row) -> io::Result<()> {
        self.row_fields(row)?;
        Ok(self.w.write_record(None::<&[u8]>)?)
    }

    /// A judged row: the columns of [`judged_csv_header`].
    ///
    /// # Errors
    /// `out` cannot be written.
    pub fn judged(&mut self, j: &Judged) -> io::Result<()> {
        let d = &j.decision;
        self.row_fields(&j.row)?;
        self.w.write_field(if d.anomalous() { "1" } else { "0" })?;
        self.w.write_field(d.cell.name())?;
        self.text.clear();
        for (i, v) in d.violations.iter().enumerate() {
            if i > 0 {
                self.text.push(' ');
            }
            self.text.push_str(&v.rule);
        }
        self.w.write_field(&self.text)?;
        self.text.clear();
        for (i, v) in d.votes.iter().enumerate() {
            if i > 0 {
                self.text.push(' ');
            }
            self.text.push_str(&v.model);
            self.text.push_str(if v.anomalous { "=A" } else { "=n" });
        }
        self.w.write_field(&self.text)?;
        Ok(self.w.write_record(None::<&[u8]>)?)
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn flush(&mut self) -> io::Result<()> {
        self.w.flush()
    }

    /// The writer, everything written flushed into it.
    ///
    /// # Errors
    /// The last records cannot be written.
    pub fn into_inner(self) -> io::Result<W> {
        self.w
            .into_inner()
            .map_err(::csv::IntoInnerError::into_error)
    }

    fn row_fields(&mut self, row: &Row) -> io::Result<()> {
        self.num(row.t)?;
        self.num(row.recv_t)?;
        self.w.write_field(row.phase.name())?;
        self.w
            .write_field(row.mode.as_deref().unwrap_or_default())?;
        self.w.write_field(match row.armed {
            Some(true) => "1",
            Some(false) => "0",
            None => "",
        })?;
        self.w.write_field(if row.gap_before { "1" } else { "0" })?;
        self.text.clear();
        let _ = write!(self.text, "{}", row.boot);
        self.w.write_field(&self.text)?;
        self.num(row.boot_t)?;
        for f in FIELDS {
            self.num(row.get(f.field).unwrap_or(f64::NAN))?;
        }
        self.text.clear();
        for (i, e) in row.events.iter().enumerate() {
            if i > 0 {
                self.text.push_str(" | ");
            }
            self.text.push_str(&e.text);
        }
        Ok(self.w.write_field(&self.text)?)
    }

    /// A number as [`format_num`] writes it.
    fn num(&mut self, v: f64) -> io::Result<()> {
        self.text.clear();
        if !v.is_nan() {
            let _ = write!(self.text, "{v}");
        }
        Ok(self.w.write_field(&self.text)?)
    }
}

/// CSV columns of a judged row (the row's own columns first).
pub fn judged_csv_header() -> Vec<String> {
    let mut h = csv_header();
    h.extend(
        ["anomalous", "cell", "violations", "votes"]
            .iter()
            .map(std::string::ToString::to_string),
    );
    h
}

/// CSV columns of an alert.
pub fn alert_csv_header() -> Vec<String> {
    [
        "state",
        "start",
        "end",
        "onset",
        "phases",
        "reasons",
        "rows",
        "kind",
        "severity",
        "summary",
        "escalated",
    ]
    .map(String::from)
    .to_vec()
}

/// An alert as a CSV record: state, start, end, onset, phases, reasons, rows, kind,
/// severity, summary, escalated.
pub fn alert_csv_record(a: &Alert, state: AlertState) -> Vec<String> {
    vec![
        state.name().to_string(),
        format_num(a.start),
        a.end.map(format_num).unwrap_or_default(),
        format_num(a.onset),
        a.phases
            .iter()
            .map(|p| p.name())
            .collect::<Vec<_>>()
            .join(" | "),
        a.reasons
            .iter()
            .map(|(k, n)| format!("{k}={n}"))
            .collect::<Vec<_>>()
            .join(" "),
        a.rows.to_string(),
        a.kind.name().to_string(),
        a.severity.name().to_string(),
        a.summary.join("; "),
        a.escalated.map(format_num).unwrap_or_default(),
    ]
}
