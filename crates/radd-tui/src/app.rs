//! The TUI's state and what every key does to it. Nothing here draws: [`super::ui`] reads
//! this state, tests drive it with synthetic keys.

use std::collections::VecDeque;
use std::sync::Arc;

use ratatui::crossterm::event::{
    KeyCode, KeyEvent, KeyEventKind, KeyModifiers, MouseButton, MouseEvent, MouseEventKind,
};
use ratatui::layout::Rect;

use crate::keymap::{self, Action};
use crate::layout::{self, Screen};

use radd_core::judge::ensemble::Model;
use radd_core::judge::matrix::{Cell, Judged};
use radd_core::judge::signals::{self, DEFAULT_HALF_WIDTH_S, PlotId, Signals};
use radd_core::judge::window::{
    Alert, AlertKind, Change, MAX_WINDOW, Verdict, Window, WindowConfig, alerts_over,
    hysteresis_at, raises_at_once, summarise,
};
use radd_core::source::live::{LinkHandle, LinkStatus};
use radd_core::telemetry::Phase;
use radd_core::telemetry::watchdog::Silence;

use super::theme::{self, Theme};
use crate::feed::{Feed, Link};

/// A recorded log (everything kept, the cursor starts at the top) or a live link (bounded
/// history, the cursor follows the newest row).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Review,
    Live,
}

/// Default number of rows a live view keeps.
pub const DEFAULT_HISTORY: usize = 20_000;
/// Slider steps from 0 to 1: the threshold at step `k` is `k / THRESHOLD_STEPS`.
pub const THRESHOLD_STEPS: u32 = 20;

/// The threshold at slider step `k`, the same number `--threshold` parses from its
/// two-decimal text: a quotient of two integers is rounded once, where `k * 0.05`
/// carries 0.05's own rounding error (12 × 0.05 = 0.6000000000000001, which misses a
/// window share of exactly 0.6).
pub fn threshold_at_step(k: u32) -> f64 {
    f64::from(k.min(THRESHOLD_STEPS)) / f64::from(THRESHOLD_STEPS)
}

/// The slider step nearest to `threshold`.
pub fn step_of_threshold(threshold: f64) -> u32 {
    let k = (threshold * f64::from(THRESHOLD_STEPS)).round();
    if k.is_finite() && k > 0.0 {
        (k as u32).min(THRESHOLD_STEPS)
    } else {
        0
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    pub mode: Mode,
    /// What is being read, as shown in the header.
    pub source: String,
    pub window: WindowConfig,
    pub theme: Theme,
    /// `NO_COLOR` (or a test) asks for no colours; symbols remain.
    pub no_color: bool,
    /// Rows kept before the oldest are dropped (live); `usize::MAX` keeps everything.
    pub history: usize,
    /// The live link under the stream: its wait before the next reconnection attempt is
    /// shown in the header, and `r` asks it to reconnect now. `None` for files.
    pub link: Option<LinkHandle>,
    /// Ring the terminal's bell when a row that arrives raises a new alert (live).
    pub bell: bool,
}

/// What covers the screen, if anything. Keys go to it until it is closed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overlay {
    Help,
    /// Everything about the selected row, full screen.
    Describe,
    /// The input's problems: damage, link errors, reboots, gaps.
    Problems,
}

/// Which rows the table shows.
#[derive(Debug, Clone, PartialEq)]
pub enum Filter {
    Anomalous,
    Phase(Phase),
    /// Rows breaking a rule whose id contains this (lower case).
    Rule(String),
    /// Rows a model whose name contains this (lower case) voted anomalous.
    Model(String),
}

impl Filter {
    pub fn matches(&self, j: &Judged) -> bool {
        match self {
            Filter::Anomalous => j.decision.cell.anomalous(),
            Filter::Phase(p) => j.row.phase == *p,
            Filter::Rule(id) => j
                .decision
                .violations
                .iter()
                .any(|v| v.rule.to_lowercase().contains(id.as_str())),
            Filter::Model(name) => j
                .decision
                .votes
                .iter()
                .any(|v| v.anomalous && v.model.to_lowercase().contains(name.as_str())),
        }
    }

    /// How the header names it.
    pub fn describe(&self) -> String {
        match self {
            Filter::Anomalous => "anomalous".into(),
            Filter::Phase(p) => format!("phase {}", p.name()),
            Filter::Rule(id) => format!("rule {}", radd_core::text::sanitize(id)),
            Filter::Model(m) => format!("model {}", radd_core::text::sanitize(m)),
        }
    }
}

/// What kind of trouble a [`Problem`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProblemKind {
    /// Damaged or unusable input.
    Input,
    /// The link dropped or gave up; data lost in a log.
    Link,
    /// The vehicle fell silent.
    Silence,
    /// The vehicle's clock: a reboot, a jump, a frozen clock.
    Clock,
}

impl ProblemKind {
    pub fn name(self) -> &'static str {
        match self {
            ProblemKind::Input => "input",
            ProblemKind::Link => "link",
            ProblemKind::Silence => "silence",
            ProblemKind::Clock => "clock",
        }
    }
}

/// One line of the problems view.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub kind: ProblemKind,
    /// Vehicle time of the newest row when it was reported (`None` before any row).
    pub after_t: Option<f64>,
    pub text: String,
}

/// Problems the problems view keeps (the header counts all of them).
pub const PROBLEMS_KEPT: usize = 1_000;

/// What the `:` and `/` prompts are typing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prompt {
    Search,
    /// `:1:37` goes to a time; `:anomalous`, `:phase P`, `:rule R`, `:model M` filter.
    Command,
}

impl Prompt {
    pub fn symbol(self) -> char {
        match self {
            Prompt::Search => '/',
            Prompt::Command => ':',
        }
    }
}

/// Shortest and longest stretch of time either side of the selection the plot shows.
pub const PLOT_HALF_WIDTH_S: std::ops::RangeInclusive<f64> = 5.0..=3_840.0;

/// The plot pane: whether it is shown, which of the verdict's plots, and how wide.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotView {
    pub shown: bool,
    /// Which of the selected row's plots, counted from its first (wraps around).
    pub index: usize,
    /// A field or group asked for by name (`:plot F`), instead of the verdict's plots.
    pub pinned: Option<PlotId>,
    /// Seconds either side of the selected row.
    pub half_width: f64,
}

/// What the window needs of a row, kept apart from the row so that recomputing every
/// alert when the slider moves reads a few bytes a row and allocates nothing per row.
#[derive(Debug, Clone)]
struct Flag {
    t: f64,
    phase: Phase,
    cell: Cell,
    /// What the window counts of the row ([`Decision::window_evidence`]).
    ///
    /// [`Decision::window_evidence`]: radd_core::judge::matrix::Decision::window_evidence
    evidence: (bool, Option<bool>),
    /// The row raises its alert without the window ([`raises_at_once`]).
    at_once: bool,
    /// The row's reasons (rule ids, model names) as indices into `App::reason_names`;
    /// empty, and unallocated, for rows that are not anomalous.
    reasons: Box<[u32]>,
}

/// An alert with the rows it spans, as absolute row numbers (see [`App::seq_range`]).
#[derive(Debug, Clone)]
pub struct AlertSpan {
    pub alert: Alert,
    /// The first anomalous row of the window that raised it.
    pub onset: u64,
    /// The row that raised it.
    pub start: u64,
    /// One past its last row.
    pub end: u64,
}

/// What the header says about the input.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkState {
    /// Nothing heard yet.
    Waiting,
    Connected(String),
    /// A live link dropped and is being re-established.
    Reconnecting(String),
    /// Data was lost in a recorded log (skipped bytes).
    Gap(String),
    /// The source ended.
    Ended(String),
}

