//! The signals behind a verdict: for a judged row (or an alert's rows), the few series
//! that explain it, ready to plot. The fields of its broken rules with each rule's bound,
//! the features that stood out most when the ensemble voted, each shown with the related
//! signals of its part of the vehicle ([`Group`]): attitude against its target, altitude
//! against its target and the second estimate, the motor outputs, vibration, clipping,
//! battery, EKF test ratios. Around the row, the phases and the alerts of the time.
//!
//! The TUI's plot pane and `radd report` both draw from [`signals`]; what they pick to
//! draw is [`for_row`] and [`for_span`].

use std::collections::VecDeque;
use std::ops::Range;

use super::ensemble::Model;
use super::ensemble::features::{Feature, FeatureState};
use super::matrix::{Judged, Violation};
use super::severity::Severity;
use super::summary::{self, Component};
use crate::telemetry::{Field, Phase, Row, TextEvent};

/// Seconds either side of the row a plot shows unless told otherwise.
pub const DEFAULT_HALF_WIDTH_S: f64 = 60.0;
/// How many of the ensemble's most deviating features a vote is explained by.
pub const VOTE_DRIVERS: usize = 3;
/// Rows before the judged one that the feature state is run over, so that features that
/// remember earlier rows (clip increments, the battery's highest voltage) are as the
/// scorer saw them.
const FEATURE_WARMUP_ROWS: usize = 600;

/// Judged rows in time order, however they are stored.
pub trait JudgedRows {
    fn count(&self) -> usize;
    fn judged(&self, i: usize) -> &Judged;
}

impl JudgedRows for [Judged] {
    fn count(&self) -> usize {
        self.len()
    }
    fn judged(&self, i: usize) -> &Judged {
        &self[i]
    }
}

impl JudgedRows for VecDeque<Judged> {
    fn count(&self) -> usize {
        self.len()
    }
    fn judged(&self, i: usize) -> &Judged {
        &self[i]
    }
}

/// One plotted signal: a row field, or a value worked out from fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Signal {
    Field(Field),
    /// The altitude above home the position controller aims at: the fused altitude plus
    /// its error (NAV_CONTROLLER_OUTPUT's error is target minus estimate).
    AltTarget,
    /// The secondary estimator's (AHRS2) altitude above home: what the fused altitude is
    /// checked against when a barometer fails or sticks.
    Ahrs2AboveHome,
}

impl Signal {
    /// The name a series goes by: the field's, or `alt_target`.
    pub fn name(self) -> &'static str {
        match self {
            Signal::Field(f) => f.name(),
            Signal::AltTarget => "alt_target",
            Signal::Ahrs2AboveHome => "ahrs2_above_home",
        }
    }

    /// The unit a plot shows it in: angles in degrees, everything else as the row has it.
    pub fn unit(self) -> &'static str {
        match self {
            Signal::Field(f) => display_unit(f.info().unit),
            Signal::AltTarget | Signal::Ahrs2AboveHome => "m",
        }
    }

    /// The signal's value in a row, in [`Signal::unit`]; `None` when missing.
    pub fn value(self, row: &Row) -> Option<f64> {
        let v = match self {
            // An output at 0 is not driven (an unused channel), not a motor stopped.
            Signal::Field(f) if Field::SERVOS.contains(&f) => row.get(f).filter(|us| *us > 0.0)?,
            Signal::Field(f) => to_display(f.info().unit, row.get(f)?),
            Signal::AltTarget => row.get(Field::RelativeAlt)? + row.get(Field::AltError)?,
            // Only while armed: before, AHRS2 reads 0 until its origin is set, and a row
            // that averages 0 with the real altitude is hundreds of metres off.
            Signal::Ahrs2AboveHome if row.armed == Some(true) => {
                row.get(Field::Ahrs2Alt)? - row.get(Field::HomeAlt)?
            }
            Signal::Ahrs2AboveHome => return None,
        };
        v.is_finite().then_some(v)
    }
}

