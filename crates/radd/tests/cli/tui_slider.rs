//! The screen's slider and `radd check --threshold` agree at every step: a flight loaded
//! as `radd view` loads it (the same stream, judge and feed), its threshold moved by
//! the slider's keys over every step of the slider, shows the number of alerts `check` raises
//! on that flight with that threshold — the silence alert of a vehicle that went quiet
//! included.

use std::path::Path;

use radd_core::StopToken;
use radd_core::judge::engine::{EngineConfig, Judge};
use radd_core::judge::window::{WindowConfig, default_rows_at, default_window};
use radd_core::source::OpenOptions;
use radd_core::stream::RowStream;
use radd_core::telemetry::AssemblerConfig;
use radd_tui::app::{THRESHOLD_STEPS, step_of_threshold, threshold_at_step};
use radd_tui::keymap::Action;
use radd_tui::{App, Mode, Options, Theme};

use crate::common;
use crate::support::{check_alert_records, generate, path_str};

/// The flight on the screen, as `radd view FLIGHT [--model MODEL]` has it once loaded.
fn viewed(flight: &Path, model: Option<&Path>) -> App {
    let judge = Judge::new(&EngineConfig {
        rules: Vec::new(),
        model: model.map(Path::to_path_buf),
        profile: None,
        window: default_window(),
    })
    .unwrap();
    // As `radd view` reads it: at the judge's rate, the window counted in its rows.
    let stream = RowStream::open(
        path_str(flight),
        &OpenOptions::default(),
        AssemblerConfig {
            rate_hz: judge.rows_per_second(),
            ..AssemblerConfig::default()
        },
    )
    .unwrap();
    let window = WindowConfig {
        length: default_rows_at(stream.rows_per_second()),
        ..default_window()
    };
    let feed = radd_tui::judge_source(stream, StopToken::new(), judge);
    let mut app = App::new(Options {
        mode: Mode::Review,
        source: path_str(flight).into(),
        window,
        theme: Theme::builtin("dark").unwrap(),
        no_color: true,
        history: usize::MAX,
        link: None,
        bell: false,
    });
    for f in feed {
        app.push(f);
    }
    app.refresh();
    app
}

/// Alerts `radd check FLIGHT --threshold T` raises.
fn check_alerts(flight: &Path, model: Option<&Path>, threshold: &str) -> usize {
    let model = model.map(|m| m.to_string_lossy().into_owned());
    let mut args = vec!["--threshold", threshold];
    if let Some(m) = &model {
        args.extend(["--model", m.as_str()]);
    }
    check_alert_records(flight, &args)
        .iter()
        .filter(|l| l["state"] == "raised")
        .count()
}

/// Down from the default to the lowest step, then up to the highest: every step is
/// reached by the keys, most of them from both sides.
fn slider_agrees_with_check(flight: &Path, model: Option<&Path>) {
    let want: Vec<usize> = (0..=THRESHOLD_STEPS)
        .map(|k| match k {
            0 => 0,
            k => check_alerts(flight, model, &format!("{:.2}", threshold_at_step(k))),
        })
        .collect();
    let mut app = viewed(flight, model);
    let name = flight.file_name().unwrap().to_string_lossy().into_owned();
    let seen = |app: &App| {
        let t = app.window().threshold;
        let k = step_of_threshold(t) as usize;
        let text = format!("{t:.2}");
        assert_eq!(
            t,
            text.parse::<f64>().unwrap(),
            "{name}: {t} is off the grid"
        );
        assert_eq!(
            app.alerts().len(),
            want[k],
            "{name}: the screen at {text} and `check --threshold {text}`"
        );
        k
    };
    assert_eq!(seen(&app), 12, "the default, 0.60");
    while seen(&app) > 1 {
        app.act(Action::LowerThreshold);
    }
    while seen(&app) < THRESHOLD_STEPS as usize {
        app.act(Action::RaiseThreshold);
    }
    assert!(
        want.iter().any(|&n| n > 0),
        "{name}: some step raises an alert: {want:?}"
    );
}

#[test]
fn every_slider_step_counts_the_alerts_check_raises_on_the_crash() {
    let model = common::builtin_model();
    slider_agrees_with_check(
        &common::fixtures().join("sitl/motor_failure_crash_01.tlog"),
        Some(&model),
    );
}

#[test]
fn every_slider_step_counts_the_alerts_check_raises_in_strong_wind() {
    slider_agrees_with_check(
        &common::fixtures().join("sitl/wind_strong_01.tlog"),
        Some(&common::builtin_model()),
    );
}

#[test]
#[ignore = "needs pymavlink"]
fn every_slider_step_counts_the_silence_of_a_vehicle_gone_quiet() {
    let dir = tempfile::tempdir().unwrap();
    // normal_01 with the vehicle's frames gone from 60 to 100 s: a telemetry loss.
    let Some(log) = generate(dir.path(), "silent.tlog", "silent-vehicle", &[]) else {
        return;
    };
    slider_agrees_with_check(&log, Some(&common::builtin_model()));
}

/// What `radd check` says of each alert (as it ended): severity and summary.
fn check_summaries(flight: &Path) -> Vec<(String, Vec<String>)> {
    check_alert_records(flight, &[])
        .iter()
        .filter(|l| l["state"] == "cleared" || l["state"] == "open")
        .map(|l| {
            let summary = l["summary"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap().to_string())
                .collect();
            (l["severity"].as_str().unwrap().to_string(), summary)
        })
        .collect()
}

#[test]
fn the_screen_tells_each_alert_in_the_words_and_severity_check_does() {
    for flight in [
        "sitl/motor_failure_crash_01.tlog",
        "sitl/baro_failure_01.tlog",
    ] {
        let path = common::fixtures().join(flight);
        let app = viewed(&path, None);
        let screen: Vec<(String, Vec<String>)> = app
            .alerts()
            .iter()
            .map(|a| (a.alert.severity.name().to_string(), a.alert.summary.clone()))
            .collect();
        let check = check_summaries(&path);
        assert!(!check.is_empty(), "{flight} alerts");
        assert_eq!(screen, check, "{flight}");
    }
}

#[test]
fn the_plot_pane_shows_the_features_the_models_voted_on_when_radd_view_has_a_model() {
    use radd_core::judge::signals::Why;
    let flight = common::fixtures().join("sitl/motor_failure_crash_01.tlog");
    let model = common::builtin_model();
    for (with_model, wanted) in [(Some(model.as_path()), true), (None, false)] {
        let mut app = viewed(&flight, with_model);
        let seq = app
            .seq_range()
            .find(|&s| app.row(s).is_some_and(|j| j.decision.ensemble_anomalous));
        let Some(seq) = seq else {
            assert!(!wanted, "the built-in model flags the crash");
            continue;
        };
        app.select(seq);
        let (signals, _) = app.plot_signals().expect("plots of the row");
        let votes = signals.plots.iter().filter(|p| p.why == Why::Vote).count();
        assert_eq!(
            votes > 0,
            wanted,
            "{:?}",
            signals.plots.iter().map(|p| &p.title).collect::<Vec<_>>()
        );
    }
}
