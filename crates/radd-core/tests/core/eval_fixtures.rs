//! The method on the fixture flights, through the same engine `radd check` runs.
//!
//! With the defaults (rules that hold on any multirotor, chosen on the quads of
//! fixtures/sitl): not one alert on any normal flight of any frame, the frames of
//! fixtures/frames.toml all held out, and at the default 5 rows/s an alert within 2 s of
//! every motor, barometer, battery and rate-loop fault the quantities show, 1.5 s at the
//! median, and within 3 s of both strong winds. With the SITL
//! quad's own rules and model (what `radd learn` makes of a vehicle), at the 5 rows/s it
//! is judged at by default: an alert within 2 s of each of its faults (the moderate wind
//! aside), 1.5 s at the median, and no alert on its held-out normal flights
//! (docs/guide/eval.md, "Faster").

use crate::common;

use radd_core::eval::{self, FaultKind, FlightKind, Report};
use radd_core::judge::engine::{EngineConfig, judge_file};
use radd_core::judge::ensemble::Model;
use radd_core::judge::window::{WindowConfig, default_rows_at, default_window};
use radd_core::telemetry::DEFAULT_RATE_HZ;

/// The manifest judged at `rate` rows a second with the default window at that rate.
fn evaluate(manifest: &str, cfg: &EngineConfig, rate: f64) -> Report {
    let manifest = common::root().join(manifest);
    let (m, base) = eval::load_manifest(&manifest).expect("manifest");
    let cfg = EngineConfig {
        window: WindowConfig {
            length: default_rows_at(rate),
            ..default_window()
        },
        ..cfg.clone()
    };
    eval::evaluate(&m, &base, cfg.window, 1.0 / rate, &[], |p| {
        judge_file(p, &cfg, rate, |_| {})
    })
    .expect("eval")
}

/// Faults a universal quantity shows, with how soon after the onset the defaults must
/// alert: motors, attitude, rate loops that oscillate, the autopilot's health bits and the
/// pack within 2 s (alerts an operator can act on); a wind past half the lean limit within
/// 3 s (the time asked of a vehicle radd never learned). A degraded motor that an
/// octa's seven others make up for without leaving its attitude target shows in none.
fn seen_by_defaults(kind: FaultKind, frame: Option<&str>) -> Option<f64> {
    match kind {
        // Rate loops that oscillate swing from lift-off (the onset), past the bound within
        // 2 s as the second the swing is taken over fills with airborne samples.
        FaultKind::MotorFailure
        | FaultKind::MotorFailureCrash
        | FaultKind::BatterySag
        | FaultKind::Oscillation => Some(2.0),
        // A quad has no spare motor: one at 70 % throws it off its roll target.
        FaultKind::ActuatorDegraded if frame.is_none() => Some(2.0),
        // The autopilot reports the barometers unhealthy, which alerts at once: within
        // the next SYS_STATUS (2 Hz in the fixtures) and the row that carries it.
        FaultKind::BaroFailure => Some(0.7),
        // A wind that takes over half the vehicle's lean limit, which its push passes
        // 1.5-2 s after it rises; a moderate wind (4.5 m/s) the vehicle rides out is
        // weather, not a fault.
        FaultKind::WindStrong => Some(3.0),
        _ => None,
    }
}

#[test]
fn defaults_are_quiet_on_every_frame_and_alert_in_time() {
    let cfg = EngineConfig::default();
    let mut faults = 0;
    let mut normals = 0;
    let mut times = Vec::new();
    for manifest in ["fixtures/manifest.toml", "fixtures/frames.toml"] {
        let report = evaluate(manifest, &cfg, DEFAULT_RATE_HZ);
        for f in &report.flights {
            let (variant, rules) = &f.scores[1];
            assert_eq!(variant, "rules only");
            let name = f.file.display().to_string();
            match f.kind {
                FlightKind::Normal => {
                    assert_eq!(rules.false_alarms, 0, "{name}: an alert on a normal flight");
                    normals += 1;
                }
                FlightKind::Fault => {
                    // The SITL quad's weak motor is restored in flight, and the motor back
                    // at full thrust throws it 23° off its roll target a second later: an
                    // upset of its own, after the labelled window.
                    let restored = usize::from(name.ends_with("sitl/actuator_degraded_01.tlog"));
                    assert_eq!(
                        rules.false_alarms, restored,
                        "{name}: alerts outside the fault"
                    );
                    for (w, t) in f.faults.iter().zip(&rules.time_to_alert) {
                        let Some(within) = seen_by_defaults(w.kind, f.frame.as_deref()) else {
                            continue;
                        };
                        let t = t.unwrap_or_else(|| {
                            panic!("{name}: no alert for the {:?} fault", w.kind)
                        });
                        assert!(t <= within, "{name}: first alert {t:.1} s after the onset");
                        times.push(t);
                        faults += 1;
                    }
                }
            }
        }
    }
    assert_eq!(
        faults, 9,
        "crash, quad actuator, quad baro, quad wind, hexa motor, hexa baro, 4S sag, oscillation, Y6 wind"
    );
    times.sort_by(f64::total_cmp);
    assert!(times[times.len() / 2] <= 1.5, "median of {times:?}");
    assert_eq!(
        normals, 29,
        "21 normal flights of the SITL quads, 8 of other frames"
    );
}

#[test]
fn the_sitl_quads_own_rules_and_model_alert_within_2_s_at_their_default_rate() {
    let root = common::root();
    let cfg = EngineConfig {
        rules: vec![
            root.join("rules/multirotor.toml"),
            root.join("rules/domain.toml"),
            root.join("rules/copter.toml"),
        ],
        model: Some(common::builtin_model()),
        ..EngineConfig::default()
    };
    let rate = Model::builtin().default_rows_per_second();
    assert_eq!(rate, DEFAULT_RATE_HZ, "thresholds from held-back flights");
    let report = evaluate("fixtures/manifest.toml", &cfg, rate);
    let mut times = Vec::new();
    let mut checked_faults = 0;
    let mut checked_normals = 0;
    for f in &report.flights {
        let (_, full) = &f.scores[0];
        let name = f.file.display().to_string();
        match f.kind {
            FlightKind::Fault if f.faults.iter().any(|w| w.kind == FaultKind::WindModerate) => {}
            FlightKind::Fault => {
                for (w, t) in f.faults.iter().zip(&full.time_to_alert) {
                    let t = t.unwrap_or_else(|| {
                        panic!(
                            "{name}: no alert for the {:?} fault at {} s",
                            w.kind, w.onset
                        )
                    });
                    assert!(
                        t <= 2.0,
                        "{name}: first alert {t:.1} s after the onset at {} s",
                        w.onset
                    );
                    times.push(t);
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
    times.sort_by(f64::total_cmp);
    assert!(
        f64::midpoint(times[1], times[2]) <= 1.5,
        "median of {times:?}"
    );
    assert!(
        checked_normals >= 3,
        "held-out normal flights checked: {checked_normals}"
    );
}
