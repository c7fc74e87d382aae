//! JSON lines: rows, judged rows and alerts, in the versioned schema.

use std::io::{self, Write};

use radd_core::judge::ensemble::Verdict;
use radd_core::judge::matrix::Judged;
use radd_core::judge::window::{Alert, AlertState};
use radd_core::telemetry::Row;
use serde_json::{Map, Value, json};

/// Version of the JSON line schema; bumped on any incompatible change.
pub const JSON_SCHEMA_VERSION: u32 = 1;

pub fn num(v: f64) -> Value {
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
    obj.insert("armed_by".into(), json!(row.armed_by));
    obj.insert("gap_before".into(), json!(row.gap_before));
    obj.insert("boot".into(), json!(row.boot));
    obj.insert("boot_t".into(), num(row.boot_t));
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

/// Writes one object as a line.
///
/// # Errors
/// `out` cannot be written.
pub fn write_jsonl(out: &mut impl Write, obj: &Map<String, Value>) -> io::Result<()> {
    serde_json::to_writer(&mut *out, obj)?;
    out.write_all(b"\n")
}

/// A judged row: the row's JSON plus its decision (`anomalous`, `cell`, violations, votes).
pub fn judged_json(j: &Judged) -> Map<String, Value> {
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

/// An alert line: `raised`, `cleared`, or `open` for one still open when the stream ended.
pub fn alert_json(a: &Alert, state: AlertState) -> Map<String, Value> {
    let mut obj = Map::new();
    obj.insert("type".into(), json!("alert"));
    obj.insert("version".into(), json!(JSON_SCHEMA_VERSION));
    obj.insert("state".into(), json!(state.name()));
    obj.insert("kind".into(), json!(a.kind.name()));
    obj.insert("severity".into(), json!(a.severity.name()));
    obj.insert("start".into(), num(a.start));
    obj.insert("end".into(), a.end.map_or(Value::Null, num));
    obj.insert("onset".into(), num(a.onset));
    obj.insert(
        "phases".into(),
        json!(a.phases.iter().map(|p| p.name()).collect::<Vec<_>>()),
    );
    obj.insert("reasons".into(), json!(a.reasons));
    obj.insert("rows".into(), json!(a.rows));
    obj.insert("summary".into(), json!(a.summary));
    obj.insert(
        "autopilot".into(),
        Value::Array(
            a.autopilot
                .iter()
                .map(|e| json!({"t": num(e.t), "severity": e.severity, "text": e.text}))
                .collect(),
        ),
    );
    obj
}

/// One row's ensemble verdict (`radd score`): its time, phase, the verdict in one line and
/// in full.
///
/// # Errors
/// The verdict cannot be turned into JSON.
pub fn verdict_json(row: &Row, v: &Verdict) -> serde_json::Result<Map<String, Value>> {
    let mut line = Map::new();
    line.insert("t".into(), row.t.into());
    line.insert("phase".into(), row.phase.name().into());
    line.insert("explain".into(), v.explain().into());
    line.insert("verdict".into(), serde_json::to_value(v)?);
    Ok(line)
}
