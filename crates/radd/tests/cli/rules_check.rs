//! Checking rows against rules, and what a broken rules file says.

use crate::common;

use radd_core::judge::rules::{Condition, Direction, RuleSet, Scope, Subject};
use radd_core::telemetry::{Field, Latency, MessageGap, Phase, Row};

fn paper() -> RuleSet {
    RuleSet::load(&[common::at("rules/radd-paper.toml")]).unwrap()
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
                inside.extend([
                    lo,
                    hi,
                    lo + nudge(lo),
                    hi - nudge(hi),
                    f64::midpoint(lo, hi),
                ]);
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
    RuleSet::from_toml_str("domain.toml", radd_core::judge::rules::BUILTIN_DOMAIN).unwrap()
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

    // Satellites and fix only once armed, and once the GPS has had a fix since.
    r.set(Field::SatellitesVisible, 5.0);
    r.set(Field::FixType, 2.0);
    r.set(Field::GpsFixSinceArmed, 1.0);
    r.armed = Some(false);
    assert!(ids(&r, &set).is_empty());
    r.armed = None;
    assert!(ids(&r, &set).is_empty(), "armed state unknown: not checked");
    r.armed = Some(true);
    r.set(Field::GpsFixSinceArmed, 0.0);
    assert!(
        ids(&r, &set).is_empty(),
        "armed without ever having a fix: no fix lost"
    );
    r.set(Field::GpsFixSinceArmed, 1.0);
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
}

fn multirotor() -> RuleSet {
    RuleSet::from_toml_str(
        "multirotor.toml",
        radd_core::judge::rules::BUILTIN_MULTIROTOR,
    )
    .unwrap()
}

#[test]
fn multirotor_rules_judge_relative_quantities_in_the_air_and_only_on_multirotors() {
    let set = multirotor();
    let mut r = Row::empty(0.0);
    r.armed = Some(true);
    r.set(Field::Landed, 0.0);
    // The battery floor is strict: at the floor is already too low, whatever the pack.
    r.set(Field::VoltsPerCell, 3.51);
    assert!(ids(&r, &set).is_empty());
    r.set(Field::VoltsPerCell, 3.5);
    assert_eq!(ids(&r, &set), vec!["multirotor.battery-per-cell"]);
    r.set(Field::VoltsPerCell, 3.9);
    r.set(Field::MotorMax, 95.0);
    r.set(Field::MotorSpread, 60.0);
    assert_eq!(
        ids(&r, &set),
        vec!["multirotor.motor-ceiling", "multirotor.motor-spread"]
    );
    // On the ground the motors are not judged (spool-up, a tip-over after landing).
    r.set(Field::Landed, 1.0);
    assert!(ids(&r, &set).is_empty());
    r.set(Field::Landed, 0.0);
    r.set(Field::MotorMax, 60.0);
    r.set(Field::MotorSpread, 10.0);
    r.set(Field::RollError, -0.4);
    assert_eq!(ids(&r, &set), vec!["multirotor.roll-tracking"]);
    // A submarine is not judged by them at all.
    let sub = set.for_vehicle(radd_core::vehicle::VehicleKind::Submarine);
    assert!(sub.is_empty(), "{} rules left", sub.len());
    let unknown = set.for_vehicle(radd_core::vehicle::VehicleKind::Unknown);
    assert_eq!(unknown.len(), set.len());
}

