//! The command-latency rules on a real flight. The SITL fixtures carry no ground-station
//! commands, so these tests write a copy of normal_05.tlog with a ground station's
//! commands spliced in at chosen moments (as Mission Planner sends them: system 255,
//! component 190) and the vehicle's answer where the test wants it, then run
//! `radd check` on the copy as a user would.

use crate::common;

use std::path::Path;

use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};
use mavlink::{MAVLinkV2MessageRaw, MavHeader};
use radd_core::event::Event;
use radd_core::source::Source;
use radd_core::source::tlog::TlogReader;
use serde_json::Value;

use common::root;

const FLIGHT: &str = "fixtures/sitl/normal_05.tlog";
const GCS: (u8, u8) = (255, 190);
const VEHICLE: (u8, u8) = (1, 1);
/// ArduCopter's custom_mode for AUTO: normal_05 is switched from GUIDED to AUTO to start
/// its mission.
const AUTO: u32 = 3;

/// The flight's records: (receive time µs, frame bytes, message).
fn records() -> Vec<(u64, Vec<u8>, MavMessage)> {
    let mut tlog = TlogReader::open(&root().join(FLIGHT), None)
        .unwrap()
        .keep_frames();
    let mut out = Vec::new();
    while let Some(ev) = tlog.next_event() {
        if let Event::Message(m) = ev {
            out.push((m.recv_us, tlog.last_frame().to_vec(), m.msg));
        }
    }
    out
}

fn frame((sysid, compid): (u8, u8), msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(
        MavHeader {
            system_id: sysid.into(),
            component_id: compid,
            sequence: 0,
        },
        msg,
    );
    raw.raw_bytes().to_vec()
}

/// Writes the flight with `extra` frames (receive time µs, frame) in time order.
fn write_with(path: &Path, extra: Vec<(u64, Vec<u8>)>) {
    let mut all: Vec<(u64, Vec<u8>)> = records().into_iter().map(|(t, f, _)| (t, f)).collect();
    all.extend(extra);
    // Stable: a spliced frame goes after the flight's own frames of the same µs.
    all.sort_by_key(|(t, _)| *t);
    let mut bytes = Vec::new();
    for (t, f) in all {
        bytes.extend_from_slice(&t.to_be_bytes());
        bytes.extend_from_slice(&f);
    }
    std::fs::write(path, bytes).unwrap();
}

fn command(cmd: apm::MavCmd, param2: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        target_system: VEHICLE.0,
        target_component: VEHICLE.1,
        command: cmd,
        param1: 1.0,
        param2,
        ..Default::default()
    })
}

fn ack(cmd: apm::MavCmd) -> MavMessage {
    MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
        command: cmd,
        result: apm::MavResult::MAV_RESULT_ACCEPTED,
        ..Default::default()
    })
}

/// `radd check --format jsonl` of a file: its exit code and JSON lines.
fn check(path: &Path) -> (i32, Vec<Value>) {
    let out = crate::radd()
        .arg("check")
        .arg(path)
        .args(["--format", "jsonl"])
        .output()
        .unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (out.status.code().unwrap(), lines)
}

