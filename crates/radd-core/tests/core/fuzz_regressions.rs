//! Replays every saved fuzz finding (tests/fuzz_regressions/<target>/*) through the code
//! its fuzz target runs; each must finish, without a panic, within a time limit.

#[path = "../../../../fuzz/targets.rs"]
mod targets;

use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(30);

type Target = fn(&[u8]);

const TARGETS: [(&str, Target); 8] = [
    ("tlog", targets::tlog),
    ("dataflash", targets::dataflash),
    ("csv", targets::csv),
    ("rules", targets::rules),
    ("model", targets::model),
    ("manifest", targets::manifest),
    ("clocks", targets::clocks),
    ("profile", targets::profile),
];

#[test]
fn saved_fuzz_inputs_no_longer_fail() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions");
    let mut replayed = 0;
    for (name, target) in TARGETS {
        let Ok(dir) = std::fs::read_dir(root.join(name)) else {
            continue;
        };
        for entry in dir {
            let path = entry.unwrap().path();
            let data = std::fs::read(&path).unwrap();
            let (tx, rx) = mpsc::channel();
            let shown = path.display().to_string();
            std::thread::spawn(move || {
                target(&data);
                let _ = tx.send(());
            });
            match rx.recv_timeout(LIMIT) {
                Ok(()) => replayed += 1,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    panic!("{shown}: still running after {LIMIT:?}")
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => panic!("{shown}: panicked"),
            }
        }
    }
    assert!(
        replayed > 0,
        "no saved inputs found under {}",
        root.display()
    );
}

/// The whole seeds of the model and profile targets load, so the fuzzer starts from
/// inputs that reach the scorer, not only from ones the format check turns away: a seed
/// written before a file format changed stops doing that without failing anything else.
#[test]
fn the_fuzz_seeds_meant_to_load_still_load() {
    use radd_core::judge::ensemble::Model;
    use radd_core::judge::profile::Profile;
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    let read = |p: &Path| std::fs::read_to_string(p).unwrap();
    let model = corpus.join("model/small_normal_01.json");
    if let Err(e) = Model::from_json(&read(&model), &model) {
        panic!("{e}");
    }
    let mut profiles = 0;
    for entry in std::fs::read_dir(corpus.join("profile")).unwrap() {
        let path = entry.unwrap().path();
        if let Err(e) = Profile::from_json(&read(&path), &path) {
            panic!("{e}");
        }
        profiles += 1;
    }
    assert!(profiles >= 2, "{profiles} profile seeds");
    for entry in std::fs::read_dir(corpus.join("rules")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.display().to_string();
        if let Err(e) = radd_core::judge::rules::RuleSet::from_toml_str(&name, &read(&path)) {
            panic!("{e}");
        }
    }
}
