//! Mining on the SITL fixtures: leave-one-flight-out false positives, fault detection,
//! and the shipped `rules/copter.toml` being exactly what `radd mine` produces.

use std::sync::OnceLock;

use radd_core::judge::rules::RuleSet;
use radd_core::judge::rules::mine::{self, MineConfig};
use radd_core::stream::{Flight, read_flight};

use crate::common;

/// A fixture flight by its path under the repository's root, named by that path as
/// `radd mine` run there names it.
fn flight(relative: &str) -> Flight {
    let mut f = read_flight(&common::at(relative)).unwrap();
    f.name = relative.to_string();
    f
}

fn normal_paths() -> Vec<String> {
    (1..=21)
        .map(|i| format!("fixtures/sitl/normal_{i:02}.tlog"))
        .collect()
}

/// The flights the shipped rules are mined from: the manifest's normal flights that are not
/// held out for evaluation.
fn training_paths() -> Vec<String> {
    let (manifest, _) =
        radd_core::eval::load_manifest(&common::at("fixtures/manifest.toml")).unwrap();
    radd_core::eval::training_flights(&manifest)
        .iter()
        .map(|p| format!("fixtures/{}", p.display()))
        .collect()
}

fn normals() -> &'static Vec<Flight> {
    static F: OnceLock<Vec<Flight>> = OnceLock::new();
    F.get_or_init(|| normal_paths().iter().map(|p| flight(p)).collect())
}

fn flagged_share(rules: &RuleSet, flight: &Flight) -> (usize, usize, Vec<String>) {
    let mut flagged = 0;
    let mut why = Vec::new();
    for r in &flight.rows {
        let c = rules.check(r);
        if !c.violations.is_empty() {
            flagged += 1;
            why.extend(
                c.violations
                    .iter()
                    .map(|v| format!("t={} {}: {}", r.t, v.rule_id, v.sentence)),
            );
        }
    }
    (flagged, flight.rows.len(), why)
}

#[test]
fn leave_one_flight_out_flags_at_most_one_percent() {
    let flights = normals();
    let config = MineConfig::default();
    let mut worst = 0.0f64;
    let mut total_flagged = 0;
    let mut total_rows = 0;
    let mut report = Vec::new();
    for held in 0..flights.len() {
        let train: Vec<Flight> = flights
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != held)
            .map(|(_, f)| f.clone())
            .collect();
        let mined = mine::mine(&train, &config, "test");
        let rules = RuleSet::new(mined.rules);
        let (flagged, rows, why) = flagged_share(&rules, &flights[held]);
        let share = flagged as f64 / rows as f64;
        worst = worst.max(share);
        total_flagged += flagged;
        total_rows += rows;
        report.push(format!(
            "{}: {flagged}/{rows} = {:.2} % {:?}",
            flights[held].name,
            100.0 * share,
            why.iter().take(4).collect::<Vec<_>>()
        ));
    }
    let overall = total_flagged as f64 / total_rows as f64;
    eprintln!(
        "{}\noverall {total_flagged}/{total_rows} = {:.2} %, worst flight {:.2} %",
        report.join("\n"),
        100.0 * overall,
        100.0 * worst
    );
    assert!(
        worst <= 0.01,
        "a held-out normal flight had {:.2} % of its rows flagged:\n{}",
        100.0 * worst,
        report.join("\n")
    );
}

