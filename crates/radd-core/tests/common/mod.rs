//! Shared by the integration tests of every crate (each includes this file as its
//! `common` module): where the repository's files are, the fixture flights' labels and
//! their rows, and which test tools are present.
#![allow(dead_code)]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use radd_core::StopToken;
use radd_core::event::Event;
use radd_core::source::{self, OpenOptions, Source};
use radd_core::stream::{RowStream, for_each_row};
use radd_core::telemetry::{AssemblerConfig, Phase, Row};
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

/// The repository's root, where `fixtures/`, `rules/` and `examples/` are (every crate's
/// tests run in the crate's own directory, two below it).
pub fn root() -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    crate_dir
        .ancestors()
        .nth(2)
        .map_or_else(|| crate_dir.to_path_buf(), Path::to_path_buf)
}

/// The built-in model's file (the SITL quads' ensemble), for tests that judge with it:
/// no model is applied unless one is given.
pub fn builtin_model() -> PathBuf {
    root().join("crates/radd-core/src/judge/ensemble/default_model.json")
}

pub fn fixtures() -> PathBuf {
    root().join("fixtures")
}

/// A path under the repository's root.
pub fn at(relative: &str) -> PathBuf {
    root().join(relative)
}

/// A test peer script (pymavlink playing the other side).
pub fn peer(name: &str) -> PathBuf {
    root().join("crates/radd-core/tests/peers").join(name)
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
    rows_at(path, AssemblerConfig::default().rate_hz)
}

/// [`rows_of`] at `rate_hz` rows a second.
pub fn rows_at(path: &Path, rate_hz: f64) -> Vec<Row> {
    let source = source::open_file(path, &OpenOptions::default()).expect("open");
    let mut stream = RowStream::new(
        source,
        AssemblerConfig {
            rate_hz,
            ..AssemblerConfig::default()
        },
    );
    let mut rows = Vec::new();
    for_each_row(
        &mut stream,
        &StopToken::new(),
        |r| {
            rows.push(r);
            Ok::<(), ()>(())
        },
        |_| Ok(()),
    )
    .expect("rows");
    rows
}

/// Every decoded message of a tlog, for tests that need a reference computed from the raw
/// messages rather than from rows.
pub fn messages_of(path: &Path) -> Vec<radd_core::event::TimedMessage> {
    let mut source = source::tlog::TlogSource::open(path, None).expect("open");
    let mut out = Vec::new();
    while let Some(ev) = source.next_event() {
        if let Event::Message(m) = ev {
            out.push(m);
        }
    }
    out
}

/// A tool an environment-dependent test needs. Such tests are marked
/// `#[ignore = "needs …"]`: a plain `cargo test` lists each as ignored and counts them;
/// `cargo test -- --include-ignored` (the README's and CI's command) runs them, and then
/// [`require`] fails the test under `CI=true` when the tool is missing (`.ci/run` installs
/// them) and elsewhere skips it with one line saying so.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tool {
    /// tmux, to drive the real binary in a terminal.
    Tmux,
    /// python3 with pymavlink: ArduPilot's own MAVLink, the peer nobody here wrote.
    Pymavlink,
    /// GNU parallel, which the fleet example runs radd with.
    GnuParallel,
    /// python3 with duckdb and PyYAML: the fleet example's report, and its Kubernetes Job
    /// read as Kubernetes would.
    FleetPython,
    /// Debian's chromium, headless: a real browser reads `radd report`'s page.
    Chromium,
}

impl Tool {
    fn present(self) -> bool {
        let (program, args): (&str, &[&str]) = match self {
            Tool::Tmux => ("tmux", &["-V"]),
            Tool::Pymavlink => ("python3", &["-c", "import pymavlink"]),
            Tool::GnuParallel => ("parallel", &["--will-cite", "--version"]),
            Tool::FleetPython => ("python3", &["-c", "import duckdb, yaml"]),
            Tool::Chromium => ("chromium", &["--version"]),
        };
        std::process::Command::new(program)
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }

    fn name(self) -> &'static str {
        match self {
            Tool::Tmux => "tmux",
            Tool::Pymavlink => "python3 with pymavlink",
            Tool::GnuParallel => "GNU parallel",
            Tool::FleetPython => "python3 with duckdb and PyYAML",
            Tool::Chromium => "chromium",
        }
    }
}

/// Whether `tool` is there; see [`Tool`] for what a missing one does.
pub fn require(tool: Tool) -> bool {
    if tool.present() {
        return true;
    }
    let test = std::thread::current()
        .name()
        .unwrap_or("a test")
        .to_string();
    assert_ne!(
        std::env::var("CI").as_deref(),
        Ok("true"),
        "{test} needs {} (.ci/run installs it)",
        tool.name()
    );
    eprintln!(
        "skipped: {test}: needs {}, which is not installed",
        tool.name()
    );
    false
}

/// [`require`] of pymavlink.
pub fn pymavlink_available() -> bool {
    require(Tool::Pymavlink)
}

/// Makes a hostile input from a fixture flight with the team's generator
/// (`peers/trust.py SUBCOMMAND ARGS… -o OUT`, pymavlink); `None` when pymavlink is not
/// available (a failure under `CI=true`).
pub fn generated(dir: &tempfile::TempDir, name: &str, sub: &str, args: &[&str]) -> Option<PathBuf> {
    if !pymavlink_available() {
        return None;
    }
    let out = dir.path().join(name);
    let status = std::process::Command::new("python3")
        .arg(peer("trust.py"))
        .arg(sub)
        .args(args)
        .arg("-o")
        .arg(&out)
        .env("RADD_FIXTURES", fixtures())
        .stdout(std::process::Stdio::null())
        .status()
        .expect("python3 runs");
    assert!(status.success(), "trust.py {sub} {args:?} failed");
    Some(out)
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
