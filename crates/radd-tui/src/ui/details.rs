//! The details of the selected row: matrix cell, broken rules, votes, STATUSTEXT, alert.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Widget};

use radd_core::judge::engine::NO_ENSEMBLE;
use radd_core::judge::matrix::Cell;
use radd_core::text::sanitize;

use crate::app::App;
use crate::format::{fmt_t, short, symbol};
use crate::theme::Theme;

fn severity_name(s: u8) -> &'static str {
    match s {
        0 => "EMERG",
        1 => "ALERT",
        2 => "CRIT",
        3 => "ERROR",
        4 => "WARN",
        5 => "NOTICE",
        6 => "INFO",
        _ => "DEBUG",
    }
}

pub(super) fn draw_details(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme, wide: bool) {
    let Some(j) = app.selected_row() else {
        return;
    };
    let d = &j.decision;
    let title = format!(" row {} ", fmt_t(j.row.t));
    let block = Block::default()
        .borders(if wide {
            Borders::LEFT | Borders::TOP
        } else {
            Borders::TOP
        })
        .border_style(theme.dim())
        .title(Span::styled(
            title,
            theme.dim().add_modifier(Modifier::BOLD),
        ));
    let inner = block.inner(area);
    block.render(area, buf);
    let base = theme.base();
    let dim = theme.dim();
    let bold = base.add_modifier(Modifier::BOLD);
    let mut lines: Vec<Line> = Vec::new();

    // What the row is and where the matrix put it.
    let mut head = vec![
        Span::styled(format!(" {} ", j.row.phase.name()), theme.band(j.row.phase)),
        Span::styled(
            format!(
                " {}{} ",
                j.row.mode.as_deref().map_or_else(|| "-".into(), sanitize),
                match j.row.armed {
                    Some(true) => " armed",
                    Some(false) => " disarmed",
                    None => "",
                }
            ),
            base,
        ),
        Span::styled(
            format!("{} {}", symbol(d.cell), cell_sentence(d.cell)),
            theme.outcome(d.cell).add_modifier(Modifier::BOLD),
        ),
    ];
    if let Some(k) = app.alert_at(app.selected()) {
        head.push(Span::styled(format!("  ▲ alert {}", k + 1), theme.alert()));
    }
    lines.push(Line::from(head));
    let rule_side = if !d.violations.is_empty() {
        "BROKEN"
    } else if d.rules_checked > 0 {
        "kept"
    } else {
        "not checked"
    };
    let model_side = if d.not_scored.is_some() {
        "not scored"
    } else if d.ensemble_anomalous {
        "ANOMALY"
    } else {
        "normal"
    };
    // The cell is on the first line; wide screens spell out both sides of the matrix,
    // narrow ones fold the rule counts into the rules heading to save a line.
    if wide {
        lines.push(Line::from(vec![
            Span::styled("matrix ", dim),
            Span::styled(format!("rules {rule_side}"), base),
            Span::styled(" × ", dim),
            Span::styled(format!("ensemble {model_side}"), base),
            Span::styled(
                format!(
                    "  ({} rules checked, {} not checked)",
                    d.rules_checked, d.rules_not_checked
                ),
                dim,
            ),
        ]));
    }

    let mut rule_lines: Vec<Line> = Vec::new();
    let mut vote_lines: Vec<Line> = Vec::new();
    let mut rest: Vec<Line> = Vec::new();
    // Broken rules, with their evidence.
    let counts = format!(
        "{} rules checked, {} not checked",
        d.rules_checked, d.rules_not_checked
    );
    if !d.violations.is_empty() {
        let heading = if wide {
            format!("broken rules ({}):", d.violations.len())
        } else {
            format!("broken rules ({}) of {counts}:", d.violations.len())
        };
        rule_lines.push(Line::styled(
            heading,
            theme.outcome(Cell::RuleBroken).add_modifier(Modifier::BOLD),
        ));
        for v in &d.violations {
            let mut spans = vec![
                Span::styled(format!("  {} ", sanitize(&v.rule)), bold),
                Span::styled(
                    format!(
                        "{} {} vs bound {} (off by {})",
                        sanitize(&v.subject),
                        short(v.value),
                        short(v.bound),
                        short(v.distance)
                    ),
                    base,
                ),
            ];
            if wide {
                spans.push(Span::styled(format!("  {}", sanitize(&v.text)), dim));
            }
            rule_lines.push(Line::from(spans));
        }
    }

    if d.violations.is_empty() && !wide {
        rule_lines.push(Line::from(vec![
            Span::styled("rules ", dim),
            Span::styled(format!("{rule_side} ({counts})"), base),
        ]));
    }

    // The five votes.
    match &d.not_scored {
        Some(why) if why == NO_ENSEMBLE => vote_lines.push(Line::from(vec![
            Span::styled("ensemble ", dim),
            Span::styled(
                format!(
                    "none: {}",
                    NO_ENSEMBLE
                        .strip_prefix("no ensemble: ")
                        .unwrap_or(NO_ENSEMBLE)
                ),
                base,
            ),
        ])),
        Some(why) => vote_lines.push(Line::from(vec![
            Span::styled("ensemble ", dim),
            Span::styled(format!("not scored: {}", sanitize(why)), base),
        ])),
        None if !d.votes.is_empty() => {
            let yes = d.votes.iter().filter(|v| v.anomalous).count();
            let verdict_style = if d.ensemble_anomalous {
                theme
                    .outcome(Cell::EnsembleAnomaly)
                    .add_modifier(Modifier::BOLD)
            } else {
                bold
            };
            if wide {
                vote_lines.push(Line::styled(
                    format!("model votes: {yes} of {} say anomaly", d.votes.len()),
                    verdict_style,
                ));
            }
            if wide {
                for v in &d.votes {
                    vote_lines.push(Line::from(vec![
                        Span::styled(format!("  {:<8}", sanitize(&v.model)), bold),
                        Span::styled(
                            format!(
                                "score {:>9} threshold {:>9} ",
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
            } else {
                // Packed into as few lines as the pane's width allows, in two significant
                // digits: the five votes fit one line from about 84 columns.
                let width = inner.width as usize;
                let mut spans = vec![Span::styled(
                    format!("votes {yes}/{}:", d.votes.len()),
                    verdict_style,
                )];
                let mut used = spans[0].width();
                for v in &d.votes {
                    let text = format!(
                        " {}{} {}/{}",
                        if v.anomalous { "✗" } else { "" },
                        sanitize(&v.model),
                        sig2(v.score),
                        sig2(v.threshold)
                    );
                    let n = text.chars().count();
                    if used + n > width && used > 0 {
                        vote_lines.push(Line::from(std::mem::take(&mut spans)));
                        used = 0;
                    }
                    used += n;
                    spans.push(Span::styled(
                        text,
                        if v.anomalous {
                            theme.outcome(Cell::EnsembleAnomaly)
                        } else {
                            base
                        },
                    ));
                }
                vote_lines.push(Line::from(spans));
            }
        }
        None => vote_lines.push(Line::styled("ensemble: no votes", dim)),
    }

    // STATUSTEXT of the row, and what the link did.
    if j.row.gap_before {
        rest.push(Line::styled(
            "data lost before this row (gap)",
            theme.alert(),
        ));
    }
    for e in &j.row.events {
        rest.push(Line::from(vec![
            Span::styled(format!("{:<6} ", severity_name(e.severity)), dim),
            Span::styled(sanitize(&e.text), base),
        ]));
    }
    if let Some(k) = app.alert_at(app.selected()) {
        let a = &app.alerts()[k].alert;
        let reasons: Vec<String> = a
            .reasons
            .iter()
            .map(|(r, n)| format!("{}×{n}", sanitize(r)))
            .collect();
        rest.push(Line::from(vec![
            Span::styled(format!("alert {}: ", k + 1), theme.alert()),
            Span::styled(
                format!(
                    "onset {}, raised {}, {} · {}",
                    fmt_t(a.onset),
                    fmt_t(a.start),
                    a.end
                        .map_or("still open".into(), |e| format!("cleared {}", fmt_t(e))),
                    if reasons.is_empty() {
                        "no reasons".into()
                    } else {
                        reasons.join(" ")
                    }
                ),
                base,
            ),
        ]));
    }
    if wide {
        lines.extend(rule_lines);
        lines.extend(vote_lines);
    } else {
        // 80×24 has six lines here: the vote line comes before the rules so it is never
        // cut off, and a long list of broken rules says how many it could not show.
        lines.extend(vote_lines);
        let room = (inner.height as usize).saturating_sub(lines.len()).max(2);
        if rule_lines.len() > room {
            let hidden = rule_lines.len() - (room - 1);
            rule_lines.truncate(room - 1);
            rule_lines.push(Line::styled(
                format!("  … and {hidden} more (a wider terminal shows them all)"),
                dim,
            ));
        }
        lines.extend(rule_lines);
    }
    lines.extend(rest);
    Paragraph::new(lines).style(base).render(inner, buf);
}

/// Two significant digits: 93, 8.7, 0.31, 1.2e6.
fn sig2(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        format!("{v}")
    } else if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let decimals = (1 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    }
}

fn cell_sentence(c: Cell) -> &'static str {
    match c {
        Cell::Normal => "normal",
        Cell::RuleBroken => "rule broken",
        Cell::EnsembleAnomaly => "ensemble anomaly",
        Cell::Both => "rule broken and ensemble anomaly",
        Cell::NotJudged => "not judged",
    }
}

#[cfg(test)]
mod tests {
    use super::sig2;

    #[test]
    fn two_significant_digits() {
        assert_eq!(sig2(92.54), "93");
        assert_eq!(sig2(8.74), "8.7");
        assert_eq!(sig2(0.314), "0.31");
        assert_eq!(sig2(-0.0012), "-0.0012");
        assert_eq!(sig2(0.0), "0");
        assert_eq!(sig2(1.5e6), "1.5e6");
    }
}
