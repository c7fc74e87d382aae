//! The engine every face of radd shares (`check`, `eval`, the TUI, `watch`): a row in, its
//! decision out — rules checked, the ensemble's five votes, the paper's matrix — and the
//! window that turns decisions into alerts. Nothing here knows about terminals.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::ensemble::model::{Model, ModelError, Scorer};
use super::ensemble::vote::Verdict;
use super::matrix::{self, Cell, Decision, Judged};
use super::rules::{RowCheck, RuleFileError, RuleSet};
use super::window::{self, Alert, Change, Window, WindowConfig};
use crate::source::{self, OpenError, OpenOptions};
use crate::stop::StopToken;
use crate::stream::{Note, RowStream, for_each_row};
use crate::telemetry::assemble::AssemblerConfig;
use crate::telemetry::row::{Phase, Row};
use crate::telemetry::watchdog::Silence;
use crate::vehicle::{Vehicle, VehicleKind};

/// What the engine judges with.
#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// Rules files; empty means the built-in rules (mined copter rules and domain rules).
    pub rules: Vec<PathBuf>,
    /// A model file; `None` means the built-in model.
    pub model: Option<PathBuf>,
    pub window: WindowConfig,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            rules: Vec::new(),
            model: None,
            window: window::default_window(),
        }
    }
}

/// Why the engine could not start, or a file could not be judged.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error(transparent)]
    Rules(#[from] RuleFileError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Open(#[from] OpenError),
    #[error("{}: no rows could be read", .0.display())]
    NoRows(PathBuf),
}

/// Judges rows one by one: the rules and the ensemble, combined by the decision matrix.
pub struct Judge {
    rules: RuleSet,
    /// The rules that hold for the vehicle told of ([`RuleSet::for_vehicle`]).
    vehicle_rules: Option<RuleSet>,
    scorer: Scorer<Arc<Model>>,
    vehicle: Option<Vehicle>,
}

impl Judge {
    /// # Errors
    /// A rules file or the model file cannot be read or is invalid.
    pub fn new(cfg: &EngineConfig) -> Result<Judge, EngineError> {
        let rules = if cfg.rules.is_empty() {
            RuleSet::builtin()
        } else {
            RuleSet::load(&cfg.rules)?
        };
        let model = match &cfg.model {
            None => Model::builtin(),
            Some(path) => Arc::new(Model::load(path)?),
        };
        Ok(Judge::with(rules, model))
    }

    /// A judge of rules and a model already loaded (one model may serve many judges).
    pub fn with(rules: RuleSet, model: Arc<Model>) -> Judge {
        Judge {
            rules,
            vehicle_rules: None,
            scorer: Scorer::new(model),
            vehicle: None,
        }
    }

    /// Tells the judge which vehicle it judges (the stream's [`Note::Vehicle`]). The
    /// built-in ensemble learnt ArduCopter quadcopters: a vehicle known not to be a
    /// multirotor is not scored by it.
    pub fn set_vehicle(&mut self, vehicle: &Vehicle) {
        let known = self.vehicle.as_ref().map(|v| v.kind);
        if known != Some(vehicle.kind) {
            self.vehicle_rules = Some(self.rules.for_vehicle(vehicle.kind));
        }
        self.vehicle = Some(vehicle.clone());
    }

    /// The vehicle the judge was told of, if any.
    pub fn vehicle(&self) -> Option<&Vehicle> {
        self.vehicle.as_ref()
    }

    /// Why the ensemble does not judge this vehicle, if it does not.
    fn model_not_applicable(&self) -> Option<String> {
        let kind = self.vehicle.as_ref()?.kind;
        (!matches!(kind, VehicleKind::Multirotor | VehicleKind::Unknown))
            .then(|| format!("the ensemble learnt multirotors; this vehicle is a {kind}"))
    }

    pub fn rules(&self) -> &RuleSet {
        &self.rules
    }

    pub fn model(&self) -> &Arc<Model> {
        self.scorer.model()
    }

    /// The ensemble's detector names, in vote order.
    pub fn model_names(&self) -> Vec<String> {
        self.model().detector_names()
    }

