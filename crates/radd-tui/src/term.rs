//! The real terminal: raw mode and the alternate screen on the way in, everything undone
//! on the way out — on quit, on error, on Ctrl-C and on panic.

use std::io::{self, Stdout, stdout};
use std::sync::Once;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;
use ratatui::crossterm::cursor::{Hide, Show};
use ratatui::crossterm::event::{self, DisableMouseCapture, EnableMouseCapture, Event};
use ratatui::crossterm::execute;
use ratatui::crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};

use radd_core::StopToken;

use crate::app::App;
use crate::feed::Feed;
use crate::ui;

/// How long the loop waits for a key before looking at the feed again.
const TICK: Duration = Duration::from_millis(50);
/// Longest time spent taking rows off the feed before drawing again, so a burst (a log
/// loading, a link catching up) never freezes the screen.
const DRAIN_BUDGET: Duration = Duration::from_millis(30);

/// Undoes everything [`enter`] did. Safe to call twice.
pub fn restore() {
    let _ = disable_raw_mode();
    let _ = execute!(stdout(), DisableMouseCapture, LeaveAlternateScreen, Show);
}

fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            // Restore first, so the panic message lands on a usable terminal.
            restore();
            previous(info);
        }));
    });
}

/// Restores the terminal when dropped, whichever way the loop ends.
struct Guard;

impl Drop for Guard {
    fn drop(&mut self) {
        restore();
    }
}

fn enter() -> io::Result<(Guard, Terminal<CrosstermBackend<Stdout>>)> {
    install_panic_hook();
    enable_raw_mode()?;
    let guard = Guard;
    execute!(stdout(), EnterAlternateScreen, EnableMouseCapture, Hide)?;
    let terminal = Terminal::new(CrosstermBackend::new(stdout()))?;
    Ok((guard, terminal))
}

/// Set in the environment, makes the loop panic after its first frame: the end-to-end
/// test that the terminal is restored on panic uses it (the cli tests' `tui_tmux`).
const PANIC_SEAM: &str = "RADD_TUI_PANIC_AFTER_FIRST_FRAME";

///
/// # Panics
/// Only when asked to, by the test seam below.
pub fn run(mut app: App, feed: &Receiver<Feed>, stop: &StopToken) -> io::Result<()> {
    let panic_seam = std::env::var_os(PANIC_SEAM).is_some();
    let (_guard, mut terminal) = enter()?;
    let mut dirty = true;
    let mut feed_open = true;
    let mut ended = false;
    loop {
        // Rows still waiting after this frame's budget: look at keys without sleeping.
        let mut backlog = false;
        if feed_open {
            let t0 = Instant::now();
            loop {
                match feed.try_recv() {
                    Ok(f) => {
                        ended |= matches!(f, Feed::End(_));
                        app.push(f);
                        dirty = true;
                        if t0.elapsed() > DRAIN_BUDGET {
                            backlog = true;
                            break;
                        }
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        feed_open = false;
                        if !ended {
                            app.push(Feed::End("the reader stopped".into()));
                            dirty = true;
                        }
                        break;
                    }
                }
            }
        }
        dirty |= app.poll_link(Instant::now());
        if dirty {
            terminal.draw(|f| ui::render(f, &mut app))?;
            dirty = false;
            if app.take_bell() {
                // BEL: the terminal rings or flashes, as the user set it up to.
                let out = terminal.backend_mut();
                io::Write::write_all(out, b"\x07")?;
                io::Write::flush(out)?;
            }
            assert!(
                !panic_seam,
                "{PANIC_SEAM} is set: panicking after the first frame"
            );
        }
        if app.should_quit() || stop.is_stopped() {
            break;
        }
        if event::poll(if backlog { Duration::ZERO } else { TICK })? {
            // Take every pending input before drawing again: a held key or a wheel burst
            // costs one frame, not one per event.
            loop {
                match event::read()? {
                    Event::Key(k) => app.key(k),
                    Event::Mouse(m) => app.mouse(m),
                    _ => {}
                }
                if app.should_quit() || !event::poll(Duration::ZERO)? {
                    break;
                }
            }
            dirty = true;
        }
    }
    Ok(())
}
