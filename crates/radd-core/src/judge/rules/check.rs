//! Checking rows against a rule set: rules are compiled per phase into flat records so a
//! row costs one tight loop and no allocation unless something is violated.

use super::model::{Condition, Direction, Rule, Scope, Subject, fmt_value, render};
use crate::judge::severity::Severity;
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
    /// Broken while armed in this row's phase, the rule raises its alert at once
    /// ([`Rule::at_once`]).
    pub at_once: bool,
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
const LO_STRICT: u8 = 1;
const HI_STRICT: u8 = 2;
const ARMED_ANY: u8 = 0;
const ARMED_YES: u8 = 1;
const ARMED_NO: u8 = 2;

/// A rule on a row field, flattened for the hot loop: the interval `[lo, hi]` (infinite
/// where unbounded; an equality is `[v, v]`), the guard, and the rule's index.
#[derive(Debug, Clone, Copy)]
struct FieldCheck {
    lo: f64,
    hi: f64,
    guard_value: f64,
    field: u32,
    guard_field: u32,
    rule: u32,
    strict: u8,
    armed: u8,
}

/// An unguarded rule on a field, as a closed interval (a strict bound is stored as the
/// next representable value, so `x > v` becomes `x >= next_up(v)`): the hot loop.
#[derive(Debug, Clone, Copy)]
struct Plain {
    lo: f64,
    hi: f64,
    field: u32,
    rule: u32,
}

fn next_up(v: f64) -> f64 {
    if v.is_nan() || v == f64::INFINITY {
        v
    } else if v == 0.0 {
        f64::from_bits(1)
    } else if v > 0.0 {
        f64::from_bits(v.to_bits() + 1)
    } else {
        f64::from_bits(v.to_bits() - 1)
    }
}

fn next_down(v: f64) -> f64 {
    -next_up(-v)
}

/// A rule on latencies or gaps: few, and they search the row's lists.
#[derive(Debug, Clone)]
struct OtherCheck {
    rule: u32,
    kind: Kind,
    armed: u8,
    guard_field: u32,
    guard_value: f64,
}

#[derive(Debug, Clone)]
enum Kind {
    Latency {
        request: String,
        response: Option<String>,
    },
    Gap(String),
}

/// The rules of one phase (its own and the universal ones), in file order.
#[derive(Debug, Clone, Default)]
struct PhasePlan {
    plain: Vec<Plain>,
    fields: Vec<FieldCheck>,
    others: Vec<OtherCheck>,
}

/// Rules compiled per phase.
#[derive(Debug, Clone, Default)]
pub(super) struct Plan {
    phases: Vec<PhasePlan>,
    /// The universal rules alone: a row between the ground and the air is like neither
    /// phase's rows ([`crate::telemetry::row::GroundTransition`]).
    transition: PhasePlan,
}

fn armed_code(a: Option<bool>) -> u8 {
    match a {
        None => ARMED_ANY,
        Some(true) => ARMED_YES,
        Some(false) => ARMED_NO,
    }
}

pub(super) fn compile(rules: &[Rule]) -> Plan {
    let mut phases = vec![PhasePlan::default(); Phase::ALL.len()];
    let mut transition = PhasePlan::default();
    for (i, rule) in rules.iter().enumerate() {
        let (guard_field, guard_value) = rule
            .guard
            .field
            .map_or((NO_FIELD, 0.0), |(f, v)| (f.index() as u32, v));
        let armed = armed_code(rule.guard.armed);
        let slots = Phase::ALL
            .iter()
            .map(|p| Scope::Phase(*p))
            .zip(phases.iter_mut())
            .chain([(Scope::Universal, &mut transition)]);
        for (scope, plan) in slots {
            if rule.scope != Scope::Universal && rule.scope != scope {
                continue;
            }
            match &rule.subject {
                Subject::Field(f) => {
                    let (lo, hi, strict) = match rule.condition {
                        Condition::Equal(v) => (v, v, 0),
                        Condition::Within { lo, hi } => (
                            lo.map_or(f64::NEG_INFINITY, |l| l.value),
                            hi.map_or(f64::INFINITY, |h| h.value),
                            lo.map_or(0, |l| if l.strict { LO_STRICT } else { 0 })
                                | hi.map_or(0, |h| if h.strict { HI_STRICT } else { 0 }),
                        ),
                    };
                    if armed == ARMED_ANY && guard_field == NO_FIELD {
                        let lo = if strict & LO_STRICT != 0 {
                            next_up(lo)
                        } else {
                            lo
                        };
                        let hi = if strict & HI_STRICT != 0 {
                            next_down(hi)
                        } else {
                            hi
                        };
                        plan.plain.push(Plain {
                            lo,
                            hi,
                            field: f.index() as u32,
                            rule: i as u32,
                        });
                        continue;
                    }
                    plan.fields.push(FieldCheck {
                        lo,
                        hi,
                        guard_value,
                        field: f.index() as u32,
                        guard_field,
                        rule: i as u32,
                        strict,
                        armed,
                    });
                }
                Subject::Latency { request, response } => plan.others.push(OtherCheck {
                    rule: i as u32,
                    kind: Kind::Latency {
                        request: request.clone(),
                        response: response.clone(),
                    },
                    armed,
                    guard_field,
                    guard_value,
                }),
                Subject::Gap { message } => plan.others.push(OtherCheck {
                    rule: i as u32,
                    kind: Kind::Gap(message.clone()),
                    armed,
                    guard_field,
                    guard_value,
                }),
            }
        }
    }
    Plan { phases, transition }
}

