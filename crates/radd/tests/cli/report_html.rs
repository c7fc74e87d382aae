//! `radd report` on the fault fixture flights: the HTML page parsed as a browser's parser
//! would (html5ever, through scraper), one section per alert that `radd check` reports,
//! and in each the plots and series that the core's signal selection picks for that
//! alert's rows.

use std::path::{Path, PathBuf};

use radd_core::judge::engine::{EngineConfig, judge_file};
use radd_core::judge::matrix::Judged;
use radd_core::judge::signals::{self, Group, PlotId, Why};
use radd_core::telemetry::DEFAULT_RATE_HZ;
use scraper::{ElementRef, Html, Selector};

use crate::{common, radd};

/// Every fault flight of `fixtures/sitl` and `fixtures/sitl-frames`.
fn fault_flights() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in ["sitl", "sitl-frames"] {
        let mut here: Vec<PathBuf> = std::fs::read_dir(common::fixtures().join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                let name = p.file_name().unwrap().to_string_lossy();
                p.extension().is_some_and(|e| e == "tlog") && !name.contains("normal")
            })
            .collect();
        here.sort();
        out.extend(here);
    }
    assert!(out.len() >= 10, "{out:?}");
    out
}

fn sel(s: &str) -> Selector {
    Selector::parse(s).unwrap()
}

/// How many alerts `radd check` reports for the flight (each once: cleared or open).
fn check_alerts(log: &Path) -> usize {
    crate::support::check_alert_records(log, &[])
        .iter()
        .filter(|v| v["state"] == "cleared" || v["state"] == "open")
        .count()
}

/// The (plot id, series names) the core picks for an alert from `from` to `to`, as its
/// section should show them.
fn expected_plots(rows: &[Judged], from: f64, to: f64) -> Vec<(String, Vec<String>)> {
    let idx = |t0: f64, t1: f64| {
        rows.partition_point(|j| j.row.t < t0)..rows.partition_point(|j| j.row.t <= t1)
    };
    let all = signals::for_span(rows, idx(from, to), None);
    let mut picks: Vec<_> = all
        .iter()
        .filter(|p| p.why != Why::Context)
        .cloned()
        .collect();
    if picks.is_empty() {
        picks = all
            .into_iter()
            .filter(|p| matches!(p.id, PlotId::Group(Group::Attitude | Group::Altitude)))
            .collect();
    }
    picks.truncate(4);
    let span = (from - 30.0, to + 30.0);
    let s = signals::between(rows, idx(span.0, span.1), from, span, &picks, []);
    s.plots
        .iter()
        .map(|p| {
            (
                p.id.name().to_string(),
                p.series
                    .iter()
                    .map(|x| x.signal.name().to_string())
                    .collect(),
            )
        })
        .collect()
}

fn attr(e: &ElementRef, name: &str) -> String {
    e.value().attr(name).unwrap_or_default().to_string()
}