fn display_unit(unit: &'static str) -> &'static str {
    match unit {
        "rad" => "deg",
        "rad/s" => "deg/s",
        u => u,
    }
}

fn to_display(unit: &str, v: f64) -> f64 {
    match unit {
        "rad" | "rad/s" => v.to_degrees(),
        _ => v,
    }
}

/// A part of the vehicle whose signals are plotted together, in one unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Group {
    Motors,
    Attitude,
    Heading,
    Altitude,
    Vibration,
    Clipping,
    Battery,
    Current,
    Ekf,
}

use Signal::Field as F;

const MOTORS: &[Signal] = &[
    F(Field::Servo1),
    F(Field::Servo2),
    F(Field::Servo3),
    F(Field::Servo4),
    F(Field::Servo5),
    F(Field::Servo6),
    F(Field::Servo7),
    F(Field::Servo8),
];
const ATTITUDE: &[Signal] = &[
    F(Field::Roll),
    F(Field::NavRoll),
    F(Field::Pitch),
    F(Field::NavPitch),
];
const HEADING: &[Signal] = &[F(Field::Heading), F(Field::NavBearing)];
// Above home rather than MSL: before the first fix the MSL fields read 0, which would
// flatten the flight on the plot.
const ALTITUDE: &[Signal] = &[
    F(Field::RelativeAlt),
    Signal::AltTarget,
    Signal::Ahrs2AboveHome,
];
const VIBRATION: &[Signal] = &[
    F(Field::VibrationX),
    F(Field::VibrationY),
    F(Field::VibrationZ),
];
const CLIPPING: &[Signal] = &[F(Field::ClipRate)];
const BATTERY: &[Signal] = &[F(Field::VoltsPerCell)];
const CURRENT: &[Signal] = &[F(Field::BatteryCurrent)];
const EKF: &[Signal] = &[
    F(Field::EkfVelVariance),
    F(Field::EkfPosHorizVariance),
    F(Field::EkfPosVertVariance),
    F(Field::EkfCompassVariance),
    F(Field::EkfTerrainVariance),
];

impl Group {
    /// Every group, in the order a viewer cycles through them.
    pub const ALL: [Group; 9] = [
        Group::Motors,
        Group::Attitude,
        Group::Heading,
        Group::Altitude,
        Group::Vibration,
        Group::Clipping,
        Group::Battery,
        Group::Current,
        Group::Ekf,
    ];

    /// The group's id, as `:plot` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Group::Motors => "motors",
            Group::Attitude => "attitude",
            Group::Heading => "heading",
            Group::Altitude => "altitude",
            Group::Vibration => "vibration",
            Group::Clipping => "clipping",
            Group::Battery => "battery",
            Group::Current => "current",
            Group::Ekf => "ekf",
        }
    }

    /// What the plot is, for a person.
    pub fn title(self) -> &'static str {
        match self {
            Group::Motors => "motor outputs",
            Group::Attitude => "attitude vs target",
            Group::Heading => "heading vs target",
            Group::Altitude => "altitude vs target and estimate",
            Group::Vibration => "vibration",
            Group::Clipping => "accelerometer clipping",
            Group::Battery => "battery per cell",
            Group::Current => "battery current",
            Group::Ekf => "EKF test ratios",
        }
    }

    pub fn from_name(name: &str) -> Option<Group> {
        Group::ALL.into_iter().find(|g| g.name() == name)
    }

    /// The signals plotted together, all in [`Group::unit`].
    pub fn signals(self) -> &'static [Signal] {
        match self {
            Group::Motors => MOTORS,
            Group::Attitude => ATTITUDE,
            Group::Heading => HEADING,
            Group::Altitude => ALTITUDE,
            Group::Vibration => VIBRATION,
            Group::Clipping => CLIPPING,
            Group::Battery => BATTERY,
            Group::Current => CURRENT,
            Group::Ekf => EKF,
        }
    }

    pub fn unit(self) -> &'static str {
        self.signals()[0].unit()
    }

    /// The group that shows what a field is about: the one it is plotted in, else the
    /// one of its part of the vehicle ([`Component::of_field`]); `None` for parts no
    /// group plots (GPS, navigation, the link).
    pub fn explaining(field: Field) -> Option<Group> {
        if let Some(g) = Group::ALL
            .into_iter()
            .find(|g| g.signals().contains(&F(field)))
        {
            return Some(g);
        }
        match field {
            Field::Yaw | Field::YawSpeed | Field::TargetBearing => Some(Group::Heading),
            Field::Clipping0 | Field::Clipping1 | Field::Clipping2 => Some(Group::Clipping),
            Field::EkfFlags => Some(Group::Ekf),
            _ => match Component::of_field(field) {
                Component::Motors => Some(Group::Motors),
                Component::Attitude => Some(Group::Attitude),
                Component::Altitude => Some(Group::Altitude),
                Component::Battery => Some(Group::Battery),
                Component::Vibration => Some(Group::Vibration),
                _ => None,
            },
        }
    }
}

