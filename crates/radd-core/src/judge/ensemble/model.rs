//! The trained ensemble: fitting, threshold calibration on held-back flights, the model
//! file, and the per-stream [`Scorer`].

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use linfa_nn::distance::L2Dist;
use linfa_nn::{KdTree, NearestNeighbour};
use ndarray::{Array2, ArrayView1};

use super::neighbours::{Columns, Scratch};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_xoshiro::Xoshiro256Plus;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::dbscan::DbscanDetector;
use super::detector::{
    Detector, FitError, Inconsistent, Neighbourhoods, Points, Query, TrainSet, quantile,
};
use super::features::{EXTENDED, Feature, FeatureState};
use super::kmeans::KMeansDetector;
use super::lof::LofDetector;
use super::ocsvm::OcsvmDetector;
use super::optics::OpticsDetector;
pub use super::registry::MODELS;
use super::registry::{Kind, Registry, Scoring};
use super::scaler::Scaler;
use super::vote::{Verdict, Vote, VoteConfig};
use crate::stream::Flight;
use crate::telemetry::DEFAULT_RATE_HZ;
use crate::telemetry::row::{Phase, Row};
use crate::telemetry::span::{JUDGED_SPAN_S, Span};

/// The model built into radd, trained on the normal flights of fixtures/manifest.toml
/// that are not held out (the command is in the file's provenance; a test re-trains it
/// and checks it is identical).
pub const BUILTIN_JSON: &str = include_str!("default_model.json");

/// What the first key of a model file says.
pub const FORMAT: &str = "radd-ensemble";
/// Bumped whenever a saved model would be read differently. Version 1 files (the five
/// detectors under fixed keys, weights as a list) are read and converted.
pub const FORMAT_VERSION: u32 = 2;

/// Length of the blocks a flight is cut into when no flight is held back to set the
/// thresholds (`Model::calibrate_cross_fitted`): longer than the alert window and the
/// seconds over which a vehicle's state carries from row to row, so that a scored row's
/// neighbours were not fitted on.
pub const CROSS_FIT_BLOCK_S: f64 = 10.0;

/// How many folds the blocks are dealt into: each is scored by a model fitted on the
/// others.
pub const CROSS_FIT_FOLDS: usize = 5;

/// Everything `radd train` can be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    pub features: Vec<Feature>,
    /// Standardise features with the training rows' mean and standard deviation.
    pub standardise: bool,
    /// Also train on (and judge) INITIALISATION rows: on the ground, disarmed.
    pub include_initialisation: bool,
    /// Every n-th flight (by position in the list) is held back from fitting and used to
    /// set the thresholds; 0 = thresholds from the training rows.
    pub holdout_every: usize,
    /// Each detector's threshold is this quantile of its scores on held-back rows.
    pub quantile: f64,
    /// With no flight held back, set the thresholds on rows a fit never saw all the same
    /// (`Model::calibrate_cross_fitted`) instead of on the training rows.
    pub cross_fit: bool,
    pub seed: u64,
    /// Most training rows the detectors keep (seeded sample): bounds the cost of scoring a
    /// row, which scans them all, whatever the size of the training set.
    pub max_rows: usize,
    /// Each detector's parameters, by its name; one not named fits with its defaults.
    pub params: BTreeMap<String, Value>,
    pub vote: VoteConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        let params = Registry::builtin()
            .kinds()
            .iter()
            .filter_map(|k| Some((k.name.to_string(), k.default_params().ok()?)))
            .collect();
        TrainConfig {
            features: EXTENDED.to_vec(),
            standardise: true,
            include_initialisation: false,
            holdout_every: 3,
            quantile: 0.99,
            cross_fit: false,
            seed: 1,
            max_rows: 2000,
            params,
            vote: VoteConfig::default(),
        }
    }
}

impl TrainConfig {
    /// `D`'s parameters: as configured, else its defaults.
    pub fn params<D: Detector>(&self) -> D::Params {
        self.params
            .get(D::NAME)
            .and_then(|v| serde_json::from_value(v.clone()).ok())
            .unwrap_or_default()
    }

    /// Changes `D`'s parameters.
    ///
    /// # Errors
    /// The parameters do not turn into JSON (a map with keys that are not strings).
    pub fn set_params<D: Detector>(
        &mut self,
        change: impl FnOnce(&mut D::Params),
    ) -> Result<(), serde_json::Error> {
        let mut p = self.params::<D>();
        change(&mut p);
        self.params
            .insert(D::NAME.to_string(), serde_json::to_value(p)?);
        Ok(())
    }

    /// The parameters a detector of `kind` fits with.
    fn params_of(&self, kind: &Kind) -> Result<Value, TrainError> {
        match self.params.get(kind.name) {
            Some(v) => Ok(v.clone()),
            None => kind
                .default_params()
                .map_err(|e| TrainError::Config(format!("{}: parameters: {e}", kind.name))),
        }
    }
}

