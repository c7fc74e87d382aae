//! The window slider: length, threshold and the alerts they give.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};

use super::paint::put;
use crate::app::App;
use crate::theme::Theme;

pub(super) fn draw_slider(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let w = app.window();
    let n = app.alerts().len();
    let left = format!(" window {} rows  threshold ", w.length);
    let right_text = format!(
        " {:.2}  → {}  [ ] threshold  < > window",
        w.threshold,
        radd_core::text::count(n as u64, "alert", "alerts")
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
            let (ch, s) = match i.cmp(&pos) {
                std::cmp::Ordering::Equal => (
                    "●",
                    Style::default()
                        .fg(theme.ui.slider)
                        .add_modifier(Modifier::BOLD),
                ),
                std::cmp::Ordering::Less => ("━", Style::default().fg(theme.ui.slider)),
                std::cmp::Ordering::Greater => ("─", Style::default().fg(theme.ui.slider_track)),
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
