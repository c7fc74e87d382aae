//! Drawing: header, row table, details or plot, window slider, timeline, help line and
//! overlay.
//! Only the rows on screen are drawn, so a frame costs the same for a minute of flight
//! as for an hour. Every vehicle string is sanitised again here before it reaches the
//! terminal.

use ratatui::Frame;

use crate::app::{App, Overlay};
use crate::layout::{MIN_HEIGHT, MIN_WIDTH};
use paint::put;

mod describe;
mod details;
mod header;
mod help;
mod paint;
mod plot;
mod slider;
mod table;
mod timeline;

use describe::{describe_lines, draw_overlay, problem_lines};
use details::draw_details;
use header::draw_header;
use help::{draw_help_line, draw_help_overlay, help_lines, help_rect};
use plot::draw_plot;
use slider::draw_slider;
use table::draw_table;
use timeline::draw_timeline;

/// One frame: the state laid out for the frame's size ([`App::layout`], the update step),
/// then drawn from it by [`draw`], which writes nothing but the frame.
pub fn render(frame: &mut Frame, app: &mut App) {
    app.layout(frame.area());
    // The scroll offsets are kept within what this frame's text and panes hold.
    let screen = *app.screen();
    let details = if screen.too_small() {
        (0, 0)
    } else {
        details::fit(app, screen.details, screen.wide)
    };
    let overlay = app.overlay().map_or((0, 0), |o| {
        let r = overlay_rect(screen.area, o);
        let room = describe::text_area(r).height as usize;
        (overlay_lines(app, o, r).len(), room)
    });
    app.fit_scrolls(details, overlay);
    draw(frame, app);
}

/// Where overlay `o` goes on `area`: the help in a box, the others on the whole screen.
fn overlay_rect(area: ratatui::layout::Rect, o: Overlay) -> ratatui::layout::Rect {
    match o {
        Overlay::Help => help_rect(area),
        Overlay::Describe | Overlay::Problems => area,
    }
}

fn overlay_lines(
    app: &App,
    o: Overlay,
    r: ratatui::layout::Rect,
) -> Vec<ratatui::text::Line<'static>> {
    let width = describe::text_area(r).width;
    match o {
        Overlay::Help => help_lines(app, app.theme(), width),
        Overlay::Describe => describe_lines(app, app.theme(), width),
        Overlay::Problems => problem_lines(app, app.theme(), width),
    }
}

/// Draws the whole screen from the state and the layout [`App::layout`] worked out for
/// this frame; writes nothing but the frame.
pub fn draw(f: &mut Frame, app: &App) {
    let screen = app.screen();
    let area = f.area();
    let theme = app.theme();
    let buf = f.buffer_mut();
    buf.set_style(area, theme.base());
    if screen.too_small() {
        put(
            buf,
            area.x,
            area.y,
            &format!("radd: terminal too small (needs {MIN_WIDTH}×{MIN_HEIGHT})"),
            area.width,
            theme.base(),
        );
        return;
    }
    draw_header(buf, screen.header, app, theme);
    draw_table(buf, screen.table, screen.table_body, app, theme);
    if screen.plot.height > 0 {
        draw_plot(buf, screen.plot, app, theme, screen.wide);
    } else {
        draw_details(buf, screen.details, app, theme, screen.wide);
    }
    draw_slider(buf, screen.slider, app, theme);
    draw_timeline(buf, screen.timeline, app, theme);
    draw_help_line(buf, screen.help, app, theme);
    match app.overlay() {
        Some(Overlay::Help) => draw_help_overlay(buf, area, app, theme),
        Some(o @ Overlay::Describe) => {
            let title = app.selected_row().map_or("row".into(), |j| {
                format!("row {}", crate::format::fmt_t(j.row.t))
            });
            draw_overlay(buf, area, &title, overlay_lines(app, o, area), app, theme);
        }
        Some(o @ Overlay::Problems) => {
            draw_overlay(
                buf,
                area,
                "problems",
                overlay_lines(app, o, area),
                app,
                theme,
            );
        }
        None => {}
    }
}