/// Held-back flights a model's thresholds must come from for it to judge every row of a
/// stream read faster than it was learnt at, rather than once per row of its own length.
/// Thresholds set on the fitted rows themselves know those rows and not the ones between
/// them that shorter rows judge (a profile of one flight alerted on that very flight at
/// 5 rows/s, not at 1); set on one held-back flight they know that flight's noise.
/// Profiles of the SITL quad learnt from 1–5 flights (at most one held back) raised
/// 8–56 % more alerts on its other normal flights judged every 0.2-s row than at 1 row/s;
/// from 8 flights (two held back or more) the same number (docs/guide/eval.md, "A
/// model's pace").
pub const FAST_MIN_CALIBRATION_FLIGHTS: usize = 2;

/// Where a model came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct Provenance {
    /// Flights the detectors were fitted on.
    pub flights: Vec<String>,
    /// Flights held back to set the thresholds.
    pub calibration_flights: Vec<String>,
    /// Rows fitted on (before the cap) and used for calibration.
    pub rows: usize,
    pub calibration_rows: usize,
    /// Rows left out: wrong phase, or a feature missing.
    pub skipped_rows: usize,
    /// UTC, ISO 8601.
    pub created: String,
    pub command: String,
    pub radd_version: String,
    /// Rows per second of the flights it was trained on (`None`: a model written before
    /// radd kept it, trained at 1). It judges rows of the same length: on shorter rows
    /// its features swing wider and the window's rows are no longer independent votes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rows_per_second: Option<f64>,
}

/// A trained ensemble: the shared reference points and scaler, and its detectors in vote
/// order.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub format: String,
    pub version: u32,
    pub features: Vec<Feature>,
    /// Phases the model was trained on; rows of other phases are not scored.
    pub phases: Vec<Phase>,
    pub scaler: Scaler,
    /// How the thresholds were set, in words.
    pub thresholds_from: String,
    pub vote: VoteConfig,
    /// Standardised training rows, the core a detector asked for (DBSCAN's) first.
    pub reference: Points,
    /// How many of the reference's first points are that core (0: none asked for).
    pub core: usize,
    pub detectors: Vec<Box<dyn Scoring>>,
    pub config: TrainConfig,
    pub provenance: Provenance,
    /// The reference points laid out for scoring, rebuilt on load.
    columns: Columns,
}

/// A model file as it is written: the model with each detector's state under its name.
#[derive(Serialize, Deserialize)]
struct ModelFile {
    format: String,
    version: u32,
    features: Vec<Feature>,
    phases: Vec<Phase>,
    scaler: Scaler,
    thresholds_from: String,
    vote: VoteConfig,
    reference: Points,
    core: usize,
    /// `{"name": …, state…}` in vote order.
    detectors: Vec<Value>,
    config: TrainConfig,
    provenance: Provenance,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    // Each cause is part of the message, not a separate source, so it is printed once.
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{}: not a radd model: bad JSON at line {line}, column {column}: {what}", path.display())]
    Json {
        path: PathBuf,
        line: usize,
        column: usize,
        what: String,
    },
    #[error("{}: not a radd ensemble model ({what})", path.display())]
    Format { path: PathBuf, what: String },
    #[error(
        "{}: model format version {found} is not supported (this radd reads version {FORMAT_VERSION}, and converts version 1); retrain it with `radd train`",
        path.display()
    )]
    Version { path: PathBuf, found: u64 },
    #[error("{}: inconsistent model: {what}", path.display())]
    Invalid { path: PathBuf, what: String },
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("no training rows: {0}")]
    NoRows(String),
    #[error(transparent)]
    Fit(#[from] FitError),
    #[error("{0}")]
    Config(String),
}

/// Feature rows of one flight that the model would score, plus how many were left out.
pub fn feature_rows(features: &[Feature], phases: &[Phase], rows: &[Row]) -> (Points, usize) {
    let mut state = FeatureState::new();
    let mut buf = vec![0.0; features.len()];
    let mut out = Points::new(features.len());
    let mut skipped = 0;
    for row in rows {
        // Every row moves the state on, so differences span exactly one row.
        let ok = state.extract(features, row, &mut buf).is_ok();
        if ok && phases.contains(&row.phase) {
            out.push(&buf);
        } else {
            skipped += 1;
        }
    }
    (out, skipped)
}

fn phases_for(cfg: &TrainConfig) -> Vec<Phase> {
    Phase::ALL
        .iter()
        .copied()
        .filter(|p| cfg.include_initialisation || *p != Phase::Initialisation)
        .collect()
}

