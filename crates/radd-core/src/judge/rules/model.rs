//! What a rule is, independent of the file it was read from.

use std::fmt::Write as _;
use std::sync::Arc;

use crate::judge::severity::Severity;
use crate::telemetry::{Field, Phase};

/// Where a rule applies: to every row, or only to rows of one mission phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scope {
    Universal,
    Phase(Phase),
}

impl Scope {
    pub fn name(self) -> &'static str {
        match self {
            Scope::Universal => "universal",
            Scope::Phase(p) => p.name(),
        }
    }

    /// Parses `universal` or a phase name (`ON MISSION`, `on_mission`, …).
    pub fn from_name(s: &str) -> Option<Scope> {
        if s.trim().eq_ignore_ascii_case("universal") {
            return Some(Scope::Universal);
        }
        Phase::from_name(s).map(Scope::Phase)
    }

    /// ` while ON MISSION`, or nothing for a universal rule.
    pub fn while_clause(self) -> String {
        match self {
            Scope::Universal => String::new(),
            Scope::Phase(p) => format!(" while {}", p.name()),
        }
    }
}

/// Where a broken rule raises its alert without the window (`at_once` in a rules file).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum AtOnce {
    /// It waits for the window.
    #[default]
    Never,
    /// In every phase.
    Always,
    /// In these phases, while the autopilot flies the attitude; in the others, and in a
    /// mode where the pilot's sticks command it (a take-off flown by hand), it waits for
    /// the window. For evidence that means a fault only where the autopilot flies the
    /// vehicle: a pilot's stick may command what the autopilot would not.
    In(Vec<Phase>),
}

impl AtOnce {
    /// Whether a row of `phase`, flown in `mode`, that breaks the rule raises its alert
    /// at once.
    pub fn holds_in(&self, phase: Phase, mode: Option<&str>) -> bool {
        match self {
            AtOnce::Never => false,
            AtOnce::Always => true,
            AtOnce::In(phases) => {
                phases.contains(&phase) && !mode.is_some_and(crate::phase::pilot_commands_attitude)
            }
        }
    }
}

/// What a rule looks at in a row.
#[derive(Debug, Clone, PartialEq)]
pub enum Subject {
    /// A numeric field of the row.
    Field(Field),
    /// The time between a request and its response. `request` matches by prefix, so
    /// `COMMAND_LONG` covers `COMMAND_LONG:MAV_CMD_NAV_TAKEOFF`; `response`, when given,
    /// must match exactly.
    Latency {
        request: String,
        response: Option<String>,
    },
    /// The longest silence of one message type (`HEARTBEAT`, …).
    Gap { message: String },
}

impl Subject {
    pub fn unit(&self) -> &'static str {
        match self {
            Subject::Field(f) => f.info().unit,
            Subject::Latency { .. } | Subject::Gap { .. } => "s",
        }
    }

    /// How the subject reads in a sentence.
    pub fn describe(&self) -> String {
        match self {
            Subject::Field(f) => f.name().to_string(),
            Subject::Latency { request, response } => match response {
                Some(r) => format!("{request} → {r} latency"),
                None => format!("{request} latency"),
            },
            Subject::Gap { message } => format!("{message} gap"),
        }
    }
}

/// One side of an interval: the value and whether the bound itself is excluded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    pub value: f64,
    pub strict: bool,
}

/// The test a value must pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Condition {
    /// `value == x`.
    Equal(f64),
    /// `lo <= x <= hi` (or `<` for strict limits); a missing side is unbounded. One side
    /// alone is a comparison, both sides a range.
    Within {
        lo: Option<Limit>,
        hi: Option<Limit>,
    },
}

/// Which way a value left its bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Below,
    Above,
}

impl Direction {
    pub fn word(self) -> &'static str {
        match self {
            Direction::Below => "below",
            Direction::Above => "above",
        }
    }
}

impl Condition {
    /// `None` when `x` passes; otherwise the bound it crossed, how far past it, and which way.
    #[inline]
    pub fn test(&self, x: f64) -> Option<(f64, f64, Direction)> {
        match *self {
            Condition::Equal(v) => {
                if x == v {
                    None
                } else if x < v {
                    Some((v, v - x, Direction::Below))
                } else {
                    Some((v, x - v, Direction::Above))
                }
            }
            Condition::Within { lo, hi } => {
                if let Some(l) = lo {
                    if x < l.value || (l.strict && x == l.value) {
                        return Some((l.value, l.value - x, Direction::Below));
                    }
                }
                if let Some(h) = hi {
                    if x > h.value || (h.strict && x == h.value) {
                        return Some((h.value, x - h.value, Direction::Above));
                    }
                }
                None
            }
        }
    }

