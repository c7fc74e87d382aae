//! A vehicle profile: the range rules and the ensemble learnt on one vehicle's normal
//! flights, with the identity of that vehicle. Absolute values (PWM, current, voltages)
//! are only normal for the airframe they were measured on, so a profile is applied only to
//! a vehicle that matches the identity it was learnt on ([`Profile::mismatch`]).
//!
//! On disk a profile is one JSON file: `{"format": "radd-profile", "version": 1,
//! "vehicle": …, "provenance": …, "rules": "<TOML>", "model": <model JSON>}`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::ensemble::features::{EXTENDED, Feature, FeatureState, PAPER};
use super::ensemble::model::{Model, ModelError, TrainConfig, TrainError};
use super::rules::mine::{self, MineConfig};
use super::rules::{RuleFileError, RuleSet};
use crate::stream::Flight;
use crate::telemetry::Phase;
use crate::text::sanitize;
use crate::vehicle::{Vehicle, VehicleKind};

/// The `format` key of a profile file.
pub const FORMAT: &str = "radd-profile";
/// The profile file version this radd reads and writes.
pub const FORMAT_VERSION: u64 = 1;
/// Rows per second `radd learn` reads flights at unless told otherwise, and so the
/// length of the row a profile judges. Learnt on 5 rows/s and judged with a 2-s window,
/// the frames' profiles raised 8 alerts on their normal flights against 1 at 1 row/s
/// (docs/guide/profiles.md): adjacent short rows are alike, so a window of them is fewer
/// independent votes than its length says, and the ranges mined break on their noise.
pub const LEARN_RATE_HZ: f64 = 1.0;
/// Rule ids of a profile start with this, so they never collide with the bundled rules.
pub const RULE_PREFIX: &str = "profile.";

/// Where a profile came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileProvenance {
    /// The normal flights it was learnt from, as given.
    pub logs: Vec<String>,
    /// When it was made (RFC 3339, UTC).
    pub created: String,
    pub radd_version: String,
    /// The command line that made it.
    pub command: String,
}

/// The file as serde sees it; the rules and the model are parsed by their own readers.
#[derive(Serialize, Deserialize)]
struct ProfileFile {
    format: String,
    version: u64,
    vehicle: Vehicle,
    provenance: ProfileProvenance,
    rules: String,
    model: Value,
}

/// A profile ready to judge with.
#[derive(Debug, Clone)]
pub struct Profile {
    /// What messages call it (the path it was loaded from, or where it will be saved).
    pub name: String,
    pub vehicle: Vehicle,
    pub provenance: ProfileProvenance,
    /// The rules as the TOML text they are stored as.
    pub rules_text: String,
    pub rules: RuleSet,
    pub model: Arc<Model>,
}

/// Why a profile could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    // Each cause is part of the message, not a separate source, so it is printed once.
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{}: not a radd profile: bad JSON at line {line}, column {column}: {what}", path.display())]
    Json {
        path: PathBuf,
        line: usize,
        column: usize,
        what: String,
    },
    #[error("{}: not a radd profile ({what})", path.display())]
    Format { path: PathBuf, what: String },
    #[error(
        "{}: profile format version {found} is not supported (this radd reads version {FORMAT_VERSION}); make it again with `radd learn`",
        path.display()
    )]
    Version { path: PathBuf, found: u64 },
    #[error("{}: the profile's rules: {err}", path.display())]
    Rules { path: PathBuf, err: RuleFileError },
    #[error("the profile's model: {0}")]
    Model(ModelError),
}

