//! The full-screen views over the table: the selected row described in full, the input's
//! problems, and the frame every overlay is drawn in.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Widget};

use radd_core::judge::engine::NO_ENSEMBLE;
use radd_core::judge::matrix::Cell;
use radd_core::judge::summary::Evidence;
use radd_core::text::sanitize;

use super::details::{row_head, severity_name, wrap};
use crate::app::App;
use crate::format::{fmt_t, most_unusual, short};
use crate::theme::Theme;

/// How far either side of the row the describe view looks for autopilot messages.
const MESSAGES_AROUND_S: f64 = 10.0;
/// Rows looked at either side for them, whatever the rate: bounds the work of a frame.
const MESSAGES_SCAN_ROWS: u64 = 2_000;

/// Where an overlay's text goes, inside its border, above its footer line.
pub(super) fn text_area(r: Rect) -> Rect {
    let inner = Block::default().borders(Borders::ALL).inner(r);
    Rect {
        height: inner.height.saturating_sub(1),
        ..inner
    }
}

/// An overlay: a border titled `title`, `lines` from the app's scroll offset, and a footer
/// saying where in them the view is and how to close it.
pub(super) fn draw_overlay(
    buf: &mut Buffer,
    r: Rect,
    title: &str,
    lines: Vec<Line<'static>>,
    app: &App,
    theme: &Theme,
) {
    Clear.render(r, buf);
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.base().fg(theme.ui.accent))
        .title(Span::styled(
            format!(" {title} "),
            theme.base().add_modifier(Modifier::BOLD),
        ))
        .style(theme.base());
    let inner = block.inner(r);
    block.render(r, buf);
    let text = text_area(r);
    let h = text.height as usize;
    let total = lines.len();
    let from = app.overlay_scroll().min(total.saturating_sub(h));
    let shown: Vec<Line> = lines.into_iter().skip(from).take(h).collect();
    Paragraph::new(shown).style(theme.base()).render(text, buf);
    let footer = if total > h {
        format!(
            " lines {}–{} of {total} · j/k PgDn/PgUp scroll · q or Esc closes",
            from + 1,
            (from + h).min(total)
        )
    } else {
        " q or Esc closes".to_string()
    };
    let y = inner.bottom().saturating_sub(1);
    if inner.height > 0 {
        super::paint::put(buf, inner.x, y, &footer, inner.width, theme.dim());
    }
}