// Independent switches of the screen (following, alerts stale, quit, the bell): not a
// state machine in disguise.
#[allow(clippy::struct_excessive_bools)]
pub struct App {
    pub mode: Mode,
    source: String,
    rows: VecDeque<Judged>,
    /// The model that votes, for the plot pane's features of a vote ([`Feed::Model`]).
    model: Option<Arc<Model>>,
    flags: VecDeque<Flag>,
    /// Rows dropped from the front of a bounded history; row number = dropped + index.
    dropped: u64,
    history: usize,
    selected: u64,
    /// First row shown in the table.
    top: u64,
    /// Rows the table shows (for PgUp/PgDn, ^d/^u).
    page: usize,
    /// Where the panes are this frame (for scrolling and mouse clicks).
    screen: Screen,
    follow: bool,
    /// While frozen, the view ends at this row number; rows keep arriving behind it.
    frozen_end: Option<u64>,
    window: WindowConfig,
    hysteresis: f64,
    alerts: Vec<AlertSpan>,
    alerts_dirty: bool,
    reason_names: Vec<Box<str>>,
    reason_ids: std::collections::HashMap<Box<str>, u32>,
    anomalous: usize,
    link: LinkState,
    problems: u64,
    last_problem: Option<String>,
    gaps: u64,
    connects: u64,
    query: Option<String>,
    input: Option<(Prompt, String)>,
    status: Option<String>,
    overlay: Option<Overlay>,
    /// First line the overlay shows.
    overlay_scroll: usize,
    /// First line the details pane shows; back to the top when the selection moves.
    details_scroll: usize,
    filter: Option<Filter>,
    /// Row numbers the filter lets through, in order (empty without a filter).
    visible: VecDeque<u64>,
    problem_log: VecDeque<Problem>,
    /// The silence alerts (raised at once, not by the window): the slider does not move
    /// them, so they are kept apart from the window's and added to its count.
    silence: Window,
    silence_alerts: Vec<Alert>,
    bell: bool,
    bell_pending: bool,
    /// Vehicle time of the newest row when the alerts were last worked out: an alert
    /// raised after it was raised by a row that arrived since, not by the slider.
    alerts_known_to: f64,
    themes: Vec<Theme>,
    theme_idx: usize,
    quit: bool,
    link_handle: Option<LinkHandle>,
    /// Whole seconds until the link's next reconnection attempt, while it is down.
    retry_in: Option<u64>,
    /// The vehicle as the stream last described it.
    vehicle: Option<radd_core::vehicle::Vehicle>,
    plot: PlotView,
}

impl App {
    pub fn new(opts: Options) -> App {
        let themes = if opts.no_color {
            vec![Theme::mono()]
        } else {
            let mut v: Vec<Theme> = theme::BUILTIN
                .iter()
                .filter_map(|(n, _)| Theme::builtin(n))
                .collect();
            match v.iter().position(|t| *t == opts.theme) {
                Some(i) => v.rotate_left(i),
                None => v.insert(0, opts.theme),
            }
            v
        };
        App {
            mode: opts.mode,
            source: radd_core::text::sanitize(&opts.source),
            rows: VecDeque::new(),
            model: None,
            flags: VecDeque::new(),
            dropped: 0,
            history: opts.history.max(1),
            selected: 0,
            top: 0,
            page: 10,
            screen: Screen::default(),
            follow: opts.mode == Mode::Live,
            frozen_end: None,
            window: opts.window,
            hysteresis: opts.window.hysteresis,
            alerts: Vec::new(),
            alerts_dirty: false,
            reason_names: Vec::new(),
            reason_ids: std::collections::HashMap::new(),
            anomalous: 0,
            link: LinkState::Waiting,
            problems: 0,
            last_problem: None,
            gaps: 0,
            connects: 0,
            query: None,
            input: None,
            status: None,
            overlay: None,
            overlay_scroll: 0,
            details_scroll: 0,
            filter: None,
            visible: VecDeque::new(),
            problem_log: VecDeque::new(),
            silence: Window::new(opts.window),
            silence_alerts: Vec::new(),
            bell: opts.bell && opts.mode == Mode::Live,
            bell_pending: false,
            alerts_known_to: f64::NEG_INFINITY,
            themes,
            theme_idx: 0,
            quit: false,
            link_handle: opts.link,
            retry_in: None,
            vehicle: None,
            plot: PlotView {
                shown: false,
                index: 0,
                pinned: None,
                half_width: DEFAULT_HALF_WIDTH_S,
            },
        }
    }

    // ---- feeding ----

    /// Takes one message from the reading thread.
    pub fn push(&mut self, feed: Feed) {
        match feed {
            Feed::Row(j) => self.push_row(*j),
            Feed::Link(Link::Connected(peer)) => {
                self.connects += 1;
                self.link = LinkState::Connected(radd_core::text::sanitize(&peer));
            }
            Feed::Link(Link::Gap(reason)) => self.gap(&reason, ProblemKind::Link),
            Feed::Link(Link::Problem(p)) => self.problem(ProblemKind::Input, &p),
            Feed::Link(Link::Clock(p)) => self.problem(ProblemKind::Clock, &p),
            Feed::Link(Link::Lost(p)) => self.problem(ProblemKind::Link, &p),
            Feed::Silence(s, phase) => self.push_silence(&s, phase),
            Feed::End(how) => self.link = LinkState::Ended(radd_core::text::sanitize(&how)),
            Feed::Vehicle(v) => self.vehicle = Some(*v),
            Feed::Model(m) => self.model = Some(m),
        }
    }

    fn gap(&mut self, reason: &str, kind: ProblemKind) {
        self.gaps += 1;
        let reason = radd_core::text::sanitize(reason);
        self.log_problem(kind, reason.clone());
        self.link = match self.mode {
            Mode::Live => LinkState::Reconnecting(reason),
            Mode::Review => LinkState::Gap(reason),
        };
    }

    fn problem(&mut self, kind: ProblemKind, text: &str) {
        self.problems += 1;
        let text = radd_core::text::sanitize(text);
        self.last_problem = Some(text.clone());
        self.log_problem(kind, text);
    }

    fn log_problem(&mut self, kind: ProblemKind, text: String) {
        if self.problem_log.len() >= PROBLEMS_KEPT {
            self.problem_log.pop_front();
        }
        self.problem_log.push_back(Problem {
            kind,
            after_t: self.rows.back().map(|j| j.row.t),
            text,
        });
    }

    /// A silence began or ended: the alert `radd check` raises for it, worked out by the
    /// same window code, and the gap it leaves.
    fn push_silence(&mut self, s: &Silence, phase: Phase) {
        if s.began {
            self.gap(&s.describe(), ProblemKind::Silence);
        }
        match self.silence.silence(s, phase) {
            Some(Change::Raised(a)) => self.silence_alerts.push(a),
            Some(Change::Escalated(now) | Change::Cleared(now)) => {
                match self
                    .silence_alerts
                    .iter_mut()
                    .rfind(|a| a.end.is_none() && a.kind == now.kind)
                {
                    Some(open) => *open = now,
                    None => self.silence_alerts.push(now),
                }
            }
            None => {}
        }
        self.alerts_dirty = true;
    }

    pub fn push_row(&mut self, j: Judged) {
        if self.rows.len() >= self.history {
            if let Some(old) = self.flags.pop_front() {
                self.anomalous -= usize::from(old.cell.anomalous());
            }
            self.rows.pop_front();
            if self.visible.front() == Some(&self.dropped) {
                self.visible.pop_front();
            }
            self.dropped += 1;
        }
        let reasons: Box<[u32]> = if j.decision.cell.anomalous() {
            j.decision
                .reasons()
                .into_iter()
                .map(|r| self.intern(r))
                .collect()
        } else {
            Box::new([])
        };
        let flag = Flag {
            t: j.row.t,
            phase: j.row.phase,
            cell: j.decision.cell,
            evidence: j.decision.window_evidence(),
            at_once: raises_at_once(&j),
            reasons,
        };
        self.anomalous += usize::from(flag.cell.anomalous());
        self.flags.push_back(flag);
        if self.filter.as_ref().is_some_and(|f| f.matches(&j)) {
            self.visible.push_back(self.end());
        }
        self.rows.push_back(j);
        if matches!(self.link, LinkState::Waiting | LinkState::Gap(_)) {
            self.link = LinkState::Connected(self.source.clone());
        }
        if let LinkState::Reconnecting(_) = self.link {
            self.link = LinkState::Connected(self.source.clone());
        }
        if self.follow && self.frozen_end.is_none() {
            self.selected = self.end() - 1;
            self.details_scroll = 0;
        }
        self.clamp();
        self.alerts_dirty = true;
    }

    /// Loads a whole recorded log at once.
    pub fn extend(&mut self, rows: impl IntoIterator<Item = Judged>) {
        for j in rows {
            self.push_row(j);
        }
    }

    /// Recomputes the alerts if rows or the window changed since the last time.
    pub fn refresh(&mut self) {
        if self.alerts_dirty {
            self.recompute_alerts();
        }
    }

    fn intern(&mut self, reason: &str) -> u32 {
        if let Some(&id) = self.reason_ids.get(reason) {
            return id;
        }
        let id = self.reason_names.len() as u32;
        self.reason_names.push(reason.into());
        self.reason_ids.insert(reason.into(), id);
        id
    }

