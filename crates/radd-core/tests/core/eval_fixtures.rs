//! The full method on the fixture flights, through the same engine `radd check` runs, with
//! the bundled rules and model: an alert within 5 s of every fault's onset (the moderate
//! wind aside — see README), and no alert at all on the normal flights kept out of the
//! bundled rules and model.

use crate::common;

use radd_core::eval::{self, FlightKind};
use radd_core::judge::engine::{EngineConfig, judge_file};

#[test]
fn alerts_within_5_s_of_onset_and_quiet_held_out_flights() {
    let manifest = common::root().join("fixtures/manifest.toml");
    let (m, base) = eval::load_manifest(&manifest).expect("manifest");
    let cfg = EngineConfig {
        model: Some(common::builtin_model()),
        ..EngineConfig::default()
    };
    let report = eval::evaluate(&m, &base, cfg.window, 1.0, &[], |p| {
        judge_file(p, &cfg, 1.0, |_| {})
    })
    .expect("eval");
    let mut checked_faults = 0;
    let mut checked_normals = 0;
    for f in &report.flights {
        let (_, full) = &f.scores[0];
        let name = f.file.display().to_string();
        match f.kind {
            FlightKind::Fault
                if f.faults
                    .iter()
                    .any(|w| w.kind == eval::FaultKind::WindModerate) => {}
            FlightKind::Fault => {
                for (w, t) in f.faults.iter().zip(&full.time_to_alert) {
                    let t = t.unwrap_or_else(|| {
                        panic!(
                            "{name}: no alert for the {:?} fault at {} s",
                            w.kind, w.onset
                        )
                    });
                    assert!(
                        t <= 5.0,
                        "{name}: first alert {t:.0} s after the onset at {} s",
                        w.onset
                    );
                }
                assert_eq!(
                    full.false_alarms, 0,
                    "{name}: alerts outside the fault window"
                );
                checked_faults += 1;
            }
            FlightKind::Normal if f.held_out => {
                assert_eq!(
                    full.false_alarms, 0,
                    "{name}: a held-out normal flight raised an alert"
                );
                checked_normals += 1;
            }
            FlightKind::Normal => {}
        }
    }
    assert_eq!(
        checked_faults, 4,
        "four fault flights besides the moderate wind"
    );
    assert!(
        checked_normals >= 3,
        "held-out normal flights checked: {checked_normals}"
    );
}