/// The unit of a rule's subject, when it is a row field that has one.
/// The selected row in full: every broken rule with its sentence, value, bound and unit;
/// every vote; the alert it belongs to; the autopilot's messages around it.
pub(super) fn describe_lines(app: &App, theme: &Theme, width: u16) -> Vec<Line<'static>> {
    let Some(j) = app.selected_row() else {
        return vec![Line::raw("no row")];
    };
    let d = &j.decision;
    let base = theme.base();
    let dim = theme.dim();
    let bold = base.add_modifier(Modifier::BOLD);
    let heading = |s: String| Line::styled(s, bold.add_modifier(Modifier::UNDERLINED));
    let text_width = width.saturating_sub(6) as usize;
    let mut out: Vec<Line<'static>> = Vec::new();

    let [phase, mode, outcome] = row_head(j, theme);
    out.push(Line::from(vec![
        Span::styled(format!("row {} ", fmt_t(j.row.t)), bold),
        phase,
        mode,
        Span::styled(" ", base),
        outcome,
    ]));
    out.push(Line::styled(
        format!(
            "{} rules checked, {} not checked (a field they need is missing)",
            d.rules_checked, d.rules_not_checked
        ),
        dim,
    ));
    if j.row.gap_before {
        out.push(Line::styled(
            "data was lost before this row (a gap)",
            theme.alert(),
        ));
    }

    out.push(Line::raw(""));
    if d.violations.is_empty() {
        out.push(heading("broken rules: none".into()));
    } else {
        out.push(heading(format!("broken rules ({})", d.violations.len())));
        for v in &d.violations {
            let e = Evidence::of(v);
            out.push(Line::from(vec![
                Span::styled(format!("  {}", sanitize(&v.rule)), bold),
                Span::styled(
                    format!("  {}", v.severity.name()),
                    theme.outcome(Cell::RuleBroken),
                ),
            ]));
            out.push(Line::styled(
                format!(
                    "    {} {}, bound {}, off by {}",
                    sanitize(&v.subject),
                    e.value,
                    e.bound,
                    e.distance
                ),
                base,
            ));
            for part in wrap(&sanitize(&v.text), text_width) {
                out.push(Line::styled(format!("    {part}"), dim));
            }
        }
    }

    out.push(Line::raw(""));
    match &d.not_scored {
        Some(why) if why == NO_ENSEMBLE => {
            out.push(heading("model votes: none".into()));
            out.push(Line::styled(format!("  {NO_ENSEMBLE}"), dim));
        }
        Some(why) => {
            out.push(heading("model votes: not scored".into()));
            out.push(Line::styled(format!("  {}", sanitize(why)), dim));
        }
        None if d.votes.is_empty() => out.push(heading("model votes: none".into())),
        None => {
            let yes = d.votes.iter().filter(|v| v.anomalous).count();
            out.push(heading(format!(
                "model votes: {yes} of {} say anomaly{}",
                d.votes.len(),
                if d.ensemble_anomalous {
                    ": ensemble ANOMALY"
                } else {
                    ": ensemble normal"
                }
            )));
            for v in &d.votes {
                out.push(Line::from(vec![
                    Span::styled(format!("  {:<8}", sanitize(&v.model)), bold),
                    Span::styled(
                        format!(
                            " score {:>9}  threshold {:>9}  ",
                            short(v.score),
                            short(v.threshold)
                        ),
                        base,
                    ),
                    if v.anomalous {
                        Span::styled("ANOMALY", theme.outcome(Cell::EnsembleAnomaly))
                    } else {
                        Span::styled("normal", dim)
                    },
                ]));
            }
            if let Some(m) = d.most_unusual {
                out.push(Line::from(vec![
                    Span::styled("  most unusual ", dim),
                    Span::styled(most_unusual(m), base),
                ]));
            }
        }
    }

    out.push(Line::raw(""));
    match app.alert_at(app.selected()) {
        None => out.push(heading("alert: none at this row".into())),
        Some(k) => {
            let a = &app.alerts()[k].alert;
            out.push(heading(format!(
                "alert {} of {} ({}, {})",
                k + 1,
                app.alerts().len(),
                a.kind.name(),
                a.severity.name()
            )));
            let phases: Vec<&str> = a.phases.iter().map(|p| p.name()).collect();
            out.push(Line::styled(
                format!(
                    "  onset {}, raised {}, {} · {} rows · {}",
                    fmt_t(a.onset),
                    fmt_t(a.start),
                    a.end
                        .map_or("still open".into(), |e| format!("cleared {}", fmt_t(e))),
                    a.rows,
                    phases.join(", ")
                ),
                base,
            ));
            let mut reasons: Vec<(&String, &usize)> = a.reasons.iter().collect();
            reasons.sort_by(|x, y| y.1.cmp(x.1).then(x.0.cmp(y.0)));
            if !reasons.is_empty() {
                out.push(Line::styled("  reasons (rows flagged):", dim));
            }
            for (r, n) in reasons {
                out.push(Line::styled(format!("    {} ×{n}", sanitize(r)), base));
            }
        }
    }

    out.push(Line::raw(""));
    let t = j.row.t;
    out.push(heading(format!(
        "autopilot messages from {} to {}",
        fmt_t((t - MESSAGES_AROUND_S).max(0.0)),
        fmt_t(t + MESSAGES_AROUND_S)
    )));
    let sel = app.selected();
    let range = app.seq_range();
    let from = sel.saturating_sub(MESSAGES_SCAN_ROWS).max(range.start);
    let to = sel.saturating_add(MESSAGES_SCAN_ROWS).min(range.end);
    let mut any = false;
    for seq in from..to {
        let Some(r) = app.row(seq) else { continue };
        if (r.row.t - t).abs() > MESSAGES_AROUND_S {
            continue;
        }
        for e in &r.row.events {
            any = true;
            let here = if seq == sel { "▶" } else { " " };
            let style = if e.severity <= 4 { theme.alert() } else { base };
            out.push(Line::from(vec![
                Span::styled(format!(" {here}{:>8} ", fmt_t(e.t)), dim),
                Span::styled(format!("{:<6} ", severity_name(e.severity)), style),
                Span::styled(sanitize(&e.text), base),
            ]));
        }
    }
    if !any {
        out.push(Line::styled("  none", dim));
    }
    out
}

/// The input's problems, oldest first, with the vehicle time of the row they came after.
pub(super) fn problem_lines(app: &App, theme: &Theme, width: u16) -> Vec<Line<'static>> {
    let (count, _) = app.problems();
    let log = app.problem_log();
    let dim = theme.dim();
    let mut out = vec![Line::styled(
        format!(
            "{} · {}{}",
            radd_core::text::count(count, "problem", "problems"),
            radd_core::text::count(app.gaps(), "gap", "gaps"),
            if (log.len() as u64) < count + app.gaps() {
                format!(" · the last {} shown", log.len())
            } else {
                String::new()
            }
        ),
        theme.base().add_modifier(Modifier::BOLD),
    )];
    if log.is_empty() {
        out.push(Line::styled("none: the input read clean", dim));
    }
    let text_width = width.saturating_sub(20) as usize;
    for p in log {
        let when = p.after_t.map_or_else(|| "start".into(), fmt_t);
        let style = match p.kind {
            crate::app::ProblemKind::Input => theme.base(),
            _ => theme.alert(),
        };
        for (i, part) in wrap(&p.text, text_width).into_iter().enumerate() {
            out.push(if i == 0 {
                Line::from(vec![
                    Span::styled(format!("{when:>8}  "), dim),
                    Span::styled(format!("{:<8}", p.kind.name()), style),
                    Span::styled(part, theme.base()),
                ])
            } else {
                Line::styled(format!("{:18}{part}", ""), theme.base())
            });
        }
    }
    out
}
