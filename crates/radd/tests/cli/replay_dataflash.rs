//! `radd replay` of a DataFlash .bin: the log's records go out as the MAVLink messages the
//! mapping table reads them from, and what reads them back gets the log's rows.
//!
//! - `radd rows tcp:` of the replay against `radd rows FILE`: the same row times, phases,
//!   modes and texts; every value within what its MAVLink field can carry (the tolerance
//!   is worked out from the mapping table: a float field to f32 precision, an integer one
//!   to half its step); the fields that cannot survive named.
//! - pymavlink reading the replay: MAVLink 2 only, no bad frame, ids 1/1, the synthesised
//!   types, heartbeats once a second, ATTITUDE and GLOBAL_POSITION_INT equal to
//!   pymavlink's own reading of the .bin's ATT and POS records.
//! - a damaged .bin: everything valid served, the problems reported as the reader reports
//!   them; files that are no log refused before anything is served; `--loop`.
//!
//! The pymavlink test skips without python3/pymavlink, and fails under `CI=true`.

use crate::common;
use common::{free_port, root};

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::MavMessage;
use radd_core::event::Event;
use radd_core::event::Sample;
use radd_core::source::{Source, dataflash::DataFlashSource};
use radd_core::telemetry::derived;
use radd_core::telemetry::field::{Combine, Field};
use radd_core::telemetry::mapping::{self, BINDINGS, Format};
use serde_json::Value;

const BIN: &str = "fixtures/sitl/dataflash/normal_01.BIN";
/// The 145 s flight in about 1.5 s. Rows follow the vehicle's clock, so the speed changes
/// nothing in them; it only has to leave the client time to keep up.
const SPEED: &str = "100";

fn radd() -> Command {
    let mut c = crate::radd();
    c.current_dir(root());
    c
}

/// `radd replay` running, killed when dropped; its stderr read line by line.
struct Replay {
    child: Child,
    err: BufReader<ChildStderr>,
}

impl Replay {
    /// Starts serving `log` on a free port, once it listens (it says so after binding).
    fn start(log: &Path, extra: &[&str]) -> (Replay, u16) {
        let port = free_port();
        let mut child = radd()
            .arg("replay")
            .arg(log)
            .args([
                "--serve",
                &format!("tcpin:127.0.0.1:{port}"),
                "--speed",
                SPEED,
            ])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut err = BufReader::new(child.stderr.take().unwrap());
        let mut line = String::new();
        err.read_line(&mut line).unwrap();
        assert!(
            line.contains("waiting for a client"),
            "replay said {line:?}"
        );
        (Replay { child, err }, port)
    }

    /// Waits for the end; what it said on stderr after the first line.
    fn finish(mut self) -> String {
        let start = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                assert!(s.success(), "replay exited with {s}");
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(30), "replay hangs");
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut rest = String::new();
        self.err.read_to_string(&mut rest).unwrap();
        rest
    }
}