    fn recompute_alerts(&mut self) {
        self.alerts_dirty = false;
        // Every anomalous row's reasons, end to end, borrowed from the interned names:
        // one allocation for the whole log.
        let names: Vec<&str> = self.reason_names.iter().map(|n| &**n).collect();
        let flat: Vec<&str> = self
            .flags
            .iter()
            .flat_map(|f| f.reasons.iter().map(|&i| names[i as usize]))
            .collect();
        let mut offset = 0;
        let mut alerts = alerts_over(
            self.window,
            self.flags.iter().map(|f| {
                let r = &flat[offset..offset + f.reasons.len()];
                offset += f.reasons.len();
                Verdict {
                    t: f.t,
                    phase: f.phase,
                    anomalous: f.evidence.0,
                    paced: f.evidence.1,
                    at_once: f.at_once,
                    reasons: r,
                }
            }),
        );
        // The silence alerts of rows still kept, in onset order with the window's.
        let first_t = self.flags.front().map_or(f64::NEG_INFINITY, |f| f.t);
        self.silence_alerts
            .retain(|a| a.end.is_none_or(|end| end >= first_t));
        alerts.extend(self.silence_alerts.iter().cloned());
        alerts.sort_by(|a, b| a.onset.total_cmp(&b.onset));
        let newest_t = self.flags.back().map_or(f64::NEG_INFINITY, |f| f.t);
        if self.bell && alerts.iter().any(|a| a.start > self.alerts_known_to) {
            self.bell_pending = true;
        }
        // A silence is declared after the last row heard; it rings once, not again on
        // every frame until a row comes.
        let newest_start = alerts.iter().map(|a| a.start).fold(newest_t, f64::max);
        self.alerts_known_to = self.alerts_known_to.max(newest_start);
        let flags = &self.flags;
        let at = |t: f64| self.dropped + flags.partition_point(|f| f.t < t) as u64;
        let spans = alerts
            .into_iter()
            .map(|a| AlertSpan {
                onset: at(a.onset),
                start: at(a.start),
                end: a.end.map_or(self.dropped + flags.len() as u64, at),
                alert: a,
            })
            .collect::<Vec<_>>();
        self.alerts = spans;
        // What each alert says in words, from its rows, as `check` says it. A silence
        // has no rows to speak for it.
        let first = self.dropped;
        for span in &mut self.alerts {
            if span.alert.kind == AlertKind::Window {
                let from = span.onset.saturating_sub(first) as usize;
                let to = (span.end.saturating_sub(first) as usize).min(self.rows.len());
                summarise(&mut span.alert, self.rows.range(from.min(to)..to));
            }
        }
    }

    // ---- the frame ----

    /// Gets the state ready for a frame of `area`: the alerts brought up to date, the
    /// panes laid out, the table scrolled to the selection. Drawing reads what this leaves.
    pub fn layout(&mut self, area: Rect) {
        self.refresh();
        self.screen = layout::screen(area, self.dropped > 0, self.plot.shown);
        self.scroll_to_selection(self.screen.table_body.height as usize);
    }

    /// The panes of the frame [`App::layout`] last laid out.
    pub fn screen(&self) -> &Screen {
        &self.screen
    }

    /// First row the table shows.
    pub fn top(&self) -> u64 {
        self.top
    }

    // ---- reading the state ----

