//! How a command ended, and the one mapping of that to the process's exit code.

use std::io::{self, Write};
use std::process::ExitCode;

use radd_core::text::sanitize_lines;

/// How a command ended, when it did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything read, nothing to report.
    Fine,
    /// An alert was raised (or, for `score`, a row was anomalous).
    Alert,
    /// Nothing could be read or judged (no row, or an invalid file for `rules lint`).
    Failed,
}

/// Exit codes: 0 fine, 1 an alert was raised, 2 an error.
pub const EXIT_ALERT: u8 = 1;
pub const EXIT_ERROR: u8 = 2;

/// The exit code of a command's result. An error is printed here (sanitised: errors quote
/// file paths and contents); a closed stdout (`radd check … | head`) is not an error.
pub fn exit_code(result: anyhow::Result<Outcome>) -> ExitCode {
    match result {
        Ok(Outcome::Fine) => ExitCode::SUCCESS,
        Ok(Outcome::Alert) => ExitCode::from(EXIT_ALERT),
        Ok(Outcome::Failed) => ExitCode::from(EXIT_ERROR),
        Err(e) => {
            if let Some(io) = e.downcast_ref::<io::Error>() {
                if io.kind() == io::ErrorKind::BrokenPipe {
                    return ExitCode::SUCCESS;
                }
            }
            // Not eprintln!: it panics when stderr is gone (a terminal that hung up).
            let _ = writeln!(io::stderr(), "radd: {}", sanitize_lines(&format!("{e:#}")));
            ExitCode::from(EXIT_ERROR)
        }
    }
}

/// The outcome of a judged stream: nothing read is a failure, an alert is an alert.
pub fn judged(rows: u64, alerted: bool) -> Outcome {
    if rows == 0 {
        Outcome::Failed
    } else if alerted {
        Outcome::Alert
    } else {
        Outcome::Fine
    }
}