impl Drop for Replay {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `radd rows SOURCE --format jsonl`: the rows and what it said on stderr.
fn rows_of(source: &str) -> (Vec<Value>, String) {
    let mut cmd = radd();
    cmd.args(["rows", source, "--format", "jsonl"]);
    if source.starts_with("tcp:") {
        cmd.args(["--reconnect-for", "0.5"]);
    }
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{stderr}");
    let rows = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (rows, stderr)
}

/// What a field's MAVLink carrier does to it, from the mapping table.
enum Carried {
    /// A float: to f32 precision.
    Float,
    /// An integer in steps of this many row units: to half a step.
    Steps(f64),
    /// No MAVLink message carries the field: it cannot survive.
    Not,
}

fn carried(field: Field) -> Carried {
    let Some(b) = BINDINGS
        .iter()
        .find(|b| b.format == Format::Mavlink && b.field == field)
    else {
        return Carried::Not;
    };
    let mut msg = default_of(b.message);
    mapping::set_mavlink(&mut msg, b.key, 0.4);
    if read_back(&msg, b.key) == Some(0.0) {
        Carried::Steps(b.scale.abs())
    } else {
        Carried::Float
    }
}

/// A field its MAVLink message carries as 0 when the log does not give it (MAVLink has no
/// "not known" for it): SYS_STATUS sensor bits, EKF flags, vx/vy/vz, wp_dist, …
fn zero_when_not_given(field: Field) -> bool {
    BINDINGS
        .iter()
        .filter(|b| b.format == Format::Mavlink && b.field == field)
        .any(|b| {
            let mut msg = default_of(b.message);
            mapping::set_mavlink(&mut msg, b.key, f64::NAN);
            read_back(&msg, b.key) == Some(0.0)
        })
}

fn default_of(name: &str) -> MavMessage {
    let id = <MavMessage as mavlink::Message>::message_id_from_name(name).unwrap();
    <MavMessage as mavlink::Message>::default_message_from_id(id).unwrap()
}

fn read_back(msg: &MavMessage, key: &str) -> Option<f64> {
    let mut got = None;
    mapping::visit_mavlink(msg, &mut |k, v| {
        if k == key {
            got = Some(v);
        }
    });
    got
}

/// a − b, on the circle for angles.
fn difference(field: Field, a: f64, b: f64) -> f64 {
    let full = match field.info().combine {
        Combine::AngleRad => std::f64::consts::TAU,
        Combine::AngleDeg => 360.0,
        _ => return a - b,
    };
    (a - b + full / 2.0).rem_euclid(full) - full / 2.0
}

/// The raw samples of some fields per row second, from the .bin itself.
fn samples_by_second(path: &Path, fields: &[Field]) -> HashMap<(i64, Field), Vec<f64>> {
    let mut source = DataFlashSource::open(&common::root().join(path)).unwrap();
    let mut out: HashMap<(i64, Field), Vec<f64>> = HashMap::new();
    while let Some(ev) = source.next_event() {
        if let Event::Samples { t, samples, .. } = ev {
            for s in samples {
                if let Sample::Value(f, v) = s {
                    if fields.contains(&f) {
                        out.entry((t.floor() as i64, f)).or_default().push(v);
                    }
                }
            }
        }
    }
    out
}

/// VFR_HUD's groundspeed comes from the log's GPS records, its throttle and heading from
/// CTUN and ATT: the groundspeed rides with the next VFR_HUD (tens of ms later), and so may
/// land in the next row. Such a row's mean is still one of its own and its neighbour's
/// samples' mean.
const CARRIED: [Field; 1] = [Field::Groundspeed];
/// Angles in whole degrees: the circular mean of rounded values is off by up to half a
/// step over the samples' resultant length (1 when they agree, less when they spread).
const WHOLE_DEGREES: [Field; 2] = [Field::Heading, Field::NavBearing];

/// Compares rows read back from a replay with the rows of the file; returns the largest
/// difference seen per field.
fn assert_same_rows(live: &[Value], file: &[Value], bin: &Path) -> HashMap<Field, f64> {
    assert!(file.len() > 100, "{} rows", file.len());
    assert_eq!(live.len(), file.len(), "row counts");
    let samples = samples_by_second(
        bin,
        &[CARRIED.as_slice(), WHOLE_DEGREES.as_slice()].concat(),
    );
    let first_armed = file
        .iter()
        .position(|r| !r["armed"].is_null())
        .expect("the flight arms");
    let mut worst: HashMap<Field, f64> = HashMap::new();
    for (i, (l, f)) in live.iter().zip(file).enumerate() {
        let t = f["t"].as_f64().unwrap();
        assert_eq!(l["t"], f["t"], "row {i}");
        for key in ["phase", "mode", "gap_before"] {
            assert_eq!(l[key], f[key], "{key} at t={t}");
        }
        // The .bin says nothing of the armed state before its first ARM record; a
        // HEARTBEAT must say something, and until then says disarmed.
        if i < first_armed {
            assert_eq!(l["armed"], false, "t={t}");
        } else {
            assert_eq!(l["armed"], f["armed"], "armed at t={t}");
        }
        let (le, fe) = (
            l["events"].as_array().unwrap(),
            f["events"].as_array().unwrap(),
        );
        assert_eq!(le.len(), fe.len(), "events at t={t}: {le:?} {fe:?}");
        for (a, b) in le.iter().zip(fe) {
            assert_eq!((&a["text"], &a["severity"]), (&b["text"], &b["severity"]));
            // MAVLink's clock is in milliseconds.
            let dt = b["t"].as_f64().unwrap() - a["t"].as_f64().unwrap();
            assert!((0.0..0.001).contains(&dt), "event at t={t}: {a} {b}");
        }
        let (lv, fv) = (
            l["values"].as_object().unwrap(),
            f["values"].as_object().unwrap(),
        );
        for (name, want) in fv {
            let field = Field::from_name(name).unwrap();
            let want = want.as_f64().unwrap();
            let got = lv.get(name).and_then(Value::as_f64);
            let tolerance = match (field, carried(field)) {
                // The transport's own count (messages per row), not the log's; and the
                // spread of the rate samples, which the replay sends as ATTITUDE at its
                // own rate, not as every RATE record of the log.
                (Field::MessageRate | Field::RateSwing, _) => continue,
                // Worked out again by the client from position and home, which survive.
                (Field::HomeDist, _) => 1e-6,
                // Carried by EXTENDED_SYS_STATE, worked out again by the same tracker.
                (Field::Landed, _) => 0.0,
                // Worked out again by the client from the fields carried (checked
                // themselves), which MAVLink may carry as 0 where the log had none.
                (f, _) if derived::DERIVED.contains(&f) => continue,
                (_, Carried::Not) => {
                    assert_eq!(got, None, "{name} has no MAVLink carrier, at t={t}");
                    continue;
                }
                (_, Carried::Float) => 1e-6 * want.abs().max(1.0),
                (_, Carried::Steps(step)) => step / 2.0,
            };
            let got = got.unwrap_or_else(|| panic!("{name} missing at t={t}"));
            let own = |dt: i64| {
                samples
                    .get(&(t as i64 - dt, field))
                    .cloned()
                    .unwrap_or_default()
            };
            let tolerance = if CARRIED.contains(&field) {
                let near = [own(0), own(1)].concat();
                tolerance + near.iter().map(|s| (s - want).abs()).fold(0.0, f64::max)
            } else if WHOLE_DEGREES.contains(&field) {
                let own = own(0);
                let (c, s) = own.iter().fold((0.0, 0.0), |(c, s), a: &f64| {
                    (c + a.to_radians().cos(), s + a.to_radians().sin())
                });
                tolerance * own.len() as f64 / c.hypot(s)
            } else {
                tolerance
            };
            let d = difference(field, got, want).abs();
            assert!(
                d <= tolerance,
                "{name} at t={t}: {got} read back, {want} in the file (tolerance {tolerance})"
            );
            let w = worst.entry(field).or_insert(0.0);
            *w = w.max(d);
        }
        for (name, got) in lv {
            if fv.contains_key(name) {
                continue;
            }
            let field = Field::from_name(name).unwrap();
            assert!(
                zero_when_not_given(field) && got.as_f64() == Some(0.0),
                "{name} = {got} read back at t={t}, not in the file"
            );
        }
    }
    worst
}

fn problems(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(": byte ")).collect()
}