#[test]
fn builtin_rules_are_the_multirotor_and_domain_files() {
    let set = RuleSet::builtin();
    let loaded = RuleSet::load(&[
        common::at("rules/multirotor.toml"),
        common::at("rules/domain.toml"),
    ])
    .unwrap();
    assert_eq!(loaded.len(), set.len());
    // Every default holds in any phase: nothing is mined per phase of one vehicle.
    assert!(set.rules().iter().all(|r| r.scope == Scope::Universal));
    // The SITL quad's mined rules still load, for its profile and the paper's comparison.
    let quad = RuleSet::load(&[common::at("rules/copter.toml")]).unwrap();
    for p in [
        Phase::Initialisation,
        Phase::Takeoff,
        Phase::OnMission,
        Phase::ReturnToOrigin,
        Phase::Landing,
    ] {
        assert!(
            quad.rules().iter().any(|r| r.scope == Scope::Phase(p)),
            "{p}"
        );
    }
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
    assert!(
        m.contains("`r1` is defined more than once (first at line 2)"),
        "{m}"
    );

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
    let out = crate::radd()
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
    let out = crate::radd()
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

/// The paper's rules on a file in the paper's CSV format, through the ordinary reader.
#[test]
fn paper_rules_run_on_the_papers_csv_format() {
    let header = "time_stamp,roll,pitch,yaw,rollspeed,pitchspeed,yawspeed,lat,lon,relative_alt,nav_roll,nav_pitch,nav_bearing,target_bearing,wp_dist,alt_error,chan1_raw,chan2_raw,chan3_raw,chan4_raw,MODE,satellites_visible,airspeed,groundspeed,throttle,climb,heading,GPS_status,Gyro_status,Accel_status,Baro_status,PreArm_error,PHASE";
    let ok = "0.01,-0.02,1.0,0.01,0.02,0.03,-35.36,149.16,20,0,0,90,90,50,0,1500,1500,1500,1500,AUTO,10,5.0,5.0,40,0.1,90,1,1,1,1,0,ON MISSION";
    let low_throttle = ok.replace(",40,0.1,", ",19,0.1,");
    let baro_bad = ok.replace(",1,1,1,1,0,", ",1,1,1,0,0,");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.csv");
    std::fs::write(
        &path,
        format!("{header}\n10:00:00,{ok}\n10:00:01,{low_throttle}\n10:00:02,{baro_bad}\n"),
    )
    .unwrap();
    let flight = radd_core::stream::read_flight(&path).unwrap();
    assert_eq!(flight.rows.len(), 3, "{:?}", flight.problems);
    let set = paper();
    let got: Vec<Vec<String>> = flight
        .rows
        .iter()
        .map(|r| {
            set.check(r)
                .violations
                .into_iter()
                .map(|v| v.rule_id)
                .collect()
        })
        .collect();
    assert_eq!(
        got,
        vec![
            vec![],
            vec!["paper.on-mission.throttle".to_string()],
            vec!["paper.baro_status".to_string()]
        ]
    );
    assert_eq!(set.check(&flight.rows[0]).checked, 12);
}

mod robustness {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// Any text is either rules or an error with a position inside the text.
        #[test]
        fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
            check_text(&text);
        }

        /// Damaged copies of a valid file: a byte range cut out or replaced.
        #[test]
        fn damaged_files_never_panic(start in 0usize..GOOD.len(), len in 0usize..20, with in "[a-z=\"\\[\\]{}0-9. \n]{0,6}") {
            let end = (start + len).min(GOOD.len());
            if GOOD.is_char_boundary(start) && GOOD.is_char_boundary(end) {
                check_text(&format!("{}{with}{}", &GOOD[..start], &GOOD[end..]));
            }
        }
    }

    fn check_text(text: &str) {
        match RuleSet::from_toml_str("x.toml", text) {
            Ok(set) => {
                // Whatever parsed can be checked against an empty and a full row.
                let mut r = Row::empty(0.0);
                set.check(&r);
                for f in Field::all() {
                    r.set(f, 1.0);
                }
                set.check(&r);
            }
            Err(e) => {
                let lines = text.lines().count().max(1);
                for d in e.diagnostics() {
                    assert!(
                        d.line >= 1 && d.line <= lines + 1 && d.column >= 1,
                        "{d} in {text:?}"
                    );
                }
                assert!(!e.diagnostics().is_empty());
            }
        }
    }
}

