//! TUI speed and memory with an hour of flight at 10 Hz (36 000 rows) loaded.
//!
//! The hour is the crash fixture flight repeated back to back (its vehicle clock keeps
//! increasing across the joins, as across a reboot), read at 10 rows a second through the
//! same tlog reader and pipeline `radd view` uses. Decisions are hand-made in the shape the
//! engine gives (five votes per row, violations on the fault rows), so rows weigh what
//! they will weigh with the engine; one open benchmark and the memory figure use the real
//! engine (built-in rules and model) instead.
//!
//! Targets: one 200×60 frame ≤ 5 ms (with the plot pane shown too); opening such a log ready to scroll < 1 s;
//! resident memory < 150 MB. Run: `cargo bench --bench tui`.
// A measurement harness: a missing fixture or a failed setup should stop it loudly.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../radd-core/benches/common/mod.rs"]
mod common;

use std::io::Read;
use std::time::Instant;

use criterion::{BatchSize, Criterion, criterion_group};
use radd_core::judge::matrix::{Cell, Decision, Judged, Pace, Violation, Vote};
use radd_core::judge::window::WindowConfig;
use radd_core::source::tlog::TlogReader;
use radd_core::stream::{Item, RowStream};
use radd_core::telemetry::{AssemblerConfig, Field, Row};
use radd_tui::{App, Mode, Options, Theme};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

use common::peak_rss_kib;

const HOUR_ROWS: usize = 36_000;
const RATE_HZ: f64 = 10.0;

/// The fixture's bytes, `left` more times after the first.
struct Repeat {
    data: &'static [u8],
    pos: usize,
    left: usize,
}

