//! `radd learn` and `--profile` through the real binary: a profile learnt on the SITL
//! quads keeps a held-out quad flight quiet and alerts on the motor failure, is set aside
//! on a hexa with one line, and a broken profile is a usage error naming the file.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::common;
use crate::support::{alerts, path_str, radd_json, rows};

/// The normal flights the bundled copter rules were mined from (normal_05, _17 and _19
/// are held out of them, as here).
const LEARNT_ON: [&str; 18] = [
    "01", "02", "03", "04", "06", "07", "08", "09", "10", "11", "12", "13", "14", "15", "16", "18",
    "20", "21",
];

fn sitl(name: &str) -> String {
    format!("fixtures/sitl/{name}")
}

/// A directory that lives as long as the test binary.
fn scratch() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().unwrap()).path()
}

/// `radd learn LOGS... ARGS -o OUT`, as it ran.
fn learn(logs: &[&str], args: &[&str], out: &Path) -> std::process::Output {
    crate::radd()
        .arg("learn")
        .args(logs)
        .args(args)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

/// The profile learnt once on [`LEARNT_ON`], and what `radd learn` said.
fn quad_profile() -> &'static (PathBuf, String) {
    static PROFILE: OnceLock<(PathBuf, String)> = OnceLock::new();
    PROFILE.get_or_init(|| {
        let path = scratch().join("quad.json");
        let logs: Vec<String> = LEARNT_ON
            .iter()
            .map(|n| sitl(&format!("normal_{n}.tlog")))
            .collect();
        let logs: Vec<&str> = logs.iter().map(String::as_str).collect();
        let out = learn(&logs, &[], &path);
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{err}");
        (path, err)
    })
}

