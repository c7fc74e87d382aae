//! Resource bounds: hostile lengths, nesting and sizes never make radd allocate more than
//! the input's unit (a frame, a record, a capped file) can hold, and a long stream runs in
//! flat memory.
//!
//! Bounds tested elsewhere (not repeated here):
//! - a CSV line of 10 MB: `tests/ingest_bad_input.rs`
//!   `csv_line_of_10_mb_is_skipped_and_the_rows_around_it_kept` (the line is dropped as it
//!   streams past, never buffered: `ingest::csv::BoundedLines`);
//! - the TUI's row history: `tui::app` test `history_is_bounded_and_dropped_rows_are_counted`,
//!   and the soak test (`tests/soak.rs`) checks it on a live link;
//! - listening addresses default to loopback and warn on all interfaces: `ingest::live::addr`
//!   test `listening_defaults_to_loopback_and_warns_on_all_interfaces` and
//!   `tests/live_links.rs` `listening_on_all_interfaces_warns_first`;
//! - the live framer's buffer never holds more than a frame of pending bytes whatever the
//!   length byte says: `ingest::live::framer` tests.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::{Cursor, Read};

use radd::engine::{Engine, EngineConfig};
use radd::ingest::dataflash::DataFlashReader;
use radd::ingest::tlog::TlogReader;
use radd::ingest::{Event, Source};
use radd::pipeline::{Item, RowStream};
use radd::rules::RuleSet;
use radd::telemetry::AssemblerConfig;

// ---- a per-thread allocation meter ----
//
// Tests run on parallel threads; counting per thread keeps each test's figures its own.
// Memory freed on another thread than the one that allocated it is rare in these paths and
// would only make the figures look larger.

struct Meter;

