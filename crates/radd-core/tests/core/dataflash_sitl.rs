//! The DataFlash log the autopilot wrote during a SITL flight gives the same rows as the
//! telemetry log recorded over MAVLink during that flight.
//!
//! Tolerances (per 1 s row, armed rows only; the two logs sample the same estimator at
//! ~10 Hz but at different instants, so a row's means differ most when the vehicle is
//! moving fast, e.g. while it tumbles after the motor failure):
//! - roll and pitch: 95 % of rows within 0.05 rad (≈ 3°), every row within 0.15 rad;
//! - altitude above home: 95 % within 0.5 m, every row within 1 m;
//! - throttle: 95 % within 2 percentage points, every row within 10;
//! - EKF velocity test ratio: within 0.02 (it is logged in 0.01 steps);
//! - the position controller's errors, derived from PSCD and PSCN/PSCE (see the mapping
//!   table's `DERIVED`): 95 % of rows within one standard deviation of the field over the
//!   built-in model's training rows (alt_error 0.040 m, xtrack_error 0.0015 in the tlog's
//!   scale), so that the model reads a .bin row as it reads the tlog's; every row of
//!   alt_error within 1 m (as relative_alt: the tumble), of xtrack_error within 0.003.
//!
//! Measured (docs/guide/dataflash.md): normal_01 max 0.017 rad, 0.11 m, 2.1 %;
//! motor_failure_crash_01 max 0.089 rad (the tumble), 0.50 m, 6.8 %. alt_error p95 / max
//! 0.0077 / 0.084 m and 0.0085 / 0.39 m; xtrack_error 0.00035 / 0.0010 and 0.00088 /
//! 0.0014.
//!
//! Phases: same sequence, each boundary within 2 s.

use crate::common;

use radd_core::source::{self, OpenOptions};
use radd_core::stream::{Item, Note, RowStream};
use radd_core::telemetry::{AssemblerConfig, Field, Phase, Row};

use common::phase_runs;

