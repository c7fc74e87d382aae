//! `radd mine`: range rules from normal flights.
//!
//! 1. Each mined field is discretised within each phase into quantile bins (equal
//!    numbers of that phase's rows per bin, so bins are narrow where values crowd).
//! 2. Every row becomes a transaction `{phase=P, field₁=bin, field₂=bin, …}`; Apriori
//!    finds the frequent itemsets `{phase=P, field=bin}` (support ≥ `min_support` of
//!    all rows) and with them the association rules `{phase=P} → {field=bin}`.
//! 3. For each phase and field, the tightest run of bins that starts and ends on a
//!    frequent bin and holds at least `min_confidence` of the phase's rows becomes the
//!    range rule `lo <= field <= hi`; bins too rare to be frequent fall out at the ends.
//! 4. Bounds are widened by `margin` × the range's width plus an absolute floor per unit,
//!    so ordinary jitter on another flight does not trip them.
//! 5. A field whose widened range is the same in every mined phase becomes one
//!    universal rule.
//!
//! Only mission-independent fields are mined (see [`DEFAULT_FIELDS`]): positions,
//! headings, waypoint geometry and counters say where a mission went, not whether the
//! vehicle is healthy, and boxes on them flag other normal flights (method.md: 27 %).

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::sync::Arc;

use super::apriori;
use super::file::quote;
use super::model::{
    AtOnce, Condition, Guard, Limit, MinedSource, Provenance, Rule, Scope, Subject,
};
use crate::judge::severity::Severity;
use crate::stream::Flight;
use crate::telemetry::{Field, Phase, Row};

/// Fields that describe how the vehicle flies rather than where: attitude and rates,
/// control outputs, vibration, estimator health, tracking errors.
pub const DEFAULT_FIELDS: &[Field] = &[
    Field::Roll,
    Field::Pitch,
    Field::RollSpeed,
    Field::PitchSpeed,
    Field::YawSpeed,
    Field::NavRoll,
    Field::NavPitch,
    Field::AltError,
    Field::XtrackError,
    Field::Airspeed,
    Field::Groundspeed,
    Field::Throttle,
    Field::Climb,
    Field::GpsEph,
    Field::BatteryCurrent,
    Field::VibrationX,
    Field::VibrationY,
    Field::VibrationZ,
    Field::Servo1,
    Field::Servo2,
    Field::Servo3,
    Field::Servo4,
    Field::Servo5,
    Field::Servo6,
    Field::Servo7,
    Field::Servo8,
    Field::Accel0X,
    Field::Accel0Y,
    Field::Accel0Z,
    Field::Gyro0X,
    Field::Gyro0Y,
    Field::Gyro0Z,
    Field::Accel1X,
    Field::Accel1Y,
    Field::Accel1Z,
    Field::Gyro1X,
    Field::Gyro1Y,
    Field::Gyro1Z,
    Field::EkfVelVariance,
    Field::EkfPosHorizVariance,
    Field::EkfPosVertVariance,
    Field::EkfCompassVariance,
    Field::Ahrs2Roll,
    Field::Ahrs2Pitch,
];

#[derive(Debug, Clone, PartialEq)]
pub struct MineConfig {
    /// Quantile bins per field and phase.
    pub bins: usize,
    /// Smallest share of all rows an itemset `{phase, field=bin}` needs to be frequent.
    pub min_support: f64,
    /// Smallest share of a phase's rows a rule must hold on.
    pub min_confidence: f64,
    /// Bounds are widened on each side by this fraction of the mined range's width.
    pub margin: f64,
    /// Plus this absolute amount per unit (see [`DEFAULT_FLOORS`]); units not listed get 0.
    pub floors: Vec<(String, f64)>,
    /// A phase's rules need rows from at least this many flights: one flight shows one
    /// mission, not what is normal.
    pub min_flights: usize,
    /// Plus this multiple of how far the most extreme flight reaches past the next one.
    pub jackknife: f64,
    pub fields: Vec<Field>,
}