    /// `31 <= throttle <= 100`, `airspeed == 0`, `battery_voltage >= 10.5`.
    pub fn describe(&self, subject: &str) -> String {
        match *self {
            Condition::Equal(v) => format!("{subject} == {}", fmt_value(v)),
            Condition::Within { lo, hi } => {
                let mut s = String::new();
                let op = |l: Limit| if l.strict { "<" } else { "<=" };
                match (lo, hi) {
                    (Some(l), Some(h)) => {
                        let _ = write!(
                            s,
                            "{} {} {subject} {} {}",
                            fmt_value(l.value),
                            op(l),
                            op(h),
                            fmt_value(h.value)
                        );
                    }
                    (Some(l), None) => {
                        let _ = write!(
                            s,
                            "{subject} {} {}",
                            if l.strict { ">" } else { ">=" },
                            fmt_value(l.value)
                        );
                    }
                    (None, Some(h)) => {
                        let _ = write!(s, "{subject} {} {}", op(h), fmt_value(h.value));
                    }
                    (None, None) => s.push_str("always true"),
                }
                s
            }
        }
    }
}

/// Conditions on the row that must hold for a rule to be checked at all; when they do
/// not, the rule is "not checked" for that row.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Guard {
    /// Only while armed (`true`) or disarmed (`false`).
    pub armed: Option<bool>,
    /// Only while this field has this value (e.g. `baro_present` = 1).
    pub field: Option<(Field, f64)>,
    /// Only on these kinds of vehicle (empty: on every kind). A vehicle not yet known is
    /// judged by every rule.
    pub vehicles: Vec<crate::vehicle::VehicleKind>,
}

/// File-wide facts about a mining run, shared by every rule it produced.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MinedSource {
    /// The command line that produced the file.
    pub command: String,
    /// The logs mined, as given on the command line.
    pub flights: Vec<String>,
    /// Rows of all flights together.
    pub rows: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Provenance {
    /// Found by `radd mine`.
    Mined {
        source: Arc<MinedSource>,
        /// Rows in the rule's scope whose value lies within the (unwidened) bounds.
        rows: u64,
        /// How many of the mined flights have such rows.
        flights: u32,
        /// `rows` as a share of all mined rows.
        support: f64,
        /// `rows` as a share of the rows in scope that had the field.
        confidence: f64,
    },
    /// Asserted by a person.
    Domain { by: String, why: String },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    pub id: String,
    pub scope: Scope,
    pub subject: Subject,
    pub condition: Condition,
    pub guard: Guard,
    pub severity: Severity,
    /// Where a row that breaks the rule while armed raises its alert at once, without
    /// waiting for the window: for evidence that one reading cannot make, such as a sensor
    /// the autopilot itself reports unhealthy, or an attitude off its target for a whole
    /// second.
    pub at_once: AtOnce,
    /// Template of the sentence shown when the rule is broken; `None` uses
    /// [`DEFAULT_SENTENCE`]. Placeholders: see [`PLACEHOLDERS`].
    pub sentence: Option<String>,
    pub provenance: Provenance,
    /// File and line the rule was read from (empty for rules built in code).
    pub origin: String,
}

/// What a violation sentence may say, by name.
pub const PLACEHOLDERS: &[&str] = &[
    "subject",
    "value",
    "bound",
    "distance",
    "unit",
    "direction",
    "while",
    "phase",
    "id",
];

/// "throttle 19 %, 12 % below 31 % while ON MISSION".
pub const DEFAULT_SENTENCE: &str =
    "{subject} {value} {unit}, {distance} {unit} {direction} {bound} {unit}{while}";

/// Equalities read better as "is x, not y".
pub const DEFAULT_EQUAL_SENTENCE: &str = "{subject} is {value} {unit}, not {bound} {unit}{while}";

