//! Per-row confusion counts, false alarms and time to alert of each variant of the method
//! (full, rules only, ensemble only, each model alone) on each flight.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use super::manifest::{FaultWindow, FlightEntry, FlightKind, Manifest};
use crate::judge::engine::EngineError;
use crate::judge::matrix::{Judged, Pace};
use crate::judge::window::{self, Alert, WindowConfig};

/// Which verdict a variant of the method reads from a judged row.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum Variant {
    Full,
    RulesOnly,
    EnsembleOnly,
    Model(String),
}

impl Variant {
    pub fn name(&self) -> String {
        match self {
            Variant::Full => "full method".into(),
            Variant::RulesOnly => "rules only".into(),
            Variant::EnsembleOnly => "ensemble only".into(),
            Variant::Model(m) => format!("{m} alone"),
        }
    }

    pub fn flags(&self, j: &Judged) -> bool {
        let d = &j.decision;
        match self {
            Variant::Full => d.anomalous(),
            Variant::RulesOnly => !d.violations.is_empty(),
            Variant::EnsembleOnly => d.ensemble_anomalous,
            Variant::Model(m) => d.votes.iter().any(|v| &v.model == m && v.anomalous),
        }
    }

    /// What the window counts of the row for the variant: its evidence judged every row,
    /// and the learnt evidence of a row that closes a model row of a model judging at its
    /// own pace ([`Decision::window_evidence`]).
    ///
    /// [`Decision::window_evidence`]: crate::judge::matrix::Decision::window_evidence
    fn window_evidence(&self, j: &Judged) -> (bool, Option<bool>) {
        let d = &j.decision;
        if d.pace == Pace::EveryRow {
            return (self.flags(j), None);
        }
        let closing = d.pace == Pace::Closing;
        let (defaults, learnt) = match self {
            Variant::Full => return d.window_evidence(),
            Variant::RulesOnly => (
                d.violations.iter().any(|v| !v.learnt),
                d.violations.iter().any(|v| v.learnt),
            ),
            Variant::EnsembleOnly | Variant::Model(_) => (false, self.flags(j)),
        };
        (defaults, closing.then_some(learnt))
    }

    /// Whether the row raises the variant's alert at once: only a variant that judges by
    /// the rules sees the rules that do.
    fn at_once(&self, j: &Judged) -> bool {
        matches!(self, Variant::Full | Variant::RulesOnly) && window::raises_at_once(j)
    }

    /// What the variant names as the reasons of a row, for alerts.
    fn reasons<'a>(&self, j: &'a Judged) -> Vec<&'a str> {
        match self {
            Variant::Full => j.decision.reasons(),
            Variant::RulesOnly => j
                .decision
                .violations
                .iter()
                .map(|v| v.rule.as_str())
                .collect(),
            Variant::EnsembleOnly | Variant::Model(_) => j
                .decision
                .votes
                .iter()
                .filter(|v| v.anomalous)
                .map(|v| v.model.as_str())
                .collect(),
        }
    }
}

/// Per-row confusion counts and alert figures of one variant on one or more flights.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Score {
    pub rows: usize,
    pub tp: usize,
    pub fp: usize,
    pub fn_: usize,
    pub tn: usize,
    /// Alerts that do not overlap any fault window.
    pub false_alarms: usize,
    pub flight_hours: f64,
    /// Seconds from each fault's onset to the first alert overlapping its window;
    /// `None` for a fault never alerted.
    pub time_to_alert: Vec<Option<f64>>,
}

impl Score {
    pub fn recall(&self) -> Option<f64> {
        ratio(self.tp, self.tp + self.fn_)
    }
    pub fn precision(&self) -> Option<f64> {
        ratio(self.tp, self.tp + self.fp)
    }
    /// Median onset-to-alert time of the faults that were alerted.
    pub fn median_time_to_alert(&self) -> Option<f64> {
        let mut t: Vec<f64> = self.time_to_alert.iter().flatten().copied().collect();
        if t.is_empty() {
            return None;
        }
        t.sort_by(f64::total_cmp);
        let mid = t.len() / 2;
        Some(if t.len() % 2 == 0 {
            f64::midpoint(t[mid - 1], t[mid])
        } else {
            t[mid]
        })
    }

    /// The slowest onset-to-alert time of the faults that were alerted.
    pub fn worst_time_to_alert(&self) -> Option<f64> {
        self.time_to_alert
            .iter()
            .flatten()
            .copied()
            .reduce(f64::max)
    }

    pub fn f1(&self) -> Option<f64> {
        let (p, r) = (self.precision()?, self.recall()?);
        (p + r > 0.0).then(|| 2.0 * p * r / (p + r))
    }
    pub fn fpr(&self) -> Option<f64> {
        ratio(self.fp, self.fp + self.tn)
    }
    pub fn false_alarms_per_hour(&self) -> Option<f64> {
        (self.flight_hours > 0.0).then(|| self.false_alarms as f64 / self.flight_hours)
    }
    /// Share of all rows flagged: the paper's "detection %" on a fault file, its "false
    /// positive %" on a normal one.
    pub fn flagged_share(&self) -> Option<f64> {
        ratio(self.tp + self.fp, self.rows)
    }

