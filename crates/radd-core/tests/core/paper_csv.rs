//! The paper's CSV format (its recorder's raw MAVLink units, a `time_stamp` clock, no
//! armed column, often no PHASE column), made here from a real SITL flight so the test
//! can be committed (the paper's own CSVs cannot): radd reads it in its own units, knows
//! the armed state from the throttle, and finds the take-off, the mission and the
//! touch-down where the tlog of the same flight has them.

use std::fmt::Write;

use crate::common;

use common::{at, phase_runs, rows_of};
use radd_core::telemetry::{Field, Phase, Row};
use radd_core::vehicle::ArmedBy;

const COLUMNS: &[(&str, Field, f64)] = &[
    ("roll", Field::Roll, 1.0),
    ("pitch", Field::Pitch, 1.0),
    ("yaw", Field::Yaw, 1.0),
    ("rollspeed", Field::RollSpeed, 1.0),
    ("pitchspeed", Field::PitchSpeed, 1.0),
    ("yawspeed", Field::YawSpeed, 1.0),
    ("lat", Field::Lat, 1.0),
    ("lon", Field::Lon, 1.0),
    // As the paper's recorder wrote them: millimetres, degrees, cm/s.
    ("relative_alt", Field::RelativeAlt, 1e3),
    ("nav_roll", Field::NavRoll, 180.0 / std::f64::consts::PI),
    ("nav_pitch", Field::NavPitch, 180.0 / std::f64::consts::PI),
    ("vz", Field::Vz, 1e2),
    ("wp_dist", Field::WpDist, 1.0),
    ("alt_error", Field::AltError, 1.0),
    ("airspeed", Field::Airspeed, 1.0),
    ("groundspeed", Field::Groundspeed, 1.0),
    ("throttle", Field::Throttle, 1.0),
    ("climb", Field::Climb, 1.0),
];

/// The rows as the paper's recorder would have written them, one a second.
fn papers_csv(rows: &[Row]) -> String {
    let mut text = String::from("time_stamp,MODE");
    for (name, _, _) in COLUMNS {
        write!(text, ",{name}").unwrap();
    }
    text.push('\n');
    for r in rows {
        let s = r.t.round() as u64;
        write!(
            text,
            "{:02}:{:02}:{:02},{}",
            10 + s / 3600,
            s / 60 % 60,
            s % 60,
            r.mode.as_deref().unwrap_or("")
        )
        .unwrap();
        for (_, field, scale) in COLUMNS {
            match r.get(*field) {
                Some(v) => write!(text, ",{}", v * scale).unwrap(),
                None => text.push(','),
            }
        }
        text.push('\n');
    }
    text
}

fn read_csv(text: &str) -> Vec<Row> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.csv");
    std::fs::write(&path, text).unwrap();
    rows_of(&path)
}

#[test]
fn a_flight_in_the_papers_csv_format_reads_in_radds_units_with_its_phases() {
    let tlog = rows_of(&at("fixtures/sitl/normal_01.tlog"));
    let csv = read_csv(&papers_csv(&tlog));
    assert_eq!(csv.len(), tlog.len());
    for (c, t) in csv.iter().zip(&tlog) {
        for (name, field, _) in COLUMNS {
            if let (Some(a), Some(b)) = (c.get(*field), t.get(*field)) {
                assert!(
                    (a - b).abs() <= 1e-6 * b.abs().max(1.0),
                    "{name} at {}: {a} read, {b} in the tlog",
                    t.t
                );
            }
        }
        if let Some(throttle) = c.get(Field::Throttle) {
            assert_eq!(c.armed_by, Some(ArmedBy::FlightData));
            assert_eq!(c.armed, Some(throttle > 0.0));
        }
    }
    // This flight returns and lands as mission items, in AUTO: a CSV without mission
    // progress cannot tell those from the mission (the paper's own flights switch to
    // RTL, which the MODE column shows). Take-off, the mission and touch-down it can.
    let (got, want) = (phase_runs(&csv), phase_runs(&tlog));
    let first = tlog.first().map_or(0.0, |r| r.t);
    let start = |runs: &[(Phase, f64)], p: Phase| {
        runs.iter()
            .find_map(|(q, t)| (*q == p).then_some(*t))
            .unwrap_or_else(|| panic!("no {p} in {runs:?}"))
    };
    for p in [Phase::Takeoff, Phase::OnMission] {
        let (a, b) = (start(&got, p) + first, start(&want, p));
        assert!(
            (a - b).abs() <= 2.0,
            "{p} from {a} s in the CSV, {b} s in the tlog"
        );
    }
    let phases: Vec<Phase> = got.iter().map(|(p, _)| *p).collect();
    assert_eq!(
        phases,
        [
            Phase::Initialisation,
            Phase::Takeoff,
            Phase::OnMission,
            Phase::Initialisation
        ]
    );
    let (down_csv, down_tlog) = (
        got.last().map_or(0.0, |(_, t)| *t) + first,
        want.last().map_or(0.0, |(_, t)| *t),
    );
    assert!(
        (down_csv - down_tlog).abs() <= 5.0,
        "touch-down at {down_csv} s in the CSV, {down_tlog} s in the tlog"
    );
}

/// The paper's fault files are segments cut from the air, and a link can be connected to a
/// vehicle already flying: the CSV has no landed state, so the height above home must
/// place the vehicle in the air from the first row.
#[test]
fn a_papers_csv_cut_from_the_air_is_on_mission_from_its_first_rows() {
    let tlog = rows_of(&at("fixtures/sitl/normal_01.tlog"));
    let runs = phase_runs(&tlog);
    let mission = runs
        .iter()
        .position(|(p, _)| *p == Phase::OnMission)
        .expect("the tlog flies its mission");
    let (from, to) = (runs[mission].1 + 20.0, runs[mission + 1].1);
    let cut: Vec<Row> = tlog
        .iter()
        .filter(|r| r.t >= from && r.t < to)
        .cloned()
        .collect();
    assert!(cut.len() > 30, "{} rows of mission to cut", cut.len());
    let csv = read_csv(&papers_csv(&cut));
    let phases: Vec<Phase> = csv.iter().map(|r| r.phase).collect();
    let late = phases.iter().position(|p| *p == Phase::OnMission);
    assert!(
        late.is_some_and(|i| i <= 2),
        "ON MISSION from row {late:?} of the cut: {phases:?}"
    );
    assert!(
        phases[2..].iter().all(|p| *p == Phase::OnMission),
        "phases of a cut from the mission: {phases:?}"
    );
}
