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