impl Rule {
    /// `31 <= throttle <= 100 while ON MISSION`: what the rule asserts.
    pub fn describe(&self) -> String {
        let mut s = self.condition.describe(&self.subject.describe());
        let unit = self.subject.unit();
        if !matches!(unit, "bool" | "enum" | "bits" | "count" | "index" | "ratio") {
            s.push(' ');
            s.push_str(unit);
        }
        s.push_str(&self.scope.while_clause());
        if let Some(a) = self.guard.armed {
            s.push_str(if a {
                ", once armed"
            } else {
                ", while disarmed"
            });
        }
        if let Some((f, v)) = self.guard.field {
            let _ = write!(s, ", when {f} = {}", fmt_value(v));
        }
        s
    }

    pub fn template(&self) -> &str {
        match (&self.sentence, self.condition) {
            (Some(s), _) => s,
            (None, Condition::Equal(_)) => DEFAULT_EQUAL_SENTENCE,
            (None, _) => DEFAULT_SENTENCE,
        }
    }
}

/// Fills a sentence template. Unknown placeholders were rejected when the file was read,
/// so they are left as written here.
pub fn render(template: &str, vars: &[(&str, &str)]) -> String {
    let mut out = String::with_capacity(template.len() + 32);
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        match after.find('}') {
            Some(close) => {
                let name = &after[..close];
                match vars.iter().find(|(k, _)| *k == name) {
                    Some((_, v)) => out.push_str(v),
                    None => {
                        out.push('{');
                        out.push_str(name);
                        out.push('}');
                    }
                }
                rest = &after[close + 1..];
            }
            None => {
                out.push_str(&rest[open..]);
                rest = "";
            }
        }
    }
    out.push_str(rest);
    // A unit-less subject leaves doubled spaces behind ("5  below 6").
    let mut tidy = String::with_capacity(out.len());
    for c in out.chars() {
        if !(c == ' ' && tidy.ends_with(' ')) {
            tidy.push(c);
        }
    }
    tidy.replace(" ,", ",").trim().to_string()
}

/// The placeholders a template uses, with their byte offsets, for validation.
pub fn placeholders(template: &str) -> Vec<(usize, &str)> {
    let mut found = Vec::new();
    let mut start = 0;
    while let Some(open) = template[start..].find('{') {
        let open = start + open;
        match template[open + 1..].find('}') {
            Some(close) => {
                found.push((open, &template[open + 1..open + 1 + close]));
                start = open + 2 + close;
            }
            None => {
                found.push((open, &template[open + 1..]));
                break;
            }
        }
    }
    found
}

/// Numbers for people: a few significant digits, no trailing zeros.
pub fn fmt_value(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    let decimals = if a == 0.0 || a >= 100.0 {
        0
    } else if a >= 10.0 {
        1
    } else if a >= 1.0 {
        2
    } else {
        // Three significant digits below 1.
        (2 - a.log10().floor() as i32).clamp(0, 12) as usize
    };
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".into() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_the_issue_example() {
        let s = render(
            DEFAULT_SENTENCE,
            &[
                ("subject", "throttle"),
                ("value", "19"),
                ("distance", "12"),
                ("unit", "%"),
                ("direction", "below"),
                ("bound", "31"),
                ("while", " while ON MISSION"),
            ],
        );
        assert_eq!(s, "throttle 19 %, 12 % below 31 % while ON MISSION");
    }

    #[test]
    fn formats_values_readably() {
        assert_eq!(fmt_value(12.0), "12");
        assert_eq!(fmt_value(0.0009), "0.0009");
        assert_eq!(fmt_value(-0.25), "-0.25");
        assert_eq!(fmt_value(1234.6), "1235");
        assert_eq!(fmt_value(2.34567), "2.35");
        assert_eq!(fmt_value(-0.0), "0");
    }

    #[test]
    fn conditions_report_the_crossed_bound() {
        let c = Condition::Within {
            lo: Some(Limit {
                value: 31.0,
                strict: false,
            }),
            hi: Some(Limit {
                value: 100.0,
                strict: false,
            }),
        };
        assert_eq!(c.test(31.0), None);
        assert_eq!(c.test(100.0), None);
        assert_eq!(c.test(19.0), Some((31.0, 12.0, Direction::Below)));
        assert_eq!(c.test(101.0), Some((100.0, 1.0, Direction::Above)));
        let strict = Condition::Within {
            lo: Some(Limit {
                value: 0.0,
                strict: true,
            }),
            hi: None,
        };
        assert!(strict.test(0.0).is_some());
        assert!(strict.test(1e-9).is_none());
        assert_eq!(
            Condition::Equal(1.0).test(0.0),
            Some((1.0, 1.0, Direction::Below))
        );
    }
}