/// The field a feature is computed from, where a person would look for it.
pub fn feature_field(f: Feature) -> Field {
    match f {
        Feature::Roll | Feature::RollSpeed => Field::Roll,
        Feature::Pitch | Feature::PitchSpeed => Field::Pitch,
        Feature::YawSin | Feature::YawCos | Feature::YawSpeed | Feature::HeadingError => {
            Field::Heading
        }
        Feature::AirspeedChange => Field::Airspeed,
        Feature::MotorSpread => Field::MotorSpread,
        Feature::MotorTrimShift => Field::MotorTrimShift,
        Feature::Vibration => Field::VibrationX,
        Feature::ClipRate => Field::ClipRate,
        Feature::AccelDisagreement => Field::AccelDisagreement,
        Feature::GyroDisagreement => Field::GyroDisagreement,
        Feature::EkfVel => Field::EkfVelVariance,
        Feature::EkfPosHoriz => Field::EkfPosHorizVariance,
        Feature::EkfPosVert => Field::EkfPosVertVariance,
        Feature::EkfCompass => Field::EkfCompassVariance,
        Feature::BatterySag => Field::VoltsPerCell,
        Feature::GpsDisagreement => Field::GpsOffset,
        Feature::RollError => Field::RollError,
        Feature::PitchError => Field::PitchError,
        Feature::AltError => Field::AltError,
        Feature::XtrackError => Field::XtrackError,
        Feature::AltDisagreement => Field::Ahrs2Alt,
    }
}

/// What a plot shows: a group's signals, or one field alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlotId {
    Group(Group),
    Field(Field),
}

impl PlotId {
    /// The plot's id: the group's name, or the field's.
    pub fn name(self) -> &'static str {
        match self {
            PlotId::Group(g) => g.name(),
            PlotId::Field(f) => f.name(),
        }
    }

    pub fn title(self) -> String {
        match self {
            PlotId::Group(g) => g.title().to_string(),
            PlotId::Field(f) => f.name().replace('_', " "),
        }
    }

    pub fn signals(self) -> Vec<Signal> {
        match self {
            PlotId::Group(g) => g.signals().to_vec(),
            PlotId::Field(f) => vec![F(f)],
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            PlotId::Group(g) => g.unit(),
            PlotId::Field(f) => F(f).unit(),
        }
    }

    /// A group or a field by its name, as `:plot` takes it.
    pub fn from_name(name: &str) -> Option<PlotId> {
        let name = name.trim().to_lowercase();
        Group::from_name(&name)
            .map(PlotId::Group)
            .or_else(|| Field::from_name(&name).map(PlotId::Field))
    }
}

/// Why a plot is in a selection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Why {
    /// A broken rule's field is in it.
    Rule,
    /// One of the features the ensemble's vote stood out most on is in it.
    Vote,
    /// Neither: there for cycling through the rest of the vehicle.
    Context,
}

/// A rule's bound, drawn as a line on the plot of its field.
#[derive(Debug, Clone, PartialEq)]
pub struct Bound {
    pub signal: Signal,
    pub rule: String,
    /// In the signal's [`Signal::unit`].
    pub value: f64,
    pub severity: Severity,
}

