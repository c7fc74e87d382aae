//! How radd writes for machines and people: JSON lines, CSV and one-line tables, and the
//! [`Sink`] `check` and `watch` write judged rows and alerts through. The JSON schema is
//! versioned ([`json::JSON_SCHEMA_VERSION`]). `radd report`'s HTML page is [`html`].

pub mod csv;
pub mod html;
pub mod json;
mod svg;
pub mod table;

use std::io::{self, Write};

use radd_core::judge::matrix::Judged;
use radd_core::judge::window::{Alert, AlertState};

/// Output formats of a judged stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Jsonl,
    Csv,
}

/// Where a judged stream is written: each row (unless only alerts are asked for) and each
/// alert, in one of the [`Format`]s.
pub struct Sink<W: Write> {
    out: W,
    format: Format,
    alerts_only: bool,
    /// Flush after every row: a live link's reader wants each line as it happens.
    live: bool,
}

impl<W: Write> Sink<W> {
    /// Writes the CSV header the format needs, if any.
    ///
    /// # Errors
    /// `out` cannot be written.
    pub fn new(mut out: W, format: Format, alerts_only: bool, live: bool) -> io::Result<Sink<W>> {
        if format == Format::Csv {
            if alerts_only {
                csv::write_line(&mut out, &csv::alert_csv_header())?;
            } else {
                csv::write_line(&mut out, &csv::judged_csv_header())?;
            }
        }
        Ok(Sink {
            out,
            format,
            alerts_only,
            live,
        })
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn row(&mut self, j: &Judged) -> io::Result<()> {
        if !self.alerts_only {
            match self.format {
                Format::Jsonl => json::write_jsonl(&mut self.out, &json::judged_json(j))?,
                Format::Table => writeln!(self.out, "{}", table::judged_line(j))?,
                Format::Csv => csv::write_line(&mut self.out, &csv::judged_csv_record(j))?,
            }
        }
        Ok(())
    }

    /// An alert raised, cleared, or open at the end. In CSV with every row the columns
    /// are the rows', so the alert goes to stderr as its table line.
    ///
    /// # Errors
    /// `out` cannot be written.
    pub fn alert(&mut self, a: &Alert, state: AlertState) -> io::Result<()> {
        match self.format {
            Format::Jsonl => json::write_jsonl(&mut self.out, &json::alert_json(a, state)),
            Format::Table => writeln!(self.out, "{}", table::alert_line(a, state)),
            Format::Csv if self.alerts_only => {
                csv::write_line(&mut self.out, &csv::alert_csv_record(a, state))
            }
            Format::Csv => {
                eprintln!("radd: {}", table::alert_line(a, state));
                Ok(())
            }
        }
    }

    /// Ends a row: on a live stream, what was written goes out now.
    ///
    /// # Errors
    /// `out` cannot be written.
    pub fn end_row(&mut self) -> io::Result<()> {
        if self.live {
            self.out.flush()?;
        }
        Ok(())
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}
