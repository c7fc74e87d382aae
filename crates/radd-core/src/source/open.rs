//! Opening a source: a file is recognised by its first bytes (its extension only when
//! those are damaged), an address names a live link.

use std::path::{Path, PathBuf};

use super::input::{Input, display_name, is_stdin};
use super::{Source, csv, dataflash, live, tlog};
use crate::stop::StopToken;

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
    /// Ends follow mode and live links when stopped.
    pub stop: StopToken,
    /// Ids, heartbeat, stream requests and reconnection of live links.
    pub link: live::LinkOptions,
}

/// Error opening a source: names what could not be opened and why.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    // The I/O error is part of the message, not a separate cause, so it is printed once.
    #[error("{path}: {err}")]
    Io { path: PathBuf, err: std::io::Error },
    #[error(transparent)]
    Link(#[from] live::LinkError),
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
        return Ok(Box::new(live::open_link(spec, &opts.link, &opts.stop)?));
    }
    open_file(Path::new(spec), opts)
}

/// How many first bytes the format is told from.
const SNIFF_LEN: usize = 4096;

/// Opens a recorded log (`-` is stdin), telling its format from its first bytes, which
/// the reader then reads again from the same buffer: a pipe, FIFO or process
/// substitution is read exactly as the file would be.
///
/// # Errors
/// The path cannot be opened or read, the input is empty, or it is no log radd reads.
pub fn open_file(path: &Path, opts: &OpenOptions) -> Result<Box<dyn Source>, OpenError> {
    let io = |err| OpenError::Io {
        path: path.to_path_buf(),
        err,
    };
    let mut input = Input::open(path).map_err(io)?;
    let head = input.peek(SNIFF_LEN).map_err(io)?.to_vec();
    if head.is_empty() && !opts.follow {
        return Err(OpenError::Format {
            path: path.to_path_buf(),
            what: if is_stdin(path) {
                "stdin is empty".into()
            } else {
                "the file is empty".into()
            },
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
    let name = display_name(path);
    match kind {
        Some(FileKind::Tlog) => {
            let follow = if opts.follow {
                Some(tlog::Follow::new(
                    opts.stop.clone(),
                    input
                        .is_regular()
                        .then(|| input.try_clone_file().ok())
                        .flatten(),
                ))
            } else {
                None
            };
            Ok(Box::new(tlog::TlogReader::new(name, input, follow)))
        }
        Some(FileKind::Csv) => Ok(Box::new(csv::CsvReader::new(name, input).map_err(io)?)),
        Some(FileKind::DataFlash) => {
            let start = dataflash::arming_start_of(&input);
            Ok(Box::new(
                dataflash::DataFlashReader::new(name, input).with_start(start),
            ))
        }
        None => Err(OpenError::Format {
            path: path.to_path_buf(),
            what: "not a telemetry log: neither a tlog, a DataFlash log nor a CSV with a header"
                .into(),
        }),
    }
}