#[test]
fn learn_says_what_it_learnt_and_writes_one_profile_file() {
    let (path, err) = quad_profile();
    assert!(
        err.contains("of 18 flights") && err.contains("4 motors") && err.contains("rules"),
        "{err}"
    );
    assert!(!err.contains("the defaults raise"), "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert_eq!(v["format"], "radd-profile");
    assert_eq!(v["version"], 1);
    assert_eq!(v["vehicle"]["kind"], "multirotor");
    assert_eq!(v["provenance"]["logs"].as_array().unwrap().len(), 18);
    let created = v["provenance"]["created"].as_str().unwrap();
    assert!(created.len() == 20 && created.ends_with('Z'), "{created}");
    assert!(
        v["provenance"]["command"]
            .as_str()
            .unwrap()
            .contains("learn")
    );
    let rules = v["rules"].as_str().unwrap();
    assert!(rules.contains("id = \"profile.on-mission."), "{rules}");
    assert_eq!(v["model"]["format"], "radd-ensemble");
}

#[test]
fn a_held_out_quad_is_quiet_and_the_motor_failure_alerts_in_its_window() {
    let (path, _) = quad_profile();
    let (lines, err) = radd_json(
        &[
            "check",
            &sitl("normal_05.tlog"),
            "--profile",
            path_str(path),
            "--format",
            "jsonl",
        ],
        0,
    );
    assert!(alerts(&lines).is_empty(), "{err}");
    let rows = rows(&lines);
    // The profile's model votes and its rules are checked.
    assert!(
        rows.iter()
            .any(|r| r["votes"].as_array().unwrap().len() == 5)
    );
    assert!(!err.contains("judged by the defaults alone"), "{err}");

    let onset = common::labels()
        .flights
        .iter()
        .find(|f| f.file == "motor_failure_crash_01.tlog")
        .map(|f| f.faults[0].start_boot_ms as f64 / 1000.0)
        .unwrap();
    let (lines, err) = radd_json(
        &[
            "check",
            &sitl("motor_failure_crash_01.tlog"),
            "--profile",
            path_str(path),
            "--format",
            "jsonl",
        ],
        1,
    );
    let raised: Vec<f64> = alerts(&lines)
        .iter()
        .filter(|a| a["state"] == "raised")
        .map(|a| a["start"].as_f64().unwrap())
        .collect();
    assert!(
        raised.iter().any(|&t| t >= onset && t <= onset + 10.0),
        "onset {onset} s, alerts raised at {raised:?}; {err}"
    );
    assert!(
        raised.iter().all(|&t| t >= onset - 1.0),
        "a false alarm before the fault at {onset} s: {raised:?}"
    );
}

#[test]
fn a_quad_profile_on_a_hexa_is_set_aside_in_one_line() {
    let (path, _) = quad_profile();
    let out = crate::radd()
        .args([
            "check",
            "fixtures/sitl-frames/f_hexa_normal_01.tlog",
            "--format",
            "jsonl",
            "--profile",
        ])
        .arg(path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // Whether the defaults alert on this hexa is theirs to say; judged it must be.
    assert!(matches!(out.status.code(), Some(0 | 1)), "{err}");
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let said: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("judged by the defaults alone"))
        .collect();
    assert_eq!(said.len(), 1, "{err}");
    assert!(
        said[0].starts_with("radd: profile ")
            && said[0].contains("quad.json learnt on ")
            && said[0].contains("4 motors")
            && said[0].contains("this vehicle is ")
            && said[0].contains("6 motors"),
        "{}",
        said[0]
    );
    // Once set aside, the rows carry no votes and no profile rule.
    let rows = rows(&lines);
    assert!(rows.len() > 100);
    let after: Vec<_> = rows.iter().skip(5).collect();
    assert!(
        after
            .iter()
            .all(|r| r["votes"].as_array().unwrap().is_empty())
    );
    assert!(after.iter().all(|r| {
        r["violations"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| !v["rule"].as_str().unwrap().starts_with("profile."))
    }));
}

#[test]
fn one_flight_makes_a_profile() {
    let path = scratch().join("one.json");
    let out = learn(&[&sitl("normal_06.tlog")], &[], &path);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("of 1 flight of"), "{err}");
    assert!(!err.contains("the defaults raise"), "{err}");
    // At 1 row/s, the rows its thresholds were set on, the flight it learnt from is quiet.
    let (lines, err) = radd_json(
        &[
            "check",
            &sitl("normal_06.tlog"),
            "--profile",
            path_str(&path),
            "--rate",
            "1",
            "--format",
            "jsonl",
        ],
        0,
    );
    assert!(
        alerts(&lines).is_empty(),
        "its own flight alerts at 1 row/s: {err}"
    );
    // Read at 5 rows/s, its model votes once a second, on the second that ends with a
    // 0.2-s row, which is near but not the same as the one-second row it learnt: in the
    // mission's sharpest turn it flags three seconds running, one alert and no more.
    let out = crate::radd()
        .args([
            "check",
            &sitl("normal_06.tlog"),
            "--profile",
            path_str(&path),
        ])
        .args(["--format", "jsonl"])
        .output()
        .unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let raised = alerts(&lines)
        .into_iter()
        .filter(|a| a["state"] == "raised")
        .count();
    assert!(raised <= 1, "{raised} alerts on its own flight");
    let voted = rows(&lines)
        .iter()
        .filter(|r| !r["votes"].as_array().unwrap().is_empty())
        .count();
    assert!(voted > 500, "{voted} rows with votes");
}

/// A profile adds to the defaults: the real quad's worn pack, which the defaults alert in
/// every flight, would alert again however often it is learnt as normal, so `radd learn`
/// says so, with the alerts, and still writes the profile.
#[test]
fn learn_names_what_the_defaults_alert_on_a_flight_given_as_normal() {
    let path = scratch().join("real.json");
    let out = learn(&["fixtures/real/dronekit-copter-flight.tlog"], &[], &path);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(path.exists());
    let said: Vec<&str> = err
        .lines()
        .skip_while(|l| !l.contains("the defaults raise"))
        .collect();
    assert!(
        said.first().is_some_and(|l| l
            .contains("dronekit-copter-flight.tlog: the defaults raise 5 alerts on this flight")
            && l.contains("--rules")),
        "{err}"
    );
    let battery = said
        .iter()
        .filter(|l| l.starts_with("radd:   at ") && l.contains("V/cell"))
        .count();
    assert_eq!(
        battery, 3,
        "the first three alerts, each naming the pack: {err}"
    );
    assert!(said.contains(&"radd:   and 2 more"), "{err}");
    // Its 1313 stretches of damaged bytes are said as `check` says them: the first of
    // each kind, then a count.
    assert!(err.contains("1312 more problems like"), "{err}");
    assert!(err.lines().count() < 15, "{err}");
}

