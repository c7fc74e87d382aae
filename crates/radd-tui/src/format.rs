//! How the screen writes values, shared by the state (search matches what is shown) and
//! the drawing.

use radd_core::judge::matrix::{Cell, MostUnusual};
use radd_core::telemetry::Phase;

/// Vehicle time as `m:ss.s` (minutes keep counting past an hour).
pub fn fmt_t(t: f64) -> String {
    if !t.is_finite() || t < 0.0 {
        return "-".into();
    }
    let tenths = (t * 10.0).round() as u64;
    format!("{}:{:02}.{}", tenths / 600, (tenths / 10) % 60, tenths % 10)
}

/// Symbols that say the outcome without colour (NO_COLOR, colour-blind readers, tmux
/// captures).
pub fn symbol(c: Cell) -> char {
    match c {
        Cell::Normal => '·',
        Cell::RuleBroken => 'R',
        Cell::EnsembleAnomaly => 'E',
        Cell::Both => '!',
        Cell::NotJudged => '?',
    }
}

pub fn label(c: Cell) -> &'static str {
    match c {
        Cell::Normal => "normal",
        Cell::RuleBroken => "rule",
        Cell::EnsembleAnomaly => "ensemble",
        Cell::Both => "both",
        Cell::NotJudged => "unjudged",
    }
}

pub fn phase_short(p: Phase) -> &'static str {
    match p {
        Phase::Initialisation => "INIT",
        Phase::Takeoff => "TKOF",
        Phase::OnMission => "MISN",
        Phase::ReturnToOrigin => "RTL",
        Phase::Landing => "LAND",
        Phase::Manual => "MANL",
    }
}

pub fn phase_letter(p: Phase) -> char {
    match p {
        Phase::Initialisation => 'I',
        Phase::Takeoff => 'T',
        Phase::OnMission => 'M',
        Phase::ReturnToOrigin => 'R',
        Phase::Landing => 'L',
        Phase::Manual => 'U',
    }
}

pub fn num(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.prec$}"),
        _ => "-".into(),
    }
}

pub fn pad(text: &str, w: u16, right: bool) -> String {
    let w = w as usize;
    let n = text.chars().count();
    if n >= w {
        text.chars().take(w).collect()
    } else if right {
        format!("{}{}", " ".repeat(w - n), text)
    } else {
        format!("{}{}", text, " ".repeat(w - n))
    }
}

/// "motor trim shift +9.6σ": the feature the ensemble found farthest from its training
/// rows, in their standard deviations.
pub fn most_unusual(m: MostUnusual) -> String {
    format!("{} {:+.1}σ", m.feature.replace('_', " "), m.sigma)
}

/// A number in at most a few significant digits, whatever its magnitude.
pub fn short(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}
