//! Time that lies: one stale message, one DataFlash record seconds or days ahead, one
//! flipped tlog timestamp bit are outliers, dropped and counted, the rows kept; a frozen
//! vehicle clock while messages flow is reported and the rows go on by the receiver's
//! clock; a reboot is believed from more than one message; `radd replay` never stalls on
//! an outlier. Inputs are fixture flights with the offending frames spliced in
//! (`trust.py`); skipped without python3 and pymavlink, except under `CI=true`.

use std::collections::BTreeMap;
use std::time::Duration;

use serde_json::Value;

use crate::common;
use crate::support::{Running, client_report, generate, path_str, radd_json, rows};

const NORMAL: &str = "fixtures/sitl/normal_01.tlog";
const CRASH_BIN: &str = "fixtures/sitl/dataflash/motor_failure_crash_01.BIN";

/// Rows as `rows --format jsonl` gives them, by time, without the receiver's clock.
fn rows_by_t(path: &str) -> (BTreeMap<String, Value>, String) {
    // One-second rows: these tests are about the clocks, counted in whole rows (a record
    // dropped is one row's difference).
    let (lines, stderr) = radd_json(&["rows", path, "--format", "jsonl", "--rate", "1"], 0);
    let rows = rows(&lines)
        .into_iter()
        .map(|r| {
            let mut r = r.clone();
            r.as_object_mut().unwrap().remove("recv_t");
            (format!("{:09.1}", r["t"].as_f64().unwrap()), r)
        })
        .collect();
    (rows, stderr)
}

fn at(rel: &str) -> String {
    common::at(rel).display().to_string()
}

#[test]
#[ignore = "needs pymavlink"]
fn one_stale_message_and_one_flipped_timestamp_bit_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, _) = rows_by_t(&at(NORMAL));
    // An ATTITUDE 80 s stale at 100 s (once a fake reboot that moved every later row).
    let Some(stale) = generate(dir.path(), "stale.tlog", "stale-attitude", &[]) else {
        return;
    };
    let (got, stderr) = rows_by_t(path_str(&stale));
    assert!(got == clean, "the rows of the clean flight");
    assert!(
        stderr.contains("1 messages dropped for a clock outlier"),
        "{stderr}"
    );
    // A record 35.7 years back (bit 50) or 71 years ahead (bit 51).
    for bit in ["50", "51"] {
        let Some(flipped) = generate(
            dir.path(),
            &format!("flip{bit}.tlog"),
            "flip-bit",
            &["--bit", bit],
        ) else {
            return;
        };
        let (got, stderr) = rows_by_t(path_str(&flipped));
        assert!(got == clean, "bit {bit}: the rows of the clean flight");
        assert!(
            stderr.contains("1 record times that were outliers"),
            "bit {bit}: {stderr}"
        );
    }
}

#[test]
#[ignore = "needs pymavlink"]
fn a_dataflash_record_ahead_is_dropped_and_the_rest_of_the_log_kept() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, _) = rows_by_t(&at(CRASH_BIN));
    for ahead in ["3", "259200"] {
        let Some(log) = generate(
            dir.path(),
            &format!("ahead{ahead}.BIN"),
            "bin-time-jump",
            &["--ahead", ahead],
        ) else {
            return;
        };
        let (got, stderr) = rows_by_t(path_str(&log));
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            clean.keys().collect::<Vec<_>>(),
            "+{ahead} s: every row, at its time"
        );
        // Only the row the dropped ATT record belonged to (60 s into the log) lacks it.
        let differ: Vec<&String> = clean
            .iter()
            .filter(|(t, r)| got.get(*t) != Some(r))
            .map(|(t, _)| t)
            .collect();
        assert_eq!(differ.len(), 1, "+{ahead} s: {differ:?}");
        assert!(
            stderr.contains("1 messages dropped for a clock outlier"),
            "+{ahead} s: {stderr}"
        );
        assert!(!stderr.contains("reboot"), "+{ahead} s: {stderr}");
    }
}

#[test]
#[ignore = "needs pymavlink"]
fn a_frozen_clock_is_reported_and_rows_go_on_by_the_receivers_clock() {
    let dir = tempfile::tempdir().unwrap();
    // Every vehicle clock field stuck for 80 s (40–120 s) while the messages flow.
    let Some(log) = generate(dir.path(), "frozen.tlog", "frozen-clock", &[]) else {
        return;
    };
    let (clean, _) = rows_by_t(&at(NORMAL));
    let (got, stderr) = rows_by_t(path_str(&log));
    assert!(
        stderr.contains("the vehicle's clock stopped at 41.094 s"),
        "{stderr}"
    );
    assert!(
        stderr.contains("the vehicle's clock runs again"),
        "{stderr}"
    );
    assert!(
        stderr.contains("the vehicle's clock froze 1 times"),
        "{stderr}"
    );
    // As many rows as the clean flight, at the same times (once 80 s in one row).
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        clean.keys().collect::<Vec<_>>()
    );
    // The rows placed by the receiver's clock say so: no boot time.
    let by_receiver = got.values().filter(|r| r["boot_t"].is_null()).count();
    assert!((75..=81).contains(&by_receiver), "{by_receiver}");
    // The flight's phases come out as from the clean log, row for row but at the seams.
    let differ = clean
        .iter()
        .filter(|(t, r)| got[*t]["phase"] != r["phase"])
        .count();
    assert!(differ <= 2, "{differ} rows in another phase");
}

#[test]
#[ignore = "needs pymavlink"]
fn a_reboot_between_two_flights_is_believed_once() {
    let dir = tempfile::tempdir().unwrap();
    let Some(log) = generate(dir.path(), "b2b.tlog", "back-to-back", &["--reboot"]) else {
        return;
    };
    let (got, stderr) = rows_by_t(path_str(&log));
    assert!(stderr.contains("; 1 reboot)"), "{stderr}");
    let boots: Vec<u64> = got.values().map(|r| r["boot"].as_u64().unwrap()).collect();
    let first_new = boots.iter().position(|&b| b == 1).unwrap();
    assert!(boots[..first_new].iter().all(|&b| b == 0));
    assert!(boots[first_new..].iter().all(|&b| b == 1));
    let r = got.values().nth(first_new).unwrap();
    assert_eq!(r["gap_before"], true);
    let boot_t = r["boot_t"].as_f64().unwrap();
    assert!(
        (0.0..5.0).contains(&boot_t),
        "the new boot's clock: {boot_t}"
    );
}

#[test]
#[ignore = "needs pymavlink"]
fn replay_does_not_stall_on_a_flipped_timestamp() {
    let dir = tempfile::tempdir().unwrap();
    let Some(log) = generate(dir.path(), "flip.tlog", "flip-bit", &["--bit", "51"]) else {
        return;
    };
    let port = common::free_port().to_string();
    let err = dir.path().join("replay.err");
    let mut replay = Running::spawn(
        crate::radd()
            .args(["replay", path_str(&log)])
            .args([
                "--serve",
                &format!("tcpin:127.0.0.1:{port}"),
                "--speed",
                "40",
            ])
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    let report = client_report(dir.path(), &port);
    assert!(replay.wait(Duration::from_secs(10)).success());
    assert_eq!(report["frames"], 22_506, "every frame: {report}");
    // Served to the end and closed within the client's 30 s (161 s of flight at 40×),
    // not stalled for the 71 years the flipped bit says.
    assert_eq!(report["closed_by_server"], true, "{report}");
    let stderr = std::fs::read_to_string(&err).unwrap();
    assert!(stderr.contains("1 record times were outliers"), "{stderr}");
}