thread_local! {
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn note(delta: isize) {
    // `try_with`: the thread-locals may already be gone while a thread is torn down.
    let _ = LIVE.try_with(|l| {
        let v = l.get() + delta;
        l.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

unsafe impl GlobalAlloc for Meter {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            note(layout.size() as isize);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        note(-(layout.size() as isize));
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            note(new_size as isize - layout.size() as isize);
        }
        p
    }
}

#[global_allocator]
static METER: Meter = Meter;

fn live() -> isize {
    LIVE.with(Cell::get)
}

/// Runs `f` and returns what it returned and the most heap it held at once beyond what
/// was live when it started.
fn peak_during<T>(f: impl FnOnce() -> T) -> (T, isize) {
    let base = live();
    PEAK.with(|p| p.set(base));
    let out = f();
    (out, PEAK.with(Cell::get) - base)
}

fn rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

// ---- oversized length fields ----

/// Records whose frames all claim the longest payload (length byte 0xFF, MAVLink 2 with
/// the signature flag) followed by garbage, `n` bytes in all.
fn hostile_tlog(n: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(n);
    let mut x: u32 = 0x1234_5678;
    while out.len() < n {
        out.extend_from_slice(&1_700_000_000_000_000u64.to_be_bytes());
        out.extend_from_slice(&[0xFD, 0xFF, 0x01, 0, 0, 1, 1, 0xFF, 0xFF, 0xFF]);
        for _ in 0..40 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            out.push(x as u8);
        }
    }
    out.truncate(n);
    out
}

fn read_all(mut source: impl Source) -> (u64, Vec<Event>) {
    let mut problems = Vec::new();
    let mut messages = 0;
    while let Some(ev) = source.next_event() {
        match ev {
            Event::Message(_) => messages += 1,
            Event::Problem(_) => problems.push(ev),
            _ => {}
        }
    }
    (messages, problems)
}

#[test]
fn tlog_length_bytes_of_0xff_never_allocate_beyond_the_reader_buffer() {
    let small = hostile_tlog(1 << 20);
    let large = hostile_tlog(8 << 20);
    let mut peaks = Vec::new();
    for bytes in [small, large] {
        let len = bytes.len();
        let input = Cursor::new(bytes);
        let ((messages, problems), peak) =
            peak_during(|| read_all(TlogReader::new("hostile.tlog".into(), input, false)));
        assert_eq!(messages, 0, "garbage is not messages");
        // Junk runs are reported as one problem each, not one per byte.
        assert!(
            !problems.is_empty() && problems.len() < 1000,
            "{}",
            problems.len()
        );
        assert!(
            peak < 512 * 1024,
            "{len} hostile bytes made the reader hold {peak} bytes"
        );
        peaks.push(peak);
    }
    assert!(
        (peaks[1] - peaks[0]).abs() < 64 * 1024,
        "memory grows with the input: {peaks:?}"
    );
}

#[test]
fn a_valid_tlog_after_hostile_lengths_is_read_whole() {
    let clean = std::fs::read(common::fixtures().join("real/rust-mavlink-sub.tlog")).unwrap();
    let (clean_messages, _) = read_all(TlogReader::new(
        "clean".into(),
        Cursor::new(clean.clone()),
        false,
    ));
    let mut bytes = hostile_tlog(300_000);
    bytes.extend_from_slice(&clean);
    let (messages, problems) = read_all(TlogReader::new("mixed".into(), Cursor::new(bytes), false));
    assert_eq!(messages, clean_messages, "{problems:?}");
}

/// A DataFlash FMT record: type, declared length, name, format, columns.
fn fmt(ty: u8, len: u8, name: &str, format: &str, cols: &str) -> Vec<u8> {
    let mut r = vec![0xA3, 0x95, 0x80, ty, len];
    for (text, n) in [(name, 4), (format, 16), (cols, 64)] {
        let mut f = text.as_bytes().to_vec();
        f.resize(n, 0);
        r.extend(f);
    }
    r
}

#[test]
fn dataflash_formats_claiming_impossible_lengths_are_bounded() {
    let mut log = Vec::new();
    // Length 255 for a format that is 3 + 16 × 64 bytes long (16 `Z` columns).
    log.extend(fmt(
        200,
        255,
        "HUGE",
        "ZZZZZZZZZZZZZZZZ",
        "a,b,c,d,e,f,g,h,i,j,k,l,m,n,o,p",
    ));
    // Lengths shorter than the header, and zero.
    log.extend(fmt(201, 2, "TINY", "B", "a"));
    log.extend(fmt(202, 0, "ZERO", "", ""));
    // Length 255 for a single-byte format, then records of that type that really are 255.
    log.extend(fmt(203, 255, "LONG", "B", "a"));
    for ty in [200u8, 201, 202, 203] {
        for _ in 0..2000 {
            let mut rec = vec![0xA3, 0x95, ty];
            rec.resize(255, 0xFF);
            log.extend(rec);
        }
    }
    let len = log.len();
    let ((_, problems), peak) =
        peak_during(|| read_all(DataFlashReader::new("hostile.bin".into(), Cursor::new(log))));
    assert!(
        problems
            .iter()
            .any(|p| matches!(p, Event::Problem(p) if p.what.contains("impossible length"))),
        "{problems:?}"
    );
    assert!(
        peak < 1 << 20,
        "{len} bytes of hostile DataFlash made the reader hold {peak} bytes"
    );
}

// ---- nested and huge configuration files ----

fn nested_arrays(depth: usize) -> String {
    format!("x = {}1{}\n", "[".repeat(depth), "]".repeat(depth))
}

fn nested_tables(depth: usize) -> String {
    format!("x = {}1{}\n", "{a = ".repeat(depth), "}".repeat(depth))
}

/// Runs `f` on a thread with a small stack, so that unbounded recursion would fail here
/// (as a stack overflow aborting the test binary) rather than pass by luck on a big stack.
fn on_small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(1 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap()
}

#[test]
fn deeply_nested_rules_toml_is_a_clear_error() {
    for text in [nested_arrays(100_000), nested_tables(100_000)] {
        let err = on_small_stack(move || {
            RuleSet::from_toml_str("nested.toml", &text)
                .err()
                .map(|e| e.to_string())
        })
        .expect("refused");
        assert!(
            err.contains("nested.toml:1:") && err.contains("recursion limit"),
            "{err}"
        );
    }
}

#[test]
fn deeply_nested_manifest_is_a_clear_error() {
    let path = common::fixtures().join("nested.toml");
    for text in [nested_arrays(100_000), nested_tables(100_000)] {
        let path = path.clone();
        let err = on_small_stack(move || {
            radd::eval::parse_manifest(&text, &path)
                .err()
                .map(|e| e.to_string())
        })
        .expect("refused");
        assert!(
            err.contains("nested.toml")
                && err.contains("line 1")
                && err.contains("recursion limit"),
            "{err}"
        );
    }
}

#[test]
fn deeply_nested_model_json_is_a_clear_error() {
    let text = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let err = on_small_stack(move || {
        radd::ensemble::Model::from_json(&text, std::path::Path::new("nested.json"))
            .err()
            .map(|e| e.to_string())
    })
    .expect("refused");
    assert!(err.contains("nested.json"), "{err}");
}

#[test]
fn a_50_mb_rules_file_is_refused_by_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.toml");
    // Sparse: the size is what is refused, so the bytes need not be written.
    std::fs::File::create(&path)
        .unwrap()
        .set_len(50 << 20)
        .unwrap();
    let (res, peak) = peak_during(|| RuleSet::load(std::slice::from_ref(&path)));
    let Err(err) = res else {
        panic!("a 50 MB rules file was loaded")
    };
    let err = err.to_string();
    assert!(
        err.contains("huge.toml") && err.contains("too large for a rules file"),
        "{err}"
    );
    assert!(peak < 1 << 20, "refusing it read it: {peak} bytes");

    let (manifest, model) = (dir.path().join("m.toml"), dir.path().join("m.json"));
    std::fs::File::create(&manifest)
        .unwrap()
        .set_len(50 << 20)
        .unwrap();
    std::fs::File::create(&model)
        .unwrap()
        .set_len(200 << 20)
        .unwrap();
    let err = radd::eval::load_manifest(&manifest)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("m.toml") && err.contains("too large for a manifest"),
        "{err}"
    );
    let err = radd::ensemble::Model::load(&model).unwrap_err().to_string();
    assert!(
        err.contains("m.json") && err.contains("too large for a model file"),
        "{err}"
    );
}

