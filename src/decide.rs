//! The verdict: the paper's decision matrix per row, and the sliding window that turns
//! anomalous rows into alerts.

use std::collections::{BTreeMap, VecDeque};

use serde::Serialize;

use crate::telemetry::{Phase, Row};

/// A broken rule as the decision records it: what was measured, the bound it crossed, and
/// by how much (in the field's unit). This is the record of the versioned JSON schema;
/// the rule engine's own [`crate::rules::Violation`] also carries indices and enums that
/// may change without changing the schema.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    pub rule: String,
    /// The field (or message, for latency and gap rules) the rule is about.
    pub subject: String,
    pub value: f64,
    pub bound: f64,
    pub distance: f64,
    pub severity: String,
    /// The rule's sentence filled in, e.g. "throttle 12 % below 31 % while ON MISSION".
    pub text: String,
}

impl From<&crate::rules::Violation> for Violation {
    fn from(v: &crate::rules::Violation) -> Violation {
        Violation {
            rule: v.rule_id.clone(),
            subject: v.subject.clone(),
            value: v.value,
            bound: v.bound,
            distance: v.distance,
            severity: v.severity.name().to_string(),
            text: v.sentence.clone(),
        }
    }
}

/// One detector's vote on a row (the schema's record of [`crate::ensemble::Vote`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Vote {
    pub model: String,
    pub score: f64,
    pub threshold: f64,
    pub anomalous: bool,
}

impl From<&crate::ensemble::Vote> for Vote {
    fn from(v: &crate::ensemble::Vote) -> Vote {
        Vote {
            model: v.model.to_string(),
            score: v.score,
            threshold: v.threshold,
            anomalous: v.anomalous,
        }
    }
}

/// Everything that was decided about one row, with its reasons.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    pub cell: Cell,
    pub violations: Vec<Violation>,
    pub rules_checked: usize,
    /// Rules of the row's scope that lacked a field: neither broken nor kept.
    pub rules_not_checked: usize,
    pub votes: Vec<Vote>,
    pub ensemble_anomalous: bool,
    /// Why the ensemble could not score the row (a missing or non-finite feature).
    pub not_scored: Option<String>,
}

impl Decision {
    pub fn anomalous(&self) -> bool {
        self.cell.anomalous()
    }

    /// Rule ids and the names of models that voted anomaly: what an alert reports.
    pub fn reasons(&self) -> Vec<&str> {
        let mut r: Vec<&str> = self.violations.iter().map(|v| v.rule.as_str()).collect();
        if self.ensemble_anomalous {
            r.extend(
                self.votes
                    .iter()
                    .filter(|v| v.anomalous)
                    .map(|v| v.model.as_str()),
            );
        }
        r
    }
}

/// A row and its decision: what `check` prints and the TUI shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Judged {
    pub row: Row,
    pub decision: Decision,
}

/// The decision matrix's four cells, plus rows that could not be judged at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cell {
    /// No rule broken, the ensemble's majority says normal.
    Normal,
    /// Rule(s) broken, the ensemble says normal.
    RuleBroken,
    /// No rule broken, the ensemble's majority says anomaly.
    EnsembleAnomaly,
    /// Both say anomaly.
    Both,
    /// No rule could be checked and the ensemble could not score the row.
    NotJudged,
}

impl Cell {
    /// The matrix: anomalous when either side says so.
    pub fn of(rule_broken: bool, ensemble_anomaly: bool, judged: bool) -> Cell {
        match (rule_broken, ensemble_anomaly) {
            (true, true) => Cell::Both,
            (true, false) => Cell::RuleBroken,
            (false, true) => Cell::EnsembleAnomaly,
            (false, false) if judged => Cell::Normal,
            (false, false) => Cell::NotJudged,
        }
    }

    pub fn anomalous(self) -> bool {
        matches!(self, Cell::RuleBroken | Cell::EnsembleAnomaly | Cell::Both)
    }