/// (row time, value) of every violation of `rule`.
fn violations(lines: &[Value], rule: &str) -> Vec<(f64, f64)> {
    lines
        .iter()
        .filter(|l| l["type"] == "row")
        .flat_map(|l| {
            let t = l["t"].as_f64().unwrap();
            l["violations"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|v| v["rule"] == rule)
                .map(move |v| (t, v["value"].as_f64().unwrap()))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Answered latencies whose request starts with `request`: (row time, seconds).
fn answered(lines: &[Value], request: &str) -> Vec<(f64, f64)> {
    lines
        .iter()
        .filter(|l| l["type"] == "row")
        .flat_map(|l| {
            let t = l["t"].as_f64().unwrap();
            l["latencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|x| x["answered"] == true)
                .filter(|x| x["request"].as_str().unwrap().starts_with(request))
                .map(move |x| (t, x["seconds"].as_f64().unwrap()))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A moment on the mission (receive clock, µs): half-way through the flight's records.
fn mid_flight() -> u64 {
    let r = records();
    r[r.len() / 2].0
}

#[test]
fn a_prompt_ack_is_quiet_a_slow_one_is_flagged_a_missing_one_alerts() {
    let dir = tempfile::tempdir().unwrap();
    let cmd = apm::MavCmd::MAV_CMD_DO_CHANGE_SPEED;
    let at = mid_flight();
    let variant = |name: &str, ack_after_us: Option<u64>| {
        let path = dir.path().join(name);
        let mut extra = vec![(at, frame(GCS, &command(cmd, 5.0)))];
        if let Some(after) = ack_after_us {
            extra.push((at + after, frame(VEHICLE, &ack(cmd))));
        }
        write_with(&path, extra);
        check(&path)
    };

    // Acknowledged after 0.2 s: timed, and within the 2 s limit.
    let (code, lines) = variant("prompt.tlog", Some(200_000));
    let times = answered(&lines, "COMMAND_LONG:MAV_CMD_DO_CHANGE_SPEED");
    assert_eq!(times.len(), 1, "{times:?}");
    assert!((times[0].1 - 0.2).abs() < 1e-3, "{times:?}");
    assert!(violations(&lines, "domain.command-long-ack").is_empty());
    assert_eq!(code, 0, "a normal flight with a prompt ack raises no alert");

    // After 2.6 s: the row that holds the ack breaks the rule by 0.6 s, and the rows while
    // it was waiting past 2 s say so too; one late answer, fewer rows than the window's
    // share, is not an alert. (A wait past the 2-s bound that outlasts the window's share
    // is: the "never acknowledged" case below.)
    let (code, lines) = variant("slow.tlog", Some(2_600_000));
    let times = answered(&lines, "COMMAND_LONG:MAV_CMD_DO_CHANGE_SPEED");
    assert_eq!(times.len(), 1);
    assert!((times[0].1 - 2.6).abs() < 1e-3, "{times:?}");
    let broken = violations(&lines, "domain.command-long-ack");
    assert!(!broken.is_empty());
    assert!(
        broken.iter().any(|&(_, v)| (v - 2.6).abs() < 1e-3),
        "{broken:?}"
    );
    assert!(broken.iter().all(|&(_, v)| v > 2.0 && v <= 2.6 + 1e-9));
    // Only the wait past its bound (from 2 s to the answer at 2.6 s) breaks it.
    let span = broken[broken.len() - 1].0 - broken[0].0;
    assert!(span <= 0.6 + 1e-6, "{broken:?}");
    assert_eq!(code, 0);

    // Never acknowledged: every row from 2 s on says how long it has waited, and the
    // window raises an alert naming the rule.
    let (code, lines) = variant("lost.tlog", None);
    let broken = violations(&lines, "domain.command-long-ack");
    assert!(broken.len() >= 20, "{} rows", broken.len());
    assert!(broken.windows(2).all(|w| w[1].1 > w[0].1), "the wait grows");
    assert_eq!(code, 1);
    let alert = lines
        .iter()
        .find(|l| l["type"] == "alert" && l["reasons"]["domain.command-long-ack"].is_number())
        .expect("an alert driven by the latency rule");
    let start = alert["start"].as_f64().unwrap();
    assert!(
        start >= broken[0].0 && start <= broken[0].0 + 5.0,
        "{alert}"
    );
}

#[test]
fn a_mode_change_counts_until_the_heartbeat_shows_the_new_mode() {
    // The flight's own switch to AUTO: its first HEARTBEAT in AUTO.
    let auto_at = records()
        .into_iter()
        .find_map(|(t, _, m)| match m {
            MavMessage::HEARTBEAT(hb) if hb.custom_mode == AUTO => Some(t),
            _ => None,
        })
        .expect("normal_05 flies its mission in AUTO");
    let dir = tempfile::tempdir().unwrap();
    let asked = |name: &str, before_us: u64| {
        let path = dir.path().join(name);
        let set_mode = command(apm::MavCmd::MAV_CMD_DO_SET_MODE, AUTO as f32);
        write_with(&path, vec![(auto_at - before_us, frame(GCS, &set_mode))]);
        check(&path).1
    };

    // Asked 0.5 s before the vehicle switched: answered by that heartbeat, in time.
    let lines = asked("in_time.tlog", 500_000);
    let times = answered(&lines, "MAV_CMD_DO_SET_MODE:AUTO");
    assert_eq!(times.len(), 1, "{times:?}");
    assert!((times[0].1 - 0.5).abs() < 1e-3, "{times:?}");
    assert!(violations(&lines, "domain.mode-change-command").is_empty());

    // Asked 6 s before: the heartbeats kept the old mode, so the rule is broken on the
    // rows from 2 s after the request until AUTO shows.
    let lines = asked("late.tlog", 6_000_000);
    let times = answered(&lines, "MAV_CMD_DO_SET_MODE:AUTO");
    assert_eq!(times.len(), 1);
    assert!((times[0].1 - 6.0).abs() < 1e-3, "{times:?}");
    let broken = violations(&lines, "domain.mode-change-command");
    assert!(broken.len() >= 3, "{broken:?}");
    assert!(broken.iter().all(|&(_, v)| v > 2.0 && v <= 6.0 + 1e-9));
    let auto_row = lines
        .iter()
        .find(|l| l["type"] == "row" && l["mode"] == "AUTO")
        .map(|l| l["t"].as_f64().unwrap())
        .unwrap();
    assert!(
        broken.iter().all(|&(t, _)| t <= auto_row),
        "{broken:?} {auto_row}"
    );
}

#[test]
fn commands_to_another_system_are_not_the_vehicles_to_answer() {
    let dir = tempfile::tempdir().unwrap();
    let cmd = apm::MavCmd::MAV_CMD_REQUEST_MESSAGE;
    let r = records();
    let (first, last) = (r[0].0, r[r.len() - 1].0);
    // A ground station asking system 2 (another vehicle on the radio) every 10 s: the
    // vehicle never answers those, and must not be charged for them.
    let to = |target: u8| {
        move |t: u64| {
            let mut c = command(cmd, 0.0);
            if let MavMessage::COMMAND_LONG(d) = &mut c {
                d.target_system = target;
            }
            (t, frame(GCS, &c))
        }
    };
    let every_10_s = || (first + 5_000_000..last).step_by(10_000_000);
    let foreign = dir.path().join("foreign.tlog");
    write_with(&foreign, every_10_s().map(to(2)).collect());
    let (code, lines) = check(&foreign);
    assert!(violations(&lines, "domain.command-long-ack").is_empty());
    assert_eq!(code, 0);
    // The same commands sent to everyone (target 0) are the vehicle's too: unanswered,
    // they break the rule.
    let broadcast = dir.path().join("broadcast.tlog");
    write_with(&broadcast, every_10_s().map(to(0)).collect());
    let (_, lines) = check(&broadcast);
    assert!(!violations(&lines, "domain.command-long-ack").is_empty());
}
