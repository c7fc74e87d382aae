//! Soak: radd tails a recorded flight served over TCP on loopback, at a speed-up, while
//! the server cuts the connection every few seconds of flight and sends a burst of
//! malformed frames (bad CRC, random bytes, a header claiming the longest payload) in the
//! middle of every stretch. radd must reconnect after every cut, count every intact frame
//! the server sent, keep its memory flat, and the live screen (ratatui TestBackend, the
//! real `radd_tui::render`) must keep drawing.
//!
//! By default a short version runs (60 s of flight at 10×, 10 cuts, ~10 s). The full one
//! (10 min of flight, 100 cuts) runs with `RADD_SOAK_FULL=1`:
//! `RADD_SOAK_FULL=1 cargo test --test soak -- --nocapture`
//!
//! Cuts are clean closes (the server shuts its side down and waits for radd to close),
//! so every byte written before a cut is delivered: a frame lost there would be radd's.

use crate::common;

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener};
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

use radd_core::StopToken;
use radd_core::event::Event;
use radd_core::judge::engine::{EngineConfig, Judge};
use radd_core::judge::window as decide;
use radd_core::source::live::LinkOptions;
use radd_core::source::tlog::TlogReader;
use radd_core::source::{self, OpenOptions, Source};
use radd_core::stream::{RowStream, for_each_row};
use radd_core::telemetry::AssemblerConfig;
use radd_tui::{App, Feed, Link, Mode, Options, Theme};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

const FLIGHT: &str = "sitl/normal_07.tlog";
/// Rows the screen keeps: small, so the soak also shows the history bound holding.
const HISTORY: usize = 200;

#[derive(Clone, Copy)]
struct Plan {
    flight_s: f64,
    speed: f64,
    cuts: usize,
}

/// The recorded frames of the flight, with their receive times (µs).
fn frames() -> Vec<(u64, Vec<u8>)> {
    let path = common::fixtures().join(FLIGHT);
    let mut r = TlogReader::open(&path, None).unwrap().keep_frames();
    let mut out = Vec::new();
    while let Some(ev) = r.next_event() {
        if let Event::Message(m) = ev {
            out.push((m.recv_us, r.last_frame().to_vec()));
        }
    }
    out
}

/// Bytes that must not be taken for frames: a valid frame with its CRC broken, random
/// bytes without a frame start, and a MAVLink 2 header claiming 255 bytes of payload
/// followed by garbage. Deterministic, so a run is repeatable.
fn burst(valid: &[u8], seed: &mut u32) -> Vec<u8> {
    let mut out = valid.to_vec();
    let signed = out[0] == 0xFD && out[2] & 1 != 0;
    let crc_hi = out.len() - if signed { 14 } else { 1 };
    out[crc_hi] ^= 0x5A;
    let mut rand = || {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 17;
        *seed ^= *seed << 5;
        let b = *seed as u8;
        if b == 0xFD || b == 0xFE { 0x00 } else { b }
    };
    for _ in 0..300 {
        out.push(rand());
    }
    // HEARTBEAT (id 0) with the signature flag: the longest frame a header can announce.
    out.extend_from_slice(&[0xFD, 0xFF, 0x01, 0, 0, 1, 1, 0, 0, 0]);
    for _ in 0..200 {
        out.push(rand());
    }
    out
}

struct Served {
    intact: u64,
    malformed_bytes: u64,
    connections: usize,
}

/// Serves `plan.flight_s` seconds of flight (the recording looped if it is shorter), paced
/// by the recorded times at `plan.speed`, in `plan.cuts + 1` connections.
fn serve(listener: &TcpListener, plan: &Plan) -> Served {
    let frames = frames();
    let lap_us = frames.last().unwrap().0 - frames[0].0 + 1_000_000;
    let total_us = (plan.flight_s * 1e6) as u64;
    let stretch_us = total_us / (plan.cuts as u64 + 1);
    let start = Instant::now();
    let mut served = Served {
        intact: 0,
        malformed_bytes: 0,
        connections: 0,
    };
    let mut seed = 0x2545_F491;
    let mut i = 0usize;
    let mut flight_us = 0u64;
    for k in 0..=plan.cuts {
        let (mut conn, _) = listener.accept().unwrap();
        served.connections += 1;
        // What radd sends (heartbeats, stream requests) is read and dropped, so the close
        // is clean: unread data would turn it into a reset that could lose frames in flight.
        let mut rx = conn.try_clone().unwrap();
        rx.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let drain = thread::spawn(move || {
            let mut sink = [0u8; 4096];
            while matches!(rx.read(&mut sink), Ok(n) if n > 0) {}
        });
        let end_us = (k as u64 + 1) * stretch_us;
        let burst_at = end_us - stretch_us / 2;
        let mut burst_sent = false;
        while flight_us < end_us {
            let (t, frame) = &frames[i % frames.len()];
            flight_us = (i / frames.len()) as u64 * lap_us + (t - frames[0].0);
            let due = Duration::from_secs_f64(flight_us as f64 / 1e6 / plan.speed);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                if wait > Duration::from_millis(2) {
                    thread::sleep(wait);
                }
            }
            if !burst_sent && flight_us >= burst_at {
                let junk = burst(frame, &mut seed);
                served.malformed_bytes += junk.len() as u64;
                conn.write_all(&junk).unwrap();
                burst_sent = true;
            }
            conn.write_all(frame).unwrap();
            served.intact += 1;
            i += 1;
        }
        conn.shutdown(Shutdown::Write).unwrap();
        drain.join().unwrap();
    }
    served
}

