//! `radd eval`: measures radd on labelled flights — per-row recall, precision, F1,
//! false-positive rate, false alarms per flight-hour, time from onset to the first alert —
//! for the full method and its ablations (rules only, ensemble only, each model alone).
//! The paper counted every row of a fault file as anomalous; `whole_file = true` on a
//! flight reproduces that convention.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::decide::{self, Judged, WindowConfig};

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

/// Reads and checks a manifest; errors name the manifest, and the entry and what is wrong.
pub fn load_manifest(path: &Path) -> anyhow::Result<(Manifest, PathBuf)> {
    let text = crate::files::read_capped(path, crate::files::MAX_CONFIG_BYTES, "a manifest")
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    parse_manifest(&text, path)
}

/// Parses and checks a manifest's text; `path` names it in errors and its directory is
/// where the flight files are looked for.
pub fn parse_manifest(text: &str, path: &Path) -> anyhow::Result<(Manifest, PathBuf)> {
    let manifest: Manifest = toml::from_str(text).map_err(|e| {
        let at = e
            .span()
            .map(|s| line_col(text, s.start))
            .map(|(l, c)| format!("line {l}, column {c}: "))
            .unwrap_or_default();
        anyhow::anyhow!("{}: {at}{}", path.display(), e.message())
    })?;
    if manifest.version != MANIFEST_VERSION {
        anyhow::bail!(
            "{}: manifest version {} is not supported (this radd reads version {MANIFEST_VERSION})",
            path.display(),
            manifest.version
        );
    }
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    for (i, f) in manifest.flights.iter().enumerate() {
        let entry = format!(
            "{}: flight {} ({})",
            path.display(),
            i + 1,
            f.file.display()
        );
        let full = base.join(&f.file);
        if !full.is_file() {
            anyhow::bail!("{entry}: the file does not exist ({})", full.display());
        }
        match f.kind {
            FlightKind::Normal if !f.faults.is_empty() => {
                anyhow::bail!("{entry}: a normal flight cannot have fault windows")
            }
            FlightKind::Fault if f.faults.is_empty() && !f.whole_file => {
                anyhow::bail!(
                    "{entry}: a fault flight needs at least one [[flight.fault]] window (or whole_file = true)"
                )
            }
            _ => {}
        }
        for (j, w) in f.faults.iter().enumerate() {
            if !w.onset.is_finite() || w.onset < 0.0 {
                anyhow::bail!("{entry}: fault {}: onset {} is not a time", j + 1, w.onset);
            }
            if let Some(end) = w.end {
                if end.is_nan() || end <= w.onset {
                    anyhow::bail!(
                        "{entry}: fault {}: onset {} is not before end {end}",
                        j + 1,
                        w.onset
                    );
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

/// 1-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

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
        self.time_to_alert.extend(o.time_to_alert.iter().cloned());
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
    let alerts = decide::alerts_over(
        window,
        rows.iter()
            .zip(&reasons)
            .map(|(j, r)| (j.row.t, j.row.phase, variant.flags(j), r.as_slice())),
    );
    let end_of_log = rows.last().map_or(0.0, |j| j.row.t + period);
    let overlaps = |a: &decide::Alert, w: &FaultWindow| {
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
    for w in &entry.faults {
        let first = alerts
            .iter()
            .filter(|a| overlaps(a, w))
            .map(|a| (a.start - w.onset).max(0.0))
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
    pub faults: Vec<FaultWindow>,
    pub scores: Vec<(String, Score)>,
}

#[derive(Debug, Serialize)]
pub struct Report {
    pub window: WindowConfig,
    pub flights: Vec<FlightReport>,
    /// Sum over the fault flights and the held-out normal flights (normal flights the
    /// model and rules were built from would flatter the false-alarm figures).
    pub overall: Vec<(String, Score)>,
}

/// Evaluates every flight of a manifest with `judge`, which reads one file into judged rows.
pub fn evaluate(
    manifest: &Manifest,
    base: &Path,
    window: WindowConfig,
    period: f64,
    models: &[String],
    mut judge: impl FnMut(&Path) -> anyhow::Result<Vec<Judged>>,
) -> anyhow::Result<Report> {
    let mut variants = vec![Variant::Full, Variant::RulesOnly, Variant::EnsembleOnly];
    variants.extend(models.iter().cloned().map(Variant::Model));
    let mut flights = Vec::new();
    let mut overall: Vec<(String, Score)> = variants
        .iter()
        .map(|v| (v.name(), Score::default()))
        .collect();
    for entry in &manifest.flights {
        let path = base.join(&entry.file);
        let rows = judge(&path).map_err(|e| anyhow::anyhow!("{}: {e:#}", entry.file.display()))?;
        let scores: Vec<(String, Score)> = variants
            .iter()
            .map(|v| (v.name(), score_flight(entry, &rows, v, window, period)))
            .collect();
        let counts = entry.kind == FlightKind::Fault || entry.held_out;
        if counts {
            for ((_, total), (_, s)) in overall.iter_mut().zip(&scores) {
                total.add(s);
            }
        }
        flights.push(FlightReport {
            file: entry.file.clone(),
            kind: entry.kind,
            held_out: entry.held_out,
            faults: entry.faults.clone(),
            scores,
        });
    }
    Ok(Report {
        window,
        flights,
        overall,
    })
}

fn pct(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{:.1}", v * 100.0))
}

/// The report as plain-text tables: per flight (full method), overall, then the ablation.
pub fn render_table(r: &Report) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "window {} rows, threshold {:.2}, hysteresis {:.2}",
        r.window.length, r.window.threshold, r.window.hysteresis
    );
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{:<34} {:>5} {:>7} {:>7} {:>6} {:>6} {:>8} {:>9} {:>8}",
        "flight (full method)",
        "rows",
        "recall%",
        "prec%",
        "F1%",
        "FPR%",
        "flagged%",
        "FA/hour",
        "detect s"
    );
    for f in &r.flights {
        let Some((_, s)) = f.scores.first() else {
            continue;
        };
        let name = format!(
            "{}{}",
            f.file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            if f.kind == FlightKind::Normal && !f.held_out {
                " (train)"
            } else {
                ""
            }
        );
        let _ = writeln!(
            out,
            "{:<34} {:>5} {:>7} {:>7} {:>6} {:>6} {:>8} {:>9} {:>8}",
            name,
            s.rows,
            pct(s.recall()),
            pct(s.precision()),
            pct(s.f1()),
            pct(s.fpr()),
            pct(s.flagged_share()),
            s.false_alarms_per_hour()
                .map_or("-".into(), |v| format!("{v:.1}")),
            detect(&s.time_to_alert),
        );
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{:<34} {:>7} {:>7} {:>6} {:>6} {:>9} {:>10}",
        "variant (fault + held-out flights)",
        "recall%",
        "prec%",
        "F1%",
        "FPR%",
        "FA/hour",
        "alerted"
    );
    for (name, s) in &r.overall {
        let alerted = s.time_to_alert.iter().filter(|t| t.is_some()).count();
        let _ = writeln!(
            out,
            "{:<34} {:>7} {:>7} {:>6} {:>6} {:>9} {:>10}",
            name,
            pct(s.recall()),
            pct(s.precision()),
            pct(s.f1()),
            pct(s.fpr()),
            s.false_alarms_per_hour()
                .map_or("-".into(), |v| format!("{v:.1}")),
            format!("{alerted}/{}", s.time_to_alert.len()),
        );
    }
    out
}

fn detect(times: &[Option<f64>]) -> String {
    if times.is_empty() {
        return "-".into();
    }
    times
        .iter()
        .map(|t| t.map_or("never".into(), |t| format!("{t:.0}")))
        .collect::<Vec<_>>()
        .join(",")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decide::{Cell, Decision};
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
            faults: vec![FaultWindow {
                kind: FaultKind::Other,
                onset: 10.0,
                end: Some(20.0),
            }],
        };
        // Flagged from 12 to 21: rows 10 and 11 missed, row 20 a false positive.
        let rows: Vec<Judged> = (0..30)
            .map(|t| judged(t as f64, (12..=20).contains(&t)))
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
            vec![Some(3.0)],
            "two of three rows flagged at 13"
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
            faults: vec![],
        };
        let rows: Vec<Judged> = (0..3600).map(|t| judged(t as f64, t % 600 < 3)).collect();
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
    }
}
