//! `radd replay`: serves a recorded flight as a live MAVLink stream, at its own pace or
//! faster — for demos, training, and radd's own live tests. Frames go out exactly as they
//! were recorded (the vehicle's ids, sequence numbers and CRCs).

use std::path::Path;
use std::thread;
use std::time::{Duration, Instant};

use crate::ingest::live::{self, LinkOptions};
use crate::ingest::tlog::TlogReader;
use crate::ingest::{Event, FileKind, OpenOptions, Source, sniff};

#[derive(Debug, Clone, Copy)]
pub struct ReplayOptions {
    /// 1 = the flight's own pace; 10 = ten times faster.
    pub speed: f64,
    /// Start again from the beginning at the end.
    pub looped: bool,
}

#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct ReplayStats {
    pub sent: u64,
    /// Frames that fell due while no client was connected (a vehicle's radio does not wait).
    pub dropped: u64,
    pub passes: u64,
}

/// Serves `log` on `address` (a `tcpin:`/`udpout:`… address) until it ends (or, with
/// `looped`, until Ctrl-C). Playback starts when the first client connects.
pub fn serve(
    log: &Path,
    address: &str,
    opts: ReplayOptions,
    mut on_event: impl FnMut(&str),
) -> anyhow::Result<ReplayStats> {
    if !(opts.speed.is_finite() && opts.speed > 0.0) {
        anyhow::bail!("the speed must be a positive number, not {}", opts.speed);
    }
    let head = read_head(log)?;
    match sniff(&head) {
        Some(FileKind::Tlog) => {}
        Some(FileKind::DataFlash) => anyhow::bail!(
            "{}: replay serves telemetry logs (.tlog); a DataFlash log has no MAVLink frames to serve",
            log.display()
        ),
        _ if log
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("tlog")) => {}
        _ => anyhow::bail!("{}: not a telemetry log (.tlog)", log.display()),
    }
    let link_opts = OpenOptions {
        follow: false,
        no_request: true,
        // radd plays the vehicle here: no ground-station heartbeat, and clients may come and go.
        link: LinkOptions {
            heartbeat: false,
            give_up_after: None,
            // A client that only listens is still connected.
            silence: None,
            ..LinkOptions::default()
        },
    };
    let mut source = live::open_link(address, &link_opts)?;
    let handle = source.handle();
    // The link's receive side must be drained, or it would stall; what clients say is
    // only reported.
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = thread::spawn(move || {
        while let Some(ev) = source.next_event() {
            let note = match ev {
                Event::Connected { peer } => Some(format!("client connected: {peer}")),
                Event::Gap { reason } => Some(format!("client gone: {reason}")),
                _ => None,
            };
            if let Some(n) = note {
                if tx.send(n).is_err() {
                    break;
                }
            }
            if crate::stop_requested() {
                break;
            }
        }
    });
    let mut stats = ReplayStats::default();
    on_event(&format!(
        "serving {} on {address}; waiting for a client",
        log.display()
    ));
    while !handle.is_connected() {
        if crate::stop_requested() {
            return Ok(stats);
        }
        for n in rx.try_iter() {
            on_event(&n);
        }
        thread::sleep(Duration::from_millis(20));
    }
    'passes: loop {
        let mut tlog = TlogReader::open(log, false)?.keep_frames();
        let start = Instant::now();
        let mut first_us: Option<u64> = None;
        while let Some(ev) = tlog.next_event() {
            for n in rx.try_iter() {
                on_event(&n);
            }
            if crate::stop_requested() {
                break 'passes;
            }
            let Event::Message(m) = ev else { continue };
            let first = *first_us.get_or_insert(m.recv_us);
            let due =
                Duration::from_secs_f64(m.recv_us.saturating_sub(first) as f64 / 1e6 / opts.speed);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                thread::sleep(wait);
            }
            match handle.send_raw(tlog.last_frame()) {
                Ok(()) => stats.sent += 1,
                Err(_) => stats.dropped += 1,
            }
        }
        stats.passes += 1;
        if !opts.looped {
            break;
        }
    }
    // Give the link thread a moment to write out what is queued before the link closes.
    thread::sleep(Duration::from_millis(200));
    // The link lives in the reader thread; replay is the whole process's job, so ending it
    // is ending the process's loops.
    crate::request_stop();
    let _ = reader.join();
    Ok(stats)
}

fn read_head(path: &Path) -> anyhow::Result<Vec<u8>> {
    use std::io::Read;
    let mut f =
        std::fs::File::open(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let mut head = vec![0u8; 64];
    let n = f
        .read(&mut head)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    head.truncate(n);
    Ok(head)
}
