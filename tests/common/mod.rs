//! Shared by the integration tests: the fixture flights' labels and their rows.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use radd::ingest::{self, Event, OpenOptions, Source};
use radd::pipeline::{Item, RowStream};
use radd::telemetry::{AssemblerConfig, Phase, Row};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
pub struct Labels {
    pub flights: Vec<Flight>,
}

#[derive(Debug, Deserialize)]
pub struct Flight {
    pub file: String,
    pub kind: String,
    pub mission: Mission,
    pub faults: Vec<Fault>,
    pub key_events: Vec<KeyEvent>,
}

#[derive(Debug, Deserialize)]
pub struct Mission {
    pub items: Vec<String>,
    pub alt_m: f64,
}

#[derive(Debug, Deserialize)]
pub struct Fault {
    pub kind: String,
    pub start_boot_ms: u64,
    pub end_boot_ms: Option<u64>,
}

#[derive(Debug, Deserialize)]
pub struct KeyEvent {
    pub event: String,
    pub boot_ms: u64,
    pub mode: Option<String>,
    pub seq: Option<u32>,
}

pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

pub fn labels() -> Labels {
    let text = std::fs::read_to_string(fixtures().join("sitl/labels.json")).expect("labels.json");
    serde_json::from_str(&text).expect("labels.json parses")
}

pub fn flight(file: &str) -> Flight {
    labels()
        .flights
        .into_iter()
        .find(|f| f.file == file)
        .unwrap_or_else(|| panic!("{file} not in labels"))
}

/// Rows of a file through the same pipeline every command uses.
pub fn rows_of(path: &Path) -> Vec<Row> {
    let source = ingest::open_file(path, &OpenOptions::default()).expect("open");
    RowStream::new(source, AssemblerConfig::default())
        .filter_map(|item| match item {
            Item::Row(r) => Some(*r),
            _ => None,
        })
        .collect()
}

/// Every decoded message of a tlog, for tests that need a reference computed from the raw
/// messages rather than from rows.
pub fn messages_of(path: &Path) -> Vec<ingest::TimedMessage> {
    let mut source = ingest::tlog::TlogSource::open(path, false).expect("open");
    let mut out = Vec::new();
    while let Some(ev) = source.next_event() {
        if let Event::Message(m) = ev {
            out.push(m);
        }
    }
    out
}

/// Whether python3 with pymavlink (the peer nobody here wrote) can run. Tests that need it
/// skip without it, except under `CI=true`, where `.ci/run` installs it and a missing one
/// is a failure.
pub fn pymavlink_available() -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import pymavlink"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert_ne!(
            std::env::var("CI").as_deref(),
            Ok("true"),
            "python3 with pymavlink is needed (.ci/run installs it)"
        );
        eprintln!("skipped: python3 with pymavlink is not available");
    }
    ok
}

/// The crate's root, where the fixtures are.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A loopback TCP port nobody listens on right now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// (phase, first row time) of each run of equal phases.
pub fn phase_runs(rows: &[Row]) -> Vec<(Phase, f64)> {
    let mut out: Vec<(Phase, f64)> = Vec::new();
    for r in rows {
        if out.last().is_none_or(|(p, _)| *p != r.phase) {
            out.push((r.phase, r.t));
        }
    }
    out
}
