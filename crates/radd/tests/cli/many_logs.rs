//! `radd check LOG...` and `radd check DIR`: many logs judged in parallel, one line each
//! in the order named, a total, and one exit code for the lot.

use std::path::Path;

use crate::common;

fn lines(out: &std::process::Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

const LOGS: [&str; 4] = [
    "fixtures/sitl/motor_failure_crash_01.tlog",
    "fixtures/sitl/normal_01.tlog",
    "fixtures/sitl/baro_failure_01.tlog",
    "fixtures/sitl/normal_02.tlog",
];

#[test]
fn every_log_gets_its_line_in_order_and_the_same_verdict_as_alone() {
    let out = crate::radd()
        .arg("check")
        .args(LOGS)
        .args(["--jobs", "2"])
        .output()
        .expect("radd runs");
    let lines = lines(&out);
    assert_eq!(lines.len(), LOGS.len() + 1, "{lines:#?}");
    for (log, line) in LOGS.iter().zip(&lines) {
        assert!(line.starts_with(&format!("{log}: ")), "{line}");
        assert!(line.contains("INITIALISATION > TAKEOFF"), "{line}");
        // The log judged alone says the same.
        let alone = crate::radd()
            .args(["check", log, "--alerts-only"])
            .output()
            .expect("radd runs");
        let code = alone.status.code().expect("an exit code");
        assert!(
            line.ends_with(&format!("[exit {code}]")),
            "{line} (alone: {code})"
        );
        let alerts = String::from_utf8_lossy(&alone.stdout)
            .lines()
            .filter(|l| l.starts_with("ALERT raised"))
            .count();
        let said = if alerts == 0 {
            "no alert".to_string()
        } else {
            format!("{alerts} alert")
        };
        assert!(line.contains(&said), "{line}: alone it raised {alerts}");
    }
    assert!(lines[0].contains("critical at 1:"), "{}", lines[0]);
    let total = &lines[LOGS.len()];
    assert!(
        total.starts_with("total: 4 logs, 2 alerted, 0 not judged"),
        "{total}"
    );
    assert_eq!(out.status.code(), Some(1), "an alert among them: exit 1");
}

#[test]
fn a_corrupt_log_among_good_ones_exits_2_and_the_others_are_judged() {
    let dir = tempfile::tempdir().expect("tempdir");
    let junk = dir.path().join("junk.tlog");
    std::fs::write(&junk, [0x17u8; 4096].repeat(4)).expect("write");
    let missing = dir.path().join("missing.tlog");
    let out = crate::radd()
        .arg("check")
        .arg(LOGS[1])
        .arg(&junk)
        .arg(LOGS[3])
        .arg(&missing)
        .output()
        .expect("radd runs");
    let lines = lines(&out);
    assert_eq!(lines.len(), 5, "{lines:#?}");
    assert!(lines[0].starts_with(LOGS[1]) && lines[0].ends_with("no alert [exit 0]"));
    assert!(
        lines[1].starts_with(&format!("{}: not judged: ", junk.display())),
        "{}",
        lines[1]
    );
    assert!(lines[1].ends_with("[exit 2]"), "{}", lines[1]);
    assert!(lines[2].starts_with(LOGS[3]) && lines[2].ends_with("no alert [exit 0]"));
    assert!(lines[3].contains("not judged") && lines[3].ends_with("[exit 2]"));
    assert!(
        lines[4].starts_with("total: 4 logs, 0 alerted, 2 not judged"),
        "{}",
        lines[4]
    );
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_directory_is_searched_for_logs_by_their_content() {
    let dir = tempfile::tempdir().expect("tempdir");
    let nested = dir.path().join("day1/sd");
    std::fs::create_dir_all(&nested).expect("mkdir");
    // A log with no telling name, a log under a subdirectory, and files that are not logs.
    std::fs::copy(common::at(LOGS[0]), dir.path().join("flight-a")).expect("copy");
    std::fs::copy(common::at(LOGS[1]), nested.join("00000042.tlog")).expect("copy");
    std::fs::write(
        dir.path().join("notes.txt"),
        "battery swapped after flight a\n",
    )
    .expect("write");
    std::fs::write(nested.join("photo.jpg"), [0xFF, 0xD8, 0xFF, 0xE0, 0, 0x10]).expect("write");
    // Comma-separated text that is no log: labels in JSON, a parameter file.
    std::fs::write(
        dir.path().join("labels.json"),
        "{\"flights\": [{\"file\": \"flight-a\", \"kind\": \"fault\"}]}\n",
    )
    .expect("write");
    std::fs::write(nested.join("copter.param"), "FRAME_CLASS,2\nFRAME_TYPE,1\n").expect("write");
    let out = crate::radd()
        .arg("check")
        .arg(dir.path())
        .args(["--format", "jsonl"])
        .output()
        .expect("radd runs");
    let records: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line is JSON"))
        .collect();
    let logs: Vec<&serde_json::Value> = records.iter().filter(|r| r["type"] == "log").collect();
    let files: Vec<&str> = logs.iter().filter_map(|r| r["file"].as_str()).collect();
    let a = dir.path().join("flight-a");
    let b = nested.join("00000042.tlog");
    assert_eq!(
        files,
        [b.to_str().expect("utf-8"), a.to_str().expect("utf-8")],
        "both logs, in name order (day1/ before flight-a), nothing else"
    );
    // Every row and alert names the log it is from, and the crash's alert is there.
    for r in records
        .iter()
        .filter(|r| r["type"] == "row" || r["type"] == "alert")
    {
        assert!(files.contains(&r["file"].as_str().expect("file")), "{r}");
    }
    assert!(records.iter().any(|r| r["type"] == "alert"
        && r["state"] == "raised"
        && r["file"].as_str() == a.to_str()));
    assert_eq!(logs[0]["exit"], 0);
    assert_eq!(logs[1]["exit"], 1);
    let total = records.last().expect("a total");
    assert_eq!(total["type"], "total");
    assert_eq!(total["logs"], 2);
    assert_eq!(total["alerted"], 1);
    assert_eq!(out.status.code(), Some(1));
    assert!(Path::new(&b).exists());
}
