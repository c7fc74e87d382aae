//! Rules: readable conditions on rows ("throttle 12 % below 31 % while ON MISSION"),
//! mined from normal flights ([`mine`]) or asserted by people (`rules/domain.toml`), and
//! checked row by row ([`RuleSet::check`]).

pub mod apriori;
pub mod check;
pub mod file;
pub mod mine;
pub mod model;

use std::path::PathBuf;

pub use check::{RowCheck, Violation};
pub use file::{Diagnostic, RuleFileError};
pub use model::{
    Condition, Direction, Guard, Limit, MinedSource, Provenance, Rule, Scope, Subject, fmt_value,
};

use crate::telemetry::Row;

/// The rules radd ships with, embedded so it works with no rules file: what holds on any
/// multirotor, and the domain rules.
pub const BUILTIN_MULTIROTOR: &str = include_str!("../../../rules/multirotor.toml");
pub const BUILTIN_DOMAIN: &str = include_str!("../../../rules/domain.toml");

/// Range rules mined from the simulated quads of fixtures/sitl: absolute values true of
/// that vehicle only, so not among the defaults (`--rules rules/copter.toml` or a profile).
pub const SITL_QUAD_COPTER: &str = include_str!("../../../rules/copter.toml");

/// Rules ready for checking.
#[derive(Debug, Clone)]
pub struct RuleSet {
    rules: Vec<Rule>,
    plan: check::Plan,
}

impl RuleSet {
    /// Builds a set from rules; ids must be unique (files guarantee it per file,
    /// [`RuleSet::load`] across files).
    pub fn new(rules: Vec<Rule>) -> RuleSet {
        let plan = check::compile(&rules);
        RuleSet { rules, plan }
    }

    /// Reads and validates every file; all problems of all files are reported together.
    pub fn load(paths: &[PathBuf]) -> Result<RuleSet, RuleFileError> {
        let mut rules = Vec::new();
        let mut diags = Vec::new();
        for p in paths {
            match file::parse_file(p) {
                Ok(r) => rules.extend(r),
                Err(RuleFileError::Invalid(d)) => diags.extend(d),
                Err(e) => return Err(e),
            }
        }
        let mut ids: Vec<(&str, &str)> = rules
            .iter()
            .map(|r| (r.id.as_str(), r.origin.as_str()))
            .collect();
        ids.sort_unstable();
        for w in ids.windows(2) {
            if w[0].0 == w[1].0 {
                let (file, line) = split_origin(w[1].1);
                diags.push(Diagnostic {
                    file,
                    line,
                    column: 1,
                    message: format!("rule id `{}` is also defined at {}", w[1].0, w[0].1),
                });
            }
        }
        if !diags.is_empty() {
            return Err(RuleFileError::Invalid(diags));
        }
        Ok(RuleSet::new(rules))
    }

    pub fn from_toml_str(name: &str, text: &str) -> Result<RuleSet, RuleFileError> {
        file::parse(name, text).map(RuleSet::new)
    }

    /// The defaults: `rules/multirotor.toml` (what holds on any multirotor) plus
    /// `rules/domain.toml`.
    ///
    /// # Panics
    /// Never for a build that passed its tests: both files are compiled in, and a test
    /// parses them.
    pub fn builtin() -> RuleSet {
        let mut rules = Vec::new();
        for (name, text) in [
            ("builtin:rules/multirotor.toml", BUILTIN_MULTIROTOR),
            ("builtin:rules/domain.toml", BUILTIN_DOMAIN),
        ] {
            // Both files are checked by the test suite; a broken embed is a build defect,
            // not bad input.
            match file::parse(name, text) {
                Ok(r) => rules.extend(r),
                #[allow(clippy::panic)]
                Err(e) => panic!("embedded rules are invalid: {e}"),
            }
        }
        RuleSet::new(rules)
    }

    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }

    /// The rules that hold for a kind of vehicle (`when.vehicles`); all of them while the
    /// kind is unknown.
    #[must_use]
    pub fn for_vehicle(&self, kind: crate::vehicle::VehicleKind) -> RuleSet {
        if kind == crate::vehicle::VehicleKind::Unknown {
            return self.clone();
        }
        RuleSet::new(
            self.rules
                .iter()
                .filter(|r| r.guard.vehicles.is_empty() || r.guard.vehicles.contains(&kind))
                .cloned()
                .collect(),
        )
    }

    pub fn len(&self) -> usize {
        self.rules.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// Checks one row against the rules of its phase and the universal ones.
    pub fn check(&self, row: &Row) -> RowCheck {
        check::check(&self.rules, &self.plan, row)
    }
}

fn split_origin(origin: &str) -> (String, usize) {
    match origin.rsplit_once(':') {
        Some((f, l)) => (f.to_string(), l.parse().unwrap_or(1)),
        None => (origin.to_string(), 1),
    }
}
