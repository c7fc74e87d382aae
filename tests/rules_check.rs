//! Checking rows against rules, and what a broken rules file says.

use std::path::PathBuf;
use std::process::Command;

use radd::rules::{Condition, Direction, RuleSet, Scope, Subject};
use radd::telemetry::{Field, Latency, MessageGap, Phase, Row};

fn paper() -> RuleSet {
    RuleSet::load(&[PathBuf::from("rules/radd-paper.toml")]).unwrap()
}

fn row_with(phase: Phase, field: Field, value: f64) -> Row {
    let mut r = Row::empty(10.0);
    r.phase = phase;
    r.set(field, value);
    r
}

/// A step that is "just" past a bound, whatever its magnitude.
fn nudge(bound: f64) -> f64 {
    bound.abs().max(1e-3) * 1e-6
}

#[test]
fn the_paper_has_44_rules_8_ranges_in_5_phases_and_4_status_flags() {
    let set = paper();
    assert_eq!(set.len(), 44);
    let universal = set
        .rules()
        .iter()
        .filter(|r| r.scope == Scope::Universal)
        .count();
    assert_eq!(universal, 4);
    for p in [
        Phase::Initialisation,
        Phase::Takeoff,
        Phase::OnMission,
        Phase::ReturnToOrigin,
        Phase::Landing,
    ] {
        assert_eq!(
            set.rules()
                .iter()
                .filter(|r| r.scope == Scope::Phase(p))
                .count(),
            8,
            "{p}"
        );
    }
    let mut row = row_with(Phase::OnMission, Field::Throttle, 19.0);
    row.set(Field::Climb, 0.0);
    let v = &set.check(&row).violations;
    assert_eq!(v.len(), 1);
    assert_eq!(v[0].rule_id, "paper.on-mission.throttle");
    assert_eq!(
        v[0].sentence,
        "throttle 19 %, 12 % below 31 % while ON MISSION"
    );
}

#[test]
fn every_paper_bound_holds_just_inside_and_breaks_just_outside() {
    let set = paper();
    for rule in set.rules() {
        let Subject::Field(field) = rule.subject else {
            panic!("{}: paper rules are on fields", rule.id)
        };
        let phase = match rule.scope {
            Scope::Phase(p) => p,
            Scope::Universal => Phase::OnMission,
        };
        let in_scope = set
            .rules()
            .iter()
            .filter(|r| r.scope == Scope::Universal || r.scope == Scope::Phase(phase))
            .count();
        let mut inside = Vec::new();
        let mut outside = Vec::new();
        match rule.condition {
            Condition::Equal(v) => {
                inside.push(v);
                outside.push((v - nudge(v), v, Direction::Below));
                outside.push((v + nudge(v), v, Direction::Above));
            }
            Condition::Within { lo, hi } => {
                let (lo, hi) = (lo.unwrap().value, hi.unwrap().value);
                inside.extend([lo, hi, lo + nudge(lo), hi - nudge(hi), (lo + hi) / 2.0]);
                outside.push((lo - nudge(lo), lo, Direction::Below));
                outside.push((hi + nudge(hi), hi, Direction::Above));
            }
        }
        for x in inside {
            let c = set.check(&row_with(phase, field, x));
            assert!(
                c.violations.is_empty(),
                "{} broken by {x}: {:?}",
                rule.id,
                c.violations
            );
            assert_eq!(c.checked, 1, "{} at {x}", rule.id);
            assert_eq!(c.checked + c.not_checked, in_scope);
        }
        for (x, bound, direction) in outside {
            let c = set.check(&row_with(phase, field, x));
            assert_eq!(c.violations.len(), 1, "{} not broken by {x}", rule.id);
            let v = &c.violations[0];
            assert_eq!(v.rule_id, rule.id);
            assert_eq!(v.subject, field.name());
            assert_eq!(v.value, x);
            assert_eq!(v.bound, bound);
            assert_eq!(v.direction, direction);
            assert!(
                (v.distance - (x - bound).abs()).abs() < 1e-12 && v.distance > 0.0,
                "{}: distance {}",
                rule.id,
                v.distance
            );
            assert!(v.sentence.starts_with(field.name()), "{}", v.sentence);
        }
        // The same value in another phase is not this rule's business.
        if let Scope::Phase(p) = rule.scope {
            let other = if p == Phase::Takeoff {
                Phase::Landing
            } else {
                Phase::Takeoff
            };
            let x = match rule.condition {
                Condition::Equal(v) => v + 1e6,
                Condition::Within { hi, .. } => hi.unwrap().value + 1e6,
            };
            let c = set.check(&row_with(other, field, x));
            assert!(c.violations.iter().all(|v| v.rule_id != rule.id));
        }
    }
}

#[test]
fn a_missing_field_leaves_rules_not_checked() {
    let set = paper();
    let c = set.check(&Row::empty(0.0));
    assert!(c.violations.is_empty());
    assert_eq!(c.checked, 0);
    assert_eq!(c.not_checked, 12);
    let builtin = RuleSet::builtin();
    for p in Phase::ALL {
        let mut r = Row::empty(0.0);
        r.phase = p;
        r.armed = Some(true);
        let c = builtin.check(&r);
        assert!(c.violations.is_empty(), "{p}: {:?}", c.violations);
        assert_eq!(c.checked, 0);
    }
}

