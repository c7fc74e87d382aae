//! Every input radd reads — recorded tlogs, live links, DataFlash logs, the paper's CSV —
//! becomes one stream of [`Event`]s from a [`Source`].

pub mod csv;
pub mod dataflash;
pub mod frame;
pub mod live;
pub mod tlog;

use std::fmt;
use std::path::{Path, PathBuf};

use mavlink::dialects::ardupilotmega::MavMessage;

use crate::telemetry::Row;

/// A decoded MAVLink message with its sender and the receiver's clock.
#[derive(Debug, Clone)]
pub struct TimedMessage {
    /// Receiver's clock, µs since the Unix epoch (the tlog record timestamp, or the time a
    /// live frame arrived).
    pub recv_us: u64,
    pub sysid: u8,
    pub compid: u8,
    pub msg: MavMessage,
}

/// A recoverable problem in the input: what was wrong and where. Reading goes on.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// File name or link address.
    pub origin: String,
    /// Where in the input: a byte offset, a line, a time.
    pub at: Location,
    pub what: String,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Location {
    Byte(u64),
    Line(u64),
    None,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.at {
            Location::Byte(b) => write!(f, "{}: byte {}: {}", self.origin, b, self.what),
            Location::Line(l) => write!(f, "{}: line {}: {}", self.origin, l, self.what),
            Location::None => write!(f, "{}: {}", self.origin, self.what),
        }
    }
}

/// What a source yields.
// Messages are the hot path (a million a second): boxing each would cost an allocation
// apiece, for a variant that is moved once.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Event {
    Message(TimedMessage),
    /// A source that already delivers rows (the paper's CSV).
    Row(Box<Row>),
    /// What one record of a non-MAVLink log said (DataFlash), already in the row's terms,
    /// at vehicle time `t` (s since boot) and receiver time `recv_t` (s).
    Samples {
        t: f64,
        recv_t: f64,
        samples: Vec<crate::telemetry::assemble::Sample>,
    },
    /// Data may be missing from here: the link dropped, or bytes were skipped.
    Gap {
        reason: String,
    },
    /// A live link is (re)connected.
    Connected {
        peer: String,
    },
    Problem(Problem),
}

/// Counters every source keeps, for the summary line and the TUI header.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SourceStats {
    pub bytes: u64,
    pub frames: u64,
    pub bad_crc: u64,
    pub unknown: u64,
    pub undecodable: u64,
    pub skipped_bytes: u64,
    pub reconnects: u64,
}

/// A stream of events. `next_event` blocks until something happens; `None` is the end.
pub trait Source: Send {
    fn next_event(&mut self) -> Option<Event>;
    /// A short, safe name for the source (file name or address).
    fn describe(&self) -> String;
    fn stats(&self) -> SourceStats;
    /// Sending side of a live link (to answer the vehicle); `None` for files.
    fn link(&self) -> Option<live::LinkHandle> {
        None
    }
}

/// The kind of a recorded file, found from its first bytes rather than its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    Tlog,
    DataFlash,
    Csv,
}

/// Options that apply when a source is opened.
#[derive(Debug, Clone, Default)]
pub struct OpenOptions {
    /// Keep reading a file that is still being written.
    pub follow: bool,
    /// Do not ask a live vehicle for streams (no SET_MESSAGE_INTERVAL/REQUEST_DATA_STREAM).
    pub no_request: bool,
    /// Ids, heartbeat and reconnection of live links.
    pub link: live::LinkOptions,
}

/// Error opening a source: names what could not be opened and why.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    // The I/O error is part of the message, not a separate cause, so it is printed once.
    #[error("{path}: {err}")]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{0}")]
    Address(String),
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
}

/// Looks at a file's first bytes and says which reader understands it.
pub fn sniff(head: &[u8]) -> Option<FileKind> {
    if head.len() >= 3 && head[0] == 0xA3 && head[1] == 0x95 {
        return Some(FileKind::DataFlash);
    }
    if head.len() >= 9 && (head[8] == 0xFE || head[8] == 0xFD) {
        return Some(FileKind::Tlog);
    }
    let text = head
        .iter()
        .take(4096)
        .all(|&b| b == b'\n' || b == b'\r' || b == b'\t' || (0x20..0x7f).contains(&b));
    if text && head.contains(&b',') {
        return Some(FileKind::Csv);
    }
    None
}

/// Opens a file or a link address (`tcp:`, `tcpin:`, `udpin:`, `udpout:`, `serial:`).
pub fn open(spec: &str, opts: &OpenOptions) -> Result<Box<dyn Source>, OpenError> {
    if live::is_address(spec) {
        return live::open(spec, opts);
    }
    open_file(Path::new(spec), opts)
}

pub fn open_file(path: &Path, opts: &OpenOptions) -> Result<Box<dyn Source>, OpenError> {
    let io = |err| OpenError::Io {
        path: path.to_path_buf(),
        err,
    };
    let mut head = vec![0u8; 4096];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(io)?;
        let mut n = 0;
        loop {
            let k = f.read(&mut head[n..]).map_err(io)?;
            if k == 0 {
                break;
            }
            n += k;
            if n == head.len() {
                break;
            }
        }
        n
    };
    head.truncate(n);
    if n == 0 && !opts.follow {
        return Err(OpenError::Format {
            path: path.to_path_buf(),
            what: "the file is empty".into(),
        });
    }
    let kind = sniff(&head).or_else(|| {
        // A tlog that starts with junk still has its extension to go by.
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("tlog") => Some(FileKind::Tlog),
            Some("csv") => Some(FileKind::Csv),
            Some("bin") => Some(FileKind::DataFlash),
            _ => None,
        }
    });
    match kind {
        Some(FileKind::Tlog) => Ok(Box::new(
            tlog::TlogSource::open(path, opts.follow).map_err(io)?,
        )),
        Some(FileKind::Csv) => Ok(Box::new(csv::CsvSource::open(path).map_err(io)?)),
        Some(FileKind::DataFlash) => Ok(Box::new(
            dataflash::DataFlashSource::open(path).map_err(io)?,
        )),
        None => Err(OpenError::Format {
            path: path.to_path_buf(),
            what: "not a telemetry log: neither a tlog, a DataFlash log nor a CSV with a header"
                .into(),
        }),
    }
}
