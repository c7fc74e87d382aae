//! `radd check` as a user runs it, without the process: a log read from disk, every row
//! judged by the built-in rules and model, and the output written in each format (into
//! memory, so the terminal's speed is not measured). Also what one more log costs: a
//! fresh engine and a short flight judged, as `radd check LOG...` does per log.
// A measurement harness: a missing fixture or a failed setup should stop it loudly.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use radd::cmd::stream::{Judgement, Say, judge_stream};
use radd::report::{Format, Sink};
use radd_core::StopToken;
use radd_core::judge::engine::{Engine, EngineConfig};
use radd_core::source::{OpenOptions, open_file};
use radd_core::stream::RowStream;
use radd_core::telemetry::AssemblerConfig;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("the repository")
        .to_path_buf()
}

/// Judges `log` at `rate` rows/s into `format`; returns rows and bytes written.
fn check(
    log: &Path,
    rate: f64,
    engine: &Engine,
    format: Format,
    alerts_only: bool,
) -> (u64, usize) {
    let source = open_file(log, &OpenOptions::default()).expect("fixture");
    let mut stream = RowStream::new(
        source,
        AssemblerConfig {
            rate_hz: rate,
            ..AssemblerConfig::default()
        },
    );
    // A fresh clone of the loaded engine, as each log of `radd check LOG...` gets.
    let mut engine = engine.clone();
    let mut sink =
        Sink::new(Vec::with_capacity(1 << 20), format, alerts_only, false).expect("sink");
    let mut say = Say::keep(false);
    judge_stream(&mut stream, &mut engine, &StopToken::new(), &mut say, |j| {
        let change = match j {
            Judgement::Row(judged, change) => {
                sink.row(&judged)?;
                change
            }
            Judgement::Alert(change, _) => Some(change),
        };
        if let Some(c) = change {
            sink.alert(c.alert(), c.state())?;
        }
        Ok(())
    })
    .expect("judged");
    let out = sink.into_inner().expect("written");
    (stream.rows(), out.len())
}

fn bench(c: &mut Criterion) {
    let root = root();
    let cfg = EngineConfig {
        model: Some(root.join("crates/radd-core/src/judge/ensemble/default_model.json")),
        ..EngineConfig::default()
    };
    let engine = Engine::new(&cfg).expect("engine");
    // The longest SITL flight, at 10 rows/s: rows, not messages, dominate.
    let long = root.join("fixtures/sitl/normal_07.tlog");
    let (rows, _) = check(&long, 10.0, &engine, Format::Jsonl, true);
    let mut group = c.benchmark_group("check");
    group.throughput(Throughput::Elements(rows));
    group.sample_size(10);
    for (name, format, alerts_only) in [
        ("alerts-only", Format::Table, true),
        ("table", Format::Table, false),
        ("jsonl", Format::Jsonl, false),
        ("csv", Format::Csv, false),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| check(&long, 10.0, &engine, format, alerts_only));
        });
    }
    group.finish();
    // One more log among many: a short flight (160 rows at 1 row/s), judged by a fresh
    // clone of the loaded engine, as each log of `radd check LOG...` is.
    let short = root.join("fixtures/sitl/normal_01.tlog");
    let mut group = c.benchmark_group("per_log");
    group.sample_size(10);
    group.bench_function("normal_01 alerts-only", |b| {
        b.iter(|| check(&short, 1.0, &engine, Format::Table, true));
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
