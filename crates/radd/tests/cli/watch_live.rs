//! `radd watch` and `radd replay` against peers radd's authors did not write: pymavlink
//! (ArduPilot's Python MAVLink) plays the vehicle and the ground station.
//!
//! Skipped when python3 or pymavlink is missing, except under `CI=true`, where that fails.

use crate::common;

use common::pymavlink_available;
use common::{free_port, root};

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const FAULT_FLIGHT: &str = "fixtures/sitl/motor_failure_crash_01.tlog";
/// labels.json: the motor fails at boot 78.394 s; the log ends before it is cleared.
const FAULT_START_S: f64 = 78.394;

/// A child process killed when dropped, its stdout read line by line.
struct Proc {
    child: Child,
    out: Option<Box<dyn BufRead>>,
}

impl Proc {
    fn spawn(cmd: &mut Command) -> Proc {
        let mut child = cmd.stdout(Stdio::piped()).spawn().expect("spawn");
        let out = child
            .stdout
            .take()
            .map(|o: ChildStdout| Box::new(BufReader::new(o)) as Box<dyn BufRead>);
        Proc { child, out }
    }

    fn line(&mut self) -> String {
        let mut line = String::new();
        self.out
            .as_mut()
            .unwrap()
            .read_line(&mut line)
            .expect("output");
        line.trim().to_string()
    }