    pub fn name(self) -> &'static str {
        match self {
            Cell::Normal => "normal",
            Cell::RuleBroken => "rule_broken",
            Cell::EnsembleAnomaly => "ensemble_anomaly",
            Cell::Both => "both",
            Cell::NotJudged => "not_judged",
        }
    }
}

/// Default window length in rows. TO BE MEASURED: a placeholder until the evaluation
/// (issue on eval) picks the value from held-back flights; every command takes it from here.
pub const DEFAULT_WINDOW: usize = 5;
/// Default share of anomalous rows in the window that raises an alert. TO BE MEASURED, as
/// [`DEFAULT_WINDOW`].
pub const DEFAULT_THRESHOLD: f64 = 0.6;
/// Default hysteresis below the threshold before an alert clears. TO BE MEASURED.
pub const DEFAULT_HYSTERESIS: f64 = 0.0;

/// The window every command starts with.
pub fn default_window() -> WindowConfig {
    WindowConfig {
        length: DEFAULT_WINDOW,
        threshold: DEFAULT_THRESHOLD,
        hysteresis: DEFAULT_HYSTERESIS,
    }
}

/// Window settings: an alert is raised when at least `threshold` of the last `length`
/// rows are anomalous, and cleared when the share drops below `threshold - hysteresis`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowConfig {
    pub length: usize,
    pub threshold: f64,
    pub hysteresis: f64,
}

impl WindowConfig {
    pub fn new(length: usize, threshold: f64, hysteresis: f64) -> Result<WindowConfig, String> {
        if length == 0 || length > 10_000 {
            return Err(format!("the window must be 1 to 10000 rows, not {length}"));
        }
        if !(threshold > 0.0 && threshold <= 1.0) {
            return Err(format!(
                "the threshold must be above 0 and at most 1, not {threshold}"
            ));
        }
        if !(0.0..threshold).contains(&hysteresis) {
            return Err(format!(
                "the hysteresis must be at least 0 and below the threshold, not {hysteresis}"
            ));
        }
        Ok(WindowConfig {
            length,
            threshold,
            hysteresis,
        })
    }
}

/// An alert: when it was raised and cleared, the phases it spans, and what drove it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alert {
    /// Row time at which the window crossed the threshold.
    pub start: f64,
    /// Row time at which it fell back below; `None` while the alert is open.
    pub end: Option<f64>,
    /// Time of the first anomalous row in the window that raised it.
    pub onset: f64,
    pub phases: Vec<Phase>,
    /// Rule ids and model names with how many of the alert's rows each flagged.
    pub reasons: BTreeMap<String, usize>,
    pub rows: usize,
}

/// What one row did to the alert state.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    Raised(Alert),
    Cleared(Alert),
}

#[derive(Debug, Clone)]
struct Slot {
    t: f64,
    anomalous: bool,
}

/// The sliding window over anomalous rows.
#[derive(Debug, Clone)]
pub struct Window {
    config: WindowConfig,
    slots: VecDeque<Slot>,
    anomalous: usize,
    open: Option<Alert>,
}

impl Window {
    pub fn new(config: WindowConfig) -> Window {
        Window {
            config,
            slots: VecDeque::with_capacity(config.length),
            anomalous: 0,
            open: None,
        }
    }

    pub fn config(&self) -> WindowConfig {
        self.config
    }

    /// Share of anomalous rows among the last `length` (rows not yet seen count as normal,
    /// so a single anomalous first row cannot raise an alert on its own).
    pub fn share(&self) -> f64 {
        self.anomalous as f64 / self.config.length as f64
    }

    pub fn open_alert(&self) -> Option<&Alert> {
        self.open.as_ref()
    }

