//! A silent vehicle is an alarm: by the receiver's clock, per message type, while a
//! ground station's heartbeats go on and while the link says nothing at all; critical,
//! through every notifier, live and from a file, cleared when the vehicle speaks again.
//!
//! The inputs are a fixture flight with the vehicle's frames cut out of a stretch and a
//! ground station's heartbeats spliced in (`trust.py silent-vehicle`). Skipped when
//! python3 or pymavlink is missing, except under `CI=true`, where that fails.

use std::time::Duration;

use radd_core::StopToken;
use radd_core::source::{self, OpenOptions};
use radd_core::stream::{Note, RowStream, for_each_row};
use radd_core::telemetry::AssemblerConfig;
use serde_json::Value;

use crate::common;
use crate::support::{
    Running, alerts, generate, json_lines, path_str, peer, radd_json, rows, wait_until,
};

fn silence_alerts(lines: &[Value]) -> Vec<&Value> {
    alerts(lines)
        .into_iter()
        .filter(|a| a["kind"] == "silence")
        .collect()
}

fn reasons(a: &Value) -> Vec<String> {
    a["reasons"].as_object().unwrap().keys().cloned().collect()
}

#[test]
#[ignore = "needs pymavlink"]
fn a_vehicle_silent_while_a_ground_station_talks_raises_a_critical_alert_that_clears() {
    let dir = tempfile::tempdir().unwrap();
    // normal_01 with the vehicle's frames gone from 60 to 100 s; a GCS heartbeat at 1 Hz
    // throughout, so the record's clock runs through the silence.
    let Some(log) = generate(dir.path(), "silent.tlog", "silent-vehicle", &[]) else {
        return;
    };
    let (lines, stderr) = radd_json(&["check", path_str(&log), "--format", "jsonl"], 1);
    let a = silence_alerts(&lines);
    assert_eq!(a.len(), 2, "raised and cleared: {a:?}\n{stderr}");
    let (raised, cleared) = (a[0], a[1]);
    assert_eq!(raised["state"], "raised");
    assert_eq!(raised["severity"], "critical");
    let onset = raised["onset"].as_f64().unwrap();
    let start = raised["start"].as_f64().unwrap();
    assert!((59.0..=61.0).contains(&onset), "last heard at {onset}");
    assert!(
        (start - onset - 3.0).abs() < 0.5,
        "declared 3 s after it was last heard: {start}"
    );
    assert!(reasons(raised).contains(&"silence.HEARTBEAT".to_string()));
    assert_eq!(cleared["state"], "cleared");
    let end = cleared["end"].as_f64().unwrap();
    assert!((100.0..=102.0).contains(&end), "speaks again at {end}");
    for m in ["HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT"] {
        assert!(
            reasons(cleared).contains(&format!("silence.{m}")),
            "{m}: {cleared}"
        );
    }
    // No row is cut from the ground station's heartbeats, and the row after the silence
    // says data is missing before it.
    let r = rows(&lines);
    assert!(
        !r.iter()
            .any(|r| (61.5..100.0).contains(&r["t"].as_f64().unwrap())),
        "rows during the silence"
    );
    let after = r
        .iter()
        .find(|r| r["t"].as_f64().unwrap() >= 100.0)
        .unwrap();
    assert_eq!(after["gap_before"], true, "{after}");
}

#[test]
#[ignore = "needs pymavlink"]
fn one_silent_message_type_is_an_alert_of_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let Some(log) = generate(
        dir.path(),
        "silent-att.tlog",
        "silent-vehicle",
        &["--only", "ATTITUDE"],
    ) else {
        return;
    };
    let (lines, _) = radd_json(&["check", path_str(&log), "--format", "jsonl"], 1);
    let a = silence_alerts(&lines);
    assert_eq!(a.len(), 2, "{a:?}");
    assert_eq!(reasons(a[0]), ["silence.ATTITUDE"]);
    assert_eq!(reasons(a[1]), ["silence.ATTITUDE"]);
    // The rest of the vehicle talks on: rows go on through the silence, one every 0.2 s.
    let times: Vec<f64> = rows(&lines)
        .iter()
        .map(|r| r["t"].as_f64().unwrap())
        .collect();
    assert!(times.len() > 700, "{} rows", times.len());
    assert!(
        times.windows(2).all(|w| (w[1] - w[0] - 0.2).abs() < 1e-6),
        "a hole in the rows"
    );
}

