//! The sliding window that turns anomalous rows into alerts, and the alerts it raises
//! and clears.

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use serde::Serialize;

use super::ensemble::model::MODELS;
use super::matrix::Judged;
use super::severity::Severity;
use super::summary::{self, Finding, Summary};
use crate::telemetry::row::{Phase, TextEvent};
use crate::telemetry::watchdog::Silence;

/// The reason an alert is named by: most rows flagged; on a tie a rule before a model
/// (a rule names the field that went wrong), then by name, so the choice is stable.
pub fn top_reason(reasons: &BTreeMap<String, usize>) -> Option<&str> {
    let is_model = |r: &str| MODELS.contains(&r);
    reasons
        .iter()
        .min_by(|(a, na), (b, nb)| {
            nb.cmp(na)
                .then(is_model(a).cmp(&is_model(b)))
                .then(a.cmp(b))
        })
        .map(|(r, _)| r.as_str())
}

/// The reason a silence alert names for a silent message type.
pub fn silence_reason(message: &str) -> String {
    format!("silence.{message}")
}

/// Fewest rows the default window spans (5 s at 1 row/s). Chosen with `radd eval` on the
/// fixture flights (docs/guide/eval.md, "Choosing the window"): with 3 of 5 rows, every
/// fault but the moderate wind alerts within 5 s and no normal flight alerts; thresholds
/// 0.5–0.8 do as well, so 0.6 sits in the middle of the safe range rather than at its
/// edge. Fewer rows let one or two stray rows raise an alert.
pub const DEFAULT_WINDOW: usize = 5;
/// Default window length in seconds, at rates where that is more than [`DEFAULT_WINDOW`]
/// rows: 10 rows at 5 rows/s alert within 2 s of every fault the defaults see, with no
/// alert on a normal flight (docs/guide/eval.md, "Faster").
pub const DEFAULT_WINDOW_S: f64 = 2.0;

/// Rows of the default window at `rate_hz` rows per second.
pub fn default_rows_at(rate_hz: f64) -> usize {
    WindowLength::Seconds(DEFAULT_WINDOW_S)
        .rows_at(rate_hz)
        .max(DEFAULT_WINDOW)
}
/// Default share of anomalous rows in the window that raises an alert (see [`DEFAULT_WINDOW`]).
pub const DEFAULT_THRESHOLD: f64 = 0.6;
/// Default hysteresis: an alert clears when the window's share falls 0.3 below the
/// threshold (under 0.3 at the default 0.6). It only delays clearing: no alert is raised
/// sooner or later for it. On 0.2-s rows the real quad's pack, collapsing at take-off,
/// went in and out of its bound and broke one episode into two alerts 1.6 s apart
/// without it; 0.2 did not join them, 0.3 did.
pub const DEFAULT_HYSTERESIS: f64 = 0.3;

/// The hysteresis `wanted` at `threshold`, at most half the threshold: an alert must be
/// able to clear, so a threshold set low takes the hysteresis down with it.
pub fn hysteresis_at(threshold: f64, wanted: f64) -> f64 {
    wanted.min(threshold / 2.0)
}

/// The window every command starts with.
pub fn default_window() -> WindowConfig {
    WindowConfig {
        length: DEFAULT_WINDOW,
        threshold: DEFAULT_THRESHOLD,
        hysteresis: DEFAULT_HYSTERESIS,
        paced_length: DEFAULT_WINDOW,
    }
}

/// The window every command starts with, over rows of `rate_hz` a second.
pub fn default_window_at(rate_hz: f64) -> WindowConfig {
    WindowConfig {
        length: default_rows_at(rate_hz),
        ..default_window()
    }
}

/// Longest window in rows.
pub const MAX_WINDOW: usize = 10_000;

/// Rows of the window over evidence judged at a model's own pace
/// ([`WindowConfig::paced_length`]): `length` counted in that model's rows, as if the
/// stream were read at `model_rate_hz`.
pub fn paced_rows(length: Option<WindowLength>, model_rate_hz: Option<f64>) -> usize {
    model_rate_hz.map_or(DEFAULT_WINDOW, |r| WindowLength::rows_or_default(length, r))
}

/// A window's length as given: in rows, or in seconds (the same time at any row rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WindowLength {
    Rows(usize),
    Seconds(f64),
}

impl WindowLength {
    /// Parses `5` (rows) or `2s` / `1.5s` (seconds).
    ///
    /// # Errors
    /// Neither a whole number nor a number of seconds above 0.
    pub fn parse(s: &str) -> Result<WindowLength, String> {
        let s = s.trim();
        if let Some(secs) = s.strip_suffix('s') {
            return match secs.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(WindowLength::Seconds(v)),
                _ => Err(format!("`{s}` is not a number of seconds above 0")),
            };
        }
        s.parse::<usize>()
            .map(WindowLength::Rows)
            .map_err(|_| format!("`{s}` is neither a number of rows (5) nor of seconds (2s)"))
    }

    /// Rows of `length` at `rate_hz` rows per second, the default window when `None`.
    pub fn rows_or_default(length: Option<WindowLength>, rate_hz: f64) -> usize {
        length.map_or_else(|| default_rows_at(rate_hz), |l| l.rows_at(rate_hz))
    }

    /// Rows at `rate_hz` rows per second: at least one.
    pub fn rows_at(self, rate_hz: f64) -> usize {
        match self {
            WindowLength::Rows(n) => n,
            WindowLength::Seconds(s) => ((s * rate_hz).round() as usize).max(1),
        }
    }
}

