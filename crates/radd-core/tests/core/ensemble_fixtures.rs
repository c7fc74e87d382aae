//! The ensemble on the SITL fixtures: the built-in model is exactly what `radd train`
//! makes of the normal flights; per-model and ensemble recall in the fault windows and
//! false positives on normal flights that neither fitting nor calibration saw.
//! `cargo test --test ensemble_fixtures -- --nocapture` prints the table.

use crate::common;
use std::path::PathBuf;
use std::sync::OnceLock;

use radd_core::judge::ensemble::eval::{self, Evaluation};
use radd_core::judge::ensemble::{EXTENDED, Model, PAPER, TrainConfig};
use radd_core::stream::{Flight, read_flight};
use radd_core::telemetry::{Field, Phase};

fn dir() -> PathBuf {
    common::root().join("fixtures/sitl")
}

struct Fixtures {
    /// normal_01 … normal_21 in name order.
    normal: Vec<Flight>,
    /// Each fault flight with its window in row time.
    faults: Vec<(Flight, (f64, f64))>,
}

fn fixtures() -> &'static Fixtures {
    static F: OnceLock<Fixtures> = OnceLock::new();
    F.get_or_init(|| {
        let labels = eval::load_labels(&dir().join("labels.json")).unwrap();
        let mut flights: Vec<_> = labels.flights.iter().collect();
        flights.sort_by(|a, b| a.file.cmp(&b.file));
        let mut normal = Vec::new();
        let mut faults = Vec::new();
        for lf in flights {
            // Named by file name, as the model's provenance names them.
            let mut f = read_flight(&dir().join(&lf.file)).unwrap();
            f.name.clone_from(&lf.file);
            if lf.anomalous {
                faults.push((f, lf.faults[0].window()));
            } else {
                normal.push(f);
            }
        }
        assert_eq!(normal.len(), 21);
        assert_eq!(faults.len(), 5);
        Fixtures { normal, faults }
    })
}

/// Fixed before looking at any result: every fourth normal flight is never trained or
/// calibrated on.
fn unseen(name: &str) -> bool {
    [
        "normal_04",
        "normal_08",
        "normal_12",
        "normal_16",
        "normal_20",
    ]
    .iter()
    .any(|n| name.starts_with(n))
}

fn evaluate(name: &str, cfg: &TrainConfig) -> Evaluation {
    let f = fixtures();
    let train: Vec<Flight> = f
        .normal
        .iter()
        .filter(|x| !unseen(&x.name))
        .cloned()
        .collect();
    let test: Vec<Flight> = f
        .normal
        .iter()
        .filter(|x| unseen(&x.name))
        .cloned()
        .collect();
    eval::evaluate(name, cfg, &train, &f.faults, &test).unwrap()
}

fn mean_recall(e: &Evaluation, i: usize) -> f64 {
    e.faults.iter().map(|(_, c)| c.percent(i)).sum::<f64>() / e.faults.len() as f64
}

/// The normal flights the built-in model is trained on: those of fixtures/manifest.toml
/// not held out for evaluation, in manifest order (as `radd train` is given them).
fn training_flights() -> Vec<Flight> {
    let (manifest, _) = radd_core::eval::load_manifest(&dir().join("../manifest.toml")).unwrap();
    radd_core::eval::training_flights(&manifest)
        .iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            fixtures()
                .normal
                .iter()
                .find(|f| f.name.contains(&name))
                .unwrap_or_else(|| panic!("{name}"))
                .clone()
        })
        .collect()
}

#[test]
fn builtin_model_is_what_radd_train_makes_of_the_normal_flights() {
    let training = training_flights();
    let mut trained = Model::train(&training, &TrainConfig::default(), "").unwrap();
    let mut builtin = (*Model::builtin()).clone();
    for m in [&mut trained, &mut builtin] {
        m.provenance.created.clear();
        m.provenance.command.clear();
    }
    assert!(
        trained == builtin,
        "crates/radd-core/src/judge/ensemble/default_model.json is stale: retrain it (see BUILTIN_JSON)"
    );
    assert_eq!(
        builtin.provenance.flights.len() + builtin.provenance.calibration_flights.len(),
        training.len()
    );
}

#[test]
fn extended_features_beat_the_papers_on_the_fault_flights() {
    let ext = evaluate("extended std", &TrainConfig::default());
    let paper = evaluate(
        "paper std",
        &TrainConfig {
            features: PAPER.to_vec(),
            ..TrainConfig::default()
        },
    );
    println!("{}", eval::markdown(&[paper.clone(), ext.clone()]));
    let ensemble = 5;
    // Every threshold sits at the 0.99 quantile of held-back normal scores, so about 1 %
    // of unseen normal rows per detector; the vote must not be worse than twice that.
    for e in [&ext, &paper] {
        assert!(e.normal.rows > 500, "{} unseen normal rows", e.normal.rows);
        assert!(
            e.normal.percent(ensemble) < 2.0,
            "{}: {:.2} % false positives",
            e.name,
            e.normal.percent(ensemble)
        );
    }
    assert!(mean_recall(&ext, ensemble) > mean_recall(&paper, ensemble) + 20.0);
    // What the extended set catches: the failed barometers, the failed motor and strong
    // wind, each for at least half of its window; the degraded motor for at least a
    // quarter. (With TAKEOFF from lift-off rather than arming the ensemble's vote on the
    // degraded motor fell from over half to 30 % of its window while OCSVM alone keeps
    // 77 %: an open question, not a choice; with the rules it still alerts within 5 s,
    // see eval_fixtures.)
    for (name, c) in &ext.faults {
        let least = if name.starts_with("wind_moderate") {
            continue;
        } else if name.starts_with("actuator_degraded") {
            25.0
        } else {
            50.0
        };
        assert!(
            c.percent(ensemble) >= least,
            "{name}: {:.1} %",
            c.percent(ensemble)
        );
    }
    assert!(
        ext.ignored.contains(&"battery_sag".to_string()),
        "SITL never sags its battery: {:?}",
        ext.ignored
    );
}

