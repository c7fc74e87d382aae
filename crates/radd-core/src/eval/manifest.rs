//! The eval manifest: which flights, normal or with fault windows on the vehicle clock.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::text::line_col;

/// Manifest format version this build reads.
pub const MANIFEST_VERSION: u32 = 1;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub version: u32,
    #[serde(rename = "flight", default)]
    pub flights: Vec<FlightEntry>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightKind {
    Normal,
    Fault,
}

/// Fault kinds radd knows how to label; an unknown kind is a mistake in the manifest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    WindStrong,
    WindModerate,
    ActuatorDegraded,
    MotorFailureCrash,
    BaroFailure,
    GpsFailure,
    CompassFailure,
    GyroFailure,
    AccelFailure,
    SensorStuck,
    LinkLoss,
    /// One motor stops (and the vehicle may crash).
    MotorFailure,
    /// The pack's voltage sags under load more than a healthy pack's.
    BatterySag,
    /// The control loops oscillate (a mis-tune).
    Oscillation,
    Other,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightEntry {
    /// Relative to the manifest's directory.
    pub file: PathBuf,
    pub kind: FlightKind,
    /// A normal flight kept out of the bundled rules and model.
    #[serde(default)]
    pub held_out: bool,
    /// The paper's convention: every row of this file counts as anomalous.
    #[serde(default)]
    pub whole_file: bool,
    /// The airframe (e.g. `hexa`): `radd eval` sums each frame's flights on their own.
    #[serde(default)]
    pub frame: Option<String>,
    #[serde(rename = "fault", default)]
    pub faults: Vec<FaultWindow>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FaultWindow {
    pub kind: FaultKind,
    /// Vehicle-clock seconds.
    pub onset: f64,
    /// Absent: to the end of the log.
    pub end: Option<f64>,
}

impl FaultWindow {
    pub fn contains(&self, t: f64) -> bool {
        t >= self.onset && self.end.is_none_or(|e| t < e)
    }
}

/// A manifest that cannot be used: which file, and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct ManifestError {
    pub path: PathBuf,
    pub problem: ManifestProblem,
}

#[derive(Debug, thiserror::Error)]
pub enum ManifestProblem {
    #[error("{0}")]
    Read(std::io::Error),
    #[error("{}{message}", at.map(|(l, c)| format!("line {l}, column {c}: ")).unwrap_or_default())]
    Syntax {
        /// Line and column, 1-based.
        at: Option<(usize, usize)>,
        message: String,
    },
    #[error("manifest version {0} is not supported (this radd reads version {MANIFEST_VERSION})")]
    Version(u32),
    #[error("flight {index} ({}): {problem}", file.display())]
    Flight {
        /// 1-based.
        index: usize,
        file: PathBuf,
        problem: FlightProblem,
    },
}

