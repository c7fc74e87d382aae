//! The details of the selected row: matrix cell, broken rules, votes, STATUSTEXT, alert.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Widget};

use radd_core::judge::engine::NO_ENSEMBLE;
use radd_core::judge::matrix::{Cell, Judged};
use radd_core::judge::summary::Evidence;
use radd_core::text::sanitize;

use crate::app::App;
use crate::format::{fmt_t, most_unusual, short, symbol};
use crate::theme::Theme;

pub(super) fn severity_name(s: u8) -> &'static str {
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

fn block(wide: bool) -> Block<'static> {
    Block::default().borders(if wide {
        Borders::LEFT | Borders::TOP
    } else {
        Borders::TOP
    })
}

/// Where the details' text goes in their pane.
pub(super) fn text_area(area: Rect, wide: bool) -> Rect {
    block(wide).inner(area)
}

/// How many lines the details have, and how many the pane shows at once (one fewer
/// than its height when they overflow: the last line says how to see the rest).
pub(super) fn fit(app: &App, area: Rect, wide: bool) -> (usize, usize) {
    let inner = text_area(area, wide);
    let n = lines(app, app.theme(), inner.width, wide).len();
    let h = inner.height as usize;
    (n, if n > h { h.saturating_sub(1) } else { h })
}

pub(super) fn draw_details(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme, wide: bool) {
    let Some(j) = app.selected_row() else {
        return;
    };
    let title = format!(" row {} ", fmt_t(j.row.t));
    let block = block(wide).border_style(theme.dim()).title(Span::styled(
        title,
        theme.dim().add_modifier(Modifier::BOLD),
    ));
    let inner = block.inner(area);
    block.render(area, buf);
    let mut all = lines(app, theme, inner.width, wide);
    let h = inner.height as usize;
    let total = all.len();
    if total > h && h > 0 {
        let from = app.details_scroll().min(total - (h - 1));
        let shown = h - 1;
        all = all.into_iter().skip(from).take(shown).collect();
        all.push(Line::styled(
            format!(
                " lines {}–{} of {total} · }} {{ scroll · Enter shows the whole row",
                from + 1,
                from + shown
            ),
            theme.dim().add_modifier(Modifier::ITALIC),
        ));
    }
    Paragraph::new(all).style(theme.base()).render(inner, buf);
}

/// Everything the details say of the selected row, for a pane `width` wide.
fn lines(app: &App, theme: &Theme, width: u16, wide: bool) -> Vec<Line<'static>> {
    let Some(j) = app.selected_row() else {
        return Vec::new();
    };
    let d = &j.decision;
    let base = theme.base();
    let dim = theme.dim();
    let bold = base.add_modifier(Modifier::BOLD);
    let mut lines: Vec<Line<'static>> = Vec::new();

    // What the row is and where the matrix put it.
    let mut head = row_head(j, theme).to_vec();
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

    let mut rule_lines: Vec<Line<'static>> = Vec::new();
    let mut vote_lines: Vec<Line<'static>> = Vec::new();
    let mut rest: Vec<Line<'static>> = Vec::new();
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
            let e = Evidence::of(v);
            let spans = vec![
                Span::styled(format!("  {} ", sanitize(&v.rule)), bold),
                Span::styled(
                    format!(
                        "{} {} vs bound {} (off by {})",
                        sanitize(&v.subject),
                        e.value,
                        e.bound,
                        e.distance
                    ),
                    base,
                ),
            ];
            rule_lines.push(Line::from(spans));
            if wide {
                // The sentence on lines of its own, so a narrow pane wraps it rather than
                // cutting it off.
                for part in wrap(&sanitize(&v.text), width.saturating_sub(4) as usize) {
                    rule_lines.push(Line::styled(format!("    {part}"), dim));
                }
            }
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
                if let Some(m) = d.most_unusual {
                    vote_lines.push(Line::from(vec![
                        Span::styled("  most unusual ", dim),
                        Span::styled(most_unusual(m), base),
                    ]));
                }
            } else {
                // Packed into as few lines as the pane's width allows, in two significant
                // digits: the five votes fit one line from about 84 columns.
                let width = width as usize;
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
        // 80×24 has six lines here: the vote line comes before the rules so it is shown
        // without scrolling.
        lines.extend(vote_lines);
        lines.extend(rule_lines);
    }
    lines.extend(rest);
    lines
}

/// `text` in lines of at most `width` characters, broken between words where it can.
pub(super) fn wrap(text: &str, width: usize) -> Vec<String> {
    let width = width.max(8);
    let mut out = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let mut word = word.to_string();
        // A word longer than a line is cut into pieces.
        while word.chars().count() > width {
            if !line.is_empty() {
                out.push(std::mem::take(&mut line));
            }
            let head: String = word.chars().take(width).collect();
            word = word.chars().skip(width).collect();
            out.push(head);
        }
        let n = line.chars().count();
        if n > 0 && n + 1 + word.chars().count() > width {
            out.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(&word);
    }
    if !line.is_empty() {
        out.push(line);
    }
    out
}

/// Two significant digits: 93, 8.7, 0.31, 1.2e6.
/// What a row is and where the matrix put it: its phase band, its mode and armed state,
/// and its outcome — the head of the details pane and of the describe view.
pub(super) fn row_head(j: &Judged, theme: &Theme) -> [Span<'static>; 3] {
    let d = &j.decision;
    [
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
            theme.base(),
        ),
        Span::styled(
            format!("{} {}", symbol(d.cell), cell_sentence(d.cell)),
            theme.outcome(d.cell).add_modifier(Modifier::BOLD),
        ),
    ]
}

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

pub(super) fn cell_sentence(c: Cell) -> &'static str {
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