fn rows(path: &str) -> Vec<Row> {
    let source = source::open_file(&common::at(path), &OpenOptions::default()).expect("opens");
    RowStream::new(source, AssemblerConfig::default())
        .filter_map(|item| match item {
            Item::Row(r) => Some(*r),
            Item::Note(Note::Problem(p)) => panic!("{path}: unexpected problem: {p}"),
            Item::Note(_) => None,
        })
        .collect()
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// `extra` are checks of fields that agree on this flight only, as `checks` below.
fn compare(bin: &str, tlog: &str, extra: &[(Field, f64, f64)]) {
    let b = rows(bin);
    let t = rows(tlog);
    let pb = phase_runs(&b);
    let pt = phase_runs(&t);
    // The DataFlash log starts when logging does (a few seconds after boot), so the
    // first INITIALISATION run starts later; every later boundary must agree.
    let names = |p: &[(Phase, f64)]| p.iter().map(|x| x.0).collect::<Vec<_>>();
    assert_eq!(
        names(&pb),
        names(&pt),
        "{bin}: phase sequence differs from {tlog}"
    );
    for (x, y) in pb.iter().zip(&pt).skip(1) {
        assert!(
            (x.1 - y.1).abs() <= 2.0,
            "{bin}: {} starts at {} s, in the tlog at {} s",
            x.0,
            x.1,
            y.1
        );
    }
    assert!(
        pt.iter().any(|p| p.0 == Phase::OnMission),
        "{tlog}: the flight reached its mission"
    );

    let by_t: std::collections::HashMap<i64, &Row> =
        t.iter().map(|r| (r.t.round() as i64, r)).collect();
    // EKF test ratios are logged in 0.01 steps (int16 ×100): within two steps.
    let checks: [(Field, f64, f64); 9] = [
        (Field::Roll, 0.05, 0.15),
        // The EKF's velocity: GLOBAL_POSITION_INT in the tlog, XKF1 in the log.
        (Field::Vx, 0.15, 0.25),
        (Field::Vy, 0.15, 0.25),
        (Field::Pitch, 0.05, 0.15),
        (Field::RelativeAlt, 0.5, 1.0),
        (Field::Throttle, 2.0, 10.0),
        (Field::EkfVelVariance, 0.02, 0.02),
        (Field::AltError, 0.04, 1.0),
        (Field::XtrackError, 0.0015, 0.003),
    ];
    for &(field, p95_tol, max_tol) in checks.iter().chain(extra) {
        let diffs: Vec<f64> = b
            .iter()
            .filter(|r| r.armed == Some(true))
            .filter_map(|r| {
                let o = by_t.get(&(r.t.round() as i64))?;
                Some((r.get(field)? - o.get(field)?).abs())
            })
            .collect();
        assert!(
            diffs.len() >= 40,
            "{bin}: only {} armed rows to compare {field}",
            diffs.len()
        );
        let p95 = quantile(diffs.clone(), 0.95);
        let max = quantile(diffs, 1.0);
        assert!(
            p95 <= p95_tol,
            "{bin}: {field} p95 difference {p95} > {p95_tol}"
        );
        assert!(
            max <= max_tol,
            "{bin}: {field} largest difference {max} > {max_tol}"
        );
    }
}

#[test]
fn normal_flight_bin_agrees_with_tlog() {
    // Wind from the log's own IMU and EKF as from the tlog's, in points of the lean limit.
    compare(
        "fixtures/sitl/dataflash/normal_01.BIN",
        "fixtures/sitl/normal_01.tlog",
        &[(Field::WindLean, 0.5, 1.0)],
    );
}

#[test]
fn crash_flight_bin_agrees_with_tlog() {
    // Not the wind: at the impact one log's second reads the ground's push and the
    // other's does not.
    compare(
        "fixtures/sitl/dataflash/motor_failure_crash_01.BIN",
        "fixtures/sitl/motor_failure_crash_01.tlog",
        &[],
    );
}

#[test]
fn dataflash_events_drive_the_phase_tracker() {
    use Phase::*;
    let b = rows("fixtures/sitl/dataflash/normal_01.BIN");
    let seq: Vec<Phase> = phase_runs(&b).into_iter().map(|p| p.0).collect();
    assert_eq!(
        seq,
        [
            Initialisation,
            Takeoff,
            OnMission,
            ReturnToOrigin,
            Landing,
            Initialisation
        ]
    );
    // Arming comes from EV/ARM, the mission from MISE/CMD, the mode from MODE.
    let armed_at = b
        .iter()
        .find(|r| r.armed == Some(true))
        .map(|r| r.t)
        .expect("armed");
    assert_eq!(armed_at, 47.0);
    assert!(b.iter().any(|r| r.mode.as_deref() == Some("AUTO")
        && r.get(Field::MissionSeq) == Some(6.0)
        && r.get(Field::MissionTotal) == Some(6.0)));
    assert!(
        b.iter()
            .any(|r| r.events.iter().any(|e| e.text == "EV: ARMED"))
    );
    assert!(
        b.iter()
            .any(|r| r.events.iter().any(|e| e.text.starts_with("ArduCopter V4")))
    );
    // Home from ORGN[1] gives the distance the LANDING rule needs.
    assert!(
        b.iter()
            .any(|r| r.get(Field::HomeDist).is_some_and(|d| d > 50.0))
    );
}

#[test]
fn sensor_instances_are_kept_apart() {
    let b = rows("fixtures/sitl/dataflash/normal_01.BIN");
    let r = b
        .iter()
        .find(|r| r.armed == Some(true) && r.get(Field::RelativeAlt).is_some_and(|a| a > 10.0))
        .expect("flying row");
    // Two barometers report slightly different pressures; two IMUs different readings.
    let (p1, p2) = (
        r.get(Field::PressAbs).expect("baro 0"),
        r.get(Field::PressAbs2).expect("baro 1"),
    );
    assert!(
        (800.0..1100.0).contains(&p1) && (800.0..1100.0).contains(&p2),
        "{p1} {p2} hPa"
    );
    assert_ne!(p1, p2);
    let (a0, a1) = (
        r.get(Field::Accel0Z).expect("imu 0"),
        r.get(Field::Accel1Z).expect("imu 1"),
    );
    assert!(
        (a0 + 9.8).abs() < 1.0 && (a1 + 9.8).abs() < 1.0,
        "{a0} {a1}"
    );
    assert_ne!(a0, a1);
    // This SITL vehicle has two IMUs: the third IMU's fields stay empty.
    assert_eq!(r.get(Field::Accel2Z), None);
}
