//! Source → rows with phases: the stream every command consumes, and the one loop that
//! consumes it ([`for_each_row`]).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use crate::event::{Event, Problem, SourceStats};
use crate::landed::LandedTracker;
use crate::phase::PhaseTracker;
use crate::source::{self, OpenError, OpenOptions, Source};
use crate::stop::StopToken;
use crate::telemetry::assemble::{Assembler, AssemblerConfig, ClockStats, Notice};
use crate::telemetry::derived::Deriver;
use crate::telemetry::row::{Phase, Row};
use crate::telemetry::watchdog::Silence;
use crate::vehicle::{ArmedBy, Vehicle};

/// What the stream says besides rows, so a screen can show the link's state.
#[derive(Debug, Clone)]
pub enum Note {
    Problem(Problem),
    Connected(String),
    Gap(String),
    /// A watched vehicle message went silent (or spoke again), by the receiver's clock,
    /// with the phase the vehicle was last in.
    Silence(Silence, Phase),
    /// The stream's clocks: a reboot, a clock outlier dropped, a frozen clock.
    Clock(String),
    /// A live link gave up reconnecting; the stream ends.
    LinkLost(String),
    /// What the stream knows of the vehicle changed (it is given before the row that
    /// first reflects it).
    Vehicle(Box<Vehicle>),
}

/// What the stream yields.
#[derive(Debug, Clone)]
pub enum Item {
    Row(Box<Row>),
    Note(Note),
}

pub struct RowStream {
    source: Box<dyn Source>,
    assembler: Assembler,
    tracker: PhaseTracker,
    landed: LandedTracker,
    derived: Deriver,
    /// The boot of the last row derived from: a reboot starts the derived fields afresh.
    derived_boot: u32,
    /// Every kind of armed evidence the rows used, in the order first seen.
    armed_evidence: Vec<ArmedBy>,
    ready: VecDeque<Item>,
    scratch: Vec<Row>,
    notices: Vec<Notice>,
    ended: bool,
    rows: u64,
    link_lost: bool,
}

impl RowStream {
    pub fn new(source: Box<dyn Source>, config: AssemblerConfig) -> RowStream {
        RowStream {
            source,
            assembler: Assembler::new(config),
            tracker: PhaseTracker::new(),
            landed: LandedTracker::new(),
            derived: Deriver::default(),
            derived_boot: 0,
            armed_evidence: Vec::new(),
            ready: VecDeque::new(),
            scratch: Vec::new(),
            notices: Vec::new(),
            ended: false,
            rows: 0,
            link_lost: false,
        }
    }

    /// Opens a file or a link address and streams it at `config`'s rate.
    pub fn open(
        spec: &str,
        opts: &OpenOptions,
        config: AssemblerConfig,
    ) -> Result<RowStream, OpenError> {
        Ok(RowStream::new(source::open(spec, opts)?, config))
    }

    pub fn describe(&self) -> String {
        self.source.describe()
    }

    /// Rows per second this stream gives: the rate it was opened at, or a CSV's own.
    pub fn rows_per_second(&self) -> f64 {
        self.source
            .own_rows_per_second()
            .unwrap_or_else(|| self.assembler.rows_per_second())
    }

    pub fn stats(&self) -> SourceStats {
        self.source.stats()
    }

    /// The live link under the stream, to send on (STATUSTEXT back to the vehicle).
    pub fn link(&self) -> Option<crate::source::live::LinkHandle> {
        self.source.link()
    }

    /// Rows handed out so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// What the clocks dropped and believed (outliers, reboots, frozen clocks).
    pub fn clock_stats(&self) -> ClockStats {
        self.assembler.clock_stats()
    }

    /// Whether the stream ended because its live link gave up reconnecting (rather than
    /// the end of a file, or a stop asked for).
    pub fn link_lost(&self) -> bool {
        self.link_lost
    }

    /// The vehicle as far as the stream has said so far.
    pub fn vehicle(&self) -> &Vehicle {
        self.assembler.vehicle()
    }

    /// How the rows' armed state was known, each kind once, in the order first used.
    pub fn armed_evidence(&self) -> &[ArmedBy] {
        &self.armed_evidence
    }

    fn take_rows(&mut self) {
        for what in self.assembler.take_reports() {
            self.ready.push_back(Item::Note(Note::Problem(Problem {
                origin: self.source.describe(),
                at: crate::event::Location::None,
                what,
            })));
        }
        if self.assembler.take_vehicle_changed() {
            self.ready.push_back(Item::Note(Note::Vehicle(Box::new(
                self.assembler.vehicle().clone(),
            ))));
        }
        for mut row in self.scratch.drain(..) {
            if let Some(by) = row.armed_by {
                if !self.armed_evidence.contains(&by) {
                    self.armed_evidence.push(by);
                }
            }
            self.landed.update(&mut row, self.assembler.vehicle().kind);
            // After the landed state is settled: the pack is fitted in flight only.
            if row.boot != self.derived_boot {
                self.derived = Deriver::default();
                self.derived_boot = row.boot;
            } else if row.gap_before {
                self.derived.reset();
            }
            let motor_servos = self.assembler.motor_servos();
            let vehicle = self.assembler.vehicle();
            self.derived.derive(
                &mut row,
                motor_servos.as_deref(),
                vehicle.cells,
                vehicle.angle_max(),
            );
            self.tracker.update(&mut row, vehicle.kind);
            self.ready.push_back(Item::Row(Box::new(row)));
        }
        self.assembler.take_notices(&mut self.notices);
        let phase = self.tracker.current().unwrap_or(Phase::Initialisation);
        for n in self.notices.drain(..) {
            self.ready.push_back(Item::Note(match n {
                Notice::Silence(s) => Note::Silence(s, phase),
                Notice::Clock(text) => Note::Clock(text),
            }));
        }
    }
}