/// Parameter sweep for the notes, not a check (the example `rules_figures` runs it):
/// `RADD_SWEEP=0.5,0.75:1:3:100 cargo run --release -p radd-core --example rules_figures sweep`.
#[allow(dead_code)]
pub fn sweep() {
    let spec = std::env::var("RADD_SWEEP").unwrap_or_else(|_| "0.25,0.5,0.75,1.0".into());
    let flights = normals();
    for m in spec.split(',') {
        // `MARGIN` or `MARGIN:JACKKNIFE:MIN_FLIGHTS:BINS`.
        let parts: Vec<f64> = m.split(':').map(|x| x.parse().unwrap()).collect();
        let d = MineConfig::default();
        let config = MineConfig {
            margin: parts[0],
            jackknife: parts.get(1).copied().unwrap_or(d.jackknife),
            min_flights: parts.get(2).map_or(d.min_flights, |x| *x as usize),
            bins: parts.get(3).map_or(d.bins, |x| *x as usize),
            ..d
        };
        let mut worst: f64 = 0.0;
        let mut tf = 0;
        let mut tr = 0;
        let mut bad = Vec::new();
        for held in 0..flights.len() {
            let train: Vec<Flight> = flights
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != held)
                .map(|(_, f)| f.clone())
                .collect();
            let rules = RuleSet::new(mine::mine(&train, &config, "t").rules);
            let (f, r, why) = flagged_share(&rules, &flights[held]);
            worst = worst.max(f as f64 / r as f64);
            tf += f;
            tr += r;
            if f > 0 {
                bad.push(format!("{} {f}: {:?}", flights[held].name, why.first()));
            }
        }
        let all = RuleSet::new(mine::mine(flights, &config, "t").rules);
        let mut det = Vec::new();
        for name in [
            "wind_strong_01",
            "wind_moderate_01",
            "baro_failure_01",
            "actuator_degraded_01",
            "motor_failure_crash_01",
        ] {
            let fl = flight(&format!("fixtures/sitl/{name}.tlog"));
            let (f, r, _) = flagged_share(&all, &fl);
            det.push(format!("{name} {f}/{r}"));
        }
        eprintln!(
            "margin:jackknife:min_flights {m}: overall {:.2} % worst {:.2} %  {:?}\n  {}",
            100.0 * tf as f64 / tr as f64,
            100.0 * worst,
            det,
            bad.join("\n  ")
        );
    }
}

/// Fault windows of a fixture in row time (vehicle boot seconds), aftermath included.
fn fault_windows(file: &str) -> Vec<(f64, f64)> {
    let labels: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(common::at("fixtures/sitl/labels.json")).unwrap(),
    )
    .unwrap();
    let flight = labels["flights"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["file"] == file)
        .unwrap();
    flight["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let start = f["start_boot_ms"].as_f64().unwrap() / 1000.0;
            let mut end = f["end_boot_ms"]
                .as_f64()
                .map_or(f64::INFINITY, |e| e / 1000.0);
            if let Some(after) = f["aftermath_end_us"].as_f64() {
                end = end.max(start + (after - f["start_us"].as_f64().unwrap()) / 1e6);
            }
            (start, end)
        })
        .collect()
}

struct Detection {
    inside: usize,
    inside_flagged: usize,
    outside: usize,
    outside_flagged: usize,
    first_alert_after_onset: Option<f64>,
    outside_why: Vec<String>,
}

fn detection(rules: &RuleSet, file: &str) -> Detection {
    let flight = flight(&format!("fixtures/sitl/{file}"));
    let windows = fault_windows(file);
    let mut d = Detection {
        inside: 0,
        inside_flagged: 0,
        outside: 0,
        outside_flagged: 0,
        first_alert_after_onset: None,
        outside_why: Vec::new(),
    };
    for r in &flight.rows {
        let check = rules.check(r);
        let flagged = !check.violations.is_empty();
        match windows.iter().find(|(s, e)| r.t + 1.0 > *s && r.t < *e) {
            Some((s, _)) => {
                d.inside += 1;
                if flagged {
                    d.inside_flagged += 1;
                    if d.first_alert_after_onset.is_none() {
                        d.first_alert_after_onset = Some((r.t - s).max(0.0));
                    }
                }
            }
            None => {
                d.outside += 1;
                d.outside_flagged += usize::from(flagged);
                d.outside_why.extend(
                    check
                        .violations
                        .iter()
                        .map(|v| format!("t={}: {}", r.t, v.sentence)),
                );
            }
        }
    }
    d
}