impl Default for MineConfig {
    fn default() -> Self {
        MineConfig {
            bins: 10,
            min_support: 0.001,
            min_confidence: 0.99,
            margin: 0.75,
            floors: DEFAULT_FLOORS
                .iter()
                .map(|(u, v)| (u.to_string(), *v))
                .collect(),
            jackknife: 1.0,
            min_flights: 3,
            fields: DEFAULT_FIELDS.to_vec(),
        }
    }
}

/// The absolute part of the widening, per unit: the jitter a 1 Hz mean shows between
/// flights even when the mined range is tiny (a level hover has near-zero rates).
pub const DEFAULT_FLOORS: &[(&str, f64)] = &[
    ("rad", 0.02),
    ("rad/s", 0.02),
    ("m/s", 0.2),
    ("m/s/s", 0.3),
    ("%", 2.0),
    ("us", 20.0),
    ("A", 1.0),
    ("m", 0.5),
    ("ratio", 0.05),
];

/// A mining setting out of its range; [`key`](MineConfigError::key) names the setting
/// as the `[mined]` table of a rules file does.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MineConfigError {
    #[error("min_confidence must be within 0..1")]
    MinConfidence,
    #[error("min_support must be within 0..1")]
    MinSupport,
    #[error("margin must be 0 or more")]
    Margin,
    #[error("jackknife must be 0 or more")]
    Jackknife,
    #[error("bins must be at least 1")]
    Bins,
}

impl MineConfigError {
    pub fn key(self) -> &'static str {
        match self {
            MineConfigError::MinConfidence => "min_confidence",
            MineConfigError::MinSupport => "min_support",
            MineConfigError::Margin => "margin",
            MineConfigError::Jackknife => "jackknife",
            MineConfigError::Bins => "bins",
        }
    }
}

impl MineConfig {
    /// Checks every setting is in its range.
    ///
    /// # Errors
    /// The first setting that is not.
    pub fn validate(&self) -> Result<(), MineConfigError> {
        if !(0.0..=1.0).contains(&self.min_confidence) {
            return Err(MineConfigError::MinConfidence);
        }
        if !(0.0..=1.0).contains(&self.min_support) {
            return Err(MineConfigError::MinSupport);
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(MineConfigError::Margin);
        }
        if !(self.jackknife.is_finite() && self.jackknife >= 0.0) {
            return Err(MineConfigError::Jackknife);
        }
        if self.bins < 1 {
            return Err(MineConfigError::Bins);
        }
        Ok(())
    }

    /// Whether `rows` of a phase can say where its range ends: a range that holds
    /// `min_confidence` of the rows leaves the rest out, and that rest must be a row at
    /// least (100 rows for 99 %). With fewer, the range is the few rows' extremes, not
    /// the phase's.
    pub fn enough_rows(&self, rows: u64) -> bool {
        rows as f64 * (1.0 - self.min_confidence) >= 1.0 - 1e-9 || self.min_confidence >= 1.0
    }

    /// The absolute widening for a unit.
    pub fn floor(&self, unit: &str) -> f64 {
        self.floors
            .iter()
            .find(|(u, _)| u == unit)
            .map_or(0.0, |(_, v)| *v)
    }

    /// Sets one unit's floor (from `--floor UNIT=VALUE`).
    pub fn set_floor(&mut self, unit: &str, value: f64) {
        match self.floors.iter_mut().find(|(u, _)| u == unit) {
            Some(slot) => slot.1 = value,
            None => self.floors.push((unit.to_string(), value)),
        }
    }
}

/// What one mining run produced.
#[derive(Debug, Clone)]
pub struct Mined {
    pub source: Arc<MinedSource>,
    pub config: MineConfig,
    pub rules: Vec<Rule>,
}

fn slot(p: Phase) -> usize {
    Phase::ALL.iter().position(|&q| q == p).unwrap_or(0)
}

/// Quantile edges of sorted values: `bins + 1` cut points, repeated ones merged.
fn quantile_edges(sorted: &[f64], bins: usize) -> Vec<f64> {
    let n = sorted.len();
    let mut edges: Vec<f64> = (0..=bins)
        .map(|k| sorted[(k * (n - 1) + bins / 2) / bins])
        .collect();
    edges.dedup();
    edges
}