    /// Feeds one row's verdict; `reasons` are the rule ids and model names that flagged it.
    pub fn push(
        &mut self,
        t: f64,
        phase: Phase,
        anomalous: bool,
        reasons: &[&str],
    ) -> Option<Change> {
        self.slots.push_back(Slot { t, anomalous });
        self.anomalous += anomalous as usize;
        if self.slots.len() > self.config.length {
            if let Some(old) = self.slots.pop_front() {
                self.anomalous -= old.anomalous as usize;
            }
        }
        let share = self.share();
        match self.open.as_mut() {
            Some(alert) => {
                // The row that clears the alert is not part of it.
                if share < self.config.threshold - self.config.hysteresis {
                    let mut done = self.open.take()?;
                    done.end = Some(t);
                    return Some(Change::Cleared(done));
                }
                alert.rows += 1;
                if !alert.phases.contains(&phase) {
                    alert.phases.push(phase);
                }
                for r in reasons {
                    *alert.reasons.entry((*r).to_string()).or_default() += 1;
                }
                None
            }
            None if share >= self.config.threshold && anomalous => {
                let onset = self.slots.iter().find(|s| s.anomalous).map_or(t, |s| s.t);
                let mut reasons_map = BTreeMap::new();
                for r in reasons {
                    *reasons_map.entry((*r).to_string()).or_default() += 1;
                }
                let alert = Alert {
                    start: t,
                    end: None,
                    onset,
                    phases: vec![phase],
                    reasons: reasons_map,
                    rows: 1,
                };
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

/// Runs the window over a whole sequence of verdicts at once (for `eval` and for the TUI,
/// which recomputes alerts when the threshold moves). Returns every alert, the last one
/// possibly open.
pub fn alerts_over<'a>(
    config: WindowConfig,
    rows: impl IntoIterator<Item = (f64, Phase, bool, &'a [&'a str])>,
) -> Vec<Alert> {
    let mut w = Window::new(config);
    let mut out = Vec::new();
    for (t, phase, anomalous, reasons) in rows {
        if let Some(Change::Cleared(a)) = w.push(t, phase, anomalous, reasons) {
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

    fn run(config: WindowConfig, seq: &[bool]) -> Vec<Alert> {
        alerts_over(
            config,
            seq.iter()
                .enumerate()
                .map(|(i, &a)| (i as f64, Phase::OnMission, a, &[][..])),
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
            w.push(0.0, Phase::OnMission, true, &["R1"]),
            Some(Change::Raised(_))
        ));
        w.push(1.0, Phase::ReturnToOrigin, true, &["R1", "lof"]);
        let Some(Change::Cleared(a)) = w.push(2.0, Phase::ReturnToOrigin, false, &[]).or(w.push(
            3.0,
            Phase::Landing,
            false,
            &[],
        )) else {
            panic!("cleared")
        };
        assert_eq!(a.phases, vec![Phase::OnMission, Phase::ReturnToOrigin]);
        assert_eq!(a.reasons.get("R1"), Some(&2));
        assert_eq!(a.reasons.get("lof"), Some(&1));
    }

    #[test]
    fn bad_settings_are_refused_with_the_reason() {
        assert!(
            WindowConfig::new(0, 0.5, 0.0)
                .unwrap_err()
                .contains("1 to 10000")
        );
        assert!(
            WindowConfig::new(5, 1.5, 0.0)
                .unwrap_err()
                .contains("threshold")
        );
        assert!(
            WindowConfig::new(5, 0.5, 0.5)
                .unwrap_err()
                .contains("hysteresis")
        );
        assert!(WindowConfig::new(5, f64::NAN, 0.0).is_err());
    }

    #[test]
    fn matrix_cells() {
        assert_eq!(Cell::of(true, true, true), Cell::Both);
        assert_eq!(Cell::of(true, false, true), Cell::RuleBroken);
        assert_eq!(Cell::of(false, true, true), Cell::EnsembleAnomaly);
        assert_eq!(Cell::of(false, false, true), Cell::Normal);
        assert_eq!(Cell::of(false, false, false), Cell::NotJudged);
        assert!(!Cell::NotJudged.anomalous());
    }
}