#[test]
#[ignore = "needs pymavlink"]
fn a_vehicle_gone_for_good_leaves_the_alert_open_and_watch_tells_every_notifier() {
    let dir = tempfile::tempdir().unwrap();
    let Some(log) = generate(
        dir.path(),
        "gone.tlog",
        "silent-vehicle",
        &["--start", "100", "--for-good"],
    ) else {
        return;
    };
    let (lines, _) = radd_json(&["check", path_str(&log), "--format", "jsonl"], 1);
    let a = silence_alerts(&lines);
    let states: Vec<&str> = a.iter().map(|a| a["state"].as_str().unwrap()).collect();
    assert_eq!(states, ["raised", "open"]);

    let alerts_log = dir.path().join("alerts.jsonl");
    let hook = dir.path().join("hook.jsonl");
    let out = crate::radd()
        .args(["watch", path_str(&log)])
        .arg("--alerts-log")
        .arg(&alerts_log)
        .arg("--on-alert")
        .arg(format!("cat >> {}", hook.display()))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("the vehicle is silent: no HEARTBEAT (critical)"),
        "{stdout}"
    );
    for file in [&alerts_log, &hook] {
        let logged = json_lines(file);
        let silence: Vec<&str> = logged
            .iter()
            .filter(|a| a["kind"] == "silence")
            .map(|a| a["state"].as_str().unwrap())
            .collect();
        assert_eq!(silence, ["raised", "open"], "{}", file.display());
        assert!(
            logged
                .iter()
                .filter(|a| a["kind"] == "silence")
                .all(|a| a["severity"] == "critical")
        );
    }
}

#[test]
fn the_normal_flights_are_never_silent() {
    let mut silences = Vec::new();
    for entry in std::fs::read_dir(common::fixtures().join("sitl")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "tlog") {
            continue;
        }
        let source = source::open_file(&path, &OpenOptions::default()).unwrap();
        let mut stream = RowStream::new(source, AssemblerConfig::default());
        let _ = for_each_row(
            &mut stream,
            &StopToken::new(),
            |_| Ok::<(), ()>(()),
            |note| {
                if let Note::Silence(s, _) = note {
                    silences.push(format!("{}: {}", path.display(), s.describe()));
                }
                Ok(())
            },
        );
    }
    assert!(silences.is_empty(), "{silences:#?}");
}

/// Live: the vehicle stops talking while the ground station's heartbeats still come
/// through, then the link goes fully silent with the connection open. The alert is
/// raised while the heartbeats flow, critical, to the alerts log, the hook and back over
/// the link as a STATUSTEXT; it is still open when the link is lost for good.
#[test]
#[ignore = "needs pymavlink"]
fn live_silence_reaches_every_notifier_while_other_heartbeats_flow() {
    let dir = tempfile::tempdir().unwrap();
    let Some(log) = generate(dir.path(), "silent.tlog", "silent-vehicle", &[]) else {
        return;
    };
    let port = common::free_port().to_string();
    let report = dir.path().join("peer.json");
    let peer_log = dir.path().join("peer.err");
    // Log 50–70 s at 2×: 5 s of the vehicle, 5 s of the ground station alone; then the
    // connection stays open and silent for 8 s.
    let mut vehicle = peer(
        &[
            "serve",
            path_str(&log),
            "--tcp-listen",
            &port,
            "--from",
            "50",
            "--to",
            "70",
            "--speed",
            "2",
            "--hold",
            "8",
            "--report",
            path_str(&report),
        ],
        &peer_log,
    );
    // radd gives a link up after --reconnect-for 1 s: it starts once the peer listens
    // (loading the log in Python takes seconds on a loaded machine).
    wait_until(Duration::from_secs(60), "the peer listening", || {
        std::fs::read_to_string(&peer_log).is_ok_and(|l| l.contains("peers: serving"))
    });
    let alerts_log = dir.path().join("alerts.jsonl");
    let hook = dir.path().join("hook.jsonl");
    let err = dir.path().join("radd.err");
    let mut watch = Running::spawn(
        crate::radd()
            .args(["watch", &format!("tcp:127.0.0.1:{port}")])
            .args(["--notify", "statustext", "--reconnect-for", "1"])
            .arg("--alerts-log")
            .arg(&alerts_log)
            .arg("--on-alert")
            .arg(format!("cat >> {}", hook.display()))
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    // The clock starts when the peer serves radd: loading the log in Python can take
    // seconds on a loaded machine, and is not what is measured.
    // Raised before the peer has sent its last frame (the ground station's heartbeats are
    // still coming): a silent vehicle is noticed by time, not by the traffic.
    wait_until(Duration::from_secs(20), "the silence alert", || {
        json_lines(&alerts_log)
            .iter()
            .any(|a| a["kind"] == "silence" && a["state"] == "raised")
    });
    let peer_said = std::fs::read_to_string(&peer_log).unwrap();
    assert!(
        !peer_said.contains("holding the connection"),
        "raised only after the heartbeats stopped: {peer_said}"
    );
    let status = vehicle.wait(Duration::from_secs(30));
    assert!(status.success());
    let status = watch.wait(Duration::from_secs(30));
    let stderr = std::fs::read_to_string(&err).unwrap();
    assert_eq!(status.code(), Some(2), "the link lost for good: {stderr}");
    let logged = json_lines(&alerts_log);
    let silence: Vec<(&str, &str)> = logged
        .iter()
        .filter(|a| a["kind"] == "silence")
        .map(|a| {
            (
                a["state"].as_str().unwrap(),
                a["severity"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        silence,
        [("raised", "critical"), ("open", "critical")],
        "{stderr}"
    );
    assert_eq!(json_lines(&hook).len(), logged.len(), "the hook got each");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let statustexts = report["from_radd"]["frames"]["STATUSTEXT"]
        .as_u64()
        .unwrap_or(0);
    assert!(
        statustexts >= 1,
        "the ground station got the alert: {report}"
    );
}