/// Why a profile could not be learnt.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("no flights to learn from")]
    NoFlights,
    #[error(
        "{first} and {other} are not the same vehicle ({}): a profile is learnt on one vehicle's flights",
        differences.join(", ")
    )]
    Identity {
        first: String,
        other: String,
        differences: Vec<String>,
    },
    #[error("the ensemble: {0}")]
    Train(#[from] TrainError),
    #[error("the mined rules: {0}")]
    Rules(#[from] RuleFileError),
    #[error("the model: {0}")]
    Model(#[from] ModelError),
    #[error("the model does not serialise: {0}")]
    Json(#[from] serde_json::Error),
}

/// How [`learn`] mines and trains for `flights` normal flights: the defaults, except that
/// a phase one flight shows is mined (given its rows are enough,
/// [`MineConfig::enough_rows`]) when there are fewer flights than the miner asks for,
/// and with fewer than three flights every flight is fitted on (none is held back: the
/// thresholds are cross-fitted on the flights' own blocks).
pub fn learn_configs(flights: usize) -> (MineConfig, TrainConfig) {
    let mine_default = MineConfig::default();
    let mine = MineConfig {
        min_flights: mine_default.min_flights.min(flights.max(1)),
        ..mine_default
    };
    let mut train = TrainConfig::default();
    if flights < 3 {
        train.holdout_every = 0;
        train.cross_fit = true;
    }
    (mine, train)
}

/// The ensemble's features these flights can give: the extended set, less what the logs
/// do not carry (the paper's CSV has no motors, IMUs or EKF), else the paper's seven. A
/// feature counts when most of every flight's flying rows have it.
fn features_of(flights: &[Flight]) -> Vec<Feature> {
    let carried = |f: Feature| {
        flights.iter().all(|flight| {
            let mut state = FeatureState::new();
            let mut slot = [0.0];
            let flying: Vec<bool> = flight
                .rows
                .iter()
                .filter(|r| r.phase != Phase::Initialisation)
                .map(|r| state.extract_except(&[f], r, &mut slot, |_| false).is_ok())
                .collect();
            flying.iter().filter(|ok| **ok).count() * 2 > flying.len()
        })
    };
    let extended: Vec<Feature> = EXTENDED.iter().copied().filter(|f| carried(*f)).collect();
    if extended.len() >= PAPER.len() {
        extended
    } else {
        PAPER.iter().copied().filter(|f| carried(*f)).collect()
    }
}

/// Seconds of a phase the flights need before a profile's model judges it: under a few
/// seconds of a phase is too little to know its normal.
const MIN_PHASE_S: f64 = 10.0;

/// The phases the flights flew for at least [`MIN_PHASE_S`] at `rate_hz` rows a second.
fn phases_flown(flights: &[Flight], rate_hz: f64) -> Vec<Phase> {
    Phase::ALL
        .into_iter()
        .filter(|p| {
            let rows = flights
                .iter()
                .flat_map(|f| &f.rows)
                .filter(|r| r.phase == *p)
                .count();
            rows as f64 >= MIN_PHASE_S * rate_hz - 1e-9
        })
        .collect()
}

/// Learns a profile from one vehicle's normal flights: range rules mined from them (ids
/// prefixed [`RULE_PREFIX`]) and the ensemble trained on them. `name` is where it will be
/// saved; `command` and `created` go into its provenance.
///
/// # Errors
/// No flights, flights of different vehicles, or training fails.
pub fn learn(
    flights: &[Flight],
    name: &str,
    command: &str,
    created: String,
) -> Result<Profile, LearnError> {
    let Some(first) = flights.first() else {
        return Err(LearnError::NoFlights);
    };
    for other in &flights[1..] {
        let differences = differences(&first.vehicle, &other.vehicle);
        if !differences.is_empty() {
            return Err(LearnError::Identity {
                first: sanitize(&first.name),
                other: sanitize(&other.name),
                differences: differences.iter().map(|d| sanitize(d)).collect(),
            });
        }
    }
    let (mine_cfg, mut train_cfg) = learn_configs(flights.len());
    train_cfg.features = features_of(flights);
    let mut mined = mine::mine(flights, &mine_cfg, command);
    for rule in &mut mined.rules {
        rule.id = format!("{RULE_PREFIX}{}", rule.id);
    }
    let rules_text = mine::to_toml(&mined);
    // The rules judged with are the ones read back from the text, as a loaded profile's.
    let rules = RuleSet::from_toml_str(&format!("{name} (rules)"), &rules_text)?;
    let mut trained = Model::train(flights, &train_cfg, command)?;
    // A phase the flights did not fly (a hand-flown MANUAL leg after AUTO missions) is
    // not judged by a model that never saw it; the defaults still judge it.
    let flown = phases_flown(flights, first.rows_per_second());
    trained.phases.retain(|p| flown.contains(p));
    // Likewise the model, so a profile judges the same before and after it is saved.
    let model = Model::from_json(&trained.to_json(), Path::new(name))?;
    Ok(Profile {
        name: name.to_string(),
        vehicle: common_identity(flights.iter().map(|f| &f.vehicle)),
        provenance: ProfileProvenance {
            logs: flights.iter().map(|f| f.name.clone()).collect(),
            created,
            radd_version: env!("CARGO_PKG_VERSION").to_string(),
            command: command.to_string(),
        },
        rules_text,
        rules,
        model: Arc::new(model),
    })
}

impl Profile {
    /// Reads a profile file (within [`crate::files::MAX_MODEL_BYTES`]: it holds a model).
    ///
    /// # Errors
    /// The file cannot be read, is not a profile, is of another version, or its rules or
    /// model are invalid.
    pub fn load(path: &Path) -> Result<Profile, ProfileError> {
        let text = crate::files::read_capped(path, crate::files::MAX_MODEL_BYTES, "a profile file")
            .map_err(|err| ProfileError::Io {
                path: path.to_path_buf(),
                err,
            })?;
        Profile::from_json(&text, path)
    }

    /// Parses a profile file's text; `path` names it in errors and messages.
    ///
    /// # Errors
    /// As [`Profile::load`], except reading.
    pub fn from_json(text: &str, path: &Path) -> Result<Profile, ProfileError> {
        let p = || path.to_path_buf();
        let value: Value = serde_json::from_str(text).map_err(|e| ProfileError::Json {
            path: p(),
            line: e.line(),
            column: e.column(),
            what: e.to_string(),
        })?;
        let format_error = |what: String| ProfileError::Format { path: p(), what };
        if !value.is_object() {
            return Err(format_error("not a JSON object".into()));
        }
        match value.get("format").map(Value::as_str) {
            Some(Some(FORMAT)) => {}
            Some(Some(other)) => {
                return Err(format_error(format!(
                    "format `{}`, not `{FORMAT}`",
                    sanitize(other)
                )));
            }
            Some(None) => return Err(format_error("`format` is not a string".into())),
            None => return Err(format_error("no `format` key".into())),
        }
        match value.get("version").map(Value::as_u64) {
            Some(Some(FORMAT_VERSION)) => {}
            Some(Some(found)) => return Err(ProfileError::Version { path: p(), found }),
            Some(None) => return Err(format_error("`version` is not a whole number".into())),
            None => return Err(format_error("no `version` key".into())),
        }
        let file: ProfileFile =
            serde_json::from_value(value).map_err(|e| format_error(e.to_string()))?;
        let name = path.display().to_string();
        let rules = RuleSet::from_toml_str(&format!("{name} (rules)"), &file.rules)
            .map_err(|err| ProfileError::Rules { path: p(), err })?;
        let model = Model::from_json(&file.model.to_string(), path).map_err(ProfileError::Model)?;
        // A profile file is input like any log, and may come from anywhere: its identity
        // strings are kept to what a log's are, free of control characters.
        let mut vehicle = file.vehicle;
        vehicle.frame = vehicle.frame.as_deref().map(sanitize);
        vehicle.firmware = vehicle.firmware.as_deref().map(sanitize);
        Ok(Profile {
            name,
            vehicle,
            provenance: file.provenance,
            rules_text: file.rules,
            rules,
            model: Arc::new(model),
        })
    }

    /// The profile as its file's text.
    ///
    /// # Errors
    /// The model does not serialise (a non-finite number in it).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        let file = ProfileFile {
            format: FORMAT.into(),
            version: FORMAT_VERSION,
            vehicle: self.vehicle.clone(),
            provenance: self.provenance.clone(),
            rules: self.rules_text.clone(),
            model: serde_json::from_str(&self.model.to_json())?,
        };
        serde_json::to_string_pretty(&file)
    }

    /// Writes the profile file.
    ///
    /// # Errors
    /// The model does not serialise, or the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), ProfileError> {
        let io = |err| ProfileError::Io {
            path: path.to_path_buf(),
            err,
        };
        let text = self.to_json().map_err(|e| io(std::io::Error::other(e)))?;
        std::fs::write(path, text).map_err(io)
    }

    /// Why this profile does not fit `vehicle`, if it does not: the facts both sides know
    /// that differ.
    pub fn mismatch(&self, vehicle: &Vehicle) -> Option<Vec<String>> {
        let differences = differences(&self.vehicle, vehicle);
        (!differences.is_empty()).then_some(differences)
    }

    /// The one line that says the profile was set aside for `vehicle`.
    pub fn set_aside_line(&self, vehicle: &Vehicle) -> String {
        sanitize(&format!(
            "profile {} learnt on {}; this vehicle is {}: judged by the defaults alone",
            self.name,
            self.vehicle.describe(),
            vehicle.describe()
        ))
    }
}

