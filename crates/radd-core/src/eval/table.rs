//! The eval report as plain-text tables.

use super::manifest::FlightKind;
use super::metrics::Report;

fn pct(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{:.1}", v * 100.0))
}

/// The report as plain-text tables: per flight (full method), overall, then the ablation.
pub fn render_table(r: &Report) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "window {} rows, threshold {:.2}, hysteresis {:.2}",
        r.window.length, r.window.threshold, r.window.hysteresis
    );
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{:<34} {:>5} {:>7} {:>7} {:>6} {:>6} {:>8} {:>9} {:>8}",
        "flight (full method)",
        "rows",
        "recall%",
        "prec%",
        "F1%",
        "FPR%",
        "flagged%",
        "FA/hour",
        "detect s"
    );
    for f in &r.flights {
        let Some((_, s)) = f.scores.first() else {
            continue;
        };
        let name = format!(
            "{}{}",
            f.file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            if f.kind == FlightKind::Normal && !f.held_out {
                " (train)"
            } else {
                ""
            }
        );
        let _ = writeln!(
            out,
            "{:<34} {:>5} {:>7} {:>7} {:>6} {:>6} {:>8} {:>9} {:>8}",
            name,
            s.rows,
            pct(s.recall()),
            pct(s.precision()),
            pct(s.f1()),
            pct(s.fpr()),
            pct(s.flagged_share()),
            s.false_alarms_per_hour()
                .map_or("-".into(), |v| format!("{v:.1}")),
            detect(&s.time_to_alert),
        );
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{:<34} {:>7} {:>7} {:>6} {:>6} {:>9} {:>10} {:>9} {:>9}",
        "variant (fault + held-out flights)",
        "recall%",
        "prec%",
        "F1%",
        "FPR%",
        "FA/hour",
        "alerted",
        "median s",
        "worst s"
    );
    for (name, s) in &r.overall {
        let alerted = s.time_to_alert.iter().filter(|t| t.is_some()).count();
        let _ = writeln!(
            out,
            "{:<34} {:>7} {:>7} {:>6} {:>6} {:>9} {:>10} {:>9} {:>9}",
            name,
            pct(s.recall()),
            pct(s.precision()),
            pct(s.f1()),
            pct(s.fpr()),
            s.false_alarms_per_hour()
                .map_or("-".into(), |v| format!("{v:.1}")),
            format!("{alerted}/{}", s.time_to_alert.len()),
            seconds(s.median_time_to_alert()),
            seconds(s.worst_time_to_alert()),
        );
    }
    if !r.frames.is_empty() {
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "{:<16} {:>9} {:>9} {:>8} {:>15} {:>10}  detect s",
            "frame", "normal h", "normal FA", "FA/hour", "FA on fault fl.", "alerted"
        );
        for f in &r.frames {
            let alerted = f.time_to_alert.iter().filter(|t| t.is_some()).count();
            let _ = writeln!(
                out,
                "{:<16} {:>9.2} {:>9} {:>8} {:>15} {:>10}  {}",
                f.frame,
                f.normal_hours,
                f.normal_false_alarms,
                f.false_alarms_per_hour()
                    .map_or("-".into(), |v| format!("{v:.1}")),
                f.fault_flight_false_alarms,
                format!("{alerted}/{}", f.time_to_alert.len()),
                detect(&f.time_to_alert),
            );
        }
    }
    out
}

fn seconds(t: Option<f64>) -> String {
    t.map_or("-".into(), |t| format!("{t:.1}"))
}

fn detect(times: &[Option<f64>]) -> String {
    if times.is_empty() {
        return "-".into();
    }
    times
        .iter()
        .map(|t| t.map_or("never".into(), |t| format!("{t:.1}")))
        .collect::<Vec<_>>()
        .join(",")
}
