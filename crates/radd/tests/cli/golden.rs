//! What radd writes, byte for byte: digests of `check` and `rows` output in every format
//! over the fixtures. A writer made faster (or moved) must write the same bytes; a change
//! of the output itself is made on purpose, with `UPDATE_GOLDEN=1`, and shows in review
//! as a changed digest beside the change of the schema or the docs.

use std::fmt::Write as _;
use std::path::Path;

use sha2::{Digest, Sha256};

use crate::common;

const DIGESTS: &str = "crates/radd/tests/cli/golden/outputs.sha256";

/// Logs of every reader and outcome: a crash and a sensor fault (alerts), a quiet flight,
/// a real copter's tlog, a DataFlash log, and a submarine that leaves several commands
/// unanswered at once (each row lists them: in the same order every run).
const LOGS: [&str; 6] = [
    "fixtures/sitl/motor_failure_crash_01.tlog",
    "fixtures/sitl/baro_failure_01.tlog",
    "fixtures/sitl/normal_01.tlog",
    "fixtures/real/dronekit-copter-flight.tlog",
    "fixtures/sitl/dataflash/motor_failure_crash_01.BIN",
    "fixtures/real/ardusub-small.tlog",
];

fn commands() -> Vec<Vec<String>> {
    let model = common::builtin_model().to_string_lossy().into_owned();
    let mut cmds = Vec::new();
    for log in LOGS {
        for format in ["jsonl", "csv", "table"] {
            cmds.push(vec!["check", log, "--format", format]);
            cmds.push(vec!["check", log, "--format", format, "--alerts-only"]);
        }
        for format in ["jsonl", "csv"] {
            cmds.push(vec!["rows", log, "--format", format]);
        }
    }
    let mut cmds: Vec<Vec<String>> = cmds
        .into_iter()
        .map(|c| c.into_iter().map(String::from).collect())
        .collect();
    // The ensemble's votes in every format.
    for format in ["jsonl", "csv", "table"] {
        cmds.push(
            ["check", LOGS[0], "--model", &model, "--format", format]
                .map(String::from)
                .to_vec(),
        );
    }
    cmds
}

/// The command as written in the digest file: the model by its repository path, so the
/// file reads the same on every machine.
fn shown(cmd: &[String]) -> String {
    let root = common::root().to_string_lossy().into_owned();
    cmd.iter()
        .map(|a| a.strip_prefix(&format!("{root}/")).unwrap_or(a).to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

fn digest_of(cmd: &[String]) -> String {
    let out = crate::radd().args(cmd).output().expect("radd runs");
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "radd {}: {}\n{}",
        shown(cmd),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let hash = Sha256::digest(&out.stdout);
    let mut hex = String::with_capacity(64);
    for b in hash {
        let _ = write!(hex, "{b:02x}");
    }
    format!("{hex} {:>9} {}", out.stdout.len(), shown(cmd))
}

#[test]
fn check_and_rows_write_the_same_bytes_as_before() {
    let cmds = commands();
    // Two at a time: one per core of the machine the suite is sized for.
    let lines: Vec<String> = std::thread::scope(|s| {
        let (left, right) = cmds.split_at(cmds.len() / 2);
        let a = s.spawn(|| left.iter().map(|c| digest_of(c)).collect::<Vec<_>>());
        let b = s.spawn(|| right.iter().map(|c| digest_of(c)).collect::<Vec<_>>());
        let mut v = a.join().expect("digests");
        v.extend(b.join().expect("digests"));
        v
    });
    let now = lines.join("\n") + "\n";
    let path = common::root().join(DIGESTS);
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&path, &now).expect("write the digests");
        return;
    }
    let before = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (UPDATE_GOLDEN=1 writes it)",
            Path::new(DIGESTS).display()
        )
    });
    let changed: Vec<String> = before
        .lines()
        .zip(now.lines())
        .filter(|(b, n)| b != n)
        .map(|(b, n)| format!("before: {b}\n   now: {n}"))
        .collect();
    assert!(
        changed.is_empty() && before.lines().count() == now.lines().count(),
        "radd's output changed ({} of {} commands); if on purpose, UPDATE_GOLDEN=1 \
         cargo test -p radd --test cli golden\n{}",
        changed.len(),
        now.lines().count(),
        changed.join("\n")
    );
}
