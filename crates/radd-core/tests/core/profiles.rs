//! Vehicle profiles on the fixture flights: learnt, saved and read back, they judge a
//! flight exactly as before; a file that is not a profile, or of another version, is an
//! error that names it; a profile learnt on quads is set aside on a hexa.

use std::path::Path;
use std::sync::Arc;

use radd_core::judge::engine::{Judge, NO_ENSEMBLE, PROFILE_SET_ASIDE};
use radd_core::judge::matrix::Decision;
use radd_core::judge::profile::{self, Profile, ProfileError};
use radd_core::judge::rules::RuleSet;
use radd_core::stream::{Flight, read_flight};

use crate::common;

fn flight(relative: &str) -> Flight {
    read_flight(&common::at(relative)).unwrap()
}

fn learnt(logs: &[&str], name: &str) -> Profile {
    let flights: Vec<Flight> = logs.iter().map(|l| flight(l)).collect();
    profile::learn(&flights, name, "test", "2026-01-01T00:00:00Z".into()).unwrap()
}

/// Every decision on `f`, the judge told of the vehicle first as a stream tells it.
fn decisions(judge: &mut Judge, f: &Flight) -> (Vec<Decision>, Option<String>) {
    let line = judge.set_vehicle(&f.vehicle);
    let out = f
        .rows
        .iter()
        .map(|r| judge.judge(r.clone()).decision)
        .collect();
    (out, line)
}

#[test]
fn a_saved_profile_judges_as_the_one_learnt() {
    let p = learnt(
        &[
            "fixtures/sitl/normal_01.tlog",
            "fixtures/sitl/normal_02.tlog",
            "fixtures/sitl/normal_03.tlog",
            "fixtures/sitl/normal_04.tlog",
        ],
        "quad.json",
    );
    assert!(!p.rules.is_empty());
    assert!(
        p.rules
            .rules()
            .iter()
            .all(|r| r.id.starts_with(profile::RULE_PREFIX)),
        "{:?}",
        p.rules.rules().iter().map(|r| &r.id).collect::<Vec<_>>()
    );
    assert_eq!(p.vehicle.motors, Some(4));
    assert_eq!(p.provenance.logs.len(), 4);

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("quad.json");
    p.save(&path).unwrap();
    let back = Profile::load(&path).unwrap();
    assert_eq!(back.vehicle, p.vehicle);
    assert_eq!(back.provenance, p.provenance);
    assert_eq!(back.rules_text, p.rules_text);

    let held_out = flight("fixtures/sitl/normal_05.tlog");
    let mut before = Judge::with_profile(RuleSet::builtin(), Arc::new(p)).unwrap();
    let mut after = Judge::with_profile(RuleSet::builtin(), Arc::new(back)).unwrap();
    let (a, line_a) = decisions(&mut before, &held_out);
    let (b, line_b) = decisions(&mut after, &held_out);
    assert_eq!(
        (line_a, line_b),
        (None, None),
        "the same quad: not set aside"
    );
    assert_eq!(a.len(), held_out.rows.len());
    // The profile's model votes, and its rules are checked besides the built-in ones.
    assert!(a.iter().any(|d| d.votes.len() == 5), "no row was scored");
    let builtin_only = Judge::with(RuleSet::builtin(), None)
        .judge(held_out.rows[held_out.rows.len() / 2].clone())
        .decision
        .rules_checked;
    assert!(a[held_out.rows.len() / 2].rules_checked > builtin_only);
    assert!(a == b, "the reloaded profile decides differently");
}

#[test]
fn one_flight_is_enough_and_a_hexa_sets_a_quad_profile_aside() {
    // A flight whose mission is long enough (196 one-second rows) for ranges of its own.
    let p = learnt(&["fixtures/sitl/normal_07.tlog"], "quad1.json");
    assert!(!p.rules.is_empty(), "one flight mines no rule");
    let hexa = flight("fixtures/sitl-frames/f_hexa_normal_01.tlog");
    assert_eq!(hexa.vehicle.motors, Some(6));
    assert!(p.mismatch(&hexa.vehicle).is_some());
    let mut judge = Judge::with_profile(RuleSet::builtin(), Arc::new(p)).unwrap();
    let (d, line) = decisions(&mut judge, &hexa);
    let line = line.expect("no line for the hexa");
    assert!(
        line.contains("quad1.json")
            && line.contains("4 motors")
            && line.contains("6 motors")
            && line.ends_with("judged by the defaults alone"),
        "{line}"
    );
    // Said once: the same vehicle again says nothing.
    assert_eq!(judge.set_vehicle(&hexa.vehicle), None);
    assert!(
        d.iter()
            .all(|d| d.votes.is_empty() && d.not_scored.as_deref() == Some(PROFILE_SET_ASIDE))
    );
    assert_eq!(judge.rules().count(), RuleSet::builtin().len());
}