/// With no flight held back, the thresholds are set on rows a fit never saw: a profile of
/// normal_01 alone keeps two other missions quiet. With thresholds set on its own
/// training rows it raised three alerts on each.
#[test]
fn a_one_flight_profile_sets_its_thresholds_on_rows_it_was_not_fitted_on() {
    let path = scratch().join("normal_01.json");
    let out = learn(&[&sitl("normal_01.tlog")], &[], &path);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let from = v["model"]["thresholds_from"].as_str().unwrap();
    assert!(from.contains("block"), "{from}");
    for other in ["normal_08.tlog", "normal_19.tlog"] {
        let (lines, err) = radd_json(
            &[
                "check",
                &sitl(other),
                "--profile",
                path_str(&path),
                "--format",
                "jsonl",
            ],
            0,
        );
        assert!(alerts(&lines).is_empty(), "{other}: {err}");
    }
}

#[test]
fn flights_of_two_vehicles_make_no_profile() {
    let path = scratch().join("mixed.json");
    let out = learn(
        &[
            &sitl("normal_06.tlog"),
            "fixtures/sitl-frames/f_hexa_normal_01.tlog",
        ],
        &[],
        &path,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("normal_06.tlog") && err.contains("f_hexa_normal_01.tlog"),
        "{err}"
    );
    assert!(!path.exists());
}

#[test]
fn a_broken_profile_or_another_version_is_an_error_naming_the_file() {
    let (good, _) = quad_profile();
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(good).unwrap()).unwrap();
    let mut v2 = good.clone();
    v2["version"] = 2.into();
    let mut no_model = good.clone();
    no_model.as_object_mut().unwrap().remove("model");
    for (name, text, says) in [
        ("garbage.json", "this is not json".to_string(), "bad JSON"),
        ("v2.json", v2.to_string(), "version 2"),
        ("nomodel.json", no_model.to_string(), "model"),
        (
            "model.json",
            r#"{"format": "radd-ensemble", "version": 2}"#.to_string(),
            "not a radd profile",
        ),
    ] {
        let path = scratch().join(name);
        std::fs::write(&path, text).unwrap();
        let out = crate::radd()
            .args(["check", &sitl("normal_05.tlog"), "--profile"])
            .arg(&path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(path_str(&path)) && err.contains(says),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(out.stdout.is_empty());
    }
}