impl std::fmt::Display for WindowLength {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WindowLength::Rows(n) => write!(f, "{n}"),
            WindowLength::Seconds(s) => write!(f, "{s}s"),
        }
    }
}

/// A window setting out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WindowError {
    #[error("the window must be 1 to {MAX_WINDOW} rows, not {0}")]
    Length(usize),
    #[error("the threshold must be above 0 and at most 1, not {0}")]
    Threshold(f64),
    #[error("the hysteresis must be at least 0 and below the threshold, not {0}")]
    Hysteresis(f64),
}

/// Window settings: an alert is raised when at least `threshold` of the last `length`
/// rows are anomalous, and cleared when the share drops below `threshold - hysteresis`.
///
/// Evidence judged once per row of a model's own length ([`Pace`]) is counted over the
/// last `paced_length` of those rows, apart from the evidence of every row: the window
/// those rows would have had, had the stream been read at the model's rate.
///
/// [`Pace`]: crate::judge::matrix::Pace
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowConfig {
    pub length: usize,
    pub threshold: f64,
    pub hysteresis: f64,
    pub paced_length: usize,
}

impl WindowConfig {
    pub fn new(
        length: usize,
        threshold: f64,
        hysteresis: f64,
    ) -> Result<WindowConfig, WindowError> {
        if length == 0 || length > MAX_WINDOW {
            return Err(WindowError::Length(length));
        }
        if !(threshold > 0.0 && threshold <= 1.0) {
            return Err(WindowError::Threshold(threshold));
        }
        if !(0.0..threshold).contains(&hysteresis) {
            return Err(WindowError::Hysteresis(hysteresis));
        }
        Ok(WindowConfig {
            length,
            threshold,
            hysteresis,
            paced_length: DEFAULT_WINDOW,
        })
    }

    /// The same settings, with learnt evidence judged at a model's pace counted over
    /// `rows` of that model's rows.
    ///
    /// # Errors
    /// `rows` is 0 or more than [`MAX_WINDOW`].
    pub fn with_paced_length(self, rows: usize) -> Result<WindowConfig, WindowError> {
        if rows == 0 || rows > MAX_WINDOW {
            return Err(WindowError::Length(rows));
        }
        Ok(WindowConfig {
            paced_length: rows,
            ..self
        })
    }
}

/// What raised an alert.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AlertKind {
    /// The sliding window over anomalous rows.
    Window,
    /// Raised at once, without a window: the vehicle fell silent (by the receiver's
    /// clock). Its reasons are the silent message types.
    Silence,
}

impl AlertKind {
    pub fn name(self) -> &'static str {
        match self {
            AlertKind::Window => "window",
            AlertKind::Silence => "silence",
        }
    }
}

/// An alert: when it was raised and cleared, the phases it spans, and what drove it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alert {
    pub kind: AlertKind,
    /// How serious it is: when raised, then the most serious it has become.
    pub severity: Severity,
    /// Row time at which it last became more serious while open ([`Change::Escalated`]);
    /// `None` if it never did.
    pub escalated: Option<f64>,
    /// Row time at which the window crossed the threshold.
    pub start: f64,
    /// Row time at which it fell back below; `None` while the alert is open.
    pub end: Option<f64>,
    /// Time of the first anomalous row in the window that raised it.
    pub onset: f64,
    pub phases: Vec<Phase>,
    /// Rule ids and model names with how many of the alert's rows each flagged.
    pub reasons: BTreeMap<String, usize>,
    /// Rows from the onset to the end (or, while open, to now).
    pub rows: usize,
    /// The top reasons in plain words, most serious first ([`summary`]); empty when
    /// the window was given bare verdicts ([`alerts_over`]).
    pub summary: Vec<String>,
    /// The autopilot's own warnings of the alert's moments, quoted.
    pub autopilot: Vec<TextEvent>,
}

impl Alert {
    /// The open alert made as serious as `severity`, if that is more than it is: then
    /// reported again, at row time `t`.
    fn escalate(&mut self, severity: Severity, t: f64) -> Option<Change> {
        if severity <= self.severity {
            return None;
        }
        self.severity = severity;
        self.escalated = Some(t);
        Some(Change::Escalated(self.clone()))
    }

    /// The alert in one line for a person: its summary, else its most frequent reason.
    pub fn headline(&self) -> String {
        if !self.summary.is_empty() {
            return self.summary.join("; ");
        }
        top_reason(&self.reasons).unwrap_or("anomaly").to_string()
    }
}

/// Where an alert stands when it is reported: just raised, just more serious than it
/// was, just cleared, or still open when the stream ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AlertState {
    Raised,
    Escalated,
    Cleared,
    Open,
}