    pub fn source(&self) -> &str {
        &self.source
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// One past the newest row number.
    pub fn end(&self) -> u64 {
        self.dropped + self.rows.len() as u64
    }

    /// One past the last row the view shows (frozen views stop early).
    pub fn view_end(&self) -> u64 {
        // A frozen view whose rows have all been dropped shows what is left.
        self.frozen_end
            .unwrap_or_else(|| self.end())
            .clamp(self.dropped, self.end())
    }

    /// Row numbers kept: `dropped .. end`.
    pub fn seq_range(&self) -> std::ops::Range<u64> {
        self.dropped..self.end()
    }

    pub fn row(&self, seq: u64) -> Option<&Judged> {
        seq.checked_sub(self.dropped)
            .and_then(|i| self.rows.get(usize::try_from(i).ok()?))
    }

    pub fn selected(&self) -> u64 {
        self.selected
    }

    pub fn selected_row(&self) -> Option<&Judged> {
        self.row(self.selected)
    }

    pub fn window(&self) -> WindowConfig {
        self.window
    }

    pub fn alerts(&self) -> &[AlertSpan] {
        &self.alerts
    }

    /// The alert containing row `seq`, by index: from its onset (the first anomalous row of
    /// the window that raised it) to the row before the one that cleared it.
    pub fn alert_at(&self, seq: u64) -> Option<usize> {
        let i = self.alerts.partition_point(|a| a.onset <= seq);
        i.checked_sub(1).filter(|&k| seq < self.alerts[k].end)
    }

    pub fn anomalous_rows(&self) -> usize {
        self.anomalous
    }

    pub fn link(&self) -> &LinkState {
        &self.link
    }

    pub fn problems(&self) -> (u64, Option<&str>) {
        (self.problems, self.last_problem.as_deref())
    }

    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// The vehicle as the stream last described it.
    pub fn vehicle(&self) -> Option<&radd_core::vehicle::Vehicle> {
        self.vehicle.as_ref()
    }

    pub fn following(&self) -> bool {
        self.follow && self.frozen_end.is_none()
    }

    pub fn frozen(&self) -> bool {
        self.frozen_end.is_some()
    }

    /// Rows that arrived behind a frozen view.
    pub fn waiting_behind_freeze(&self) -> u64 {
        self.end() - self.view_end()
    }

    pub fn theme(&self) -> &Theme {
        &self.themes[self.theme_idx]
    }

    pub fn help_shown(&self) -> bool {
        self.overlay == Some(Overlay::Help)
    }

    pub fn overlay(&self) -> Option<Overlay> {
        self.overlay
    }

    /// First line the overlay shows (as [`App::fit_scrolls`] last left it).
    pub fn overlay_scroll(&self) -> usize {
        self.overlay_scroll
    }

    /// First line the details pane shows.
    pub fn details_scroll(&self) -> usize {
        self.details_scroll
    }

    /// Keeps both scroll offsets within their text: `details` and `overlay` are how many
    /// lines each has and how many fit (the drawing works them out for this frame).
    pub fn fit_scrolls(&mut self, details: (usize, usize), overlay: (usize, usize)) {
        let last = |(lines, room): (usize, usize)| lines.saturating_sub(room.max(1));
        self.details_scroll = self.details_scroll.min(last(details));
        self.overlay_scroll = self.overlay_scroll.min(last(overlay));
    }

    pub fn filter(&self) -> Option<&Filter> {
        self.filter.as_ref()
    }

    pub fn plot_view(&self) -> &PlotView {
        &self.plot
    }

    /// The signals around the selected row for the plot pane, and which of their plots
    /// it shows: the verdict's ([`signals::for_row`]) or the one asked for by name.
    pub fn plot_signals(&self) -> Option<(Signals, usize)> {
        let i = usize::try_from(self.selected.checked_sub(self.dropped)?).ok()?;
        if i >= self.rows.len() {
            return None;
        }
        let picks = match self.plot.pinned {
            Some(id) => vec![signals::for_name(&self.rows, i, id.name())?],
            None => signals::for_row(&self.rows, i, self.model.as_deref()),
        };
        let last_t = self.rows.back().map_or(f64::NAN, |j| j.row.t);
        let spans = self
            .alerts
            .iter()
            .map(|a| (a.alert.onset, a.alert.end.unwrap_or(last_t)));
        let s = signals::signals(&self.rows, i, self.plot.half_width, &picks, spans);
        if s.plots.is_empty() {
            return None;
        }
        let k = self.plot.index % s.plots.len();
        Some((s, k))
    }

    fn toggle_plot(&mut self) {
        self.plot.shown = !self.plot.shown;
    }

    fn step_plot(&mut self, forward: bool) {
        if !self.plot.shown {
            self.status = Some("s shows the plot first".into());
            return;
        }
        // Cycling goes through the verdict's plots: a field asked for by name is let go.
        if self.plot.pinned.take().is_some() {
            self.plot.index = 0;
        }
        let count = self.plot_signals().map_or(1, |(s, _)| s.plots.len()).max(1);
        let k = self.plot.index % count;
        self.plot.index = if forward {
            (k + 1) % count
        } else {
            (k + count - 1) % count
        };
    }

    fn zoom(&mut self, factor: f64) {
        if !self.plot.shown {
            self.status = Some("s shows the plot first".into());
            return;
        }
        let (lo, hi) = (*PLOT_HALF_WIDTH_S.start(), *PLOT_HALF_WIDTH_S.end());
        let w = (self.plot.half_width * factor).clamp(lo, hi);
        if w == self.plot.half_width {
            self.status = Some(format!("the plot shows ±{lo:.0} s to ±{hi:.0} s"));
        }
        self.plot.half_width = w;
    }

    /// `:plot F`: the field or group F in the plot pane; `:plot` alone goes back to the
    /// verdict's plots.
    fn plot_named(&mut self, name: &str) {
        if name.is_empty() {
            self.plot.pinned = None;
            self.plot.index = 0;
            self.plot.shown = true;
            return;
        }
        match PlotId::from_name(name) {
            Some(id) => {
                self.plot.pinned = Some(id);
                self.plot.shown = true;
            }
            None => {
                let groups: Vec<&str> = signals::Group::ALL.iter().map(|g| g.name()).collect();
                self.status = Some(format!(
                    "no field or group {}: a row field (servo1, alt_error, …) or {}",
                    radd_core::text::sanitize(name),
                    groups.join(", ")
                ));
            }
        }
    }

    /// The input's problems, oldest first (the last [`PROBLEMS_KEPT`]).
    pub fn problem_log(&self) -> &VecDeque<Problem> {
        &self.problem_log
    }

    /// Whether the bell is due (a new alert raised live); asking clears it.
    pub fn take_bell(&mut self) -> bool {
        std::mem::take(&mut self.bell_pending)
    }

    /// The prompt being typed and what is typed so far.
    pub fn input(&self) -> Option<(Prompt, &str)> {
        self.input.as_ref().map(|(p, s)| (*p, s.as_str()))
    }

    pub fn status(&self) -> Option<&str> {
        self.status.as_deref()
    }

    /// Seconds until the live link tries to reconnect, while it is down.
    pub fn retry_in(&self) -> Option<u64> {
        self.retry_in
    }

    /// Reads the live link's state (the loop calls it every tick); true when what the
    /// header shows of it changed.
    pub fn poll_link(&mut self, now: std::time::Instant) -> bool {
        let retry_in = match self.link_handle.as_ref().map(LinkHandle::status) {
            Some(LinkStatus::Down {
                retry_at: Some(at), ..
            }) => Some(at.saturating_duration_since(now).as_secs_f64().ceil() as u64),
            _ => None,
        };
        let changed = retry_in != self.retry_in;
        self.retry_in = retry_in;
        changed
    }

    fn reconnect_now(&mut self) {
        match &self.link_handle {
            Some(h) => {
                h.reconnect_now();
                self.status = Some("reconnecting now".into());
            }
            None => self.status = Some("r reconnects a live link; this is a file".into()),
        }
    }

    pub fn should_quit(&self) -> bool {
        self.quit
    }

    pub fn phase_at(&self, seq: u64) -> Option<Phase> {
        let i = usize::try_from(seq.checked_sub(self.dropped)?).ok()?;
        self.flags.get(i).map(|f| f.phase)
    }

    pub fn cell_at(&self, seq: u64) -> Option<Cell> {
        let i = usize::try_from(seq.checked_sub(self.dropped)?).ok()?;
        self.flags.get(i).map(|f| f.cell)
    }

    // ---- moving ----

    /// Rows the view shows: all kept rows up to [`App::view_end`], or those the filter
    /// lets through.
    pub fn view_len(&self) -> usize {
        let end = self.view_end();
        match self.filter {
            Some(_) => self.visible.partition_point(|&s| s < end),
            None => (end - self.dropped) as usize,
        }
    }

    /// The row number at position `pos` of the view.
    pub fn seq_at(&self, pos: usize) -> Option<u64> {
        if pos >= self.view_len() {
            return None;
        }
        match self.filter {
            Some(_) => self.visible.get(pos).copied(),
            None => Some(self.dropped + pos as u64),
        }
    }

    /// Position in the view of the first row at or after row number `seq`.
    pub fn pos_of(&self, seq: u64) -> usize {
        let pos = match self.filter {
            Some(_) => self.visible.partition_point(|&s| s < seq),
            None => usize::try_from(seq.saturating_sub(self.dropped)).unwrap_or(usize::MAX),
        };
        pos.min(self.view_len())
    }

    /// The row numbers the table shows, from its first row down, at most `n`.
    pub fn table_rows(&self, n: usize) -> Vec<u64> {
        let from = self.pos_of(self.top);
        (from..from.saturating_add(n))
            .map_while(|p| self.seq_at(p))
            .collect()
    }

    /// Puts the selection on a row the view shows: the first at or after it, else the
    /// last. A filter that lets nothing through leaves it where it is.
    fn clamp(&mut self) {
        let len = self.view_len();
        if len == 0 {
            if self.filter.is_none() {
                self.selected = self.dropped;
            }
            return;
        }
        let pos = self.pos_of(self.selected).min(len - 1);
        if let Some(s) = self.seq_at(pos) {
            self.selected = s;
        }
    }

    /// Selects row number `seq` (or the nearest row the view shows).
    pub fn select(&mut self, seq: u64) {
        let before = self.selected;
        self.selected = seq;
        self.clamp();
        if self.selected != before {
            self.details_scroll = 0;
        }
        if self.mode == Mode::Live && self.frozen_end.is_none() {
            self.follow = self.selected + 1 >= self.end();
        }
    }

    fn move_by(&mut self, delta: i64) {
        let len = self.view_len();
        if len == 0 {
            return;
        }
        let pos = self.pos_of(self.selected);
        let target = if delta < 0 {
            pos.saturating_sub(delta.unsigned_abs() as usize)
        } else {
            pos.saturating_add(delta as usize)
        }
        .min(len - 1);
        if let Some(s) = self.seq_at(target) {
            self.select(s);
        }
    }

    fn next_where(&self, forward: bool, pred: impl Fn(u64) -> bool) -> Option<u64> {
        let pos = self.pos_of(self.selected);
        let len = self.view_len();
        let at = |p: usize| self.seq_at(p).filter(|&s| pred(s));
        if forward {
            (pos + 1..len).find_map(at)
        } else {
            (0..pos.min(len)).rev().find_map(at)
        }
    }

    fn next_anomaly(&mut self, forward: bool) {
        match self.next_where(forward, |s| self.cell_at(s).is_some_and(Cell::anomalous)) {
            Some(s) => self.select(s),
            None if self.anomalous == 0 => {
                let not_judged = self
                    .flags
                    .iter()
                    .filter(|f| f.cell == Cell::NotJudged)
                    .count();
                self.status = Some(if not_judged == self.flags.len() && not_judged > 0 {
                    "no anomalous row: no row could be judged".into()
                } else {
                    "no anomalous row in this log".into()
                });
            }
            None => {
                self.status = Some(format!(
                    "no anomalous row {} this one",
                    if forward { "after" } else { "before" }
                ));
            }
        }
    }

    /// The autopilot's messages of severity warning or worse (MAV_SEVERITY 0–4), as lnav's
    /// `w`/`W` go to the next warning.
    fn next_warning(&mut self, forward: bool) {
        let warns = |s: u64| {
            self.row(s)
                .is_some_and(|j| j.row.events.iter().any(|e| e.severity <= WARNING))
        };
        match self.next_where(forward, warns) {
            Some(s) => self.select(s),
            None => {
                self.status = Some(format!(
                    "no autopilot warning {} this row",
                    if forward { "after" } else { "before" }
                ));
            }
        }
    }

    fn next_alert(&mut self, forward: bool) {
        self.refresh();
        let sel = self.selected;
        let found = if forward {
            self.alerts.iter().find(|a| a.onset > sel)
        } else {
            self.alerts.iter().rev().find(|a| a.onset < sel)
        };
        match found.map(|a| a.onset) {
            Some(s) => self.select(s),
            None => {
                self.status = Some(if self.alerts.is_empty() {
                    "no alert at this window and threshold".into()
                } else {
                    format!(
                        "no alert {} this row",
                        if forward { "after" } else { "before" }
                    )
                });
            }
        }
    }

    /// Goes to the first row at or after vehicle time `t` (the last row if none is).
    fn go_to_time(&mut self, t: f64) {
        let pos = self.flags.partition_point(|f| f.t < t);
        self.select(self.dropped + pos as u64);
    }

    // ---- filters ----

    /// Shows only the rows `filter` lets through (`None`: every row). A filter that lets
    /// nothing through is not applied, and the status line says so.
    pub fn set_filter(&mut self, filter: Option<Filter>) {
        let Some(f) = filter else {
            if self.filter.take().is_some() {
                self.visible.clear();
                self.status = Some("filter cleared: every row".into());
            }
            return;
        };
        let visible: VecDeque<u64> = self
            .rows
            .iter()
            .zip(self.dropped..)
            .filter(|(j, _)| f.matches(j))
            .map(|(_, s)| s)
            .collect();
        if visible.is_empty() && self.mode == Mode::Review {
            self.status = Some(format!("no row matches {}", f.describe()));
            return;
        }
        self.visible = visible;
        self.filter = Some(f);
        self.clamp();
        self.details_scroll = 0;
    }

    fn toggle_filter(&mut self, f: Filter) {
        if self.filter.as_ref() == Some(&f) {
            self.set_filter(None);
        } else {
            self.set_filter(Some(f));
        }
    }

    /// What `:` typed: a time (`1:37`, `1:37.5`, `97`, `1:02:03`) or a filter.
    fn command(&mut self, text: &str) {
        let text = text.trim();
        let (word, arg) = match text.split_once(char::is_whitespace) {
            Some((w, a)) => (w, a.trim()),
            None => (text, ""),
        };
        let needle = arg.to_lowercase();
        match word.to_lowercase().as_str() {
            "" => {}
            "anomalous" | "anomalies" | "a" => self.set_filter(Some(Filter::Anomalous)),
            "all" | "clear" | "nofilter" => self.set_filter(None),
            "phase" | "p" => match phase_named(&needle) {
                Some(p) => self.set_filter(Some(Filter::Phase(p))),
                None => {
                    self.status = Some(format!(
                        "no phase {arg}: INIT, TKOF, MISN, RTL, LAND or MANL"
                    ));
                }
            },
            "rule" | "r" if !needle.is_empty() => self.set_filter(Some(Filter::Rule(needle))),
            "model" | "m" if !needle.is_empty() => self.set_filter(Some(Filter::Model(needle))),
            "plot" => self.plot_named(&needle),
            _ => match parse_time(text) {
                Some(t) => self.go_to_time(t),
                None => {
                    self.status = Some(format!(
                        "not a time or a filter: {text} (try :1:37, :anomalous, :phase MISN, :rule ID, :model NAME, :plot FIELD)"
                    ));
                }
            },
        }
    }

    fn haystack_matches(j: &Judged, needle: &str) -> bool {
        let has = |s: &str| s.to_lowercase().contains(needle);
        has(j.row.phase.name())
            || crate::format::fmt_t(j.row.t).contains(needle)
            || j.row.mode.as_deref().is_some_and(has)
            || has(j.decision.cell.name())
            || j.row.events.iter().any(|e| has(&e.text))
            || j.decision
                .violations
                .iter()
                .any(|v| has(&v.rule) || has(&v.text) || has(&v.subject))
            || j.decision
                .votes
                .iter()
                .any(|v| v.anomalous && has(&v.model))
    }

    fn search(&mut self, forward: bool) {
        let Some(q) = self.query.clone() else {
            self.status = Some("no search yet: press / to search".into());
            return;
        };
        let needle = q.to_lowercase();
        let found = self.next_where(forward, |s| {
            self.row(s)
                .is_some_and(|j| Self::haystack_matches(j, &needle))
        });
        match found {
            Some(s) => self.select(s),
            None => self.status = Some(format!("not found: {q}")),
        }
    }

    // ---- the window ----

    pub fn set_window(&mut self, length: usize, threshold: f64) {
        let threshold = threshold.clamp(threshold_at_step(1), 1.0);
        let hysteresis = hysteresis_at(threshold, self.hysteresis);
        // The slider moves the window over every row; the one over a model's own rows
        // keeps its length.
        match WindowConfig::new(length.clamp(1, MAX_WINDOW), threshold, hysteresis)
            .and_then(|w| w.with_paced_length(self.window.paced_length))
        {
            Ok(w) => {
                if w != self.window {
                    self.window = w;
                    self.alerts_dirty = true;
                    self.refresh();
                }
            }
            Err(e) => self.status = Some(e.to_string()),
        }
    }

    fn step_threshold(&mut self, steps: i32) {
        // Stay on the grid however the starting value was given; the lowest step is the
        // first above 0, which a threshold must be.
        let k = step_of_threshold(self.window.threshold).saturating_add_signed(steps);
        let k = k.clamp(1, THRESHOLD_STEPS);
        self.set_window(self.window.length, threshold_at_step(k));
    }

    // ---- keys ----

    pub fn key(&mut self, k: KeyEvent) {
        if k.kind == KeyEventKind::Release {
            return;
        }
        self.status = None;
        let ctrl = k.modifiers.contains(KeyModifiers::CONTROL);
        // ^c quits whatever the screen is doing, typing a search included.
        if ctrl && matches!(k.code, KeyCode::Char('c')) {
            self.quit = true;
            return;
        }
        if let Some((_, input)) = self.input.as_mut() {
            match k.code {
                KeyCode::Esc => self.input = None,
                KeyCode::Enter => {
                    let Some((prompt, typed)) = self.input.take() else {
                        return;
                    };
                    match prompt {
                        Prompt::Search => {
                            if !typed.is_empty() {
                                self.query = Some(typed);
                            }
                            self.search(true);
                        }
                        Prompt::Command => self.command(&typed),
                    }
                }
                KeyCode::Backspace => {
                    input.pop();
                }
                KeyCode::Char(c) if !c.is_control() => input.push(c),
                _ => {}
            }
            return;
        }
        if let Some(overlay) = self.overlay {
            self.overlay_key(overlay, k.code);
            return;
        }
        if let Some(action) = keymap::action(k.code, ctrl) {
            self.act(action);
        }
    }

    /// Keys while an overlay covers the screen: they scroll it or close it; `q` closes
    /// it rather than quitting, as in less, k9s and lnav.
    fn overlay_key(&mut self, overlay: Overlay, code: KeyCode) {
        let page = self.screen.area.height.saturating_sub(4).max(1) as usize;
        let closes = match code {
            KeyCode::Esc | KeyCode::Char('q') => true,
            KeyCode::Char('?') => overlay == Overlay::Help,
            KeyCode::Enter => overlay == Overlay::Describe,
            KeyCode::Char('P') => overlay == Overlay::Problems,
            _ => false,
        };
        if closes {
            self.overlay = None;
            return;
        }
        let s = &mut self.overlay_scroll;
        match code {
            KeyCode::Char('j') | KeyCode::Down => *s = s.saturating_add(1),
            KeyCode::Char('k') | KeyCode::Up => *s = s.saturating_sub(1),
            KeyCode::Char(' ' | 'd') | KeyCode::PageDown => *s = s.saturating_add(page),
            KeyCode::Char('u') | KeyCode::PageUp => *s = s.saturating_sub(page),
            KeyCode::Char('g') | KeyCode::Home => *s = 0,
            // Brought back within the text by the next frame's `fit_scrolls`.
            KeyCode::Char('G') | KeyCode::End => *s = usize::MAX,
            _ => {}
        }
    }

    fn open(&mut self, overlay: Overlay) {
        self.overlay = Some(overlay);
        self.overlay_scroll = 0;
    }

    /// Does what a key of the [key map](crate::keymap) stands for.
    pub fn act(&mut self, action: Action) {
        let page = self.page.max(1) as i64;
        match action {
            Action::Quit => self.quit = true,
            Action::Back => {
                if self.filter.is_some() {
                    self.set_filter(None);
                } else {
                    self.quit = true;
                }
            }
            Action::HalfPageDown => self.move_by(page / 2),
            Action::HalfPageUp => self.move_by(-page / 2),
            Action::PageDown => self.move_by(page),
            Action::PageUp => self.move_by(-page),
            Action::Down => self.move_by(1),
            Action::Up => self.move_by(-1),
            Action::First => self.select(0),
            Action::Last => {
                if self.frozen_end.is_some() {
                    // The last row is the newest one: a frozen view ends its freeze to
                    // show it, as `f` does.
                    self.toggle_freeze();
                } else {
                    self.select(u64::MAX);
                    if self.mode == Mode::Live {
                        self.follow = true;
                    }
                }
            }
            Action::NextAnomaly => self.next_anomaly(true),
            Action::PreviousAnomaly => self.next_anomaly(false),
            Action::NextAlert => self.next_alert(true),
            Action::PreviousAlert => self.next_alert(false),
            Action::NextWarning => self.next_warning(true),
            Action::PreviousWarning => self.next_warning(false),
            Action::Search => self.input = Some((Prompt::Search, String::new())),
            Action::Command => self.input = Some((Prompt::Command, String::new())),
            Action::NextMatch => self.search(true),
            Action::PreviousMatch => self.search(false),
            Action::OnlyAnomalous => self.toggle_filter(Filter::Anomalous),
            Action::OnlyPhase => {
                if let Some(p) = self.selected_row().map(|j| j.row.phase) {
                    self.toggle_filter(Filter::Phase(p));
                }
            }
            Action::ClearFilter => {
                if self.filter.is_none() {
                    self.status = Some("no filter: every row is shown".into());
                }
                self.set_filter(None);
            }
            Action::RaiseThreshold => self.step_threshold(1),
            Action::LowerThreshold => self.step_threshold(-1),
            Action::LongerWindow => {
                self.set_window(self.window.length + 1, self.window.threshold);
            }
            Action::ShorterWindow => self.set_window(
                self.window.length.saturating_sub(1).max(1),
                self.window.threshold,
            ),
            Action::DetailsDown => self.details_scroll = self.details_scroll.saturating_add(1),
            Action::DetailsUp => self.details_scroll = self.details_scroll.saturating_sub(1),
            Action::Describe => {
                if self.selected_row().is_some() {
                    self.open(Overlay::Describe);
                } else {
                    self.status = Some("no row to describe yet".into());
                }
            }
            Action::Problems => self.open(Overlay::Problems),
            Action::Plot => self.toggle_plot(),
            Action::NextPlot => self.step_plot(true),
            Action::PreviousPlot => self.step_plot(false),
            Action::ZoomIn => self.zoom(0.5),
            Action::ZoomOut => self.zoom(2.0),
            Action::Freeze => self.toggle_freeze(),
            Action::Reconnect => self.reconnect_now(),
            Action::NextTheme => self.cycle_theme(),
            Action::Help => self.open(Overlay::Help),
        }
    }

    fn toggle_freeze(&mut self) {
        if self.mode != Mode::Live {
            self.status = Some("f freezes a live view; this log is not live".into());
            return;
        }
        match self.frozen_end {
            Some(_) => {
                self.frozen_end = None;
                self.follow = true;
                self.select(u64::MAX);
            }
            None => {
                self.frozen_end = Some(self.end());
                self.follow = false;
            }
        }
    }

    fn cycle_theme(&mut self) {
        if self.themes.len() <= 1 {
            self.status = Some("NO_COLOR is set: colours are off".into());
            return;
        }
        self.theme_idx = (self.theme_idx + 1) % self.themes.len();
        self.status = Some(format!("theme: {}", self.theme().name));
    }

    pub fn mouse(&mut self, m: MouseEvent) {
        let (x, y) = (m.column, m.row);
        let over_details = self.screen.details.contains((x, y).into());
        match m.kind {
            _ if self.overlay.is_some() => match m.kind {
                MouseEventKind::ScrollDown => self.overlay_key(Overlay::Help, KeyCode::Down),
                MouseEventKind::ScrollUp => self.overlay_key(Overlay::Help, KeyCode::Up),
                _ => {}
            },
            MouseEventKind::ScrollDown if over_details => self.act(Action::DetailsDown),
            MouseEventKind::ScrollUp if over_details => self.act(Action::DetailsUp),
            MouseEventKind::ScrollDown => self.move_by(3),
            MouseEventKind::ScrollUp => self.move_by(-3),
            MouseEventKind::Down(MouseButton::Left) => {
                let body = self.screen.table_body;
                let tl = self.screen.timeline;
                if body.contains((x, y).into()) {
                    let pos = self.pos_of(self.top) + usize::from(y - body.y);
                    if let Some(s) = self.seq_at(pos) {
                        self.select(s);
                    }
                } else if tl.contains((x, y).into()) && tl.width > 0 {
                    let span = self.view_end().saturating_sub(self.dropped);
                    // Rounded up: the first row drawn in the clicked column, so the
                    // cursor lands where the click was.
                    let seq =
                        self.dropped + (u64::from(x - tl.x) * span).div_ceil(u64::from(tl.width));
                    self.select(seq);
                }
            }
            _ => {}
        }
    }

    /// Keeps the selected row within the `height` rows the table shows, scrolling as
    /// little as possible.
    fn scroll_to_selection(&mut self, height: usize) {
        self.page = height.max(1);
        let h = self.page;
        let len = self.view_len();
        let sel = self.pos_of(self.selected).min(len.saturating_sub(1));
        let mut top = self.pos_of(self.top);
        if sel < top {
            top = sel;
        } else if sel >= top + h {
            top = sel + 1 - h;
        }
        // Fill the screen when the log is longer than it.
        top = top.min(len.saturating_sub(h));
        self.top = self.seq_at(top).unwrap_or(self.dropped);
    }
}

/// MAV_SEVERITY_WARNING: this and the lower numbers are warnings or worse.
const WARNING: u8 = 4;

/// A phase by its name or the table's short name, in any case: `MISN`, `mission`,
/// `on mission`, `rtl`.
fn phase_named(name: &str) -> Option<Phase> {
    let name = name.trim().to_lowercase();
    if name.is_empty() {
        return None;
    }
    Phase::ALL
        .into_iter()
        .find(|&p| {
            crate::format::phase_short(p).to_lowercase() == name || p.name().to_lowercase() == name
        })
        .or_else(|| {
            Phase::ALL
                .into_iter()
                .find(|p| p.name().to_lowercase().contains(&name))
        })
}

/// A vehicle time as the table writes it (`m:ss.s`, minutes going past 59), or with
/// hours (`h:mm:ss`), or in seconds (`97.5`).
pub fn parse_time(text: &str) -> Option<f64> {
    let mut secs = 0.0;
    let parts: Vec<&str> = text.trim().split(':').collect();
    if parts.len() > 3 || parts.iter().any(|p| p.is_empty()) {
        return None;
    }
    for (i, p) in parts.iter().enumerate() {
        let v: f64 = p.parse().ok()?;
        if !v.is_finite() || v < 0.0 || (i > 0 && v >= 60.0) {
            return None;
        }
        secs = secs * 60.0 + v;
    }
    Some(secs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use radd_core::judge::matrix::{Decision, Pace};
    use radd_core::telemetry::Row;

    fn judged(t: f64, cell: Cell) -> Judged {
        let mut row = Row::empty(t);
        row.phase = Phase::OnMission;
        Judged {
            row,
            decision: Decision {
                cell,
                violations: Vec::new(),
                rules_checked: 0,
                rules_not_checked: 0,
                votes: Vec::new(),
                ensemble_anomalous: matches!(cell, Cell::EnsembleAnomaly | Cell::Both),
                not_scored: None,
                most_unusual: None,
                pace: Pace::EveryRow,
            },
        }
    }

    fn options_for(mode: Mode) -> Options {
        Options {
            mode,
            source: "test".into(),
            window: WindowConfig::new(3, 0.6, 0.0).unwrap(),
            theme: Theme::builtin("dark").unwrap(),
            no_color: false,
            history: 100,
            link: None,
            bell: false,
        }
    }

    fn app(mode: Mode, history: usize) -> App {
        App::new(Options {
            history,
            ..options_for(mode)
        })
    }

    fn key(c: char) -> KeyEvent {
        KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE)
    }

    #[test]
    fn history_is_bounded_and_dropped_rows_are_counted() {
        let mut a = app(Mode::Live, 100);
        for i in 0..250 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        assert_eq!(a.len(), 100);
        assert_eq!(a.dropped(), 150);
        assert_eq!(a.selected(), 249, "live view follows the newest row");
        assert_eq!(a.selected_row().unwrap().row.t, 249.0);
    }

    #[test]
    fn freeze_holds_the_view_while_rows_keep_arriving() {
        let mut a = app(Mode::Live, 1000);
        for i in 0..10 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        a.key(key('f'));
        for i in 10..20 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        assert_eq!(a.len(), 20, "rows still stored");
        assert_eq!(a.selected(), 9, "selection held");
        assert_eq!(a.view_end(), 10);
        assert_eq!(a.waiting_behind_freeze(), 10);
        a.key(key('G'));
        assert_eq!(a.selected(), 19, "G goes to the last row, the newest");
        assert!(
            !a.frozen() && a.following(),
            "and follows again, as f would"
        );
        a.push_row(judged(20.0, Cell::Normal));
        assert_eq!(a.selected(), 20);
        a.key(key('f'));
        a.push_row(judged(21.0, Cell::Normal));
        a.key(KeyEvent::new(KeyCode::End, KeyModifiers::NONE));
        assert_eq!(a.selected(), 21, "End as G");
        a.key(key('f'));
        a.push_row(judged(22.0, Cell::Normal));
        a.key(key('f'));
        assert_eq!(a.selected(), 22, "unfreezing follows again");
    }

    #[test]
    fn a_frozen_view_survives_its_rows_being_dropped() {
        let mut a = app(Mode::Live, 10);
        for i in 0..10 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        a.key(key('f'));
        for i in 10..35 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        assert_eq!(a.dropped(), 25);
        assert!(a.selected() >= a.dropped() && a.selected() < a.end());
        a.key(key('k'));
        a.key(key('G'));
        a.scroll_to_selection(5);
        assert!(a.selected_row().is_some());
    }

    #[test]
    fn threshold_and_window_keys_recompute_alerts() {
        let mut a = app(Mode::Review, usize::MAX);
        // Two anomalous rows of three in a row, then quiet: 2/3 = 0.67.
        let cells = [
            Cell::Normal,
            Cell::RuleBroken,
            Cell::RuleBroken,
            Cell::Normal,
            Cell::Normal,
            Cell::Normal,
        ];
        for (i, c) in cells.iter().enumerate() {
            a.push_row(judged(i as f64, *c));
        }
        a.refresh();
        assert_eq!(a.alerts().len(), 1, "0.67 reaches 0.6");
        assert_eq!(a.alerts()[0].onset, 1);
        assert_eq!(a.alerts()[0].start, 2);
        a.key(key(']'));
        assert!((a.window().threshold - 0.65).abs() < 1e-9);
        assert_eq!(a.alerts().len(), 1, "0.67 reaches 0.65");
        a.key(key(']'));
        assert_eq!(a.alerts().len(), 0, "0.67 misses 0.70");
        a.key(key('['));
        a.key(key('>'));
        assert_eq!(a.window().length, 4);
        assert_eq!(a.alerts().len(), 0, "2/4 misses 0.65");
        a.key(key('<'));
        assert_eq!(a.alerts().len(), 1);
        for _ in 0..40 {
            a.key(key('['));
        }
        assert_eq!(a.window().threshold, threshold_at_step(1));
    }

    #[test]
    fn every_slider_step_is_the_number_its_text_says() {
        let mut a = app(Mode::Review, usize::MAX);
        for _ in 0..THRESHOLD_STEPS {
            a.key(key('['));
        }
        for k in 1..=THRESHOLD_STEPS {
            let shown = format!("{:.2}", a.window().threshold);
            assert_eq!(
                a.window().threshold,
                shown.parse::<f64>().unwrap(),
                "step {k}"
            );
            assert_eq!(step_of_threshold(a.window().threshold), k);
            a.key(key(']'));
        }
        assert_eq!(a.window().threshold, 1.0);
        // Down again from the top lands on the same numbers.
        for k in (1..THRESHOLD_STEPS).rev() {
            a.key(key('['));
            assert_eq!(a.window().threshold, threshold_at_step(k));
        }
    }

    #[test]
    fn e_and_a_jump_to_anomalies_and_alerts() {
        let mut a = app(Mode::Review, usize::MAX);
        for i in 0..20 {
            let c = if (5..8).contains(&i) || i == 15 {
                Cell::Both
            } else {
                Cell::Normal
            };
            a.push_row(judged(f64::from(i), c));
        }
        a.refresh();
        a.key(key('e'));
        assert_eq!(a.selected(), 5);
        a.key(key('e'));
        assert_eq!(a.selected(), 6);
        a.key(key('G'));
        a.key(key('E'));
        assert_eq!(a.selected(), 15);
        a.key(key('g'));
        a.key(key('a'));
        assert_eq!(a.selected(), 5, "alert onset");
        assert_eq!(a.alert_at(5), Some(0), "the onset row belongs to its alert");
        assert_eq!(a.alert_at(4), None);
        a.key(key('a'));
        assert_eq!(a.selected(), 5, "only one alert");
        assert!(a.status().unwrap().contains("no alert after"));
    }

    #[test]
    fn search_finds_statustext_and_wraps_nowhere() {
        let mut a = app(Mode::Review, usize::MAX);
        for i in 0..10 {
            let mut j = judged(f64::from(i), Cell::Normal);
            if i == 4 || i == 8 {
                j.row.events.push(radd_core::telemetry::TextEvent {
                    t: f64::from(i),
                    severity: 2,
                    text: "Crash: Disarming".into(),
                });
            }
            a.push_row(j);
        }
        a.key(key('/'));
        for c in "crash".chars() {
            a.key(key(c));
        }
        a.key(KeyEvent::new(KeyCode::Enter, KeyModifiers::NONE));
        assert_eq!(a.selected(), 4);
        a.key(key('n'));
        assert_eq!(a.selected(), 8);
        a.key(key('n'));
        assert_eq!(a.selected(), 8);
        assert!(a.status().unwrap().contains("not found"));
        a.key(key('N'));
        assert_eq!(a.selected(), 4);
    }

    #[test]
    fn help_overlay_and_quit() {
        let mut a = app(Mode::Review, usize::MAX);
        a.key(key('?'));
        assert!(a.help_shown());
        a.key(KeyEvent::new(KeyCode::Esc, KeyModifiers::NONE));
        assert!(!a.help_shown());
        assert!(!a.should_quit());
        a.key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL));
        assert!(a.should_quit());
    }

    #[test]
    fn reconnects_show_in_the_link_state() {
        let mut a = app(Mode::Live, 100);
        a.push(Feed::Link(Link::Connected("tcp:1.2.3.4:5760".into())));
        assert!(matches!(a.link(), LinkState::Connected(_)));
        a.push(Feed::Link(Link::Gap("connection reset".into())));
        assert!(matches!(a.link(), LinkState::Reconnecting(r) if r == "connection reset"));
        a.push(Feed::Row(Box::new(judged(1.0, Cell::Normal))));
        assert!(matches!(a.link(), LinkState::Connected(_)));
        assert_eq!(a.gaps(), 1);
    }

    fn enter() -> KeyEvent {
        KeyEvent::new(KeyCode::Enter, KeyModifiers::NONE)
    }

    fn esc() -> KeyEvent {
        KeyEvent::new(KeyCode::Esc, KeyModifiers::NONE)
    }

    fn typed(a: &mut App, text: &str) {
        for c in text.chars() {
            a.key(key(c));
        }
        a.key(enter());
    }

    /// Rows 0..20 s: 5..8 both (rule R1, model LOF), 12 rule only (R2), the rest normal;
    /// phases: takeoff before 10 s, on mission after.
    fn varied() -> App {
        use radd_core::judge::matrix::{Violation, Vote};
        use radd_core::judge::severity::Severity;
        let mut a = app(Mode::Review, usize::MAX);
        for i in 0..20 {
            let cell = match i {
                5..=7 => Cell::Both,
                12 => Cell::RuleBroken,
                _ => Cell::Normal,
            };
            let mut j = judged(f64::from(i), cell);
            j.row.phase = if i < 10 {
                Phase::Takeoff
            } else {
                Phase::OnMission
            };
            if cell.anomalous() {
                j.decision.violations.push(Violation {
                    rule: if i == 12 { "copter.R2" } else { "copter.R1" }.into(),
                    subject: "roll".into(),
                    value: 1.0,
                    bound: 0.5,
                    distance: 0.5,
                    severity: Severity::Warning,
                    text: "roll too far".into(),
                    at_once: false,
                    learnt: false,
                });
            }
            j.decision.votes.push(Vote {
                model: "LOF".into(),
                score: 1.0,
                threshold: 0.5,
                anomalous: cell == Cell::Both,
            });
            if i == 3 || i == 15 {
                j.row.events.push(radd_core::telemetry::TextEvent {
                    t: f64::from(i),
                    severity: if i == 3 { 4 } else { 6 },
                    text: "msg".into(),
                });
            }
            if i == 17 {
                j.row.events.push(radd_core::telemetry::TextEvent {
                    t: 17.0,
                    severity: 2,
                    text: "Crash: Disarming".into(),
                });
            }
            a.push_row(j);
        }
        a.refresh();
        a
    }

    #[test]
    fn filters_show_only_their_rows_and_one_key_clears_them() {
        let mut a = varied();
        a.key(key('o'));
        assert_eq!(a.filter(), Some(&Filter::Anomalous));
        assert_eq!(a.view_len(), 4);
        assert_eq!(a.selected(), 5, "the selection moves onto a row shown");
        a.key(key('j'));
        a.key(key('j'));
        a.key(key('j'));
        assert_eq!(a.selected(), 12, "j steps over the rows filtered out");
        a.key(key('j'));
        assert_eq!(a.selected(), 12, "the last row shown");
        a.key(key('g'));
        assert_eq!(a.selected(), 5);
        assert_eq!(a.table_rows(10), vec![5, 6, 7, 12]);
        a.key(key('x'));
        assert_eq!(a.filter(), None);
        assert_eq!(a.view_len(), 20);
        assert_eq!(a.selected(), 5, "clearing keeps the row");

        a.key(key('G'));
        a.key(key('p'));
        assert_eq!(a.filter(), Some(&Filter::Phase(Phase::OnMission)));
        assert_eq!(a.view_len(), 10);
        a.key(key('p'));
        assert_eq!(a.filter(), None, "p again: every phase");
        typed(&mut a, ":phase tkof");
        assert_eq!(a.filter(), Some(&Filter::Phase(Phase::Takeoff)));
        assert_eq!(a.view_len(), 10);

        typed(&mut a, ":rule r2");
        assert_eq!(a.table_rows(10), vec![12]);
        typed(&mut a, ":model lof");
        assert_eq!(a.table_rows(10), vec![5, 6, 7]);
        typed(&mut a, ":model svm");
        assert!(
            a.status().unwrap().contains("no row matches"),
            "{:?}",
            a.status()
        );
        assert_eq!(a.table_rows(10), vec![5, 6, 7], "the filter before stays");

        a.key(esc());
        assert_eq!(a.filter(), None, "Esc clears a filter first");
        assert!(!a.should_quit());
        a.key(esc());
        assert!(a.should_quit(), "then quits");
    }

    #[test]
    fn a_live_filter_takes_new_rows_and_forgets_dropped_ones() {
        let mut a = app(Mode::Live, 10);
        for i in 0..10 {
            let c = if i % 2 == 0 {
                Cell::RuleBroken
            } else {
                Cell::Normal
            };
            a.push_row(judged(f64::from(i), c));
        }
        a.key(key('o'));
        assert_eq!(a.view_len(), 5);
        for i in 10..16 {
            let c = if i % 2 == 0 {
                Cell::RuleBroken
            } else {
                Cell::Normal
            };
            a.push_row(judged(f64::from(i), c));
        }
        assert_eq!(a.dropped(), 6);
        assert_eq!(a.table_rows(20), vec![6, 8, 10, 12, 14]);
    }

    #[test]
    fn w_goes_to_autopilot_warnings_and_colon_to_a_time() {
        let mut a = varied();
        a.key(key('w'));
        assert_eq!(a.selected(), 3, "severity 4 is a warning");
        a.key(key('w'));
        assert_eq!(a.selected(), 17, "severity 6 (info) is passed over");
        a.key(key('w'));
        assert!(a.status().unwrap().contains("no autopilot warning after"));
        a.key(key('W'));
        assert_eq!(a.selected(), 3);
        typed(&mut a, ":0:12");
        assert_eq!(a.selected(), 12);
        typed(&mut a, ":9.5");
        assert_eq!(a.selected(), 10, "the first row at or after the time");
        typed(&mut a, ":99:00");
        assert_eq!(a.selected(), 19, "past the end: the last row");
        typed(&mut a, ":bogus");
        assert!(a.status().unwrap().contains("not a time or a filter"));
        assert_eq!(parse_time("1:37"), Some(97.0));
        assert_eq!(parse_time("1:37.5"), Some(97.5));
        assert_eq!(parse_time("1:02:03"), Some(3723.0));
        assert_eq!(parse_time("1:75"), None);
        assert_eq!(parse_time("-3"), None);
        assert_eq!(parse_time("1::2"), None);
    }

    #[test]
    fn q_in_an_overlay_closes_it_and_enter_describes_the_row() {
        let mut a = varied();
        a.key(enter());
        assert_eq!(a.overlay(), Some(Overlay::Describe));
        a.key(key('j'));
        assert_eq!(a.overlay_scroll(), 1, "j scrolls the view");
        a.key(key('q'));
        assert_eq!(a.overlay(), None);
        assert!(!a.should_quit(), "q closed the view, not radd");
        a.key(key('P'));
        assert_eq!(a.overlay(), Some(Overlay::Problems));
        a.key(esc());
        assert_eq!(a.overlay(), None);
        assert!(!a.should_quit());
        a.key(key('?'));
        a.key(key('q'));
        assert!(!a.help_shown() && !a.should_quit());
        a.key(key('q'));
        assert!(a.should_quit());
    }

    #[test]
    fn the_bell_rings_once_for_an_alert_that_rows_raise_live() {
        let mut a = App::new(Options {
            bell: true,
            ..options_for(Mode::Live)
        });
        for i in 0..5 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        a.refresh();
        assert!(!a.take_bell());
        for i in 5..8 {
            a.push_row(judged(f64::from(i), Cell::Both));
        }
        a.refresh();
        assert!(a.take_bell(), "a new alert rings");
        assert!(!a.take_bell(), "once");
        a.push_row(judged(8.0, Cell::Both));
        a.refresh();
        assert!(!a.take_bell(), "the same alert going on does not ring");
        for _ in 0..3 {
            a.key(key(']'));
            a.key(key('['));
        }
        a.refresh();
        assert!(!a.take_bell(), "the slider moving does not ring");

        let mut quiet = App::new(options_for(Mode::Live));
        for i in 0..8 {
            quiet.push_row(judged(
                f64::from(i),
                if i > 4 { Cell::Both } else { Cell::Normal },
            ));
        }
        quiet.refresh();
        assert_eq!(quiet.alerts().len(), 1);
        assert!(!quiet.take_bell(), "no bell unless asked for");
    }

    #[test]
    fn a_silence_is_an_alert_the_slider_does_not_move() {
        let mut a = app(Mode::Review, usize::MAX);
        for i in 0..10 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        let silence = |began: bool, at_t: f64| Silence {
            message: "HEARTBEAT",
            began,
            since_t: 9.0,
            at_t,
            recv_t: at_t,
            seconds: at_t - 9.0,
        };
        a.push(Feed::Silence(
            Box::new(silence(true, 12.0)),
            Phase::OnMission,
        ));
        a.refresh();
        assert_eq!(a.alerts().len(), 1);
        assert_eq!(a.gaps(), 1);
        assert_eq!(a.problem_log().len(), 1);
        a.push(Feed::Silence(
            Box::new(silence(false, 20.0)),
            Phase::OnMission,
        ));
        for i in 20..25 {
            a.push_row(judged(f64::from(i), Cell::Normal));
        }
        a.key(key(']'));
        assert_eq!(a.alerts().len(), 1, "still one alert, now cleared");
        assert_eq!(a.alerts()[0].alert.end, Some(20.0));
        assert_eq!(a.alerts()[0].onset, 9, "from the row last heard");
    }

    #[test]
    fn the_wait_before_the_next_reconnection_shows_and_r_cuts_it_short() {
        use radd_core::StopToken;
        use radd_core::source::live::{LinkOptions, open_link};
        use std::time::{Duration, Instant};
        // A TCP port nobody listens on: the link is down, retrying with back-off.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let source = open_link(
            &format!("tcp:127.0.0.1:{port}"),
            &LinkOptions {
                give_up_after: None,
                ..LinkOptions::default()
            },
            &StopToken::new(),
        )
        .unwrap();
        let handle = source.handle();
        let mut a = App::new(Options {
            link: Some(handle.clone()),
            ..options_for(Mode::Live)
        });
        let start = Instant::now();
        let retry_at = || match handle.status() {
            LinkStatus::Down { retry_at, .. } => retry_at,
            _ => None,
        };
        // Let the back-off grow past a second (0.25, 0.5, 1, 2 s …).
        while retry_at().is_none_or(|at| {
            at.saturating_duration_since(Instant::now()) < Duration::from_millis(1500)
        }) {
            assert!(start.elapsed() < Duration::from_secs(10), "no back-off");
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(a.poll_link(Instant::now()), "the wait is news");
        assert!(
            a.retry_in().is_some_and(|s| (1..=5).contains(&s)),
            "{:?}",
            a.retry_in()
        );
        let before = retry_at();
        a.key(key('r'));
        assert_eq!(a.status(), Some("reconnecting now"));
        // The attempt is made at once: a new wait starts well before the old one ended.
        let asked = Instant::now();
        while retry_at() == before {
            assert!(
                asked.elapsed() < Duration::from_secs(1),
                "r did not cut the wait short"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        drop(source);
    }
}