#[test]
fn a_profile_and_a_model_together_are_a_usage_error() {
    for sub in ["check", "eval"] {
        let target = if sub == "eval" {
            "fixtures/manifest.toml".to_string()
        } else {
            sitl("normal_05.tlog")
        };
        let out = crate::radd()
            .args([
                sub,
                &target,
                "--profile",
                "p.json",
                "--model",
                "crates/radd-core/src/judge/ensemble/default_model.json",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{sub}: {err}");
        assert!(
            err.contains("--profile") && err.contains("--model"),
            "{err}"
        );
    }
}

#[test]
fn score_needs_a_model_or_a_profile() {
    let out = crate::radd()
        .args(["score", &sitl("normal_05.tlog")])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--model") && err.contains("--profile"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
    let (path, _) = quad_profile();
    let out = crate::radd()
        .args(["score", &sitl("normal_05.tlog"), "--profile"])
        .arg(path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // 1: some row was anomalous by the ensemble; either way every row is scored.
    assert!(matches!(out.status.code(), Some(0 | 1)), "{err}");
    assert!(
        err.contains("of 174 rows anomalous by the ensemble"),
        "{err}"
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 174);
}

#[test]
fn without_a_model_check_judges_by_rules_and_its_table_says_no_votes() {
    let (lines, _) = radd_json(&["check", &sitl("normal_05.tlog"), "--format", "jsonl"], 0);
    let rows = rows(&lines);
    assert!(
        rows.iter()
            .all(|r| r["votes"].as_array().unwrap().is_empty()
                && r["not_scored"].as_str().unwrap().starts_with("no ensemble"))
    );
    let out = crate::radd()
        .args(["check", &sitl("normal_05.tlog")])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(!table.is_empty());
    assert!(!table.contains("not scored: no ensemble"), "{table}");
    assert!(!table.contains("votes"), "{table}");
}

#[test]
fn watch_takes_the_profile_from_its_config_and_refuses_it_beside_a_model() {
    let (path, _) = quad_profile();
    let dir = tempfile::tempdir().unwrap();
    // Relative to the config file, as its other paths.
    std::fs::copy(path, dir.path().join("quad.json")).unwrap();
    let cfg = dir.path().join("watch.toml");
    std::fs::write(&cfg, "profile = \"quad.json\"\n").unwrap();
    let out = crate::radd()
        .args([
            "watch",
            "fixtures/sitl-frames/f_hexa_normal_01.tlog",
            "--config",
        ])
        .arg(&cfg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{err}");
    assert_eq!(
        err.lines()
            .filter(|l| l.contains("quad.json learnt on")
                && l.ends_with("judged by the defaults alone"))
            .count(),
        1,
        "{err}"
    );

    std::fs::write(&cfg, "model = \"m.json\"\n").unwrap();
    let out = crate::radd()
        .args(["watch", &sitl("normal_05.tlog"), "--profile"])
        .arg(dir.path().join("quad.json"))
        .arg("--config")
        .arg(&cfg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("a model and a profile"), "{err}");
}

/// The rows `radd check` judged (alerts or not).
fn judged_rows(args: &[&str]) -> Vec<serde_json::Value> {
    let out = crate::radd().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{stderr}");
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let rows: Vec<serde_json::Value> = rows(&lines).into_iter().cloned().collect();
    assert!(rows.len() > 10, "{stderr}");
    rows
}

/// The steps between the rows judged, in seconds.
fn row_steps(rows: &[serde_json::Value]) -> Vec<f64> {
    rows.windows(2)
        .map(|w| {
            ((w[1]["t"].as_f64().unwrap() - w[0]["t"].as_f64().unwrap()) * 100.0).round() / 100.0
        })
        .collect()
}

/// The shortest time between two rows whose ensemble votes differ from the row before.
fn shortest_between_new_votes(rows: &[serde_json::Value]) -> f64 {
    let changes: Vec<f64> = rows
        .windows(2)
        .filter(|w| w[1]["votes"] != w[0]["votes"] && !w[1]["votes"].as_array().unwrap().is_empty())
        .map(|w| w[1]["t"].as_f64().unwrap())
        .collect();
    assert!(changes.len() > 10, "{} new votes", changes.len());
    changes
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_profile_is_read_at_five_rows_a_second_and_judges_at_its_own_pace_below_six_flights() {
    let normal = sitl("normal_05.tlog");
    let check = ["check", normal.as_str(), "--format", "jsonl"];
    // The defaults: five rows a second.
    assert!(row_steps(&judged_rows(&check)).iter().all(|s| *s == 0.2));
    // Learnt from one flight at two rows a second: read at five, but its thresholds
    // were set on the rows it was fitted on, so its model votes once per half second
    // and the rows between carry that vote.
    let profile = scratch().join("two-a-second.json");
    let learn_at_two = |logs: &[&str], out: &Path| {
        let o = learn(logs, &["--rate", "2"], out);
        assert!(o.status.success(), "{o:?}");
    };
    learn_at_two(&[&sitl("normal_01.tlog")], &profile);
    let with = [&check[..], &["--profile", path_str(&profile)]].concat();
    let rows = judged_rows(&with);
    assert!(row_steps(&rows).iter().all(|s| *s == 0.2));
    assert!(shortest_between_new_votes(&rows) >= 0.5 - 1e-6);
    // --rate sets the rows.
    let told = [&with[..], &["--rate", "4"]].concat();
    assert!(row_steps(&judged_rows(&told)).iter().all(|s| *s == 0.25));
    // A profile written before the rate was kept was learnt at one row a second: it
    // votes once a second.
    let text = std::fs::read_to_string(&profile).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let provenance = value["model"]["provenance"].as_object_mut().unwrap();
    assert!(provenance.remove("rows_per_second").is_some());
    let old = scratch().join("before-rates.json");
    std::fs::write(&old, value.to_string()).unwrap();
    let with_old = [&check[..], &["--profile", path_str(&old)]].concat();
    let rows = judged_rows(&with_old);
    assert!(row_steps(&rows).iter().all(|s| *s == 0.2));
    assert!(shortest_between_new_votes(&rows) >= 1.0 - 1e-6);
    // From six flights, two are held back to set the thresholds: it votes every row.
    let six = scratch().join("six.json");
    let logs = [
        "normal_01.tlog",
        "normal_02.tlog",
        "normal_03.tlog",
        "normal_04.tlog",
        "normal_06.tlog",
        "normal_07.tlog",
    ]
    .map(sitl);
    learn_at_two(&logs.each_ref().map(String::as_str), &six);
    let with_six = [&check[..], &["--profile", path_str(&six)]].concat();
    let rows = judged_rows(&with_six);
    assert!(row_steps(&rows).iter().all(|s| *s == 0.2));
    assert!(shortest_between_new_votes(&rows) < 0.25);
}
