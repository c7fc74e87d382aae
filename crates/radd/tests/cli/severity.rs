//! `radd check --min-severity`: only the alerts at least that serious are reported and
//! counted in the exit code, and an alert raised as a warning is reported from the moment
//! it turns critical.

use serde_json::Value;

use crate::common;

/// labels.json: the motor fails at 78.394 s on the log's clock.
const CRASH: &str = "sitl/motor_failure_crash_01.tlog";
const MOTOR_FAILS_AT: f64 = 78.394;

/// The alert records of `radd check` on a fixture with `extra`, and the exit code.
fn alerts(fixture: &str, extra: &[&str]) -> (Vec<Value>, Option<i32>) {
    crate::support::check_alerts_and_exit(&common::fixtures().join(fixture), extra)
}

#[test]
fn a_warning_that_turns_critical_is_reported_when_it_does() {
    let (all, code) = alerts(CRASH, &[]);
    assert_eq!(code, Some(1));
    // The rates swing as the motor fails; the quad leaves its attitude target after.
    assert_eq!(
        (all[0]["state"].as_str(), all[0]["severity"].as_str()),
        (Some("raised"), Some("warning")),
        "{all:?}"
    );
    assert_eq!(all[1]["state"], "escalated", "{all:?}");
    assert_eq!(all[1]["start"], all[0]["start"], "the same alert");
    assert_eq!(all[1]["severity"], "critical");

    let (critical, code) = alerts(CRASH, &["--min-severity", "critical"]);
    assert_eq!(code, Some(1), "a critical alert was reported");
    assert_eq!(critical[0]["state"], "escalated", "{critical:?}");
    let told = critical[0]["escalated"].as_f64().unwrap();
    assert!(
        told - MOTOR_FAILS_AT <= 1.0,
        "critical {:.1} s after the motor failed",
        told - MOTOR_FAILS_AT
    );
    assert!(
        critical.iter().all(|a| a["severity"] == "critical"),
        "{critical:?}"
    );
    assert!(critical.iter().all(|a| a["state"] != "raised"));
}

#[test]
fn an_alert_that_stays_a_warning_is_not_reported_at_critical() {
    let log = "sitl-frames/f_quad4s_battery_sag_01.tlog";
    let (all, code) = alerts(log, &[]);
    assert_eq!(code, Some(1));
    assert!(all.iter().all(|a| a["severity"] == "warning"), "{all:?}");
    let (critical, code) = alerts(log, &["--min-severity", "critical"]);
    assert_eq!((critical.len(), code), (0, Some(0)), "{critical:?}");
}
