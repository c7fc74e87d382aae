//! Drawing: header, row table, details, window slider, timeline, help line and overlay.
//! Only the rows on screen are drawn, so a frame costs the same for a minute of flight
//! as for an hour. Every vehicle string is sanitised again here before it reaches the
//! terminal.

use ratatui::Frame;
use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Widget};

use crate::decide::{Cell, Judged};
use crate::telemetry::{Field, Phase};
use crate::text::sanitize;

use super::app::{App, LinkState, Mode};
use super::theme::Theme;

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

fn phase_letter(p: Phase) -> char {
    match p {
        Phase::Initialisation => 'I',
        Phase::Takeoff => 'T',
        Phase::OnMission => 'M',
        Phase::ReturnToOrigin => 'R',
        Phase::Landing => 'L',
        Phase::Manual => 'U',
    }
}

/// Vehicle time as `m:ss.s` (minutes keep counting past an hour).
pub fn fmt_t(t: f64) -> String {
    if !t.is_finite() || t < 0.0 {
        return "-".into();
    }
    let tenths = (t * 10.0).round() as u64;
    format!("{}:{:02}.{}", tenths / 600, (tenths / 10) % 60, tenths % 10)
}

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

fn num(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.prec$}"),
        _ => "-".into(),
    }
}

fn deg(j: &Judged, f: Field) -> String {
    num(j.row.get(f).map(f64::to_degrees), 1)
}

/// A table column: title, width, right-aligned, and how to print a row's value.
struct Col {
    title: &'static str,
    width: u16,
    right: bool,
    value: fn(&Judged) -> String,
}

/// Columns always shown (they fit in 80 columns), then extra ones in order as width allows.
fn columns(width: u16) -> Vec<Col> {
    let base = vec![
        Col {
            title: "time",
            width: 8,
            right: true,
            value: |j| fmt_t(j.row.t),
        },
        Col {
            title: "phase",
            width: 5,
            right: false,
            value: |j| phase_short(j.row.phase).into(),
        },
        Col {
            title: "roll°",
            width: 6,
            right: true,
            value: |j| deg(j, Field::Roll),
        },
        Col {
            title: "pitch°",
            width: 6,
            right: true,
            value: |j| deg(j, Field::Pitch),
        },
        Col {
            title: "alt m",
            width: 6,
            right: true,
            value: |j| num(j.row.get(Field::RelativeAlt), 1),
        },
        Col {
            title: "climb",
            width: 5,
            right: true,
            value: |j| num(j.row.get(Field::Climb), 1),
        },
        Col {
            title: "thr%",
            width: 4,
            right: true,
            value: |j| num(j.row.get(Field::Throttle), 0),
        },
    ];
    let extra = vec![
        Col {
            title: "mode",
            width: 8,
            right: false,
            value: |j| j.row.mode.as_deref().map(sanitize).unwrap_or_default(),
        },
        Col {
            title: "gs m/s",
            width: 6,
            right: true,
            value: |j| num(j.row.get(Field::Groundspeed), 1),
        },
        Col {
            title: "yaw°",
            width: 5,
            right: true,
            value: |j| num(j.row.get(Field::Yaw).map(f64::to_degrees), 0),
        },
        Col {
            title: "wp m",
            width: 6,
            right: true,
            value: |j| num(j.row.get(Field::WpDist), 0),
        },
        Col {
            title: "batt V",
            width: 6,
            right: true,
            value: |j| num(j.row.get(Field::BatteryVoltage), 2),
        },
        Col {
            title: "vib z",
            width: 5,
            right: true,
            value: |j| num(j.row.get(Field::VibrationZ), 1),
        },
        Col {
            title: "sats",
            width: 4,
            right: true,
            value: |j| num(j.row.get(Field::SatellitesVisible), 0),
        },
        Col {
            title: "msg/s",
            width: 5,
            right: true,
            value: |j| num(j.row.get(Field::MessageRate), 0),
        },
    ];
    // Two marker columns, the decision column and the gaps between columns.
    let decision = 10u16;
    let mut used: u16 = 2 + decision + base.iter().map(|c| c.width + 1).sum::<u16>();
    let mut cols = base;
    // Wide tables keep room for the row's STATUSTEXT at the end.
    let reserve = if width >= 100 { 24 } else { 0 };
    for c in extra {
        if used + c.width + reserve < width {
            used += c.width + 1;
            cols.push(c);
        } else {
            break;
        }
    }
    cols
}

