//! The smaller holes of issue 18: a rules sentence that forges terminal output, the
//! watch config through the size cap, v4-mapped all-interface addresses, hook children
//! left running, `--follow` over a rewritten file (and the summary after Ctrl-C), `eval`
//! of a device, MAVLink 1 MISSION_CURRENT, `--rules` before the source.

use std::io::{BufRead, BufReader, Read};
use std::process::Stdio;
use std::time::Duration;

use crate::common;
use crate::support::{Running, generate, path_str, radd_json, rows, wait_until};

const NORMAL: &str = "fixtures/sitl/normal_01.tlog";

#[test]
#[ignore = "needs pymavlink"]
fn a_rules_sentence_with_control_characters_is_refused_by_lint_and_check() {
    let dir = tempfile::tempdir().unwrap();
    let Some(evil) = generate(dir.path(), "evil.toml", "evil-rules", &[]) else {
        return;
    };
    let lint = crate::radd()
        .args(["rules", "lint", path_str(&evil)])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&lint.stderr);
    assert_eq!(lint.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("control character (U+001B)"), "{stderr}");
    assert!(
        !stderr.chars().any(|c| c.is_control() && c != '\n'),
        "{stderr:?}"
    );
    let check = crate::radd()
        .args(["check", NORMAL, "--rules", path_str(&evil)])
        .output()
        .unwrap();
    assert_eq!(check.status.code(), Some(2));
    assert!(
        check.stdout.is_empty(),
        "nothing printed from a refused file"
    );
}