fn phase_slot(p: Phase) -> usize {
    Phase::ALL.iter().position(|&q| q == p).unwrap_or(0)
}

#[inline]
fn guard_holds(armed: u8, guard_field: u32, guard_value: f64, row_armed: u8, row: &Row) -> bool {
    (armed == ARMED_ANY || armed == row_armed)
        && (guard_field == NO_FIELD || row.values[guard_field as usize] == guard_value)
}

/// The value a latency or gap rule looks at, with the request that produced it.
fn other_value<'r>(kind: &Kind, row: &'r Row) -> Option<(f64, Option<&'r str>, bool)> {
    match kind {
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

pub(super) fn check(rules: &[Rule], plan: &Plan, row: &Row) -> RowCheck {
    let mut out = RowCheck::default();
    let phase = if row.transition.is_some() {
        &plan.transition
    } else {
        let Some(phase) = plan.phases.get(phase_slot(row.phase)) else {
            return out;
        };
        phase
    };
    let row_armed = match row.armed {
        None => u8::MAX,
        Some(true) => ARMED_YES,
        Some(false) => ARMED_NO,
    };
    let values = &row.values[..];
    let mut not_checked = 0usize;
    for c in &phase.plain {
        let x = values[c.field as usize];
        // One comparison pair for the common case; NaN (missing) fails it too and is
        // counted as not checked, never as a violation.
        if !(x >= c.lo && x <= c.hi) {
            if x.is_nan() {
                not_checked += 1;
                continue;
            }
            out.violations
                .extend(test_rule(rules, c.rule, x, None, true, row));
        }
    }
    for c in &phase.fields {
        let x = values[c.field as usize];
        // NaN (missing) fails every comparison below, so it is counted, never violated.
        if x.is_nan() || !guard_holds(c.armed, c.guard_field, c.guard_value, row_armed, row) {
            not_checked += 1;
            continue;
        }
        let broken = x < c.lo
            || x > c.hi
            || (c.strict != 0
                && ((c.strict & LO_STRICT != 0 && x == c.lo)
                    || (c.strict & HI_STRICT != 0 && x == c.hi)));
        if broken {
            out.violations
                .extend(test_rule(rules, c.rule, x, None, true, row));
        }
    }
    for c in &phase.others {
        if !guard_holds(c.armed, c.guard_field, c.guard_value, row_armed, row) {
            not_checked += 1;
            continue;
        }
        let Some((x, request, answered)) = other_value(&c.kind, row) else {
            not_checked += 1;
            continue;
        };
        out.violations
            .extend(test_rule(rules, c.rule, x, request, answered, row));
    }
    out.not_checked = not_checked;
    out.checked = phase.plain.len() + phase.fields.len() + phase.others.len() - not_checked;
    out
}

#[cold]
/// The violation of rule `index` by value `x` in a row of `phase`, if the rule's
/// condition fails on it.
fn test_rule(
    rules: &[Rule],
    index: u32,
    x: f64,
    request: Option<&str>,
    answered: bool,
    row: &Row,
) -> Option<Violation> {
    let rule = &rules[index as usize];
    let (bound, distance, direction) = rule.condition.test(x)?;
    Some(violation(
        rule,
        index as usize,
        x,
        bound,
        distance,
        direction,
        request,
        answered,
        rule.at_once.holds_in(row.phase, row.mode.as_deref()),
    ))
}

#[allow(clippy::too_many_arguments)]
fn violation(
    rule: &Rule,
    index: usize,
    value: f64,
    bound: f64,
    distance: f64,
    direction: Direction,
    request: Option<&str>,
    answered: bool,
    at_once: bool,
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
    // A person reads angles in degrees: the sentence shows them so, whatever the row holds.
    let (shown_unit, to_shown): (&str, fn(f64) -> f64) = match unit {
        "rad" => ("°", f64::to_degrees),
        "rad/s" => ("°/s", f64::to_degrees),
        "bool" | "enum" | "bits" | "count" | "index" | "ratio" => ("", |v| v),
        u => (u, |v| v),
    };
    let phase = match rule.scope {
        Scope::Universal => String::new(),
        Scope::Phase(p) => p.name().to_string(),
    };
    let sentence = render(
        rule.template(),
        &[
            ("subject", &subject),
            ("value", &fmt_value(to_shown(value))),
            ("bound", &fmt_value(to_shown(bound))),
            ("distance", &fmt_value(to_shown(distance))),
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
        at_once,
        // Files with control characters in a sentence are refused when read; a rule made
        // in code gets the same protection here, before any terminal sees it.
        sentence: crate::text::sanitize(&sentence),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judge::rules::RuleSet;
    use crate::telemetry::Field;
    use crate::telemetry::row::GroundTransition;

    #[test]
    fn a_rule_alerts_at_once_only_in_the_phases_it_names() {
        let rules = RuleSet::from_toml_str(
            "t.toml",
            r#"
[[rule]]
id = "any.rate-swing"
scope = "universal"
field = "rate_swing"
max = 0.7
severity = "warning"
at_once = ["ON MISSION", "LANDING"]
domain = { by = "test", why = "test" }
"#,
        )
        .unwrap();
        let mut row = Row::empty(0.0);
        row.set(Field::RateSwing, 1.0);
        let at_once = |row: &Row| -> Vec<bool> {
            rules
                .check(row)
                .violations
                .iter()
                .map(|v| v.at_once)
                .collect()
        };
        for (phase, wanted) in [
            (Phase::OnMission, true),
            (Phase::Landing, true),
            (Phase::Manual, false),
            (Phase::Takeoff, false),
        ] {
            row.phase = phase;
            assert_eq!(at_once(&row), [wanted], "{phase:?}");
        }
        // A phase the rule names, but flown by hand: the pilot's sticks command the
        // attitude, and the window judges.
        row.phase = Phase::OnMission;
        row.mode = Some("AUTO".into());
        assert_eq!(at_once(&row), [true]);
        for mode in ["STABILIZE", "ALT_HOLD", "ACRO"] {
            row.phase = Phase::Landing;
            row.mode = Some(mode.into());
            assert_eq!(at_once(&row), [false], "{mode}");
        }
    }

    #[test]
    fn a_row_between_ground_and_air_is_judged_by_the_universal_rules_alone() {
        let rules = RuleSet::from_toml_str(
            "t.toml",
            r#"
[[rule]]
id = "landing.throttle"
scope = "LANDING"
field = "throttle"
min = 20
severity = "warning"
sentence = "throttle {value}"
domain = { by = "test", why = "test" }

[[rule]]
id = "any.throttle"
scope = "universal"
field = "throttle"
max = 90
severity = "warning"
sentence = "throttle {value}"
domain = { by = "test", why = "test" }
"#,
        )
        .unwrap();
        let mut row = Row::empty(0.0);
        row.phase = Phase::Landing;
        row.set(Field::Throttle, 5.0);
        let broken = |row: &Row| -> Vec<String> {
            rules
                .check(row)
                .violations
                .into_iter()
                .map(|v| v.rule_id)
                .collect()
        };
        assert_eq!(broken(&row), ["landing.throttle"]);
        row.transition = Some(GroundTransition::TouchingDown);
        assert!(broken(&row).is_empty());
        assert_eq!(rules.check(&row).checked, 1);
        row.set(Field::Throttle, 95.0);
        assert_eq!(broken(&row), ["any.throttle"]);
    }

    #[test]
    fn next_up_and_down_step_one_value() {
        for v in [0.0, 1.0, -1.0, 10.5, -0.0009, 1e-300, f64::MAX / 2.0] {
            assert!(next_up(v) > v && next_down(v) < v, "{v}");
            assert!(
                !(next_up(v) > v && next_up(v) < next_up(next_up(v)))
                    || next_up(v) - v <= v.abs() * 1e-15 + 1e-300
            );
        }
        assert_eq!(next_up(f64::INFINITY), f64::INFINITY);
        assert_eq!(next_down(f64::NEG_INFINITY), f64::NEG_INFINITY);
    }
}
