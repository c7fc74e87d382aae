//! The rules file format (TOML) and its errors, which always name file, line and column.
//!
//! ```toml
//! [[rule]]
//! id = "on-mission.throttle"
//! scope = "ON MISSION"             # or "universal"
//! field = "throttle"               # or latency = { request = "COMMAND_LONG", response = "COMMAND_ACK" }, or gap = "HEARTBEAT"
//! min = 31.0                       # min/max: inclusive; above/below: strict; equals: equality
//! max = 100.0
//! when = { armed = true }          # optional guard; field = "baro_present", equals = 1 and vehicles = ["multirotor"] also possible
//! severity = "warning"             # info | warning | critical
//! at_once = true                   # optional: broken while armed, it raises its alert without the window (or a list of phases where it does)
//! sentence = "{subject} {distance} {unit} {direction} {bound} {unit}{while}"   # optional
//! domain = { by = "radd maintainers", why = "…" }    # or mined = { rows, flights, support, confidence }
//! ```

use std::fmt;
use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;
use toml::Spanned;

use super::model::{
    AtOnce, Condition, Guard, Limit, MinedSource, PLACEHOLDERS, Provenance, Rule, Scope, Subject,
    placeholders,
};
use crate::judge::severity::Severity;
use crate::telemetry::{Field, Phase};
use crate::text::{LineIndex, control_chars, line_col};

/// One problem in a rules file, located by line and column (both from 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.column, self.message
        )
    }
}

/// Why rules could not be loaded: every problem found, or the file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum RuleFileError {
    // The I/O error is part of the message, not a separate cause, so it is printed once.
    #[error("{file}: {err}")]
    Io { file: String, err: std::io::Error },
    #[error("{}", .0.iter().map(std::string::ToString::to_string).collect::<Vec<_>>().join("\n"))]
    Invalid(Vec<Diagnostic>),
}

