//! `radd rows`: the fixed-rate rows of a log or a link, each with its phase.

use std::io::{self, BufWriter, Write};

use radd_core::StopToken;
use radd_core::stream::for_each_row;

use super::outcome::Outcome;
use super::stream::{DEFAULT_GIVE_UP, Say, is_live, open_stream, rate_for, report_note, summary};
use crate::cli::{RowsArgs, RowsFormat};
use crate::report::{csv, json};

enum RowsOut<W: Write> {
    Csv(Box<csv::CsvOut<W>>),
    Jsonl(json::JsonlOut<W>),
}

impl<W: Write> RowsOut<W> {
    fn flush(&mut self) -> io::Result<()> {
        match self {
            RowsOut::Csv(csv) => csv.flush(),
            RowsOut::Jsonl(out) => out.flush(),
        }
    }
}

/// # Errors
/// The source cannot be opened, or stdout cannot be written.
pub fn run(args: &RowsArgs, stop: &StopToken) -> anyhow::Result<Outcome> {
    let mut stream = open_stream(
        &args.src,
        rate_for(args.src.rate, None),
        stop,
        Some(DEFAULT_GIVE_UP),
    )?;
    let live = is_live(&args.src);
    let out = BufWriter::new(io::stdout().lock());
    let mut out = match args.format {
        RowsFormat::Csv => RowsOut::Csv(Box::new(csv::CsvOut::new(out))),
        RowsFormat::Jsonl => RowsOut::Jsonl(json::JsonlOut::new(out)),
    };
    // The CSV header goes out with the first row: a source with no rows prints nothing.
    let mut header = args.format == RowsFormat::Csv;
    let mut say = Say::stderr(args.src.problems.verbose);
    for_each_row(
        &mut stream,
        stop,
        |row| {
            match &mut out {
                RowsOut::Csv(csv) => {
                    if std::mem::take(&mut header) {
                        csv.record(&csv::csv_header())?;
                    }
                    csv.row(&row)?;
                }
                RowsOut::Jsonl(out) => out.write(&json::RowLine(&row))?,
            }
            if live {
                out.flush()?;
            }
            Ok::<(), io::Error>(())
        },
        |note| {
            report_note(&note, &mut say);
            Ok(())
        },
    )?;
    out.flush()?;
    summary(&stream, &mut say);
    Ok(if stream.rows() == 0 {
        Outcome::Failed
    } else {
        Outcome::Fine
    })
}