#[test]
fn a_report_of_each_fault_flight_has_a_section_per_alert_plotting_its_signals() {
    let dir = tempfile::tempdir().unwrap();
    let mut sections_seen = 0;
    for log in fault_flights() {
        let name = log.file_stem().unwrap().to_string_lossy().to_string();
        let out_path = dir.path().join(format!("{name}.html"));
        let run = radd()
            .arg("report")
            .arg(&log)
            .arg("-o")
            .arg(&out_path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        let code = run.status.code().unwrap();
        assert!(code == 0 || code == 1, "{name}: exit {code}: {stderr}");
        let text = std::fs::read_to_string(&out_path).unwrap();
        let page = Html::parse_document(&text);
        assert!(
            page.errors.is_empty(),
            "{name}: HTML parse errors {:?}",
            page.errors
        );
        assert!(
            page.select(&sel("script, link, img, iframe, object, [src]"))
                .next()
                .is_none()
                && page
                    .select(&sel("[href]"))
                    .all(|a| attr(&a, "href").starts_with('#')),
            "{name}: the page needs no script and loads nothing"
        );
        assert!(
            page.select(&sel("#overview svg polyline")).next().is_some(),
            "{name}: the whole-flight plot has a line"
        );
        let sections: Vec<ElementRef> = page.select(&sel("section.alert")).collect();
        let alerts = check_alerts(&log);
        assert_eq!(
            sections.len(),
            alerts,
            "{name}: one section per alert of `radd check`"
        );
        assert_eq!(
            code == 1,
            alerts > 0,
            "{name}: exit 1 when an alert was raised"
        );
        let rows = judge_file(&log, &EngineConfig::default(), DEFAULT_RATE_HZ, |_| {}).unwrap();
        for s in &sections {
            let from: f64 = attr(s, "data-onset").parse().unwrap();
            let to: f64 = attr(s, "data-end").parse().unwrap();
            let want = expected_plots(&rows, from, to);
            assert!(
                !want.is_empty(),
                "{name}: alert at {from} has signals to show"
            );
            let figures: Vec<ElementRef> = s.select(&sel("figure.plot")).collect();
            let got: Vec<(String, Vec<String>)> = figures
                .iter()
                .map(|f| {
                    let series = attr(f, "data-series");
                    (
                        attr(f, "data-plot"),
                        series.split_whitespace().map(String::from).collect(),
                    )
                })
                .collect();
            assert_eq!(got, want, "{name}: alert at {from}");
            for (f, (_, series)) in figures.iter().zip(&want) {
                let svg = f.select(&sel("svg")).next().expect("an svg per plot");
                let labels: Vec<String> = svg
                    .select(&sel("text"))
                    .map(|t| t.text().collect::<String>().trim().to_string())
                    .collect();
                for name in series {
                    assert!(
                        labels.iter().any(|l| l == name),
                        "{name}: the legend names {name}: {labels:?}"
                    );
                }
                let lines = svg.select(&sel("polyline")).count();
                assert!(lines >= series.len(), "{name}: a line per series");
            }
            sections_seen += 1;
        }
    }
    assert!(sections_seen >= 5, "{sections_seen} alert sections in all");
}

#[test]
fn the_crash_report_shows_the_motors_the_attitude_and_the_autopilots_messages() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("crash.html");
    let log = common::fixtures().join("sitl/motor_failure_crash_01.tlog");
    let run = radd()
        .arg("report")
        .arg(&log)
        .arg("-o")
        .arg(&out_path)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    let page = Html::parse_document(&std::fs::read_to_string(&out_path).unwrap());
    let first = page.select(&sel("section.alert")).next().expect("an alert");
    let plots: Vec<String> = first
        .select(&sel("figure.plot"))
        .map(|f| attr(&f, "data-plot"))
        .collect();
    assert!(
        plots.contains(&"motors".to_string()) && plots.contains(&"attitude".to_string()),
        "{plots:?}"
    );
    let texts: Vec<String> = first
        .select(&sel("ul.texts li"))
        .map(|li| li.text().collect())
        .collect();
    assert!(
        texts
            .iter()
            .any(|t| t.contains("1:43.5 INFO: Disarming motors")),
        "the autopilot's messages of the time are listed: {texts:?}"
    );
    let summary: String = page
        .select(&sel("#summary"))
        .next()
        .unwrap()
        .text()
        .collect();
    assert!(
        summary.contains("ON MISSION") && summary.contains("1 "),
        "{summary}"
    );
}

#[test]
fn an_unreadable_log_is_exit_2_naming_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("garbage.tlog");
    std::fs::write(&bad, b"not a flight log at all").unwrap();
    let out_path = dir.path().join("r.html");
    for log in [bad, dir.path().join("missing.tlog")] {
        let run = radd()
            .arg("report")
            .arg(&log)
            .arg("-o")
            .arg(&out_path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{stderr}");
        let file = log.file_name().unwrap().to_string_lossy().to_string();
        assert!(stderr.contains(&file), "{stderr}");
        assert!(!out_path.exists());
    }
}

#[test]
#[ignore = "needs chromium"]
fn a_headless_browser_reads_every_section_and_plot_of_the_report() {
    if !common::require(common::Tool::Chromium) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("baro.html");
    let log = common::fixtures().join("sitl/baro_failure_01.tlog");
    let run = radd()
        .arg("report")
        .arg(&log)
        .arg("-o")
        .arg(&out_path)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    let profile = dir.path().join("chromium-profile");
    // `timeout`: a browser that hangs ends the test instead of holding it.
    let dump = std::process::Command::new("timeout")
        .arg("120")
        .arg("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", out_path.display()))
        .output()
        .unwrap();
    assert!(
        dump.status.success(),
        "{}",
        String::from_utf8_lossy(&dump.stderr)
    );
    let browser = Html::parse_document(&String::from_utf8_lossy(&dump.stdout));
    let ours = Html::parse_document(&std::fs::read_to_string(&out_path).unwrap());
    for what in [
        "section.alert",
        "figure.plot",
        "figure.plot svg",
        "svg polyline",
        "svg text",
    ] {
        let (b, o) = (
            browser.select(&sel(what)).count(),
            ours.select(&sel(what)).count(),
        );
        assert!(o > 0, "{what}");
        assert_eq!(b, o, "the browser's DOM has every {what}");
    }
}
