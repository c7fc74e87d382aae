//! What each fuzz target does with its input, in one place: the libFuzzer targets
//! (fuzz_targets/*.rs) and the regression test that replays saved crashes
//! (tests/fuzz_regressions.rs) both call these, so a replayed input takes the same path.
#![allow(dead_code)]

use std::io::Cursor;
use std::path::Path;

use radd::ensemble::Model;
use radd::ingest::Source;
use radd::ingest::csv::CsvReader;
use radd::ingest::dataflash::DataFlashReader;
use radd::ingest::tlog::TlogReader;
use radd::pipeline::RowStream;
use radd::rules::RuleSet;
use radd::telemetry::{AssemblerConfig, Row};

fn drain(source: Box<dyn Source>) {
    for _ in RowStream::new(source, AssemblerConfig::default()) {}
}

/// Any bytes as a tlog, read to the end and assembled into rows.
pub fn tlog(data: &[u8]) {
    drain(Box::new(TlogReader::new(
        "fuzz.tlog".into(),
        Cursor::new(data.to_vec()),
        false,
    )));
}

/// Any bytes as a DataFlash log, read to the end and assembled into rows.
pub fn dataflash(data: &[u8]) {
    drain(Box::new(DataFlashReader::new(
        "fuzz.bin".into(),
        Cursor::new(data.to_vec()),
    )));
}

/// Any bytes as the paper's CSV; a header radd does not understand is an error, not a panic.
pub fn csv(data: &[u8]) {
    if let Ok(reader) = CsvReader::new("fuzz.csv".into(), Cursor::new(data.to_vec())) {
        drain(Box::new(reader));
    }
}

/// Any text as a rules file; a file that loads is also checked against a row.
pub fn rules(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(set) = RuleSet::from_toml_str("fuzz.toml", text) {
        let _ = set.check(&Row::empty(0.0));
    }
}

/// Any text as a model file; a model that loads also scores a row.
pub fn model(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(model) = Model::from_json(text, Path::new("fuzz.json")) {
        let _ = model.scorer().score(&Row::empty(0.0));
    }
}

/// Any text as an eval manifest. It is placed in radd's fixtures directory so that the
/// flight files a seed names exist and the checks past them are reached too.
pub fn manifest(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    static PATH: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    let path = PATH.get_or_init(|| {
        // CARGO_MANIFEST_DIR is radd's root for the tests, fuzz/ for the fuzz targets.
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = if root.join("fixtures").is_dir() {
            root.join("fixtures")
        } else {
            root.join("../fixtures")
        };
        dir.join("manifest.toml")
    });
    let _ = radd::eval::parse_manifest(text, path);
}
