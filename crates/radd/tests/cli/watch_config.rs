//! `radd watch` settings: a TOML file under the flags, its errors, and what needs a link.
//! These run on a recorded file (watch reads files too, e.g. one still being written with
//! `--follow`), so no network is involved.

use crate::common;
use common::root;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const FAULT_FLIGHT: &str = "fixtures/sitl/motor_failure_crash_01.tlog";

fn watch(args: &[&str]) -> Output {
    crate::radd()
        .arg("watch")
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

fn states(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap();
            v["state"].as_str().unwrap().to_string()
        })
        .collect()
}

#[test]
fn the_config_file_sets_what_the_flags_do_not() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("watch.toml");
    // Relative paths are the config file's neighbours.
    std::fs::write(
        &cfg,
        "alerts_log = \"from-config.jsonl\"\non_alert_timeout = 2\nreconnect_for = \"forever\"\n",
    )
    .unwrap();
    let out = watch(&[FAULT_FLIGHT, "--config", cfg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    assert_eq!(
        states(&dir.path().join("from-config.jsonl")),
        ["raised", "escalated", "cleared"]
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.starts_with("ALERT raised at 1:18.4"), "{stdout}");

    // A flag wins over the file: the log goes where the flag says, not to the file's.
    let flag_log = dir.path().join("from-flag.jsonl");
    let out = watch(&[
        FAULT_FLIGHT,
        "--config",
        cfg.to_str().unwrap(),
        "--alerts-log",
        flag_log.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(states(&flag_log), ["raised", "escalated", "cleared"]);
    assert_eq!(
        states(&dir.path().join("from-config.jsonl")).len(),
        3,
        "appended to only by the first run"
    );

    // Judging settings come from the file too: a window no flight can fill raises nothing
    // (on a flight whose alert waits for the window: the sagging pack, where no rule
    // alerts at once).
    let sag = "fixtures/sitl-frames/f_quad4s_battery_sag_01.tlog";
    assert_eq!(watch(&[sag]).status.code(), Some(1));
    std::fs::write(&cfg, "window = 10000\nthreshold = 1.0\n").unwrap();
    let out = watch(&[sag, "--config", cfg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
}

#[test]
fn config_errors_name_the_file_the_line_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("watch.toml");
    std::fs::write(&cfg, "sysid = 1\non_alrt = \"true\"\n").unwrap();
    let out = watch(&[FAULT_FLIGHT, "--config", cfg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("watch.toml"), "{err}");
    assert!(err.contains("line 2"), "{err}");
    assert!(err.contains("on_alrt"), "{err}");

    std::fs::write(&cfg, "reconnect_for = \"sometimes\"\n").unwrap();
    let err = String::from_utf8(watch(&[FAULT_FLIGHT, "--config", cfg.to_str().unwrap()]).stderr)
        .unwrap();
    assert!(
        err.contains("reconnect_for") && err.contains("forever"),
        "{err}"
    );

    let missing = dir.path().join("nope.toml");
    let err =
        String::from_utf8(watch(&[FAULT_FLIGHT, "--config", missing.to_str().unwrap()]).stderr)
            .unwrap();
    assert!(err.contains("nope.toml"), "{err}");
}

#[test]
fn statustext_needs_a_link_and_a_bad_timeout_is_refused() {
    let out = watch(&[FAULT_FLIGHT, "--notify", "statustext"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("needs a live link"), "{err}");

    let out = watch(&[
        FAULT_FLIGHT,
        "--on-alert",
        "true",
        "--on-alert-timeout",
        "0",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8(out.stderr)
            .unwrap()
            .contains("--on-alert-timeout")
    );
}

#[test]
fn ctrl_c_stops_a_daemon_waiting_for_its_vehicle() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut child = crate::radd()
        .args(["watch", &format!("tcpin:127.0.0.1:{port}")])
        .args(["--reconnect-for", "forever", "--notify", "statustext"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Listening once the port is taken.
    let start = Instant::now();
    while std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
        assert!(start.elapsed() < Duration::from_secs(10), "never listened");
        std::thread::sleep(Duration::from_millis(20));
    }
    let asked = Instant::now();
    assert!(
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            // No vehicle ever came: no rows, which `check` and `watch` call an error.
            assert_eq!(status.code(), Some(2));
            break;
        }
        assert!(
            asked.elapsed() < Duration::from_secs(3),
            "still running 3 s after Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}
