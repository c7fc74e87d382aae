//! `radd train` and `radd score` through the real binary.

use crate::common;
use std::process::Command;

fn radd() -> Command {
    crate::radd()
}

fn fixture(name: &str) -> String {
    common::fixtures()
        .join("sitl")
        .join(name)
        .display()
        .to_string()
}

#[test]
fn train_then_score_with_the_model_file() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("m.json");
    let out = radd()
        .args([
            "train",
            &fixture("normal_01.tlog"),
            &fixture("normal_02.tlog"),
            &fixture("normal_03.tlog"),
        ])
        .args(["--features", "paper", "-o"])
        .arg(&model)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("of 2 flights") && err.contains("of 1 held-back flight;"),
        "{err}"
    );
    let text = std::fs::read_to_string(&model).unwrap();
    assert!(text.contains("\"command\":") && text.contains("normal_03.tlog"));

    let out = radd()
        .args(["score", &fixture("actuator_degraded_01.tlog"), "--model"])
        .arg(&model)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 160);
    let first = &lines[0];
    assert_eq!(first["phase"], "INITIALISATION");
    assert!(
        first["explain"]
            .as_str()
            .unwrap()
            .starts_with("not scored: INITIALISATION")
    );
    let judged = lines
        .iter()
        .find(|l| {
            l["verdict"]["votes"]
                .as_array()
                .is_some_and(|v| v.len() == 5)
        })
        .unwrap();
    assert!(judged["verdict"]["votes"][3]["model"] == "LOF");

    let broken = dir.path().join("broken.json");
    std::fs::write(&broken, &text[..100]).unwrap();
    let out = radd()
        .args(["score", &fixture("normal_01.tlog"), "--model"])
        .arg(&broken)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.json: not a radd model: bad JSON at line 1"),
        "{err}"
    );
}

#[test]
fn score_with_the_built_in_model_flags_the_degraded_actuator() {
    let out = radd()
        .args(["score", &fixture("actuator_degraded_01.tlog"), "--model"])
        .arg(common::builtin_model())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "an anomaly was flagged");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("rows anomalous by the ensemble"), "{err}");
}

/// `radd train … --weights …` on two short flights; the model file's vote weights.
fn train_with_weights(weights: &[&str]) -> (std::process::Output, Option<serde_json::Value>) {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("m.json");
    let out = radd()
        .args([
            "train",
            &fixture("normal_01.tlog"),
            &fixture("normal_02.tlog"),
        ])
        .args(["--features", "paper", "--holdout", "0", "-o"])
        .arg(&model)
        .args(weights)
        .output()
        .unwrap();
    let vote = std::fs::read_to_string(&model)
        .ok()
        .map(|t| serde_json::from_str::<serde_json::Value>(&t).unwrap()["vote"].clone());
    (out, vote)
}

#[test]
fn weights_are_five_numbers_with_commas_or_spaces() {
    for form in [
        &["--weights", "1,1,1,2,0.5"][..],
        &["--weights", "1", "1", "1", "2", "0.5"],
    ] {
        let (out, vote) = train_with_weights(form);
        assert!(
            out.status.success(),
            "{form:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let w = &vote.unwrap()["weights"];
        assert_eq!(
            (
                w["k-means"].as_f64(),
                w["LOF"].as_f64(),
                w["OCSVM"].as_f64()
            ),
            (Some(1.0), Some(2.0), Some(0.5)),
            "{form:?}: {w}"
        );
    }
}

#[test]
fn wrong_weights_are_a_usage_error_not_a_panic() {
    for (form, says) in [
        (
            &["--weights", "1,1,1"][..],
            "--weights takes five numbers (k-means, DBSCAN, OPTICS, LOF, OCSVM), not 3",
        ),
        (
            &[
                "--weights",
                "1",
                "2",
                "3",
                "4",
                "5",
                "--weights",
                "1,1,1,1,1",
            ],
            "cannot be used multiple times",
        ),
        (&["--weights", "1,x,1,1,1"], "invalid value 'x'"),
    ] {
        let (out, vote) = train_with_weights(form);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{form:?}: {err}");
        assert!(err.contains(says), "{form:?}: {err}");
        assert!(
            err.starts_with("error: ") && !err.contains("panicked"),
            "{err}"
        );
        assert!(vote.is_none(), "no model written");
    }
}