    fn add(&mut self, o: &Score) {
        self.rows += o.rows;
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.tn += o.tn;
        self.false_alarms += o.false_alarms;
        self.flight_hours += o.flight_hours;
        self.time_to_alert.extend(o.time_to_alert.iter().copied());
    }
}

fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

/// Scores one variant on one flight's judged rows. `period` is the row length in seconds:
/// a row is labelled by the middle of its bucket.
pub fn score_flight(
    entry: &FlightEntry,
    rows: &[Judged],
    variant: &Variant,
    window: WindowConfig,
    period: f64,
) -> Score {
    let label =
        |t: f64| entry.whole_file || entry.faults.iter().any(|w| w.contains(t + period / 2.0));
    let mut s = Score {
        rows: rows.len(),
        ..Score::default()
    };
    for j in rows {
        match (label(j.row.t), variant.flags(j)) {
            (true, true) => s.tp += 1,
            (true, false) => s.fn_ += 1,
            (false, true) => s.fp += 1,
            (false, false) => s.tn += 1,
        }
    }
    if let (Some(first), Some(last)) = (rows.first(), rows.last()) {
        s.flight_hours = (last.row.t - first.row.t + period) / 3600.0;
    }
    let reasons: Vec<Vec<&str>> = rows.iter().map(|j| variant.reasons(j)).collect();
    let alerts = window::alerts_over(
        window,
        rows.iter().zip(&reasons).map(|(j, r)| {
            let (anomalous, paced) = variant.window_evidence(j);
            window::Verdict {
                t: j.row.t,
                phase: j.row.phase,
                anomalous,
                paced,
                at_once: variant.at_once(j),
                reasons: r.as_slice(),
            }
        }),
    );
    let end_of_log = rows.last().map_or(0.0, |j| j.row.t + period);
    let overlaps = |a: &Alert, w: &FaultWindow| {
        let a_end = a.end.unwrap_or(end_of_log);
        let w_end = w.end.unwrap_or(end_of_log);
        a.start < w_end && a_end > w.onset
    };
    if !entry.whole_file {
        s.false_alarms = alerts
            .iter()
            .filter(|a| !entry.faults.iter().any(|w| overlaps(a, w)))
            .count();
    }
    // An alert is known once the row that raised it is complete, at the end of its bucket:
    // that, not the bucket's start, is when the operator can see it.
    for w in &entry.faults {
        let first = alerts
            .iter()
            .filter(|a| overlaps(a, w))
            .map(|a| (a.start + period - w.onset).max(0.0))
            .reduce(f64::min);
        s.time_to_alert.push(first);
    }
    s
}

/// One flight's results for every variant.
#[derive(Debug, Serialize)]
pub struct FlightReport {
    pub file: PathBuf,
    pub kind: FlightKind,
    pub held_out: bool,
    pub frame: Option<String>,
    pub faults: Vec<FaultWindow>,
    pub scores: Vec<(String, Score)>,
}

/// The full method on one airframe's flights: what "leave one frame out" reports.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FrameSummary {
    pub frame: String,
    /// Hours of the frame's counted normal flights, and the alerts raised on them.
    pub normal_hours: f64,
    pub normal_false_alarms: usize,
    /// Alerts on the fault flights outside their fault windows.
    pub fault_flight_false_alarms: usize,
    /// Onset to first alert of each of the frame's faults (`None`: never alerted).
    pub time_to_alert: Vec<Option<f64>>,
}

impl FrameSummary {
    pub fn false_alarms_per_hour(&self) -> Option<f64> {
        (self.normal_hours > 0.0).then(|| self.normal_false_alarms as f64 / self.normal_hours)
    }
}

#[derive(Debug, Serialize)]
pub struct Report {
    pub window: WindowConfig,
    pub flights: Vec<FlightReport>,
    /// Sum over the fault flights and the held-out normal flights (normal flights the
    /// model and rules were built from would flatter the false-alarm figures).
    pub overall: Vec<(String, Score)>,
    /// Per airframe, for manifests that name frames, in the order first seen.
    pub frames: Vec<FrameSummary>,
}

/// A flight of the manifest that could not be judged.
#[derive(Debug, thiserror::Error)]
#[error("{}: {}", file.display(), crate::text::error_chain(err))]
pub struct EvalError {
    /// As the manifest names it.
    pub file: PathBuf,
    pub err: EngineError,
}

