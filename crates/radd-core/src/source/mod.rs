//! Every input radd reads — recorded tlogs, live links, DataFlash logs, the paper's CSV —
//! becomes one stream of [`Event`]s from a [`Source`].

pub mod csv;
pub mod dataflash;
pub mod frame;
pub mod input;
pub mod live;
pub mod open;
pub mod tlog;
pub mod window;

pub use input::{Input, display_name};
pub use open::{FileKind, OpenError, OpenOptions, open, open_file, sniff};

use crate::event::{Event, SourceStats};

/// A stream of events. `next_event` blocks until something happens; `None` is the end.
pub trait Source: Send {
    fn next_event(&mut self) -> Option<Event>;
    /// A short, safe name for the source (file name or address).
    fn describe(&self) -> String;
    fn stats(&self) -> SourceStats;
    /// Rows per second of a source that brings its own rows (a CSV), which the row rate
    /// does not rebucket; `None` for telemetry the assembler makes rows of.
    fn own_rows_per_second(&self) -> Option<f64> {
        None
    }
    /// Sending side of a live link (to answer the vehicle); `None` for files.
    fn link(&self) -> Option<live::handle::LinkHandle> {
        None
    }
}