#[test]
fn an_endless_config_stream_is_cut_at_the_cap() {
    // /dev/zero has no size to check up front: the cap must hold while reading.
    let (res, peak) = peak_during(|| {
        radd::files::read_capped(std::path::Path::new("/dev/zero"), 1 << 20, "a rules file")
    });
    let err = res.unwrap_err().to_string();
    assert!(err.contains("too large for a rules file"), "{err}");
    assert!(peak < 4 << 20, "{peak}");
}

// ---- a long log through `radd check`'s engine in flat memory ----

/// A tlog without end (up to `limit` bytes): the fixture flight over and over, each lap's
/// record timestamps moved on by the lap's length, so the receiver clock keeps running
/// and the vehicle looks like it reboots every lap. Never materialised: one lap in memory.
struct Repeating {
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

struct StreamFigures {
    rows: u64,
    bytes: u64,
    /// Heap held by this thread at each tenth of the stream.
    heap: Vec<isize>,
    rss_kb: Vec<u64>,
}

/// Streams `limit` bytes of repeated flight through the engine `radd check` runs.
fn check_stream(limit: u64) -> StreamFigures {
    let mut engine = Engine::new(&EngineConfig::default()).unwrap();
    let input = Repeating::new(&common::fixtures().join("sitl/normal_01.tlog"), limit);
    let reader = TlogReader::new("repeated normal_01".into(), input, false);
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
            std::hint::black_box(radd::output::judged_json(&judged));
            alerts += change.is_some() as u64;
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

fn assert_flat(f: &StreamFigures) {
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

#[test]
fn a_long_log_streams_through_the_engine_in_flat_memory() {
    let f = check_stream(40 << 20);
    assert!(f.rows > 5_000, "{} rows", f.rows);
    assert_flat(&f);
}

/// The 1 GB version, run by hand (figures in notes/hardening.md):
/// `cargo test --test bounds -- --ignored --nocapture one_gigabyte`
#[test]
#[ignore = "1 GB of log: a minute or two"]
fn one_gigabyte_log_streams_in_flat_memory() {
    let start = std::time::Instant::now();
    let f = check_stream(1 << 30);
    println!(
        "1 GB: {} bytes, {} rows in {:.1} s; heap by tenths (bytes): {:?}; RSS by tenths (kB): {:?}",
        f.bytes,
        f.rows,
        start.elapsed().as_secs_f64(),
        f.heap,
        f.rss_kb
    );
    assert_eq!(f.bytes, 1 << 30);
    assert_flat(&f);
}