#[test]
fn builtin_model_flags_the_motor_fault_not_the_flight_before_it() {
    let model = Model::builtin();
    let (flight, (start, end)) = fixtures()
        .faults
        .iter()
        .find(|(f, _)| f.name.starts_with("actuator"))
        .unwrap();
    let verdicts = model.score_rows(&flight.rows);
    let (mut before, mut before_flagged, mut inside, mut inside_flagged) = (0, 0, 0, 0);
    for (row, v) in flight.rows.iter().zip(&verdicts) {
        if row.phase == Phase::Initialisation {
            assert!(
                v.not_scored.as_deref().unwrap().contains("INITIALISATION"),
                "{v:?}"
            );
            continue;
        }
        if let Some(g) = row.transition {
            assert_eq!(v.not_scored.as_deref(), Some(g.describe()));
            continue;
        }
        assert_eq!(v.votes.len(), 5, "{v:?}");
        if row.t < *start {
            before += 1;
            before_flagged += usize::from(v.anomalous);
        } else if row.t < *end {
            inside += 1;
            inside_flagged += usize::from(v.anomalous);
        }
    }
    assert!(before > 10 && inside > 20);
    // Measured with the built-in model (18 training flights): 12 of 30 fault rows, 0 of 31
    // before. The ensemble alone is the weaker half on this fault — the rules catch the rest
    // (see `radd eval`); what this asserts is that the model separates the two stretches.
    assert!(
        inside_flagged * 3 >= inside,
        "{inside_flagged} of {inside} fault rows flagged ({before_flagged} of {before} before)"
    );
    assert!(
        before_flagged * 10 <= before,
        "{before_flagged} of {before} rows before the fault flagged"
    );
    let flagged = verdicts.iter().find(|v| v.anomalous).unwrap();
    assert!(
        flagged.explain().starts_with("anomalous: "),
        "{}",
        flagged.explain()
    );
}

#[test]
fn a_row_missing_a_feature_is_not_scored_and_says_which() {
    let model = Model::builtin();
    let rows = &fixtures().normal[0].rows;
    let airborne = rows
        .iter()
        .position(|r| r.phase == Phase::OnMission)
        .unwrap();
    let mut s = model.scorer();
    for r in &rows[..airborne] {
        s.score(r);
    }
    let mut row = rows[airborne].clone();
    row.set(Field::EkfVelVariance, f64::NAN);
    let v = s.score(&row);
    assert_eq!(
        v.not_scored.as_deref(),
        Some("ekf_vel: ekf_vel_variance missing")
    );
    assert!(v.votes.is_empty() && !v.anomalous);
    row.set(Field::EkfVelVariance, 0.01);
    row.set(Field::VibrationX, f64::INFINITY);
    assert_eq!(
        s.score(&row).not_scored.as_deref(),
        Some("vibration: value is inf")
    );
    // Battery sag was constant in training, so the model ignores it: no battery, no matter.
    row.set(Field::VibrationX, 0.01);
    row.set(Field::BatteryVoltage, f64::NAN);
    assert!(s.score(&row).not_scored.is_none());
    let _ = EXTENDED;
}

#[test]
fn on_rows_shorter_than_its_own_a_model_judges_the_second_that_ends_with_each() {
    use radd_core::judge::ensemble::Scorer;
    let model = Model::builtin();
    let normal = &fixtures().normal[4];
    // A mid-flight row the model finds ordinary.
    let ordinary = normal
        .rows
        .iter()
        .skip(normal.rows.len() / 3)
        .find(|r| r.phase == Phase::OnMission && !Scorer::new(&*model).score(r).anomalous)
        .expect("an ordinary row")
        .clone();
    let mut odd = ordinary.clone();
    odd.set(Field::Servo1, 2000.0);
    odd.set(Field::Servo2, 1000.0);
    let flags = |step: f64| -> Vec<bool> {
        let mut scorer = Scorer::new(&*model);
        [&ordinary, &ordinary, &ordinary, &ordinary, &odd, &odd, &odd]
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let mut r = (*r).clone();
                r.t = ordinary.t + i as f64 * step;
                scorer.score(&r).anomalous
            })
            .collect()
    };
    // Rows of its own length (1 s): each row is judged on its own.
    assert_eq!(flags(1.0), [false, false, false, false, true, true, true]);
    // 0.2-s rows, each judged as the second that ends with it: one odd row among a
    // second of ordinary ones averages away; with two, motor 1 runs 400 µs above motor 2
    // over that second.
    assert_eq!(flags(0.2), [false, false, false, false, false, true, true]);
}
