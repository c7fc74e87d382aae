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

/// Undoes everything `enter` did. Safe to call twice.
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

/// What waiting on the terminal's input found.
#[derive(Debug, PartialEq, Eq)]
enum Input {
    /// Bytes to read, a signal (a resize) to look at, or the wait simply ran out.
    Maybe,
    /// The terminal hung up: reads will only fail from now on.
    HungUp,
}

/// The terminal crossterm reads keys from, watched for a hang-up. crossterm's reader
/// retries a failing read forever, spinning a core, when its terminal goes away under
/// it; asking poll(2) first, which reports the hang-up, keeps radd from getting there.
#[cfg(unix)]
struct Tty {
    /// crossterm reads stdin when it is a terminal, else opens /dev/tty: the same here.
    dev_tty: Option<std::fs::File>,
}

#[cfg(unix)]
impl Tty {
    fn open() -> Tty {
        use std::io::IsTerminal;
        let dev_tty = if io::stdin().is_terminal() {
            None
        } else {
            std::fs::File::open("/dev/tty").ok()
        };
        Tty { dev_tty }
    }

    fn wait(&self, timeout: Duration) -> io::Result<Input> {
        use nix::errno::Errno;
        use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
        use std::os::fd::AsFd;
        let stdin = io::stdin();
        let fd = match &self.dev_tty {
            Some(f) => f.as_fd(),
            None => stdin.as_fd(),
        };
        let ms = u16::try_from(timeout.as_millis()).unwrap_or(u16::MAX);
        let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
        match poll(&mut fds, PollTimeout::from(ms)) {
            Ok(_) => {
                let gone = PollFlags::POLLHUP | PollFlags::POLLERR | PollFlags::POLLNVAL;
                let revents = fds[0].revents().unwrap_or(PollFlags::empty());
                Ok(if revents.intersects(gone) {
                    Input::HungUp
                } else {
                    Input::Maybe
                })
            }
            // A signal (SIGWINCH on a resize) cut the wait short: crossterm takes it next.
            Err(Errno::EINTR) => Ok(Input::Maybe),
            Err(e) => Err(e.into()),
        }
    }
}

#[cfg(not(unix))]
struct Tty;

#[cfg(not(unix))]
impl Tty {
    fn open() -> Tty {
        Tty
    }

    fn wait(&self, timeout: Duration) -> io::Result<Input> {
        event::poll(timeout)?;
        Ok(Input::Maybe)
    }
}

/// Ends the process when radd was asked to stop (SIGHUP, SIGTERM) and the loop has not
/// finished a moment later: a terminal hanging up while crossterm is inside a read
/// leaves it spinning where no check of the stop flag can reach.
struct Watchdog {
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

/// How long a stopped loop gets to restore the terminal and return by itself.
const STOP_GRACE: Duration = Duration::from_secs(2);

impl Watchdog {
    fn start(stop: &StopToken) -> Watchdog {
        use std::sync::atomic::Ordering;
        let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (loop_done, stop) = (done.clone(), stop.clone());
        let spawned = std::thread::Builder::new()
            .name("tui-watchdog".into())
            .spawn(move || {
                while !stop.is_stopped() {
                    if loop_done.load(Ordering::SeqCst) {
                        return;
                    }
                    std::thread::sleep(TICK);
                }
                let asked = Instant::now();
                while asked.elapsed() < STOP_GRACE {
                    if loop_done.load(Ordering::SeqCst) {
                        return;
                    }
                    std::thread::sleep(TICK);
                }
                std::process::exit(1);
            });
        if let Err(e) = spawned {
            eprintln!("radd: no watchdog for the terminal: {e}");
        }
        Watchdog { done }
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.done.store(true, std::sync::atomic::Ordering::SeqCst);
    }
}

/// Set in the environment, makes the loop panic after its first frame: the end-to-end
/// test that the terminal is restored on panic uses it (the cli tests' `tui_tmux`).
const PANIC_SEAM: &str = "RADD_TUI_PANIC_AFTER_FIRST_FRAME";

///
/// # Panics
/// Only when asked to, by the test seam below.
pub fn run(app: App, feed: &Receiver<Feed>, stop: &StopToken) -> io::Result<()> {
    let (_guard, mut terminal) = enter()?;
    let _watchdog = Watchdog::start(stop);
    let ended = event_loop(app, feed, stop, &mut terminal);
    // ratatui's Drop shows the cursor and, when it cannot (the terminal hung up), says so
    // with eprintln!, which panics on that same dead terminal. The guard restores the
    // cursor with everything else, quietly.
    if terminal.show_cursor().is_err() {
        std::mem::forget(terminal);
    }
    ended
}

fn event_loop(
    mut app: App,
    feed: &Receiver<Feed>,
    stop: &StopToken,
    terminal: &mut Terminal<CrosstermBackend<Stdout>>,
) -> io::Result<()> {
    let panic_seam = std::env::var_os(PANIC_SEAM).is_some();
    let tty = Tty::open();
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
            break Ok(());
        }
        if tty.wait(if backlog { Duration::ZERO } else { TICK })? == Input::HungUp {
            // The terminal is gone (SSH dropped, tmux pane killed): nobody to draw for.
            break Ok(());
        }
        if event::poll(Duration::ZERO)? {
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
}
