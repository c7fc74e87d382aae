//! Live, against a peer nobody here wrote: pymavlink (ArduPilot's Python MAVLink) serves a
//! fixture tlog over TCP at 20-25× flight speed, and `radd rows tcp:…` must produce the
//! rows `radd rows FILE` does. Then the server is killed mid-flight and restarted later in
//! the flight: radd reconnects, marks the gap and goes on.
//!
//! Skipped when python3 or pymavlink is missing, except under `CI=true`, where that fails.

use crate::common;
use crate::support::Running;

use common::pymavlink_available;
use common::{free_port, root};

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const FLIGHT: &str = "fixtures/sitl/normal_01.tlog";

/// A pymavlink server process, killed when dropped.
struct Server {
    child: Child,
    out: BufReader<ChildStdout>,
}

impl Server {
    fn start(port: u16, speed: f64, extra: &[String], received: &Path) -> Server {
        let mut child = Command::new("python3")
            .arg(common::peer("serve_tlog.py"))
            .arg(root().join(FLIGHT))
            .args(["--port", &port.to_string(), "--speed", &speed.to_string()])
            .arg("--received")
            .arg(received)
            .args(extra)
            .stdout(Stdio::piped())
            .spawn()
            .expect("start the pymavlink server");
        let out = BufReader::new(child.stdout.take().unwrap());
        let mut server = Server { child, out };
        let line = server.line();
        assert!(line.starts_with("listening"), "server said {line:?}");
        server
    }