/// A plot chosen to explain a verdict, before any data is read.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    pub id: PlotId,
    pub why: Why,
    pub bounds: Vec<Bound>,
}

/// The strongest broken rule of each field, most serious first.
fn strongest<'a>(
    violations: impl IntoIterator<Item = &'a Violation>,
) -> Vec<(Field, &'a Violation)> {
    let mut kept: Vec<(Field, &Violation)> = Vec::new();
    for v in violations {
        let Some(f) = Field::from_name(&v.subject) else {
            continue;
        };
        match kept.iter_mut().find(|(k, _)| *k == f) {
            Some(slot) if rank(v) > rank(slot.1) => slot.1 = v,
            Some(_) => {}
            None => kept.push((f, v)),
        }
    }
    kept.sort_by(|a, b| {
        rank(b.1)
            .partial_cmp(&rank(a.1))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    kept
}

fn rank(v: &Violation) -> (Severity, f64) {
    (v.severity, summary::excess(v))
}

fn bound_of(field: Field, v: &Violation) -> Bound {
    Bound {
        signal: F(field),
        rule: crate::text::sanitize(&v.rule),
        value: to_display(field.info().unit, v.bound),
        severity: v.severity,
    }
}

/// Adds `id` to the picks, or its bound and a stronger reason to the pick already there.
fn add(picks: &mut Vec<Pick>, id: PlotId, why: Why, bound: Option<Bound>) {
    let at = match picks.iter().position(|p| p.id == id) {
        Some(i) => i,
        None => {
            picks.push(Pick {
                id,
                why,
                bounds: Vec::new(),
            });
            picks.len() - 1
        }
    };
    let p = &mut picks[at];
    p.why = p.why.min(why);
    if let Some(b) = bound {
        if !p
            .bounds
            .iter()
            .any(|k| k.signal == b.signal && k.value == b.value)
        {
            p.bounds.push(b);
        }
    }
}

/// The plots that explain broken rules and an ensemble vote: for each broken rule
/// (strongest first) the group of its part of the vehicle, with the bound drawn when
/// the field is one of the group's signals, else followed by the field's own plot with
/// the bound; then the groups of the features the vote stood out on; then every other
/// group, for cycling.
pub fn picks<'a>(
    violations: impl IntoIterator<Item = &'a Violation>,
    drivers: &[Feature],
) -> Vec<Pick> {
    let mut out = Vec::new();
    for (field, v) in strongest(violations) {
        let bound = bound_of(field, v);
        match Group::explaining(field) {
            Some(g) if g.signals().contains(&F(field)) => {
                add(&mut out, PlotId::Group(g), Why::Rule, Some(bound));
            }
            Some(g) => {
                add(&mut out, PlotId::Group(g), Why::Rule, None);
                add(&mut out, PlotId::Field(field), Why::Rule, Some(bound));
            }
            None => add(&mut out, PlotId::Field(field), Why::Rule, Some(bound)),
        }
    }
    for &f in drivers {
        let field = feature_field(f);
        let id = Group::explaining(field).map_or(PlotId::Field(field), PlotId::Group);
        add(&mut out, id, Why::Vote, None);
    }
    for g in Group::ALL {
        add(&mut out, PlotId::Group(g), Why::Context, None);
    }
    out
}

/// The features of row `i` that were furthest from the model's training rows, as the
/// model measures them (standardised), most deviating first; empty when the row's
/// features cannot be computed or the model did not score the row.
pub fn vote_drivers<R: JudgedRows + ?Sized>(model: &Model, rows: &R, i: usize) -> Vec<Feature> {
    if i >= rows.count() || !model.phases.contains(&rows.judged(i).row.phase) {
        return Vec::new();
    }
    let n = model.features.len();
    let mut raw = vec![0.0; n];
    let mut state = FeatureState::new();
    let ignored = |j: usize| model.scaler.is_ignored(j);
    for k in i.saturating_sub(FEATURE_WARMUP_ROWS)..i {
        // Only moves the state on: an earlier row that cannot be scored is no matter.
        let _ = state.extract_except(&model.features, &rows.judged(k).row, &mut raw, ignored);
    }
    if state
        .extract_except(&model.features, &rows.judged(i).row, &mut raw, ignored)
        .is_err()
    {
        return Vec::new();
    }
    let mut z = vec![0.0; n];
    model.scaler.apply(&raw, &mut z);
    let mut order: Vec<usize> = (0..n)
        .filter(|&j| z[j].is_finite() && z[j] != 0.0)
        .collect();
    order.sort_by(|&a, &b| z[b].abs().total_cmp(&z[a].abs()));
    order
        .into_iter()
        .take(VOTE_DRIVERS)
        .map(|j| model.features[j])
        .collect()
}

/// What explains row `i`'s verdict: its broken rules, and when the ensemble flagged it
/// and its model is at hand, the features the vote stood out on.
pub fn for_row<R: JudgedRows + ?Sized>(rows: &R, i: usize, model: Option<&Model>) -> Vec<Pick> {
    if i >= rows.count() {
        return picks([], &[]);
    }
    let j = rows.judged(i);
    let drivers = match model {
        Some(m) if j.decision.ensemble_anomalous => vote_drivers(m, rows, i),
        _ => Vec::new(),
    };
    picks(&j.decision.violations, &drivers)
}

/// What explains the anomalous rows of `range` together (an alert's rows): every rule
/// they broke, the strongest of each field first, and the features of the votes.
pub fn for_span<R: JudgedRows + ?Sized>(
    rows: &R,
    range: Range<usize>,
    model: Option<&Model>,
) -> Vec<Pick> {
    let range = range.start.min(rows.count())..range.end.min(rows.count());
    let anomalous = range
        .clone()
        .filter(|&i| rows.judged(i).decision.anomalous());
    let mut violations = Vec::new();
    let mut drivers: Vec<Feature> = Vec::new();
    for i in anomalous {
        let j = rows.judged(i);
        violations.extend(j.decision.violations.iter());
        if let Some(m) = model.filter(|_| j.decision.ensemble_anomalous) {
            for f in vote_drivers(m, rows, i) {
                if !drivers.contains(&f) {
                    drivers.push(f);
                }
            }
        }
    }
    picks(violations, &drivers)
}

/// A row field (or a group) picked by name, with the bounds the row's broken rules put
/// on its signals.
pub fn for_name<R: JudgedRows + ?Sized>(rows: &R, i: usize, name: &str) -> Option<Pick> {
    let id = PlotId::from_name(name)?;
    let signals = id.signals();
    let bounds = if i < rows.count() {
        strongest(&rows.judged(i).decision.violations)
            .into_iter()
            .filter(|(f, _)| signals.contains(&F(*f)))
            .map(|(f, v)| bound_of(f, v))
            .collect()
    } else {
        Vec::new()
    };
    Some(Pick {
        id,
        why: Why::Context,
        bounds,
    })
}

/// One series of a plot: (time, value) in the signal's unit, rows without it left out.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub signal: Signal,
    pub points: Vec<(f64, f64)>,
}

