//! Scoring one row through all five detectors, training, and learning a profile, on
//! fixture data.
//! `cargo bench --bench ensemble`.
// A measurement harness: a missing fixture or a failed setup should stop it loudly.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use radd_core::judge::ensemble::detector::Points;
use radd_core::judge::ensemble::model::feature_rows;
use radd_core::judge::ensemble::{Model, TrainConfig};
use radd_core::judge::profile;
use radd_core::stream::{Flight, read_flight};
use radd_core::telemetry::{Phase, Row};

fn flights() -> Vec<Vec<Row>> {
    let dir = common::root().join("fixtures/sitl");
    (1..=21)
        .map(|i| {
            read_flight(&dir.join(format!("normal_{i:02}.tlog")))
                .unwrap()
                .rows
        })
        .collect()
}

/// Feature rows of every phase of all normal flights (≈ 4 800), topped up to 5 000 with
/// the airborne rows a second time.
fn five_thousand(cfg: &TrainConfig, flights: &[Vec<Row>]) -> Points {
    let mut all = Points::new(cfg.features.len());
    for rows in flights {
        all.data
            .extend_from_slice(&feature_rows(&cfg.features, &Phase::ALL, rows).0.data);
    }
    let airborne: Vec<Phase> = Phase::ALL
        .iter()
        .copied()
        .filter(|p| *p != Phase::Initialisation)
        .collect();
    'fill: for rows in flights {
        let extra = feature_rows(&cfg.features, &airborne, rows).0;
        for i in 0..extra.len() {
            if all.len() >= 5000 {
                break 'fill;
            }
            all.push(extra.row(i));
        }
    }
    all
}

fn bench(c: &mut Criterion) {
    let flights = flights();
    let cfg = TrainConfig {
        include_initialisation: true,
        ..TrainConfig::default()
    };
    let raw = five_thousand(&cfg, &flights);
    assert_eq!(raw.len(), 5000);
    let big = Model::fit(&raw, &cfg).unwrap();
    // Airborne rows of a normal flight: the rows a model actually judges.
    let probe: Vec<Row> = flights[3]
        .iter()
        .filter(|r| r.phase != Phase::Initialisation)
        .cloned()
        .collect();

    for (name, model) in [("builtin", &*Model::builtin()), ("5000_rows", &big)] {
        c.bench_function(&format!("score_row/{name}"), |b| {
            let mut s = model.scorer();
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % probe.len();
                black_box(s.score(black_box(&probe[i])))
            });
        });
    }
    let mut g = c.benchmark_group("train");
    g.sample_size(10);
    g.bench_function("fit_5000_rows", |b| {
        b.iter(|| Model::fit(black_box(&raw), &cfg).unwrap());
    });
    g.bench_function("train_builtin_21_flights", |b| {
        let f = as_flights(&flights);
        b.iter(|| Model::train(black_box(&f), &TrainConfig::default(), "").unwrap());
    });
    g.finish();
    // `radd learn`: mining and training, and, under three flights, the cross-fitted
    // thresholds (a model fitted once per fold), which is what makes few flights cost.
    let mut g = c.benchmark_group("learn");
    g.sample_size(10);
    for n in [1, 2, 3, 6] {
        let f = as_flights(&flights[..n]);
        g.bench_function(format!("profile_from_{n}_flights"), |b| {
            b.iter(|| profile::learn(black_box(&f), "bench.json", "", String::new()).unwrap());
        });
    }
    g.finish();
}

fn as_flights(rows: &[Vec<Row>]) -> Vec<Flight> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| Flight {
            name: format!("normal_{:02}", i + 1),
            rows: r.clone(),
            problems: Vec::new(),
            vehicle: radd_core::vehicle::Vehicle::default(),
        })
        .collect()
}

criterion_group!(benches, bench);
criterion_main!(benches);
