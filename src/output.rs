//! How rows are written for machines: JSON lines and CSV. The JSON schema is versioned
//! (see README, "JSON output").

use std::io::{self, Write};

use serde_json::{Map, Value, json};

use crate::telemetry::{FIELDS, Row};

/// Version of the JSON line schema; bumped on any incompatible change.
pub const JSON_SCHEMA_VERSION: u32 = 1;

/// Output formats a command can print.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Csv,
    Jsonl,
}

fn num(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// A row as a JSON object (`"type": "row"`); numeric fields that are missing are left out.
pub fn row_json(row: &Row) -> Map<String, Value> {
    let mut values = Map::new();
    for (field, v) in row.present() {
        values.insert(field.name().to_string(), num(v));
    }
    let mut obj = Map::new();
    obj.insert("type".into(), json!("row"));
    obj.insert("version".into(), json!(JSON_SCHEMA_VERSION));
    obj.insert("t".into(), num(row.t));
    obj.insert("recv_t".into(), num(row.recv_t));
    obj.insert("phase".into(), json!(row.phase.name()));
    obj.insert("mode".into(), json!(row.mode));
    obj.insert("armed".into(), json!(row.armed));
    obj.insert("gap_before".into(), json!(row.gap_before));
    obj.insert("values".into(), Value::Object(values));
    obj.insert(
        "events".into(),
        serde_json::to_value(&row.events).unwrap_or(Value::Null),
    );
    obj.insert(
        "latencies".into(),
        serde_json::to_value(&row.latencies).unwrap_or(Value::Null),
    );
    obj.insert(
        "gaps".into(),
        serde_json::to_value(&row.gaps).unwrap_or(Value::Null),
    );
    obj
}

pub fn write_jsonl(out: &mut impl Write, obj: &Map<String, Value>) -> io::Result<()> {
    serde_json::to_writer(&mut *out, obj)?;
    out.write_all(b"\n")
}

/// CSV columns for rows: time, phase and state first, then every field in table order.
pub fn csv_header() -> Vec<String> {
    let mut cols: Vec<String> = ["t", "recv_t", "phase", "mode", "armed", "gap_before"]
        .iter()
        .map(|s| s.to_string())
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

/// Shortest text that reads back as the same f64.
pub fn format_num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

/// A judged row: the row's JSON plus its decision (`anomalous`, `cell`, violations, votes).
pub fn judged_json(j: &crate::decide::Judged) -> Map<String, Value> {
    let mut obj = row_json(&j.row);
    let d = &j.decision;
    obj.insert("anomalous".into(), json!(d.anomalous()));
    obj.insert("cell".into(), json!(d.cell.name()));
    obj.insert(
        "violations".into(),
        serde_json::to_value(&d.violations).unwrap_or(Value::Null),
    );
    obj.insert("rules_checked".into(), json!(d.rules_checked));
    obj.insert("rules_not_checked".into(), json!(d.rules_not_checked));
    obj.insert(
        "votes".into(),
        serde_json::to_value(&d.votes).unwrap_or(Value::Null),
    );
    obj.insert("ensemble_anomalous".into(), json!(d.ensemble_anomalous));
    obj.insert("not_scored".into(), json!(d.not_scored));
    obj
}

/// An alert line: `state` is `raised`, `cleared`, or `open` for one still open when the
/// stream ended.
pub fn alert_json(a: &crate::decide::Alert, state: &str) -> Map<String, Value> {
    let mut obj = Map::new();
    obj.insert("type".into(), json!("alert"));
    obj.insert("version".into(), json!(JSON_SCHEMA_VERSION));
    obj.insert("state".into(), json!(state));
    obj.insert("start".into(), num(a.start));
    obj.insert("end".into(), a.end.map_or(Value::Null, num));
    obj.insert("onset".into(), num(a.onset));
    obj.insert(
        "phases".into(),
        json!(a.phases.iter().map(|p| p.name()).collect::<Vec<_>>()),
    );
    obj.insert("reasons".into(), json!(a.reasons));
    obj.insert("rows".into(), json!(a.rows));
    obj
}

/// CSV columns of a judged row (the row's own columns first).
pub fn judged_csv_header() -> Vec<String> {
    let mut h = csv_header();
    h.extend(
        ["anomalous", "cell", "violations", "votes"]
            .iter()
            .map(|s| s.to_string()),
    );
    h
}

pub fn judged_csv_record(j: &crate::decide::Judged) -> Vec<String> {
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

/// One human line per judged row for `--format table`.
pub fn judged_line(j: &crate::decide::Judged) -> String {
    let d = &j.decision;
    let mut why: Vec<String> = d
        .violations
        .iter()
        .map(|v| format!("{}: {}", v.rule, v.text))
        .collect();
    if d.ensemble_anomalous {
        let models: Vec<&str> = d
            .votes
            .iter()
            .filter(|v| v.anomalous)
            .map(|v| v.model.as_str())
            .collect();
        why.push(format!("ensemble: {}", models.join(", ")));
    }
    if let Some(reason) = &d.not_scored {
        why.push(format!("not scored: {reason}"));
    }
    format!(
        "{:>8.1}  {:<16}  {:<16}  {}",
        j.row.t,
        j.row.phase.name(),
        d.cell.name(),
        why.join("; ")
    )
}

pub fn alert_line(a: &crate::decide::Alert, state: &str) -> String {
    let reasons: Vec<String> = a.reasons.iter().map(|(k, n)| format!("{k}×{n}")).collect();
    let phases: Vec<&str> = a.phases.iter().map(|p| p.name()).collect();
    match (state, a.end) {
        ("raised", _) => format!(
            "ALERT raised at {:.1} s (onset {:.1} s) in {}: {}",
            a.start,
            a.onset,
            phases.join(", "),
            reasons.join(" ")
        ),
        (_, Some(end)) => format!(
            "ALERT cleared at {end:.1} s, raised at {:.1} s, {} rows, phases {}: {}",
            a.start,
            a.rows,
            phases.join(", "),
            reasons.join(" ")
        ),
        _ => format!(
            "ALERT still open at the end, raised at {:.1} s, {} rows, phases {}: {}",
            a.start,
            a.rows,
            phases.join(", "),
            reasons.join(" ")
        ),
    }
}

/// An alert as a CSV record: state, start, end, onset, phases, reasons, rows.
pub fn alert_csv_record(a: &crate::decide::Alert, state: &str) -> Vec<String> {
    vec![
        state.to_string(),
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
    ]
}
