//! The whole per-row path — rules, the five models, the vote, the matrix and the window —
//! on real rows, in batch, on one core.

use std::path::Path;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use radd::engine::{Engine, EngineConfig};
use radd::ingest::{self, OpenOptions};
use radd::pipeline::{Item, RowStream};
use radd::telemetry::{AssemblerConfig, Row};

fn rows_of(path: &Path) -> Vec<Row> {
    let source = ingest::open_file(path, &OpenOptions::default()).expect("open");
    RowStream::new(source, AssemblerConfig::default())
        .filter_map(|i| match i {
            Item::Row(r) => Some(*r),
            _ => None,
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/sitl");
    let mut rows = Vec::new();
    for f in [
        "motor_failure_crash_01.tlog",
        "wind_strong_01.tlog",
        "baro_failure_01.tlog",
        "normal_05.tlog",
        "normal_17.tlog",
    ] {
        rows.extend(rows_of(&dir.join(f)));
    }
    let cfg = EngineConfig::default();
    let mut group = c.benchmark_group("engine");
    group.throughput(Throughput::Elements(rows.len() as u64));
    group.bench_function("rules+5 models+vote+window per row", |b| {
        b.iter_batched(
            || (Engine::new(&cfg).expect("engine"), rows.clone()),
            |(mut engine, rows)| {
                let mut alerts = 0usize;
                for r in rows {
                    if engine.step(r).1.is_some() {
                        alerts += 1;
                    }
                }
                alerts
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
