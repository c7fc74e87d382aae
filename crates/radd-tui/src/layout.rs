//! Where each pane goes on a screen of a given size. Worked out once per frame by
//! [`App::layout`](crate::app::App::layout), before drawing: the state scrolls the table
//! and places mouse clicks by it, the drawing reads it.

use ratatui::layout::{Constraint, Layout, Rect};

/// Smallest screen radd draws on.
pub const MIN_WIDTH: u16 = 40;
pub const MIN_HEIGHT: u16 = 12;

/// The panes of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Screen {
    pub area: Rect,
    pub header: Rect,
    /// The row table, its title line included.
    pub table: Rect,
    /// The table's rows: below the title and the "older rows dropped" line.
    pub table_body: Rect,
    pub details: Rect,
    /// The plot pane, where the details are while it is shown (empty when it is not).
    pub plot: Rect,
    pub slider: Rect,
    pub timeline: Rect,
    pub help: Rect,
    /// Details beside the table rather than under it.
    pub wide: bool,
}

impl Screen {
    /// Too small to draw anything but a note saying so.
    pub fn too_small(&self) -> bool {
        self.area.width < MIN_WIDTH || self.area.height < MIN_HEIGHT
    }
}

/// The panes of `area`; `dropped` says whether the table shows the "older rows dropped"
/// line above its rows, `plot` whether the plot pane takes the details' place.
pub fn screen(area: Rect, dropped: bool, plot: bool) -> Screen {
    let mut s = Screen {
        area,
        ..Screen::default()
    };
    if s.too_small() {
        return s;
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
        let dw = (area.width * 2 / 5).clamp(50, 80);
        let [t, d] = Layout::horizontal([Constraint::Min(60), Constraint::Length(dw)]).areas(body);
        (t, d)
    } else {
        // A plot needs more lines than the details to be read: half the body.
        let dh = if plot {
            (body.height / 2).max(4)
        } else {
            (body.height * 2 / 5).clamp(4, 9)
        };
        let [t, d] = Layout::vertical([Constraint::Min(4), Constraint::Length(dh)]).areas(body);
        (t, d)
    };
    let mut table_body = Rect {
        y: table.y + 1,
        height: table.height.saturating_sub(1),
        ..table
    };
    if dropped && table_body.height > 1 {
        table_body.y += 1;
        table_body.height -= 1;
    }
    s.header = header;
    s.table = table;
    s.table_body = table_body;
    if plot {
        s.plot = details;
    } else {
        s.details = details;
    }
    s.slider = slider;
    s.timeline = timeline;
    s.help = help;
    s.wide = wide;
    s
}
