//! The header: source, link state, rate, phase, alert state.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Modifier;

use radd_core::telemetry::Field;
use radd_core::text::{count, sanitize};
use radd_core::vehicle::VehicleKind;

use super::paint::put;
use crate::app::{App, LinkState, Mode};
use crate::format::fmt_t;
use crate::theme::Theme;

pub(super) fn draw_header(buf: &mut Buffer, area: Rect, app: &App, theme: &Theme) {
    let hs = theme.header();
    buf.set_style(area, hs);
    let verb = match app.mode {
        Mode::Review => "view",
        Mode::Live => "tail",
    };
    // The link state as a head (what it is), a key hint and a reason (with its
    // separator), the last two able to give way.
    let (head, hint, reason, link_style) = match app.link() {
        LinkState::Waiting => (
            match app.mode {
                Mode::Live => "○ connecting…".to_string(),
                Mode::Review => "○ opening…".to_string(),
            },
            "",
            None,
            hs,
        ),
        LinkState::Connected(peer) => match app.mode {
            Mode::Live => ("● connected".to_string(), "", Some(format!(" {peer}")), hs),
            Mode::Review => ("● loading…".to_string(), "", None, hs),
        },
        LinkState::Reconnecting(r) => {
            let (head, hint) = match app.retry_in() {
                Some(s) => (format!("◌ reconnecting in {s} s"), " (r: now)"),
                None => ("◌ reconnecting".to_string(), ""),
            };
            (
                head,
                hint,
                Some(format!(": {r}")),
                hs.add_modifier(Modifier::BOLD),
            )
        }
        LinkState::Gap(r) => (
            "◌ gap".to_string(),
            "",
            Some(format!(": {r}")),
            hs.add_modifier(Modifier::BOLD),
        ),
        LinkState::Ended(_) => (
            match app.mode {
                Mode::Live => "■ link closed".to_string(),
                Mode::Review => "■ end of log".to_string(),
            },
            "",
            None,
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
    // The link state's head, the row count and the problems' count matter more than a
    // long path: the source gives way first, keeping its end (the file name, the port);
    // then the link's reason, its key hint, the gaps' count, the problems' word; the
    // last problem's text takes what is left.
    let rows = format!(
        " │ {}",
        count(app.len() as u64 + app.dropped(), "row", "rows")
    );
    let gaps = if app.gaps() > 0 {
        format!(" │ {}", count(app.gaps(), "gap", "gaps"))
    } else {
        String::new()
    };
    let (np, last) = app.problems();
    let (problems, problems_short) = if np > 0 {
        (
            format!(" │ ⚠ {} (P)", count(np, "problem", "problems")),
            format!(" │ ⚠ {np} (P)"),
        )
    } else {
        (String::new(), String::new())
    };
    let line_room = (right.saturating_sub(x) as usize).saturating_sub(3);
    let width = |t: &str| t.chars().count();
    let full_counts = format!("{rows}{gaps}{problems}");
    // Fullest first; the first that fits is shown. `true`: the head keeps its key hint,
    // and its reason takes what room the counts leave.
    let choices = [
        (true, full_counts.clone()),
        (false, full_counts),
        (false, format!("{rows}{problems}")),
        (false, format!("{rows}{problems_short}")),
        (false, rows.clone()),
    ];
    let head_hint = format!("{head}{hint}");
    let (with_hint, counts) = choices
        .into_iter()
        .find(|(with_hint, c)| {
            let link = if *with_hint { &head_hint } else { &head };
            width(link) + width(c) <= line_room
        })
        .unwrap_or((false, rows));
    let link = match (&reason, with_hint) {
        (Some(r), true) => {
            let keep = line_room.saturating_sub(width(&counts));
            let full = format!("{head_hint}{r}");
            if width(&full) <= keep {
                full
            } else {
                let cut: String = full.chars().take(keep.saturating_sub(1)).collect();
                format!("{cut}…")
            }
        }
        (None, true) => head_hint,
        (_, false) => head,
    };
    let line_room = line_room.saturating_sub(counts.chars().count());
    let room = line_room.saturating_sub(link.chars().count());
    let source = app.source();
    let n = source.chars().count();
    let shown: String = if n <= room {
        source.to_string()
    } else if room >= 2 {
        let keep: String = source.chars().skip(n - (room - 1)).collect();
        format!("…{keep}")
    } else {
        String::new()
    };
    x = put(buf, x, area.y, &shown, right.saturating_sub(x), hs);
    x = put(buf, x, area.y, " │ ", right.saturating_sub(x), hs);
    x = put(buf, x, area.y, &link, right.saturating_sub(x), link_style);
    let mut tail = counts;
    if let Some(p) = last {
        tail.push_str(&format!(": {p}"));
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
    if let Some(f) = app.filter() {
        // Before the alert state: a filtered table must say so where the eye starts.
        let text = format!(
            "FILTER {}: {} of {} (x clears)",
            f.describe(),
            app.view_len(),
            count(app.len() as u64, "row", "rows")
        );
        x = put(
            buf,
            x,
            y,
            &text,
            right.saturating_sub(x),
            hs.add_modifier(Modifier::BOLD | Modifier::REVERSED),
        );
        x = put(buf, x, y, " │ ", right.saturating_sub(x), hs);
    }
    // What the judging rests on, where it is not the usual: a vehicle that is not a
    // multirotor, an armed state the autopilot did not state outright. Then frozen or
    // following: at 60 columns what comes after is what is cut.
    let mut rest = String::new();
    if let Some(v) = app
        .vehicle()
        .filter(|v| !matches!(v.kind, VehicleKind::Multirotor | VehicleKind::Unknown))
    {
        let name = v
            .firmware_family()
            .map(str::to_string)
            .or_else(|| v.mav_type_name())
            .unwrap_or_default();
        rest.push_str(&format!(
            "{} ({}): no copter rules │ ",
            sanitize(&name),
            v.kind
        ));
    }
    if let Some(by) = sel.and_then(|j| j.row.armed_by).filter(|b| !b.is_direct()) {
        rest.push_str(&format!("armed: {by} │ "));
    }
    if app.frozen() {
        rest.push_str(&format!("FROZEN +{} new │ ", app.waiting_behind_freeze()));
    } else if app.mode == Mode::Live && app.following() {
        rest.push_str("following │ ");
    }
    x = put(buf, x, y, &rest, right.saturating_sub(x), hs);
    // Last, as long as the width allows: the alert of the selected row (or the one open
    // live) told by its summary, as `check` tells it; else the counts.
    let n = app.alerts().len();
    let alert_style = if theme.mono {
        hs.add_modifier(Modifier::BOLD)
    } else {
        hs.fg(theme.ui.alert).add_modifier(Modifier::BOLD)
    };
    let (alert_text, alert_style) = match app.alert_at(app.selected()) {
        Some(k) => (
            alert_words(&format!("▲ ALERT {}/{n}", k + 1), &app.alerts()[k].alert),
            alert_style,
        ),
        None => match app.alerts().last() {
            Some(a) if a.alert.end.is_none() && app.mode == Mode::Live => (
                alert_words(
                    &format!("▲ ALERT open since {}", fmt_t(a.alert.start)),
                    &a.alert,
                ),
                alert_style,
            ),
            _ => (
                format!(
                    "{} │ {}",
                    if n == 0 {
                        "no alert".to_string()
                    } else {
                        count(n as u64, "alert", "alerts")
                    },
                    count(
                        app.anomalous_rows() as u64,
                        "anomalous row",
                        "anomalous rows"
                    )
                ),
                hs,
            ),
        },
    };
    put(buf, x, y, &alert_text, right.saturating_sub(x), alert_style);
}

/// `head`, the alert's severity and its summary (its most frequent reason when it has
/// none, as a silence has not).
fn alert_words(head: &str, a: &radd_core::judge::window::Alert) -> String {
    format!("{head} {}: {}", a.severity.name(), sanitize(&a.headline()))
}