/// What is wrong with one flight entry.
#[derive(Debug, thiserror::Error)]
pub enum FlightProblem {
    #[error("the file does not exist ({})", .0.display())]
    Missing(PathBuf),
    /// It exists but is no file to read a flight from (a FIFO, a device, a directory).
    #[error("{} is {what}, not a regular file", .path.display())]
    NotRegular { path: PathBuf, what: &'static str },
    #[error("a normal flight cannot have fault windows")]
    NormalWithFaults,
    #[error("a fault flight needs at least one [[flight.fault]] window (or whole_file = true)")]
    NoFaultWindow,
    #[error("fault {fault}: onset {onset} is not a time")]
    Onset { fault: usize, onset: f64 },
    #[error("fault {fault}: onset {onset} is not before end {end}")]
    Order { fault: usize, onset: f64, end: f64 },
}

/// Reads and checks a manifest; errors name the manifest, and the entry and what is wrong.
///
/// # Errors
/// The file cannot be read, or [`parse_manifest`] refuses it.
pub fn load_manifest(path: &Path) -> Result<(Manifest, PathBuf), ManifestError> {
    let text = crate::files::read_capped(path, crate::files::MAX_CONFIG_BYTES, "a manifest")
        .map_err(|e| ManifestError {
            path: path.to_path_buf(),
            problem: ManifestProblem::Read(e),
        })?;
    parse_manifest(&text, path)
}

/// Parses and checks a manifest's text; `path` names it in errors and its directory is
/// where the flight files are looked for.
///
/// # Errors
/// Bad TOML, an unknown version, or an entry that is wrong (a missing file, fault windows
/// that do not fit the flight's kind or are not in order).
pub fn parse_manifest(text: &str, path: &Path) -> Result<(Manifest, PathBuf), ManifestError> {
    let fail = |problem| ManifestError {
        path: path.to_path_buf(),
        problem,
    };
    let manifest: Manifest = toml::from_str(text).map_err(|e| {
        fail(ManifestProblem::Syntax {
            at: e.span().map(|s| line_col(text, s.start)),
            message: e.message().to_string(),
        })
    })?;
    if manifest.version != MANIFEST_VERSION {
        return Err(fail(ManifestProblem::Version(manifest.version)));
    }
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    for (i, f) in manifest.flights.iter().enumerate() {
        let entry = |problem| {
            fail(ManifestProblem::Flight {
                index: i + 1,
                file: f.file.clone(),
                problem,
            })
        };
        let full = base.join(&f.file);
        match std::fs::metadata(&full) {
            Ok(meta) if meta.is_file() => {}
            Ok(meta) => {
                return Err(entry(FlightProblem::NotRegular {
                    what: crate::source::input::kind_of(&meta),
                    path: full,
                }));
            }
            Err(_) => return Err(entry(FlightProblem::Missing(full))),
        }
        match f.kind {
            FlightKind::Normal if !f.faults.is_empty() => {
                return Err(entry(FlightProblem::NormalWithFaults));
            }
            FlightKind::Fault if f.faults.is_empty() && !f.whole_file => {
                return Err(entry(FlightProblem::NoFaultWindow));
            }
            _ => {}
        }
        for (j, w) in f.faults.iter().enumerate() {
            if !w.onset.is_finite() || w.onset < 0.0 {
                return Err(entry(FlightProblem::Onset {
                    fault: j + 1,
                    onset: w.onset,
                }));
            }
            if let Some(end) = w.end {
                if end.is_nan() || end <= w.onset {
                    return Err(entry(FlightProblem::Order {
                        fault: j + 1,
                        onset: w.onset,
                        end,
                    }));
                }
            }
        }
    }
    Ok((manifest, base))
}

/// The normal flights of a manifest that are not held out, relative to the manifest's
/// directory, in manifest order: what the bundled rules and model are built from.
pub fn training_flights(manifest: &Manifest) -> Vec<PathBuf> {
    manifest
        .flights
        .iter()
        .filter(|f| f.kind == FlightKind::Normal && !f.held_out)
        .map(|f| f.file.clone())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest_error(text: &str) -> String {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("a.tlog"), b"x").expect("write");
        let path = dir.path().join("m.toml");
        std::fs::write(&path, text).expect("write");
        format!("{:#}", load_manifest(&path).expect_err("must fail"))
    }

    #[test]
    fn bad_manifests_name_the_entry() {
        let missing = manifest_error(
            "version = 1\n[[flight]]\nfile = \"a.tlog\"\nkind = \"normal\"\n[[flight]]\nfile = \"gone.tlog\"\nkind = \"normal\"\n",
        );
        assert!(
            missing.contains("flight 2 (gone.tlog)") && missing.contains("does not exist"),
            "{missing}"
        );
        let order = manifest_error(
            "version = 1\n[[flight]]\nfile = \"a.tlog\"\nkind = \"fault\"\n[[flight.fault]]\nkind = \"other\"\nonset = 50\nend = 40\n",
        );
        assert!(
            order.contains("flight 1 (a.tlog)") && order.contains("onset 50 is not before end 40"),
            "{order}"
        );
        let kind = manifest_error(
            "version = 1\n[[flight]]\nfile = \"a.tlog\"\nkind = \"fault\"\n[[flight.fault]]\nkind = \"gremlins\"\nonset = 5\n",
        );
        assert!(
            kind.contains("line 6") && kind.contains("gremlins"),
            "{kind}"
        );
        let version = manifest_error("version = 9\n");
        assert!(version.contains("version 9"), "{version}");
        let device =
            manifest_error("version = 1\n[[flight]]\nfile = \"/dev/zero\"\nkind = \"normal\"\n");
        assert!(
            device.contains("/dev/zero is a character device, not a regular file"),
            "{device}"
        );
    }
}