impl Read for Repeat {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.pos == self.data.len() {
            if self.left == 0 {
                return Ok(0);
            }
            self.left -= 1;
            self.pos = 0;
        }
        let n = buf.len().min(self.data.len() - self.pos);
        buf[..n].copy_from_slice(&self.data[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

fn fixture() -> &'static [u8] {
    let path = common::at("fixtures/sitl/motor_failure_crash_01.tlog");
    Box::leak(std::fs::read(&path).expect("fixture").into_boxed_slice())
}

fn hour_stream(data: &'static [u8]) -> RowStream {
    // The flight is ~113 s: 32 copies make an hour.
    let reader = TlogReader::new(
        "hour".into(),
        Repeat {
            data,
            pos: 0,
            left: 32,
        },
        None,
    );
    RowStream::new(
        Box::new(reader),
        AssemblerConfig {
            rate_hz: RATE_HZ,
            ..AssemblerConfig::default()
        },
    )
}

/// A decision in the engine's shape: every row scored by five models and checked against
/// 40 rules; rows with a hard climb or high throttle break a rule, some of them also
/// out-vote the ensemble.
fn judge(row: Row) -> Judged {
    let throttle = row.get(Field::Throttle).unwrap_or(0.0);
    let climb = row.get(Field::Climb).unwrap_or(0.0);
    let broken = throttle > 85.0 || climb < -3.0;
    let ens = climb < -3.0;
    let violations = if broken {
        vec![Violation {
            rule: "R-thr-hi".into(),
            subject: "throttle".into(),
            value: throttle,
            bound: 85.0,
            distance: throttle - 85.0,
            severity: radd_core::judge::severity::Severity::Warning,
            text: format!("throttle {throttle:.0} % above 85 % while ON MISSION"),
            at_once: false,
            learnt: false,
        }]
    } else {
        Vec::new()
    };
    let votes = ["kmeans", "lof", "ocsvm", "dbscan", "optics"]
        .iter()
        .enumerate()
        .map(|(i, m)| Vote {
            model: (*m).into(),
            score: i as f64,
            threshold: 2.5,
            anomalous: ens && i < 3,
        })
        .collect();
    Judged {
        decision: Decision {
            cell: Cell::of(broken, ens, true),
            violations,
            rules_checked: 40,
            rules_not_checked: 4,
            votes,
            ensemble_anomalous: ens,
            not_scored: None,
            most_unusual: None,
            pace: Pace::EveryRow,
        },
        row,
    }
}

fn options() -> Options {
    Options {
        mode: Mode::Review,
        source: "hour.tlog".into(),
        window: WindowConfig::new(5, 0.6, 0.0).expect("window"),
        theme: Theme::builtin("dark").expect("theme"),
        no_color: false,
        history: usize::MAX,
        link: None,
        bell: false,
    }
}

/// Reads the hour through the pipeline, judges and loads every row: `radd view` up to the
/// first frame, minus the terminal.
fn open_hour(data: &'static [u8]) -> App {
    open_hour_with(data, judge)
}

/// The same, judged by radd's engine with its built-in rules and model.
fn open_hour_engine(data: &'static [u8]) -> App {
    let mut engine = radd_core::judge::engine::Judge::with(
        radd_core::judge::rules::RuleSet::builtin(),
        Some(radd_core::judge::ensemble::Model::builtin()),
    );
    open_hour_with(data, move |row| engine.judge(row))
}

fn open_hour_with(data: &'static [u8], mut judge: impl FnMut(Row) -> Judged) -> App {
    let mut app = App::new(options());
    for item in hour_stream(data) {
        if let Item::Row(r) = item {
            app.push_row(judge(*r));
            if app.len() == HOUR_ROWS {
                break;
            }
        }
    }
    app.refresh();
    app
}

fn key(c: char) -> KeyEvent {
    KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE)
}

fn bench(c: &mut Criterion) {
    let data = fixture();
    let mut app = open_hour(data);
    assert_eq!(app.len(), HOUR_ROWS, "an hour of rows");
    app.select(app.len() as u64 / 2);

    let mut term = Terminal::new(TestBackend::new(200, 60)).expect("terminal");
    c.bench_function("tui/draw_200x60_frame_hour_loaded", |b| {
        b.iter(|| {
            // Move one row each frame, as scrolling does, so every frame really changes.
            app.key(key('j'));
            term.draw(|f| radd_tui::render(f, &mut app)).expect("draw");
        });
    });
    // The plot pane over the same hour: the signals of ±60 s at 10 Hz (1 200 rows per
    // series) picked and drawn on every frame.
    app.key(key('s'));
    c.bench_function("tui/draw_200x60_frame_plot_pane_hour_loaded", |b| {
        b.iter(|| {
            app.key(key('j'));
            term.draw(|f| radd_tui::render(f, &mut app)).expect("draw");
        });
    });
    app.key(key('s'));
    c.bench_function("tui/threshold_step_recompute_alerts_hour", |b| {
        let mut up = true;
        b.iter(|| {
            app.key(key(if up { ']' } else { '[' }));
            up = !up;
        });
    });

    let mut g = c.benchmark_group("tui/open");
    g.sample_size(10);
    g.bench_function("hour_tlog_10hz_to_scrollable_app", |b| {
        b.iter(|| open_hour(data));
    });
    g.bench_function("hour_tlog_10hz_judged_by_engine_to_scrollable_app", |b| {
        b.iter(|| open_hour_engine(data));
    });
    let judged: Vec<Judged> = {
        let src = open_hour(data);
        src.seq_range()
            .filter_map(|s| src.row(s).cloned())
            .collect()
    };
    g.bench_function("app_from_36000_judged_rows", |b| {
        b.iter_batched(
            || judged.clone(),
            |rows| {
                let mut a = App::new(options());
                a.extend(rows);
                a.refresh();
                a
            },
            BatchSize::LargeInput,
        );
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    // Memory first, before the benches allocate their copies: one hour loaded, as
    // `radd view` holds it.
    let t0 = Instant::now();
    let app = open_hour_engine(fixture());
    let open_s = t0.elapsed().as_secs_f64();
    let hwm = peak_rss_kib();
    eprintln!(
        "tui: {} rows (1 h at 10 Hz) read, judged by the engine and loaded in {open_s:.3} s ({} anomalous, {} alerts); peak resident memory (VmHWM) {:.1} MB",
        app.len(),
        app.anomalous_rows(),
        app.alerts().len(),
        hwm as f64 / 1024.0
    );
    drop(app);
    benches();
    criterion::Criterion::default()
        .configure_from_args()
        .final_summary();
}
