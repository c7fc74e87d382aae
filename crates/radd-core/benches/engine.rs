//! The whole per-row path — rules, the five models, the vote, the matrix and the window —
//! on real rows, in batch, on one core.
// A measurement harness: a missing fixture or a failed setup should stop it loudly.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use radd_core::judge::engine::{Engine, EngineConfig};
use radd_core::stream::read_flight_at;
use radd_core::telemetry::DEFAULT_RATE_HZ;
use radd_core::telemetry::Row;

use common::cpu_seconds;

fn bench(c: &mut Criterion) {
    let dir = common::root().join("fixtures/sitl");
    let flights = [
        "motor_failure_crash_01.tlog",
        "wind_strong_01.tlog",
        "baro_failure_01.tlog",
        "normal_05.tlog",
        "normal_17.tlog",
    ];
    // The engine as it judges with a model: the built-in rules and the built-in model.
    let cfg = EngineConfig {
        model: Some(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("src/judge/ensemble/default_model.json"),
        ),
        ..EngineConfig::default()
    };
    let mut group = c.benchmark_group("engine");
    // One row a second, the model's own rows; and radd's default five, where every row is
    // judged as the second that ends with it.
    for (rate, name) in [
        (1.0, "rules+5 models+vote+window per row"),
        (
            DEFAULT_RATE_HZ,
            "the same at 5 rows/s, each row judged as its second",
        ),
    ] {
        let mut rows = Vec::new();
        for f in flights {
            rows.extend(read_flight_at(&dir.join(f), rate).expect("fixture").rows);
        }
        cpu_rate(&cfg, &rows, rate);
        group.throughput(Throughput::Elements(rows.len() as u64));
        group.bench_function(name, |b| {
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
            );
        });
    }
    group.finish();
}

/// Prints the engine's rows per second of CPU time over several rounds: the machine is
/// shared, and a round that another job slowed down says nothing about the code, so the
/// median and best are reported.
fn cpu_rate(cfg: &EngineConfig, rows: &[Row], rate: f64) {
    let mut engine = Engine::new(cfg).expect("engine");
    let (rounds, passes) = (7, 50);
    let mut rates = Vec::new();
    for _ in 0..rounds {
        // Rows reach the engine by value from the stream; copies are made before timing.
        let copies: Vec<Vec<Row>> = (0..passes).map(|_| rows.to_vec()).collect();
        let start = cpu_seconds();
        for copy in copies {
            for r in copy {
                std::hint::black_box(engine.step(r));
            }
        }
        rates.push((passes * rows.len()) as f64 / (cpu_seconds() - start));
    }
    rates.sort_by(f64::total_cmp);
    eprintln!(
        "engine at {rate} rows/s: {} rows per round, {rounds} rounds: median {:.0} rows/s of CPU per core, best {:.0}, worst {:.0}",
        passes * rows.len(),
        rates[rounds / 2],
        rates[rounds - 1],
        rates[0]
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