/// k nearest of every point of `x` among the others, by one k-d tree query each.
fn neighbourhoods(x: &Array2<f64>, k: usize) -> Result<Neighbourhoods, FitError> {
    let index = KdTree
        .from_batch(x, L2Dist)
        .map_err(|e| FitError::Failed("k-d tree", e.to_string()))?;
    let mut out = Vec::with_capacity(x.nrows());
    for (i, p) in x.rows().into_iter().enumerate() {
        let found = index
            .k_nearest(p, k + 1)
            .map_err(|e| FitError::Failed("k-d tree", e.to_string()))?;
        let mut nb: Vec<(usize, f64)> = found
            .into_iter()
            .filter(|(_, j)| *j != i)
            .map(|(q, j)| (j, distance_views(p, q)))
            .collect();
        // With more than k duplicates of a point, the point itself may not be among the
        // k + 1 returned: then drop the farthest instead.
        nb.truncate(k);
        out.push(nb);
    }
    Ok(out)
}

fn distance_views(a: ArrayView1<'_, f64>, b: ArrayView1<'_, f64>) -> f64 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn finite(t: f64) -> f64 {
    if t.is_nan() {
        f64::MAX
    } else {
        t.clamp(-f64::MAX, f64::MAX)
    }
}

impl Model {
    /// Neighbours looked up per row: as many as the detector that needs most asks for.
    pub fn k_query(&self) -> usize {
        self.detectors
            .iter()
            .map(|d| d.query_neighbours())
            .max()
            .unwrap_or(0)
            .max(1)
    }

    /// Fits the built-in detectors on `raw` feature rows (thresholds from the training
    /// rows).
    pub fn fit(raw: &Points, cfg: &TrainConfig) -> Result<Model, TrainError> {
        Model::fit_with(&Registry::builtin(), raw, cfg)
    }

