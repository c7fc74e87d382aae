//! The TUI drawn headless (ratatui TestBackend) from real fixture rows.
//!
//! The engine that judges rows is not part of these tests: decisions are assigned to rows
//! by hand, as LAYOUT INPUTS (what the screen must show for a row of each outcome), not as
//! claims about the flights. The rows themselves — times, phases, values, STATUSTEXT — are
//! the real flights read through the same pipeline every command uses.

use crate::common;

use radd_core::judge::matrix::{Cell, Decision, Judged, MostUnusual, Pace, Violation, Vote};
use radd_core::judge::severity::Severity;
use radd_core::judge::window::WindowConfig;
use radd_core::telemetry::{Field, Phase, Row, TextEvent};
use radd_tui::theme::{self, Theme};
use radd_tui::{App, Mode, Options};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::style::Color;

const MODELS: [&str; 5] = ["kmeans", "lof", "ocsvm", "dbscan", "optics"];

fn votes(anomalous: usize) -> Vec<Vote> {
    MODELS
        .iter()
        .enumerate()
        .map(|(i, m)| Vote {
            model: (*m).into(),
            score: 0.5 + i as f64 * 0.25 + if i < anomalous { 2.0 } else { 0.0 },
            threshold: 1.75 + i as f64 * 0.25,
            anomalous: i < anomalous,
        })
        .collect()
}

fn violation(row: &Row, field: Field, bound: f64, rule: &str) -> Violation {
    let value = row.get(field).unwrap_or(f64::NAN);
    Violation {
        rule: rule.into(),
        subject: field.name().into(),
        value,
        bound,
        distance: (value - bound).abs(),
        severity: Severity::Warning,
        text: format!(
            "{} {value:.2} beyond {bound:.2} while {}",
            field.name(),
            row.phase.name()
        ),
        at_once: false,
        learnt: false,
    }
}

/// A hand-made decision of the given cell for a real row (layout input).
fn decide(row: Row, cell: Cell) -> Judged {
    let (violations, nvotes) = match cell {
        Cell::Normal | Cell::NotJudged => (vec![], 0),
        Cell::RuleBroken => (vec![violation(&row, Field::Throttle, 31.0, "R-thr-lo")], 1),
        Cell::EnsembleAnomaly => (vec![], 3),
        Cell::Both => (
            vec![
                violation(&row, Field::Throttle, 31.0, "R-thr-lo"),
                violation(&row, Field::Climb, -1.1, "R-climb-lo"),
            ],
            4,
        ),
    };
    let judged = cell != Cell::NotJudged;
    Judged {
        decision: Decision {
            cell,
            violations,
            rules_checked: if judged { 12 } else { 0 },
            rules_not_checked: if judged { 1 } else { 13 },
            votes: if judged { votes(nvotes) } else { vec![] },
            ensemble_anomalous: matches!(cell, Cell::EnsembleAnomaly | Cell::Both),
            not_scored: (!judged).then(|| "roll is missing".into()),
            most_unusual: matches!(cell, Cell::EnsembleAnomaly | Cell::Both).then_some(
                MostUnusual {
                    feature: "roll_error",
                    sigma: 11.2,
                },
            ),
            pace: Pace::EveryRow,
        },
        row,
    }
}

/// The crash flight with hand-assigned outcomes: quiet before the motor fails (boot
/// 78.4 s), rule breaks, then both, then ensemble-only, and the last rows not judged.
fn crash_flight() -> Vec<Judged> {
    let rows = common::rows_of(&common::fixtures().join("sitl/motor_failure_crash_01.tlog"));
    assert!(rows.len() > 100, "{} rows", rows.len());
    rows.into_iter()
        .map(|r| {
            let cell = match r.t as u64 {
                79..=81 => Cell::RuleBroken,
                82..=84 => Cell::Both,
                85..=86 => Cell::EnsembleAnomaly,
                110.. => Cell::NotJudged,
                _ => Cell::Normal,
            };
            decide(r, cell)
        })
        .collect()
}

fn options(theme: Theme, no_color: bool) -> Options {
    Options {
        mode: Mode::Review,
        source: "motor_failure_crash_01.tlog".into(),
        window: WindowConfig::new(5, 0.6, 0.0).unwrap(),
        theme,
        no_color,
        history: usize::MAX,
        link: None,
        bell: false,
    }
}