#[test]
fn a_profiles_identity_strings_lose_their_control_characters_on_loading() {
    let mut p = learnt(&["fixtures/sitl/normal_07.tlog"], "quad1.json");
    p.vehicle.frame = Some("QUAD\u{1b}[2J/X".into());
    p.vehicle.firmware = Some("ArduCopter V4.5.0\u{7}".into());
    let text = p.to_json().unwrap();
    assert!(text.contains("\\u001b"), "the file carries the escape");
    let back = Profile::from_json(&text, Path::new("quad1.json")).unwrap();
    assert_eq!(back.vehicle.frame.as_deref(), Some("QUAD[2J/X"));
    assert_eq!(back.vehicle.firmware.as_deref(), Some("ArduCopter V4.5.0"));
    let hexa = flight("fixtures/sitl-frames/f_hexa_normal_01.tlog");
    let line = back.set_aside_line(&hexa.vehicle);
    assert!(!line.chars().any(char::is_control), "{line:?}");
}

#[test]
fn no_model_means_no_votes() {
    let f = flight("fixtures/sitl/normal_05.tlog");
    let mut judge = Judge::with(RuleSet::builtin(), None);
    let (d, _) = decisions(&mut judge, &f);
    assert!(judge.model_names().is_empty());
    assert!(d.iter().all(|d| d.votes.is_empty()
        && !d.ensemble_anomalous
        && d.not_scored.as_deref() == Some(NO_ENSEMBLE)));
    assert!(d.iter().any(|d| d.rules_checked > 0));
}

#[test]
fn flights_of_two_vehicles_are_not_one_profile() {
    let flights = [
        flight("fixtures/sitl/normal_01.tlog"),
        flight("fixtures/sitl-frames/f_hexa_normal_01.tlog"),
    ];
    let e = profile::learn(&flights, "x.json", "test", String::new())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("normal_01.tlog") && e.contains("f_hexa_normal_01.tlog"),
        "{e}"
    );
}

fn load_err(dir: &Path, text: &str) -> (ProfileError, String) {
    let path = dir.join("p.json");
    std::fs::write(&path, text).unwrap();
    let e = Profile::load(&path).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    (e, msg)
}

