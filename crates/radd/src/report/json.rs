//! JSON lines: rows, judged rows and alerts, in the versioned schema.

use std::io::{self, Write};

use std::sync::OnceLock;

use radd_core::judge::ensemble::Verdict;
use radd_core::judge::matrix::{Decision, Judged, Violation, Vote};
use radd_core::judge::window::{Alert, AlertState};
use radd_core::telemetry::{FIELDS, FieldInfo, Latency, MessageGap, Row, TextEvent};
use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};
use serde_json::{Map, Value, json};

/// Version of the JSON line schema; bumped on any incompatible change.
pub const JSON_SCHEMA_VERSION: u32 = 1;

pub fn num(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// A row as one JSON line (`"type": "row"`), serialised straight from the row: numeric
/// fields that are missing are left out. Keys are in name order in every object, nested
/// ones too (the schema's order since version 1).
pub struct RowLine<'a>(pub &'a Row);

/// A judged row as one JSON line: the row's keys plus its decision (`anomalous`, `cell`,
/// violations, votes), merged in name order.
pub struct JudgedLine<'a> {
    pub judged: &'a Judged,
    /// The log the row is from, when one run judges many (`"file"`).
    pub file: Option<&'a str>,
}

impl Serialize for RowLine<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        row_entries(s, self.0, None, None)
    }
}

impl Serialize for JudgedLine<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        row_entries(s, &self.judged.row, Some(&self.judged.decision), self.file)
    }
}

fn row_entries<S: Serializer>(
    s: S,
    row: &Row,
    d: Option<&Decision>,
    file: Option<&str>,
) -> Result<S::Ok, S::Error> {
    let mut m = s.serialize_map(None)?;
    if let Some(d) = d {
        m.serialize_entry("anomalous", &d.anomalous())?;
    }
    m.serialize_entry("armed", &row.armed)?;
    m.serialize_entry("armed_by", &row.armed_by)?;
    m.serialize_entry("boot", &row.boot)?;
    m.serialize_entry("boot_t", &row.boot_t)?;
    if let Some(d) = d {
        m.serialize_entry("cell", d.cell.name())?;
        m.serialize_entry("ensemble_anomalous", &d.ensemble_anomalous)?;
    }
    m.serialize_entry("events", &Each(&row.events, TextEventKeys))?;
    if let Some(file) = file {
        m.serialize_entry("file", file)?;
    }
    m.serialize_entry("gap_before", &row.gap_before)?;
    m.serialize_entry("gaps", &Each(&row.gaps, GapKeys))?;
    m.serialize_entry("latencies", &Each(&row.latencies, LatencyKeys))?;
    m.serialize_entry("mode", &row.mode)?;
    if let Some(d) = d {
        m.serialize_entry("most_unusual", &d.most_unusual)?;
        m.serialize_entry("not_scored", &d.not_scored)?;
    }
    m.serialize_entry("phase", row.phase.name())?;
    m.serialize_entry("recv_t", &row.recv_t)?;
    if let Some(d) = d {
        m.serialize_entry("rules_checked", &d.rules_checked)?;
        m.serialize_entry("rules_not_checked", &d.rules_not_checked)?;
    }
    m.serialize_entry("t", &row.t)?;
    m.serialize_entry("type", "row")?;
    m.serialize_entry("values", &Values(row))?;
    m.serialize_entry("version", &JSON_SCHEMA_VERSION)?;
    if let Some(d) = d {
        m.serialize_entry("violations", &Each(&d.violations, ViolationKeys))?;
        m.serialize_entry("votes", &Each(&d.votes, VoteKeys))?;
    }
    m.end()
}

/// The row's present fields by name.
struct Values<'a>(&'a Row);