impl AlertState {
    pub fn name(self) -> &'static str {
        match self {
            AlertState::Raised => "raised",
            AlertState::Escalated => "escalated",
            AlertState::Cleared => "cleared",
            AlertState::Open => "open",
        }
    }

    /// Whether the alert sounds in this state: just raised, or just more serious. That
    /// is what the exit code counts and what a ground station is told as the alert.
    pub fn sounds(self) -> bool {
        matches!(self, AlertState::Raised | AlertState::Escalated)
    }

    /// How a notifier files an alert in this state: sounding, it is as serious as the
    /// alert; its end is news.
    pub fn severity(self, alert: &Alert) -> Severity {
        if self.sounds() {
            alert.severity
        } else {
            Severity::Info
        }
    }
}

/// What one row did to the alert state.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    Raised(Alert),
    /// The open alert became more serious than it was raised or last reported as: a
    /// warning that an operator filtering on critical alerts has not seen turned critical
    /// (rates swinging, then the attitude lost).
    Escalated(Alert),
    Cleared(Alert),
}

impl Change {
    pub fn state(&self) -> AlertState {
        match self {
            Change::Raised(_) => AlertState::Raised,
            Change::Escalated(_) => AlertState::Escalated,
            Change::Cleared(_) => AlertState::Cleared,
        }
    }

    pub fn alert(&self) -> &Alert {
        match self {
            Change::Raised(a) | Change::Escalated(a) | Change::Cleared(a) => a,
        }
    }
}

/// Passes only the alerts at or above a severity (`--min-severity`): an alert raised below
/// it is not reported, and neither is its end.
#[derive(Debug, Clone)]
pub struct SeverityFilter {
    min: Severity,
    /// The alerts passed when raised, by kind and start, whose end is news.
    passed: Vec<(AlertKind, f64)>,
}

impl SeverityFilter {
    pub fn new(min: Severity) -> SeverityFilter {
        SeverityFilter {
            min,
            passed: Vec::new(),
        }
    }

    /// Whether `alert` in `state` is reported. An alert that grows serious enough while
    /// open is reported when it does (escalated), and then when it ends.
    pub fn pass(&mut self, alert: &Alert, state: AlertState) -> bool {
        let key = (alert.kind, alert.start);
        let was_passed = self.passed.contains(&key);
        match state {
            AlertState::Raised | AlertState::Escalated => {
                let pass = alert.severity >= self.min;
                if pass && !was_passed {
                    self.passed.push(key);
                }
                pass
            }
            AlertState::Cleared | AlertState::Open => {
                self.passed.retain(|k| *k != key);
                was_passed || alert.severity >= self.min
            }
        }
    }
}

/// One row's verdict as the window counts it, without the judged row: what `eval` and
/// the TUI keep of each row to recompute alerts ([`alerts_over`]).
#[derive(Debug, Clone, Copy)]
pub struct Verdict<'a> {
    pub t: f64,
    pub phase: Phase,
    /// The evidence judged every row flags it.
    pub anomalous: bool,
    /// On a row that closes a model row of a model judging at its own pace, whether the
    /// learnt evidence flags it ([`Decision::window_evidence`]).
    ///
    /// [`Decision::window_evidence`]: crate::judge::matrix::Decision::window_evidence
    pub paced: Option<bool>,
    /// The row raises the alert without waiting for the window ([`raises_at_once`]).
    pub at_once: bool,
    /// The rule ids and model names that flagged it.
    pub reasons: &'a [&'a str],
}

/// Whether a judged row raises its alert at once: armed, it broke a rule marked
/// `at_once`, evidence that one reading cannot make ([`Rule::at_once`]).
///
/// [`Rule::at_once`]: crate::judge::rules::Rule::at_once
pub fn raises_at_once(j: &Judged) -> bool {
    j.row.armed == Some(true) && j.decision.violations.iter().any(|v| v.at_once)
}

#[derive(Debug, Clone)]
struct Slot {
    t: f64,
    anomalous: bool,
    paced: Option<bool>,
    /// The row raises the alert without the window ([`raises_at_once`]).
    at_once: bool,
    phase: Phase,
    reasons: Vec<String>,
    findings: Vec<Finding>,
    texts: Vec<TextEvent>,
}

impl Slot {
    /// Either count flags the row.
    fn flagged(&self) -> bool {
        self.anomalous || self.paced == Some(true)
    }
}

/// An alert raised at once, open while any of its conditions holds.
#[derive(Debug, Clone)]
struct Immediate {
    alert: Alert,
    holding: BTreeSet<String>,
}

/// The sliding window over anomalous rows, and the alerts raised without it.
#[derive(Debug, Clone)]
pub struct Window {
    config: WindowConfig,
    slots: VecDeque<Slot>,
    anomalous: usize,
    /// The last verdicts of learnt evidence judged at a model's pace (row time, flagged),
    /// and how many of them flagged.
    paced: VecDeque<(f64, bool)>,
    paced_anomalous: usize,
    open: Option<Alert>,
    /// The open alert's reasons as they accumulate.
    summary: Summary,
    immediate: Vec<Immediate>,
}

