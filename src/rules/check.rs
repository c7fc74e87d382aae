//! Checking rows against a rule set: rules are compiled per phase into flat records so a
//! row costs one tight loop and no allocation unless something is violated.

use super::model::{Condition, Direction, Rule, Scope, Severity, Subject, fmt_value, render};
use crate::telemetry::{Field, Phase, Row};

/// A broken rule on one row.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub rule_id: String,
    /// What was measured: a field name, `COMMAND_LONG:MAV_CMD_NAV_TAKEOFF → COMMAND_ACK`,
    /// `HEARTBEAT gap`.
    pub subject: String,
    pub value: f64,
    /// The bound it crossed.
    pub bound: f64,
    /// How far past the bound, in the subject's unit (always > 0 for ranges).
    pub distance: f64,
    pub direction: Direction,
    pub severity: Severity,
    /// For a person: "throttle 12 % below 31 % while ON MISSION".
    pub sentence: String,
    /// Index of the rule in [`super::RuleSet::rules`].
    pub rule: usize,
}

/// What checking one row found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RowCheck {
    pub violations: Vec<Violation>,
    /// Rules of the row's scope that could be evaluated.
    pub checked: usize,
    /// Rules of the row's scope that could not: the field was missing, no matching
    /// request or message was seen, or the rule's guard did not hold.
    pub not_checked: usize,
}

const NO_FIELD: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub(super) struct Compiled {
    kind: Kind,
    condition: Condition,
    armed: Option<bool>,
    guard_field: u32,
    guard_value: f64,
}

#[derive(Debug, Clone)]
enum Kind {
    Field(u32),
    Latency {
        request: String,
        response: Option<String>,
    },
    Gap(String),
}

pub(super) fn compile(rule: &Rule) -> Compiled {
    let kind = match &rule.subject {
        Subject::Field(f) => Kind::Field(f.index() as u32),
        Subject::Latency { request, response } => Kind::Latency {
            request: request.clone(),
            response: response.clone(),
        },
        Subject::Gap { message } => Kind::Gap(message.clone()),
    };
    let (guard_field, guard_value) = rule
        .guard
        .field
        .map_or((NO_FIELD, 0.0), |(f, v)| (f.index() as u32, v));
    Compiled {
        kind,
        condition: rule.condition,
        armed: rule.guard.armed,
        guard_field,
        guard_value,
    }
}

/// Rule indices per phase (universal rules included in every phase), in file order.
pub(super) fn index_by_phase(rules: &[Rule]) -> Vec<Vec<u32>> {
    Phase::ALL
        .iter()
        .map(|&p| {
            rules
                .iter()
                .enumerate()
                .filter(|(_, r)| r.scope == Scope::Universal || r.scope == Scope::Phase(p))
                .map(|(i, _)| i as u32)
                .collect()
        })
        .collect()
}

fn phase_slot(p: Phase) -> usize {
    Phase::ALL.iter().position(|&q| q == p).unwrap_or(0)
}

/// The value a rule looks at, with the subject text of a latency (which request).
#[inline]
fn value_of<'r>(kind: &Kind, row: &'r Row) -> Option<(f64, Option<&'r str>, bool)> {
    match kind {
        Kind::Field(i) => {
            let v = row.values[*i as usize];
            (!v.is_nan()).then_some((v, None, true))
        }
        Kind::Latency { request, response } => {
            // The slowest matching request in the row is the one that matters.
            let mut worst: Option<(f64, Option<&str>, bool)> = None;
            for l in &row.latencies {
                if l.request.starts_with(request.as_str())
                    && response.as_ref().is_none_or(|r| *r == l.response)
                    && l.seconds.is_finite()
                    && worst.is_none_or(|w| l.seconds > w.0)
                {
                    worst = Some((l.seconds, Some(l.request.as_str()), l.answered));
                }
            }
            worst
        }
        Kind::Gap(message) => row
            .gaps
            .iter()
            .find(|g| g.message == *message && g.seconds.is_finite())
            .map(|g| (g.seconds, None, true)),
    }
}

pub(super) fn check(
    rules: &[Rule],
    compiled: &[Compiled],
    by_phase: &[Vec<u32>],
    row: &Row,
) -> RowCheck {
    let mut out = RowCheck::default();
    let Some(indices) = by_phase.get(phase_slot(row.phase)) else {
        return out;
    };
    for &i in indices {
        let c = &compiled[i as usize];
        if let Some(want) = c.armed {
            if row.armed != Some(want) {
                out.not_checked += 1;
                continue;
            }
        }
        if c.guard_field != NO_FIELD && row.values[c.guard_field as usize] != c.guard_value {
            out.not_checked += 1;
            continue;
        }
        let Some((x, request, answered)) = value_of(&c.kind, row) else {
            out.not_checked += 1;
            continue;
        };
        out.checked += 1;
        if let Some((bound, distance, direction)) = c.condition.test(x) {
            let rule = &rules[i as usize];
            out.violations.push(violation(
                rule, i as usize, x, bound, distance, direction, request, answered,
            ));
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
#[cold]
fn violation(
    rule: &Rule,
    index: usize,
    value: f64,
    bound: f64,
    distance: f64,
    direction: Direction,
    request: Option<&str>,
    answered: bool,
) -> Violation {
    let subject = match (&rule.subject, request) {
        (Subject::Latency { response, .. }, Some(req)) => {
            let mut s = match response {
                Some(r) => format!("{req} → {r} latency"),
                None => format!("{req} latency"),
            };
            if !answered {
                s.push_str(" (no answer yet)");
            }
            s
        }
        (s, _) => s.describe(),
    };
    let unit = rule.subject.unit();
    let shown_unit = if matches!(unit, "bool" | "enum" | "bits" | "count" | "index" | "ratio") {
        ""
    } else {
        unit
    };
    let phase = match rule.scope {
        Scope::Universal => String::new(),
        Scope::Phase(p) => p.name().to_string(),
    };
    let sentence = render(
        rule.template(),
        &[
            ("subject", &subject),
            ("value", &fmt_value(value)),
            ("bound", &fmt_value(bound)),
            ("distance", &fmt_value(distance)),
            ("unit", shown_unit),
            ("direction", direction.word()),
            ("while", &rule.scope.while_clause()),
            ("phase", &phase),
            ("id", &rule.id),
        ],
    );
    Violation {
        rule_id: rule.id.clone(),
        subject,
        value,
        bound,
        distance,
        direction,
        severity: rule.severity,
        sentence,
        rule: index,
    }
}

/// Fields a rule set needs, for callers that want to say what a log lacks.
pub fn fields_used(rules: &[Rule]) -> Vec<Field> {
    let mut f: Vec<Field> = rules
        .iter()
        .filter_map(|r| match r.subject {
            Subject::Field(f) => Some(f),
            _ => None,
        })
        .collect();
    f.sort();
    f.dedup();
    f
}