#[test]
fn rules_mined_without_one_flight_flag_the_wind_and_baro_faults() {
    let flights = normals();
    let domain = radd_core::judge::rules::file::parse(
        "domain.toml",
        radd_core::judge::rules::BUILTIN_DOMAIN,
    )
    .unwrap();
    // One AUTO and one GUIDED flight held back in turn.
    for held in [0usize, 9] {
        let train: Vec<Flight> = flights
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != held)
            .map(|(_, f)| f.clone())
            .collect();
        let mined = mine::mine(&train, &MineConfig::default(), "test").rules;
        let mined_only = RuleSet::new(mined.clone());
        let with_domain = RuleSet::new(mined.into_iter().chain(domain.clone()).collect());
        // (fixture, rules, share of fault rows flagged at least, first alert at most, s)
        for (file, set, label, min_share, max_delay) in [
            // The mined ranges alone see the wind (attitude, rates, motor outputs) ...
            ("wind_strong_01.tlog", &mined_only, "mined", 0.6, 5.0),
            // ... and the baro outage's consequences (frozen height estimate, the climb it
            // causes and the descent back), which take a few seconds to build up;
            ("baro_failure_01.tlog", &mined_only, "mined", 0.6, 20.0),
            // the SYS_STATUS health rule sees the outage itself from its first row.
            (
                "baro_failure_01.tlog",
                &with_domain,
                "mined+domain",
                0.95,
                1.0,
            ),
        ] {
            let d = detection(set, file);
            eprintln!(
                "without {}: {file} ({label}): {}/{} fault rows flagged, {}/{} other rows, first alert {:?} s after onset {:?}",
                flights[held].name,
                d.inside_flagged,
                d.inside,
                d.outside_flagged,
                d.outside,
                d.first_alert_after_onset,
                d.outside_why
            );
            assert!(
                d.inside > 30,
                "{file}: the fault window should span many rows"
            );
            let share = d.inside_flagged as f64 / d.inside as f64;
            assert!(
                share >= min_share,
                "{file} ({label}): only {:.0} % of the fault rows flagged",
                100.0 * share
            );
            assert!(
                d.outside_flagged as f64 <= 0.01 * d.outside as f64,
                "{file} ({label}): rows outside the fault flagged: {:?}",
                d.outside_why
            );
            assert!(
                d.first_alert_after_onset.is_some_and(|s| s <= max_delay),
                "{file} ({label}): first alert {:?}",
                d.first_alert_after_onset
            );
        }
    }
}

