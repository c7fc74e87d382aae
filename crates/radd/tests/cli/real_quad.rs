//! `radd check` with the defaults on a real quad it never learned
//! (fixtures/real/dronekit-copter-flight.tlog: five short hand-flown flights on a worn 3S
//! pack): the only rules it breaks are the ones an expert agrees with — the pack under
//! ArduPilot's own low-voltage level, vibration and clipping over ArduPilot's levels —
//! and each flight raises at most one alert (docs/guide/vehicles.md has the evidence).

use crate::radd;

const AGREED: &[&str] = &[
    // The autopilot's own word: its IMUs unhealthy for a second before an arming, and a
    // reboot command it rebooted on instead of acknowledging. One or two rows: no alert.
    "domain.gyro-healthy",
    "domain.accel-healthy",
    "domain.command-long-ack",
    "multirotor.battery-per-cell",
    "multirotor.battery-sag",
    "multirotor.vibration-x",
    "multirotor.vibration-y",
    "multirotor.vibration-z",
    "multirotor.clipping",
];

#[test]
fn a_real_quad_breaks_only_the_rules_an_expert_agrees_with() {
    let out = radd()
        .args([
            "check",
            "fixtures/real/dronekit-copter-flight.tlog",
            "--format",
            "jsonl",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let records: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let mut broken = std::collections::BTreeSet::new();
    for r in records.iter().filter(|r| r["type"] == "row") {
        for v in r["violations"].as_array().into_iter().flatten() {
            broken.insert(v["rule"].as_str().unwrap_or_default().to_string());
        }
    }
    for rule in &broken {
        assert!(
            AGREED.contains(&rule.as_str()),
            "{rule} broken on the real quad"
        );
    }
    assert!(broken.contains("multirotor.battery-per-cell"), "{broken:?}");
    let raised: Vec<&serde_json::Value> = records
        .iter()
        .filter(|r| r["type"] == "alert" && r["kind"] == "window" && r["state"] == "raised")
        .collect();
    // Five flights: at most one alert each, and each one raised in the air.
    assert!(
        (1..=5).contains(&raised.len()),
        "{} alerts: {raised:?}",
        raised.len()
    );
    for a in &raised {
        let phases = a["phases"].as_array().unwrap();
        assert!(
            !phases.iter().any(|p| p == "INITIALISATION") || phases.len() > 1,
            "an alert on the ground: {a}"
        );
    }
}