impl Window {
    pub fn new(config: WindowConfig) -> Window {
        Window {
            config,
            slots: VecDeque::with_capacity(config.length),
            anomalous: 0,
            paced: VecDeque::with_capacity(config.paced_length),
            paced_anomalous: 0,
            open: None,
            summary: Summary::default(),
            immediate: Vec::new(),
        }
    }

    /// Raises an alert of `kind` at once (no window) because `condition` holds from row
    /// time `t` (it began at `onset`); while that alert is open, a further condition is
    /// added to it and raises nothing new.
    pub fn raise_now(
        &mut self,
        kind: AlertKind,
        condition: &str,
        t: f64,
        onset: f64,
        phase: Phase,
        severity: Severity,
    ) -> Option<Change> {
        if let Some(open) = self.immediate.iter_mut().find(|i| i.alert.kind == kind) {
            open.holding.insert(condition.to_string());
            *open.alert.reasons.entry(condition.to_string()).or_default() += 1;
            if !open.alert.phases.contains(&phase) {
                open.alert.phases.push(phase);
            }
            return open.alert.escalate(severity, t);
        }
        let alert = Alert {
            kind,
            severity,
            escalated: None,
            start: t,
            end: None,
            onset,
            phases: vec![phase],
            reasons: BTreeMap::from([(condition.to_string(), 1)]),
            rows: 0,
            summary: Vec::new(),
            autopilot: Vec::new(),
        };
        self.immediate.push(Immediate {
            alert: alert.clone(),
            holding: BTreeSet::from([condition.to_string()]),
        });
        Some(Change::Raised(alert))
    }

    /// `condition` of the open alert of `kind` no longer holds (at row time `t`); the
    /// alert clears when none of its conditions does.
    pub fn clear_now(&mut self, kind: AlertKind, condition: &str, t: f64) -> Option<Change> {
        let i = self.immediate.iter().position(|i| i.alert.kind == kind)?;
        let open = &mut self.immediate[i];
        open.holding.remove(condition);
        if !open.holding.is_empty() {
            return None;
        }
        let mut done = self.immediate.remove(i).alert;
        done.end = Some(t.max(done.start));
        Some(Change::Cleared(done))
    }

    /// A watched vehicle message fell silent or spoke again: the silence alert, raised
    /// at once and critical (a vehicle that says nothing cannot be judged at all), open
    /// while any watched message is silent.
    pub fn silence(&mut self, s: &Silence, phase: Phase) -> Option<Change> {
        let condition = silence_reason(s.message);
        if s.began {
            self.raise_now(
                AlertKind::Silence,
                &condition,
                s.at_t,
                s.since_t,
                phase,
                Severity::Critical,
            )
        } else {
            self.clear_now(AlertKind::Silence, &condition, s.at_t)
        }
    }

    /// Ends the stream: every alert still open (the window's first, then those raised at
    /// once), each with `end` = None.
    pub fn finish_all(&mut self) -> Vec<Alert> {
        let mut out: Vec<Alert> = self.open.take().into_iter().collect();
        out.extend(self.immediate.drain(..).map(|i| i.alert));
        out
    }

    pub fn config(&self) -> WindowConfig {
        self.config
    }

    /// Share of anomalous rows among the last `length` (rows not yet seen count as normal,
    /// so a single anomalous first row raises an alert only if it alerts at once), or of
    /// the last `paced_length` verdicts of learnt evidence judged at a model's pace,
    /// whichever is fuller.
    pub fn share(&self) -> f64 {
        self.row_share().max(self.paced_share())
    }

    fn row_share(&self) -> f64 {
        self.anomalous as f64 / self.config.length as f64
    }

    fn paced_share(&self) -> f64 {
        self.paced_anomalous as f64 / self.config.paced_length as f64
    }

    pub fn open_alert(&self) -> Option<&Alert> {
        self.open.as_ref()
    }

    /// Feeds one row's bare verdict. An alert raised from bare verdicts has no summary
    /// and is a warning.
    pub fn push(&mut self, v: Verdict<'_>) -> Option<Change> {
        self.push_slot(Slot {
            t: v.t,
            anomalous: v.anomalous,
            paced: v.paced,
            at_once: v.at_once,
            phase: v.phase,
            reasons: v.reasons.iter().map(|r| (*r).to_string()).collect(),
            findings: Vec::new(),
            texts: Vec::new(),
        })
    }

    /// Feeds one judged row: its alert, if it raises one, says in words why and is as
    /// serious as its most serious reason. An armed row that breaks an `at_once` rule
    /// raises the alert without waiting for the window, and keeps it open.
    pub fn push_judged(&mut self, j: &Judged) -> Option<Change> {
        let (anomalous, paced) = j.decision.window_evidence();
        self.push_slot(Slot {
            t: j.row.t,
            anomalous,
            paced,
            at_once: raises_at_once(j),
            phase: j.row.phase,
            reasons: j
                .decision
                .reasons()
                .iter()
                .map(|r| (*r).to_string())
                .collect(),
            findings: if j.decision.anomalous() {
                summary::findings(j)
            } else {
                Vec::new()
            },
            texts: j.row.events.clone(),
        })
    }

