//! A flaky link, as a field engineer has one: the link drops mid-row and comes back 20 s
//! later; the vehicle reboots while the link is down. radd keeps reconnecting by default
//! (`watch`), no row mixes the two connections, no false anomaly at the seam, the new
//! boot's clock is shown as such, and SIGTERM (how systemd stops the watch) logs the open
//! alert as `open`, prints the summary and exits as documented.
//!
//! pymavlink peers (`peers.py serve`) play the fixture flights; skipped without python3
//! and pymavlink, except under `CI=true`.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use serde_json::Value;

use crate::common;
use crate::support::{Running, json_lines, path_str, peer, radd_json, rows, wait_until};
use radd_core::telemetry::derived;

/// Serves `flight` from `from` to `to` s (log time) at 4×, on `port`; `hold`: seconds the
/// connection then stays open and silent.
pub(crate) fn serve(
    flight: &Path,
    port: &str,
    from: &str,
    to: &str,
    hold: &str,
    log: &Path,
) -> Running {
    peer(
        &[
            "serve",
            path_str(flight),
            "--tcp-listen",
            port,
            "--from",
            from,
            "--to",
            to,
            "--speed",
            "4",
            "--hold",
            hold,
        ],
        log,
    )
}

/// The file's judged rows by time (`check --format jsonl`).
fn file_rows(flight: &str) -> BTreeMap<i64, Value> {
    // One-second rows, keyed by their second: these tests are about the link.
    let (lines, _) = radd_json(&["check", flight, "--format", "jsonl", "--rate", "1"], 0);
    rows(&lines)
        .into_iter()
        .map(|r| (r["t"].as_f64().unwrap() as i64, r.clone()))
        .collect()
}

#[test]
#[ignore = "needs pymavlink"]
fn a_link_that_drops_mid_row_comes_back_after_20_s_with_no_row_mixed_and_no_false_anomaly() {
    if !common::pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let flight = common::at("fixtures/sitl/normal_01.tlog");
    let port = common::free_port().to_string();
    let err = dir.path().join("radd.err");
    // Reconnecting for ever is `watch`'s and `tail`'s default; `check` is told.
    let mut check = Running::spawn(
        crate::radd()
            .args([
                "check",
                &format!("tcp:127.0.0.1:{port}"),
                "--format",
                "jsonl",
                "--rate",
                "1",
            ])
            .args(["--reconnect-for", "forever"])
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    // The link drops half-way through the row of 60 s …
    let mut first = serve(&flight, &port, "30", "60.5", "0", &dir.path().join("a.err"));
    assert!(first.wait(Duration::from_secs(30)).success());
    // … and comes back 20 s later, the vehicle 20 s further on.
    std::thread::sleep(Duration::from_secs(20));
    let mut second = serve(
        &flight,
        &port,
        "80.5",
        "110",
        "0",
        &dir.path().join("b.err"),
    );
    assert!(second.wait(Duration::from_secs(40)).success());
    wait_until(Duration::from_secs(10), "the last row", || {
        check
            .json()
            .iter()
            .any(|l| l["type"] == "row" && l["t"].as_f64().unwrap() >= 109.0)
    });
    check.signal("INT");
    let status = check.wait(Duration::from_secs(10));
    let stderr = std::fs::read_to_string(&err).unwrap();
    let lines = check.json();
    let live: BTreeMap<i64, &Value> = rows(&lines)
        .into_iter()
        .map(|r| (r["t"].as_f64().unwrap() as i64, r))
        .collect();
    let file = file_rows("fixtures/sitl/normal_01.tlog");
    // Whole rows on both sides of the seam are the file's rows: every value the row's
    // own messages give (home and mission progress come from messages sent once, before
    // the live stream joined).
    let differences = |t: i64| -> Vec<String> {
        let (a, b) = (live[&t], &file[&t]);
        let mut d: Vec<String> = a["values"]
            .as_object()
            .unwrap()
            .iter()
            .chain(b["values"].as_object().unwrap())
            .map(|(k, _)| k.clone())
            .filter(|k| !k.starts_with("home_") && !k.starts_with("mission_"))
            // A fit over the flight's earlier rows has seen fewer of them live.
            .filter(|k| {
                !derived::FROM_EARLIER_ROWS
                    .iter()
                    .any(|f| f.name() == k.as_str())
            })
            .filter(|k| a["values"][k] != b["values"][k])
            .collect();
        for k in ["phase", "mode", "armed"] {
            if a[k] != b[k] {
                d.push(k.to_string());
            }
        }
        d.dedup();
        d
    };
    for t in (32..=59).chain(82..=108) {
        assert!(live.contains_key(&t), "row {t} missing\n{stderr}");
        let d = differences(t);
        assert!(d.is_empty(), "row {t} differs from the file's in {d:?}");
    }
    // The row open at the drop (half-way through it: 60.5 s into the recording) holds
    // only what came before it; nothing is cut between the drop and the return, and the
    // first row after it is marked.
    let (&cut, open) = live.range(..80).next_back().unwrap();
    assert!((60..=61).contains(&cut), "{cut}");
    let rate = |r: &Value| r["values"]["message_rate"].as_f64().unwrap();
    assert!(rate(open) < rate(&file[&cut]) * 0.8, "{open}");
    assert!(
        !live.keys().any(|t| (cut + 1..80).contains(t)),
        "{:?}",
        live.keys()
    );
    let back = live.range(80..).next().unwrap().1;
    assert_eq!(back["gap_before"], true);
    // No anomaly at the seam that the file does not have at the same time.
    for (t, r) in live.range(55..=86) {
        if r["anomalous"] == true {
            assert_eq!(file[t]["anomalous"], true, "false anomaly at {t}: {r}");
        }
    }
    // The outage itself is the one alert: the vehicle silent, then heard again.
    let alerts: Vec<(&str, &str)> = lines
        .iter()
        .filter(|l| l["type"] == "alert")
        .map(|a| (a["kind"].as_str().unwrap(), a["state"].as_str().unwrap()))
        .collect();
    assert_eq!(
        alerts,
        [("silence", "raised"), ("silence", "cleared")],
        "{stderr}"
    );
    // Stopped by SIGINT after an alert: exit 1, and the summary counts what was printed.
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!("{} rows from", live.len())),
        "{stderr}"
    );
}