#[test]
fn mining_degenerate_input_gives_few_rules_and_no_panic() {
    use radd_core::judge::rules::mine::{self, MineConfig};
    use radd_core::stream::Flight;
    let cfg = MineConfig::default();
    assert!(mine::mine(&[], &cfg, "none").rules.is_empty());
    // Three flights of 50 rows of one constant hover each: not enough variety for a
    // range beyond the floor, but every rule must be valid and hold on the rows.
    let mut r = Row::empty(0.0);
    r.phase = Phase::OnMission;
    r.set(Field::Throttle, 40.0);
    r.set(Field::Roll, f64::INFINITY);
    let flights: Vec<Flight> = (0..3)
        .map(|i| Flight {
            name: format!("f{i}"),
            rows: vec![r.clone(); 50],
            problems: vec![],
            vehicle: radd_core::vehicle::Vehicle::default(),
        })
        .collect();
    let mined = mine::mine(&flights, &cfg, "const");
    assert_eq!(mined.rules.len(), 1, "{:?}", mined.rules);
    let set = RuleSet::new(mined.rules.clone());
    assert!(set.check(&r).violations.iter().all(|v| v.subject == "roll"));
    let text = mine::to_toml(&mined);
    let back = RuleSet::from_toml_str("const.toml", &text).unwrap();
    assert_eq!(back.len(), 1);
    // Fewer flights than --min-flights (with rows enough): nothing to say.
    assert!(mine::mine(&flights[..2], &cfg, "two").rules.is_empty());
    // Rows too few for a 99 % range to leave one out: nothing to say either.
    let short: Vec<Flight> = flights
        .iter()
        .map(|f| Flight {
            rows: f.rows[..30].to_vec(),
            ..f.clone()
        })
        .collect();
    assert!(mine::mine(&short, &cfg, "short").rules.is_empty());
}

#[test]
fn mine_command_writes_a_file_lint_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("three.toml");
    let status = crate::radd()
        .args([
            "mine",
            "fixtures/sitl/normal_01.tlog",
            "fixtures/sitl/normal_02.tlog",
            "fixtures/sitl/normal_03.tlog",
            "--margin",
            "0.5",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("--margin 0.5"),
        "the header names the options used"
    );
    let set = RuleSet::load(std::slice::from_ref(&out)).unwrap();
    assert!(set.len() > 50, "{}", set.len());
    for r in set.rules() {
        let radd_core::judge::rules::Provenance::Mined {
            source,
            rows,
            flights,
            confidence,
            ..
        } = &r.provenance
        else {
            panic!("{}", r.id)
        };
        assert_eq!(source.flights.len(), 3);
        // A range holding 99 % of its rows was mined from 100 rows or more.
        assert!(
            *rows >= 99 && *flights >= 1 && *flights <= 3 && *confidence >= 0.99,
            "{}",
            r.id
        );
    }
    let bad = crate::radd()
        .args(["mine", "fixtures/sitl/nope.tlog", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("nope.tlog"));
}

#[test]
fn strict_bounds_exclude_the_bound_itself() {
    let text = GOOD.replace("min = 31\nmax = 100", "above = 0\nbelow = 100");
    let set = RuleSet::from_toml_str("strict.toml", &text).unwrap();
    let at = |x: f64| {
        set.check(&row_with(Phase::OnMission, Field::Throttle, x))
            .violations
    };
    assert_eq!(at(0.0).len(), 1);
    assert_eq!(at(0.0)[0].direction, Direction::Below);
    assert_eq!(at(100.0).len(), 1);
    assert_eq!(at(100.0)[0].direction, Direction::Above);
    assert!(at(1e-300).is_empty());
    assert!(at(99.999_999).is_empty());
    assert!(at(f64::NAN).is_empty());
    assert_eq!(
        set.check(&row_with(Phase::OnMission, Field::Throttle, f64::NAN))
            .not_checked,
        1
    );
    assert_eq!(at(f64::INFINITY)[0].bound, 100.0);
}