/// Bin of `x` among `edges` (the last bin includes its upper edge).
fn bin_of(edges: &[f64], x: f64) -> usize {
    let nb = edges.len().saturating_sub(1).max(1);
    let k = edges.partition_point(|&e| e <= x);
    k.saturating_sub(1).min(nb - 1)
}

/// How far the most extreme flight reaches past the second most extreme one, below and
/// above: what adding one more flight did to the record, and so an estimate of how far
/// the next, unseen flight may go beyond the mined range.
fn jackknife_excess(values: &[(usize, f64)], flights: usize) -> (f64, f64) {
    let mut mins = vec![f64::INFINITY; flights];
    let mut maxs = vec![f64::NEG_INFINITY; flights];
    for &(i, x) in values {
        mins[i] = mins[i].min(x);
        maxs[i] = maxs[i].max(x);
    }
    let mut mins: Vec<f64> = mins.into_iter().filter(|x| x.is_finite()).collect();
    let mut maxs: Vec<f64> = maxs.into_iter().filter(|x| x.is_finite()).collect();
    if mins.len() < 2 {
        return (0.0, 0.0);
    }
    mins.sort_by(f64::total_cmp);
    maxs.sort_by(|a, b| b.total_cmp(a));
    (mins[1] - mins[0], maxs[0] - maxs[1])
}

/// Rounds outward to four significant digits and formats; the text is what the file
/// says, so the in-memory rule is parsed back from it.
fn round_out(v: f64, up: bool) -> (f64, String) {
    if v == 0.0 || !v.is_finite() {
        return (0.0, "0.0".into());
    }
    let mag = v.abs().log10().floor() as i32;
    let decimals = (3 - mag).clamp(0, 12);
    let step = 10f64.powi(-decimals);
    let scaled = v / step;
    let r = if up {
        (scaled - 1e-9).ceil()
    } else {
        (scaled + 1e-9).floor()
    } * step;
    let mut s = format!("{r:.*}", decimals as usize);
    if !s.contains('.') {
        s.push_str(".0");
    }
    if s == "-0.0" {
        s = "0.0".into();
    }
    (s.parse().unwrap_or(r), s)
}

struct Candidate {
    scope: Scope,
    field: Field,
    lo: (f64, String),
    hi: (f64, String),
    rows: u64,
    in_scope: u64,
    flights: BTreeSet<usize>,
}

