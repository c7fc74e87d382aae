//! The plot pane drawn headless (ratatui TestBackend) on fault flights judged by the
//! engine as `radd view` judges them (built-in rules, no ensemble): the signals behind
//! the first anomalous row's verdict.

use crate::common;

use radd_core::judge::engine::{EngineConfig, judge_file};
use radd_core::judge::window::{WindowConfig, default_rows_at, default_window};
use radd_core::telemetry::DEFAULT_RATE_HZ;
use radd_tui::theme::Theme;
use radd_tui::{App, Mode, Options};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

fn app_for(file: &str, no_color: bool) -> App {
    let rows = judge_file(
        &common::fixtures().join(file),
        &EngineConfig::default(),
        DEFAULT_RATE_HZ,
        |_| {},
    )
    .unwrap();
    let mut app = App::new(Options {
        mode: Mode::Review,
        source: file.into(),
        window: WindowConfig {
            length: default_rows_at(DEFAULT_RATE_HZ),
            ..default_window()
        },
        theme: Theme::builtin("dark").unwrap(),
        no_color,
        history: usize::MAX,
        link: None,
        bell: false,
    });
    app.extend(rows);
    app.push(radd_tui::Feed::End("done".into()));
    app
}

fn key(app: &mut App, c: char) {
    app.key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
}

fn draw(app: &mut App, w: u16, h: u16) -> Buffer {
    let mut term = Terminal::new(TestBackend::new(w, h)).unwrap();
    term.draw(|f| radd_tui::render(f, app)).unwrap();
    term.backend().buffer().clone()
}

fn text(buf: &Buffer) -> String {
    let a = buf.area;
    (a.y..a.bottom())
        .map(|y| {
            let line: String = (a.x..a.right()).map(|x| buf[(x, y)].symbol()).collect();
            line.trim_end().to_string()
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The first anomalous row selected (`e` from the top) and the plot shown (`s`).
fn at_first_anomaly(app: &mut App) {
    key(app, 'g');
    key(app, 'e');
    let j = app.selected_row().unwrap();
    assert!(j.decision.anomalous(), "e lands on an anomalous row");
    key(app, 's');
    assert!(app.plot_view().shown);
}

fn title(app: &App) -> String {
    let (s, k) = app.plot_signals().unwrap();
    s.plots[k].title.clone()
}

/// The crash flight at its first anomalous row, cycled (`c`) to the motor outputs.
fn crash_on_motors() -> App {
    let mut app = app_for("sitl/motor_failure_crash_01.tlog", false);
    at_first_anomaly(&mut app);
    for _ in 0..12 {
        if title(&app) == "motor outputs" {
            break;
        }
        key(&mut app, 'c');
    }
    assert_eq!(title(&app), "motor outputs");
    app
}

#[test]
fn crash_motor_outputs_80x24() {
    let mut app = crash_on_motors();
    let t = text(&draw(&mut app, 80, 24));
    insta::assert_snapshot!("plot_crash_motors_80x24", t);
    assert!(t.contains("motor outputs (us)"), "{t}");
    assert!(t.contains("servo1") && t.contains("servo4"), "legend:\n{t}");
    assert!(t.contains('┃'), "the cursor under the selected row:\n{t}");
    assert!(t.contains('!'), "the alert marked in the band row:\n{t}");
    assert!(
        t.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)),
        "braille:\n{t}"
    );
}

#[test]
fn crash_motor_outputs_160x48() {
    let mut app = crash_on_motors();
    let t = text(&draw(&mut app, 160, 48));
    insta::assert_snapshot!("plot_crash_motors_160x48", t);
    assert!(t.contains("servo1") && t.contains("servo4"), "{t}");
}

fn baro() -> App {
    let mut app = app_for("sitl/baro_failure_01.tlog", false);
    at_first_anomaly(&mut app);
    assert_eq!(
        title(&app),
        "altitude vs target and estimate",
        "a barometer rule's first plot is the altitude against its estimate"
    );
    app
}

#[test]
fn baro_failure_altitude_80x24() {
    let mut app = baro();
    let t = text(&draw(&mut app, 80, 24));
    insta::assert_snapshot!("plot_baro_altitude_80x24", t);
    assert!(
        t.contains("relative_alt") && t.contains("ahrs2_above_home"),
        "{t}"
    );
}

#[test]
fn baro_failure_altitude_160x48() {
    let mut app = baro();
    let t = text(&draw(&mut app, 160, 48));
    insta::assert_snapshot!("plot_baro_altitude_160x48", t);
    // The next plot is the barometer's health flag with the rule's bound.
    key(&mut app, 'c');
    let t = text(&draw(&mut app, 160, 48));
    assert!(t.contains("baro healthy") && t.contains("bound"), "{t}");
}

#[test]
fn zoom_and_a_field_by_name() {
    let mut app = crash_on_motors();
    key(&mut app, 'z');
    assert_eq!(app.plot_view().half_width, 30.0);
    let (s, _) = app.plot_signals().unwrap();
    assert_eq!(s.to - s.from, 60.0);
    key(&mut app, 'Z');
    key(&mut app, 'Z');
    assert_eq!(app.plot_view().half_width, 120.0);
    key(&mut app, ':');
    for c in "plot climb".chars() {
        key(&mut app, c);
    }
    app.key(KeyEvent::new(KeyCode::Enter, KeyModifiers::NONE));
    assert_eq!(title(&app), "climb");
    let t = text(&draw(&mut app, 80, 24));
    assert!(t.contains("picked 1/1: climb (m/s)"), "{t}");
    key(&mut app, 's');
    let t = text(&draw(&mut app, 80, 24));
    assert!(!t.contains("climb (m/s)"), "s hides the plot:\n{t}");
}

#[test]
fn without_colour_each_series_has_its_own_marker() {
    let mut app = app_for("sitl/motor_failure_crash_01.tlog", true);
    at_first_anomaly(&mut app);
    while title(&app) != "motor outputs" {
        key(&mut app, 'c');
    }
    let buf = draw(&mut app, 120, 40);
    let t = text(&buf);
    assert!(
        t.contains("⣿ servo1") && t.contains("• servo2") && t.contains("█ servo3"),
        "{t}"
    );
    for y in 0..buf.area.height {
        for x in 0..buf.area.width {
            assert_eq!(
                buf[(x, y)].fg,
                ratatui::style::Color::Reset,
                "fg at {x},{y}"
            );
        }
    }
}
