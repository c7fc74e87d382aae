//! What `radd check` says on stderr about the vehicle and its armed state: one line naming
//! a vehicle that is not a multirotor (the ArduSub logs), with no ensemble vote on its
//! rows, and the evidence the armed state came from when it was not an ARM record or a
//! HEARTBEAT.

use crate::radd;

/// `check` with the built-in model given: what stands aside for a submarine is a model.
fn check(path: &str) -> (Vec<serde_json::Value>, String) {
    let out = radd()
        .args(["check", path, "--format", "jsonl", "--model"])
        .arg(crate::common::builtin_model())
        .output()
        .unwrap();
    assert!(out.status.code().is_some_and(|c| c < 2), "{path}: {out:?}");
    let rows = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (rows, String::from_utf8(out.stderr).unwrap())
}

#[test]
fn ardusub_logs_are_named_once_and_get_no_multirotor_rules_or_model() {
    for path in [
        "fixtures/real/ardusub-small.tlog",
        "fixtures/real/ardusub-small.BIN",
        "fixtures/real/ardusub-reboots.tlog",
        "fixtures/real/rust-mavlink-sub.tlog",
    ] {
        let (rows, stderr) = check(path);
        let named: Vec<&str> = stderr
            .lines()
            .filter(|l| l.contains("(submarine)"))
            .collect();
        assert_eq!(named.len(), 1, "{path}: {stderr}");
        assert!(
            named[0].contains("the multirotor rules and the model do not apply"),
            "{path}: {}",
            named[0]
        );
        let judged: Vec<&serde_json::Value> = rows.iter().filter(|r| r["type"] == "row").collect();
        assert!(!judged.is_empty(), "{path}");
        // From the row the vehicle is known on, no model votes.
        let known = judged
            .iter()
            .position(|r| {
                r["not_scored"]
                    .as_str()
                    .is_some_and(|s| s.contains("submarine"))
            })
            .unwrap_or_else(|| panic!("{path}: the model never stands aside"));
        for r in &judged[known..] {
            assert_eq!(r["votes"], serde_json::json!([]), "{path}: {r}");
        }
        assert!(known <= 2, "{path}: known from row {known}");
        // No alert storm: the multirotor rules and the GPS rules do not judge a sub.
        let raised: Vec<&serde_json::Value> = rows
            .iter()
            .filter(|r| r["type"] == "alert" && r["kind"] == "window" && r["state"] == "raised")
            .collect();
        assert!(raised.len() <= 1, "{path}: {raised:?}");
        for r in &rows {
            for v in r["violations"].as_array().into_iter().flatten() {
                let rule = v["rule"].as_str().unwrap_or_default();
                assert!(
                    !rule.starts_with("multirotor.") && !rule.starts_with("domain.gps"),
                    "{path}: {rule} judged a submarine"
                );
            }
        }
    }
}

#[test]
fn a_bin_without_arm_records_says_where_its_armed_state_came_from() {
    let (_, stderr) = check("fixtures/real/ardusub-small.BIN");
    assert!(
        stderr
            .lines()
            .any(|l| l.contains("armed state from") && l.contains("a disarm")),
        "{stderr}"
    );
    // A tlog's armed state is the HEARTBEAT's: nothing to say.
    let (_, stderr) = check("fixtures/sitl/normal_01.tlog");
    assert!(!stderr.contains("armed state from"), "{stderr}");
}