/// Replays `bin`, reads it back with `radd rows tcp:`, compares with `radd rows FILE`.
fn replay_gives_the_rows_of(bin: &str) -> HashMap<Field, f64> {
    let (replay, port) = Replay::start(Path::new(bin), &[]);
    let (live, _) = rows_of(&format!("tcp:127.0.0.1:{port}"));
    let said = replay.finish();
    assert!(problems(&said).is_empty(), "{said}");
    let (file, _) = rows_of(bin);
    let worst = assert_same_rows(&live, &file, Path::new(bin));
    // What the comparison covered, for the record (`-- --nocapture`).
    let mut w: Vec<_> = worst.iter().filter(|(_, d)| **d > 0.0).collect();
    w.sort_by(|a, b| a.0.cmp(b.0));
    eprintln!("{bin}: largest |read back − file| per field: {w:?}");
    for f in [
        Field::Roll,
        Field::Lat,
        Field::RelativeAlt,
        Field::Servo1,
        Field::Throttle,
    ] {
        assert!(worst.contains_key(&f), "{f} was not compared");
    }
    worst
}

#[test]
fn a_replayed_bin_read_by_radd_gives_the_rows_of_the_file() {
    replay_gives_the_rows_of(BIN);
}

#[test]
fn a_replayed_crash_read_by_radd_gives_the_rows_of_the_file() {
    // The motor fails at 78.4 s and the vehicle tumbles: fast attitude, an ERR text.
    replay_gives_the_rows_of("fixtures/sitl/dataflash/motor_failure_crash_01.BIN");
}