    fn push_slot(&mut self, slot: Slot) -> Option<Change> {
        let (t, phase, at_once, anomalous, paced) =
            (slot.t, slot.phase, slot.at_once, slot.anomalous, slot.paced);
        self.anomalous += usize::from(anomalous);
        self.slots.push_back(slot);
        if self.slots.len() > self.config.length {
            if let Some(old) = self.slots.pop_front() {
                self.anomalous -= usize::from(old.anomalous);
            }
        }
        if let Some(flagged) = paced {
            self.paced_anomalous += usize::from(flagged);
            self.paced.push_back((t, flagged));
            if self.paced.len() > self.config.paced_length {
                if let Some((_, old)) = self.paced.pop_front() {
                    self.paced_anomalous -= usize::from(old);
                }
            }
        }
        for i in &mut self.immediate {
            i.alert.rows += 1;
        }
        let threshold = self.config.threshold;
        let raises = (anomalous && (self.row_share() >= threshold || at_once))
            || (paced == Some(true) && self.paced_share() >= threshold);
        let clears = self.share() < threshold - self.config.hysteresis && !at_once;
        let newest = self.slots.back()?;
        match self.open.as_mut() {
            Some(alert) => {
                // The row that clears the alert is not part of it; a row that would raise
                // it at once keeps it open.
                if clears {
                    let mut done = self.open.take()?;
                    done.end = Some(t);
                    return Some(Change::Cleared(done));
                }
                alert.rows += 1;
                if !alert.phases.contains(&phase) {
                    alert.phases.push(phase);
                }
                let reasons: Vec<&str> = newest.reasons.iter().map(String::as_str).collect();
                count_reasons(&mut alert.reasons, &reasons);
                self.summary.add(&newest.findings);
                self.summary.add_texts(&newest.texts);
                sync_words(alert, &self.summary);
                self.summary.severity().and_then(|s| alert.escalate(s, t))
            }
            None if raises => {
                // The alert is about every anomalous row of the window that raised it.
                let first = self
                    .slots
                    .iter()
                    .position(Slot::flagged)
                    .unwrap_or(self.slots.len() - 1);
                // Learnt evidence at a model's pace may have flagged before the rows kept.
                let paced_onset = self.paced.iter().find(|p| p.1).map(|p| p.0);
                let onset = paced_onset.map_or(self.slots[first].t, |p| p.min(self.slots[first].t));
                let mut alert = Alert {
                    kind: AlertKind::Window,
                    severity: Severity::Warning,
                    escalated: None,
                    start: t,
                    end: None,
                    onset,
                    phases: Vec::new(),
                    reasons: BTreeMap::new(),
                    rows: self.slots.len() - first,
                    summary: Vec::new(),
                    autopilot: Vec::new(),
                };
                self.summary = Summary::default();
                // The autopilot's texts of the whole window, the rows before the onset
                // included: its own warning often comes first.
                for slot in &self.slots {
                    self.summary.add_texts(&slot.texts);
                }
                for slot in self.slots.iter().filter(|s| s.flagged()) {
                    if !alert.phases.contains(&slot.phase) {
                        alert.phases.push(slot.phase);
                    }
                    for r in &slot.reasons {
                        *alert.reasons.entry(r.clone()).or_default() += 1;
                    }
                    self.summary.add(&slot.findings);
                }
                sync_summary(&mut alert, &self.summary);
                self.open = Some(alert.clone());
                Some(Change::Raised(alert))
            }
            None => None,
        }
    }

    /// Ends the stream: an alert still open stays open (`end` = None) and is returned.
    pub fn finish(&mut self) -> Option<Alert> {
        self.open.take()
    }
}

/// Puts the summary so far into the alert: its words, its quotes and its severity (an
/// alert given no findings stays a warning).
fn sync_summary(alert: &mut Alert, summary: &Summary) {
    sync_words(alert, summary);
    if let Some(s) = summary.severity() {
        alert.severity = s;
    }
}

/// Puts the summary's words and quotes into the alert.
fn sync_words(alert: &mut Alert, summary: &Summary) {
    alert.summary = summary.reasons();
    alert.autopilot = summary.texts().to_vec();
}

/// Gives an alert computed from bare verdicts ([`alerts_over`]) its summary, quotes and
/// severity, from the judged rows of its span (onset to end) — what the alert would have
/// said had the window been fed those rows ([`Window::push_judged`]).
pub fn summarise<'a>(alert: &mut Alert, span: impl IntoIterator<Item = &'a Judged>) {
    let mut summary = Summary::default();
    for j in span {
        summary.add_texts(&j.row.events);
        if j.decision.anomalous() {
            summary.add(&summary::findings(j));
        }
    }
    sync_summary(alert, &summary);
}

