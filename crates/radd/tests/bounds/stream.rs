//! A long stream through the engine `radd check` runs, measured as it goes: the heap this
//! thread holds and the process's RSS at each tenth.
#![allow(dead_code)]

use std::io::Read;

use radd_core::judge::engine::{Engine, EngineConfig};
use radd_core::source::tlog::TlogReader;
use radd_core::stream::{Item, RowStream};
use radd_core::telemetry::AssemblerConfig;

use super::common;
use super::meter::{live, rss_kb};

/// A tlog without end (up to `limit` bytes): the fixture flight over and over, each lap's
/// record timestamps moved on by the lap's length, so the receiver clock keeps running
/// and the vehicle looks like it reboots every lap. Never materialised: one lap in memory.
pub struct Repeating {
    lap: Vec<u8>,
    stamps: Vec<usize>,
    span_us: u64,
    laps: u64,
    current: Vec<u8>,
    pos: usize,
    served: u64,
    limit: u64,
}

impl Repeating {
    fn new(path: &std::path::Path, limit: u64) -> Repeating {
        let lap = std::fs::read(path).unwrap();
        let mut stamps = Vec::new();
        let mut pos = 0;
        while pos + 10 <= lap.len() {
            stamps.push(pos);
            let flen = match lap[pos + 8] {
                0xFE => 6 + lap[pos + 9] as usize + 2,
                0xFD => {
                    10 + lap[pos + 9] as usize + 2 + if lap[pos + 10] & 1 != 0 { 13 } else { 0 }
                }
                b => panic!("fixture not clean at {pos}: {b:#x}"),
            };
            pos += 8 + flen;
        }
        let ts = |p: usize| u64::from_be_bytes(lap[p..p + 8].try_into().unwrap());
        let span_us = ts(*stamps.last().unwrap()) - ts(stamps[0]) + 1_000_000;
        Repeating {
            current: Vec::with_capacity(lap.len()),
            lap,
            stamps,
            span_us,
            laps: 0,
            pos: 0,
            served: 0,
            limit,
        }
    }
}

impl Read for Repeating {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if self.served >= self.limit {
            return Ok(0);
        }
        if self.pos == self.current.len() {
            self.current.clear();
            self.current.extend_from_slice(&self.lap);
            let shift = self.laps * self.span_us;
            for &p in &self.stamps {
                let t = u64::from_be_bytes(self.current[p..p + 8].try_into().unwrap()) + shift;
                self.current[p..p + 8].copy_from_slice(&t.to_be_bytes());
            }
            self.laps += 1;
            self.pos = 0;
        }
        let left = (self.limit - self.served) as usize;
        let n = out.len().min(self.current.len() - self.pos).min(left);
        out[..n].copy_from_slice(&self.current[self.pos..self.pos + n]);
        self.pos += n;
        self.served += n as u64;
        Ok(n)
    }
}

pub struct StreamFigures {
    pub rows: u64,
    pub bytes: u64,
    /// Heap held by this thread at each tenth of the stream.
    pub heap: Vec<isize>,
    pub rss_kb: Vec<u64>,
}

/// Streams `limit` bytes of repeated flight through the engine `radd check` runs.
pub fn check_stream(limit: u64) -> StreamFigures {
    let mut engine = Engine::new(&EngineConfig {
        model: Some(common::builtin_model()),
        ..EngineConfig::default()
    })
    .unwrap();
    let input = Repeating::new(&common::fixtures().join("sitl/normal_01.tlog"), limit);
    let reader = TlogReader::new("repeated normal_01".into(), input, None);
    let mut stream = RowStream::new(Box::new(reader), AssemblerConfig::default());
    let base = live();
    let mut heap = Vec::new();
    let mut rss = Vec::new();
    let mut next_mark = limit / 10;
    let mut rows = 0;
    let mut alerts = 0u64;
    while let Some(item) = stream.next() {
        if let Item::Row(row) = item {
            rows += 1;
            let (judged, change) = engine.step(*row);
            // What `radd check` writes per row; kept alive no longer than it is there.
            let _ = std::hint::black_box(serde_json::to_vec(&radd::report::json::JudgedLine {
                judged: &judged,
                file: None,
            }));
            alerts += u64::from(change.is_some());
        }
        if stream.stats().bytes >= next_mark {
            heap.push(live() - base);
            rss.extend(rss_kb());
            next_mark += limit / 10;
        }
    }
    std::hint::black_box(alerts);
    StreamFigures {
        rows,
        bytes: stream.stats().bytes,
        heap,
        rss_kb: rss,
    }
}

pub fn assert_flat(f: &StreamFigures) {
    assert!(f.heap.len() >= 9, "{:?}", f.heap);
    // After the first tenth (the model and the first laps' caches are warm), the heap
    // must not grow with the stream.
    let early = f.heap[1..4].iter().copied().max().unwrap();
    let late = f.heap[f.heap.len() - 3..].iter().copied().max().unwrap();
    assert!(
        late <= early + 256 * 1024,
        "heap grows with the stream: {:?} (bytes read {})",
        f.heap,
        f.bytes
    );
}