fn domain() -> RuleSet {
    RuleSet::from_toml_str("domain.toml", radd::rules::BUILTIN_DOMAIN).unwrap()
}

fn ids(row: &Row, set: &RuleSet) -> Vec<String> {
    set.check(row)
        .violations
        .into_iter()
        .map(|v| v.rule_id)
        .collect()
}

#[test]
fn command_latency_matches_requests_by_prefix() {
    let set = domain();
    let mut r = Row::empty(5.0);
    let lat = |request: &str, response: &str, seconds: f64, answered: bool| Latency {
        request: request.into(),
        response: response.into(),
        seconds,
        answered,
    };
    r.latencies = vec![lat(
        "COMMAND_LONG:MAV_CMD_NAV_TAKEOFF",
        "COMMAND_ACK",
        1.9,
        true,
    )];
    assert!(ids(&r, &set).is_empty());
    let with_latency = set.check(&r);
    r.latencies.push(lat(
        "COMMAND_LONG:MAV_CMD_COMPONENT_ARM_DISARM",
        "COMMAND_ACK",
        3.0,
        true,
    ));
    let c = set.check(&r);
    assert_eq!(c.violations.len(), 1);
    let v = &c.violations[0];
    assert_eq!(v.rule_id, "domain.command-long-ack");
    assert_eq!(
        v.subject,
        "COMMAND_LONG:MAV_CMD_COMPONENT_ARM_DISARM → COMMAND_ACK latency"
    );
    assert_eq!((v.value, v.bound), (3.0, 2.0));
    assert!((v.distance - 1.0).abs() < 1e-12);
    assert_eq!(
        v.sentence,
        "COMMAND_LONG:MAV_CMD_COMPONENT_ARM_DISARM → COMMAND_ACK latency 3 s, 1 s over the 2 s limit"
    );
    // A request still waiting counts by its age.
    r.latencies = vec![lat("SET_MODE:RTL", "HEARTBEAT", 2.5, false)];
    let c = set.check(&r);
    assert_eq!(c.violations.len(), 1);
    assert_eq!(c.violations[0].rule_id, "domain.mode-change-set-mode");
    assert!(
        c.violations[0].sentence.contains("no answer yet"),
        "{}",
        c.violations[0].sentence
    );
    r.latencies = vec![
        lat("MAV_CMD_DO_SET_MODE:LAND", "HEARTBEAT", 2.01, true),
        lat(
            "COMMAND_INT:MAV_CMD_DO_REPOSITION",
            "COMMAND_ACK",
            0.1,
            true,
        ),
    ];
    assert_eq!(ids(&r, &set), vec!["domain.mode-change-command"]);
    // No matching request: not checked, never a violation.
    r.latencies.clear();
    let none = set.check(&r);
    assert!(none.not_checked > with_latency.not_checked - 1);
    assert!(none.violations.is_empty());
}

#[test]
fn heartbeat_gap_and_guards() {
    let set = domain();
    let mut r = Row::empty(5.0);
    r.gaps = vec![MessageGap {
        message: "HEARTBEAT".into(),
        seconds: 2.0,
    }];
    assert!(ids(&r, &set).is_empty());
    r.gaps[0].seconds = 2.5;
    assert_eq!(ids(&r, &set), vec!["domain.heartbeat-gap"]);
    r.gaps.clear();

    // Health is judged only where the sensor is present.
    r.set(Field::BaroHealthy, 0.0);
    assert!(ids(&r, &set).is_empty(), "no baro_present: not checked");
    r.set(Field::BaroPresent, 0.0);
    assert!(ids(&r, &set).is_empty(), "no barometer fitted");
    r.set(Field::BaroPresent, 1.0);
    assert_eq!(ids(&r, &set), vec!["domain.baro-healthy"]);
    r.set(Field::BaroHealthy, 1.0);
    assert!(ids(&r, &set).is_empty());

    // Satellites and fix only once armed.
    r.set(Field::SatellitesVisible, 5.0);
    r.set(Field::FixType, 2.0);
    r.armed = Some(false);
    assert!(ids(&r, &set).is_empty());
    r.armed = None;
    assert!(ids(&r, &set).is_empty(), "armed state unknown: not checked");
    r.armed = Some(true);
    assert_eq!(
        ids(&r, &set),
        vec!["domain.gps-satellites", "domain.gps-3d-fix"]
    );
    r.set(Field::SatellitesVisible, 6.0);
    r.set(Field::FixType, 3.0);
    assert!(ids(&r, &set).is_empty());

    r.set(Field::RelativeAlt, 120.0);
    assert!(ids(&r, &set).is_empty());
    r.set(Field::RelativeAlt, 120.5);
    assert_eq!(ids(&r, &set), vec!["domain.altitude-limit"]);
    r.set(Field::RelativeAlt, 50.0);

    // The battery floor is strict: at the floor is already too low.
    r.set(Field::BatteryVoltage, 10.51);
    assert!(ids(&r, &set).is_empty());
    r.set(Field::BatteryVoltage, 10.5);
    assert_eq!(ids(&r, &set), vec!["domain.battery-floor"]);
}