    /// Fits the detectors of `registry` on `raw` feature rows (thresholds from the
    /// training rows).
    pub fn fit_with(
        registry: &Registry,
        raw: &Points,
        cfg: &TrainConfig,
    ) -> Result<Model, TrainError> {
        cfg.vote
            .validate(&registry.names())
            .map_err(|e| TrainError::Config(e.to_string()))?;
        if cfg.features.is_empty() || raw.dim != cfg.features.len() {
            return Err(TrainError::Config(
                "no features, or rows of another width".into(),
            ));
        }
        if !(0.0..=1.0).contains(&cfg.quantile) {
            return Err(TrainError::Config(format!(
                "quantile {} is not between 0 and 1",
                cfg.quantile
            )));
        }
        let kinds: Vec<(&Kind, Value)> = registry
            .kinds()
            .iter()
            .map(|k| cfg.params_of(k).map(|p| (k, p)))
            .collect::<Result<_, _>>()?;
        let scaler = Scaler::fit(&raw.data, raw.dim, cfg.standardise);
        let n = raw.len();
        let keep: Vec<usize> = if n > cfg.max_rows {
            let mut rng = Xoshiro256Plus::seed_from_u64(cfg.seed);
            let mut idx = sample(&mut rng, n, cfg.max_rows).into_vec();
            idx.sort_unstable();
            idx
        } else {
            (0..n).collect()
        };
        let mut z = Points::new(raw.dim);
        let mut buf = vec![0.0; raw.dim];
        for i in keep {
            scaler.apply(raw.row(i), &mut buf);
            z.push(&buf);
        }
        let mut k = 1;
        for (kind, p) in &kinds {
            let need = kind
                .fit_neighbours(p)
                .map_err(|e| TrainError::Config(format!("{}: parameters: {e}", kind.name)))?;
            k = k.max(need);
        }
        let min_rows = k + 1;
        if z.len() < min_rows {
            return Err(TrainError::NoRows(format!(
                "{} rows; the detectors need at least {min_rows}",
                z.len()
            )));
        }
        let knn = neighbourhoods(&z.to_array(), k)?;

        // The core a detector asks for first, so that it is a contiguous block of the
        // reference.
        let all = TrainSet {
            x: &z,
            knn: &knn,
            seed: cfg.seed,
        };
        let mut core = None;
        for (kind, p) in &kinds {
            if let Some(c) = kind.core(&all, p)? {
                core = Some(c);
                break;
            }
        }
        let core = core.unwrap_or_else(|| vec![false; z.len()]);
        let mut order: Vec<usize> = (0..z.len()).filter(|&i| core[i]).collect();
        let n_core = order.len();
        order.extend((0..z.len()).filter(|&i| !core[i]));
        let mut new_index = vec![0; z.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let mut reference = Points::new(z.dim);
        for &old in &order {
            reference.push(z.row(old));
        }
        let knn: Neighbourhoods = order
            .iter()
            .map(|&old| knn[old].iter().map(|&(j, d)| (new_index[j], d)).collect())
            .collect();

        let train = TrainSet {
            x: &reference,
            knn: &knn,
            seed: cfg.seed,
        };
        let detectors = kinds
            .iter()
            .map(|(kind, p)| kind.fit(&train, p))
            .collect::<Result<Vec<_>, _>>()?;
        let mut model = Model {
            format: FORMAT.into(),
            version: FORMAT_VERSION,
            features: cfg.features.clone(),
            phases: phases_for(cfg),
            scaler,
            thresholds_from: "training rows".into(),
            vote: cfg.vote.clone(),
            reference,
            core: n_core,
            detectors,
            config: cfg.clone(),
            provenance: Provenance {
                rows: n,
                ..Provenance::default()
            },
            columns: Columns::default(),
        };
        model.sanitise_thresholds();
        model.prepare();
        Ok(model)
    }

    fn sanitise_thresholds(&mut self) {
        for d in &mut self.detectors {
            let t = finite(d.threshold());
            d.set_threshold(t);
        }
    }

    fn prepare(&mut self) {
        self.columns = Columns::new(&self.reference, |j| !self.scaler.is_ignored(j));
        for d in &mut self.detectors {
            d.prepare();
        }
    }

    /// Sets every detector's threshold to the `q` quantile of its scores on `flights`,
    /// rows the fit never saw. Returns the number of rows scored.
    pub fn calibrate(&mut self, flights: &[&[Row]], q: f64) -> usize {
        let mut scores: Vec<Vec<f64>> = vec![Vec::new(); self.detectors.len()];
        self.collect_scores(flights, &mut scores);
        self.set_thresholds(&scores, q, "rows of held-back flights")
    }

    /// Each detector's scores on `flights`, appended to `scores`.
    fn collect_scores(&self, flights: &[&[Row]], scores: &mut [Vec<f64>]) {
        for rows in flights {
            for v in self.score_rows(rows) {
                for (s, vote) in scores.iter_mut().zip(&v.votes) {
                    s.push(vote.score);
                }
            }
        }
    }

    /// Sets each detector's threshold to the `q` quantile of its `scores` (on rows the
    /// fit never saw, `of_what`); returns how many rows they are. With none, the
    /// thresholds stay.
    fn set_thresholds(&mut self, scores: &[Vec<f64>], q: f64, of_what: &str) -> usize {
        let n = scores.first().map_or(0, Vec::len);
        if n == 0 {
            return 0;
        }
        for (d, s) in self.detectors.iter_mut().zip(scores) {
            d.set_threshold(quantile(s, q));
        }
        self.sanitise_thresholds();
        self.thresholds_from = format!("quantile {q} of each detector's scores on {n} {of_what}");
        n
    }

    /// With no flight held back, the thresholds still come from rows a fit never saw: of
    /// two flights or more, each flight is scored by a model fitted on the others; a
    /// single flight is cut into blocks of [`CROSS_FIT_BLOCK_S`], dealt into
    /// [`CROSS_FIT_FOLDS`] folds, and each fold is scored by a model fitted on the rest.
    /// Scored on the rows it was fitted on, a detector puts its threshold inside the noise
    /// of those very rows, and the next flight's ordinary rows cross it.
    fn calibrate_cross_fitted(
        &mut self,
        registry: &Registry,
        flights: &[&[Row]],
        cfg: &TrainConfig,
    ) -> usize {
        let phases = phases_for(cfg);
        let by_flight = flights.len() >= 2;
        let folds: Vec<Vec<&[Row]>> = if by_flight {
            flights.iter().map(|rows| vec![*rows]).collect()
        } else {
            let mut folds = vec![Vec::new(); CROSS_FIT_FOLDS];
            for rows in flights {
                let t0 = rows.first().map_or(0.0, |r| r.t);
                let block = |r: &Row| ((r.t - t0) / CROSS_FIT_BLOCK_S).floor();
                for (k, b) in rows.chunk_by(|a, b| block(a) == block(b)).enumerate() {
                    folds[k % CROSS_FIT_FOLDS].push(b);
                }
            }
            folds
        };
        let mut scores: Vec<Vec<f64>> = vec![Vec::new(); self.detectors.len()];
        for held in 0..folds.len() {
            let mut raw = Points::new(cfg.features.len());
            for rows in folds
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != held)
                .flat_map(|(_, f)| f)
            {
                raw.data
                    .extend_from_slice(&feature_rows(&cfg.features, &phases, rows).0.data);
            }
            // Too few rows to fit the other folds on: the training rows' thresholds stay.
            let Ok(part) = Model::fit_with(registry, &raw, cfg) else {
                return 0;
            };
            part.collect_scores(&folds[held], &mut scores);
        }
        self.set_thresholds(
            &scores,
            cfg.quantile,
            &if by_flight {
                "rows of the fitted flights, each scored by a model fitted on the others"
                    .to_string()
            } else {
                format!(
                    "rows of the fitted flight, each {CROSS_FIT_BLOCK_S}-s block scored by a model fitted on the other folds"
                )
            },
        )
    }

    /// Trains the built-in detectors on whole flights: every `holdout_every`-th flight is
    /// held back and sets the thresholds, the others are fitted on.
    pub fn train(
        flights: &[Flight],
        cfg: &TrainConfig,
        command: &str,
    ) -> Result<Model, TrainError> {
        Model::train_with(&Registry::builtin(), flights, cfg, command)
    }

