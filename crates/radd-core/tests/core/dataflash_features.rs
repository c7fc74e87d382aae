//! The built-in ensemble judges rows read from a DataFlash .bin, as it judges the rows of
//! the telemetry log of the same flight: the features it needs from NAV_CONTROLLER_OUTPUT
//! (alt_error, xtrack_error) are derived from the log's position-controller records.
//!
//! - the derived fields follow the tlog's row for row (correlation; the size of the
//!   differences is in the `dataflash_sitl` tests);
//! - every airborne row of both .bin flights is scored (no "not scored"), but the few
//!   between the ground and the air (a touch-down the land detector has not confirmed);
//! - in the crash flight, the rows inside the labelled fault window are flagged;
//! - the ensemble's verdict on a .bin row equals its verdict on the tlog row of the same
//!   second for at least 95 % of the rows both judge (a bound set as the requirement "at
//!   most one row in twenty judged differently", not read off the result; measured:
//!   104 of 105 rows of normal_01, 56 of 56 of motor_failure_crash_01).
//!
//! normal_01 is one of the flights the built-in model was fitted on, so that its rows are
//! judged normal proves little; the crash flight was never trained or calibrated on.

use crate::common;
use std::collections::HashMap;
use std::path::PathBuf;

use radd_core::judge::ensemble::eval;
use radd_core::judge::ensemble::{Model, Verdict};
use radd_core::stream::read_flight;
use radd_core::telemetry::row::GroundTransition;
use radd_core::telemetry::{Field, Phase, Row};

fn fixture(p: &str) -> PathBuf {
    common::fixtures().join("sitl").join(p)
}

fn rows(p: &str) -> Vec<Row> {
    read_flight(&fixture(p)).expect("fixture").rows
}

fn verdicts(rows: &[Row]) -> Vec<(f64, Phase, Verdict)> {
    let model = Model::builtin();
    let mut scorer = model.scorer();
    rows.iter()
        .map(|r| (r.t, r.phase, scorer.score(r)))
        .collect()
}

fn airborne(p: Phase) -> bool {
    p != Phase::Initialisation
}

fn correlation(pairs: &[(f64, f64)]) -> f64 {
    let n = pairs.len() as f64;
    let (ma, mb) = pairs
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (a, b) in pairs {
        sab += (a - ma) * (b - mb);
        saa += (a - ma).powi(2);
        sbb += (b - mb).powi(2);
    }
    sab / (saa * sbb).sqrt()
}

/// The derived fields rise and fall with the tlog's: correlation over the airborne rows
/// of at least 0.99 (measured 0.995–0.9995). A wrong sign, axis or formula (the whole
/// horizontal error instead of the part across the track gives 0.87 on normal_01) fails.
fn derived_fields_follow_the_tlog(bin: &[Row], tlog: &[Row], name: &str) {
    let by_t: HashMap<i64, &Row> = tlog.iter().map(|r| (r.t.round() as i64, r)).collect();
    for field in [Field::AltError, Field::XtrackError] {
        let pairs: Vec<(f64, f64)> = bin
            .iter()
            .filter(|r| airborne(r.phase))
            .filter_map(|r| {
                let t = by_t.get(&(r.t.round() as i64))?;
                Some((r.get(field)?, t.get(field)?))
            })
            .collect();
        assert!(
            pairs.len() >= 50,
            "{name}: {} rows with {field}",
            pairs.len()
        );
        let c = correlation(&pairs);
        println!(
            "{name}: {field} correlation {c:.4} over {} rows",
            pairs.len()
        );
        assert!(c >= 0.99, "{name}: {field} correlation {c}");
    }
}

/// Share of the rows both judge on which the ensemble's verdict is the same.
fn agreement(bin: &[(f64, Phase, Verdict)], tlog: &[(f64, Phase, Verdict)]) -> (usize, usize) {
    let by_t: HashMap<i64, &Verdict> = tlog
        .iter()
        .filter(|v| v.2.not_scored.is_none())
        .map(|v| (v.0.round() as i64, &v.2))
        .collect();
    let mut same = 0;
    let mut both = 0;
    for (t, _, v) in bin.iter().filter(|v| v.2.not_scored.is_none()) {
        if let Some(o) = by_t.get(&(t.round() as i64)) {
            both += 1;
            same += usize::from(o.anomalous == v.anomalous);
        }
    }
    (same, both)
}

/// Rows between the ground and the air are not judged by the model, by design.
fn in_transition(v: &Verdict) -> bool {
    [GroundTransition::TouchingDown, GroundTransition::LiftingOff]
        .iter()
        .any(|g| v.not_scored.as_deref() == Some(g.describe()))
}

fn every_airborne_row_is_scored(v: &[(f64, Phase, Verdict)], name: &str) {
    let air: Vec<_> = v.iter().filter(|x| airborne(x.1)).collect();
    assert!(air.len() >= 50, "{name}: {} airborne rows", air.len());
    let (transition, air): (Vec<_>, Vec<_>) = air.into_iter().partition(|x| in_transition(&x.2));
    assert!(
        transition.len() <= 3,
        "{name}: {} rows between ground and air",
        transition.len()
    );
    for (t, _, verdict) in &air {
        assert_eq!(verdict.not_scored, None, "{name}: row t={t} not scored");
        assert_eq!(verdict.votes.len(), 5, "{name}: row t={t}");
    }
}

#[test]
fn normal_bin_is_scored_and_judged_as_its_tlog() {
    let bin = rows("dataflash/normal_01.BIN");
    let tlog = rows("normal_01.tlog");
    derived_fields_follow_the_tlog(&bin, &tlog, "normal_01");
    let vb = verdicts(&bin);
    every_airborne_row_is_scored(&vb, "normal_01.BIN");
    let (same, both) = agreement(&vb, &verdicts(&tlog));
    println!("normal_01: the same verdict on {same} of {both} rows");
    assert!(both >= 100, "{both} rows judged in both");
    assert!(same * 100 >= both * 95, "{same} of {both}");
}

#[test]
fn crash_bin_is_flagged_in_its_fault_window_as_its_tlog() {
    let labels = eval::load_labels(&fixture("labels.json")).expect("labels");
    let label = labels
        .flights
        .iter()
        .find(|f| f.file == "motor_failure_crash_01.tlog")
        .expect("labelled");
    let (start, end) = label.faults[0].window();
    let bin = rows("dataflash/motor_failure_crash_01.BIN");
    let tlog = rows("motor_failure_crash_01.tlog");
    derived_fields_follow_the_tlog(&bin, &tlog, "motor_failure_crash_01");
    let vb = verdicts(&bin);
    every_airborne_row_is_scored(&vb, "motor_failure_crash_01.BIN");

    // After the motor fails the vehicle tumbles and falls: every row still airborne is
    // far outside normal flight, and the model says so (as it does on the tlog).
    let window: Vec<_> = vb
        .iter()
        .filter(|v| v.0 >= start && v.0 < end && airborne(v.1))
        .collect();
    assert!(
        window.len() >= 20,
        "{} airborne rows in the window",
        window.len()
    );
    let flagged = window.iter().filter(|v| v.2.anomalous).count();
    println!(
        "motor_failure_crash_01.BIN: {flagged} of {} airborne rows in the window flagged",
        window.len()
    );
    assert_eq!(flagged, window.len());

    let (same, both) = agreement(&vb, &verdicts(&tlog));
    println!("motor_failure_crash_01: the same verdict on {same} of {both} rows");
    assert!(both >= 50, "{both} rows judged in both");
    assert!(same * 100 >= both * 95, "{same} of {both}");
}
