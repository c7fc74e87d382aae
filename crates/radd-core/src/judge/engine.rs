//! The engine every face of radd shares (`check`, `eval`, the TUI, `watch`): a row in, its
//! decision out — rules checked, the ensemble's five votes, the paper's matrix — and the
//! window that turns decisions into alerts. Nothing here knows about terminals.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::ensemble::model::{Model, ModelError, Scorer};
use super::ensemble::vote::Verdict;
use super::matrix::{self, Cell, Decision, Judged, Pace};
use super::profile::{Profile, ProfileError};
use super::rules::{RowCheck, Rule, RuleFileError, RuleSet};
use super::window::{self, Alert, Change, Window, WindowConfig};
use crate::source::{self, OpenError, OpenOptions};
use crate::stop::StopToken;
use crate::stream::{Note, RowStream, for_each_row};
use crate::telemetry::assemble::{AssemblerConfig, DEFAULT_RATE_HZ};
use crate::telemetry::row::{Phase, Row};
use crate::telemetry::span::{JUDGED_SPAN_S, Span};
use crate::telemetry::watchdog::Silence;
use crate::vehicle::{Vehicle, VehicleKind};

/// What the engine judges with.
#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// Rules files; empty means the built-in rules (mined copter rules and domain rules).
    pub rules: Vec<PathBuf>,
    /// A model file; `None` (and no profile) means no ensemble: the rules alone judge.
    pub model: Option<PathBuf>,
    /// A vehicle profile ([`Profile`]): its rules are checked besides `rules`, and its
    /// model is the ensemble, while the vehicle matches it. Not with `model`.
    pub profile: Option<PathBuf>,
    pub window: WindowConfig,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            rules: Vec::new(),
            model: None,
            profile: None,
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
    Profile(#[from] ProfileError),
    #[error("a model and a profile were both given; a profile carries its own model")]
    ModelAndProfile,
    #[error("{profile}: rule id `{id}` is also in the rules given")]
    ProfileRuleId { profile: String, id: String },
    #[error(transparent)]
    Open(#[from] OpenError),
    #[error("{}: no rows could be read", .0.display())]
    NoRows(PathBuf),
}

/// Why a row has no votes when no ensemble was given (`Decision::not_scored`).
pub const NO_ENSEMBLE: &str =
    "no ensemble: the defaults judge by rules; `radd learn` makes a vehicle profile with one";

/// Why a row has no votes when the profile given was set aside for this vehicle.
pub const PROFILE_SET_ASIDE: &str =
    "the profile does not fit this vehicle: the defaults judge by rules";

/// A profile the judge holds: its rules joined to the defaults, and its model.
#[derive(Clone)]
struct ProfileJudge {
    profile: Arc<Profile>,
    scorer: Scorer<Arc<Model>>,
    /// Whether the vehicle judged turned out not to be the profile's.
    set_aside: bool,
}

/// Judges rows one by one: the rules and the ensemble, combined by the decision matrix.
///
/// Cloned before it judges a row, it is a fresh judge with nothing read again: the way to
/// judge many logs with one set of loaded rules and model.
#[derive(Clone)]
pub struct Judge {
    /// The defaults: the built-in rules or the rules files given.
    rules: RuleSet,
    /// Those of the defaults that hold for the vehicle told of ([`RuleSet::for_vehicle`]).
    vehicle_rules: Option<RuleSet>,
    /// The model given by itself (`--model`).
    scorer: Option<Scorer<Arc<Model>>>,
    profile: Option<ProfileJudge>,
    vehicle: Option<Vehicle>,
    /// The rows of the last [`JUDGED_SPAN_S`]: rules judge their combination, the second
    /// that ends with the row, as the one-second rows their bounds were chosen on.
    span: Span,
    /// Where the learnt evidence stands when its model judges at its own pace
    /// ([`Pace`]).
    paced: Paced,
}

/// The learnt evidence of a model that judges at its own pace: the row time it was last
/// judged at, and its verdict, carried by the rows until the next.
#[derive(Clone, Default)]
struct Paced {
    last: Option<(f64, LearntCheck, Verdict)>,
}

impl Judge {
    /// # Errors
    /// A rules file, the model file or the profile cannot be read or is invalid, or both a
    /// model and a profile are given.
    pub fn new(cfg: &EngineConfig) -> Result<Judge, EngineError> {
        let rules = if cfg.rules.is_empty() {
            RuleSet::builtin()
        } else {
            RuleSet::load(&cfg.rules)?
        };
        match (&cfg.model, &cfg.profile) {
            (Some(_), Some(_)) => Err(EngineError::ModelAndProfile),
            (None, Some(path)) => Judge::with_profile(rules, Arc::new(Profile::load(path)?)),
            (Some(path), None) => Ok(Judge::with(rules, Some(Arc::new(Model::load(path)?)))),
            (None, None) => Ok(Judge::with(rules, None)),
        }
    }

    /// A judge of rules and a model already loaded (one model may serve many judges);
    /// with no model the rules alone judge.
    pub fn with(rules: RuleSet, model: Option<Arc<Model>>) -> Judge {
        Judge {
            rules,
            vehicle_rules: None,
            scorer: model.map(Scorer::new),
            profile: None,
            vehicle: None,
            span: Span::new(JUDGED_SPAN_S),
            paced: Paced::default(),
        }
    }

    /// A judge of the default rules plus a profile (its rules and its model).
    ///
    /// # Errors
    /// A profile rule has the id of one of `rules`.
    pub fn with_profile(rules: RuleSet, profile: Arc<Profile>) -> Result<Judge, EngineError> {
        if let Some(r) = profile
            .rules
            .rules()
            .iter()
            .find(|r| rules.rules().iter().any(|d| d.id == r.id))
        {
            return Err(EngineError::ProfileRuleId {
                profile: profile.name.clone(),
                id: r.id.clone(),
            });
        }
        Ok(Judge {
            rules,
            vehicle_rules: None,
            scorer: None,
            profile: Some(ProfileJudge {
                scorer: Scorer::new(Arc::clone(&profile.model)),
                profile,
                set_aside: false,
            }),
            vehicle: None,
            span: Span::new(JUDGED_SPAN_S),
            paced: Paced::default(),
        })
    }

    /// Tells the judge which vehicle it judges (the stream's [`Note::Vehicle`]). A model
    /// given by itself is not applied to a vehicle known not to be a multirotor (the
    /// ensembles radd trains learn multirotors); a profile is set aside for a vehicle that
    /// is not the one it was learnt on. Returns the one line that says a profile was set
    /// aside, when this vehicle made it so.
    pub fn set_vehicle(&mut self, vehicle: &Vehicle) -> Option<String> {
        if self.vehicle.as_ref().map(|v| v.kind) != Some(vehicle.kind) {
            self.vehicle_rules = Some(self.rules.for_vehicle(vehicle.kind));
        }
        self.vehicle = Some(vehicle.clone());
        let p = self.profile.as_mut()?;
        if p.set_aside {
            // Set aside for good: a vehicle that once did not match is not the one.
            return None;
        }
        p.profile.mismatch(vehicle)?;
        p.set_aside = true;
        Some(p.profile.set_aside_line(vehicle))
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

    /// The profile in use: given, and not set aside.
    fn active_profile(&self) -> Option<&ProfileJudge> {
        self.profile.as_ref().filter(|p| !p.set_aside)
    }

    /// The rules checked now: the defaults that hold for the vehicle, and the profile's
    /// while it applies.
    pub fn rules(&self) -> impl Iterator<Item = &Rule> {
        let learnt = self.active_profile().map(|p| p.profile.rules.rules());
        self.default_rules()
            .rules()
            .iter()
            .chain(learnt.into_iter().flatten())
    }

    fn default_rules(&self) -> &RuleSet {
        self.vehicle_rules.as_ref().unwrap_or(&self.rules)
    }

    /// The ensemble's model, if there is one (given, or the profile's).
    pub fn model(&self) -> Option<&Arc<Model>> {
        match &self.profile {
            Some(p) => Some(p.scorer.model()),
            None => self.scorer.as_ref().map(Scorer::model),
        }
    }

    /// Rows per second a stream is read at for this judge when the user does not say:
    /// [`DEFAULT_RATE_HZ`], or what its model (or profile) asks for
    /// ([`Model::default_rows_per_second`]).
    pub fn rows_per_second(&self) -> f64 {
        self.model()
            .map_or(DEFAULT_RATE_HZ, |m| m.default_rows_per_second())
    }

    /// Rows per second the ensemble's model was learnt at, if there is a model.
    pub fn model_rows_per_second(&self) -> Option<f64> {
        self.model().map(|m| m.rows_per_second())
    }

    /// The profile given, if any (whether or not it was set aside).
    pub fn profile(&self) -> Option<&Arc<Profile>> {
        self.profile.as_ref().map(|p| &p.profile)
    }

    /// The ensemble's detector names, in vote order; empty with no ensemble.
    pub fn model_names(&self) -> Vec<String> {
        self.model().map(|m| m.detector_names()).unwrap_or_default()
    }

    pub fn judge(&mut self, row: Row) -> Judged {
        let step = self.span.last_t().map(|t0| row.t - t0);
        self.span.push(&row);
        let spanned = self.span.combined(&row);
        let judged = spanned.as_ref();
        let why_not = self.model_not_applicable();
        let defaults = self.vehicle_rules.as_ref().unwrap_or(&self.rules);
        // The rules learnt on this vehicle and the ensemble's scorer, or why there is no
        // ensemble.
        let (learnt_rules, scorer) = match (&mut self.profile, &mut self.scorer) {
            (Some(p), _) if !p.set_aside => (Some(&p.profile.rules), Ok(&mut p.scorer)),
            (Some(_), _) => (None, Err(PROFILE_SET_ASIDE.to_string())),
            (None, None) => (None, Err(NO_ENSEMBLE.to_string())),
            (None, Some(scorer)) => (None, why_not.map_or(Ok(scorer), Err)),
        };
        let pace = scorer
            .as_ref()
            .map_or(Pace::EveryRow, |s| self.paced.pace(s.model(), row.t, step));
        let check = defaults.check(judged);
        let carried = match (pace, &self.paced.last) {
            (Pace::Carried, Some((_, learnt, verdict))) => Some((learnt.clone(), verdict.clone())),
            _ => None,
        };
        let (learnt, verdict) = match (carried, scorer) {
            (Some(carried), Ok(scorer)) => {
                scorer.observe(&row, Some(judged));
                carried
            }
            (_, scorer) => {
                let learnt = learnt_rules
                    .map(|r| LearntCheck::from(&r.check(judged)))
                    .unwrap_or_default();
                let verdict = match scorer {
                    Ok(scorer) => scorer.score_second(&row, Some(judged)),
                    Err(reason) => Verdict::not_scored(reason),
                };
                if pace == Pace::Closing {
                    self.paced.last = Some((row.t, learnt.clone(), verdict.clone()));
                }
                (learnt, verdict)
            }
        };
        let decision = decision_of(&check, learnt, &verdict, pace);
        Judged { row, decision }
    }
}

/// The rules learnt on this vehicle, checked on a row (or on the last row that judged
/// them, for a row that carries their verdict).
#[derive(Clone, Default)]
struct LearntCheck {
    violations: Vec<matrix::Violation>,
    checked: usize,
    not_checked: usize,
}

impl From<&RowCheck> for LearntCheck {
    fn from(check: &RowCheck) -> LearntCheck {
        LearntCheck {
            violations: check
                .violations
                .iter()
                .map(|v| matrix::Violation {
                    learnt: true,
                    ..matrix::Violation::from(v)
                })
                .collect(),
            checked: check.checked,
            not_checked: check.not_checked,
        }
    }
}

impl Paced {
    /// Whether the learnt evidence of `model` is judged on a row at `t`, `step` after the
    /// last: on every row, unless the model judges at its own pace and the rows are
    /// shorter than its own; then on the first row a whole model row after the last one
    /// that judged it.
    fn pace(&self, model: &Model, t: f64, step: Option<f64>) -> Pace {
        let own = 1.0 / model.rows_per_second();
        // A quarter of a row's slack: rows whose times are not exact multiples of their
        // length must not skip a model row.
        let slack = step.unwrap_or(0.0) / 4.0;
        let shorter = step.is_some_and(|s| s > 0.0 && s < own * 0.75);
        if !model.judges_at_own_pace() || !shorter {
            return Pace::EveryRow;
        }
        match &self.last {
            Some((last, ..)) if t - last < own - slack => Pace::Carried,
            _ => Pace::Closing,
        }
    }
}

/// The decision matrix over one row's rule checks and ensemble verdict.
fn decision_of(check: &RowCheck, learnt: LearntCheck, verdict: &Verdict, pace: Pace) -> Decision {
    let violations: Vec<matrix::Violation> = check
        .violations
        .iter()
        .map(matrix::Violation::from)
        .chain(learnt.violations)
        .collect();
    let rules_checked = check.checked + learnt.checked;
    let scored = verdict.not_scored.is_none();
    let judged = rules_checked > 0 || scored;
    let cell = Cell::of(!violations.is_empty(), scored && verdict.anomalous, judged);
    Decision {
        cell,
        violations,
        rules_checked,
        rules_not_checked: check.not_checked + learnt.not_checked,
        votes: verdict.votes.iter().map(matrix::Vote::from).collect(),
        ensemble_anomalous: scored && verdict.anomalous,
        not_scored: verdict.not_scored.clone(),
        // A verdict that could not score its row names no feature.
        most_unusual: verdict
            .top_feature
            .map(|(feature, sigma)| matrix::MostUnusual { feature, sigma }),
        pace,
    }
}

/// A judge plus the window: what a streaming command runs.
#[derive(Clone)]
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

    /// A judge already made, with its window.
    pub fn with_window(judge: Judge, window: WindowConfig) -> Engine {
        Engine {
            judge,
            window: Window::new(window),
        }
    }

    /// As [`Judge::set_vehicle`].
    pub fn set_vehicle(&mut self, vehicle: &Vehicle) -> Option<String> {
        self.judge.set_vehicle(vehicle)
    }

    /// Judges a row and moves the window; returns the alert raised or cleared by it.
    pub fn step(&mut self, row: Row) -> (Judged, Option<Change>) {
        let judged = self.judge.judge(row);
        let change = self.window.push_judged(&judged);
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
    on_problem: impl FnMut(&str),
) -> Result<Vec<Judged>, EngineError> {
    // Both the rows (a profile set aside) and the notes report problems.
    let on_problem = std::cell::RefCell::new(on_problem);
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
                if let Some(line) = judge.set_vehicle(&v) {
                    (on_problem.borrow_mut())(&line);
                }
            }
            out.push(judge.judge(row));
            Ok::<(), EngineError>(())
        },
        |note| {
            match note {
                Note::Problem(p) => (on_problem.borrow_mut())(&p.to_string()),
                Note::Clock(text) => (on_problem.borrow_mut())(&text),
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
