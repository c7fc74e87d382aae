//! What each fuzz target does with its input, in one place: the libFuzzer targets
//! (fuzz_targets/*.rs) and the regression test that replays saved crashes (radd-core's
//! `fuzz_regressions` test) both call these, so a replayed input takes the same path.
#![allow(dead_code)]

use std::io::Cursor;
use std::path::Path;

use radd_core::dialect::{self as apm, MavMessage};
use radd_core::event::{Event, Sample, TimedMessage};
use radd_core::judge::ensemble::Model;
use radd_core::judge::profile::Profile;
use radd_core::judge::rules::RuleSet;
use radd_core::judge::window::{Window, default_window};
use radd_core::source::Source;
use radd_core::source::csv::CsvReader;
use radd_core::source::dataflash::DataFlashReader;
use radd_core::source::tlog::TlogReader;
use radd_core::stream::RowStream;
use radd_core::telemetry::{Assembler, AssemblerConfig, Field, Notice, Phase, Row};

fn drain(source: Box<dyn Source>) {
    for _ in RowStream::new(source, AssemblerConfig::default()) {}
}

/// Any bytes as a tlog, read to the end and assembled into rows.
pub fn tlog(data: &[u8]) {
    drain(Box::new(TlogReader::new(
        "fuzz.tlog".into(),
        Cursor::new(data.to_vec()),
        None,
    )));
}

/// Any bytes as a DataFlash log, read to the end and assembled into rows.
pub fn dataflash(data: &[u8]) {
    drain(Box::new(DataFlashReader::new(
        "fuzz.bin".into(),
        Cursor::new(data.to_vec()),
    )));
}

/// Any bytes as the paper's CSV; a header radd does not understand is an error, not a panic.
pub fn csv(data: &[u8]) {
    if let Ok(reader) = CsvReader::new("fuzz.csv".into(), Cursor::new(data.to_vec())) {
        drain(Box::new(reader));
    }
}

/// Any text as a rules file; a file that loads is also checked against a row.
pub fn rules(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(set) = RuleSet::from_toml_str("fuzz.toml", text) {
        let _ = set.check(&Row::empty(0.0));
    }
}

/// Any text as a model file; a model that loads also scores a row.
pub fn model(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(model) = Model::from_json(text, Path::new("fuzz.json")) {
        let _ = model.scorer().score(&Row::empty(0.0));
    }
}

/// Any text as a vehicle profile. One that loads is written out and read back, set
/// against another vehicle (its identity strings go into a line a person reads), and
/// judges a row with its rules and model.
pub fn profile(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.json");
    let Ok(profile) = Profile::from_json(text, path) else {
        return;
    };
    if let Ok(written) = profile.to_json() {
        let _ = Profile::from_json(&written, path);
    }
    // A vehicle that knows every fact a profile is compared on.
    let other = radd_core::vehicle::Vehicle {
        kind: radd_core::vehicle::VehicleKind::Multirotor,
        frame: Some("QUAD/X".into()),
        motors: Some(4),
        cells: Some(4),
        firmware: Some("ArduCopter V4.5.7".into()),
        ..radd_core::vehicle::Vehicle::default()
    };
    let _ = profile.mismatch(&other);
    let line = profile.set_aside_line(&other);
    assert!(!line.chars().any(char::is_control), "{line:?}");
    let row = Row::empty(0.0);
    let _ = profile.rules.check(&row);
    let _ = profile.model.scorer().score(&row);
}

/// Any text as an eval manifest. It is placed in radd's fixtures directory so that the
/// flight files a seed names exist and the checks past them are reached too.
pub fn manifest(data: &[u8]) {
    static PATH: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = PATH.get_or_init(|| {
        // CARGO_MANIFEST_DIR is crates/radd-core for the tests, fuzz/ for the fuzz targets:
        // the fixtures are in the first directory above it that has them.
        let here = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = here
            .ancestors()
            .map(|d| d.join("fixtures"))
            .find(|d| d.is_dir())
            .unwrap_or_else(|| here.join("fixtures"));
        dir.join("manifest.toml")
    });
    let _ = radd_core::eval::parse_manifest(text, path);
}