#[test]
fn shipped_copter_rules_are_what_radd_mine_produces() {
    let shipped = std::fs::read_to_string(common::at("rules/copter.toml")).unwrap();
    let config = MineConfig::default();
    let paths = training_paths();
    let command = mine::command_line(&paths, "rules/copter.toml", &config);
    let flights: Vec<Flight> = paths.iter().map(|p| flight(p)).collect();
    let mined = mine::mine(&flights, &config, &command);
    let text = mine::to_toml(&mined);
    assert!(
        shipped.contains(&format!("#   {command}\n")),
        "the file names the command that made it"
    );
    if text != shipped {
        let line = text
            .lines()
            .zip(shipped.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(0);
        panic!(
            "rules/copter.toml differs from a fresh mine at line {}: re-run `{command}`",
            line + 1
        );
    }
    // What the file says reads back as the same rules.
    let parsed = radd_core::judge::rules::file::parse("copter.toml", &shipped).unwrap();
    assert_eq!(parsed.len(), mined.rules.len());
    for (a, b) in parsed.iter().zip(&mined.rules) {
        assert_eq!(
            (&a.id, a.scope, &a.subject, a.condition),
            (&b.id, b.scope, &b.subject, b.condition)
        );
    }
}

#[test]
fn domain_rules_are_quiet_on_normal_flights() {
    let domain =
        RuleSet::from_toml_str("domain.toml", radd_core::judge::rules::BUILTIN_DOMAIN).unwrap();
    let mut flagged = 0;
    let mut rows = 0;
    let mut why = Vec::new();
    let mut checked = 0;
    for f in normals() {
        let (n, r, w) = flagged_share(&domain, f);
        flagged += n;
        rows += r;
        why.extend(w.into_iter().map(|w| format!("{}: {w}", f.name)));
        checked += f
            .rows
            .iter()
            .map(|r| domain.check(r).checked)
            .sum::<usize>();
    }
    eprintln!("domain rules: {flagged}/{rows} normal rows flagged, {checked} checks");
    assert!(
        checked > rows * 5,
        "domain rules were hardly ever checked: {checked}"
    );
    assert_eq!(flagged, 0, "{why:#?}");
}

/// Detection table for the notes, not a check:
/// `cargo run --release -p radd-core --example rules_figures report`.
#[allow(dead_code)]
pub fn report() {
    let builtin = RuleSet::builtin();
    let mined =
        RuleSet::from_toml_str("copter.toml", radd_core::judge::rules::SITL_QUAD_COPTER).unwrap();
    for file in [
        "wind_strong_01.tlog",
        "wind_moderate_01.tlog",
        "baro_failure_01.tlog",
        "actuator_degraded_01.tlog",
        "motor_failure_crash_01.tlog",
    ] {
        for (label, set) in [("copter", &mined), ("copter+domain", &builtin)] {
            let d = detection(set, file);
            eprintln!(
                "| {file} | {label} | {}/{} ({:.0} %) | {}/{} | {:?} |",
                d.inside_flagged,
                d.inside,
                100.0 * d.inside_flagged as f64 / d.inside.max(1) as f64,
                d.outside_flagged,
                d.outside,
                d.first_alert_after_onset.map(|s| (s * 10.0).round() / 10.0)
            );
        }
    }
}

/// A range that holds 99 % of a phase's rows leaves 1 % out: with fewer than 100 rows that
/// is not a row, and the range is only the few rows' extremes. A profile learnt from one
/// flight at 1 row/s has such phases (a take-off, a return home): they get no rules of
/// their own.
#[test]
fn a_phase_is_mined_only_with_rows_enough_for_its_range_to_leave_one_out() {
    use radd_core::judge::rules::Scope;
    use radd_core::telemetry::Phase;

    let mut f = radd_core::stream::read_flight_at(
        &common::at("fixtures/sitl/normal_07.tlog"),
        radd_core::judge::profile::LEARN_RATE_HZ,
    )
    .unwrap();
    f.name = "normal_07".into();
    let config = MineConfig {
        min_flights: 1,
        ..MineConfig::default()
    };
    let rules = mine::mine(std::slice::from_ref(&f), &config, "test").rules;
    let rows_in = |p: Phase| f.rows.iter().filter(|r| r.phase == p).count();
    let ruled = |p: Phase| rules.iter().filter(|r| r.scope == Scope::Phase(p)).count();
    let short: Vec<Phase> = Phase::ALL
        .into_iter()
        .filter(|p| (1..100).contains(&rows_in(*p)))
        .collect();
    assert!(!short.is_empty(), "the flight has a phase under 100 rows");
    for p in short {
        assert_eq!(ruled(p), 0, "{p}: {} rows, yet mined", rows_in(p));
    }
    // The one phase long enough is mined: its ranges are rules of their own, or, where
    // the short phases' rows lie within them too, universal.
    let long: Vec<Phase> = Phase::ALL
        .into_iter()
        .filter(|p| rows_in(*p) >= 100)
        .collect();
    assert_eq!(long, [Phase::OnMission]);
    let universal = rules.iter().filter(|r| r.scope == Scope::Universal).count();
    assert!(
        ruled(Phase::OnMission) + universal > 10,
        "{} rules ON MISSION, {universal} universal",
        ruled(Phase::OnMission)
    );
}