#[test]
fn a_file_that_is_not_a_profile_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (e, msg) = load_err(dir.path(), "{ not json");
    assert!(matches!(e, ProfileError::Json { .. }), "{msg}");
    let (e, msg) = load_err(dir.path(), r#"{"format": "radd-model", "version": 1}"#);
    assert!(
        matches!(e, ProfileError::Format { .. }) && msg.contains("radd-model"),
        "{msg}"
    );
    let (e, msg) = load_err(dir.path(), r#"{"version": 1}"#);
    assert!(
        matches!(e, ProfileError::Format { .. }) && msg.contains("format"),
        "{msg}"
    );
    let (e, msg) = load_err(dir.path(), r#"{"format": "radd-profile", "version": 2}"#);
    assert!(
        matches!(e, ProfileError::Version { found: 2, .. }) && msg.contains("version 2"),
        "{msg}"
    );
    let (e, msg) = load_err(
        dir.path(),
        r#"{"format": "radd-profile", "version": 1, "vehicle": {}}"#,
    );
    assert!(matches!(e, ProfileError::Format { .. }), "{msg}");

    // A real profile with its rules or its model broken.
    let p = learnt(&["fixtures/sitl/normal_06.tlog"], "p.json");
    let mut value: serde_json::Value = serde_json::from_str(&p.to_json().unwrap()).unwrap();
    value["rules"] = "[[rule]]\nid = 3\n".into();
    let (e, msg) = load_err(dir.path(), &value.to_string());
    assert!(matches!(e, ProfileError::Rules { .. }), "{msg}");
    let mut value: serde_json::Value = serde_json::from_str(&p.to_json().unwrap()).unwrap();
    value["model"]["format"] = "nothing".into();
    let (e, msg) = load_err(dir.path(), &value.to_string());
    assert!(matches!(e, ProfileError::Model(_)), "{msg}");
}

#[test]
fn rfc3339_is_utc_to_the_second() {
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_secs(1_798_054_304);
    assert_eq!(radd_core::files::rfc3339_utc(t), "2026-12-23T19:31:44Z");
    assert_eq!(
        radd_core::files::rfc3339_utc(std::time::UNIX_EPOCH),
        "1970-01-01T00:00:00Z"
    );
}

/// `frame`'s flights of `fixtures/frames.toml` other than `learnt_from`, judged by the
/// defaults and by a profile learnt from `learnt_from`, saved and loaded as `radd check
/// --profile` does: the evaluations of both, flight by flight.
fn judged_by_defaults_and_profile(
    frame: &str,
    learnt_from: &[&str],
    judged: usize,
) -> (radd_core::eval::Report, radd_core::eval::Report, Profile) {
    use radd_core::eval;
    use radd_core::judge::engine::{EngineConfig, judge_file};

    let logs: Vec<String> = learnt_from
        .iter()
        .map(|f| format!("fixtures/sitl-frames/f_{frame}_{f}.tlog"))
        .collect();
    let logs: Vec<&str> = logs.iter().map(String::as_str).collect();
    let p = learnt(&logs, &format!("{frame}.json"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{frame}.json"));
    p.save(&path).unwrap();
    let manifest = common::root().join("fixtures/frames.toml");
    let (mut m, base) = eval::load_manifest(&manifest).unwrap();
    m.flights.retain(|f| {
        let name = f.file.display().to_string();
        name.contains(&format!("f_{frame}_")) && !logs.iter().any(|l| l.ends_with(&name))
    });
    assert_eq!(m.flights.len(), judged, "{frame}: the flights judged");
    let judge = |cfg: &EngineConfig| {
        eval::evaluate(&m, &base, cfg.window, 1.0, &[], |f| {
            judge_file(f, cfg, 1.0, |_| {})
        })
        .unwrap()
    };
    let defaults = judge(&EngineConfig::default());
    let profiled = judge(&EngineConfig {
        profile: Some(path),
        ..EngineConfig::default()
    });
    (defaults, profiled, p)
}

/// A hexa's profile learnt on its two AUTO missions, through the engine `radd check`
/// runs: its motor failure and its barometer failure are alerted at least as fast as the
/// defaults do (and within 3 s), and its held-out hand-flown GUIDED/LOITER flight — a
/// phase the missions never flew, which the profile's model does not judge — stays quiet.
#[test]
fn a_hexa_profile_catches_its_faults_and_keeps_its_held_out_flight_quiet() {
    use radd_core::eval::FlightKind;

    let (defaults, profiled, p) =
        judged_by_defaults_and_profile("hexa", &["normal_01", "normal_02"], 3);
    assert!(
        !p.model
            .phases
            .contains(&radd_core::telemetry::Phase::Manual)
    );
    for (d, f) in defaults.flights.iter().zip(&profiled.flights) {
        let name = f.file.display().to_string();
        let (full, by_defaults) = (&f.scores[0].1, &d.scores[0].1);
        assert_eq!(full.false_alarms, 0, "{name}: alerts outside a fault");
        if f.kind == FlightKind::Fault {
            for (t, t0) in full.time_to_alert.iter().zip(&by_defaults.time_to_alert) {
                let t = t.unwrap_or_else(|| panic!("{name}: never alerted"));
                assert!(
                    t <= 3.0 && t <= t0.unwrap_or(f64::MAX),
                    "{name}: {t} s, defaults {t0:?}"
                );
            }
        }
    }
}

/// The octa's motor at 60 % thrust, which its seven others make up for: the defaults
/// never see it, a profile learnt from its one normal flight does within 3 s (the
/// motors' balance moves against its level), and stays quiet on its other normal flight
/// and, once the motor recovers, on the rest of the fault flight.
#[test]
fn an_octa_profile_catches_its_weak_motor_and_keeps_its_held_out_flight_quiet() {
    use radd_core::eval::FlightKind;

    let (defaults, profiled, p) = judged_by_defaults_and_profile("octa", &["normal_01"], 2);
    assert!(
        p.model
            .features
            .contains(&radd_core::judge::ensemble::features::Feature::MotorTrimShift),
        "{:?}",
        p.model.features
    );
    for (d, f) in defaults.flights.iter().zip(&profiled.flights) {
        let name = f.file.display().to_string();
        let (full, by_defaults) = (&f.scores[0].1, &d.scores[0].1);
        assert_eq!(full.false_alarms, 0, "{name}: alerts outside a fault");
        if f.kind == FlightKind::Fault {
            assert_eq!(by_defaults.time_to_alert, [None], "{name}: the defaults");
            let t = full.time_to_alert[0].unwrap_or_else(|| panic!("{name}: never alerted"));
            assert!(t <= 3.0, "{name}: {t} s");
        }
    }
}