/// Mines range rules from the flights. Deterministic: the same flights and settings give
/// the same rules in the same order.
pub fn mine(flights: &[Flight], config: &MineConfig, command: &str) -> Mined {
    let total_rows: usize = flights.iter().map(|f| f.rows.len()).sum();
    let fields = &config.fields;
    let bins = config.bins.max(1);

    // Quantile edges per (phase, field) from the pooled rows of that phase.
    let mut edges: Vec<Vec<Option<Vec<f64>>>> = vec![vec![None; fields.len()]; Phase::ALL.len()];
    for (p, phase) in Phase::ALL.iter().enumerate() {
        for (j, &f) in fields.iter().enumerate() {
            let mut v: Vec<f64> = flights
                .iter()
                .flat_map(|fl| fl.rows.iter())
                .filter(|r| r.phase == *phase)
                .filter_map(|r| r.get(f))
                .filter(|x| x.is_finite())
                .collect();
            if v.is_empty() {
                continue;
            }
            v.sort_by(f64::total_cmp);
            edges[p][j] = Some(quantile_edges(&v, bins));
        }
    }

    // Item ids: 0..6 are the phases; then one id per (phase, field, bin).
    let n_phases = Phase::ALL.len() as u32;
    let mut base = vec![vec![0u32; fields.len()]; Phase::ALL.len()];
    let mut next = n_phases;
    for p in 0..Phase::ALL.len() {
        for j in 0..fields.len() {
            base[p][j] = next;
            next += edges[p][j]
                .as_ref()
                .map_or(0, |e| (e.len().saturating_sub(1)).max(1) as u32);
        }
    }
    let mut transactions = Vec::with_capacity(total_rows);
    for fl in flights {
        for r in &fl.rows {
            let p = slot(r.phase);
            let mut t = Vec::with_capacity(fields.len() + 1);
            t.push(p as u32);
            for (j, &f) in fields.iter().enumerate() {
                if let (Some(x), Some(e)) =
                    (r.get(f).filter(|x| x.is_finite()), edges[p][j].as_ref())
                {
                    t.push(base[p][j] + bin_of(e, x) as u32);
                }
            }
            transactions.push(t);
        }
    }
    let min_count = (config.min_support * total_rows as f64).ceil().max(1.0) as u64;
    let itemsets =
        apriori::frequent_itemsets_anchored(&transactions, min_count, 2, |i| i < n_phases);
    // {phase=P} → {field=bin}: which bins are frequent within each phase.
    let mut frequent = vec![vec![Vec::<bool>::new(); fields.len()]; Phase::ALL.len()];
    for p in 0..Phase::ALL.len() {
        for j in 0..fields.len() {
            if let Some(e) = &edges[p][j] {
                frequent[p][j] = vec![false; (e.len().saturating_sub(1)).max(1)];
            }
        }
    }
    for rule in apriori::association_rules(&itemsets, 0.0) {
        if rule.antecedent.len() != 1
            || rule.consequent.len() != 1
            || rule.antecedent[0] >= n_phases
        {
            continue;
        }
        let p = rule.antecedent[0] as usize;
        let item = rule.consequent[0];
        if let Some(j) = (0..fields.len())
            .rev()
            .find(|&j| base[p][j] <= item && edges[p][j].is_some())
        {
            if let Some(b) = frequent[p][j].get_mut((item - base[p][j]) as usize) {
                *b = true;
            }
        }
    }

    let mut candidates = Vec::new();
    for (p, phase) in Phase::ALL.iter().enumerate() {
        let in_phase: Vec<(usize, &Row)> = flights
            .iter()
            .enumerate()
            .flat_map(|(i, fl)| fl.rows.iter().map(move |r| (i, r)))
            .filter(|(_, r)| r.phase == *phase)
            .collect();
        for (j, &f) in fields.iter().enumerate() {
            let Some(e) = &edges[p][j] else { continue };
            let freq = &frequent[p][j];
            let values: Vec<(usize, f64)> = in_phase
                .iter()
                .filter_map(|(i, r)| r.get(f).filter(|x| x.is_finite()).map(|x| (*i, x)))
                .collect();
            let n = values.len() as u64;
            let in_flights: BTreeSet<usize> = values.iter().map(|(i, _)| *i).collect();
            if in_flights.len() < config.min_flights || !config.enough_rows(n) {
                continue;
            }
            let nb = freq.len();
            let mut counts = vec![0u64; nb];
            for &(_, x) in &values {
                counts[bin_of(e, x)] += 1;
            }
            let lower = |b: usize| e[b];
            let upper = |b: usize| if e.len() == 1 { e[0] } else { e[b + 1] };
            let mut best: Option<(usize, usize)> = None;
            for i in (0..nb).filter(|&i| freq[i]) {
                let mut sum = 0u64;
                for jj in i..nb {
                    sum += counts[jj];
                    if freq[jj] && sum as f64 >= config.min_confidence * n as f64 {
                        let width = upper(jj) - lower(i);
                        if best.is_none_or(|(bi, bj)| width < upper(bj) - lower(bi)) {
                            best = Some((i, jj));
                        }
                        break;
                    }
                }
            }
            let Some((i, jj)) = best else { continue };
            let (lo, hi) = (lower(i), upper(jj));
            let inside: Vec<&(usize, f64)> = values
                .iter()
                .filter(|(_, x)| *x >= lo && *x <= hi)
                .collect();
            let (jk_lo, jk_hi) = jackknife_excess(&values, flights.len());
            let pad = config.margin * (hi - lo) + config.floor(f.info().unit);
            candidates.push(Candidate {
                scope: Scope::Phase(*phase),
                field: f,
                lo: round_out(lo - pad - config.jackknife * jk_lo, false),
                hi: round_out(hi + pad + config.jackknife * jk_hi, true),
                rows: inside.len() as u64,
                in_scope: n,
                flights: inside.iter().map(|(i, _)| *i).collect(),
            });
        }
    }

    // A field with the same bounds in every mined phase is one universal rule, provided
    // the rows of phases with too few flights to be mined also lie within them.
    let mined_phases: BTreeSet<Scope> = candidates.iter().map(|c| c.scope).collect();
    let mut merged = Vec::new();
    for &f in fields {
        let of_field: Vec<&Candidate> = candidates.iter().filter(|c| c.field == f).collect();
        let same = !of_field.is_empty()
            && of_field.len() == mined_phases.len()
            && of_field
                .iter()
                .all(|c| c.lo.1 == of_field[0].lo.1 && c.hi.1 == of_field[0].hi.1);
        if !same {
            continue;
        }
        let (lo, hi) = (of_field[0].lo.0, of_field[0].hi.0);
        let mut rows: u64 = of_field.iter().map(|c| c.rows).sum();
        let mut in_scope: u64 = of_field.iter().map(|c| c.in_scope).sum();
        let mut supporting: BTreeSet<usize> = of_field
            .iter()
            .flat_map(|c| c.flights.iter().copied())
            .collect();
        let mut holds = true;
        for (i, fl) in flights.iter().enumerate() {
            for r in fl
                .rows
                .iter()
                .filter(|r| !mined_phases.contains(&Scope::Phase(r.phase)))
            {
                if let Some(x) = r.get(f).filter(|x| x.is_finite()) {
                    in_scope += 1;
                    if x < lo || x > hi {
                        holds = false;
                    } else {
                        rows += 1;
                        supporting.insert(i);
                    }
                }
            }
        }
        if holds {
            merged.push(Candidate {
                scope: Scope::Universal,
                field: f,
                lo: of_field[0].lo.clone(),
                hi: of_field[0].hi.clone(),
                rows,
                in_scope,
                flights: supporting,
            });
        }
    }
    let universal: Vec<Field> = merged.iter().map(|c| c.field).collect();
    candidates.retain(|c| !universal.contains(&c.field));
    candidates.extend(merged);
    candidates.sort_by(|a, b| a.scope.cmp(&b.scope).then(a.field.cmp(&b.field)));

    let source = Arc::new(MinedSource {
        command: command.to_string(),
        flights: flights.iter().map(|f| f.name.clone()).collect(),
        rows: total_rows as u64,
    });
    let rules = candidates
        .into_iter()
        .map(|c| {
            let support = round6(c.rows as f64 / total_rows.max(1) as f64);
            let confidence = round6(c.rows as f64 / c.in_scope.max(1) as f64);
            Rule {
                id: format!("{}.{}", slug(c.scope), c.field.name()),
                scope: c.scope,
                subject: Subject::Field(c.field),
                condition: Condition::Within {
                    lo: Some(Limit {
                        value: c.lo.0,
                        strict: false,
                    }),
                    hi: Some(Limit {
                        value: c.hi.0,
                        strict: false,
                    }),
                },
                guard: Guard::default(),
                severity: Severity::Warning,
                at_once: AtOnce::Never,
                sentence: None,
                provenance: Provenance::Mined {
                    source: source.clone(),
                    rows: c.rows,
                    flights: c.flights.len() as u32,
                    support,
                    confidence,
                },
                origin: String::new(),
            }
        })
        .collect();
    Mined {
        source,
        config: config.clone(),
        rules,
    }
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// `on-mission`, `universal`.
pub fn slug(scope: Scope) -> String {
    scope.name().to_ascii_lowercase().replace(' ', "-")
}

/// The command line that reproduces a mining run (options only where not default).
pub fn command_line(inputs: &[String], output: &str, config: &MineConfig) -> String {
    let d = MineConfig::default();
    let mut s = String::from("radd mine");
    for i in inputs {
        s.push(' ');
        s.push_str(i);
    }
    let _ = write!(s, " -o {output}");
    if config.bins != d.bins {
        let _ = write!(s, " --bins {}", config.bins);
    }
    if config.min_support != d.min_support {
        let _ = write!(s, " --min-support {}", config.min_support);
    }
    if config.min_confidence != d.min_confidence {
        let _ = write!(s, " --min-confidence {}", config.min_confidence);
    }
    if config.margin != d.margin {
        let _ = write!(s, " --margin {}", config.margin);
    }
    for (unit, v) in &config.floors {
        if config.floor(unit) != d.floor(unit) || !d.floors.iter().any(|(u, _)| u == unit) {
            let _ = write!(s, " --floor {unit}={v}");
        }
    }
    if config.jackknife != d.jackknife {
        let _ = write!(s, " --jackknife {}", config.jackknife);
    }
    if config.min_flights != d.min_flights {
        let _ = write!(s, " --min-flights {}", config.min_flights);
    }
    if config.fields != d.fields {
        let names: Vec<&str> = config.fields.iter().map(|f| f.name()).collect();
        let _ = write!(s, " --fields {}", names.join(","));
    }
    s
}

/// The rules file text: header, `[mined]` table, one `[[rule]]` per rule.
pub fn to_toml(m: &Mined) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Range rules mined by `radd mine` from {} ({}). Do not edit by hand:",
        crate::text::count(m.source.flights.len() as u64, "flight", "flights"),
        crate::text::count(m.source.rows, "row", "rows")
    );
    let _ = writeln!(
        s,
        "# re-mine with the command below, which gives this file again from the same logs."
    );
    let _ = writeln!(s, "#");
    let _ = writeln!(s, "#   {}", m.source.command);
    let _ = writeln!(s, "#");
    let _ = writeln!(
        s,
        "# Each rule: min <= field <= max within its scope. The bounds are the tightest run of"
    );
    let _ = writeln!(
        s,
        "# frequent quantile bins holding >= min_confidence of the scope's rows, widened by"
    );
    let _ = writeln!(
        s,
        "# margin x width plus a per-unit floor. `mined` says how many rows of how many flights"
    );
    let _ = writeln!(
        s,
        "# lie inside the unwidened range, as support (share of all rows) and confidence"
    );
    let _ = writeln!(s, "# (share of the scope's rows).");
    s.push('\n');
    s.push_str("[mined]\n");
    let _ = writeln!(s, "command = {}", quote(&m.source.command));
    s.push_str("flights = [\n");
    for f in &m.source.flights {
        let _ = writeln!(s, "  {},", quote(f));
    }
    s.push_str("]\n");
    let _ = writeln!(s, "rows = {}", m.source.rows);
    let _ = writeln!(s, "bins = {}", m.config.bins);
    let _ = writeln!(s, "min_support = {}", m.config.min_support);
    let _ = writeln!(s, "min_confidence = {}", m.config.min_confidence);
    let _ = writeln!(s, "margin = {}", m.config.margin);
    let floors: Vec<String> = m
        .config
        .floors
        .iter()
        .map(|(u, v)| format!("{} = {v}", quote(u)))
        .collect();
    let _ = writeln!(s, "floors = {{ {} }}", floors.join(", "));
    let _ = writeln!(s, "jackknife = {}", m.config.jackknife);
    let _ = writeln!(s, "min_flights = {}", m.config.min_flights);
    let names: Vec<String> = m.config.fields.iter().map(|f| quote(f.name())).collect();
    let _ = writeln!(s, "fields = [{}]", names.join(", "));
    for r in &m.rules {
        let Subject::Field(f) = r.subject else {
            continue;
        };
        let Condition::Within {
            lo: Some(lo),
            hi: Some(hi),
        } = r.condition
        else {
            continue;
        };
        let Provenance::Mined {
            rows,
            flights,
            support,
            confidence,
            ..
        } = &r.provenance
        else {
            continue;
        };
        s.push('\n');
        s.push_str("[[rule]]\n");
        let _ = writeln!(s, "id = {}", quote(&r.id));
        let _ = writeln!(s, "scope = {}", quote(r.scope.name()));
        let _ = writeln!(s, "field = {}", quote(f.name()));
        let _ = writeln!(s, "min = {}", round_out(lo.value, false).1);
        let _ = writeln!(s, "max = {}", round_out(hi.value, true).1);
        let _ = writeln!(s, "severity = {}", quote(r.severity.name()));
        let _ = writeln!(
            s,
            "mined = {{ rows = {rows}, flights = {flights}, support = {support:.6}, confidence = {confidence:.6} }}"
        );
    }
    s
}