fn rss_kb(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap()
}

#[test]
fn tails_a_flaky_link_without_losing_frames_or_memory() {
    let full = std::env::var("RADD_SOAK_FULL").as_deref() == Ok("1");
    let plan = if full {
        Plan {
            flight_s: 600.0,
            speed: 10.0,
            cuts: 100,
        }
    } else {
        Plan {
            flight_s: 60.0,
            speed: 10.0,
            cuts: 10,
        }
    };
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let server = thread::spawn(move || serve(&listener, &plan));

    let opts = OpenOptions {
        link: LinkOptions {
            // When the server is gone for good, end instead of retrying.
            give_up_after: Some(Duration::from_secs(2)),
            ..LinkOptions::default()
        },
        ..OpenOptions::default()
    };
    let address = format!("tcp:127.0.0.1:{port}");
    let source = source::open(&address, &opts).unwrap();
    let mut judge = Judge::new(&EngineConfig {
        model: Some(crate::common::builtin_model()),
        ..EngineConfig::default()
    })
    .unwrap();

    // The reading side as `radd tail` runs it: rows judged on their own thread, sent to
    // the screen over a channel.
    let (tx, feed) = mpsc::channel();
    let reader = thread::spawn(move || {
        let mut stream = RowStream::new(source, AssemblerConfig::default());
        let _ = for_each_row(
            &mut stream,
            &StopToken::new(),
            |row| tx.send(Feed::Row(Box::new(judge.judge(row)))),
            |note| match Feed::of(note) {
                Some(feed) => tx.send(feed),
                None => Ok(()),
            },
        );
        let _ = tx.send(Feed::End("link ended".into()));
        (stream.rows(), stream.stats())
    });

    let mut app = App::new(Options {
        mode: Mode::Live,
        source: address.clone(),
        window: decide::default_window(),
        theme: Theme::builtin("dark").unwrap(),
        no_color: false,
        history: HISTORY,
        link: None,
        bell: false,
    });
    let mut term = Terminal::new(TestBackend::new(120, 40)).unwrap();
    let (mut draws, mut rows_seen, mut connects, mut problems) = (0u64, 0u64, 0u64, 0u64);
    let mut rss = Vec::new();
    let wall = Instant::now();
    for f in &feed {
        match &f {
            Feed::Row(_) => rows_seen += 1,
            Feed::Link(Link::Connected(_)) => connects += 1,
            Feed::Link(Link::Problem(_)) => problems += 1,
            _ => {}
        }
        let is_row = matches!(f, Feed::Row(_));
        app.push(f);
        if is_row {
            app.refresh();
            term.draw(|frame| radd_tui::render(frame, &mut app))
                .unwrap();
            draws += 1;
            rss.push(rss_kb("VmRSS:"));
        }
    }
    let (rows, stats) = reader.join().unwrap();
    let served = server.join().unwrap();
    // VmHWM is updated lazily by the kernel; the samples may have seen more.
    let peak_kb = rss_kb("VmHWM:").max(rss.iter().copied().max().unwrap_or(0));

    // Memory: after the first tenth (caches warm), the last third's largest RSS is within
    // a small margin of the first third's.
    let warm = &rss[rss.len() / 10..];
    let third = warm.len() / 3;
    let early = *warm[..third].iter().max().unwrap();
    let late = *warm[warm.len() - third..].iter().max().unwrap();
    println!(
        "soak: {} s of flight at {}×, {} cuts in {:.1} s wall; reconnects {}, connections {}; \
         frames sent {} received {} (bad CRC {}, skipped bytes {}, malformed bytes sent {}); \
         rows {} drawn {}; problems {}; RSS early max {} kB, late max {} kB, peak {} kB",
        plan.flight_s,
        plan.speed,
        plan.cuts,
        wall.elapsed().as_secs_f64(),
        stats.reconnects,
        served.connections,
        served.intact,
        stats.frames,
        stats.bad_crc,
        stats.skipped_bytes,
        served.malformed_bytes,
        rows,
        draws,
        problems,
        early,
        late,
        peak_kb
    );
    assert_eq!(stats.reconnects, plan.cuts as u64, "a reconnect per cut");
    assert_eq!(connects, plan.cuts as u64 + 1, "a Connected per connection");
    assert_eq!(stats.frames, served.intact, "every intact frame received");
    assert!(
        stats.bad_crc >= plan.cuts as u64 && stats.skipped_bytes >= served.malformed_bytes,
        "the bursts were seen as junk: {stats:?}"
    );
    assert_eq!(stats.undecodable, 0);
    // 1 Hz rows over the flight, less what falls in the reconnect gaps.
    assert!(
        rows as f64 > plan.flight_s * 0.8,
        "{rows} rows for {} s",
        plan.flight_s
    );
    assert_eq!(draws, rows, "the screen drew every row");
    assert_eq!(rows_seen, rows);
    assert_eq!(app.len(), HISTORY.min(rows as usize), "history bound");
    assert_eq!(app.dropped(), rows.saturating_sub(HISTORY as u64));
    assert!(
        late <= early + 8 * 1024,
        "RSS grew: early {early} kB, late {late} kB"
    );
    // The last frame drawn still shows the link's address in the header.
    let screen: String = term
        .backend()
        .buffer()
        .content()
        .iter()
        .map(ratatui::buffer::Cell::symbol)
        .collect();
    assert!(screen.contains(&format!("127.0.0.1:{port}")), "{screen}");
}