#[test]
fn a_damaged_bin_is_served_up_to_and_after_the_damage_with_the_problems_reported() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.BIN");
    let mut bytes = std::fs::read(root().join(BIN)).unwrap();
    // A zeroed block in the middle of the flight, and the last record cut short.
    bytes[3_000_000..3_004_096].fill(0);
    bytes.truncate(bytes.len() - 5);
    std::fs::write(&path, &bytes).unwrap();
    let (replay, port) = Replay::start(&path, &[]);
    let (live, _) = rows_of(&format!("tcp:127.0.0.1:{port}"));
    let said = replay.finish();
    let (file, file_said) = rows_of(path.to_str().unwrap());
    // The reader's own reports, word for word: the file and the byte offsets.
    let (ours, theirs) = (problems(&said), problems(&file_said));
    assert_eq!(ours.len(), 2, "{said}");
    assert_eq!(ours, theirs);
    assert!(
        ours[0].contains("damaged.BIN: byte 3000016: skipped"),
        "{}",
        ours[0]
    );
    assert!(ours[1].contains("truncated last record"), "{}", ours[1]);
    // Everything valid served: the rows on both sides of the damage.
    let at = |t: f64| live.iter().any(|r| r["t"].as_f64() == Some(t));
    assert!(at(60.0) && at(150.0));
    assert_same_rows(&live, &file, &path);
}

#[test]
fn files_that_are_no_log_are_refused_before_anything_is_served() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.bin");
    // Random bytes (a fixed generator): no DataFlash header anywhere in them.
    let mut x: u32 = 12345;
    let bytes: Vec<u8> = (0..100_000)
        .map(|_| {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (x >> 16) as u8
        })
        .filter(|&b| b != 0xA3)
        .collect();
    std::fs::write(&junk, bytes).unwrap();
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "not a log\n").unwrap();
    for (file, says) in [
        (&junk, "junk.bin: byte 0: no DataFlash records found"),
        (
            &text,
            "notes.txt: not a telemetry log (.tlog) or a DataFlash log (.bin)",
        ),
    ] {
        let out = radd()
            .arg("replay")
            .arg(file)
            .args(["--serve", &format!("tcpin:127.0.0.1:{}", free_port())])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(says), "{stderr}");
        assert!(!stderr.contains("waiting for a client"), "{stderr}");
    }
}