/// Writes `text` at (x, y) clipped to `w` cells and to the buffer's area.
fn put(buf: &mut Buffer, x: u16, y: u16, text: &str, w: u16, style: Style) -> u16 {
    let area = buf.area;
    if y >= area.bottom() || x >= area.right() || w == 0 {
        return x;
    }
    let w = w.min(area.right() - x) as usize;
    buf.set_stringn(x, y, text, w, style).0
}

fn pad(text: &str, w: u16, right: bool) -> String {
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

/// Draws the whole screen.
pub fn draw(f: &mut Frame, app: &mut App) {
    app.refresh();
    let area = f.area();
    let theme = app.theme().clone();
    let buf = f.buffer_mut();
    buf.set_style(area, theme.base());
    if area.width < 40 || area.height < 12 {
        put(
            buf,
            area.x,
            area.y,
            "radd: terminal too small (needs 40×12)",
            area.width,
            theme.base(),
        );
        return;
    }
    let [header, body, slider, timeline, help] = Layout::vertical([
        Constraint::Length(2),
        Constraint::Min(6),
        Constraint::Length(1),
        Constraint::Length(2),
        Constraint::Length(1),
    ])
    .areas(area);
    let wide = area.width >= 140 && area.height >= 30;
    let (table, details) = if wide {
        let dw = (area.width * 7 / 20).clamp(50, 80);
        let [t, d] = Layout::horizontal([Constraint::Min(60), Constraint::Length(dw)]).areas(body);
        (t, d)
    } else {
        let dh = (body.height * 2 / 5).clamp(4, 9);
        let [t, d] = Layout::vertical([Constraint::Min(4), Constraint::Length(dh)]).areas(body);
        (t, d)
    };
    draw_header(buf, header, app, &theme);
    draw_table(buf, table, app, &theme);
    draw_details(buf, details, app, &theme, wide);
    draw_slider(buf, slider, app, &theme);
    draw_timeline(buf, timeline, app, &theme);
    draw_help_line(buf, help, app, &theme);
    if app.help_shown() {
        draw_help_overlay(buf, area, app, &theme);
    }
}

fn draw_header(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let hs = theme.header();
    buf.set_style(area, hs);
    let verb = match app.mode {
        Mode::Review => "view",
        Mode::Live => "tail",
    };
    let (link, link_style) = match app.link() {
        LinkState::Waiting => (
            match app.mode {
                Mode::Live => "○ connecting…".to_string(),
                Mode::Review => "○ opening…".to_string(),
            },
            hs,
        ),
        LinkState::Connected(peer) => (
            match app.mode {
                Mode::Live => format!("● connected {peer}"),
                Mode::Review => "● loading…".to_string(),
            },
            hs,
        ),
        LinkState::Reconnecting(r) => (
            format!("◌ reconnecting: {r}"),
            hs.add_modifier(Modifier::BOLD),
        ),
        LinkState::Gap(r) => (format!("◌ gap: {r}"), hs.add_modifier(Modifier::BOLD)),
        LinkState::Ended(_) => (
            match app.mode {
                Mode::Live => "■ link closed".to_string(),
                Mode::Review => "■ end of log".to_string(),
            },
            hs,
        ),
    };
    let mut x = area.x;
    let w = area.width;
    let right = area.right();
    x = put(
        buf,
        x,
        area.y,
        &format!(" radd {verb} "),
        w,
        hs.add_modifier(Modifier::BOLD),
    );
    x = put(buf, x, area.y, app.source(), right.saturating_sub(x), hs);
    x = put(buf, x, area.y, " │ ", right.saturating_sub(x), hs);
    x = put(buf, x, area.y, &link, right.saturating_sub(x), link_style);
    let mut tail = format!(" │ {} rows", app.len() as u64 + app.dropped());
    if app.gaps() > 0 {
        tail.push_str(&format!(" │ {} gaps", app.gaps()));
    }
    let (np, last) = app.problems();
    if np > 0 {
        tail.push_str(&format!(" │ ⚠ {np} problems"));
        if let Some(p) = last {
            tail.push_str(&format!(": {p}"));
        }
    }
    put(buf, x, area.y, &tail, right.saturating_sub(x), hs);

    // Second line: the selected (or newest) row's rate and phase, and the alert state.
    let y = area.y + 1;
    let sel = app.selected_row();
    let rate = sel
        .and_then(|j| j.row.get(Field::MessageRate))
        .map_or("-".into(), |r| format!("{r:.0}"));
    let phase = sel.map_or("-", |j| j.row.phase.name());
    let mut x = put(buf, area.x, y, &format!(" {rate} msg/s │ "), w, hs);
    let phase_style = sel.map_or(hs, |j| {
        if theme.mono {
            hs
        } else {
            theme.band(j.row.phase).add_modifier(Modifier::BOLD)
        }
    });
    x = put(
        buf,
        x,
        y,
        &format!(" {phase} "),
        right.saturating_sub(x),
        phase_style,
    );
    x = put(buf, x, y, " │ ", right.saturating_sub(x), hs);
    let n = app.alerts().len();
    let (alert_text, alert_style) = match app.alert_at(app.selected()) {
        Some(k) => (
            format!("▲ ALERT {}/{n} here", k + 1),
            if theme.mono {
                hs.add_modifier(Modifier::BOLD)
            } else {
                hs.fg(theme.ui.alert).add_modifier(Modifier::BOLD)
            },
        ),
        None => match app.alerts().last() {
            Some(a) if a.alert.end.is_none() && app.mode == Mode::Live => (
                format!("▲ ALERT open since {}", fmt_t(a.alert.start)),
                hs.add_modifier(Modifier::BOLD),
            ),
            _ if n == 0 => ("no alert".to_string(), hs),
            _ => (format!("{n} alerts"), hs),
        },
    };
    x = put(buf, x, y, &alert_text, right.saturating_sub(x), alert_style);
    let mut rest = format!(" │ {} anomalous rows", app.anomalous_rows());
    if app.frozen() {
        rest.push_str(&format!(" │ FROZEN +{} new", app.waiting_behind_freeze()));
    } else if app.mode == Mode::Live && app.following() {
        rest.push_str(" │ following");
    }
    put(buf, x, y, &rest, right.saturating_sub(x), hs);
}

fn draw_table(buf: &mut Buffer, area: Rect, app: &mut App, theme: &Theme) {
    if area.height < 2 {
        return;
    }
    let cols = columns(area.width);
    let right = area.right();
    // Column titles.
    let title_style = theme
        .dim()
        .add_modifier(Modifier::BOLD | Modifier::UNDERLINED);
    let mut x = area.x + 2;
    for c in &cols {
        x = put(
            buf,
            x,
            area.y,
            &pad(c.title, c.width, c.right),
            c.width,
            title_style,
        );
        x = put(buf, x, area.y, " ", right.saturating_sub(x), theme.base());
    }
    put(
        buf,
        x,
        area.y,
        &pad("decision", 10, false),
        right.saturating_sub(x),
        title_style,
    );
    let event_x = x + 11;
    if event_x + 8 < right {
        put(buf, event_x, area.y, "events", right - event_x, title_style);
    }

    let mut body = Rect {
        y: area.y + 1,
        height: area.height - 1,
        ..area
    };
    if app.dropped() > 0 && body.height > 1 {
        let text = format!(
            "⋯ {} older rows dropped (history {} rows) ⋯",
            app.dropped(),
            app.len()
        );
        put(buf, body.x, body.y, &text, body.width, theme.dim());
        body.y += 1;
        body.height -= 1;
    }
    app.areas.table_body = body;
    app.scroll_to_selection(body.height as usize);
    if app.is_empty() {
        put(
            buf,
            body.x + 2,
            body.y,
            "no rows yet",
            body.width.saturating_sub(2),
            theme.dim(),
        );
        return;
    }
    let end = app.view_end();
    for (i, seq) in (app.top..end).take(body.height as usize).enumerate() {
        let Some(j) = app.row(seq) else { break };
        let y = body.y + i as u16;
        let cell = j.decision.cell;
        let selected = seq == app.selected();
        let mut style = theme.outcome(cell);
        if selected {
            style = style.patch(theme.selected());
            buf.set_style(
                Rect {
                    y,
                    height: 1,
                    ..body
                },
                style,
            );
        }
        let marker = if selected { "▶" } else { " " };
        put(buf, body.x, y, marker, 1, style);
        let in_alert = app.alert_at(seq).is_some();
        put(
            buf,
            body.x + 1,
            y,
            if in_alert { "┃" } else { " " },
            1,
            if in_alert {
                style.patch(theme.alert())
            } else {
                style
            },
        );
        let mut x = body.x + 2;
        for c in &cols {
            let text = pad(&(c.value)(j), c.width, c.right);
            let s = if c.title == "phase" {
                let band = theme.band(j.row.phase);
                if selected {
                    band.add_modifier(Modifier::BOLD)
                } else {
                    band
                }
            } else {
                style
            };
            x = put(buf, x, y, &text, c.width, s);
            x = put(buf, x, y, " ", right.saturating_sub(x), style);
        }
        let dec = format!("{} {}", symbol(cell), label(cell));
        put(
            buf,
            x,
            y,
            &pad(&dec, 10, false),
            right.saturating_sub(x),
            style,
        );
        if event_x + 8 < right {
            if let Some(e) = j.row.events.first() {
                let mut text = sanitize(&e.text);
                if j.row.events.len() > 1 {
                    text = format!("{text} (+{})", j.row.events.len() - 1);
                }
                put(buf, event_x, y, &text, right - event_x, style);
            }
        }
    }
}

fn draw_details(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme, wide: bool) {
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
                j.row
                    .mode
                    .as_deref()
                    .map(sanitize)
                    .unwrap_or_else(|| "-".into()),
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

    // Broken rules, with their evidence.
    if !d.violations.is_empty() {
        lines.push(Line::styled(
            format!("broken rules ({}):", d.violations.len()),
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
            lines.push(Line::from(spans));
        }
    }

    // The five votes.
    match &d.not_scored {
        Some(why) => lines.push(Line::from(vec![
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
                lines.push(Line::styled(
                    format!("model votes: {yes} of {} say anomaly", d.votes.len()),
                    verdict_style,
                ));
            }
            if wide {
                for v in &d.votes {
                    lines.push(Line::from(vec![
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
                let mut spans = vec![Span::styled(
                    format!("votes {yes}/{}:", d.votes.len()),
                    verdict_style,
                )];
                spans.extend(d.votes.iter().flat_map(|v| {
                    let s = if v.anomalous {
                        theme.outcome(Cell::EnsembleAnomaly)
                    } else {
                        base
                    };
                    [
                        Span::styled(
                            format!(
                                " {}{} {}/{}",
                                if v.anomalous { "✗" } else { "" },
                                sanitize(&v.model),
                                short(v.score),
                                short(v.threshold)
                            ),
                            s,
                        ),
                        Span::styled(" ·", dim),
                    ]
                }));
                lines.push(Line::from(spans));
            }
        }
        None => lines.push(Line::styled("ensemble: no votes", dim)),
    }

    // STATUSTEXT of the row, and what the link did.
    if j.row.gap_before {
        lines.push(Line::styled(
            "data lost before this row (gap)",
            theme.alert(),
        ));
    }
    for e in &j.row.events {
        lines.push(Line::from(vec![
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
        lines.push(Line::from(vec![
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
    Paragraph::new(lines).style(base).render(inner, buf);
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

/// A number in at most a few significant digits, whatever its magnitude.
fn short(v: f64) -> String {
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

fn draw_slider(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let w = app.window();
    let n = app.alerts().len();
    let left = format!(" window {} rows  threshold ", w.length);
    let right_text = format!(
        " {:.2}  → {n} alert{}  [ ] threshold  < > window",
        w.threshold,
        if n == 1 { "" } else { "s" }
    );
    let base = theme.base();
    let mut x = put(
        buf,
        area.x,
        area.y,
        &left,
        area.width,
        base.add_modifier(Modifier::BOLD),
    );
    let avail = area
        .right()
        .saturating_sub(x)
        .saturating_sub(right_text.chars().count() as u16);
    let bar = avail.clamp(0, 40);
    if bar >= 5 {
        let pos = ((w.threshold * f64::from(bar - 1)).round() as u16).min(bar - 1);
        for i in 0..bar {
            let (ch, s) = if i == pos {
                (
                    "●",
                    Style::default()
                        .fg(theme.ui.slider)
                        .add_modifier(Modifier::BOLD),
                )
            } else if i < pos {
                ("━", Style::default().fg(theme.ui.slider))
            } else {
                ("─", Style::default().fg(theme.ui.slider_track))
            };
            put(buf, x + i, area.y, ch, 1, s);
        }
        x += bar;
    }
    put(
        buf,
        x,
        area.y,
        &right_text,
        area.right().saturating_sub(x),
        base,
    );
}

fn draw_timeline(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let w = area.width as u64;
    let start = app.seq_range().start;
    let end = app.view_end();
    let span = end.saturating_sub(start);
    if span == 0 || w == 0 || area.height < 2 {
        put(
            buf,
            area.x,
            area.y,
            " timeline: no rows yet",
            area.width,
            theme.dim(),
        );
        return;
    }
    let col_of = |seq: u64| ((seq.saturating_sub(start)) * w / span).min(w - 1) as u16;
    let cursor = col_of(app.selected());
    // Phase band: the phase of the row at each column's start.
    for x in 0..area.width {
        let seq = start + u64::from(x) * span / w;
        let phase = app.phase_at(seq).unwrap_or(Phase::Initialisation);
        let ch = if x == cursor {
            "▼".to_string()
        } else if theme.mono {
            phase_letter(phase).to_string()
        } else {
            " ".into()
        };
        let mut s = theme.band(phase);
        if x == cursor {
            s = s.add_modifier(Modifier::BOLD);
        }
        put(buf, area.x + x, area.y, &ch, 1, s);
    }
    // Ticks: anomalous rows as dots, alerts as marks over their span, the cursor.
    let y = area.y + 1;
    let mut marks = vec![0u8; area.width as usize];
    for seq in start..end {
        if app.cell_at(seq).is_some_and(Cell::anomalous) {
            marks[col_of(seq) as usize] = 1;
        }
    }
    for a in app.alerts() {
        if a.start >= end {
            continue;
        }
        let (c0, c1) = (col_of(a.start), col_of(a.end.max(a.start + 1) - 1));
        for c in c0..=c1 {
            marks[c as usize] = 2;
        }
    }
    for x in 0..area.width {
        let (ch, s) = if x == cursor {
            ("^", theme.base().add_modifier(Modifier::BOLD))
        } else {
            match marks[x as usize] {
                2 => ("▲", theme.alert()),
                1 => ("·", theme.outcome(Cell::RuleBroken)),
                _ => (" ", theme.base()),
            }
        };
        put(buf, area.x + x, y, ch, 1, s);
    }
}

fn draw_help_line(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let (text, style) = if let Some(input) = app.input() {
        (
            format!("/{}█", sanitize(input)),
            theme.base().add_modifier(Modifier::BOLD),
        )
    } else if let Some(s) = app.status() {
        (
            format!(" {}", sanitize(s)),
            theme.base().fg(theme.ui.warn).add_modifier(Modifier::BOLD),
        )
    } else {
        let theme_item = format!("t theme ({})", theme.name);
        let mut items = vec![
            "q quit",
            "? help",
            "j/k move",
            "e/E anomaly",
            "a/A alert",
            "[/] threshold",
            "</> window",
            "/ search",
        ];
        if app.mode == Mode::Live {
            items.insert(2, "f freeze");
        }
        items.push(&theme_item);
        // As many hints as fit, whole.
        let mut text = String::new();
        for it in items {
            if text.chars().count() + it.chars().count() + 2 > area.width as usize {
                break;
            }
            text.push(' ');
            text.push_str(it);
            text.push(' ');
        }
        (text, theme.dim())
    };
    buf.set_style(area, theme.base());
    put(buf, area.x, area.y, &text, area.width, style);
}

const HELP: &[(&str, &str)] = &[
    ("j / k, ↓ / ↑", "next / previous row"),
    ("g / G, Home / End", "first / last row"),
    ("PgDn / PgUp, Space", "one page down / up"),
    ("^d / ^u", "half a page down / up"),
    ("e / E", "next / previous anomalous row"),
    ("a / A", "next / previous alert"),
    (
        "/ then n / N",
        "search (phase, mode, rule, model, STATUSTEXT)",
    ),
    ("] + / [ -", "raise / lower the window threshold"),
    ("> / <", "longer / shorter window"),
    ("f", "freeze / follow (live)"),
    ("t", "next theme"),
    ("mouse", "wheel scrolls, click selects"),
    ("?", "this help"),
    ("q, Esc, ^c", "quit"),
];

fn draw_help_overlay(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let w = 64.min(area.width.saturating_sub(2));
    let h = (HELP.len() as u16 + 6).min(area.height.saturating_sub(2));
    let r = Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    };
    Clear.render(r, buf);
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(theme.base().fg(theme.ui.accent))
        .title(Span::styled(
            " radd keys ",
            theme.base().add_modifier(Modifier::BOLD),
        ))
        .style(theme.base());
    let inner = block.inner(r);
    block.render(r, buf);
    let mut lines: Vec<Line> = HELP
        .iter()
        .map(|(k, what)| {
            Line::from(vec![
                Span::styled(
                    format!(" {k:<20}"),
                    theme.base().add_modifier(Modifier::BOLD),
                ),
                Span::styled(*what, theme.base()),
            ])
        })
        .collect();
    lines.push(Line::raw(""));
    let legend: Vec<Span> = [
        Cell::Normal,
        Cell::RuleBroken,
        Cell::EnsembleAnomaly,
        Cell::Both,
        Cell::NotJudged,
    ]
    .iter()
    .map(|&c| Span::styled(format!(" {} {} ", symbol(c), label(c)), theme.outcome(c)))
    .collect();
    lines.push(Line::from(legend));
    lines.push(Line::styled(
        format!(" theme {} · ? or Esc closes", app.theme().name),
        theme.dim(),
    ));
    Paragraph::new(lines).style(theme.base()).render(inner, buf);
}