#[test]
fn builtin_rules_load_and_cover_every_mined_phase() {
    let set = RuleSet::builtin();
    assert!(set.len() > 100);
    for p in [
        Phase::Initialisation,
        Phase::Takeoff,
        Phase::OnMission,
        Phase::ReturnToOrigin,
        Phase::Landing,
    ] {
        assert!(
            set.rules().iter().any(|r| r.scope == Scope::Phase(p)),
            "{p}"
        );
    }
    let loaded = RuleSet::load(&[
        PathBuf::from("rules/copter.toml"),
        PathBuf::from("rules/domain.toml"),
    ])
    .unwrap();
    assert_eq!(loaded.len(), set.len());
}

/// `file:line:col: message` of the first problem.
fn first_error(text: &str) -> (usize, usize, String) {
    let e = RuleSet::from_toml_str("bad.toml", text).unwrap_err();
    let d = &e.diagnostics()[0];
    assert_eq!(d.file, "bad.toml");
    assert!(
        e.to_string()
            .starts_with(&format!("bad.toml:{}:{}: ", d.line, d.column)),
        "{e}"
    );
    (d.line, d.column, d.message.clone())
}

const GOOD: &str = r#"[[rule]]
id = "r1"
scope = "ON MISSION"
field = "throttle"
min = 31
max = 100
severity = "warning"
domain = { by = "me", why = "test" }
"#;

#[test]
fn broken_files_say_where_and_what() {
    assert_eq!(RuleSet::from_toml_str("good.toml", GOOD).unwrap().len(), 1);

    let (l, c, m) = first_error(&GOOD.replace("min = 31", "min = = 31"));
    assert_eq!((l, c), (5, 7), "{m}");

    let (l, c, m) = first_error(&GOOD.replace("max = 100", "max = \"lots\""));
    assert_eq!((l, c), (6, 7), "{m}");
    assert!(m.contains("invalid type") && m.contains("string"), "{m}");

    let (l, c, m) = first_error(&GOOD.replace("severity", "maximum = 3\nseverity"));
    assert_eq!((l, c), (7, 1), "{m}");
    assert!(m.contains("unknown field `maximum`"), "{m}");

    let (l, c, m) = first_error(&GOOD.replace("\"throttle\"", "\"throtle\""));
    assert_eq!((l, c), (4, 9), "{m}");
    assert_eq!(m, "unknown field `throtle`");

    let (l, c, m) = first_error(&GOOD.replace("ON MISSION", "CRUISE"));
    assert_eq!((l, c), (3, 9), "{m}");
    assert!(m.starts_with("unknown phase `CRUISE`"), "{m}");

    let (l, c, m) = first_error(&GOOD.replace("min = 31", "min = 300"));
    assert_eq!((l, c), (5, 7), "{m}");
    assert!(
        m.contains("lower bound 300 is above upper bound 100"),
        "{m}"
    );

    let (l, c, m) = first_error(&GOOD.replace("severity = \"warning\"", "severity = \"loud\""));
    assert_eq!((l, c), (7, 12), "{m}");
    assert!(m.contains("unknown variant `loud`"), "{m}");

    let (l, c, m) =
        first_error(&GOOD.replace("severity", "sentence = \"{subject} is {valu}\"\nseverity"));
    assert_eq!((l, c), (7, 26), "{m}");
    assert!(m.contains("unknown placeholder `{valu}`"), "{m}");

    let (l, _, m) = first_error(&GOOD.replace("domain = { by = \"me\", why = \"test\" }\n", ""));
    assert_eq!(l, 1, "{m}");
    assert!(m.contains("provenance"), "{m}");

    let (l, c, m) = first_error(&format!("{GOOD}\n{}", GOOD.replace("throttle", "climb")));
    assert_eq!((l, c), (11, 6), "{m}");
    assert!(m.contains("`r1` is defined more than once"), "{m}");

    let (l, c, m) = first_error(&GOOD.replace(
        "field = \"throttle\"",
        "field = \"throttle\"\ngap = \"HEARTBEAT\"",
    ));
    assert_eq!((l, c), (1, 1), "{m}");
    assert!(m.contains("exactly one of"), "{m}");

    // Every problem of a file is reported, not only the first.
    let e = RuleSet::from_toml_str(
        "bad.toml",
        &GOOD
            .replace("ON MISSION", "CRUISE")
            .replace("\"throttle\"", "\"throtle\""),
    )
    .unwrap_err();
    assert_eq!(e.diagnostics().len(), 2, "{e}");
}

#[test]
fn lint_command_reports_and_exits_nonzero() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, GOOD.replace("\"throttle\"", "\"throtle\"")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_radd"))
        .args(["rules", "lint"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{}:4:9: unknown field `throtle`", bad.display())),
        "{err}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_radd"))
        .args([
            "rules",
            "lint",
            "rules/copter.toml",
            "rules/domain.toml",
            "rules/radd-paper.toml",
        ])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
