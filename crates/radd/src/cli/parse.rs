//! Values clap parses with radd's own rules: rates and link give-up times.

use radd_core::judge::severity::Severity;
use std::time::Duration;

/// Rows per second: above 0, at most 1000.
///
/// # Errors
/// Not a number, or out of range.
pub fn rate(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && v > 0.0 && v <= 1000.0 {
        Ok(v)
    } else {
        Err("the rate must be above 0 and at most 1000 rows per second".into())
    }
}

/// `--min-severity`: info, warning or critical.
///
/// # Errors
/// Another word.
pub fn severity(s: &str) -> Result<Severity, String> {
    Severity::from_name(s).ok_or_else(|| format!("`{s}` is not info, warning or critical"))
}

/// How long a live link may be down before radd gives up; `None` = never.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReconnectFor(pub Option<Duration>);

/// Seconds, or `forever`.
///
/// # Errors
/// Not a number of seconds from 0 to 1000000, nor `forever`.
pub fn reconnect_for(s: &str) -> Result<ReconnectFor, String> {
    if s == "forever" {
        return Ok(ReconnectFor(None));
    }
    let v: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds (or `forever`)"))?;
    if v.is_finite() && (0.0..=1e6).contains(&v) {
        Ok(ReconnectFor(Some(Duration::from_secs_f64(v))))
    } else {
        Err("give 0 to 1000000 seconds, or `forever`".into())
    }
}

/// Seconds of silence: 0 (off) to 3600.
///
/// # Errors
/// Not a number, or out of range.
pub fn silence(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if v.is_finite() && (0.0..=3600.0).contains(&v) {
        Ok(v)
    } else {
        Err("give 0 (off) to 3600 seconds".into())
    }
}