#[test]
#[ignore = "needs pymavlink"]
fn a_vehicle_that_reboots_while_the_link_is_down_starts_a_new_boot_on_its_own_clock() {
    if !common::pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = common::free_port().to_string();
    let err = dir.path().join("radd.err");
    let mut radd = Running::spawn(
        crate::radd()
            .args([
                "rows",
                &format!("tcp:127.0.0.1:{port}"),
                "--format",
                "jsonl",
                "--rate",
                "1",
            ])
            .args(["--reconnect-for", "forever"])
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    let mut first = serve(
        &common::at("fixtures/sitl/normal_01.tlog"),
        &port,
        "30",
        "60.5",
        "0",
        &dir.path().join("a.err"),
    );
    assert!(first.wait(Duration::from_secs(30)).success());
    // Another boot: normal_05 from its start, its clock from a few seconds after boot.
    let mut second = serve(
        &common::at("fixtures/sitl/normal_05.tlog"),
        &port,
        "0",
        "20",
        "0",
        &dir.path().join("b.err"),
    );
    assert!(second.wait(Duration::from_secs(30)).success());
    wait_until(Duration::from_secs(10), "the new boot's rows", || {
        radd.json().iter().filter(|r| r["boot"] == 1).count() >= 15
    });
    radd.signal("TERM");
    let status = radd.wait(Duration::from_secs(10));
    let stderr = std::fs::read_to_string(&err).unwrap();
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("the autopilot rebooted"), "{stderr}");
    let rows = radd.json();
    let first_new = rows.iter().position(|r| r["boot"] == 1).unwrap();
    assert!(rows[..first_new].iter().all(|r| r["boot"] == 0));
    assert!(rows[first_new..].iter().all(|r| r["boot"] == 1));
    let (before, after) = (&rows[first_new - 1], &rows[first_new]);
    assert_eq!(after["gap_before"], true);
    assert!(
        after["t"].as_f64() > before["t"].as_f64(),
        "row time increases"
    );
    // Shown on the new boot's clock, from its first whole row.
    let (lines, _) = radd_json(
        &[
            "rows",
            "fixtures/sitl/normal_05.tlog",
            "--format",
            "jsonl",
            "--rate",
            "1",
        ],
        0,
    );
    let file_first = lines[0]["t"].as_f64().unwrap();
    let boot_t = after["boot_t"].as_f64().unwrap();
    assert!(
        (boot_t - file_first).abs() <= 1.0,
        "boot clock {boot_t}, the flight starts at {file_first}"
    );
    // Nothing of the first boot in the new boot's first row: it is the flight's own.
    let file_row = lines
        .iter()
        .find(|r| r["t"].as_f64() == Some(boot_t + 1.0))
        .unwrap();
    let next = &rows[first_new + 1];
    assert_eq!(
        next["values"], file_row["values"],
        "the new boot's second row"
    );
    let file_first_row = lines
        .iter()
        .find(|r| r["t"].as_f64() == Some(boot_t))
        .unwrap();
    assert_eq!(
        after["mode"], file_first_row["mode"],
        "the new boot's own mode"
    );
}

