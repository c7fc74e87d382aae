//! What the live and generated-input tests share: child processes killed when dropped,
//! their output collected as it comes, waiting with a limit, and the issue-18 input
//! generators and peers (`crates/radd-core/tests/peers/trust.py`, `peers.py`: pymavlink
//! makes the offending frames from the fixtures, deterministically).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common;

/// A child process whose stdout lines are collected as they come; killed when dropped.
pub struct Running {
    pub child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    reader: Option<JoinHandle<()>>,
}

impl Running {
    /// Spawns `cmd` with stdout piped (stderr as the command has it).
    pub fn spawn(cmd: &mut Command) -> Running {
        let mut child = cmd.stdout(Stdio::piped()).spawn().expect("spawn");
        let out = child.stdout.take().expect("stdout");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&lines);
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                sink.lock().unwrap().push(line);
            }
        });
        Running {
            child,
            lines,
            reader: Some(reader),
        }
    }

    pub fn lines(&self) -> Vec<String> {
        self.lines.lock().unwrap().clone()
    }

    /// stdout's lines as JSON.
    pub fn json(&self) -> Vec<Value> {
        self.lines()
            .iter()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
            .collect()
    }

    /// Waits for it to exit by itself (and its stdout to be read to the end).
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                if let Some(r) = self.reader.take() {
                    r.join().unwrap();
                }
                return s;
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                panic!("process did not finish within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends a signal by name (`TERM`, `INT`).
    pub fn signal(&self, name: &str) {
        let ok = Command::new("kill")
            .args([format!("-{name}"), self.child.id().to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -{name}");
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn json_lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

pub fn wait_until(limit: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Makes a hostile input with `trust.py SUB ARGS -o DIR/NAME` from the fixtures; `None`
/// when python3 with pymavlink is missing (a failure under `CI=true`).
pub fn generate(dir: &Path, name: &str, sub: &str, args: &[&str]) -> Option<PathBuf> {
    if !common::pymavlink_available() {
        return None;
    }
    let out = dir.join(name);
    let run = Command::new("python3")
        .arg(common::peer("trust.py"))
        .arg(sub)
        .args(args)
        .arg("-o")
        .arg(&out)
        .env("RADD_FIXTURES", common::fixtures())
        .output()
        .expect("python3");
    assert!(
        run.status.success(),
        "trust.py {sub}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    Some(out)
}

/// `peers.py ARGS` (a live peer: serve, junk, flap), its stderr to `log`.
pub fn peer(args: &[&str], log: &Path) -> Running {
    Running::spawn(
        Command::new("python3")
            .arg(common::peer("peers.py"))
            .args(args)
            .env("RADD_FIXTURES", common::fixtures())
            .stderr(std::fs::File::create(log).unwrap()),
    )
}

/// A pymavlink client that reads `tcp:127.0.0.1:PORT` for up to 30 s: its report of
/// what it received (frames, and how pymavlink read them).
pub fn client_report(dir: &Path, port: &str) -> Value {
    let report = dir.join("client.json");
    let mut client = peer(
        &[
            "client",
            "--tcp",
            &format!("127.0.0.1:{port}"),
            "--secs",
            "30",
            "--report",
            path_str(&report),
        ],
        &dir.join("client.err"),
    );
    assert!(client.wait(Duration::from_secs(60)).success());
    serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap()
}

/// The JSON lines `radd ARGS` prints (it must exit with `code`), and its stderr.
pub fn radd_json(args: &[&str], code: i32) -> (Vec<Value>, String) {
    let out = crate::radd().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "radd {args:?}: {stderr}");
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    (lines, stderr)
}

/// The alert records `radd check LOG --format jsonl --alerts-only ARGS` writes, each
/// state of each alert (raised, escalated, cleared, open); the run must end as a check
/// does, 0 or 1.
pub fn check_alert_records(log: &Path, args: &[&str]) -> Vec<Value> {
    let (records, code) = check_alerts_and_exit(log, args);
    assert!(
        matches!(code, Some(0 | 1)),
        "check {} {args:?}",
        log.display()
    );
    records
}

/// The alert records of `radd check LOG --format jsonl --alerts-only ARGS`, and its exit
/// code.
pub fn check_alerts_and_exit(log: &Path, args: &[&str]) -> (Vec<Value>, Option<i32>) {
    let out = crate::radd()
        .arg("check")
        .arg(log)
        .args(["--format", "jsonl", "--alerts-only"])
        .args(args)
        .output()
        .unwrap();
    let code = out.status.code();
    assert!(
        code.is_some(),
        "check {} {args:?}: {}",
        log.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let records = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .filter(|l| l["type"] == "alert")
        .collect();
    (records, code)
}

/// Alerts among `check --format jsonl` lines.
pub fn alerts(lines: &[Value]) -> Vec<&Value> {
    lines.iter().filter(|l| l["type"] == "alert").collect()
}

/// Rows among JSON lines.
pub fn rows(lines: &[Value]) -> Vec<&Value> {
    lines.iter().filter(|l| l["type"] == "row").collect()
}

pub fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}