fn app_with(rows: Vec<Judged>, theme: Theme, no_color: bool) -> App {
    let mut app = App::new(options(theme, no_color));
    app.extend(rows);
    app.push(radd_tui::Feed::End("done".into()));
    app
}

fn dark() -> Theme {
    Theme::builtin("dark").unwrap()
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

fn line(buf: &Buffer, y: u16) -> String {
    (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect()
}

/// Column (in cells) where `needle` starts on line `y`.
fn find_x(buf: &Buffer, y: u16, needle: &str) -> Option<u16> {
    let cells: Vec<&str> = (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect();
    let n: Vec<String> = needle.chars().map(String::from).collect();
    (0..cells.len().saturating_sub(n.len()))
        .find(|&i| n.iter().enumerate().all(|(k, c)| cells[i + k] == c))
        .map(|i| i as u16)
}

/// The table line of the row at time `t` (rows are found by their printed time).
fn row_line(buf: &Buffer, t: f64) -> Option<u16> {
    let stamp = format!(" {} ", radd_tui::format::fmt_t(t));
    (3..buf.area.height).find(|&y| {
        let head: String = line(buf, y).chars().take(12).collect();
        head.contains(&stamp)
    })
}

fn select_time(app: &mut App, t: f64) {
    let seq = app
        .seq_range()
        .find(|&s| app.row(s).is_some_and(|j| j.row.t == t))
        .expect("row at t");
    app.select(seq);
}

#[test]
fn layout_80x24() {
    let mut app = app_with(crash_flight(), dark(), false);
    select_time(&mut app, 82.0);
    let buf = draw(&mut app, 80, 24);
    let t = text(&buf);
    insta::assert_snapshot!("layout_80x24", t);
    // What the snapshot must show, independent of its exact layout:
    assert!(t.contains("radd view"), "{t}");
    assert!(t.contains("R-thr-lo"), "broken rule listed:\n{t}");
    assert!(t.contains("▶"), "selection marker");
    assert!(t.contains("threshold") && t.contains("0.60"), "slider");
    assert!(t.contains("▲"), "alert tick on the timeline");
}

#[test]
fn layout_160x48() {
    let mut app = app_with(crash_flight(), dark(), false);
    select_time(&mut app, 82.0);
    let buf = draw(&mut app, 160, 48);
    let t = text(&buf);
    insta::assert_snapshot!("layout_160x48", t);
    for m in MODELS {
        assert!(t.contains(m), "all five votes at 160 columns: {m}\n{t}");
    }
    assert!(t.contains("R-climb-lo") && t.contains("R-thr-lo"), "{t}");
    assert!(t.contains("events"), "events column at 160 columns");
}

#[test]
fn help_overlay_80x24() {
    let mut app = app_with(crash_flight(), dark(), false);
    app.key(KeyEvent::new(KeyCode::Char('?'), KeyModifiers::NONE));
    let t = text(&draw(&mut app, 80, 24));
    insta::assert_snapshot!("help_80x24", t);
    assert!(t.contains("radd keys") && t.contains("next / previous anomalous row"));
}

/// One real row of each phase (from a normal flight that has all but MANUAL; a copy of
/// an ON MISSION row is re-tagged MANUAL by hand) and one row of each outcome.
fn colour_rows() -> Vec<Judged> {
    let rows = common::rows_of(&common::fixtures().join("sitl/normal_01.tlog"));
    let mut picked: Vec<Row> = Vec::new();
    for p in Phase::ALL {
        if let Some(r) = rows.iter().find(|r| r.phase == p) {
            picked.push(r.clone());
        }
    }
    let mut manual = rows
        .iter()
        .rfind(|r| r.phase == Phase::OnMission)
        .expect("on mission row")
        .clone();
    manual.phase = Phase::Manual;
    manual.t += 0.5;
    picked.push(manual);
    picked.sort_by(|a, b| a.t.total_cmp(&b.t));
    assert_eq!(picked.len(), 6, "every phase present");
    let cells = [
        Cell::Normal,
        Cell::RuleBroken,
        Cell::EnsembleAnomaly,
        Cell::Both,
        Cell::NotJudged,
        Cell::RuleBroken,
    ];
    picked
        .into_iter()
        .zip(cells)
        .map(|(r, c)| decide(r, c))
        .collect()
}

#[test]
fn every_theme_colours_rows_by_outcome_and_phase() {
    for (name, _) in theme::BUILTIN {
        let th = Theme::builtin(name).unwrap();
        let rows = colour_rows();
        let expect: Vec<(f64, Phase, Cell)> = rows
            .iter()
            .map(|j| (j.row.t, j.row.phase, j.decision.cell))
            .collect();
        let mut app = app_with(rows, th.clone(), false);
        let buf = draw(&mut app, 160, 48);
        let mut seen_cells = std::collections::HashSet::new();
        let mut seen_phases = std::collections::HashSet::new();
        for (t, phase, cell) in expect {
            let y = row_line(&buf, t).unwrap_or_else(|| panic!("{name}: row {t} on screen"));
            let dec = format!(
                "{} {}",
                radd_tui::format::symbol(cell),
                radd_tui::format::label(cell)
            );
            let x = find_x(&buf, y, &dec).unwrap_or_else(|| panic!("{name}: {dec:?} on line {y}"));
            assert_eq!(
                buf[(x, y)].fg,
                th.outcome_color(cell),
                "{name}: decision of a {cell:?} row"
            );
            // The row's figures carry the outcome colour too.
            let tx = find_x(&buf, y, &radd_tui::format::fmt_t(t)).unwrap();
            assert_eq!(
                buf[(tx, y)].fg,
                th.outcome_color(cell),
                "{name}: time of {cell:?}"
            );
            let px = find_x(&buf, y, radd_tui::format::phase_short(phase))
                .unwrap_or_else(|| panic!("{name}: phase {phase:?} on line {y}"));
            assert_eq!(
                buf[(px, y)].bg,
                th.phase_color(phase),
                "{name}: phase band of a {phase:?} row"
            );
            seen_cells.insert(cell);
            seen_phases.insert(phase);
        }
        assert_eq!(seen_cells.len(), 5, "{name}: every outcome read");
        assert_eq!(seen_phases.len(), 6, "{name}: every phase read");
        // The timeline is a phase band too.
        let tl = buf.area.height - 3;
        let band: std::collections::HashSet<Color> =
            (0..buf.area.width).map(|x| buf[(x, tl)].bg).collect();
        assert!(
            band.len() >= 5,
            "{name}: timeline shows the phases in colour: {band:?}"
        );
    }
}

#[test]
fn no_color_uses_no_colour_and_keeps_outcomes_apart_by_symbol() {
    let rows = colour_rows();
    let expect: Vec<(f64, Cell)> = rows.iter().map(|j| (j.row.t, j.decision.cell)).collect();
    let mut app = app_with(rows, dark(), true);
    let buf = draw(&mut app, 160, 48);
    for y in 0..buf.area.height {
        for x in 0..buf.area.width {
            let c = &buf[(x, y)];
            assert_eq!(c.fg, Color::Reset, "fg at {x},{y}");
            assert_eq!(c.bg, Color::Reset, "bg at {x},{y}");
        }
    }
    let mut symbols = std::collections::HashSet::new();
    for (t, cell) in expect {
        let y = row_line(&buf, t).expect("row on screen");
        assert!(
            line(&buf, y).contains(&format!(
                "{} {}",
                radd_tui::format::symbol(cell),
                radd_tui::format::label(cell)
            )),
            "{cell:?}"
        );
        symbols.insert(radd_tui::format::symbol(cell));
    }
    assert_eq!(symbols.len(), 5, "five outcomes, five symbols");
}

#[test]
fn statustext_with_escape_sequences_is_drawn_harmlessly() {
    let mut rows = crash_flight();
    // Straight into the row, as if some input path had forgotten to sanitise it.
    let evil = "\x1b[2J\x1b]0;x\x07EVIL\x1b[31m red\u{9b}1m\r\n";
    let t = rows[60].row.t;
    rows[60].row.events.push(TextEvent {
        t,
        severity: 2,
        text: evil.into(),
    });
    rows[60].row.mode = Some("AU\x1bTO".into());
    let mut app = app_with(rows, dark(), false);
    select_time(&mut app, t);
    for (w, h) in [(80, 24), (160, 48)] {
        let buf = draw(&mut app, w, h);
        for y in 0..h {
            for x in 0..w {
                let s = buf[(x, y)].symbol();
                assert!(
                    !s.chars().any(char::is_control),
                    "control character drawn at {x},{y}: {s:?}"
                );
            }
        }
        let all = text(&buf);
        assert!(
            all.contains("xEVIL[31m red"),
            "the printable text remains:\n{all}"
        );
    }
}

#[test]
fn the_slider_moves_and_alerts_follow() {
    let mut app = app_with(crash_flight(), dark(), false);
    app.refresh();
    let before = app.alerts().len();
    assert_eq!(before, 1, "rows 79..=86 anomalous raise one alert");
    let t0 = text(&draw(&mut app, 80, 24));
    assert!(t0.contains("0.60") && t0.contains("→ 1 alert "), "{t0}");
    for _ in 0..8 {
        app.key(KeyEvent::new(KeyCode::Char(']'), KeyModifiers::NONE));
    }
    let t1 = text(&draw(&mut app, 80, 24));
    assert!(t1.contains("1.00"), "{t1}");
    assert_eq!(
        app.alerts().len(),
        1,
        "8 anomalous rows in a row fill a window of 5"
    );
    for _ in 0..4 {
        app.key(KeyEvent::new(KeyCode::Char('>'), KeyModifiers::NONE));
    }
    let t2 = text(&draw(&mut app, 80, 24));
    assert!(
        t2.contains("window 9 rows") && t2.contains("→ 0 alerts"),
        "{t2}"
    );
}

#[test]
fn live_view_bounded_history_reconnect_and_freeze() {
    let rows = common::rows_of(&common::fixtures().join("sitl/normal_01.tlog"));
    let mut app = App::new(Options {
        mode: Mode::Live,
        history: 50,
        source: "tcp:127.0.0.1:5760".into(),
        ..options(dark(), false)
    });
    app.push(radd_tui::Feed::Link(radd_tui::Link::Connected(
        "127.0.0.1:5760".into(),
    )));
    let mut rows = rows.into_iter();
    for r in rows.by_ref().take(120) {
        app.push(radd_tui::Feed::Row(Box::new(decide(r, Cell::Normal))));
    }
    let t = text(&draw(&mut app, 80, 24));
    insta::assert_snapshot!("live_80x24", t);
    assert!(
        t.contains("radd tail") && t.contains("● connected 127.0.0.1:5760"),
        "{t}"
    );
    assert!(t.contains("70 older rows dropped"), "{t}");
    assert!(t.contains("following"), "{t}");
    assert!(t.contains("120 rows"), "header counts every row seen: {t}");
    let newest = radd_tui::format::fmt_t(app.row(app.end() - 1).unwrap().row.t);
    let sel = t
        .lines()
        .find(|l| l.starts_with('▶'))
        .expect("selected row");
    assert!(
        sel.contains(&newest),
        "follows the newest row {newest}: {sel}"
    );

    app.push(radd_tui::Feed::Link(radd_tui::Link::Gap(
        "connection reset by peer".into(),
    )));
    let t = text(&draw(&mut app, 80, 24));
    assert!(
        t.contains("◌ reconnecting: connection reset by peer"),
        "{t}"
    );

    app.key(KeyEvent::new(KeyCode::Char('f'), KeyModifiers::NONE));
    for r in rows.by_ref().take(5) {
        app.push(radd_tui::Feed::Row(Box::new(decide(r, Cell::Normal))));
    }
    let t = text(&draw(&mut app, 80, 24));
    assert!(t.contains("FROZEN +5 new"), "{t}");
    assert!(
        t.contains("● connected"),
        "a row after the gap means the link is back: {t}"
    );
    let sel = t
        .lines()
        .find(|l| l.starts_with('▶'))
        .expect("selected row");
    assert!(sel.contains(&newest), "frozen on the row it showed: {sel}");
}

#[test]
fn mouse_wheel_scrolls_and_click_selects() {
    use ratatui::crossterm::event::{MouseButton, MouseEvent, MouseEventKind};
    let mut app = app_with(crash_flight(), dark(), false);
    let m = |kind, column, row| MouseEvent {
        kind,
        column,
        row,
        modifiers: KeyModifiers::NONE,
    };
    draw(&mut app, 80, 24);
    app.mouse(m(MouseEventKind::ScrollDown, 10, 6));
    assert_eq!(app.selected(), 3);
    let buf = draw(&mut app, 80, 24);
    // Table rows start below the header (2 lines) and the column titles (1 line).
    let clicked_line = line(&buf, 3 + 2);
    app.mouse(m(MouseEventKind::Down(MouseButton::Left), 10, 3 + 2));
    let t = radd_tui::format::fmt_t(app.selected_row().unwrap().row.t);
    assert!(clicked_line.contains(&t), "{clicked_line} vs {t}");
}

#[test]
fn a_long_source_path_gives_way_to_the_link_state() {
    let rows = crash_flight();
    let mut app = App::new(Options {
        source: format!(
            "/{}/motor_failure_crash_01.tlog",
            "very/long/path".repeat(8)
        ),
        ..options(dark(), false)
    });
    app.extend(rows);
    app.push(radd_tui::Feed::End("done".into()));
    let t = text(&draw(&mut app, 80, 24));
    let first = t.lines().next().unwrap();
    assert!(
        first.contains("■ end of log") && first.contains("113 rows"),
        "{first}"
    );
    assert!(
        first.contains("…") && first.contains("crash_01.tlog"),
        "{first}"
    );
}

#[test]
fn a_theme_file_is_loaded_by_path_and_cycled_with_t() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.toml");
    let text = theme::BUILTIN[0]
        .1
        .replace("name = \"dark\"", "name = \"mine\"")
        .replace("both = \"203\"", "both = \"#123456\"");
    std::fs::write(&path, text).unwrap();
    let mine = Theme::load(path.to_str().unwrap()).unwrap();
    assert_eq!(mine.name, "mine");
    assert_eq!(mine.outcome_color(Cell::Both), Color::Rgb(0x12, 0x34, 0x56));
    let mut app = app_with(crash_flight(), mine, false);
    assert_eq!(app.theme().name, "mine");
    let mut names = vec![app.theme().name.clone()];
    for _ in 0..theme::BUILTIN.len() {
        app.key(KeyEvent::new(KeyCode::Char('t'), KeyModifiers::NONE));
        names.push(app.theme().name.clone());
    }
    assert_eq!(
        names,
        ["mine", "dark", "light", "high-contrast", "colorblind"]
    );
    let err = Theme::load(dir.path().join("missing.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.toml"), "{err}");
}

fn press(app: &mut App, code: KeyCode) {
    app.key(KeyEvent::new(code, KeyModifiers::NONE));
}

fn typed(app: &mut App, text: &str) {
    for c in text.chars() {
        press(app, KeyCode::Char(c));
    }
    press(app, KeyCode::Enter);
}

/// The crash flight with a row of many broken rules, a STATUSTEXT near it, and an alert.
fn crash_with_many_rules() -> (Vec<Judged>, f64) {
    let mut rows = crash_flight();
    let i = rows
        .iter()
        .position(|j| j.row.t as u64 == 83)
        .expect("row at 83 s");
    let t = rows[i].row.t;
    let extra: Vec<Violation> = [
        (Field::Roll, 0.35, "multirotor.roll-tracking"),
        (Field::Pitch, 0.35, "multirotor.pitch-tracking"),
        (Field::RelativeAlt, 19.0, "domain.altitude-floor"),
        (Field::Groundspeed, 2.0, "R-gs-hi"),
        (Field::VibrationZ, 30.0, "multirotor.vibration"),
        (Field::BatteryVoltage, 14.0, "multirotor.volts-per-cell"),
        (Field::Yaw, 1.0, "R-yaw-lo"),
        (Field::WpDist, 5.0, "R-wp-lo"),
    ]
    .iter()
    .map(|&(f, b, id)| violation(&rows[i].row, f, b, id))
    .collect::<Vec<_>>();
    rows[i].decision.violations.extend(extra);
    let next_t = rows[i + 1].row.t;
    rows[i + 1].row.events.push(TextEvent {
        t: next_t,
        severity: 2,
        text: "Crash: Disarming".into(),
    });
    (rows, t)
}

#[test]
fn describe_view_shows_the_whole_row_at_80x24_and_60x15() {
    let (rows, t) = crash_with_many_rules();
    let rules: Vec<String> = rows
        .iter()
        .find(|j| j.row.t == t)
        .unwrap()
        .decision
        .violations
        .iter()
        .map(|v| v.rule.clone())
        .collect();
    assert_eq!(rules.len(), 10);
    let mut app = app_with(rows, dark(), false);
    select_time(&mut app, t);
    press(&mut app, KeyCode::Enter);
    let first = text(&draw(&mut app, 80, 24));
    insta::assert_snapshot!("describe_80x24", first);
    for (w, h) in [(80, 24), (60, 15)] {
        press(&mut app, KeyCode::Char('g'));
        let mut seen = String::new();
        for _ in 0..100 {
            seen.push_str(&text(&draw(&mut app, w, h)));
            press(&mut app, KeyCode::Char('j'));
        }
        for r in &rules {
            assert!(seen.contains(r.as_str()), "{w}x{h}: {r}\n{seen}");
        }
        for part in [
            "bound 31 %",
            // Angles in degrees, as the table shows them.
            "bound 20°",
            "model votes: 4 of 5 say anomaly",
            "alert 1 of 1 (window, warning)",
            "R-thr-lo ×",
            "CRIT   Crash: Disarming",
            "lines ",
        ] {
            assert!(seen.contains(part), "{w}x{h}: {part}\n{seen}");
        }
    }
    let small = text(&draw(&mut app, 60, 15));
    insta::assert_snapshot!("describe_60x15_scrolled", small);
    press(&mut app, KeyCode::Char('q'));
    assert!(app.overlay().is_none() && !app.should_quit());
}

#[test]
fn the_details_scroll_to_every_broken_rule() {
    let (rows, t) = crash_with_many_rules();
    let mut app = app_with(rows, dark(), false);
    select_time(&mut app, t);
    let t0 = text(&draw(&mut app, 80, 24));
    assert!(t0.contains("} { scroll"), "the pane says it scrolls:\n{t0}");
    assert!(!t0.contains("R-wp-lo"), "{t0}");
    for _ in 0..20 {
        press(&mut app, KeyCode::Char('}'));
    }
    let t1 = text(&draw(&mut app, 80, 24));
    assert!(t1.contains("R-wp-lo"), "scrolled to the last rule:\n{t1}");
    assert!(app.details_scroll() < 20, "held within the text");
    press(&mut app, KeyCode::Char('k'));
    assert_eq!(app.details_scroll(), 0, "a new row starts at the top");
}

#[test]
fn help_scrolls_at_60x15() {
    let mut app = app_with(crash_flight(), dark(), false);
    press(&mut app, KeyCode::Char('?'));
    let t0 = text(&draw(&mut app, 60, 15));
    insta::assert_snapshot!("help_60x15", t0);
    assert!(t0.contains("lines 1–"), "{t0}");
    let mut seen = t0;
    for _ in 0..30 {
        press(&mut app, KeyCode::Char('j'));
        seen.push_str(&text(&draw(&mut app, 60, 15)));
    }
    for e in radd_tui::keymap::KEYMAP {
        assert!(seen.contains(e.help), "{}", e.help);
    }
    press(&mut app, KeyCode::Char('q'));
    assert!(!app.help_shown() && !app.should_quit());
}

#[test]
fn a_filter_shows_in_the_header_and_the_table_keeps_to_it() {
    let mut app = app_with(crash_flight(), dark(), false);
    press(&mut app, KeyCode::Char('o'));
    let t = text(&draw(&mut app, 80, 24));
    insta::assert_snapshot!("filter_80x24", t);
    assert!(t.contains("FILTER anomalous: 8 of 113 rows"), "{t}");
    let table: Vec<&str> = t.lines().skip(3).take(8).collect();
    assert!(
        table
            .iter()
            .all(|l| l.contains("R rule") || l.contains("! both") || l.contains("E ensemble")),
        "{t}"
    );
    typed(&mut app, ":rule climb");
    let t = text(&draw(&mut app, 80, 24));
    assert!(t.contains("FILTER rule climb: 3 of 113 rows"), "{t}");
    press(&mut app, KeyCode::Char('x'));
    let t = text(&draw(&mut app, 80, 24));
    assert!(!t.contains("FILTER"), "{t}");
}

#[test]
fn the_problems_view_lists_what_went_wrong_with_times() {
    let rows = common::rows_of(&common::fixtures().join("sitl/normal_01.tlog"));
    let mut app = App::new(options(dark(), false));
    let mut rows = rows.into_iter();
    for r in rows.by_ref().take(30) {
        app.push(radd_tui::Feed::Row(Box::new(decide(r, Cell::Normal))));
    }
    app.push(radd_tui::Feed::Link(radd_tui::Link::Problem(
        "tcp:127.0.0.1:5760: skipped 21 bytes at offset 4096".into(),
    )));
    for r in rows.by_ref().take(30) {
        app.push(radd_tui::Feed::Row(Box::new(decide(r, Cell::Normal))));
    }
    app.push(radd_tui::Feed::Link(radd_tui::Link::Clock(
        "the autopilot rebooted at 61.0 s: rows of boot 2 follow its own clock".into(),
    )));
    app.push(radd_tui::Feed::Link(radd_tui::Link::Gap(
        "connection reset by peer".into(),
    )));
    let t = text(&draw(&mut app, 80, 24));
    let header = t.lines().next().unwrap();
    assert!(header.contains("│ 1 gap │ ⚠ 2 problems (P)"), "{header}");
    app.push(radd_tui::Feed::End("done".into()));
    press(&mut app, KeyCode::Char('P'));
    let t = text(&draw(&mut app, 80, 24));
    insta::assert_snapshot!("problems_80x24", t);
    assert!(t.contains("2 problems · 1 gap"), "{t}");
    for part in [
        "input",
        "skipped 21 bytes",
        "clock",
        "rebooted",
        "link",
        "reset",
    ] {
        assert!(t.contains(part), "{part}\n{t}");
    }
    press(&mut app, KeyCode::Char('q'));
    assert!(app.overlay().is_none() && !app.should_quit());
}

#[test]
fn the_header_counts_in_the_singular_and_keeps_its_problem_count_whole() {
    let rows = crash_flight();
    let mut app = App::new(Options {
        source: format!("tcp:{}127.0.0.1:5760", "very.long.host.name.".repeat(4)),
        mode: Mode::Live,
        history: 1000,
        ..options(dark(), false)
    });
    app.push(radd_tui::Feed::Row(Box::new(rows[0].clone())));
    app.push(radd_tui::Feed::Link(radd_tui::Link::Problem(
        "tcp:127.0.0.1:5760: skipped 21 bytes at offset 4096".into(),
    )));
    app.push(radd_tui::Feed::Link(radd_tui::Link::Gap("reset".into())));
    let t = text(&draw(&mut app, 80, 24));
    let header = t.lines().next().unwrap();
    assert!(
        header.contains("│ 1 row │ 1 gap │ ⚠ 1 problem (P)"),
        "{header}"
    );
}

#[test]
fn clicking_the_timeline_goes_there() {
    use ratatui::crossterm::event::{MouseButton, MouseEvent, MouseEventKind};
    let mut app = app_with(crash_flight(), dark(), false);
    let buf = draw(&mut app, 80, 24);
    let tl = buf.area.height - 3;
    let n = app.len() as u64;
    for x in [0u16, 20, 40, 79] {
        app.mouse(MouseEvent {
            kind: MouseEventKind::Down(MouseButton::Left),
            column: x,
            row: tl,
            modifiers: KeyModifiers::NONE,
        });
        assert_eq!(
            app.selected(),
            (u64::from(x) * n).div_ceil(80).min(n - 1),
            "column {x}"
        );
        // The cursor is drawn where the click was.
        let buf = draw(&mut app, 80, 24);
        assert_eq!(buf[(x, tl)].symbol(), "▼", "column {x}");
    }
}

#[test]
fn the_selected_row_keeps_its_outcome_colour() {
    for (name, _) in theme::BUILTIN {
        let th = Theme::builtin(name).unwrap();
        let rows = colour_rows();
        let expect: Vec<(f64, Cell)> = rows.iter().map(|j| (j.row.t, j.decision.cell)).collect();
        let mut app = app_with(rows, th.clone(), false);
        for (t, cell) in expect {
            select_time(&mut app, t);
            let buf = draw(&mut app, 160, 48);
            let y = row_line(&buf, t).unwrap();
            assert!(line(&buf, y).starts_with('▶'));
            let tx = find_x(&buf, y, &radd_tui::format::fmt_t(t)).unwrap();
            assert_eq!(
                buf[(tx, y)].fg,
                th.outcome_color(cell),
                "{name}: the selected {cell:?} row"
            );
            assert_ne!(
                buf[(tx, y)].bg,
                buf[(tx, y + 1)].bg,
                "{name}: and is marked"
            );
        }
    }
}
