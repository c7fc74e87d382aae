//! How serious a finding is: one scale for a rule's violations, an alert and what the
//! notifiers send (a STATUSTEXT's severity).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
/// Ordered: `Info < Warning < Critical`.
pub enum Severity {
    Info,
    Warning,
    Critical,
}

impl Severity {
    /// Parses `info`, `warning` or `critical`.
    pub fn from_name(s: &str) -> Option<Severity> {
        match s.trim().to_ascii_lowercase().as_str() {
            "info" => Some(Severity::Info),
            "warning" => Some(Severity::Warning),
            "critical" => Some(Severity::Critical),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Severity::Info => "info",
            Severity::Warning => "warning",
            Severity::Critical => "critical",
        }
    }
}