    fn line(&mut self) -> String {
        let mut line = String::new();
        self.out.read_line(&mut line).expect("server output");
        line.trim().to_string()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// radd running `rows SOURCE --format jsonl`, its rows collected as they come.
fn start_rows(source: &str, extra: &[&str], stderr: &Path) -> Running {
    Running::spawn(
        crate::radd()
            // One-second rows: the test is about the link, counted in whole rows.
            .args(["rows", source, "--format", "jsonl", "--rate", "1"])
            .args(extra)
            .stderr(std::fs::File::create(stderr).unwrap()),
    )
}

/// The time of the last row radd has printed (-1 before the first).
fn last_t(radd: &Running) -> f64 {
    radd.lines().last().map_or(-1.0, |l| {
        let row: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"));
        row["t"].as_f64().unwrap()
    })
}

/// The rows of the file as `radd rows FILE` prints them, without the receive time.
fn file_rows() -> Vec<Value> {
    let out = crate::radd()
        .args(["rows", FLIGHT, "--format", "jsonl", "--rate", "1"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success());
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| without_recv(serde_json::from_str(l).unwrap()))
        .collect()
}

/// `recv_t` is the receiver's clock: the one thing that must differ between a live link
/// and the file it replays.
fn without_recv(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("recv_t");
    v
}

/// `row` less the derived values worked out from the flight's earlier rows, which a
/// stream that lost rows in a gap has seen fewer of.
fn without_earlier_rows(mut row: Value) -> Value {
    if let Some(values) = row["values"].as_object_mut() {
        for f in radd_core::telemetry::derived::FROM_EARLIER_ROWS {
            values.remove(f.name());
        }
    }
    row
}

fn received(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn wait_until(limit: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
#[ignore = "needs pymavlink"]
fn a_live_replay_gives_the_rows_of_the_file() {
    if !pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let recv = dir.path().join("received.jsonl");
    let port = free_port();
    let mut server = Server::start(port, 25.0, &[], &recv);
    let err = dir.path().join("stderr");
    let mut radd = start_rows(
        &format!("tcp:127.0.0.1:{port}"),
        &["--reconnect-for", "1"],
        &err,
    );
    assert_eq!(
        server.line().split_whitespace().next(),
        Some("sent"),
        "the server finished the flight"
    );
    let status = radd.wait(Duration::from_secs(40));
    let stderr = std::fs::read_to_string(&err).unwrap();
    assert!(status.success(), "{status}: {stderr}");

    let live: Vec<Value> = radd.json().into_iter().map(without_recv).collect();
    let file = file_rows();
    assert_eq!(live.len(), file.len(), "{stderr}");
    for (l, f) in live.iter().zip(&file) {
        assert_eq!(l, f, "row t={} differs", f["t"]);
    }
    assert!(
        stderr.contains(&format!("connected to 127.0.0.1:{port}")),
        "{stderr}"
    );
    assert!(stderr.contains("giving up"), "{stderr}");

    // What radd said, as pymavlink parsed it (CRC checked).
    let said = received(&recv);
    assert!(
        said.iter().all(|m| m["type"] != "BAD_DATA"),
        "pymavlink rejected a frame: {said:?}"
    );
    let heartbeats: Vec<&Value> = said.iter().filter(|m| m["type"] == "HEARTBEAT").collect();
    // The flight takes 6.4 s at 25×: one heartbeat a second.
    assert!(
        (5..=9).contains(&heartbeats.len()),
        "{} heartbeats",
        heartbeats.len()
    );
    for hb in &heartbeats {
        assert_eq!(
            (hb["sysid"].as_u64(), hb["compid"].as_u64()),
            (Some(255), Some(190))
        );
        assert_eq!(hb["fields"]["type"], 6, "MAV_TYPE_GCS");
        assert_eq!(hb["fields"]["autopilot"], 8, "MAV_AUTOPILOT_INVALID");
        assert_eq!(hb["fields"]["base_mode"], 0, "not armed");
    }
    let intervals: Vec<&Value> = said
        .iter()
        .filter(|m| m["type"] == "COMMAND_LONG" && m["fields"]["command"] == 511)
        .collect();
    let attitude = intervals
        .iter()
        .find(|m| m["fields"]["param1"] == 30.0)
        .expect("ATTITUDE interval asked for");
    assert_eq!(attitude["fields"]["param2"], 100_000.0, "10 Hz");
    assert_eq!(
        (
            attitude["fields"]["target_system"].as_u64(),
            attitude["fields"]["target_component"].as_u64()
        ),
        (Some(1), Some(1))
    );
    assert!(
        intervals.len() >= 10,
        "{} SET_MESSAGE_INTERVAL",
        intervals.len()
    );
}

#[test]
#[ignore = "needs pymavlink"]
fn a_killed_server_is_reconnected_and_the_gap_marked() {
    if !pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let recv = dir.path().join("received.jsonl");
    let port = free_port();
    // Between two waypoints (reached at 76.2 s and 88.0 s): the stretch the restart skips
    // holds nothing the rows after it remember.
    let (pause_ms, resume_ms) = (78_000, 82_000);
    let mut first = Server::start(
        port,
        20.0,
        &["--pause-at-boot-ms".into(), pause_ms.to_string()],
        &recv,
    );
    let err = dir.path().join("stderr");
    let mut radd = start_rows(
        &format!("tcp:127.0.0.1:{port}"),
        &["--reconnect-for", "10"],
        &err,
    );
    assert!(first.line().starts_with("paused at"));
    wait_until(Duration::from_secs(10), "rows up to the pause", || {
        last_t(&radd) >= 76.0
    });
    drop(first); // SIGKILL, mid-flight, with the connection open
    std::thread::sleep(Duration::from_secs(1));
    let mut second = Server::start(
        port,
        20.0,
        &["--from-boot-ms".into(), resume_ms.to_string()],
        &recv,
    );
    assert_eq!(
        second.line().split_whitespace().next(),
        Some("sent"),
        "the second server finished the flight"
    );
    wait_until(
        Duration::from_secs(10),
        "the rows of the flight's end",
        || last_t(&radd) >= 159.0,
    );

    // Ctrl-C stops it cleanly.
    let asked = Instant::now();
    let kill = Command::new("kill")
        .args(["-INT", &radd.child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = radd.wait(Duration::from_secs(5));
    assert!(
        asked.elapsed() < Duration::from_secs(3),
        "took {:?} to stop",
        asked.elapsed()
    );
    let stderr = std::fs::read_to_string(&err).unwrap();
    assert!(status.success(), "{status}: {stderr}");
    assert_eq!(
        stderr
            .matches(&format!("connected to 127.0.0.1:{port}"))
            .count(),
        2,
        "{stderr}"
    );
    assert!(stderr.contains("gap in the stream"), "{stderr}");

    let live: Vec<Value> = radd.json().into_iter().map(without_recv).collect();
    let file = file_rows();
    let at = |t: f64| {
        file.iter()
            .find(|r| r["t"] == t)
            .unwrap_or_else(|| panic!("no file row at {t}"))
    };
    let gaps: Vec<usize> = (0..live.len())
        .filter(|&i| live[i]["gap_before"] == true)
        .collect();
    assert_eq!(gaps.len(), 1, "one gap: {gaps:?}");
    let g = gaps[0];
    let t_gap = live[g]["t"].as_f64().unwrap();
    assert!(
        t_gap >= f64::from(resume_ms) / 1000.0 - 1.0,
        "the first row after the gap is at {t_gap}"
    );
    assert!(live[g - 1]["t"].as_f64().unwrap() < f64::from(pause_ms) / 1000.0);
    assert_eq!(at(t_gap)["gap_before"], false);

    // Before the gap: the file's rows from the start, except the last, cut short by the kill.
    assert_eq!(live[0]["t"], file[0]["t"]);
    for (l, f) in live[..g - 1].iter().zip(&file) {
        assert_eq!(l, f, "row t={} before the gap differs", f["t"]);
    }
    // After the gap: the first row holds part of a second; every later one is the file's.
    let after = &live[g + 1..];
    assert!(after.len() >= 70, "only {} rows after the gap", after.len());
    for l in after {
        assert_eq!(
            without_earlier_rows(l.clone()),
            without_earlier_rows(at(l["t"].as_f64().unwrap()).clone()),
            "row t={} after the gap differs",
            l["t"]
        );
    }
    // Both servers were asked for streams: radd asks again after reconnecting.
    let asked_twice = received(&recv)
        .iter()
        .filter(|m| m["type"] == "COMMAND_LONG" && m["fields"]["param1"] == 30.0)
        .count();
    assert_eq!(asked_twice, 2);
}