/// `watch` with its defaults: the link drops, stays down 20 s and comes back; the crash
/// alert is raised after it and is still open when systemd stops the watch (SIGTERM).
#[test]
#[ignore = "needs pymavlink"]
fn watch_reconnects_after_20_s_by_default_and_sigterm_logs_the_open_alert() {
    if !common::pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let flight = common::at("fixtures/sitl/motor_failure_crash_01.tlog");
    let port = common::free_port().to_string();
    let alerts_log = dir.path().join("alerts.jsonl");
    let hook = dir.path().join("hook.jsonl");
    let err = dir.path().join("watch.err");
    let mut watch = Running::spawn(
        crate::radd()
            .args(["watch", &format!("tcp:127.0.0.1:{port}")])
            .arg("--alerts-log")
            .arg(&alerts_log)
            .arg("--on-alert")
            .arg(format!("cat >> {}", hook.display()))
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    let mut first = serve(&flight, &port, "20", "50.5", "0", &dir.path().join("a.err"));
    assert!(first.wait(Duration::from_secs(30)).success());
    std::thread::sleep(Duration::from_secs(20));
    assert!(
        watch.child.try_wait().unwrap().is_none(),
        "still reconnecting after 20 s: {}",
        std::fs::read_to_string(&err).unwrap()
    );
    // Back, the motor fails at 78 s; the connection then stays open.
    let _second = serve(
        &flight,
        &port,
        "70.5",
        "95",
        "60",
        &dir.path().join("b.err"),
    );
    wait_until(Duration::from_secs(30), "the crash alert", || {
        json_lines(&alerts_log)
            .iter()
            .any(|a| a["kind"] == "window" && a["state"] == "raised")
    });
    watch.signal("TERM");
    let status = watch.wait(Duration::from_secs(20));
    let stderr = std::fs::read_to_string(&err).unwrap();
    // Stopped, not lost: 1 because alerts were raised.
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.lines().last().unwrap().contains("rows from"),
        "{stderr}"
    );
    let logged: Vec<(String, String)> = json_lines(&alerts_log)
        .iter()
        .map(|a| {
            (
                a["kind"].as_str().unwrap().to_string(),
                a["state"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let want = [
        ("silence", "raised"),
        ("silence", "cleared"),
        ("window", "raised"),
        ("window", "open"),
    ]
    .map(|(k, s)| (k.to_string(), s.to_string()));
    assert_eq!(logged, want, "{stderr}");
    assert_eq!(json_lines(&hook).len(), 4, "the hook got each, `open` too");
    // The watch's stdout is its alerts, the open one last.
    let out = watch.lines();
    assert!(
        out.last()
            .unwrap()
            .starts_with("ALERT still open at the end"),
        "{out:?}"
    );
}
