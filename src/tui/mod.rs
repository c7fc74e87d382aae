//! The terminal face of radd: `radd view`, `radd tail`, `radd demo`.
//!
//! The engine knows nothing of this module. Rows arrive already judged over a channel
//! ([`Feed`]), filled by a background thread ([`judge_source`]), so a slow or silent link
//! can never hold up drawing. [`app::App`] is the state and the keys, independent of the
//! screen; [`ui`] draws it; [`term`] owns the real terminal.

pub mod app;
pub mod term;
pub mod theme;
pub mod ui;

use std::sync::mpsc::{self, Receiver};
use std::thread;

use crate::decide::Judged;
use crate::pipeline::{Item, RowStream};
use crate::telemetry::Row;

pub use app::{App, Mode, Options};
pub use theme::Theme;

/// What the reading thread tells the screen.
#[derive(Debug, Clone)]
pub enum Feed {
    Row(Box<Judged>),
    Link(Link),
    /// The source ended (a log read to its end, a link given up); the text says how.
    End(String),
}

/// Link and input events, for the header.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    Connected(String),
    Gap(String),
    Problem(String),
}

/// Reads `stream` on its own thread, judges every row with `judge`, and sends rows and link
/// events down the returned channel. The thread ends at the end of the stream, on Ctrl-C
/// ([`crate::stop_requested`]) or when the receiver is dropped.
pub fn judge_source(
    mut stream: RowStream,
    mut judge: impl FnMut(Row) -> Judged + Send + 'static,
) -> Receiver<Feed> {
    let (tx, rx) = mpsc::channel();
    let spawned = thread::Builder::new()
        .name("radd-reader".into())
        .spawn(move || {
            for item in stream.by_ref() {
                if crate::stop_requested() {
                    return;
                }
                let feed = match item {
                    Item::Row(row) => Feed::Row(Box::new(judge(*row))),
                    Item::Connected(peer) => Feed::Link(Link::Connected(peer)),
                    Item::Gap(reason) => Feed::Link(Link::Gap(reason)),
                    Item::Problem(p) => Feed::Link(Link::Problem(p.to_string())),
                };
                if tx.send(feed).is_err() {
                    return;
                }
            }
            let s = stream.stats();
            let _ = tx.send(Feed::End(format!(
                "{} rows from {} frames ({} bad CRC, {} bytes skipped)",
                stream.rows(),
                s.frames,
                s.bad_crc,
                s.skipped_bytes
            )));
        });
    if let Err(e) = spawned {
        // Without a thread there is nothing to read; the screen shows why.
        let (tx2, rx2) = mpsc::channel();
        let _ = tx2.send(Feed::End(format!("cannot start the reader thread: {e}")));
        return rx2;
    }
    rx
}

/// The flight `radd demo` opens, inside the binary so it works from any directory.
const DEMO_TLOG: &[u8] = include_bytes!("../../fixtures/sitl/motor_failure_crash_01.tlog");

/// The bundled demo flight (SITL, motor failure and crash) as a source.
pub fn demo_source() -> Box<dyn crate::ingest::Source> {
    Box::new(crate::ingest::tlog::TlogReader::new(
        "demo: motor_failure_crash_01.tlog".into(),
        std::io::Cursor::new(DEMO_TLOG),
        false,
    ))
}

/// Runs the TUI on the real terminal until the user quits or Ctrl-C; restores the terminal
/// whatever happens.
pub fn run(options: Options, feed: Receiver<Feed>) -> anyhow::Result<()> {
    let app = App::new(options);
    term::run(app, feed)
}
