//! One human line per judged row and per alert (`--format table`).

use std::io::{self, Write};

use radd_core::judge::engine::{NO_ENSEMBLE, PROFILE_SET_ASIDE};
use radd_core::judge::matrix::Judged;
use radd_core::judge::window::{Alert, AlertKind, AlertState};
use radd_tui::format::fmt_t;

/// `--format table`: a header, then one human line per judged row, written straight to
/// the writer. Times are `m:ss.s`, as on the TUI.
pub struct TableOut<W: Write> {
    out: W,
    /// Why the last row was not scored: said on the first row of each run of rows it
    /// holds for, not on every one of them.
    not_scored: Option<String>,
}

/// The header of the row lines.
pub const TABLE_HEADER: &str = "    time  phase             outcome           why";

impl<W: Write> TableOut<W> {
    pub fn new(out: W) -> TableOut<W> {
        TableOut {
            out,
            not_scored: None,
        }
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn header(&mut self) -> io::Result<()> {
        writeln!(self.out, "{TABLE_HEADER}")
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn judged(&mut self, j: &Judged) -> io::Result<()> {
        let d = &j.decision;
        let out = &mut self.out;
        write!(
            out,
            "{:>8}  {:<16}  {:<16}  ",
            fmt_t(j.row.t),
            j.row.phase.name(),
            d.cell.name()
        )?;
        let mut first = true;
        let mut sep = |out: &mut W| -> io::Result<()> {
            if !std::mem::take(&mut first) {
                out.write_all(b"; ")?;
            }
            Ok(())
        };
        for v in &d.violations {
            sep(out)?;
            write!(out, "{}: {}", v.rule, v.text)?;
        }
        if d.ensemble_anomalous {
            sep(out)?;
            out.write_all(b"ensemble: ")?;
            for (i, m) in d.anomalous_models().enumerate() {
                if i > 0 {
                    out.write_all(b", ")?;
                }
                out.write_all(m.as_bytes())?;
            }
        }
        // With no ensemble, or the profile's set aside, every row would say so (stderr says it
        // once); the rows say only what is particular to them.
        let reason = d
            .not_scored
            .as_deref()
            .filter(|r| *r != NO_ENSEMBLE && *r != PROFILE_SET_ASIDE);
        if reason != self.not_scored.as_deref() {
            if let Some(reason) = reason {
                sep(out)?;
                write!(out, "not scored from here on: {reason}")?;
            }
            self.not_scored = reason.map(str::to_string);
        }
        out.write_all(b"\n")
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn line(&mut self, text: &str) -> io::Result<()> {
        writeln!(self.out, "{text}")
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

/// An alert in one line: when, where, how serious, and its summary — the top reasons in
/// words (the full evidence is in the JSON) — with the autopilot's own warnings quoted.
pub fn alert_line(a: &Alert, state: AlertState) -> String {
    if a.kind == AlertKind::Silence {
        return silence_line(a, state);
    }
    let phases: Vec<&str> = a.phases.iter().map(|p| p.name()).collect();
    let mut why = a.headline();
    if !a.autopilot.is_empty() {
        let quoted: Vec<String> = a
            .autopilot
            .iter()
            .map(|e| format!("\"{}\"", e.text))
            .collect();
        why.push_str(&format!(" — autopilot: {}", quoted.join(", ")));
    }
    let severity = a.severity.name();
    match (state, a.end) {
        (AlertState::Raised, _) => format!(
            "ALERT raised at {} (onset {}) in {}, {severity}: {why}",
            fmt_t(a.start),
            fmt_t(a.onset),
            phases.join(", "),
        ),
        (AlertState::Escalated, _) => format!(
            "ALERT now {severity} at {}, raised at {} in {}: {why}",
            fmt_t(a.escalated.unwrap_or(a.start)),
            fmt_t(a.start),
            phases.join(", "),
        ),
        (_, Some(end)) => format!(
            "ALERT cleared at {}, raised at {}, {} rows, phases {}: {why}",
            fmt_t(end),
            fmt_t(a.start),
            a.rows,
            phases.join(", "),
        ),
        _ => format!(
            "ALERT still open at the end, raised at {}, {} rows, phases {}, {severity}: {why}",
            fmt_t(a.start),
            a.rows,
            phases.join(", "),
        ),
    }
}

/// A silence alert: what went quiet, since when, for how long.
fn silence_line(a: &Alert, state: AlertState) -> String {
    let silent: Vec<&str> = a
        .reasons
        .keys()
        .map(|k| k.strip_prefix("silence.").unwrap_or(k))
        .collect();
    let silent = silent.join(", ");
    let phase = a.phases.first().map_or("", |p| p.name());
    match (state, a.end) {
        _ if state.sounds() => format!(
            "ALERT raised at {} (onset {}) in {phase}: the vehicle is silent: no {silent} (critical)",
            fmt_t(a.start),
            fmt_t(a.onset)
        ),
        (_, Some(end)) => format!(
            "ALERT cleared at {}, raised at {}: the vehicle speaks again after {:.1} s without {silent}",
            fmt_t(end),
            fmt_t(a.start),
            end - a.onset
        ),
        _ => format!(
            "ALERT still open at the end, raised at {}: the vehicle is silent: no {silent} since {}",
            fmt_t(a.start),
            fmt_t(a.onset)
        ),
    }
}
