//! One human line per judged row and per alert (`--format table`).

use std::io::{self, Write};

use radd_core::judge::engine::{NO_ENSEMBLE, PROFILE_SET_ASIDE};
use radd_core::judge::matrix::Judged;
use radd_core::judge::window::{Alert, AlertKind, AlertState};

/// One human line per judged row for `--format table`, written straight to `out`.
///
/// # Errors
/// `out` cannot be written.
pub fn write_judged_line(out: &mut impl Write, j: &Judged) -> io::Result<()> {
    let d = &j.decision;
    write!(
        out,
        "{:>8.1}  {:<16}  {:<16}  ",
        j.row.t,
        j.row.phase.name(),
        d.cell.name()
    )?;
    let mut first = true;
    let mut sep = |out: &mut dyn Write| -> io::Result<()> {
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
    if let Some(reason) = d
        .not_scored
        .as_deref()
        .filter(|r| *r != NO_ENSEMBLE && *r != PROFILE_SET_ASIDE)
    {
        sep(out)?;
        write!(out, "not scored: {reason}")?;
    }
    out.write_all(b"\n")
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
            "ALERT raised at {:.1} s (onset {:.1} s) in {}, {severity}: {why}",
            a.start,
            a.onset,
            phases.join(", "),
        ),
        (_, Some(end)) => format!(
            "ALERT cleared at {end:.1} s, raised at {:.1} s, {} rows, phases {}: {why}",
            a.start,
            a.rows,
            phases.join(", "),
        ),
        _ => format!(
            "ALERT still open at the end, raised at {:.1} s, {} rows, phases {}, {severity}: {why}",
            a.start,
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
        (AlertState::Raised, _) => format!(
            "ALERT raised at {:.1} s (onset {:.1} s) in {phase}: the vehicle is silent: no {silent} (critical)",
            a.start, a.onset
        ),
        (_, Some(end)) => format!(
            "ALERT cleared at {end:.1} s, raised at {:.1} s: the vehicle speaks again after {:.1} s without {silent}",
            a.start,
            end - a.onset
        ),
        _ => format!(
            "ALERT still open at the end, raised at {:.1} s: the vehicle is silent: no {silent} since {:.1} s",
            a.start, a.onset
        ),
    }
}