/// Counts reasons without allocating a key for one already counted: the TUI recomputes
/// every alert of an hour-long log when its threshold slider moves.
fn count_reasons(map: &mut BTreeMap<String, usize>, reasons: &[&str]) {
    for r in reasons {
        match map.get_mut(*r) {
            Some(n) => *n += 1,
            None => {
                map.insert((*r).to_string(), 1);
            }
        }
    }
}

/// Runs the window over a whole sequence of verdicts at once (for `eval` and for the TUI,
/// which recomputes alerts when the threshold moves). Returns every alert, the last one
/// possibly open.
pub fn alerts_over<'a>(
    config: WindowConfig,
    rows: impl IntoIterator<Item = Verdict<'a>>,
) -> Vec<Alert> {
    let mut w = Window::new(config);
    let mut out = Vec::new();
    for v in rows {
        if let Some(Change::Cleared(a)) = w.push(v) {
            out.push(a);
        }
    }
    out.extend(w.finish());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(n: usize, t: f64, h: f64) -> WindowConfig {
        WindowConfig::new(n, t, h).expect("valid")
    }

    /// A verdict that waits for the window.
    fn verdict<'a>(t: f64, phase: Phase, anomalous: bool, reasons: &'a [&'a str]) -> Verdict<'a> {
        Verdict {
            t,
            phase,
            anomalous,
            paced: None,
            at_once: false,
            reasons,
        }
    }

    fn run(config: WindowConfig, seq: &[bool]) -> Vec<Alert> {
        alerts_over(
            config,
            seq.iter()
                .enumerate()
                .map(|(i, &a)| verdict(i as f64, Phase::OnMission, a, &[])),
        )
    }

    #[test]
    fn raises_when_the_share_reaches_the_threshold_and_clears_below() {
        let alerts = run(
            cfg(5, 0.6, 0.0),
            &[false, true, true, true, false, false, false, false, false],
        );
        assert_eq!(alerts.len(), 1);
        assert_eq!(
            alerts[0].start, 3.0,
            "third anomalous row of five reaches 0.6"
        );
        assert_eq!(alerts[0].onset, 1.0);
        // The window slides: rows 1..3 anomalous until row 6 pushes row 1 out.
        assert_eq!(alerts[0].end, Some(6.0));
    }

    #[test]
    fn isolated_anomalies_do_not_alert() {
        let seq: Vec<bool> = (0..100).map(|i| i % 7 == 0).collect();
        assert!(run(cfg(5, 0.6, 0.0), &seq).is_empty());
    }

    #[test]
    fn hysteresis_holds_the_alert_until_the_share_drops_further() {
        let seq = [
            true, true, true, true, false, true, false, false, false, false, false,
        ];
        let plain = run(cfg(5, 0.6, 0.0), &seq);
        let held = run(cfg(5, 0.6, 0.2), &seq);
        assert_eq!(plain.len(), 1);
        assert_eq!(held.len(), 1);
        assert!(
            held[0].end.unwrap() > plain[0].end.unwrap(),
            "{plain:?} vs {held:?}"
        );
    }

    #[test]
    fn window_shorter_than_the_log_and_longer_than_the_log() {
        let seq = [true; 3];
        assert_eq!(
            run(cfg(2, 1.0, 0.0), &seq).len(),
            1,
            "window of 2 fills within the log"
        );
        assert!(
            run(cfg(10, 0.5, 0.0), &seq).is_empty(),
            "3 of 10 never reaches half"
        );
        let open = run(cfg(2, 1.0, 0.0), &seq);
        assert_eq!(open[0].end, None, "still open when the log ends");
    }

    #[test]
    fn empty_log_has_no_alerts() {
        assert!(run(cfg(5, 0.6, 0.0), &[]).is_empty());
    }

    #[test]
    fn alert_collects_phases_and_reasons() {
        let mut w = Window::new(cfg(2, 0.5, 0.0));
        assert!(matches!(
            w.push(verdict(0.0, Phase::OnMission, true, &["R1"])),
            Some(Change::Raised(_))
        ));
        w.push(verdict(1.0, Phase::ReturnToOrigin, true, &["R1", "lof"]));
        let Some(Change::Cleared(a)) = w
            .push(verdict(2.0, Phase::ReturnToOrigin, false, &[]))
            .or(w.push(verdict(3.0, Phase::Landing, false, &[])))
        else {
            panic!("cleared")
        };
        assert_eq!(a.phases, vec![Phase::OnMission, Phase::ReturnToOrigin]);
        assert_eq!(a.reasons.get("R1"), Some(&2));
        assert_eq!(a.reasons.get("lof"), Some(&1));
    }

    #[test]
    fn a_raised_alert_names_every_anomalous_row_of_its_window() {
        let mut w = Window::new(cfg(3, 0.6, 0.0));
        assert_eq!(w.push(verdict(0.0, Phase::Takeoff, true, &["R1"])), None);
        assert_eq!(w.push(verdict(1.0, Phase::Takeoff, false, &[])), None);
        let Some(Change::Raised(a)) = w.push(verdict(2.0, Phase::OnMission, true, &["lof"])) else {
            panic!("raised")
        };
        assert_eq!((a.onset, a.start, a.rows), (0.0, 2.0, 3));
        assert_eq!(a.phases, vec![Phase::Takeoff, Phase::OnMission]);
        assert_eq!(a.reasons.keys().collect::<Vec<_>>(), vec!["R1", "lof"]);
    }

    #[test]
    fn a_row_that_raises_at_once_needs_no_window_and_keeps_its_alert_open() {
        let mut w = Window::new(cfg(10, 0.6, 0.3));
        assert_eq!(w.push(verdict(0.0, Phase::OnMission, false, &[])), None);
        let urgent = Verdict {
            at_once: true,
            ..verdict(0.2, Phase::OnMission, true, &["domain.baro-healthy"])
        };
        let Some(Change::Raised(a)) = w.push(urgent) else {
            panic!("raised by the first anomalous row of ten")
        };
        assert_eq!((a.onset, a.start), (0.2, 0.2));
        // Two rows of ten are under the hysteresis; the condition holding keeps it open.
        assert_eq!(w.push(Verdict { t: 0.4, ..urgent }), None);
        let Some(Change::Cleared(a)) = w.push(verdict(0.6, Phase::OnMission, false, &[])) else {
            panic!("cleared once no row holds it open and the share is low")
        };
        assert_eq!(a.reasons.get("domain.baro-healthy"), Some(&2));
    }

    #[test]
    fn only_an_armed_row_raises_at_once() {
        use crate::judge::matrix::{Decision, Violation};
        use crate::telemetry::Row;
        let judged = |armed: Option<bool>, at_once: bool| {
            let mut row = Row::empty(1.0);
            row.armed = armed;
            let broken = Violation {
                at_once,
                ..Violation::of("baro_healthy", 0.0, 1.0, Severity::Critical)
            };
            Judged {
                row,
                decision: Decision::by_rules(vec![broken]),
            }
        };
        assert!(raises_at_once(&judged(Some(true), true)));
        // Sensors settle on the ground after boot; no one is at risk there yet.
        assert!(!raises_at_once(&judged(Some(false), true)));
        assert!(!raises_at_once(&judged(None, true)));
        assert!(!raises_at_once(&judged(Some(true), false)));
    }

    /// An armed row at `t` breaking `broken`, judged by rules alone.
    fn judged_breaking(t: f64, broken: Vec<crate::judge::matrix::Violation>) -> Judged {
        let mut row = crate::telemetry::Row::empty(t);
        row.armed = Some(true);
        row.phase = Phase::OnMission;
        Judged {
            row,
            decision: crate::judge::matrix::Decision::by_rules(broken),
        }
    }

    #[test]
    fn an_open_alert_that_turns_critical_is_reported_again_once() {
        use crate::judge::matrix::Violation;
        let shaking = || vec![Violation::of("vibration_z", 70.0, 60.0, Severity::Warning)];
        let lost = || {
            let mut v = shaking();
            v.push(Violation::of("roll_error", 0.6, 0.35, Severity::Critical));
            v
        };
        let mut w = Window::new(cfg(3, 0.6, 0.3));
        assert_eq!(w.push_judged(&judged_breaking(0.0, shaking())), None);
        let Some(Change::Raised(raised)) = w.push_judged(&judged_breaking(0.2, shaking())) else {
            panic!("raised by two of three rows")
        };
        assert_eq!(
            (raised.severity, raised.escalated),
            (Severity::Warning, None)
        );
        let Some(Change::Escalated(now)) = w.push_judged(&judged_breaking(0.4, lost())) else {
            panic!("reported again when a critical rule breaks")
        };
        assert_eq!(now.severity, Severity::Critical);
        assert_eq!(
            (now.start, now.escalated),
            (0.2, Some(0.4)),
            "the same alert"
        );
        assert_eq!(AlertState::Escalated.severity(&now), Severity::Critical);
        assert_eq!(
            w.push_judged(&judged_breaking(0.6, lost())),
            None,
            "critical already"
        );
        // Filtering on critical, the operator hears of it when it turns critical and
        // when it ends.
        let mut critical = SeverityFilter::new(Severity::Critical);
        assert!(!critical.pass(&raised, AlertState::Raised));
        assert!(critical.pass(&now, AlertState::Escalated));
        let mut done = now.clone();
        done.end = Some(1.0);
        assert!(critical.pass(&done, AlertState::Cleared));
    }

    /// 0.2-s rows; every fifth closes a one-second model row and carries `learnt`.
    fn paced_run(defaults: &[bool], learnt: &[bool]) -> Vec<Alert> {
        let cfg = cfg(10, 0.6, 0.3).with_paced_length(5).expect("valid");
        alerts_over(
            cfg,
            defaults.iter().enumerate().map(|(i, &a)| Verdict {
                paced: (i % 5 == 0).then(|| learnt[i / 5]),
                ..verdict(i as f64 * 0.2, Phase::OnMission, a, &[])
            }),
        )
    }

    #[test]
    fn learnt_evidence_at_a_models_pace_is_counted_over_its_own_rows() {
        let quiet = [false; 40];
        // Three of five one-second verdicts raise, at the third; two do not.
        let a = paced_run(
            &quiet,
            &[false, true, true, true, false, false, false, false],
        );
        assert_eq!(a.len(), 1);
        assert_eq!((a[0].onset, a[0].start), (1.0, 3.0));
        assert!(
            paced_run(
                &quiet,
                &[true, true, false, false, false, false, false, false]
            )
            .is_empty()
        );
        // Alone, the defaults' rows raise by their own count: six of ten.
        let mut defaults = [false; 40];
        defaults[10..16].fill(true);
        let a = paced_run(&defaults, &[false; 8]);
        assert_eq!(a[0].start, 3.0);
        // Neither count adds to the other: five of ten rows and two of five verdicts
        // raise nothing.
        let mut defaults = [false; 40];
        defaults[11..15].fill(true);
        defaults[16] = true;
        assert!(
            paced_run(
                &defaults,
                &[false, false, true, true, false, false, false, false]
            )
            .is_empty()
        );
    }

    #[test]
    fn a_window_in_seconds_is_the_same_time_at_any_rate() {
        assert_eq!(WindowLength::parse("5"), Ok(WindowLength::Rows(5)));
        let two = WindowLength::parse("2s").expect("seconds");
        assert_eq!((two.rows_at(1.0), two.rows_at(5.0)), (2, 10));
        assert_eq!(WindowLength::parse("0.1s").map(|w| w.rows_at(1.0)), Ok(1));
        assert!(WindowLength::parse("-1s").is_err());
        assert!(WindowLength::parse("2 rows").is_err());
        assert_eq!(WindowLength::Rows(5).rows_at(5.0), 5);
    }

    #[test]
    fn bad_settings_are_refused_with_the_reason() {
        assert!(
            WindowConfig::new(0, 0.5, 0.0)
                .unwrap_err()
                .to_string()
                .contains("1 to 10000")
        );
        assert!(
            WindowConfig::new(5, 1.5, 0.0)
                .unwrap_err()
                .to_string()
                .contains("threshold")
        );
        assert!(
            WindowConfig::new(5, 0.5, 0.5)
                .unwrap_err()
                .to_string()
                .contains("hysteresis")
        );
        assert!(WindowConfig::new(5, f64::NAN, 0.0).is_err());
    }

    #[test]
    fn the_severity_filter_passes_an_alert_and_its_end_or_neither() {
        let mut a = Alert {
            kind: AlertKind::Window,
            severity: Severity::Warning,
            escalated: None,
            start: 10.0,
            end: None,
            onset: 9.0,
            phases: vec![Phase::OnMission],
            reasons: BTreeMap::new(),
            rows: 2,
            summary: Vec::new(),
            autopilot: Vec::new(),
        };
        let mut critical = SeverityFilter::new(Severity::Critical);
        assert!(!critical.pass(&a, AlertState::Raised));
        assert!(!critical.pass(&a, AlertState::Cleared));
        let mut warning = SeverityFilter::new(Severity::Warning);
        assert!(warning.pass(&a, AlertState::Raised));
        assert!(warning.pass(&a, AlertState::Cleared));
        a.severity = Severity::Info;
        assert!(!warning.pass(&a, AlertState::Raised));
        assert!(SeverityFilter::new(Severity::Info).pass(&a, AlertState::Raised));
    }

    #[test]
    fn an_immediate_alert_is_open_while_any_condition_holds() {
        let mut w = Window::new(cfg(5, 0.6, 0.0));
        let Some(Change::Raised(a)) = w.raise_now(
            AlertKind::Silence,
            "HEARTBEAT",
            3.0,
            0.0,
            Phase::OnMission,
            Severity::Critical,
        ) else {
            panic!("raised at once")
        };
        assert_eq!(
            (a.kind, a.severity, a.start, a.onset),
            (AlertKind::Silence, Severity::Critical, 3.0, 0.0)
        );
        assert_eq!(
            w.raise_now(
                AlertKind::Silence,
                "ATTITUDE",
                3.5,
                0.5,
                Phase::OnMission,
                Severity::Critical
            ),
            None,
            "one alert for the silent vehicle"
        );
        assert_eq!(w.clear_now(AlertKind::Silence, "HEARTBEAT", 40.0), None);
        // The sliding window is not touched by it.
        assert_eq!(w.push(verdict(41.0, Phase::OnMission, false, &[])), None);
        let Some(Change::Cleared(a)) = w.clear_now(AlertKind::Silence, "ATTITUDE", 41.5) else {
            panic!("cleared when the last condition ends")
        };
        assert_eq!(a.end, Some(41.5));
        // Notifiers file it as critical when raised; its end is news.
        assert_eq!(AlertState::Raised.severity(&a), Severity::Critical);
        assert_eq!(AlertState::Cleared.severity(&a), Severity::Info);
        assert_eq!(
            a.reasons.keys().collect::<Vec<_>>(),
            ["ATTITUDE", "HEARTBEAT"]
        );
        assert!(w.finish_all().is_empty());
    }
}