    fn wait(&mut self, limit: Duration) -> std::process::ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                panic!("process did not finish within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn radd() -> Command {
    let mut c = crate::radd();
    c.current_dir(root());
    c
}

fn json_lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn wait_until(limit: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The ground-station topology of a companion computer: the vehicle's side (here the
/// pymavlink server, which is also the ground station reading what comes back, as a
/// router forwards it) serves the link; `radd watch` is a TCP client on it and answers
/// on the same connection.
/// Runs `radd watch tcp:… --notify statustext --alerts-log …` on the fault flight served by
/// pymavlink at 10×; returns the alerts radd logged and what the ground station received.
fn watch_with_a_ground_station(extra: &[&str]) -> (Vec<Value>, Vec<Value>) {
    watch_with_a_ground_station_expecting(extra, true)
}

fn watch_with_a_ground_station_expecting(
    extra: &[&str],
    alerts_expected: bool,
) -> (Vec<Value>, Vec<Value>) {
    let dir = tempfile::tempdir().unwrap();
    let recv = dir.path().join("received.jsonl");
    let alerts = dir.path().join("alerts.jsonl");
    let port = free_port();
    let mut gcs = Proc::spawn(
        Command::new("python3")
            .arg(common::peer("serve_tlog.py"))
            .arg(root().join(FAULT_FLIGHT))
            .args(["--port", &port.to_string(), "--speed", "10"])
            .arg("--received")
            .arg(&recv),
    );
    assert!(gcs.line().starts_with("listening"));
    let err = dir.path().join("stderr");
    let mut watch = Proc::spawn(
        radd()
            .args(["watch", &format!("tcp:127.0.0.1:{port}")])
            .args(["--notify", "statustext", "--reconnect-for", "1"])
            .arg("--alerts-log")
            .arg(&alerts)
            .args(extra)
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    // radd first: if it fails at once, the server would wait for it for ever.
    let status = watch.wait(Duration::from_secs(40));
    let stderr = std::fs::read_to_string(&err).unwrap();
    // The alert is in the alerts log; the exit code says the link was then lost for
    // good (the peer ended and --reconnect-for ran out): 2.
    assert_eq!(status.code(), Some(2), "the link lost for good: {stderr}");
    assert!(stderr.contains("link lost"), "{stderr}");
    assert_eq!(
        json_lines(&alerts)
            .iter()
            .any(|a| a["state"] == "raised" || a["state"] == "escalated"),
        alerts_expected,
        "an alert was reported"
    );
    assert_eq!(gcs.line().split_whitespace().next(), Some("sent"));
    let said = json_lines(&recv);
    assert!(said.iter().all(|m| m["type"] != "BAD_DATA"), "{said:?}");
    let texts = said
        .into_iter()
        .filter(|m| m["type"] == "STATUSTEXT")
        .collect();
    (json_lines(&alerts), texts)
}

/// The ground-station topology of a companion computer: the vehicle's side (here the
/// pymavlink server, which is also the ground station reading what comes back, as a
/// router forwards it) serves the link; `radd watch` is a TCP client on it and answers
/// on the same connection.
#[test]
#[ignore = "needs pymavlink"]
fn the_ground_station_gets_the_alert_as_statustext_within_two_seconds() {
    if !pymavlink_available() {
        return;
    }
    let (logged, texts) = watch_with_a_ground_station(&[]);
    let raised: Vec<&Value> = logged.iter().filter(|a| a["state"] == "raised").collect();
    assert!(!raised.is_empty(), "no alert raised: {logged:?}");
    // The failing motor swings the rates (a warning) before the quad leaves its attitude
    // target and the motor saturates (critical rules): the same alert, told again.
    assert_eq!(raised[0]["severity"], "warning", "{logged:?}");
    let escalated = logged
        .iter()
        .find(|a| a["state"] == "escalated")
        .unwrap_or_else(|| panic!("never critical: {logged:?}"));
    assert_eq!(escalated["severity"], "critical");
    assert_eq!(escalated["start"], raised[0]["start"], "{logged:?}");
    check_statustexts(&logged, &texts);

    // Told only of critical alerts, the ground station hears of this one as it turns
    // critical, and of its end.
    let (logged, texts) = watch_with_a_ground_station(&["--min-severity", "critical"]);
    let states: Vec<&str> = logged.iter().filter_map(|a| a["state"].as_str()).collect();
    assert_eq!(states.first(), Some(&"escalated"), "{logged:?}");
    assert!(!states.contains(&"raised"), "{logged:?}");
    check_statustexts(&logged, &texts);
}

/// Every alert logged reached the ground station within 2 s of radd's decision, as its
/// first reason in words in one message, at its severity.
fn check_statustexts(logged: &[Value], texts: &[Value]) {
    for alert in logged {
        let start = alert["start"].as_f64().unwrap();
        assert!(
            start >= FAULT_START_S,
            "an alert at {start} s, before the motor failed"
        );
        let text = alert["text"].as_str().unwrap();
        let got = received(texts, text)
            .unwrap_or_else(|| panic!("the ground station never got {text:?}: {texts:?}"));
        let latency = got["time"].as_f64().unwrap() - alert["wall_t"].as_f64().unwrap();
        assert!(
            (0.0..=2.0).contains(&latency),
            "{text:?} arrived {latency:.3} s after radd decided"
        );
        // The text is the alert's first reason in words, in one message.
        let first = alert["summary"][0].as_str().unwrap().replace('°', "deg");
        let (severity, prefix) =
            match (alert["state"].as_str().unwrap(), alert["severity"].as_str()) {
                ("raised" | "escalated", Some("critical")) => (2, "radd: ".to_string()),
                ("raised", Some("warning")) => (4, "radd: ".to_string()),
                ("cleared", _) => (
                    6,
                    format!(
                        "radd: clear {:.0}s: ",
                        alert["end"].as_f64().unwrap() - start
                    ),
                ),
                s => panic!("{s:?} over a finished link"),
            };
        let whole = format!("{prefix}{first}");
        assert_eq!(text, &whole[..whole.len().min(50)]);
        assert_eq!(
            got["fields"]["severity"], severity,
            "CRITICAL / WARNING / INFO"
        );
        assert_eq!(
            (got["sysid"].as_u64(), got["compid"].as_u64()),
            (Some(1), Some(191))
        );
        assert_eq!(got["version"], 2);
        let single = text.len() <= 50;
        assert_eq!(
            got["fields"]["id"] == 0,
            single,
            "only a text over 50 characters is chunked"
        );
    }
    let messages: usize = logged
        .iter()
        .map(|a| a["text"].as_str().unwrap().len().div_ceil(50))
        .sum();
    assert_eq!(
        texts.len(),
        messages,
        "one STATUSTEXT per alert, or its chunks"
    );
}

/// The last STATUSTEXT that completes `text`: one message with id 0, or the chunks of one
/// non-zero id joined in chunk order.
fn received<'a>(texts: &'a [Value], text: &str) -> Option<&'a Value> {
    if let Some(m) = texts
        .iter()
        .find(|m| m["fields"]["text"] == text && m["fields"]["id"] == 0)
    {
        return Some(m);
    }
    let first = texts.iter().find(|m| {
        m["fields"]["id"] != 0
            && m["fields"]["chunk_seq"] == 0
            && text.starts_with(m["fields"]["text"].as_str().unwrap_or("\u{0}"))
    })?;
    let mut chunks: Vec<&Value> = texts
        .iter()
        .filter(|m| m["fields"]["id"] == first["fields"]["id"])
        .collect();
    chunks.sort_by_key(|m| m["fields"]["chunk_seq"].as_u64());
    let joined: String = chunks
        .iter()
        .filter_map(|m| m["fields"]["text"].as_str())
        .collect();
    (joined.trim_end_matches('\0') == text).then(|| *chunks.last().unwrap_or(&first))
}

/// An alert the ensemble alone raised (no rules given) goes out as a WARNING, with the
/// ids radd was given; `--min-severity critical` holds it back from every notifier.
#[test]
#[ignore = "needs pymavlink"]
fn an_ensemble_only_alert_is_a_warning_and_min_severity_critical_holds_it_back() {
    if !pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let no_rules = dir.path().join("none.toml");
    std::fs::write(&no_rules, "").unwrap();
    let model = common::builtin_model();
    let args = [
        "--rules",
        no_rules.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--sysid",
        "7",
        "--compid",
        "25",
    ];
    let (logged, texts) = watch_with_a_ground_station(&args);
    let raised: Vec<&Value> = logged.iter().filter(|a| a["state"] == "raised").collect();
    assert!(!raised.is_empty(), "{logged:?}");
    for alert in &raised {
        assert_eq!(alert["severity"], "warning");
        let text = alert["text"].as_str().unwrap();
        assert!(text.starts_with("radd: unusual flight data"), "{text:?}");
        let got = received(&texts, text)
            .unwrap_or_else(|| panic!("the ground station never got {text:?}: {texts:?}"));
        assert_eq!(got["fields"]["severity"], 4, "WARNING");
        assert_eq!(
            (got["sysid"].as_u64(), got["compid"].as_u64()),
            (Some(7), Some(25))
        );
    }
    let mut held = args.to_vec();
    held.extend(["--min-severity", "critical"]);
    let (logged, texts) = watch_with_a_ground_station_expecting(&held, false);
    assert!(logged.is_empty(), "{logged:?}");
    assert!(texts.is_empty(), "{texts:?}");
}

/// Whether any process of `group` is still alive (zombies count as gone).
fn group_alive(group: u32) -> bool {
    std::fs::read_dir("/proc").unwrap().flatten().any(|e| {
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            return false;
        };
        // pid (comm) state ppid pgrp …; comm may hold spaces, so split after the ')'.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            return false;
        };
        let f: Vec<&str> = rest.split_whitespace().collect();
        f.len() > 3 && f[0] != "Z" && f[2] == group.to_string()
    })
}