#[test]
fn a_looped_bin_starts_again_as_a_rebooted_vehicle() {
    let (replay, port) = Replay::start(Path::new(BIN), &["--loop"]);
    let mut rows = crate::radd()
        .current_dir(root())
        .args([
            "rows",
            &format!("tcp:127.0.0.1:{port}"),
            "--format",
            "jsonl",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let out = BufReader::new(rows.stdout.take().unwrap());
    let (file, _) = rows_of(BIN);
    // The first minute of the log holds its takeoff.
    let t0 = file[0]["t"].as_f64().unwrap();
    let minute = file
        .iter()
        .take_while(|r| r["t"].as_f64().unwrap() < t0 + 60.0)
        .count();
    let mut seen = Vec::new();
    for line in out.lines() {
        let row: Value = serde_json::from_str(&line.unwrap()).unwrap();
        seen.push(row);
        // Through the second pass's takeoff.
        if seen.len() == file.len() + minute {
            break;
        }
    }
    let _ = rows.kill();
    let _ = rows.wait();
    drop(replay);
    assert_eq!(seen.len(), file.len() + minute);
    let second = &seen[file.len()..];
    // The clock went back: the client keeps time increasing and marks the row.
    assert_eq!(second[0]["gap_before"], true);
    assert!(second[0]["t"].as_f64() > seen[file.len() - 1]["t"].as_f64());
    let phases = |rows: &[Value]| -> Vec<String> {
        rows.iter()
            .map(|r| r["phase"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(phases(second), phases(&file[..minute]));
    assert!(phases(second).contains(&"TAKEOFF".to_string()));
}

#[test]
#[ignore = "needs pymavlink"]
fn pymavlink_reads_well_formed_messages_that_match_its_own_reading_of_the_bin() {
    if !common::pymavlink_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let (replay, port) = Replay::start(Path::new(BIN), &[]);
    let out = Command::new("python3")
        .arg(common::peer("read_replay_of_bin.py"))
        .args(["--connect", &format!("127.0.0.1:{port}")])
        .arg("--bin")
        .arg(root().join(BIN))
        .arg("--out")
        .arg(&summary)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    replay.finish();
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["bad"], 0, "frames pymavlink rejected");
    let versions = s["versions"].as_object().unwrap();
    assert_eq!(versions.keys().collect::<Vec<_>>(), ["2"], "MAVLink 2 only");
    assert_eq!(s["ids"], serde_json::json!([[1, 1]]));
    let types = s["types"].as_object().unwrap();
    for t in [
        "HEARTBEAT",
        "ATTITUDE",
        "GLOBAL_POSITION_INT",
        "VFR_HUD",
        "GPS_RAW_INT",
        "SYS_STATUS",
        "RC_CHANNELS",
        "SERVO_OUTPUT_RAW",
        "VIBRATION",
        "SCALED_PRESSURE",
        "SCALED_PRESSURE2",
        "RAW_IMU",
        "SCALED_IMU2",
        "EKF_STATUS_REPORT",
        "AHRS2",
        "NAV_CONTROLLER_OUTPUT",
        "HOME_POSITION",
        "MISSION_CURRENT",
        "STATUSTEXT",
    ] {
        assert!(types.contains_key(t), "no {t}: {types:?}");
    }
    // Heartbeats: a quadrotor running ArduPilot, never more than a second of the
    // flight apart, disarmed, armed, disarmed again.
    let beats = s["heartbeats"].as_array().unwrap();
    assert!(beats.iter().all(|b| b[0] == 2 && b[1] == 3), "{beats:?}");
    let at: Vec<u64> = beats.iter().filter_map(|b| b[4].as_u64()).collect();
    assert!(
        at.len() + 1 >= beats.len(),
        "heartbeats before any clock: {beats:?}"
    );
    let longest = at.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!(longest <= 1000, "{longest} ms between heartbeats");
    let attitude = s["attitude"].as_object().unwrap();
    let last_ms = attitude
        .keys()
        .map(|k| k.parse::<u64>().unwrap())
        .max()
        .unwrap();
    assert!(
        last_ms - at[at.len() - 1] <= 1000,
        "no heartbeat in the last second"
    );
    let mut armed: Vec<bool> = beats
        .iter()
        .map(|b| b[2].as_u64().unwrap() & 128 != 0)
        .collect();
    armed.dedup();
    assert_eq!(armed, [false, true, false]);
    // Every ATT and POS record of the log, as pymavlink reads it, went out at its time.
    let att = s["att"].as_object().unwrap();
    assert!(att.len() > 1000);
    for (ms, a) in att {
        let got = attitude
            .get(ms)
            .unwrap_or_else(|| panic!("no ATTITUDE at {ms} ms"));
        for i in 0..3 {
            let want = a[i].as_f64().unwrap().to_radians();
            let d = difference(Field::Yaw, got[i].as_f64().unwrap(), want);
            assert!(d.abs() < 1e-6, "ATTITUDE at {ms} ms: {got} vs ATT {a}");
        }
    }
    let position = s["position"].as_object().unwrap();
    let pos = s["pos"].as_object().unwrap();
    assert!(pos.len() > 1000);
    for (ms, p) in pos {
        let got = position
            .get(ms)
            .unwrap_or_else(|| panic!("no GLOBAL_POSITION_INT at {ms}"));
        let deg_e7 = |v: &Value| (v.as_f64().unwrap() * 1e7).round();
        assert_eq!(got[0].as_f64().unwrap(), deg_e7(&p[0]), "lat at {ms}");
        assert_eq!(got[1].as_f64().unwrap(), deg_e7(&p[1]), "lon at {ms}");
        let mm = p[2].as_f64().unwrap() * 1000.0;
        assert!(
            (got[2].as_f64().unwrap() - mm).abs() <= 0.5,
            "relative_alt at {ms}"
        );
    }
}