    pub fn judge(&mut self, row: Row) -> Judged {
        let check = self
            .vehicle_rules
            .as_ref()
            .unwrap_or(&self.rules)
            .check(&row);
        let verdict = match self.model_not_applicable() {
            Some(reason) => Verdict {
                votes: Vec::new(),
                anomalous: false,
                not_scored: Some(reason),
                top_feature: None,
            },
            None => self.scorer.score(&row),
        };
        let decision = decision_of(&check, &verdict);
        Judged { row, decision }
    }
}

/// The decision matrix over one row's rule check and ensemble verdict.
fn decision_of(check: &RowCheck, verdict: &Verdict) -> Decision {
    let rule_broken = !check.violations.is_empty();
    let scored = verdict.not_scored.is_none();
    let judged = check.checked > 0 || scored;
    let cell = Cell::of(rule_broken, scored && verdict.anomalous, judged);
    Decision {
        cell,
        violations: check
            .violations
            .iter()
            .map(matrix::Violation::from)
            .collect(),
        rules_checked: check.checked,
        rules_not_checked: check.not_checked,
        votes: verdict.votes.iter().map(matrix::Vote::from).collect(),
        ensemble_anomalous: scored && verdict.anomalous,
        not_scored: verdict.not_scored.clone(),
    }
}

/// A judge plus the window: what a streaming command runs.
pub struct Engine {
    pub judge: Judge,
    window: Window,
}

impl Engine {
    /// # Errors
    /// As [`Judge::new`].
    pub fn new(cfg: &EngineConfig) -> Result<Engine, EngineError> {
        Ok(Engine {
            judge: Judge::new(cfg)?,
            window: Window::new(cfg.window),
        })
    }

    /// As [`Judge::set_vehicle`].
    pub fn set_vehicle(&mut self, vehicle: &Vehicle) {
        self.judge.set_vehicle(vehicle);
    }

    /// Judges a row and moves the window; returns the alert raised or cleared by it.
    pub fn step(&mut self, row: Row) -> (Judged, Option<Change>) {
        let judged = self.judge.judge(row);
        let change = self.window.push(
            judged.row.t,
            judged.row.phase,
            judged.decision.anomalous(),
            &judged.decision.reasons(),
        );
        (judged, change)
    }

    /// A watched vehicle message fell silent or spoke again ([`Window::silence`]).
    pub fn silence(&mut self, s: &Silence, phase: Phase) -> Option<Change> {
        self.window.silence(s, phase)
    }

    /// Every alert still open when the stream ends.
    pub fn finish(&mut self) -> Vec<Alert> {
        self.window.finish_all()
    }
}

/// Reads a whole file and judges every row (for `eval` and tests). Input problems are
/// passed to `on_problem`.
///
/// # Errors
/// The engine cannot start, the file cannot be opened, or it holds no row.
pub fn judge_file(
    path: &Path,
    cfg: &EngineConfig,
    rate_hz: f64,
    mut on_problem: impl FnMut(&str),
) -> Result<Vec<Judged>, EngineError> {
    let mut judge = Judge::new(cfg)?;
    let source = source::open_file(path, &OpenOptions::default())?;
    let mut stream = RowStream::new(
        source,
        AssemblerConfig {
            rate_hz,
            ..AssemblerConfig::default()
        },
    );
    let mut out = Vec::new();
    let never = StopToken::new();
    // The vehicle a note announced, for the judge before the next row.
    let vehicle = std::cell::Cell::new(None);
    for_each_row(
        &mut stream,
        &never,
        |row| {
            if let Some(v) = vehicle.take() {
                judge.set_vehicle(&v);
            }
            out.push(judge.judge(row));
            Ok::<(), EngineError>(())
        },
        |note| {
            match note {
                Note::Problem(p) => on_problem(&p.to_string()),
                Note::Clock(text) => on_problem(&text),
                Note::Vehicle(v) => vehicle.set(Some(*v)),
                // A file has no link; its silences are alerts, which eval does not score.
                Note::Connected(_) | Note::Gap(_) | Note::Silence(..) | Note::LinkLost(_) => {}
            }
            Ok(())
        },
    )?;
    if out.is_empty() {
        return Err(EngineError::NoRows(path.to_path_buf()));
    }
    Ok(out)
}