impl Iterator for RowStream {
    type Item = Item;

    fn next(&mut self) -> Option<Item> {
        loop {
            if let Some(item) = self.ready.pop_front() {
                if matches!(item, Item::Row(_)) {
                    self.rows += 1;
                }
                return Some(item);
            }
            if self.ended {
                return None;
            }
            if let Some(ev) = self.source.next_event() {
                let side = match &ev {
                    Event::Problem(p) => Some(Note::Problem(p.clone())),
                    Event::Connected { peer } => Some(Note::Connected(peer.clone())),
                    Event::Gap { reason } => Some(Note::Gap(reason.clone())),
                    Event::LinkLost { reason } => {
                        self.link_lost = true;
                        Some(Note::LinkLost(reason.clone()))
                    }
                    Event::Message(_)
                    | Event::Row(_)
                    | Event::Samples { .. }
                    | Event::Tick { .. } => None,
                };
                self.assembler.push(ev, &mut self.scratch);
                self.take_rows();
                if let Some(side) = side {
                    self.ready.push_back(Item::Note(side));
                }
            } else {
                self.ended = true;
                self.assembler.finish(&mut self.scratch);
                self.take_rows();
            }
        }
    }
}

/// The loop every face runs over a stream: each row to `on_row`, everything else to
/// `on_note`, until the stream ends, `stop` is asked for, or a callback fails (its error
/// is returned; a consumer that has gone away ends the loop that way too).
///
/// # Errors
/// The first error `on_row` or `on_note` returns.
pub fn for_each_row<E>(
    stream: &mut RowStream,
    stop: &StopToken,
    mut on_row: impl FnMut(Row) -> Result<(), E>,
    mut on_note: impl FnMut(Note) -> Result<(), E>,
) -> Result<(), E> {
    // Asked before each item is taken, so every row taken is handed on: the count the
    // summary gives is the rows printed.
    while !stop.is_stopped() {
        let Some(item) = stream.next() else {
            break;
        };
        match item {
            Item::Row(row) => on_row(*row)?,
            Item::Note(note) => on_note(note)?,
        }
    }
    Ok(())
}

/// A recorded flight as rows with phases (1 Hz), and the problems its reader reported
/// (it kept going past them).
#[derive(Debug, Clone)]
pub struct Flight {
    /// The path as given.
    pub name: String,
    pub rows: Vec<Row>,
    pub problems: Vec<String>,
    /// The vehicle as the whole log described it.
    pub vehicle: Vehicle,
}

impl Flight {
    /// Rows per second, from the median step between rows (1 when there are too few):
    /// the rate the flight was read at, or a CSV's own.
    pub fn rows_per_second(&self) -> f64 {
        let mut steps: Vec<f64> = self
            .rows
            .windows(2)
            .map(|w| w[1].t - w[0].t)
            .filter(|dt| dt.is_finite() && *dt > 0.0)
            .collect();
        if steps.is_empty() {
            return 1.0;
        }
        steps.sort_by(f64::total_cmp);
        // Row times are multiples of the period in floating point: 4.9999… is 5.
        (1000.0 / steps[steps.len() / 2]).round() / 1000.0
    }
}

/// A flight that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error(transparent)]
    Open(#[from] OpenError),
    #[error("{}: no rows", path.display())]
    NoRows {
        path: PathBuf,
        /// What the reader reported on the way.
        problems: Vec<String>,
    },
}

/// Reads a log into rows, through the same stream every command uses. Problems in the
/// input are kept, not fatal; a log with no rows is an error.
///
/// # Errors
/// The file cannot be opened or is not a log ([`ReadError::Open`]), or holds no row.
pub fn read_flight(path: &Path) -> Result<Flight, ReadError> {
    read_flight_at(path, AssemblerConfig::default().rate_hz)
}

/// [`read_flight`] with `rate_hz` rows per second (a CSV keeps its own rows).
///
/// # Errors
/// As [`read_flight`].
pub fn read_flight_at(path: &Path, rate_hz: f64) -> Result<Flight, ReadError> {
    let mut stream = RowStream::new(
        source::open_file(path, &OpenOptions::default())?,
        AssemblerConfig {
            rate_hz,
            ..AssemblerConfig::default()
        },
    );
    let mut rows = Vec::new();
    let mut problems = Vec::new();
    let never = StopToken::new();
    let _: Result<(), std::convert::Infallible> = for_each_row(
        &mut stream,
        &never,
        |row| {
            rows.push(row);
            Ok(())
        },
        |note| {
            if let Note::Problem(p) = note {
                problems.push(p.to_string());
            }
            Ok(())
        },
    );
    if rows.is_empty() {
        return Err(ReadError::NoRows {
            path: path.to_path_buf(),
            problems,
        });
    }
    Ok(Flight {
        name: path.display().to_string(),
        rows,
        problems,
        vehicle: stream.vehicle().clone(),
    })
}