/// A plot ready to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    pub id: PlotId,
    pub title: String,
    pub unit: &'static str,
    pub why: Why,
    /// Only the signals with at least one value in the window.
    pub series: Vec<Series>,
    pub bounds: Vec<Bound>,
}

impl Plot {
    /// Lowest and highest value of its series and bounds; `None` with no value at all.
    pub fn y_range(&self) -> Option<(f64, f64)> {
        let values = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(self.bounds.iter().map(|b| b.value));
        values.fold(None, |r, v| match r {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
    }
}

/// A stretch of one phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseSpan {
    pub phase: Phase,
    pub from: f64,
    pub to: f64,
}

/// The signals around one row: the plots, and the phases, alerts and autopilot texts
/// of the same time.
#[derive(Debug, Clone, PartialEq)]
pub struct Signals {
    /// Time of the row they are around.
    pub t: f64,
    pub from: f64,
    pub to: f64,
    /// In the order of the picks; picks with no data in the window left out.
    pub plots: Vec<Plot>,
    pub phases: Vec<PhaseSpan>,
    /// (from, to) of each alert, cut to the window.
    pub alerts: Vec<(f64, f64)>,
    pub texts: Vec<TextEvent>,
}

/// The number of leading rows whose time satisfies `before` (rows are in time order).
fn partition<R: JudgedRows + ?Sized>(rows: &R, before: impl Fn(f64) -> bool) -> usize {
    let (mut lo, mut hi) = (0, rows.count());
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if before(rows.judged(mid).row.t) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The picks' series from `half_width` seconds before row `i` to as long after, with
/// the phases, the alerts (`(from, to)` spans, an open one to the last row) and the
/// autopilot's texts of that time.
pub fn signals<R: JudgedRows + ?Sized>(
    rows: &R,
    i: usize,
    half_width: f64,
    picks: &[Pick],
    alerts: impl IntoIterator<Item = (f64, f64)>,
) -> Signals {
    let n = rows.count();
    let Some(t) = (i < n).then(|| rows.judged(i).row.t) else {
        return Signals {
            t: f64::NAN,
            from: f64::NAN,
            to: f64::NAN,
            plots: Vec::new(),
            phases: Vec::new(),
            alerts: Vec::new(),
            texts: Vec::new(),
        };
    };
    let half = if half_width.is_finite() && half_width > 0.0 {
        half_width
    } else {
        DEFAULT_HALF_WIDTH_S
    };
    let (from, to) = (t - half, t + half);
    let window = partition(rows, |x| x < from)..partition(rows, |x| x <= to);
    between(rows, window, t, (from, to), picks, alerts)
}

/// The picks' series over the rows of `range`, shown from `span.0` to `span.1`.
pub fn between<R: JudgedRows + ?Sized>(
    rows: &R,
    range: Range<usize>,
    t: f64,
    span: (f64, f64),
    picks: &[Pick],
    alerts: impl IntoIterator<Item = (f64, f64)>,
) -> Signals {
    let range = range.start.min(rows.count())..range.end.min(rows.count());
    let (from, to) = span;
    let plots = picks
        .iter()
        .filter_map(|p| {
            let series: Vec<Series> =
                p.id.signals()
                    .into_iter()
                    .map(|signal| Series {
                        signal,
                        points: range
                            .clone()
                            .filter_map(|k| {
                                let row = &rows.judged(k).row;
                                signal.value(row).map(|v| (row.t, v))
                            })
                            .collect(),
                    })
                    .filter(|s| !s.points.is_empty())
                    .collect();
            (!series.is_empty()).then(|| Plot {
                id: p.id,
                title: p.id.title(),
                unit: p.id.unit(),
                why: p.why,
                series,
                bounds: p.bounds.clone(),
            })
        })
        .collect();
    let mut phases: Vec<PhaseSpan> = Vec::new();
    let mut texts = Vec::new();
    for k in range.clone() {
        let row = &rows.judged(k).row;
        let end = if k + 1 < rows.count() {
            rows.judged(k + 1).row.t.min(to)
        } else {
            row.t
        };
        match phases.last_mut() {
            Some(last) if last.phase == row.phase => last.to = end,
            _ => phases.push(PhaseSpan {
                phase: row.phase,
                from: row.t.max(from),
                to: end,
            }),
        }
        texts.extend(row.events.iter().cloned());
    }
    let alerts = alerts
        .into_iter()
        .filter(|(a, b)| *b >= from && *a <= to)
        .map(|(a, b)| (a.max(from), b.min(to)))
        .collect();
    Signals {
        t,
        from,
        to,
        plots,
        phases,
        alerts,
        texts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judge::matrix::Decision;

    fn judged(t: f64, phase: Phase, violations: Vec<Violation>) -> Judged {
        let mut row = Row::empty(t);
        row.phase = phase;
        row.set(Field::Servo1, 1500.0 + t);
        row.set(Field::Roll, 0.1);
        row.set(Field::NavRoll, 0.0);
        row.set(Field::RelativeAlt, 20.0);
        row.set(Field::AltError, 2.0);
        Judged {
            row,
            decision: Decision::by_rules(violations),
        }
    }

    #[test]
    fn unused_outputs_and_an_unsettled_second_estimate_are_not_values() {
        let mut row = Row::empty(0.0);
        row.set(Field::Servo5, 0.0);
        row.set(Field::Ahrs2Alt, 0.0);
        row.set(Field::HomeAlt, 584.0);
        row.set(Field::Roll, 0.5);
        assert_eq!(Signal::Field(Field::Servo5).value(&row), None);
        assert_eq!(Signal::Ahrs2AboveHome.value(&row), None, "not armed");
        row.armed = Some(true);
        row.set(Field::Ahrs2Alt, 604.0);
        assert_eq!(Signal::Ahrs2AboveHome.value(&row), Some(20.0));
        assert_eq!(
            Signal::Field(Field::Roll).value(&row),
            Some(0.5f64.to_degrees())
        );
    }

    #[test]
    fn every_groups_signals_share_one_unit() {
        for g in Group::ALL {
            for s in g.signals() {
                assert_eq!(s.unit(), g.unit(), "{g:?} {s:?}");
            }
            assert_eq!(Group::from_name(g.name()), Some(g));
        }
    }

    #[test]
    fn a_broken_rule_picks_its_group_with_its_bound_in_the_plots_unit() {
        let v = [
            Violation::of("vibration_z", 70.0, 60.0, Severity::Warning),
            Violation::of("roll", 0.9, 0.5, Severity::Critical),
        ];
        let p = picks(&v, &[]);
        assert_eq!(p[0].id, PlotId::Group(Group::Attitude), "critical first");
        assert_eq!(p[0].why, Why::Rule);
        assert_eq!(p[0].bounds[0].signal, Signal::Field(Field::Roll));
        assert!((p[0].bounds[0].value - 0.5f64.to_degrees()).abs() < 1e-9);
        assert_eq!(p[1].id, PlotId::Group(Group::Vibration));
        assert_eq!(p[1].bounds[0].value, 60.0);
        assert!(
            p[2..]
                .iter()
                .all(|p| p.why == Why::Context && p.bounds.is_empty())
        );
        assert_eq!(p.len(), Group::ALL.len(), "each group once");
    }

    #[test]
    fn a_field_outside_its_group_gets_its_own_plot_after_the_group() {
        let v = [Violation::of("baro_healthy", 0.0, 1.0, Severity::Critical)];
        let p = picks(&v, &[]);
        assert_eq!(p[0].id, PlotId::Group(Group::Altitude));
        assert!(p[0].bounds.is_empty());
        assert_eq!(p[1].id, PlotId::Field(Field::BaroHealthy));
        assert_eq!(p[1].bounds[0].value, 1.0);
        let gps = [Violation::of(
            "satellites_visible",
            4.0,
            6.0,
            Severity::Warning,
        )];
        assert_eq!(
            picks(&gps, &[])[0].id,
            PlotId::Field(Field::SatellitesVisible)
        );
    }

    #[test]
    fn the_strongest_rule_of_a_field_gives_the_bound() {
        let v = [
            Violation::of("servo1", 1800.0, 1750.0, Severity::Warning),
            Violation::of("servo1", 1800.0, 1700.0, Severity::Critical),
        ];
        let p = picks(&v, &[]);
        assert_eq!(p[0].id, PlotId::Group(Group::Motors));
        assert_eq!(p[0].bounds.len(), 1);
        assert_eq!(p[0].bounds[0].value, 1700.0);
    }

    #[test]
    fn vote_features_pick_their_groups_after_the_rules() {
        let v = [Violation::of("vibration_z", 70.0, 60.0, Severity::Warning)];
        let p = picks(&v, &[Feature::MotorSpread, Feature::AltDisagreement]);
        let ids: Vec<(PlotId, Why)> = p.iter().take(3).map(|p| (p.id, p.why)).collect();
        assert_eq!(
            ids,
            [
                (PlotId::Group(Group::Vibration), Why::Rule),
                (PlotId::Group(Group::Motors), Why::Vote),
                (PlotId::Group(Group::Altitude), Why::Vote),
            ]
        );
    }

    #[test]
    fn the_window_holds_the_rows_around_the_row_with_phases_alerts_and_texts() {
        let mut rows: Vec<Judged> = (0..300)
            .map(|i| {
                let phase = if i < 150 {
                    Phase::OnMission
                } else {
                    Phase::Landing
                };
                let v = if i == 140 {
                    vec![Violation::of("servo1", 1640.0, 1600.0, Severity::Warning)]
                } else {
                    Vec::new()
                };
                judged(f64::from(i), phase, v)
            })
            .collect();
        rows[120].row.events.push(TextEvent {
            t: 120.0,
            severity: 2,
            text: "Potential Thrust Loss".into(),
        });
        let p = for_row(&rows[..], 140, None);
        let s = signals(&rows[..], 140, 30.0, &p, [(130.0, 145.0), (10.0, 20.0)]);
        assert_eq!((s.from, s.to, s.t), (110.0, 170.0, 140.0));
        let motors = &s.plots[0];
        assert_eq!(motors.id, PlotId::Group(Group::Motors));
        assert_eq!(motors.series.len(), 1, "only the servo that has values");
        let pts = &motors.series[0].points;
        assert_eq!(pts.first(), Some(&(110.0, 1610.0)));
        assert_eq!(pts.last(), Some(&(170.0, 1670.0)));
        assert_eq!(pts.len(), 61);
        assert_eq!(motors.bounds[0].value, 1600.0);
        assert_eq!(
            s.phases,
            [
                PhaseSpan {
                    phase: Phase::OnMission,
                    from: 110.0,
                    to: 150.0
                },
                PhaseSpan {
                    phase: Phase::Landing,
                    from: 150.0,
                    to: 170.0
                },
            ]
        );
        assert_eq!(
            s.alerts,
            [(130.0, 145.0)],
            "the alert outside the window left out"
        );
        assert_eq!(s.texts.len(), 1);
        let alt = s
            .plots
            .iter()
            .find(|p| p.id == PlotId::Group(Group::Altitude))
            .unwrap();
        let target = alt
            .series
            .iter()
            .find(|s| s.signal == Signal::AltTarget)
            .unwrap();
        assert_eq!(target.points[0].1, 22.0, "estimate plus its error");
        assert!(
            alt.series
                .iter()
                .all(|s| s.signal != Signal::Ahrs2AboveHome),
            "no AHRS2 altitude, no series"
        );
        assert!(
            s.plots.iter().all(|p| p.id != PlotId::Group(Group::Ekf)),
            "a group with no value in the window is not plotted"
        );
    }

    #[test]
    fn a_span_merges_the_rules_of_its_anomalous_rows_and_a_name_picks_one_field() {
        let rows = [
            judged(
                0.0,
                Phase::OnMission,
                vec![Violation::of("roll", 0.6, 0.5, Severity::Warning)],
            ),
            judged(
                1.0,
                Phase::OnMission,
                vec![Violation::of("servo1", 2000.0, 1900.0, Severity::Critical)],
            ),
            judged(2.0, Phase::OnMission, vec![]),
        ];
        let p = for_span(&rows[..], 0..3, None);
        assert_eq!(p[0].id, PlotId::Group(Group::Motors));
        assert_eq!(p[1].id, PlotId::Group(Group::Attitude));
        let one = for_name(&rows[..], 1, "SERVO1").unwrap();
        assert_eq!(one.id, PlotId::Field(Field::Servo1));
        assert_eq!(one.bounds[0].value, 1900.0);
        assert_eq!(
            for_name(&rows[..], 1, "motors").unwrap().id,
            PlotId::Group(Group::Motors)
        );
        assert!(for_name(&rows[..], 1, "nonsense").is_none());
        assert!(signals(&rows[..], 9, 60.0, &p, []).plots.is_empty());
    }
}