/// Evaluates every flight of a manifest with `judge`, which reads one file into judged rows.
/// Flights are judged and scored in parallel, one per core; each flight's rows are
/// dropped once scored, so memory holds a few flights, not the manifest.
///
/// # Errors
/// The first flight, in the manifest's order, that `judge` fails on.
pub fn evaluate(
    manifest: &Manifest,
    base: &Path,
    window: WindowConfig,
    period: f64,
    models: &[String],
    judge: impl Fn(&Path) -> Result<Vec<Judged>, EngineError> + Sync,
) -> Result<Report, EvalError> {
    let mut variants = vec![Variant::Full, Variant::RulesOnly, Variant::EnsembleOnly];
    variants.extend(models.iter().cloned().map(Variant::Model));
    let mut flights = Vec::new();
    let mut frames: Vec<FrameSummary> = Vec::new();
    let mut overall: Vec<(String, Score)> = variants
        .iter()
        .map(|v| (v.name(), Score::default()))
        .collect();
    let scored: Vec<Result<Vec<(String, Score)>, EvalError>> = manifest
        .flights
        .par_iter()
        .map(|entry| {
            let rows = judge(&base.join(&entry.file)).map_err(|err| EvalError {
                file: entry.file.clone(),
                err,
            })?;
            Ok(variants
                .iter()
                .map(|v| (v.name(), score_flight(entry, &rows, v, window, period)))
                .collect())
        })
        .collect();
    for (entry, scores) in manifest.flights.iter().zip(scored) {
        let scores = scores?;
        let counts = entry.kind == FlightKind::Fault || entry.held_out;
        if counts {
            for ((_, total), (_, s)) in overall.iter_mut().zip(&scores) {
                total.add(s);
            }
            if let (Some(frame), Some((_, full))) = (&entry.frame, scores.first()) {
                let at = match frames.iter().position(|f: &FrameSummary| &f.frame == frame) {
                    Some(i) => i,
                    None => {
                        frames.push(FrameSummary {
                            frame: frame.clone(),
                            ..FrameSummary::default()
                        });
                        frames.len() - 1
                    }
                };
                let summary = &mut frames[at];
                match entry.kind {
                    FlightKind::Normal => {
                        summary.normal_hours += full.flight_hours;
                        summary.normal_false_alarms += full.false_alarms;
                    }
                    FlightKind::Fault => {
                        summary.fault_flight_false_alarms += full.false_alarms;
                        summary
                            .time_to_alert
                            .extend(full.time_to_alert.iter().copied());
                    }
                }
            }
        }
        flights.push(FlightReport {
            file: entry.file.clone(),
            kind: entry.kind,
            held_out: entry.held_out,
            frame: entry.frame.clone(),
            faults: entry.faults.clone(),
            scores,
        });
    }
    Ok(Report {
        window,
        flights,
        overall,
        frames,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::manifest::FaultKind;
    use crate::judge::matrix::{Cell, Decision, Pace};
    use crate::telemetry::{Phase, Row};

    fn judged(t: f64, anomalous: bool) -> Judged {
        let mut row = Row::empty(t);
        row.phase = Phase::OnMission;
        let cell = if anomalous {
            Cell::EnsembleAnomaly
        } else {
            Cell::Normal
        };
        Judged {
            row,
            decision: Decision {
                cell,
                violations: vec![],
                rules_checked: 0,
                rules_not_checked: 0,
                votes: vec![],
                ensemble_anomalous: anomalous,
                not_scored: None,
                most_unusual: None,
                pace: Pace::EveryRow,
            },
        }
    }

    #[test]
    fn per_row_labels_and_time_to_alert() {
        let entry = FlightEntry {
            file: "x".into(),
            kind: FlightKind::Fault,
            held_out: false,
            whole_file: false,
            frame: None,
            faults: vec![FaultWindow {
                kind: FaultKind::Other,
                onset: 10.0,
                end: Some(20.0),
            }],
        };
        // Flagged from 12 to 21: rows 10 and 11 missed, row 20 a false positive.
        let rows: Vec<Judged> = (0..30)
            .map(|t| judged(f64::from(t), (12..=20).contains(&t)))
            .collect();
        let s = score_flight(
            &entry,
            &rows,
            &Variant::Full,
            WindowConfig::new(3, 0.6, 0.0).unwrap(),
            1.0,
        );
        assert_eq!((s.tp, s.fn_, s.fp), (8, 2, 1));
        assert_eq!(
            s.time_to_alert,
            vec![Some(4.0)],
            "two of three rows flagged by row 13, known when it ends at 14"
        );
        assert_eq!(s.false_alarms, 0);
        let whole = FlightEntry {
            whole_file: true,
            ..entry
        };
        let w = score_flight(
            &whole,
            &rows,
            &Variant::Full,
            WindowConfig::new(3, 0.6, 0.0).unwrap(),
            1.0,
        );
        assert_eq!(w.tp, 9);
        assert_eq!(w.fn_, 21);
    }

    #[test]
    fn alerts_on_a_normal_flight_are_false_alarms() {
        let entry = FlightEntry {
            file: "n".into(),
            kind: FlightKind::Normal,
            held_out: true,
            whole_file: false,
            frame: None,
            faults: vec![],
        };
        let rows: Vec<Judged> = (0..3600)
            .map(|t| judged(f64::from(t), t % 600 < 3))
            .collect();
        let s = score_flight(
            &entry,
            &rows,
            &Variant::Full,
            WindowConfig::new(3, 0.6, 0.0).unwrap(),
            1.0,
        );
        assert_eq!(s.false_alarms, 6);
        assert!((s.false_alarms_per_hour().unwrap() - 6.0).abs() < 1e-9);
        assert_eq!(s.recall(), None);
    }
}
