//! The help line and the help overlay.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};

use super::describe::draw_overlay;

use radd_core::judge::matrix::Cell;
use radd_core::text::sanitize;

use super::paint::put;
use crate::app::{App, Mode};
use crate::format::{label, symbol};
use crate::keymap::{Action, HINTS, KEYMAP};
use crate::theme::Theme;

pub(super) fn draw_help_line(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let (text, style) = if let Some((prompt, input)) = app.input() {
        (
            format!("{}{}█", prompt.symbol(), sanitize(input)),
            theme.base().add_modifier(Modifier::BOLD),
        )
    } else if let Some(s) = app.status() {
        (
            format!(" {}", sanitize(s)),
            theme.base().fg(theme.ui.warn).add_modifier(Modifier::BOLD),
        )
    } else {
        let items: Vec<String> = HINTS
            .iter()
            .filter(|(a, _)| *a != Action::Freeze || app.mode == Mode::Live)
            .map(|(a, hint)| match a {
                Action::NextTheme => format!("{hint} ({})", theme.name),
                _ => (*hint).to_string(),
            })
            .collect();
        // As many hints as fit, whole.
        let mut text = String::new();
        for it in &items {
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

/// Where the help overlay goes on `area`: centred, as tall as its text or the screen.
pub(super) fn help_rect(area: Rect) -> Rect {
    let w = 72.min(area.width);
    let h = (help_line_count() as u16 + 3).min(area.height);
    Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    }
}

fn help_line_count() -> usize {
    KEYMAP.len() + 3
}

/// Width of the keys' column.
const KEYS_WIDTH: usize = 21;

/// The help's text for a box `width` wide: every key of the key map (what a key does
/// goes under it when the two do not fit side by side), the outcome legend, the theme.
pub(super) fn help_lines(app: &App, theme: &Theme, width: u16) -> Vec<Line<'static>> {
    let bold = theme.base().add_modifier(Modifier::BOLD);
    let mut lines: Vec<Line<'static>> = Vec::new();
    for e in KEYMAP {
        let keys = format!(" {:<20}", e.keys);
        if KEYS_WIDTH + e.help.chars().count() <= width as usize {
            lines.push(Line::from(vec![
                Span::styled(keys, bold),
                Span::styled(e.help, theme.base()),
            ]));
        } else {
            lines.push(Line::styled(keys, bold));
            lines.push(Line::styled(format!("     {}", e.help), theme.base()));
        }
    }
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
        format!(" theme {} · ? closes too", app.theme().name),
        theme.dim(),
    ));
    lines
}

pub(super) fn draw_help_overlay(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let r = help_rect(area);
    let lines = help_lines(app, theme, super::describe::text_area(r).width);
    draw_overlay(buf, r, "radd keys", lines, app, theme);
}