#[test]
fn rules_take_one_file_per_flag_and_leave_the_source_alone() {
    let out = crate::radd()
        .args([
            "check",
            "--rules",
            "rules/domain.toml",
            NORMAL,
            "--alerts-only",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let two = crate::radd()
        .args(["check", NORMAL, "--rules", "rules/domain.toml"])
        .args(["--rules", "rules/radd-paper.toml", "--alerts-only"])
        .output()
        .unwrap();
    assert_ne!(
        two.status.code(),
        Some(2),
        "two --rules flags load two files"
    );
}

#[test]
fn watch_config_from_a_device_stops_at_the_size_cap() {
    let out = crate::radd()
        .args(["watch", NORMAL, "--config", "/dev/zero"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("too large for a watch config"), "{stderr}");
}

#[test]
fn listening_on_a_v4_mapped_all_interfaces_address_warns() {
    for scheme in ["udpin", "tcpin"] {
        let spec = format!("{scheme}:[::ffff:0.0.0.0]:{}", common::free_port());
        let mut child = crate::radd()
            .args(["check", &spec])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut first = String::new();
        BufReader::new(child.stderr.take().unwrap())
            .read_line(&mut first)
            .unwrap();
        let _ = child.kill();
        let _ = child.wait();
        assert!(
            first.contains("listening on all interfaces"),
            "{spec}: {first}"
        );
    }
}

#[test]
fn what_a_hook_starts_in_the_background_does_not_outlive_the_watch() {
    let dir = tempfile::tempdir().unwrap();
    let pids = dir.path().join("pids");
    let mut child = crate::radd()
        .args(["watch", "fixtures/sitl/motor_failure_crash_01.tlog"])
        .arg("--on-alert")
        .arg(format!("sleep 1001 & echo $! >> {}", pids.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // radd's stderr reaches its end when radd exits: no hook child holds it open.
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    let pids = std::fs::read_to_string(&pids).unwrap();
    assert_eq!(
        pids.lines().count(),
        3,
        "raised, escalated (critical) and cleared ran the hook"
    );
    for pid in pids.lines() {
        assert!(
            std::fs::read_to_string(format!("/proc/{pid}/stat")).is_err(),
            "sleep {pid} outlived the watch"
        );
    }
}

#[test]
fn follow_starts_again_when_the_file_is_rewritten_and_the_summary_counts_what_was_printed() {
    let (first_alone, _) = radd_json(&["rows", NORMAL, "--format", "jsonl"], 0);
    let (alone, _) = radd_json(
        &["rows", "fixtures/sitl/normal_05.tlog", "--format", "jsonl"],
        0,
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("live.tlog");
    std::fs::copy(common::at(NORMAL), &file).unwrap();
    let err = dir.path().join("radd.err");
    let mut radd = Running::spawn(
        crate::radd()
            .args(["rows", path_str(&file), "--follow", "--format", "jsonl"])
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    // All but the row still open at the end of the file.
    let first_rows = rows(&first_alone).len() - 1;
    wait_until(Duration::from_secs(20), "the first flight's rows", || {
        radd.lines().len() >= first_rows
    });
    // Rewritten in place with a longer flight: truncated, then written.
    let other = std::fs::read(common::at("fixtures/sitl/normal_05.tlog")).unwrap();
    std::fs::write(&file, &other).unwrap();
    let second_rows = rows(&alone).len() - 1;
    wait_until(Duration::from_secs(20), "the second flight's rows", || {
        radd.json().iter().filter(|r| r["boot"] == 1).count() >= second_rows
    });
    radd.signal("INT");
    let status = radd.wait(Duration::from_secs(10));
    let stderr = std::fs::read_to_string(&err).unwrap();
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("truncated or rewritten while being followed"),
        "{stderr}"
    );
    let printed = radd.json();
    // The second flight read from its start, as a flight of its own.
    let second: Vec<_> = printed.iter().filter(|r| r["boot"] == 1).collect();
    // Every row of it, the one open when radd was stopped too, each as read alone.
    assert_eq!(second.len(), rows(&alone).len());
    for (a, b) in second.iter().zip(&alone) {
        let (at, t) = (a["boot_t"].as_f64().unwrap(), b["t"].as_f64().unwrap());
        assert!((at - t).abs() < 1e-6, "{at} against {t}");
        assert_eq!(a["values"], b["values"], "at {}", b["t"]);
    }
    // The summary counts exactly the rows printed.
    let summary = stderr.lines().last().unwrap();
    assert!(
        summary.contains(&format!(": {} rows from", printed.len())),
        "{} printed: {summary}",
        printed.len()
    );
}

#[test]
fn eval_of_a_flight_that_is_a_device_says_what_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = dir.path().join("m.toml");
    std::fs::write(
        &manifest,
        "version = 1\n[[flight]]\nfile = \"/dev/zero\"\nkind = \"normal\"\n",
    )
    .unwrap();
    let out = crate::radd()
        .args(["eval", path_str(&manifest)])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/dev/zero is a character device, not a regular file"),
        "{stderr}"
    );
}

#[test]
#[ignore = "needs pymavlink"]
fn a_mavlink1_mission_current_has_no_total_rather_than_zero() {
    let dir = tempfile::tempdir().unwrap();
    let Some(log) = generate(dir.path(), "v1.tlog", "v1-mission-current", &[]) else {
        return;
    };
    let (lines, _) = radd_json(&["rows", path_str(&log), "--format", "jsonl"], 0);
    assert!(
        lines
            .iter()
            .all(|r| r["values"].get("mission_total").is_none()),
        "MAVLink 1 frames carry no total: unknown, never 0"
    );
    assert!(
        lines
            .iter()
            .any(|r| r["values"]["mission_seq"].as_f64() > Some(0.0))
    );
    let (clean, _) = radd_json(
        &["rows", "fixtures/sitl/normal_05.tlog", "--format", "jsonl"],
        0,
    );
    assert!(clean.iter().any(|r| r["values"]["mission_total"] == 6.0));
}

/// The same rules check, before and after: at 16 000 rules a rules file loads in well
/// under a second (the bench `rules_load` measures it); here only that it loads.
#[test]
#[ignore = "needs pymavlink"]
fn a_large_rules_file_loads() {
    let dir = tempfile::tempdir().unwrap();
    let Some(many) = generate(dir.path(), "many.toml", "many-rules", &["--count", "2000"]) else {
        return;
    };
    let lint = crate::radd()
        .args(["rules", "lint", path_str(&many)])
        .output()
        .unwrap();
    assert_eq!(
        lint.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&lint.stderr)
    );
    assert!(String::from_utf8_lossy(&lint.stderr).contains("2000 rules, ok"));
}

#[test]
fn eval_refuses_a_manifest_that_mixes_csv_rows_with_logs() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("flight.csv");
    std::fs::write(&csv, "t,roll,pitch\n0,0.1,0.0\n1,0.1,0.0\n").unwrap();
    let tlog = common::at("fixtures/sitl/normal_01.tlog");
    let manifest = dir.path().join("m.toml");
    std::fs::write(
        &manifest,
        format!(
            "version = 1\n[[flight]]\nfile = \"{}\"\nkind = \"normal\"\n[[flight]]\nfile = \"flight.csv\"\nkind = \"normal\"\n",
            tlog.display()
        ),
    )
    .unwrap();
    let out = crate::radd()
        .args(["eval", path_str(&manifest)])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("m.toml"), "{stderr}");
    assert!(stderr.contains("flight.csv"), "{stderr}");
    assert!(stderr.contains("mixes CSV files"), "{stderr}");
}
