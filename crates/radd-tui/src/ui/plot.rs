//! The plot pane: the signals behind the selected row's verdict ([`App::plot_signals`])
//! as a braille chart, the rule's bound as a line, a cursor at the row, and under it a
//! band row of the phases with the alerts marked `!`. Without colours (NO_COLOR) each
//! series has its own marker, which the legend line shows.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::Span;
use ratatui::widgets::{Axis, Block, Borders, Chart, Dataset, GraphType, Widget};

use radd_core::judge::signals::{Plot, Signals};

use super::paint::put;
use crate::app::App;
use crate::format::{fmt_t, phase_letter, short};
use crate::theme::Theme;

/// Markers that tell series apart without colour, and the symbol the legend shows for
/// each.
const MONO_MARKERS: [(Marker, &str); 5] = [
    (Marker::Braille, "⣿"),
    (Marker::Dot, "•"),
    (Marker::Block, "█"),
    (Marker::Bar, "▄"),
    (Marker::HalfBlock, "▀"),
];

fn series_colour(theme: &Theme, k: usize) -> Color {
    let u = &theme.ui;
    let colours = [
        u.accent,
        u.warn,
        u.ok,
        theme.phase[1],
        theme.phase[2],
        theme.phase[3],
        theme.phase[4],
        theme.phase[5],
    ];
    colours[k % colours.len()]
}

/// How series `k` is drawn: its marker, the legend's symbol for it, and its style.
fn series_look(theme: &Theme, k: usize) -> (Marker, &'static str, Style) {
    if theme.mono {
        let (m, sym) = MONO_MARKERS[k % MONO_MARKERS.len()];
        (m, sym, Style::default())
    } else {
        (
            Marker::Braille,
            "━",
            Style::default().fg(series_colour(theme, k)),
        )
    }
}

pub(super) fn draw_plot(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme, wide: bool) {
    // Beside the table, as the details are: a rule on the left too.
    let borders = if wide {
        Borders::LEFT | Borders::TOP
    } else {
        Borders::TOP
    };
    if area.height < 4 || area.width < 20 {
        return;
    }
    let Some((s, k)) = app.plot_signals() else {
        let block = Block::default()
            .borders(borders)
            .border_style(theme.dim())
            .title(Span::styled(
                " plot ",
                theme.dim().add_modifier(Modifier::BOLD),
            ));
        let inner = block.inner(area);
        block.render(area, buf);
        put(
            buf,
            inner.x,
            inner.y,
            "no signal to plot for this row (:plot FIELD picks one)",
            inner.width,
            theme.dim(),
        );
        return;
    };
    let plot = &s.plots[k];
    let (lo, hi) = plot.y_range().unwrap_or((0.0, 1.0));
    let pad = ((hi - lo) * 0.05).max(if hi == lo { 1.0 } else { 0.0 });
    let (y0, y1) = (lo - pad, hi + pad);
    let pinned = if app.plot_view().pinned.is_some() {
        "picked"
    } else {
        "verdict"
    };
    let title = format!(
        " {} {}/{}: {} ({}) {}…{} · ±{:.0} s ",
        pinned,
        k + 1,
        s.plots.len(),
        plot.title,
        plot.unit,
        short(lo),
        short(hi),
        app.plot_view().half_width
    );
    let block = Block::default()
        .borders(borders)
        .border_style(theme.dim())
        .title(Span::styled(
            title,
            theme.dim().add_modifier(Modifier::BOLD),
        ));
    let inner = block.inner(area);
    block.render(area, buf);
    let chart_area = Rect {
        height: inner.height.saturating_sub(2),
        ..inner
    };
    draw_chart(buf, chart_area, &s, plot, (y0, y1), theme);
    draw_bands(buf, inner.x, inner.bottom() - 2, inner.width, &s, theme);
    draw_legend(
        buf,
        inner.x,
        inner.bottom() - 1,
        inner.width,
        &s,
        plot,
        theme,
    );
}

