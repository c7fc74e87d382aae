//! Source → rows with phases: the stream every command consumes.

use std::collections::VecDeque;

use crate::ingest::{Event, Problem, Source, SourceStats};
use crate::phase::PhaseTracker;
use crate::telemetry::{Assembler, AssemblerConfig, Row};

/// What the stream yields besides rows, so a screen can show the link's state.
#[derive(Debug, Clone)]
pub enum Item {
    Row(Box<Row>),
    Problem(Problem),
    Connected(String),
    Gap(String),
}

pub struct RowStream {
    source: Box<dyn Source>,
    assembler: Assembler,
    tracker: PhaseTracker,
    ready: VecDeque<Item>,
    scratch: Vec<Row>,
    ended: bool,
    rows: u64,
}

impl RowStream {
    pub fn new(source: Box<dyn Source>, config: AssemblerConfig) -> RowStream {
        RowStream {
            source,
            assembler: Assembler::new(config),
            tracker: PhaseTracker::new(),
            ready: VecDeque::new(),
            scratch: Vec::new(),
            ended: false,
            rows: 0,
        }
    }

    pub fn describe(&self) -> String {
        self.source.describe()
    }

    pub fn stats(&self) -> SourceStats {
        self.source.stats()
    }

    /// The live link under the stream, to send on (STATUSTEXT back to the vehicle).
    pub fn link(&self) -> Option<crate::ingest::live::LinkHandle> {
        self.source.link()
    }

    /// Rows produced so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn take_rows(&mut self) {
        for mut row in self.scratch.drain(..) {
            self.tracker.update(&mut row);
            self.rows += 1;
            self.ready.push_back(Item::Row(Box::new(row)));
        }
    }
}

impl Iterator for RowStream {
    type Item = Item;

    fn next(&mut self) -> Option<Item> {
        loop {
            if let Some(item) = self.ready.pop_front() {
                return Some(item);
            }
            if self.ended {
                return None;
            }
            match self.source.next_event() {
                Some(ev) => {
                    let side = match &ev {
                        Event::Problem(p) => Some(Item::Problem(p.clone())),
                        Event::Connected { peer } => Some(Item::Connected(peer.clone())),
                        Event::Gap { reason } => Some(Item::Gap(reason.clone())),
                        Event::Message(_) | Event::Row(_) | Event::Samples { .. } => None,
                    };
                    self.assembler.push(ev, &mut self.scratch);
                    self.take_rows();
                    if let Some(side) = side {
                        self.ready.push_back(side);
                    }
                }
                None => {
                    self.ended = true;
                    self.assembler.finish(&mut self.scratch);
                    self.take_rows();
                }
            }
        }
    }
}
