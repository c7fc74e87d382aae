//! What each fault fixture's first alert says: a sentence a pilot understands, naming the
//! part of the vehicle and its value, and how serious it is. The flights are judged as a
//! user would judge them — the defaults on the frames and the quads' faults the defaults
//! see, the SITL quad's own rules and model on the faults only they see, at the default
//! rate and window.

use std::path::PathBuf;

use radd_core::judge::engine::{EngineConfig, judge_file};
use radd_core::judge::severity::Severity;
use radd_core::judge::window::{self, Alert, Change, Window, WindowConfig};
use radd_core::telemetry::DEFAULT_RATE_HZ;

use crate::common::{builtin_model, root};

/// The flight's first alert as it was raised, as it was told again when it first became
/// more serious (if it did), and as it stood when it ended.
struct Told {
    raised: Alert,
    escalated: Option<Alert>,
    ended: Alert,
}

fn first_alert(file: &str, quad_rules: bool) -> Told {
    first_alert_judged_by(file, &quad_or_default(quad_rules))
}

fn quad_or_default(quad_rules: bool) -> EngineConfig {
    if quad_rules {
        EngineConfig {
            rules: vec![
                root().join("rules/copter.toml"),
                root().join("rules/domain.toml"),
            ],
            model: Some(builtin_model()),
            ..EngineConfig::default()
        }
    } else {
        EngineConfig::default()
    }
}

fn first_alert_judged_by(file: &str, cfg: &EngineConfig) -> Told {
    let path: PathBuf = root().join("fixtures").join(file);
    let rows = judge_file(&path, cfg, DEFAULT_RATE_HZ, |_| {}).expect("judged");
    let mut w = Window::new(WindowConfig {
        length: window::default_rows_at(DEFAULT_RATE_HZ),
        ..window::default_window()
    });
    let mut raised = None;
    let mut escalated = None;
    for j in &rows {
        match (w.push_judged(j), &raised) {
            (Some(Change::Raised(a)), None) => raised = Some(a),
            (Some(Change::Escalated(a)), Some(_)) if escalated.is_none() => escalated = Some(a),
            (Some(Change::Cleared(ended)), Some(r)) => {
                return Told {
                    raised: r.clone(),
                    escalated,
                    ended,
                };
            }
            _ => {}
        }
    }
    let raised = raised.unwrap_or_else(|| panic!("{file}: no alert"));
    let ended = w.finish_all().into_iter().next().expect("still open");
    Told {
        raised,
        escalated,
        ended,
    }
}

fn told(a: &Alert) -> (Severity, Vec<&str>) {
    (a.severity, a.summary.iter().map(String::as_str).collect())
}

/// What the flight's first alert says when raised, and that it is not told again.
fn says(file: &str, quad_rules: bool, severity: Severity, summary: &[&str]) {
    let first = first_alert(file, quad_rules);
    assert_eq!(told(&first.raised), (severity, summary.to_vec()), "{file}");
    assert_eq!(first.escalated, None, "{file}");
}

/// What the flight's first alert says when raised as a warning, and when told again as
/// critical; returns it as it ended.
fn says_then_critical(file: &str, warning: &[&str], critical: &[&str]) -> Alert {
    let first = first_alert(file, false);
    assert_eq!(
        told(&first.raised),
        (Severity::Warning, warning.to_vec()),
        "{file}"
    );
    let now = first
        .escalated
        .unwrap_or_else(|| panic!("{file}: never critical"));
    assert_eq!(
        told(&now),
        (Severity::Critical, critical.to_vec()),
        "{file}"
    );
    first.ended
}

#[test]
fn a_motor_failure_names_the_attitude_lost_and_the_saturated_motor() {
    // The vehicle shakes as the motor fails, then leaves its attitude target.
    says_then_critical(
        "sitl/motor_failure_crash_01.tlog",
        &["roll and pitch rates swinging 81°/s"],
        &[
            "roll 37° off the 6° commanded",
            "motor 1 at 95 % output, lowest 15 %",
        ],
    );
    // The hexa's lost attitude is told before its motors are told apart; by the time
    // the alert ends they are.
    let hexa = "sitl-frames/f_hexa_motor_failure_01.tlog";
    let ended = says_then_critical(
        hexa,
        &["roll and pitch rates swinging 43°/s"],
        &["pitch 23° off the 7° commanded"],
    );
    assert_eq!(
        ended.summary,
        [
            "pitch 65° off the -1° commanded",
            "motor 1 at 95 % output, lowest 15 %"
        ],
        "{hexa}"
    );
}

