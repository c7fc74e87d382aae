//! The row table: only the rows on screen are drawn.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Modifier;

use radd_core::judge::matrix::Judged;
use radd_core::telemetry::Field;
use radd_core::text::sanitize;

use super::paint::put;
use crate::app::App;
use crate::format::{fmt_t, label, num, pad, phase_short, symbol};
use crate::theme::Theme;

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
    let reserve = if width >= 90 { 24 } else { 0 };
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

pub(super) fn draw_table(buf: &mut Buffer, area: Rect, body: Rect, app: &App, theme: &Theme) {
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

    if body.y > area.y + 1 {
        let text = format!(
            "⋯ {} older rows dropped (history {} rows) ⋯",
            app.dropped(),
            app.len()
        );
        put(buf, area.x, area.y + 1, &text, area.width, theme.dim());
    }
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
    let shown = app.table_rows(body.height as usize);
    if shown.is_empty() {
        let why = app.filter().map_or("no rows".into(), |f| {
            format!("no row matches {} (x clears)", f.describe())
        });
        put(
            buf,
            body.x + 2,
            body.y,
            &why,
            body.width.saturating_sub(2),
            theme.dim(),
        );
        return;
    }
    for (i, &seq) in shown.iter().enumerate() {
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