impl Serialize for Values<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        static BY_NAME: OnceLock<Vec<&'static FieldInfo>> = OnceLock::new();
        let by_name = BY_NAME.get_or_init(|| {
            let mut v: Vec<&FieldInfo> = FIELDS.iter().collect();
            v.sort_by_key(|f| f.name);
            v
        });
        let mut m = s.serialize_map(None)?;
        for info in by_name {
            if let Some(v) = self.0.get(info.field) {
                m.serialize_entry(info.name, &v)?;
            }
        }
        m.end()
    }
}

/// How one nested record is written with its keys in name order; the core's types keep
/// their own field order for everything else they are serialised into.
trait Keys<T> {
    fn entries<M: SerializeMap>(&self, m: &mut M, item: &T) -> Result<(), M::Error>;
}

/// A list of records, each through its [`Keys`].
struct Each<'a, T, K>(&'a [T], K);

/// One record through its [`Keys`].
struct One<'a, T, K>(&'a T, &'a K);

impl<T, K: Keys<T>> Serialize for Each<'_, T, K> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(|item| One(item, &self.1)))
    }
}

impl<T, K: Keys<T>> Serialize for One<'_, T, K> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        self.1.entries(&mut m, self.0)?;
        m.end()
    }
}

struct TextEventKeys;
impl Keys<TextEvent> for TextEventKeys {
    fn entries<M: SerializeMap>(&self, m: &mut M, e: &TextEvent) -> Result<(), M::Error> {
        m.serialize_entry("severity", &e.severity)?;
        m.serialize_entry("t", &e.t)?;
        m.serialize_entry("text", &e.text)
    }
}

struct GapKeys;
impl Keys<MessageGap> for GapKeys {
    fn entries<M: SerializeMap>(&self, m: &mut M, g: &MessageGap) -> Result<(), M::Error> {
        m.serialize_entry("message", &g.message)?;
        m.serialize_entry("seconds", &g.seconds)
    }
}

struct LatencyKeys;
impl Keys<Latency> for LatencyKeys {
    fn entries<M: SerializeMap>(&self, m: &mut M, l: &Latency) -> Result<(), M::Error> {
        m.serialize_entry("answered", &l.answered)?;
        m.serialize_entry("request", &l.request)?;
        m.serialize_entry("response", &l.response)?;
        m.serialize_entry("seconds", &l.seconds)
    }
}

struct ViolationKeys;
impl Keys<Violation> for ViolationKeys {
    fn entries<M: SerializeMap>(&self, m: &mut M, v: &Violation) -> Result<(), M::Error> {
        m.serialize_entry("bound", &v.bound)?;
        m.serialize_entry("distance", &v.distance)?;
        m.serialize_entry("rule", &v.rule)?;
        m.serialize_entry("severity", &v.severity)?;
        m.serialize_entry("subject", &v.subject)?;
        m.serialize_entry("text", &v.text)?;
        m.serialize_entry("value", &v.value)
    }
}

struct VoteKeys;
impl Keys<Vote> for VoteKeys {
    fn entries<M: SerializeMap>(&self, m: &mut M, v: &Vote) -> Result<(), M::Error> {
        m.serialize_entry("anomalous", &v.anomalous)?;
        m.serialize_entry("model", &v.model)?;
        m.serialize_entry("score", &v.score)?;
        m.serialize_entry("threshold", &v.threshold)
    }
}

/// Writes JSON lines into one writer, each line serialised into one reused buffer first:
/// the writer sees one write per line, not one per key and value.
pub struct JsonlOut<W: Write> {
    out: W,
    line: Vec<u8>,
}

impl<W: Write> JsonlOut<W> {
    pub fn new(out: W) -> JsonlOut<W> {
        JsonlOut {
            out,
            line: Vec::with_capacity(4096),
        }
    }

    /// # Errors
    /// `out` cannot be written.
    pub fn write(&mut self, value: &impl Serialize) -> io::Result<()> {
        self.line.clear();
        serde_json::to_writer(&mut self.line, value)?;
        self.line.push(b'\n');
        self.out.write_all(&self.line)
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
    obj.insert("escalated".into(), a.escalated.map_or(Value::Null, num));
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