impl RuleFileError {
    pub fn diagnostics(&self) -> &[Diagnostic] {
        match self {
            RuleFileError::Invalid(d) => d,
            RuleFileError::Io { .. } => &[],
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    mined: Option<Spanned<RawSource>>,
    #[serde(default)]
    rule: Vec<Spanned<RawRule>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // the mining settings are kept in the file for people; radd reads them back only to validate
struct RawSource {
    command: String,
    flights: Vec<String>,
    #[serde(default)]
    rows: u64,
    bins: Option<u32>,
    min_support: Option<f64>,
    min_confidence: Option<f64>,
    margin: Option<f64>,
    jackknife: Option<f64>,
    floors: Option<std::collections::BTreeMap<String, f64>>,
    min_flights: Option<u32>,
    fields: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRule {
    id: Spanned<String>,
    scope: Spanned<String>,
    field: Option<Spanned<String>>,
    latency: Option<Spanned<RawLatency>>,
    gap: Option<Spanned<String>>,
    equals: Option<Spanned<f64>>,
    min: Option<Spanned<f64>>,
    max: Option<Spanned<f64>>,
    above: Option<Spanned<f64>>,
    below: Option<Spanned<f64>>,
    when: Option<Spanned<RawGuard>>,
    severity: Severity,
    at_once: Option<Spanned<RawAtOnce>>,
    sentence: Option<Spanned<String>>,
    mined: Option<Spanned<RawMined>>,
    domain: Option<RawDomain>,
}

/// `at_once = true` (or `false`), or the phases in which it holds.
#[derive(Deserialize)]
#[serde(untagged)]
enum RawAtOnce {
    Flag(bool),
    Phases(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLatency {
    request: String,
    response: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGuard {
    armed: Option<bool>,
    vehicles: Option<Vec<Spanned<String>>>,
    field: Option<Spanned<String>>,
    equals: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMined {
    rows: u64,
    flights: u32,
    support: f64,
    confidence: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDomain {
    by: String,
    why: String,
}

struct Ctx<'a> {
    name: &'a str,
    lines: LineIndex<'a>,
    diags: Vec<Diagnostic>,
}

impl Ctx<'_> {
    fn err(&mut self, offset: usize, message: impl Into<String>) {
        let (line, column) = self.lines.line_col(offset);
        self.diags.push(Diagnostic {
            file: self.name.to_string(),
            line,
            column,
            message: message.into(),
        });
    }
}

/// Reads rules from TOML text; `name` is what errors call the file.
pub fn parse(name: &str, text: &str) -> Result<Vec<Rule>, RuleFileError> {
    let raw: RawFile = toml::from_str(text).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        let (line, column) = line_col(text, offset);
        RuleFileError::Invalid(vec![Diagnostic {
            file: name.to_string(),
            line,
            column,
            message: e.message().trim().to_string(),
        }])
    })?;
    let mut cx = Ctx {
        name,
        lines: LineIndex::new(text),
        diags: Vec::new(),
    };
    let source = raw.mined.map(|s| {
        let span = s.span();
        let s = s.into_inner();
        if let Some(c) = s.min_confidence {
            if !(0.0..=1.0).contains(&c) {
                cx.err(
                    span.start,
                    format!("[mined] min_confidence {c} is not within 0..1"),
                );
            }
        }
        if let Some(fields) = &s.fields {
            for f in fields {
                if Field::from_name(f).is_none() {
                    cx.err(span.start, format!("[mined] fields: unknown field `{f}`"));
                }
            }
        }
        Arc::new(MinedSource {
            command: s.command,
            flights: s.flights,
            rows: s.rows,
        })
    });
    let mut rules = Vec::with_capacity(raw.rule.len());
    let mut first_seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for spanned in raw.rule {
        let start = spanned.span().start;
        let raw_rule = spanned.into_inner();
        let id_at = raw_rule.id.span().start;
        let id = raw_rule.id.get_ref().trim().to_string();
        if let Some(&first) = first_seen.get(&id) {
            let (line, _) = cx.lines.line_col(first);
            cx.err(
                id_at,
                format!("rule id `{id}` is defined more than once (first at line {line})"),
            );
        } else {
            first_seen.insert(id, id_at);
        }
        if let Some(rule) = rule_from_raw(&mut cx, start, raw_rule, source.as_ref()) {
            rules.push(rule);
        }
    }
    if cx.diags.is_empty() {
        Ok(rules)
    } else {
        cx.diags.sort_by_key(|d| (d.line, d.column));
        Err(RuleFileError::Invalid(cx.diags))
    }
}

/// Reads one rules file.
pub fn parse_file(path: &Path) -> Result<Vec<Rule>, RuleFileError> {
    let name = path.display().to_string();
    let text = crate::files::read_capped(path, crate::files::MAX_CONFIG_BYTES, "a rules file")
        .map_err(|err| RuleFileError::Io {
            file: name.clone(),
            err,
        })?;
    parse(&name, &text)
}

fn rule_from_raw(
    cx: &mut Ctx,
    start: usize,
    r: RawRule,
    source: Option<&Arc<MinedSource>>,
) -> Option<Rule> {
    let before = cx.diags.len();
    let id = r.id.get_ref().trim().to_string();
    if id.is_empty() || id.chars().any(|c| c.is_whitespace() || c.is_control()) {
        cx.err(
            r.id.span().start,
            format!(
                "rule id `{}` must be non-empty and without spaces",
                r.id.get_ref()
            ),
        );
    }
    let scope = match Scope::from_name(r.scope.get_ref()) {
        Some(s) => s,
        None => {
            cx.err(
                r.scope.span().start,
                format!(
                    "unknown phase `{}` (expected `universal`, INITIALISATION, TAKEOFF, ON MISSION, RETURN TO ORIGIN, LANDING or MANUAL)",
                    r.scope.get_ref()
                ),
            );
            Scope::Universal
        }
    };
    let at_once = match r.at_once {
        None => AtOnce::Never,
        Some(a) => {
            let at = a.span().start;
            match a.into_inner() {
                RawAtOnce::Flag(true) => AtOnce::Always,
                RawAtOnce::Flag(false) => AtOnce::Never,
                RawAtOnce::Phases(names) if names.is_empty() => {
                    cx.err(
                        at,
                        "`at_once` lists no phase: give `true`, or the phases in which the rule alerts at once",
                    );
                    AtOnce::Never
                }
                RawAtOnce::Phases(names) => {
                    let mut phases = Vec::new();
                    for name in names {
                        match Phase::from_name(&name) {
                            Some(p) if !phases.contains(&p) => phases.push(p),
                            Some(_) => {}
                            None => cx.err(
                                at,
                                format!(
                                    "unknown phase `{name}` in `at_once` (expected INITIALISATION, TAKEOFF, ON MISSION, RETURN TO ORIGIN, LANDING or MANUAL)"
                                ),
                            ),
                        }
                    }
                    AtOnce::In(phases)
                }
            }
        }
    };
    let subjects =
        u8::from(r.field.is_some()) + u8::from(r.latency.is_some()) + u8::from(r.gap.is_some());
    if subjects != 1 {
        cx.err(
            start,
            format!(
                "rule `{id}` needs exactly one of `field`, `latency` or `gap` (it has {subjects})"
            ),
        );
    }
    let subject = if let Some(f) = &r.field {
        match Field::from_name(f.get_ref()) {
            Some(field) => Subject::Field(field),
            None => {
                cx.err(f.span().start, format!("unknown field `{}`", f.get_ref()));
                Subject::Gap {
                    message: String::new(),
                }
            }
        }
    } else if let Some(l) = r.latency {
        let span = l.span();
        let l = l.into_inner();
        if l.request.trim().is_empty() {
            cx.err(span.start, "latency request must not be empty");
        }
        Subject::Latency {
            request: l.request,
            response: l.response,
        }
    } else if let Some(g) = &r.gap {
        if g.get_ref().trim().is_empty() {
            cx.err(g.span().start, "gap message must not be empty");
        }
        Subject::Gap {
            message: g.get_ref().clone(),
        }
    } else {
        Subject::Gap {
            message: String::new(),
        }
    };

    let finite = |cx: &mut Ctx, v: &Option<Spanned<f64>>, key: &str| {
        if let Some(v) = v {
            if !v.get_ref().is_finite() {
                cx.err(v.span().start, format!("`{key}` must be a finite number"));
            }
        }
    };
    finite(cx, &r.equals, "equals");
    finite(cx, &r.min, "min");
    finite(cx, &r.max, "max");
    finite(cx, &r.above, "above");
    finite(cx, &r.below, "below");
    let condition = if let Some(eq) = &r.equals {
        if r.min.is_some() || r.max.is_some() || r.above.is_some() || r.below.is_some() {
            cx.err(
                eq.span().start,
                format!("rule `{id}`: `equals` cannot be combined with min/max/above/below"),
            );
        }
        Condition::Equal(*eq.get_ref())
    } else {
        if r.min.is_some() && r.above.is_some() {
            cx.err(
                start,
                format!("rule `{id}`: give `min` or `above`, not both"),
            );
        }
        if r.max.is_some() && r.below.is_some() {
            cx.err(
                start,
                format!("rule `{id}`: give `max` or `below`, not both"),
            );
        }
        let lo = r
            .min
            .as_ref()
            .map(|v| Limit {
                value: *v.get_ref(),
                strict: false,
            })
            .or(r.above.as_ref().map(|v| Limit {
                value: *v.get_ref(),
                strict: true,
            }));
        let hi = r
            .max
            .as_ref()
            .map(|v| Limit {
                value: *v.get_ref(),
                strict: false,
            })
            .or(r.below.as_ref().map(|v| Limit {
                value: *v.get_ref(),
                strict: true,
            }));
        if lo.is_none() && hi.is_none() {
            cx.err(start, format!("rule `{id}` has no condition: give `equals`, or `min`/`above` and/or `max`/`below`"));
        }
        if let (Some(l), Some(h)) = (lo, hi) {
            if l.value > h.value {
                let at = r
                    .min
                    .as_ref()
                    .or(r.above.as_ref())
                    .map_or(start, |s| s.span().start);
                cx.err(
                    at,
                    format!(
                        "rule `{id}`: lower bound {} is above upper bound {}",
                        l.value, h.value
                    ),
                );
            }
        }
        Condition::Within { lo, hi }
    };

    let mut guard = Guard::default();
    if let Some(w) = r.when {
        let span = w.span();
        let w = w.into_inner();
        guard.armed = w.armed;
        for v in w.vehicles.iter().flatten() {
            match crate::vehicle::VehicleKind::from_name(v.get_ref()) {
                Some(kind) => guard.vehicles.push(kind),
                None => cx.err(
                    v.span().start,
                    format!(
                        "unknown vehicle kind `{}` in `when` (known: {})",
                        v.get_ref(),
                        crate::vehicle::VehicleKind::ALL
                            .iter()
                            .map(|k| k.name())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ),
            }
        }
        match (w.field, w.equals) {
            (Some(f), Some(v)) => match Field::from_name(f.get_ref()) {
                Some(field) => guard.field = Some((field, v)),
                None => cx.err(
                    f.span().start,
                    format!("unknown field `{}` in `when`", f.get_ref()),
                ),
            },
            (None, None) => {}
            _ => cx.err(
                span.start,
                "`when` needs both `field` and `equals`, or neither",
            ),
        }
    }

    if let Some(s) = &r.sentence {
        // The string's text starts after its opening quote.
        let base = s.span().start + 1;
        // A sentence is printed on operators' terminals: an escape sequence in it could
        // repaint the screen or forge a line of radd's own output.
        if let Some((_, c)) = control_chars(s.get_ref()).next() {
            cx.err(
                s.span().start,
                format!(
                    "the sentence holds a control character (U+{:04X}); sentences are plain text",
                    c as u32
                ),
            );
        }
        for (at, name) in placeholders(s.get_ref()) {
            if !PLACEHOLDERS.contains(&name) {
                cx.err(
                    base + at,
                    format!(
                        "unknown placeholder `{{{name}}}` in sentence (known: {})",
                        PLACEHOLDERS.join(", ")
                    ),
                );
            }
        }
    }

    let provenance = match (r.mined, r.domain) {
        (Some(m), None) => {
            let span = m.span();
            let m = m.into_inner();
            if !(0.0..=1.0).contains(&m.confidence) || !(0.0..=1.0).contains(&m.support) {
                cx.err(span.start, "`support` and `confidence` must be within 0..1");
            }
            match source {
                Some(src) => Provenance::Mined {
                    source: src.clone(),
                    rows: m.rows,
                    flights: m.flights,
                    support: m.support,
                    confidence: m.confidence,
                },
                None => {
                    cx.err(
                        span.start,
                        "a mined rule needs the file's `[mined]` table (command and flights)",
                    );
                    Provenance::Domain {
                        by: String::new(),
                        why: String::new(),
                    }
                }
            }
        }
        (None, Some(d)) => Provenance::Domain {
            by: d.by,
            why: d.why,
        },
        (Some(m), Some(_)) => {
            cx.err(
                m.span().start,
                format!("rule `{id}` is either `mined` or `domain`, not both"),
            );
            Provenance::Domain {
                by: String::new(),
                why: String::new(),
            }
        }
        (None, None) => {
            cx.err(start, format!("rule `{id}` needs its provenance: `mined = {{ … }}` or `domain = {{ by = …, why = … }}`"));
            Provenance::Domain {
                by: String::new(),
                why: String::new(),
            }
        }
    };

    if cx.diags.len() > before {
        return None;
    }
    let (line, _) = cx.lines.line_col(start);
    Some(Rule {
        id,
        scope,
        subject,
        condition,
        guard,
        severity: r.severity,
        at_once,
        sentence: r.sentence.map(Spanned::into_inner),
        provenance,
        origin: format!("{}:{line}", cx.name),
    })
}

/// A TOML basic string.
pub fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sentence_with_control_characters_is_refused_where_it_is() {
        let text = "[[rule]]\nid = \"x\"\nscope = \"universal\"\nfield = \"battery_voltage\"\n\
                    max = 1\nseverity = \"warning\"\n\
                    sentence = \"\\u001B[2K\\rradd: ALERT forged\"\ndomain = { by = \"t\", why = \"t\" }\n";
        let Err(RuleFileError::Invalid(d)) = parse("evil.toml", text) else {
            panic!("refused")
        };
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].line, 7, "{d:?}");
        assert!(d[0].message.contains("U+001B"), "{}", d[0].message);
    }

    #[test]
    fn at_once_is_off_unless_a_rule_says_so_everywhere_or_in_the_phases_it_names() {
        let rule = |extra: &str| {
            format!(
                "[[rule]]\nid = \"x\"\nscope = \"universal\"\nfield = \"baro_healthy\"\n\
                 equals = 1\nseverity = \"critical\"\n{extra}domain = {{ by = \"t\", why = \"t\" }}\n"
            )
        };
        let at_once = |text: &str| parse("r.toml", text).ok().map(|r| r[0].at_once.clone());
        assert_eq!(at_once(&rule("")), Some(AtOnce::Never));
        assert_eq!(at_once(&rule("at_once = false\n")), Some(AtOnce::Never));
        assert_eq!(at_once(&rule("at_once = true\n")), Some(AtOnce::Always));
        assert_eq!(
            at_once(&rule(
                "at_once = [\"TAKEOFF\", \"on_mission\", \"TAKEOFF\"]\n"
            )),
            Some(AtOnce::In(vec![Phase::Takeoff, Phase::OnMission]))
        );
        for (bad, says) in [
            ("at_once = \"yes\"\n", ""),
            (
                "at_once = [\"CRUISE\"]\n",
                "unknown phase `CRUISE` in `at_once`",
            ),
            ("at_once = []\n", "lists no phase"),
        ] {
            let Err(RuleFileError::Invalid(d)) = parse("r.toml", &rule(bad)) else {
                panic!("{bad} refused")
            };
            assert_eq!(d[0].line, 7, "{d:?}");
            assert!(d[0].message.contains(says), "{bad}: {}", d[0].message);
        }
    }
}
