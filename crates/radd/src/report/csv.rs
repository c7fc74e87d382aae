//! CSV: rows and judged rows (every field a column), and alerts.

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

pub fn csv_record(row: &Row) -> Vec<String> {
    let mut rec = vec![
        format_num(row.t),
        format_num(row.recv_t),
        row.phase.name().to_string(),
        row.mode.clone().unwrap_or_default(),
        row.armed
            .map(|a| if a { "1" } else { "0" }.to_string())
            .unwrap_or_default(),
        if row.gap_before { "1" } else { "0" }.to_string(),
        row.boot.to_string(),
        format_num(row.boot_t),
    ];
    rec.extend(
        FIELDS
            .iter()
            .map(|f| row.get(f.field).map(format_num).unwrap_or_default()),
    );
    rec.push(
        row.events
            .iter()
            .map(|e| e.text.as_str())
            .collect::<Vec<_>>()
            .join(" | "),
    );
    rec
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

pub fn judged_csv_record(j: &Judged) -> Vec<String> {
    let d = &j.decision;
    let mut rec = csv_record(&j.row);
    rec.push(if d.anomalous() { "1" } else { "0" }.into());
    rec.push(d.cell.name().into());
    rec.push(
        d.violations
            .iter()
            .map(|v| v.rule.as_str())
            .collect::<Vec<_>>()
            .join(" "),
    );
    rec.push(
        d.votes
            .iter()
            .map(|v| format!("{}={}", v.model, if v.anomalous { "A" } else { "n" }))
            .collect::<Vec<_>>()
            .join(" "),
    );
    rec
}

/// CSV columns of an alert.
pub fn alert_csv_header() -> Vec<String> {
    [
        "state", "start", "end", "onset", "phases", "reasons", "rows", "kind", "severity",
        "summary",
    ]
    .map(String::from)
    .to_vec()
}

/// An alert as a CSV record: state, start, end, onset, phases, reasons, rows, kind,
/// severity, summary.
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
    ]
}

/// Writes one record, quoted as CSV needs.
///
/// # Errors
/// `out` cannot be written.
pub fn write_line(out: &mut impl Write, fields: &[String]) -> io::Result<()> {
    let mut w = ::csv::Writer::from_writer(Vec::with_capacity(256));
    w.write_record(fields)?;
    out.write_all(&w.into_inner().map_err(csv::IntoInnerError::into_error)?)
}
