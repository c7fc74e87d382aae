//! `radd report`'s file: one self-contained HTML page (no script, no network) with the
//! flight's summary, a section per alert with SVG plots of the signals behind it and the
//! autopilot's messages of its time, and a whole-flight overview.
//!
//! Every string from the log or the rules is sanitised and escaped here; the SVG plots
//! escape their own text (`super::svg`).

use radd_core::judge::ensemble::Model;
use radd_core::judge::matrix::Judged;
use radd_core::judge::signals::{self, Group, Pick, PlotId, Signals, Why};
use radd_core::judge::window::Alert;
use radd_core::telemetry::TextEvent;
use radd_core::text::sanitize;
use radd_tui::format::fmt_t;

use super::svg::plot_svg;

/// Seconds of flight shown before an alert's onset and after its end.
pub const ALERT_MARGIN_S: f64 = 30.0;
/// Plots an alert's section shows at most: its rules' and votes' first.
pub const PLOTS_PER_ALERT: usize = 4;
const PLOT_SIZE: (u32, u32) = (900, 300);

/// What the report is about.
pub struct Report<'a> {
    /// The log, as the stream names it.
    pub source: &'a str,
    /// The vehicle as the log described it.
    pub vehicle: Option<String>,
    pub rows: &'a [Judged],
    /// Every alert, in onset order.
    pub alerts: &'a [Alert],
    /// The ensemble's model, when one voted: it says which features a vote stood out on.
    pub model: Option<&'a Model>,
}

/// Text for HTML: control characters stripped, markup characters escaped.
pub fn escape(raw: &str) -> String {
    let mut out = String::with_capacity(raw.len());
    for c in sanitize(raw).chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// MAVLink's names of a text's severity.
fn text_severity(s: u8) -> &'static str {
    match s {
        0 => "EMERGENCY",
        1 => "ALERT",
        2 => "CRITICAL",
        3 => "ERROR",
        4 => "WARNING",
        5 => "NOTICE",
        6 => "INFO",
        _ => "DEBUG",
    }
}

/// Rows of `rows` from time `from` to `to`, as indices.
fn index_range(rows: &[Judged], from: f64, to: f64) -> std::ops::Range<usize> {
    rows.partition_point(|j| j.row.t < from)..rows.partition_point(|j| j.row.t <= to)
}

/// An alert's time span: from its onset to its end, or to the last row while open.
fn alert_span(a: &Alert, last_t: f64) -> (f64, f64) {
    (a.onset, a.end.unwrap_or(last_t).max(a.onset))
}

/// The plots an alert's section shows: those its rules and votes picked, else (an alert
/// no rule names, such as a silence) the vehicle's attitude and altitude.
pub fn alert_picks(rows: &[Judged], alert: &Alert, model: Option<&Model>) -> Vec<Pick> {
    let last_t = rows.last().map_or(alert.onset, |j| j.row.t);
    let (a, b) = alert_span(alert, last_t);
    let all = signals::for_span(rows, index_range(rows, a, b), model);
    let named: Vec<Pick> = all
        .iter()
        .filter(|p| p.why != Why::Context)
        .cloned()
        .collect();
    if named.is_empty() {
        all.into_iter()
            .filter(|p| matches!(p.id, PlotId::Group(Group::Attitude | Group::Altitude)))
            .collect()
    } else {
        named
    }
}

/// The signals of an alert's section: its plots over the alert and a margin either side,
/// within the flight (an alert at the log's end is not drawn against empty time).
pub fn alert_signals(
    rows: &[Judged],
    alerts: &[Alert],
    alert: &Alert,
    model: Option<&Model>,
) -> Signals {
    let first_t = rows.first().map_or(alert.onset, |j| j.row.t);
    let last_t = rows.last().map_or(alert.onset, |j| j.row.t);
    let (a, b) = alert_span(alert, last_t);
    let span = (
        (a - ALERT_MARGIN_S).max(first_t),
        (b + ALERT_MARGIN_S).min(last_t),
    );
    let mut picks = alert_picks(rows, alert, model);
    picks.truncate(PLOTS_PER_ALERT);
    signals::between(
        rows,
        index_range(rows, span.0, span.1),
        a,
        span,
        &picks,
        alerts.iter().map(|x| alert_span(x, last_t)),
    )
}

/// The whole flight: altitude (else attitude) with every phase and alert.
pub fn overview_signals(rows: &[Judged], alerts: &[Alert]) -> Signals {
    let (first, last) = match (rows.first(), rows.last()) {
        (Some(f), Some(l)) => (f.row.t, l.row.t),
        _ => (0.0, 0.0),
    };
    let picks = [Group::Altitude, Group::Attitude].map(|g| Pick {
        id: PlotId::Group(g),
        why: Why::Context,
        bounds: Vec::new(),
    });
    let mut s = signals::between(
        rows,
        0..rows.len(),
        first,
        (first, last.max(first + 1.0)),
        &picks,
        alerts.iter().map(|a| alert_span(a, last)),
    );
    s.plots.truncate(1);
    s
}

const STYLE: &str = "body{font-family:sans-serif;max-width:960px;margin:1em auto;padding:0 1em;color:#222}\
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em}\
table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.2em .5em;text-align:left}\
.critical{color:#b00}.warning{color:#a60}.info{color:#06a}figure{margin:1em 0}\
figcaption{font-size:.9em;color:#555}svg{max-width:100%;height:auto}";