    /// As [`Model::train`], with the detectors of `registry`.
    pub fn train_with(
        registry: &Registry,
        flights: &[Flight],
        cfg: &TrainConfig,
        command: &str,
    ) -> Result<Model, TrainError> {
        let phases = phases_for(cfg);
        let hold = |i: usize| {
            cfg.holdout_every > 0 && flights.len() > 1 && (i + 1) % cfg.holdout_every == 0
        };
        let mut raw = Points::new(cfg.features.len());
        let mut skipped = 0;
        let (mut fit_names, mut cal_names, mut cal) = (Vec::new(), Vec::new(), Vec::new());
        let mut fitted: Vec<&[Row]> = Vec::new();
        for (i, f) in flights.iter().enumerate() {
            if hold(i) {
                cal_names.push(file_name(&f.name));
                cal.push(f.rows.as_slice());
            } else {
                let (p, s) = feature_rows(&cfg.features, &phases, &f.rows);
                raw.data.extend_from_slice(&p.data);
                skipped += s;
                fit_names.push(file_name(&f.name));
                fitted.push(f.rows.as_slice());
            }
        }
        if raw.is_empty() {
            return Err(TrainError::NoRows(format!(
                "none of the {} flights has a row with every feature ({})",
                fit_names.len(),
                cfg.features
                    .iter()
                    .map(|f| f.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let mut model = Model::fit_with(registry, &raw, cfg)?;
        let cal_rows = if cal.is_empty() && cfg.cross_fit {
            model.calibrate_cross_fitted(registry, &fitted, cfg)
        } else {
            model.calibrate(&cal, cfg.quantile)
        };
        model.provenance = Provenance {
            flights: fit_names,
            calibration_flights: cal_names,
            rows: raw.len(),
            calibration_rows: cal_rows,
            skipped_rows: skipped,
            created: crate::files::rfc3339_utc(std::time::SystemTime::now()),
            command: command.into(),
            radd_version: env!("CARGO_PKG_VERSION").into(),
            rows_per_second: flights.first().map(Flight::rows_per_second),
        };
        Ok(model)
    }

    /// Rows per second it was trained on: the length of the row it judges (a shorter row
    /// is judged as the row of this length that ends with it).
    pub fn rows_per_second(&self) -> f64 {
        self.provenance.rows_per_second.unwrap_or(1.0)
    }

    /// Rows per second a stream is read at for this model when the user does not say:
    /// radd's [`DEFAULT_RATE_HZ`], or the rate it was learnt at if that is faster still.
    pub fn default_rows_per_second(&self) -> f64 {
        self.rows_per_second().max(DEFAULT_RATE_HZ)
    }

    /// Whether the model judges a stream of shorter rows only once per row of its own
    /// length, its vote standing for the rows between: its thresholds were set on fewer
    /// than [`FAST_MIN_CALIBRATION_FLIGHTS`] held-back flights, so they hold for the rows
    /// it was learnt on and not for every shorter row.
    pub fn judges_at_own_pace(&self) -> bool {
        self.provenance.calibration_flights.len() < FAST_MIN_CALIBRATION_FLIGHTS
    }

    /// The built-in model, parsed once and shared.
    ///
    /// # Panics
    /// Never for a build that passed its tests: the model is compiled in, and a test
    /// parses it.
    pub fn builtin() -> Arc<Model> {
        static BUILTIN: OnceLock<Arc<Model>> = OnceLock::new();
        Arc::clone(BUILTIN.get_or_init(|| {
            // Compiled in and checked by a test: a failure here is a build defect, not
            // bad input.
            #[allow(clippy::expect_used)]
            let model = Model::from_json(BUILTIN_JSON, Path::new("<built-in model>"))
                .expect("the built-in model parses");
            Arc::new(model)
        }))
    }

    /// A scorer for one stream of rows, borrowing the model.
    pub fn scorer(&self) -> Scorer<&Model> {
        Scorer::new(self)
    }

    /// The detectors' names, in vote order.
    pub fn detector_names(&self) -> Vec<String> {
        self.detectors
            .iter()
            .map(|d| d.name().to_string())
            .collect()
    }

    /// The detector of type `D`, if the model has one.
    pub fn detector<D: Detector>(&self) -> Option<&D> {
        self.detectors
            .iter()
            .find_map(|d| d.as_any().downcast_ref::<D>())
    }

    /// Scores the rows of one stream in order.
    pub fn score_rows(&self, rows: &[Row]) -> Vec<Verdict> {
        let mut s = self.scorer();
        rows.iter().map(|r| s.score(r)).collect()
    }

    fn file(&self) -> Result<ModelFile, serde_json::Error> {
        let detectors = self
            .detectors
            .iter()
            .map(|d| {
                let mut state = d.state()?;
                if let Value::Object(map) = &mut state {
                    map.insert("name".into(), Value::String(d.name().into()));
                }
                Ok(state)
            })
            .collect::<Result<_, serde_json::Error>>()?;
        Ok(ModelFile {
            format: self.format.clone(),
            version: self.version,
            features: self.features.clone(),
            phases: self.phases.clone(),
            scaler: self.scaler.clone(),
            thresholds_from: self.thresholds_from.clone(),
            vote: self.vote.clone(),
            reference: self.reference.clone(),
            core: self.core,
            detectors,
            config: self.config.clone(),
            provenance: self.provenance.clone(),
        })
    }

    pub fn to_json(&self) -> String {
        // Plain structs of numbers and strings, and maps with string keys: it cannot fail.
        self.file()
            .and_then(|f| serde_json::to_string(&f))
            .unwrap_or_default()
    }

    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        std::fs::write(path, self.to_json()).map_err(|err| ModelError::Io {
            path: path.to_path_buf(),
            err,
        })
    }

    /// A model file of the built-in detectors.
    pub fn load(path: &Path) -> Result<Model, ModelError> {
        Model::load_with(&Registry::builtin(), path)
    }

    /// A model file whose detectors are in `registry`.
    pub fn load_with(registry: &Registry, path: &Path) -> Result<Model, ModelError> {
        let text = crate::files::read_capped(path, crate::files::MAX_MODEL_BYTES, "a model file")
            .map_err(|err| ModelError::Io {
            path: path.to_path_buf(),
            err,
        })?;
        Model::from_json_with(registry, &text, path)
    }

    /// Parses a model file's text; `path` only names it in errors.
    pub fn from_json(text: &str, path: &Path) -> Result<Model, ModelError> {
        Model::from_json_with(&Registry::builtin(), text, path)
    }

    /// Parses a model file's text, its detectors from `registry`; `path` only names it in
    /// errors.
    pub fn from_json_with(
        registry: &Registry,
        text: &str,
        path: &Path,
    ) -> Result<Model, ModelError> {
        let p = || path.to_path_buf();
        let mut value: Value = serde_json::from_str(text).map_err(|e| ModelError::Json {
            path: p(),
            line: e.line(),
            column: e.column(),
            what: e.to_string(),
        })?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            Some(other) => {
                return Err(ModelError::Format {
                    path: p(),
                    what: format!("format `{other}`"),
                });
            }
            None => {
                return Err(ModelError::Format {
                    path: p(),
                    what: "no `format` key".into(),
                });
            }
        }
        match value.get("version").and_then(Value::as_u64) {
            Some(v) if v == u64::from(FORMAT_VERSION) => {}
            Some(1) => upgrade_v1(&mut value),
            Some(v) => {
                return Err(ModelError::Version {
                    path: p(),
                    found: v,
                });
            }
            None => {
                return Err(ModelError::Format {
                    path: p(),
                    what: "no numeric `version` key".into(),
                });
            }
        }
        let invalid = |what: String| ModelError::Invalid { path: p(), what };
        let file: ModelFile = serde_json::from_value(value).map_err(|e| invalid(e.to_string()))?;
        let mut detectors = Vec::with_capacity(file.detectors.len());
        for mut state in file.detectors {
            let name = match &mut state {
                Value::Object(map) => match map.remove("name") {
                    Some(Value::String(n)) => n,
                    _ => return Err(invalid("a detector without a name".into())),
                },
                _ => return Err(invalid("a detector that is not an object".into())),
            };
            let kind = registry
                .get(&name)
                .ok_or_else(|| invalid(format!("no detector named `{name}` in this radd")))?;
            detectors.push(
                kind.load(state)
                    .map_err(|e| invalid(format!("{name}: {e}")))?,
            );
        }
        let mut model = Model {
            format: file.format,
            version: FORMAT_VERSION,
            features: file.features,
            phases: file.phases,
            scaler: file.scaler,
            thresholds_from: file.thresholds_from,
            vote: file.vote,
            reference: file.reference,
            core: file.core,
            detectors,
            config: file.config,
            provenance: file.provenance,
            columns: Columns::default(),
        };
        model
            .validate()
            .map_err(|Inconsistent(what)| invalid(what))?;
        model.prepare();
        Ok(model)
    }

    /// Checks that every part agrees with every other, so that scoring cannot index out
    /// of bounds.
    fn validate(&self) -> Result<(), Inconsistent> {
        let d = self.features.len();
        if d == 0 {
            return Err(Inconsistent("no features".into()));
        }
        let dims = [
            ("scaler means", self.scaler.mean.len()),
            ("scaler factors", self.scaler.factor.len()),
            ("reference points", self.reference.dim),
        ];
        for (what, n) in dims {
            if n != d {
                return Err(Inconsistent(format!(
                    "{d} features but {what} have {n} values"
                )));
            }
        }
        if self.reference.data.len() % d != 0 {
            return Err(Inconsistent(
                "a point list is not a whole number of points".into(),
            ));
        }
        let n = self.reference.len();
        if n == 0 || self.detectors.is_empty() {
            return Err(Inconsistent("no reference points or no detectors".into()));
        }
        if self.core > n {
            return Err(Inconsistent(format!(
                "a core of {} of {n} reference points",
                self.core
            )));
        }
        for det in &self.detectors {
            det.validate(d, n)?;
        }
        // Training needs more points than neighbours; a file that says otherwise would
        // also size the scorer's neighbour buffer from an unchecked number.
        if self.k_query() >= n {
            return Err(Inconsistent(format!(
                "the detectors ask for {} neighbours of {n} reference points",
                self.k_query()
            )));
        }
        if self
            .reference
            .data
            .iter()
            .chain(&self.scaler.mean)
            .chain(&self.scaler.factor)
            .any(|v| !v.is_finite())
        {
            return Err(Inconsistent("a stored value is not finite".into()));
        }
        self.vote
            .validate(&self.detectors.iter().map(|d| d.name()).collect::<Vec<_>>())
            .map_err(|e| Inconsistent(e.to_string()))
    }

    /// Features the model ignores because they never varied in its training rows.
    pub fn ignored_features(&self) -> Vec<Feature> {
        self.scaler
            .ignored()
            .filter_map(|j| self.features.get(j).copied())
            .collect()
    }
}

/// A version 1 file in version 2's terms: the five detectors under their fixed keys
/// become the named list (DBSCAN's core its count), the weights a map by name.
fn upgrade_v1(value: &mut Value) {
    const KEYS: [(&str, &str); 5] = [
        ("kmeans", KMeansDetector::NAME),
        ("dbscan", DbscanDetector::NAME),
        ("optics", OpticsDetector::NAME),
        ("lof", LofDetector::NAME),
        ("ocsvm", OcsvmDetector::NAME),
    ];
    fn weights_by_name(vote: &mut Value) {
        let Value::Object(vote) = vote else {
            return;
        };
        if let Some(Value::Array(w)) = vote.get("weights") {
            let named = KEYS
                .iter()
                .zip(w)
                .map(|((_, name), w)| ((*name).to_string(), w.clone()))
                .collect();
            vote.insert("weights".into(), Value::Object(named));
        }
    }
    let Value::Object(m) = value else {
        return;
    };
    m.insert("version".into(), Value::from(FORMAT_VERSION));
    let core = m
        .get("dbscan")
        .and_then(|d| d.get("n_core"))
        .cloned()
        .unwrap_or(Value::from(0));
    m.insert("core".into(), core);
    let mut detectors = Vec::new();
    for (key, name) in KEYS {
        if let Some(Value::Object(mut state)) = m.remove(key) {
            state.insert("name".into(), Value::String(name.into()));
            detectors.push(Value::Object(state));
        }
    }
    m.insert("detectors".into(), Value::Array(detectors));
    if let Some(vote) = m.get_mut("vote") {
        weights_by_name(vote);
    }
    if let Some(Value::Object(cfg)) = m.get_mut("config") {
        let mut params = serde_json::Map::new();
        for (key, name) in KEYS {
            if let Some(p) = cfg.remove(key) {
                params.insert(name.into(), p);
            }
        }
        cfg.insert("params".into(), Value::Object(params));
        if let Some(vote) = cfg.get_mut("vote") {
            weights_by_name(vote);
        }
    }
}

/// A flight as the provenance names it: its file name, not where it was read from.
fn file_name(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map_or_else(|| path.to_string(), |n| n.to_string_lossy().into_owned())
}

/// Judges the rows of one stream against a model (borrowed, or shared with an
/// [`Arc`]); keeps what features need from the previous row.
///
/// On rows shorter than the model's own (0.2-s rows, a model trained on one-second
/// rows) each row is judged as the row of the model's length that ends with it: the
/// rows of that span are combined as the assembler combines samples, and the features
/// that compare with the previous row compare with the one a model row earlier. The
/// model then sees what it was trained on, refreshed every row.
#[derive(Clone)]
pub struct Scorer<M: Deref<Target = Model>> {
    model: M,
    /// One per row of a model row (one at the model's own rate): each sees the spans
    /// one model row apart.
    states: Vec<FeatureState>,
    rows_scored: usize,
    last_scored_t: Option<f64>,
    /// The rows of the last model row.
    span: Span,
    raw: Vec<f64>,
    z: Vec<f64>,
    knn: Vec<(usize, f64)>,
    neighbours: Scratch,
}

impl<M: Deref<Target = Model>> Scorer<M> {
    pub fn new(model: M) -> Scorer<M> {
        let n = model.features.len();
        let span = Span::new(1.0 / model.rows_per_second());
        let knn = Vec::with_capacity(model.k_query().min(model.reference.len()));
        Scorer {
            model,
            states: vec![FeatureState::new()],
            rows_scored: 0,
            last_scored_t: None,
            span,
            raw: vec![0.0; n],
            z: vec![0.0; n],
            knn,
            neighbours: Scratch::default(),
        }
    }

    pub fn model(&self) -> &M {
        &self.model
    }

    /// Takes a row into the span without judging it: a row between the ones a model that
    /// judges at its own pace scores ([`Model::judges_at_own_pace`]). `second` as in
    /// [`Scorer::score_second`]: a model that judges it keeps no span of its own.
    pub fn observe(&mut self, row: &Row, second: Option<&Row>) {
        if second.is_none() || !self.judges_the_rules_second() {
            self.span.push(row);
        }
    }

    /// Whether the model's own row is the second the rules judge ([`JUDGED_SPAN_S`]).
    fn judges_the_rules_second(&self) -> bool {
        (1.0 / self.model.rows_per_second() - JUDGED_SPAN_S).abs() < 1e-9
    }

    pub fn score(&mut self, row: &Row) -> Verdict {
        self.score_second(row, None)
    }

    /// [`Scorer::score`], given `second`: the rows of the last [`JUDGED_SPAN_S`] already
    /// combined, ending with `row` (what the rules judge). A model learnt on rows of that
    /// length judges it rather than combine the same rows again.
    pub fn score_second(&mut self, row: &Row, second: Option<&Row>) -> Verdict {
        let own = 1.0 / self.model.rows_per_second();
        let step = self.last_scored_t.map(|t0| row.t - t0);
        self.last_scored_t = Some(row.t);
        let given = second.filter(|_| self.judges_the_rules_second());
        if given.is_none() {
            self.span.push(row);
        }
        // As many feature states as rows in a model row, so that each compares spans one
        // model row apart.
        let per_own = step
            .filter(|s| *s > 0.0)
            .map_or(1, |s| ((own / s).round() as usize).clamp(1, 1000));
        if per_own != self.states.len() {
            self.states = vec![FeatureState::new(); per_own];
            self.rows_scored = 0;
        }
        let state = &mut self.states[self.rows_scored % per_own];
        self.rows_scored += 1;
        let m = &*self.model;
        let spanned = match given {
            Some(second) => Cow::Borrowed(second),
            None => self.span.combined(row),
        };
        let extracted = state.extract_except(&m.features, &spanned, &mut self.raw, |j| {
            m.scaler.is_ignored(j)
        });
        if !m.phases.contains(&row.phase) {
            return Verdict::not_scored(format!("{} rows are not judged by this model", row.phase));
        }
        if let Some(transition) = row.transition {
            return Verdict::not_scored(transition.describe().into());
        }
        if let Err(why) = extracted {
            return Verdict::not_scored(why.to_string());
        }
        self.judge()
    }

    /// Judges one row of already computed features (in the model's feature order), with
    /// no phase check and no per-stream state: for tests, benchmarks and callers with
    /// their own feature vectors.
    pub fn score_features(&mut self, raw: &[f64]) -> Verdict {
        let m = &*self.model;
        if raw.len() != m.features.len() {
            return Verdict::not_scored(format!(
                "{} values for {} features",
                raw.len(),
                m.features.len()
            ));
        }
        for (j, (&v, slot)) in raw.iter().zip(self.raw.iter_mut()).enumerate() {
            if !v.is_finite() && !m.scaler.is_ignored(j) {
                return Verdict::not_scored(format!("{}: value is {v}", m.features[j]));
            }
            *slot = v;
        }
        self.judge()
    }

    fn judge(&mut self) -> Verdict {
        let m = &*self.model;
        m.scaler.apply(&self.raw, &mut self.z);
        if let Some(j) = self.z.iter().position(|v| !v.is_finite()) {
            return Verdict::not_scored(format!(
                "{}: {} is out of range",
                m.features[j], self.raw[j]
            ));
        }
        if m.columns.is_empty() {
            return Verdict::not_scored("the model has no reference points".into());
        }
        let nearest_core = m.columns.search(
            &self.z,
            m.k_query(),
            m.core,
            &mut self.neighbours,
            &mut self.knn,
        );
        let q = Query {
            x: &self.z,
            knn: &self.knn,
            nearest_core,
        };
        let votes: Vec<Vote> = m
            .detectors
            .iter()
            .map(|d| {
                let score = d.score(&q);
                Vote {
                    model: d.name(),
                    score,
                    threshold: d.threshold(),
                    anomalous: d.is_anomalous(score),
                }
            })
            .collect();
        let anomalous = m.vote.decide(&votes);
        let top_feature = m.scaler.standardise.then(|| {
            let (j, z) = self.z.iter().enumerate().fold((0, 0.0f64), |b, (j, &z)| {
                if z.abs() > b.1.abs() { (j, z) } else { b }
            });
            (m.features[j].name(), z)
        });
        Verdict {
            votes,
            anomalous,
            not_scored: None,
            top_feature,
        }
    }

    /// One line per detector for the last verdict's votes.
    pub fn explain_votes(&self, verdict: &Verdict) -> Vec<String> {
        verdict
            .votes
            .iter()
            .filter_map(|v| {
                let d = self.model.detectors.iter().find(|d| d.name() == v.model)?;
                Some(d.explain(v.score))
            })
            .collect()
    }
}