#[test]
fn a_hanging_hook_is_killed_at_its_timeout_and_detection_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let alerts = dir.path().join("alerts.jsonl");
    let pids = dir.path().join("pids");
    let port = free_port();
    let mut replay = replay_on(port, FAULT_FLIGHT, "20");
    // Each run saves its alert, notes its pid (the shell leads its process group), hangs.
    let hook = format!(
        "cat > {dir}/hook.$$.json; echo $$ >> {pids}; sleep 100",
        dir = dir.path().display(),
        pids = pids.display()
    );
    let timeout = 3.0;
    let err = dir.path().join("stderr");
    let mut watch = Proc::spawn(
        radd()
            .args([
                "watch",
                &format!("tcp:127.0.0.1:{port}"),
                "--reconnect-for",
                "1",
            ])
            .args([
                "--on-alert",
                &hook,
                "--on-alert-timeout",
                &timeout.to_string(),
            ])
            .arg("--alerts-log")
            .arg(&alerts)
            .stderr(std::fs::File::create(&err).unwrap()),
    );
    let read_pids = || -> Vec<u32> {
        std::fs::read_to_string(&pids)
            .unwrap_or_default()
            .lines()
            .map(|l| l.trim().parse().unwrap())
            .collect()
    };
    wait_until(Duration::from_secs(30), "the first hook run", || {
        !read_pids().is_empty()
    });
    let first = read_pids()[0];
    let started = Instant::now();
    // The alert clears 26 flight seconds later (1.3 s at 20×): logged while the first
    // hook still hangs, so the hook did not hold up detection.
    wait_until(
        Duration::from_secs(20),
        "the clear in the alerts log",
        || json_lines(&alerts).iter().any(|a| a["state"] == "cleared"),
    );
    let cleared_after = started.elapsed();
    assert!(
        group_alive(first),
        "the first hook is gone {cleared_after:?} after it started, before its timeout"
    );
    wait_until(Duration::from_secs(10), "the first hook killed", || {
        !group_alive(first)
    });
    let killed_after = started.elapsed();
    assert!(
        killed_after.as_secs_f64() >= timeout - 0.5,
        "killed after {killed_after:?}, before the {timeout} s timeout"
    );
    let status = watch.wait(Duration::from_secs(30));
    let stderr = std::fs::read_to_string(&err).unwrap();
    assert_eq!(status.code(), Some(2), "the link lost for good: {stderr}");
    assert!(replay.wait(Duration::from_secs(10)).success());

    let logged = json_lines(&alerts);
    let states: Vec<&str> = logged
        .iter()
        .map(|a| a["state"].as_str().unwrap())
        .collect();
    // Raised as a warning (the rates swing), told again as it turns critical.
    assert_eq!(states, ["raised", "escalated", "cleared"], "{stderr}");
    // Every run happened, one after the other, each killed with its whole group.
    let runs = read_pids();
    assert_eq!(runs.len(), 3, "{runs:?}\n{stderr}");
    for pid in &runs {
        assert!(!group_alive(*pid), "hook {pid} still running");
    }
    assert_eq!(
        stderr
            .matches("--on-alert still running after 3.0 s: killed")
            .count(),
        3,
        "{stderr}"
    );
    // Each got its alert on stdin, as radd logged it.
    for (pid, line) in runs.iter().zip(&logged) {
        let got: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(format!("hook.{pid}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(&got, line);
    }
}

/// The rows of a file as `radd rows FILE` prints them, without the receiver's clock.
fn rows_of(source: &str, extra: &[&str]) -> Vec<Value> {
    let out = radd()
        .args(["rows", source, "--format", "jsonl"])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("recv_t");
            v
        })
        .collect()
}

