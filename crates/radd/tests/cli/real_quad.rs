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
    // One take-off on the collapsing pack wobbled at up to 140°/s within a second, 1 m up.
    "multirotor.rate-swing",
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

#[test]
fn repeated_damage_is_one_line_with_a_count_and_every_offset_with_verbose() {
    let log = crate::common::fixtures().join("real/dronekit-copter-flight.tlog");
    let stderr_of = |verbose: bool| {
        let mut cmd = crate::radd();
        cmd.arg("check").arg(&log).arg("--alerts-only");
        if verbose {
            cmd.arg("--verbose");
        }
        let out = cmd.output().expect("radd runs");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let quiet = stderr_of(false);
    let skipped: Vec<&str> = quiet
        .lines()
        .filter(|l| l.contains("that are not tlog records"))
        .collect();
    // The first stretch as found, then one line counting the rest.
    assert_eq!(skipped.len(), 2, "{quiet}");
    assert!(
        skipped[0].contains(": byte 66: skipped 21 bytes"),
        "{quiet}"
    );
    let more: u64 = skipped[1]
        .strip_prefix("radd: ")
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("a count: {}", skipped[1]));
    assert!(skipped[1].contains("more problems like") && skipped[1].contains("--verbose"));
    let verbose = stderr_of(true);
    let every = verbose
        .lines()
        .filter(|l| l.contains("that are not tlog records") && l.contains(": byte "))
        .count() as u64;
    assert_eq!(every, more + 1, "--verbose says each one");
    assert!(!verbose.contains("more problems like"));
    // The summary's own count agrees with what was listed.
    assert!(quiet.contains(&format!("{every} bad CRC")), "{quiet}");
}