fn draw_chart(
    buf: &mut Buffer,
    area: Rect,
    s: &Signals,
    plot: &Plot,
    (y0, y1): (f64, f64),
    theme: &Theme,
) {
    let cursor = [(s.t, y0), (s.t, y1)];
    let bounds: Vec<[(f64, f64); 2]> = plot
        .bounds
        .iter()
        .map(|b| [(s.from, b.value), (s.to, b.value)])
        .collect();
    let mut datasets = vec![
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(theme.dim())
            .data(&cursor),
    ];
    for b in &bounds {
        datasets.push(
            Dataset::default()
                .marker(Marker::Dot)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(theme.ui.alert))
                .data(b),
        );
    }
    for (k, series) in plot.series.iter().enumerate() {
        let (marker, _, style) = series_look(theme, k);
        datasets.push(
            Dataset::default()
                .marker(marker)
                .graph_type(GraphType::Line)
                .style(style)
                .data(&series.points),
        );
    }
    // No axis labels: the chart then fills its area, so the band row below lines up
    // with it column for column; the range is in the title and the legend line.
    Chart::new(datasets)
        .style(theme.base())
        .x_axis(Axis::default().bounds([s.from, s.to]))
        .y_axis(Axis::default().bounds([y0, y1]))
        .render(area, buf);
}

/// The phases as coloured bands (a letter where each begins), `!` under the alerts and
/// `┃` under the cursor.
fn draw_bands(buf: &mut Buffer, x: u16, y: u16, w: u16, s: &Signals, theme: &Theme) {
    let span = s.to - s.from;
    if w == 0 || span <= 0.0 {
        return;
    }
    let at = |col: u16| s.from + (f64::from(col) + 0.5) / f64::from(w) * span;
    let cursor_col = (((s.t - s.from) / span) * f64::from(w)).floor() as i64;
    let mut last_phase = None;
    for col in 0..w {
        let t = at(col);
        let phase = s
            .phases
            .iter()
            .find(|p| t >= p.from && t < p.to.max(p.from + 1e-9));
        let alert = s.alerts.iter().any(|(a, b)| t >= *a && t <= *b);
        let style = phase.map_or(theme.base(), |p| theme.band(p.phase));
        let ch = if i64::from(col) == cursor_col {
            "┃".to_string()
        } else if alert {
            "!".to_string()
        } else {
            match phase {
                Some(p) if last_phase != Some(p.phase) => phase_letter(p.phase).to_string(),
                _ => " ".to_string(),
            }
        };
        last_phase = phase.map(|p| p.phase);
        let style = if alert {
            style.add_modifier(Modifier::BOLD).fg(theme.ui.alert)
        } else {
            style
        };
        put(buf, x + col, y, &ch, 1, style);
    }
}

/// Each series' symbol and name, the bound, and the times at either end.
fn draw_legend(buf: &mut Buffer, x: u16, y: u16, w: u16, s: &Signals, plot: &Plot, theme: &Theme) {
    let ends = format!(" {} … {}", fmt_t(s.from.max(0.0)), fmt_t(s.to));
    let room = w.saturating_sub(ends.chars().count() as u16);
    let mut cx = x;
    for (k, series) in plot.series.iter().enumerate() {
        let (_, sym, style) = series_look(theme, k);
        let text = format!("{sym} {} ", series.signal.name());
        if cx + text.chars().count() as u16 > x + room {
            break;
        }
        cx = put(buf, cx, y, &text, x + room - cx, style);
    }
    for b in &plot.bounds {
        let full = format!("·· bound {} {} ", short(b.value), b.rule);
        let text = if cx + full.chars().count() as u16 <= x + room {
            full
        } else {
            format!("·· bound {} ", short(b.value))
        };
        if cx + text.chars().count() as u16 > x + room {
            break;
        }
        cx = put(
            buf,
            cx,
            y,
            &text,
            x + room - cx,
            Style::default().fg(theme.ui.alert),
        );
    }
    put(buf, x + room, y, &ends, w - room, theme.dim());
}