/// The whole report as HTML text.
pub fn render(r: &Report<'_>) -> String {
    let mut h = String::new();
    let title = format!("radd report: {}", r.source);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!("<title>{}</title>\n", escape(&title)));
    h.push_str(&format!("<style>{STYLE}</style>\n</head>\n<body>\n"));
    h.push_str(&format!("<h1>{}</h1>\n", escape(&title)));
    summary_section(&mut h, r);
    let last_t = r.rows.last().map_or(0.0, |j| j.row.t);
    let overview = overview_signals(r.rows, r.alerts);
    h.push_str("<section id=\"overview\">\n<h2>The whole flight</h2>\n");
    figures(&mut h, &overview);
    h.push_str("</section>\n");
    for (k, a) in r.alerts.iter().enumerate() {
        let (from, to) = alert_span(a, last_t);
        h.push_str(&format!(
            "<section class=\"alert\" id=\"alert-{n}\" data-onset=\"{from}\" data-end=\"{to}\">\n<h2>Alert {n}: {} to {}{}, <span class=\"{sev}\">{sev}</span></h2>\n",
            fmt_t(from),
            fmt_t(to),
            if a.end.is_none() { " (still open at the end)" } else { "" },
            n = k + 1,
            sev = a.severity.name(),
        ));
        h.push_str(&format!("<p>{}</p>\n", escape(&a.headline())));
        h.push_str(&format!(
            "<p>{}, raised at {}, phases {}; reasons: {}</p>\n",
            radd_core::text::count(a.rows as u64, "row", "rows"),
            fmt_t(a.start),
            escape(
                &a.phases
                    .iter()
                    .map(|p| p.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            escape(
                &a.reasons
                    .iter()
                    .map(|(r, n)| format!("{r} ({n})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
        let s = alert_signals(r.rows, r.alerts, a, r.model);
        figures(&mut h, &s);
        texts(&mut h, &s.texts);
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

fn summary_section(h: &mut String, r: &Report<'_>) {
    let (first, last) = match (r.rows.first(), r.rows.last()) {
        (Some(f), Some(l)) => (f.row.t, l.row.t),
        _ => (0.0, 0.0),
    };
    let anomalous = r.rows.iter().filter(|j| j.decision.anomalous()).count();
    h.push_str("<section id=\"summary\">\n<h2>The flight</h2>\n<table>\n");
    let mut line = |k: &str, v: &str| h.push_str(&format!("<tr><th>{k}</th><td>{v}</td></tr>\n"));
    line("log", &escape(r.source));
    line(
        "vehicle",
        &escape(r.vehicle.as_deref().unwrap_or("not described by the log")),
    );
    line(
        "duration",
        &format!(
            "{} ({} to {})",
            fmt_t(last - first),
            fmt_t(first),
            fmt_t(last)
        ),
    );
    line(
        "rows",
        &format!("{} judged, {anomalous} anomalous", r.rows.len()),
    );
    line(
        "ensemble",
        if r.model.is_some() {
            "a model voted"
        } else {
            "none: the rules alone judged"
        },
    );
    line("alerts", &r.alerts.len().to_string());
    h.push_str(
        "</table>\n<h3>Phases</h3>\n<table>\n<tr><th>phase</th><th>from</th><th>to</th></tr>\n",
    );
    let all = signals::between(r.rows, 0..r.rows.len(), first, (first, last), &[], []);
    for p in &all.phases {
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            p.phase.name(),
            fmt_t(p.from),
            fmt_t(p.to)
        ));
    }
    h.push_str("</table>\n<h3>Alerts</h3>\n");
    if r.alerts.is_empty() {
        h.push_str("<p>No alert was raised.</p>\n");
    } else {
        h.push_str("<ol>\n");
        for (k, a) in r.alerts.iter().enumerate() {
            h.push_str(&format!(
                "<li><a href=\"#alert-{}\">{}</a> <span class=\"{sev}\">{sev}</span>: {}</li>\n",
                k + 1,
                fmt_t(a.onset),
                escape(&a.headline()),
                sev = a.severity.name(),
            ));
        }
        h.push_str("</ol>\n");
    }
    h.push_str("</section>\n");
}

fn figures(h: &mut String, s: &Signals) {
    for p in &s.plots {
        let Some(svg) = plot_svg(s, p, PLOT_SIZE.0, PLOT_SIZE.1) else {
            continue;
        };
        let names: Vec<&str> = p.series.iter().map(|x| x.signal.name()).collect();
        h.push_str(&format!(
            "<figure class=\"plot\" data-plot=\"{}\" data-series=\"{}\">\n{svg}<figcaption>{}</figcaption>\n</figure>\n",
            p.id.name(),
            names.join(" "),
            escape(&caption(p)),
        ));
    }
}

fn caption(p: &signals::Plot) -> String {
    let why = match p.why {
        Why::Rule => "a broken rule's signals",
        Why::Vote => "what the ensemble's vote stood out on",
        Why::Context => "for context",
    };
    let mut s = format!("{}: {why}", p.title);
    for b in &p.bounds {
        s.push_str(&format!(
            "; bound of {} on {}: {:.2} {}",
            b.rule,
            b.signal.name(),
            b.value,
            p.unit
        ));
    }
    s.push_str("; shaded: alerts; bands at the top: phases");
    s
}

fn texts(h: &mut String, texts: &[TextEvent]) {
    h.push_str("<h3>The autopilot's messages of that time</h3>\n");
    if texts.is_empty() {
        h.push_str("<p>None.</p>\n");
        return;
    }
    h.push_str("<ul class=\"texts\">\n");
    for e in texts {
        h.push_str(&format!(
            "<li>{} {}: {}</li>\n",
            fmt_t(e.t),
            text_severity(e.severity),
            escape(&e.text)
        ));
    }
    h.push_str("</ul>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markup_and_control_characters_do_not_reach_the_page() {
        assert_eq!(
            escape("<script>\u{1b}[2J&\"x'</script>"),
            "&lt;script&gt;[2J&amp;&quot;x&#39;&lt;/script&gt;"
        );
    }
}
