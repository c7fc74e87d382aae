//! The engine every face of radd shares (`check`, `eval`, the TUI, `watch`): a row in, its
//! decision out — rules checked, the ensemble's five votes, the paper's matrix — and the
//! window that turns decisions into alerts. Nothing here knows about terminals.

use std::path::{Path, PathBuf};

use crate::decide::{self, Alert, Cell, Change, Decision, Judged, Window, WindowConfig};
use crate::ensemble::{Model, Scorer};
use crate::ingest::{self, OpenOptions};
use crate::pipeline::{Item, RowStream};
use crate::rules::{RowCheck, RuleSet};
use crate::telemetry::{AssemblerConfig, Row};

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
            window: decide::default_window(),
        }
    }
}

/// Judges rows one by one: the rules and the ensemble, combined by the decision matrix.
pub struct Judge {
    rules: RuleSet,
    scorer: Scorer<'static>,
    model: &'static Model,
}

impl Judge {
    pub fn new(cfg: &EngineConfig) -> anyhow::Result<Judge> {
        let rules = if cfg.rules.is_empty() {
            RuleSet::builtin()
        } else {
            RuleSet::load(&cfg.rules)?
        };
        let model: &'static Model = match &cfg.model {
            None => Model::builtin_ref(),
            // One model serves the whole process; a 'static borrow lets its scorer move to
            // the thread that judges a live link.
            Some(path) => Box::leak(Box::new(Model::load(path)?)),
        };
        Ok(Judge {
            rules,
            scorer: model.scorer(),
            model,
        })
    }

    pub fn rules(&self) -> &RuleSet {
        &self.rules
    }

    pub fn model(&self) -> &'static Model {
        self.model
    }

    /// The ensemble's detector names, in vote order.
    pub fn model_names(&self) -> Vec<String> {
        crate::ensemble::model::MODELS
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    pub fn judge(&mut self, row: Row) -> Judged {
        let check = self.rules.check(&row);
        let verdict = self.scorer.score(&row);
        let decision = decision_of(check, verdict);
        Judged { row, decision }
    }
}

/// The decision matrix over one row's rule check and ensemble verdict.
fn decision_of(check: RowCheck, verdict: crate::ensemble::Verdict) -> Decision {
    let rule_broken = !check.violations.is_empty();
    let scored = verdict.not_scored.is_none();
    let judged = check.checked > 0 || scored;
    let cell = Cell::of(rule_broken, scored && verdict.anomalous, judged);
    Decision {
        cell,
        violations: check
            .violations
            .iter()
            .map(decide::Violation::from)
            .collect(),
        rules_checked: check.checked,
        rules_not_checked: check.not_checked,
        votes: verdict.votes.iter().map(decide::Vote::from).collect(),
        ensemble_anomalous: scored && verdict.anomalous,
        not_scored: verdict.not_scored,
    }
}

/// A judge plus the window: what a streaming command runs.
pub struct Engine {
    pub judge: Judge,
    window: Window,
}

impl Engine {
    pub fn new(cfg: &EngineConfig) -> anyhow::Result<Engine> {
        Ok(Engine {
            judge: Judge::new(cfg)?,
            window: Window::new(cfg.window),
        })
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

    /// The alert still open when the stream ends, if any.
    pub fn finish(&mut self) -> Option<Alert> {
        self.window.finish()
    }
}

/// Reads a whole file and judges every row (for `eval` and tests). Input problems are
/// passed to `on_problem`.
pub fn judge_file(
    path: &Path,
    cfg: &EngineConfig,
    rate_hz: f64,
    mut on_problem: impl FnMut(&str),
) -> anyhow::Result<Vec<Judged>> {
    let mut judge = Judge::new(cfg)?;
    let source = ingest::open_file(path, &OpenOptions::default())?;
    let mut out = Vec::new();
    for item in RowStream::new(source, AssemblerConfig { rate_hz }) {
        match item {
            Item::Row(row) => out.push(judge.judge(*row)),
            Item::Problem(p) => on_problem(&p.to_string()),
            _ => {}
        }
    }
    if out.is_empty() {
        anyhow::bail!("{}: no rows could be read", path.display());
    }
    Ok(out)
}