/// Bytes as a stream whose clocks lie: each 8 bytes are one event of a vehicle, a ground
/// station, a companion computer or a second vehicle (byte 1), its kind (byte 0: a
/// clocked message, a HEARTBEAT, a command, a live tick, a link gap, a DataFlash record),
/// and how far the vehicle's clock (bytes 2–3) and the receiver's (bytes 4–5) step,
/// either way; byte 6 can make the stamp any 32-bit value or flip one receiver-time bit
/// (byte 7). Fed to the assembler as a live link would be; the silences it reports go
/// through the alert window. Row times must never run back, nor boots.
pub fn clocks(data: &[u8]) {
    let rate = 1.0 + f64::from(data.first().copied().unwrap_or(0) % 10);
    let mut assembler = Assembler::new(AssemblerConfig {
        rate_hz: rate,
        ..AssemblerConfig::default()
    });
    let mut window = Window::new(default_window());
    let mut rows = Vec::new();
    let mut notices = Vec::new();
    let mut boot_ms: i64 = 100_000;
    let mut recv_us: i64 = 1_700_000_000_000_000;
    for c in data.chunks_exact(8) {
        let step = |lo: u8, hi: u8| i64::from(i16::from_le_bytes([lo, hi]));
        boot_ms = (boot_ms + step(c[2], c[3]) * 16).clamp(0, i64::from(u32::MAX));
        recv_us = (recv_us + step(c[4], c[5]) * 16_000).max(0);
        let stamp = if c[6] == 0xFF {
            u32::from_le_bytes([c[2], c[3], c[4], c[5]])
        } else {
            boot_ms as u32
        };
        let recv = if c[6] == 0xFE {
            (recv_us as u64) ^ (1u64 << (c[7] % 63))
        } else {
            recv_us as u64
        };
        let (sysid, compid) = match c[1] % 4 {
            0 => (1, 1),
            1 => (255, 190),
            2 => (1, 240),
            _ => (2, 1),
        };
        let message = |msg| {
            Event::Message(TimedMessage {
                recv_us: recv,
                sysid,
                compid,
                msg,
            })
        };
        let event = match c[0] % 10 {
            0 | 1 => message(MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: stamp,
                roll: f32::from(c[7]) / 100.0,
                ..Default::default()
            })),
            2 => message(MavMessage::GLOBAL_POSITION_INT(
                apm::GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: stamp,
                    ..Default::default()
                },
            )),
            3 => message(MavMessage::SYSTEM_TIME(apm::SYSTEM_TIME_DATA {
                time_boot_ms: stamp,
                ..Default::default()
            })),
            4 => message(MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                mavtype: if sysid == 255 {
                    apm::MavType::MAV_TYPE_GCS
                } else {
                    apm::MavType::MAV_TYPE_QUADROTOR
                },
                autopilot: if sysid == 255 {
                    apm::MavAutopilot::MAV_AUTOPILOT_INVALID
                } else {
                    apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA
                },
                custom_mode: u32::from(c[7] % 20),
                ..Default::default()
            })),
            5 => message(MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
                target_system: c[7] % 3,
                command: apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                ..Default::default()
            })),
            6 => Event::Tick { recv_us: recv },
            7 => Event::Gap {
                reason: "fuzz".into(),
            },
            8 => message(MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
                command: apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                ..Default::default()
            })),
            _ => Event::Samples {
                t: f64::from(stamp) / 1000.0,
                recv_t: f64::from(stamp) / 1000.0,
                samples: vec![Sample::Value(Field::Roll, f64::from(c[7]))],
            },
        };
        assembler.push(event, &mut rows);
        assembler.take_notices(&mut notices);
    }
    assembler.finish(&mut rows);
    assembler.take_notices(&mut notices);
    for w in rows.windows(2) {
        assert!(
            w[1].t >= w[0].t,
            "row time ran back: {} after {}",
            w[1].t,
            w[0].t
        );
        assert!(w[1].boot >= w[0].boot, "boot ran back");
    }
    for r in &rows {
        assert!(r.t.is_finite(), "row time {}", r.t);
        assert!(
            r.boot_t.is_nan() || r.boot_t <= r.t + 1e-6,
            "boot time past row time"
        );
    }
    for n in &notices {
        if let Notice::Silence(s) = n {
            let _ = window.silence(s, Phase::Initialisation);
        }
    }
    let _ = window.finish_all();
}
