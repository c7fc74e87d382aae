//! The verdict on one row: the paper's decision matrix over the rules' check and the
//! ensemble's vote, with the reasons, as the versioned JSON schema records them.

use serde::Serialize;

use super::severity::Severity;
use crate::telemetry::row::Row;

/// A broken rule as the decision records it: what was measured, the bound it crossed, and
/// by how much (in the field's unit). This is the record of the versioned JSON schema;
/// the rule engine's own [`crate::judge::rules::Violation`] also carries indices and enums that
/// may change without changing the schema.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    pub rule: String,
    /// The field (or message, for latency and gap rules) the rule is about.
    pub subject: String,
    pub value: f64,
    pub bound: f64,
    pub distance: f64,
    pub severity: Severity,
    /// The rule's sentence filled in, e.g. "throttle 12 % below 31 % while ON MISSION".
    pub text: String,
    /// The rule raises its alert at once when broken while armed. Not in the JSON: it is
    /// the rule's property, written in its file, not the row's.
    #[serde(skip)]
    pub at_once: bool,
    /// The rule was learnt on this vehicle (a profile's), not one of the defaults. Not in
    /// the JSON: the rule id says whose it is.
    #[serde(skip)]
    pub learnt: bool,
}

impl From<&crate::judge::rules::Violation> for Violation {
    fn from(v: &crate::judge::rules::Violation) -> Violation {
        Violation {
            rule: v.rule_id.clone(),
            subject: v.subject.clone(),
            value: v.value,
            bound: v.bound,
            distance: v.distance,
            severity: v.severity,
            text: v.sentence.clone(),
            at_once: v.at_once,
            learnt: false,
        }
    }
}

#[cfg(test)]
impl Decision {
    /// A row judged by rules alone, breaking `violations`, for the judge's unit tests.
    pub(crate) fn by_rules(violations: Vec<Violation>) -> Decision {
        Decision {
            cell: Cell::of(!violations.is_empty(), false, true),
            violations,
            rules_checked: 1,
            rules_not_checked: 0,
            votes: Vec::new(),
            ensemble_anomalous: false,
            not_scored: None,
            most_unusual: None,
            pace: Pace::EveryRow,
        }
    }
}

#[cfg(test)]
impl Violation {
    /// A broken rule `r.SUBJECT` for the judge's unit tests.
    pub(crate) fn of(subject: &str, value: f64, bound: f64, severity: Severity) -> Violation {
        Violation {
            rule: format!("r.{subject}"),
            subject: subject.into(),
            value,
            bound,
            distance: (value - bound).abs(),
            severity,
            text: String::new(),
            at_once: false,
            learnt: false,
        }
    }
}

/// One detector's vote on a row (the schema's record of [`crate::judge::ensemble::Vote`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Vote {
    pub model: String,
    pub score: f64,
    pub threshold: f64,
    pub anomalous: bool,
}

impl From<&crate::judge::ensemble::Vote> for Vote {
    fn from(v: &crate::judge::ensemble::Vote) -> Vote {
        Vote {
            model: v.model.to_string(),
            score: v.score,
            threshold: v.threshold,
            anomalous: v.anomalous,
        }
    }
}

/// The feature of a scored row farthest from the rows the model was trained on, in
/// their standard deviations (a model that standardises its features): what an
/// ensemble's alert names, since the votes alone say only that something is unusual.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MostUnusual {
    pub feature: &'static str,
    pub sigma: f64,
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
    /// Of a row the ensemble scored, the feature farthest from its training rows.
    pub most_unusual: Option<MostUnusual>,
    /// When the learnt evidence was judged ([`Pace`]). Not in the JSON.
    #[serde(skip)]
    pub pace: Pace,
}

/// When a row's learnt evidence — a profile's rules and the ensemble's votes — was judged.
///
/// A model whose thresholds hold only for rows of its own length
/// ([`Model::judges_at_own_pace`]) judges a stream of shorter rows once per row of that
/// length, and so do the rules learnt with it; the defaults judge every row. The window
/// counts the two apart, each over the rows it judges ([`Window`]).
///
/// [`Model::judges_at_own_pace`]: crate::judge::ensemble::Model::judges_at_own_pace
/// [`Window`]: crate::judge::window::Window
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pace {
    /// With every row: the defaults and the learnt evidence are one evidence.
    #[default]
    EveryRow,
    /// On this row, which closes a row of the model's length.
    Closing,
    /// On the last closing row; this row carries that verdict without judging it again.
    Carried,
}

impl Decision {
    pub fn anomalous(&self) -> bool {
        self.cell.anomalous()
    }

    /// The names of the models that voted anomaly, in vote order.
    pub fn anomalous_models(&self) -> impl Iterator<Item = &str> {
        self.votes
            .iter()
            .filter(|v| v.anomalous)
            .map(|v| v.model.as_str())
    }

    /// What the window counts of the row: whether the evidence judged every row flags it,
    /// and, on a row that closes a model row of a model judging at its own pace
    /// ([`Pace::Closing`]), whether the learnt evidence does.
    pub fn window_evidence(&self) -> (bool, Option<bool>) {
        match self.pace {
            Pace::EveryRow => (self.anomalous(), None),
            Pace::Closing | Pace::Carried => {
                let defaults = self.violations.iter().any(|v| !v.learnt);
                let learnt = self.ensemble_anomalous || self.violations.iter().any(|v| v.learnt);
                (defaults, (self.pace == Pace::Closing).then_some(learnt))
            }
        }
    }

    /// Rule ids and the names of models that voted anomaly: what an alert reports.
    pub fn reasons(&self) -> Vec<&str> {
        let mut r: Vec<&str> = self.violations.iter().map(|v| v.rule.as_str()).collect();
        if self.ensemble_anomalous {
            r.extend(self.anomalous_models());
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

#[cfg(test)]
mod tests {
    use super::*;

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