#[test]
fn a_baro_failure_names_the_barometer() {
    for file in [
        "sitl/baro_failure_01.tlog",
        "sitl-frames/f_hexa_baro_failure_01.tlog",
    ] {
        says(
            file,
            false,
            Severity::Critical,
            &["barometer reported unhealthy"],
        );
    }
}

#[test]
fn a_sagging_battery_is_told_per_cell_against_its_current() {
    says(
        "sitl-frames/f_quad4s_battery_sag_01.tlog",
        false,
        Severity::Warning,
        &["battery 3.55 V/cell at 26.1 A, 0.65 V below this flight's level at that current"],
    );
}

#[test]
fn a_degraded_actuator_names_the_roll_rate_and_the_servo() {
    // The defaults see the quad thrown off its roll target by its weak motor.
    says(
        "sitl/actuator_degraded_01.tlog",
        false,
        Severity::Critical,
        &["roll 24° off the -26° commanded"],
    );
    says(
        "sitl/actuator_degraded_01.tlog",
        true,
        Severity::Warning,
        &[
            "gyro1 x -30°/s below -27°/s",
            "rollspeed -30°/s below -27°/s",
            "servo1 1896 µs above 1828 µs",
        ],
    );
}

#[test]
fn strong_wind_names_the_shaking_and_the_ensemble() {
    says(
        "sitl/wind_strong_01.tlog",
        true,
        Severity::Warning,
        &[
            "vibration y 0.7 m/s/s above 0.6 m/s/s",
            "unusual flight data, most of all vibration (4 of 5 models: k-means, DBSCAN, OPTICS, OCSVM)",
        ],
    );
}

/// The octa's weak motor (motor 5, at 60 % thrust), which only a profile learnt from its
/// own normal flight sees: the ensemble's alert names what it found most unusual, the
/// motors' balance, and the motor driven harder to make up for it.
#[test]
fn an_octas_profile_names_the_motors_balance() {
    use radd_core::judge::profile;
    use radd_core::stream::read_flight;

    let normal = read_flight(&root().join("fixtures/sitl-frames/f_octa_normal_01.tlog")).unwrap();
    let p = profile::learn(
        &[normal],
        "octa.json",
        "test",
        "2026-01-01T00:00:00Z".into(),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("octa.json");
    p.save(&path).unwrap();
    let cfg = EngineConfig {
        profile: Some(path),
        ..EngineConfig::default()
    };
    let first = first_alert_judged_by("sitl-frames/f_octa_actuator_degraded_01.tlog", &cfg);
    assert_eq!(
        told(&first.raised),
        (
            Severity::Warning,
            vec![
                "unusual flight data, most of all motor 5 driven harder (the motors 6.5 % off their level) (5 of 5 models: k-means, DBSCAN, OPTICS, LOF, OCSVM)"
            ]
        )
    );
}

#[test]
fn the_defaults_name_a_strong_wind_by_the_lean_it_takes() {
    let Told { raised, ended, .. } = first_alert("sitl-frames/f_y6_wind_strong_01.tlog", false);
    assert_eq!(raised.severity, Severity::Warning);
    assert_eq!(
        raised.summary,
        ["wind takes 57 % of the vehicle's lean limit"],
        "the Y6 in a 19 m/s wind"
    );
    assert!(
        ended
            .summary
            .iter()
            .any(|s| s.starts_with("wind takes 99 %")),
        "{:?}",
        ended.summary
    );
    says(
        "sitl/wind_strong_01.tlog",
        false,
        Severity::Warning,
        &["wind takes 53 % of the vehicle's lean limit"],
    );
}

#[test]
fn an_oscillating_tune_names_the_swinging_rates() {
    says(
        "sitl-frames/f_quadx4s_oscillation_01.tlog",
        false,
        Severity::Warning,
        &["roll and pitch rates swinging 46°/s"],
    );
}