/// `radd replay LOG` on a free port, once it listens (it says so on stderr, after binding).
/// Playback starts with the first client.
fn replay_on(port: u16, log: &str, speed: &str) -> Proc {
    let mut child = radd()
        .args(["replay", log])
        .args([
            "--serve",
            &format!("tcpin:127.0.0.1:{port}"),
            "--speed",
            speed,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let err = child.stderr.take().unwrap();
    let mut p = Proc {
        child,
        out: Some(Box::new(BufReader::new(err))),
    };
    let line = p.line();
    assert!(
        line.contains("waiting for a client"),
        "replay said {line:?}"
    );
    p
}

#[test]
fn a_replay_read_by_radd_gives_the_rows_of_the_file() {
    let port = free_port();
    let mut replay = replay_on(port, FAULT_FLIGHT, "25");
    let live = rows_of(
        &format!("tcp:127.0.0.1:{port}"),
        &["--reconnect-for", "0.5"],
    );
    let file = rows_of(FAULT_FLIGHT, &[]);
    assert_eq!(live.len(), file.len());
    for (l, f) in live.iter().zip(&file) {
        assert_eq!(l, f, "row t={} differs", f["t"]);
    }
    assert!(replay.wait(Duration::from_secs(10)).success());
}

#[test]
#[ignore = "needs pymavlink"]
fn a_replay_read_by_pymavlink_gives_the_messages_of_the_file() {
    if !pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let mut replay = replay_on(port, FAULT_FLIGHT, "25");
    let (from_link, from_file) = (dir.path().join("link"), dir.path().join("file"));
    let mut client = Proc::spawn(
        Command::new("python3")
            .arg(common::peer("read_stream.py"))
            .args(["--connect", &format!("127.0.0.1:{port}")])
            .arg("--out")
            .arg(&from_link),
    );
    assert_eq!(client.line(), "connected");
    let read = client.line();
    assert!(client.wait(Duration::from_secs(40)).success());
    let file = Command::new("python3")
        .arg(common::peer("read_stream.py"))
        .arg("--file")
        .arg(root().join(FAULT_FLIGHT))
        .arg("--out")
        .arg(&from_file)
        .status()
        .unwrap();
    assert!(file.success());
    let a = std::fs::read_to_string(&from_link).unwrap();
    let b = std::fs::read_to_string(&from_file).unwrap();
    let (a, b): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    assert!(b.len() > 10_000, "{read}: {} messages in the file", b.len());
    assert_eq!(a.len(), b.len(), "{read}");
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "message {i} differs");
    }
    assert!(!a.iter().any(|l| l.contains("BAD_DATA")));
    assert!(replay.wait(Duration::from_secs(10)).success());
}
