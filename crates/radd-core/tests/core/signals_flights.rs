//! The signals behind real verdicts: the fault flights judged by the built-in rules and
//! model, and what `judge::signals` picks to explain them.

use radd_core::judge::engine::{EngineConfig, judge_file};
use radd_core::judge::ensemble::{Feature, Model};
use radd_core::judge::signals::{self, Group, PlotId, Why};

use crate::common;

fn judged_with_model(file: &str) -> Vec<radd_core::judge::matrix::Judged> {
    let cfg = EngineConfig {
        model: Some(common::builtin_model()),
        ..EngineConfig::default()
    };
    judge_file(&common::fixtures().join(file), &cfg, 1.0, |_| {}).unwrap()
}

#[test]
fn a_vote_on_the_motor_failure_is_explained_by_features_the_model_has() {
    let rows = judged_with_model("sitl/motor_failure_crash_01.tlog");
    let model = Model::builtin();
    let voted: Vec<usize> = (0..rows.len())
        .filter(|&i| rows[i].decision.ensemble_anomalous)
        .collect();
    assert!(!voted.is_empty(), "the model votes on the crash");
    let mut seen: Vec<Feature> = Vec::new();
    for &i in &voted {
        let drivers = signals::vote_drivers(&model, &rows[..], i);
        assert!(drivers.len() <= signals::VOTE_DRIVERS, "{drivers:?}");
        for f in &drivers {
            assert!(model.features.contains(f), "{f:?}");
            if !seen.contains(f) {
                seen.push(*f);
            }
        }
        let picks = signals::for_row(&rows[..], i, Some(&model));
        for f in drivers {
            let field = signals::feature_field(f);
            let id = Group::explaining(field).map_or(PlotId::Field(field), PlotId::Group);
            let p = picks
                .iter()
                .find(|p| p.id == id)
                .expect("the feature's plot");
            assert!(p.why <= Why::Vote, "{id:?} picked for the vote or a rule");
        }
    }
    // A motor that stops shows in the motors, the attitude or its error.
    assert!(
        seen.iter().any(|f| matches!(
            f,
            Feature::MotorSpread
                | Feature::Roll
                | Feature::Pitch
                | Feature::RollSpeed
                | Feature::PitchSpeed
                | Feature::RollError
                | Feature::PitchError
        )),
        "{seen:?}"
    );
}

#[test]
fn the_baro_failure_is_explained_by_the_altitude_and_the_barometers_health() {
    let rows = judge_file(
        &common::fixtures().join("sitl/baro_failure_01.tlog"),
        &EngineConfig::default(),
        1.0,
        |_| {},
    )
    .unwrap();
    let first = rows.iter().position(|j| j.decision.anomalous()).unwrap();
    let picks = signals::for_row(&rows[..], first, None);
    assert_eq!(picks[0].id, PlotId::Group(Group::Altitude));
    assert_eq!(
        picks[1].id,
        PlotId::Field(radd_core::telemetry::Field::BaroHealthy)
    );
    assert_eq!(picks[1].bounds.len(), 1);
    let s = signals::signals(&rows[..], first, 60.0, &picks, []);
    let alt = &s.plots[0];
    let names: Vec<&str> = alt.series.iter().map(|x| x.signal.name()).collect();
    assert_eq!(names, ["relative_alt", "alt_target", "ahrs2_above_home"]);
    assert!(
        s.phases
            .iter()
            .any(|p| p.phase == radd_core::telemetry::Phase::OnMission)
    );
}
