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
/// alert, in one of the [`Format`]s, straight from the structs into one buffered writer.
pub struct Sink<W: Write> {
    out: Out<W>,
    alerts_only: bool,
    /// Flush after every row: a live link's reader wants each line as it happens.
    live: bool,
    /// The log every JSON line names, when one run judges many.
    file: Option<String>,
}

enum Out<W: Write> {
    Table(table::TableOut<W>),
    Jsonl(json::JsonlOut<W>),
    Csv(Box<csv::CsvOut<W>>),
}

impl<W: Write> Sink<W> {
    /// Writes the CSV header the format needs, if any.
    ///
    /// # Errors
    /// `out` cannot be written.
    pub fn new(out: W, format: Format, alerts_only: bool, live: bool) -> io::Result<Sink<W>> {
        let out = match format {
            Format::Table => {
                let mut table = table::TableOut::new(out);
                if !alerts_only {
                    table.header()?;
                }
                Out::Table(table)
            }
            Format::Jsonl => Out::Jsonl(json::JsonlOut::new(out)),
            Format::Csv => {
                let mut csv = csv::CsvOut::new(out);
                if alerts_only {
                    csv.record(&csv::alert_csv_header())?;
                } else {
                    csv.record(&csv::judged_csv_header())?;
                }
                Out::Csv(Box::new(csv))
            }
        };
        Ok(Sink {
            out,
            alerts_only,
            live,
            file: None,
        })
    }

    /// Every JSON line names `file` (`"file"`): one run judging many logs into one stream.
    #[must_use]
    pub fn tagged(mut self, file: String) -> Sink<W> {
        self.file = Some(file);
        self
    }

    /// The writer, for a caller that writes its own lines after the stream's.
    ///
    /// # Errors
    /// The last CSV records cannot be written.
    pub fn into_inner(self) -> io::Result<W> {
        match self.out {
            Out::Table(table) => Ok(table.into_inner()),
            Out::Jsonl(out) => Ok(out.into_inner()),
            Out::Csv(csv) => csv.into_inner(),
        }
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn row(&mut self, j: &Judged) -> io::Result<()> {
        if !self.alerts_only {
            match &mut self.out {
                Out::Jsonl(out) => out.write(&json::JudgedLine {
                    judged: j,
                    file: self.file.as_deref(),
                })?,
                Out::Table(table) => table.judged(j)?,
                Out::Csv(csv) => csv.judged(j)?,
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
        match &mut self.out {
            Out::Jsonl(out) => {
                let mut line = json::alert_json(a, state);
                if let Some(file) = &self.file {
                    line.insert("file".into(), file.as_str().into());
                }
                out.write(&line)
            }
            Out::Table(table) => table.line(&table::alert_line(a, state)),
            Out::Csv(csv) if self.alerts_only => csv.record(&csv::alert_csv_record(a, state)),
            Out::Csv(_) => {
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
            self.flush()?;
        }
        Ok(())
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn flush(&mut self) -> io::Result<()> {
        match &mut self.out {
            Out::Table(table) => table.flush(),
            Out::Jsonl(out) => out.flush(),
            Out::Csv(csv) => csv.flush(),
        }
    }
}
