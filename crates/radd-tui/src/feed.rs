//! What the reading thread tells the screen, and the thread itself: rows judged off the
//! drawing thread, so a slow or silent link never holds up the screen.

use std::sync::Arc;
use std::sync::mpsc::{self, Receiver};
use std::thread;

use radd_core::StopToken;
use radd_core::judge::engine::Judge;
use radd_core::judge::ensemble::Model;
use radd_core::judge::matrix::Judged;
use radd_core::stream::{Note, RowStream, for_each_row};
use radd_core::telemetry::row::{Phase, Row};
use radd_core::telemetry::watchdog::Silence;
use radd_core::vehicle::Vehicle;

/// What the reading thread tells the screen.
#[derive(Debug, Clone)]
pub enum Feed {
    Row(Box<Judged>),
    Link(Link),
    /// What the stream knows of the vehicle changed.
    Vehicle(Box<Vehicle>),
    /// A watched vehicle message went silent or spoke again, with the phase the vehicle
    /// was last in: the silence alert `radd check` raises, and a gap in the header.
    Silence(Box<Silence>, Phase),
    /// The source ended (a log read to its end, a link given up); the text says how.
    End(String),
    /// The model that votes on the rows, sent before them.
    Model(Arc<Model>),
}

/// Link and input events, for the header.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    Connected(String),
    Gap(String),
    /// Damaged input, a profile set aside: anything the stream could not take as it came.
    Problem(String),
    /// The stream's clocks: a reboot, a clock outlier dropped, a frozen clock.
    Clock(String),
    /// A live link gave up reconnecting.
    Lost(String),
}

impl Feed {
    /// What the screen is told of a note of the stream; `None` for what it need not be.
    pub fn of(note: Note) -> Option<Feed> {
        Some(Feed::Link(match note {
            Note::Connected(peer) => Link::Connected(peer),
            Note::Gap(reason) => Link::Gap(reason),
            Note::Problem(p) => Link::Problem(p.to_string()),
            Note::Silence(s, phase) => return Some(Feed::Silence(Box::new(s), phase)),
            Note::Clock(text) => Link::Clock(text),
            Note::LinkLost(reason) => Link::Lost(format!("link lost: {reason}")),
            Note::Vehicle(v) => return Some(Feed::Vehicle(v)),
        }))
    }
}

/// What judges rows for the screen: radd's [`Judge`], or any function of a row.
pub trait RowJudge: Send + 'static {
    fn judge(&mut self, row: Row) -> Judged;
    /// The stream said who the vehicle is (before the row that first reflects it).
    /// Returns a line for the screen's problems when it changes how rows are judged (a
    /// profile set aside).
    fn set_vehicle(&mut self, _vehicle: &Vehicle) -> Option<String> {
        None
    }
    /// The model that votes, if any: the plot pane shows the features that drove its
    /// votes, measured as the model measures them.
    fn model(&self) -> Option<Arc<Model>> {
        None
    }
}

impl<F: FnMut(Row) -> Judged + Send + 'static> RowJudge for F {
    fn judge(&mut self, row: Row) -> Judged {
        self(row)
    }
}

impl RowJudge for Judge {
    fn judge(&mut self, row: Row) -> Judged {
        Judge::judge(self, row)
    }

    fn set_vehicle(&mut self, vehicle: &Vehicle) -> Option<String> {
        Judge::set_vehicle(self, vehicle)
    }

    fn model(&self) -> Option<Arc<Model>> {
        Judge::model(self).cloned()
    }
}

/// Rows (and link events) that may wait between the reader and the screen.
pub const FEED_CAPACITY: usize = 10_000;

/// Reads `stream` on its own thread, judges every row with `judge`, and sends rows and link
/// events down the returned channel. The thread ends at the end of the stream, when
/// `stop` is stopped, or when the receiver is dropped.
pub fn judge_source(
    mut stream: RowStream,
    stop: StopToken,
    mut judge: impl RowJudge,
) -> Receiver<Feed> {
    // Bounded, so a screen that cannot keep up (a stalled SSH session) holds the reader
    // back instead of letting rows pile up in memory; the link's own buffers then take the
    // strain, and the screen still never waits for the link.
    let (tx, rx) = mpsc::sync_channel(FEED_CAPACITY);
    let spawned = thread::Builder::new()
        .name("radd-reader".into())
        .spawn(move || {
            if let Some(model) = judge.model() {
                if tx.send(Feed::Model(model)).is_err() {
                    return;
                }
            }
            // The vehicle a note announced, for the judge before the next row.
            let vehicle = std::cell::Cell::new(None);
            let sent = for_each_row(
                &mut stream,
                &stop,
                |row| {
                    if let Some(v) = vehicle.take() {
                        if let Some(line) = judge.set_vehicle(&v) {
                            tx.send(Feed::Link(Link::Problem(line)))?;
                        }
                    }
                    tx.send(Feed::Row(Box::new(judge.judge(row))))
                },
                |note| {
                    if let Note::Vehicle(v) = &note {
                        vehicle.set(Some((**v).clone()));
                    }
                    match Feed::of(note) {
                        Some(feed) => tx.send(feed),
                        None => Ok(()),
                    }
                },
            );
            // The screen has gone, or was asked to stop: nobody waits for the summary.
            if sent.is_err() || stop.is_stopped() {
                return;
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
        let (tx2, rx2) = mpsc::sync_channel(1);
        let _ = tx2.send(Feed::End(format!("cannot start the reader thread: {e}")));
        return rx2;
    }
    rx
}