/// The identity facts on which `a` and `b` differ, each compared only when both know it:
/// kind, frame class, motor count, battery cells and firmware family.
pub fn differences(a: &Vehicle, b: &Vehicle) -> Vec<String> {
    let mut out = Vec::new();
    if a.kind != VehicleKind::Unknown && b.kind != VehicleKind::Unknown && a.kind != b.kind {
        out.push(format!("kind {} ≠ {}", a.kind, b.kind));
    }
    // The frame's class ("HEXA" of "HEXA/X"): its orientation (+ or X) moves no absolute
    // value a profile learns, and one vehicle's logs are flown both ways.
    let class = |f: &str| f.split('/').next().unwrap_or(f).trim().to_ascii_uppercase();
    if let (Some(x), Some(y)) = (&a.frame, &b.frame) {
        if class(x) != class(y) {
            out.push(format!("frame {x} ≠ {y}"));
        }
    }
    if let (Some(x), Some(y)) = (a.motors, b.motors) {
        if x != y {
            out.push(format!("{x} ≠ {y} motors"));
        }
    }
    if let (Some(x), Some(y)) = (a.cells, b.cells) {
        if x != y {
            out.push(format!("{x}S ≠ {y}S"));
        }
    }
    if let (Some(x), Some(y)) = (a.firmware_family(), b.firmware_family()) {
        if x != y {
            out.push(format!("firmware {x} ≠ {y}"));
        }
    }
    out
}

/// The identity several flights of one vehicle share: the first flight's, with the facts
/// it lacks taken from the others. The flights must not differ ([`differences`]).
pub fn common_identity<'a>(vehicles: impl IntoIterator<Item = &'a Vehicle>) -> Vehicle {
    let mut iter = vehicles.into_iter();
    let Some(first) = iter.next() else {
        return Vehicle::default();
    };
    let mut v = first.clone();
    for other in iter {
        if v.kind == VehicleKind::Unknown {
            v.kind = other.kind;
            v.origins.kind = other.origins.kind;
        }
        if v.mav_type.is_none() {
            v.mav_type = other.mav_type;
            v.origins.mav_type = other.origins.mav_type;
        }
        if v.frame.is_none() {
            v.frame.clone_from(&other.frame);
            v.origins.frame = other.origins.frame;
        }
        if v.motors.is_none() {
            v.motors = other.motors;
            v.origins.motors = other.origins.motors;
        }
        if v.cells.is_none() {
            v.cells = other.cells;
            v.origins.cells = other.origins.cells;
        }
        if v.firmware.is_none() {
            v.firmware.clone_from(&other.firmware);
            v.version = other.version;
            v.origins.firmware = other.origins.firmware;
        }
    }
    v
}
