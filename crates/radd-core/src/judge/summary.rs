//! What an alert says to a person: its strongest reasons in plain words, with values and
//! units, one per part of the vehicle (ten rules that see one falling motor are one
//! reason), and the autopilot's own warnings of the same moments.
//!
//! Every anomalous row gives [`findings`]; the window keeps, for each part of the
//! vehicle, the finding that was furthest past its bound ([`Summary`]), and ranks the
//! parts by severity and then by that distance.

use std::collections::BTreeMap;

use serde::Serialize;

use super::matrix::{Judged, MostUnusual, Violation};
use super::rules::fmt_value;
use super::severity::Severity;
use crate::telemetry::field::Field;
use crate::telemetry::row::{Row, TextEvent};

/// How many reasons an alert's summary names.
pub const SUMMARY_REASONS: usize = 3;
/// How many of the autopilot's texts an alert quotes.
pub const QUOTED_TEXTS: usize = 3;
/// MAVLink severities up to this (0 emergency … 4 warning) are the autopilot's warnings.
const WARNING_OR_WORSE: u8 = 4;

/// The part of the vehicle a finding is about: what groups many rules into one reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Component {
    Motors,
    Attitude,
    Altitude,
    Battery,
    Vibration,
    Imu,
    Gps,
    Compass,
    Navigation,
    Wind,
    RcInput,
    Link,
    Other,
    /// The ensemble's vote: a pattern no single rule names.
    Ensemble,
}

impl Component {
    /// The part of the vehicle a row field is about.
    pub fn of_field(f: Field) -> Component {
        use Field as F;
        match f {
            F::Servo1
            | F::Servo2
            | F::Servo3
            | F::Servo4
            | F::Servo5
            | F::Servo6
            | F::Servo7
            | F::Servo8
            | F::MotorMax
            | F::MotorSpread
            | F::MotorTrimShift
            | F::MotorTrimMotor
            | F::Throttle => Component::Motors,
            F::Roll
            | F::Pitch
            | F::Yaw
            | F::RollSpeed
            | F::PitchSpeed
            | F::YawSpeed
            | F::NavRoll
            | F::NavPitch
            | F::RollError
            | F::PitchError
            | F::Ahrs2Roll
            | F::Ahrs2Pitch
            | F::Heading
            | F::RateSwing => Component::Attitude,
            F::AltMsl
            | F::RelativeAlt
            | F::Vz
            | F::Climb
            | F::AltError
            | F::Ahrs2Alt
            | F::PressAbs
            | F::PressAbs2
            | F::BaroTemp
            | F::EkfPosVertVariance
            | F::EkfTerrainVariance
            | F::BaroPresent
            | F::BaroEnabled
            | F::BaroHealthy
            | F::BaroStatus => Component::Altitude,
            F::BatteryVoltage
            | F::BatteryCurrent
            | F::BatteryRemaining
            | F::VoltsPerCell
            | F::CellSag => Component::Battery,
            F::VibrationX
            | F::VibrationY
            | F::VibrationZ
            | F::Clipping0
            | F::Clipping1
            | F::Clipping2
            | F::ClipRate => Component::Vibration,
            F::Accel0X
            | F::Accel0Y
            | F::Accel0Z
            | F::Gyro0X
            | F::Gyro0Y
            | F::Gyro0Z
            | F::Accel1X
            | F::Accel1Y
            | F::Accel1Z
            | F::Gyro1X
            | F::Gyro1Y
            | F::Gyro1Z
            | F::Accel2X
            | F::Accel2Y
            | F::Accel2Z
            | F::Gyro2X
            | F::Gyro2Y
            | F::Gyro2Z
            | F::AccelDisagreement
            | F::GyroDisagreement
            | F::GyroPresent
            | F::GyroEnabled
            | F::GyroHealthy
            | F::AccelPresent
            | F::AccelEnabled
            | F::AccelHealthy
            | F::GyroStatus
            | F::AccelStatus => Component::Imu,
            F::SatellitesVisible
            | F::FixType
            | F::GpsEph
            | F::GpsLat
            | F::GpsLon
            | F::GpsHAcc
            | F::GpsVAcc
            | F::GpsOffset
            | F::GpsFixSinceArmed
            | F::GpsPresent
            | F::GpsEnabled
            | F::GpsHealthy
            | F::GpsStatus
            | F::EkfPosHorizVariance
            | F::EkfVelVariance => Component::Gps,
            F::MagPresent | F::MagEnabled | F::MagHealthy | F::EkfCompassVariance => {
                Component::Compass
            }
            F::Lat
            | F::Lon
            | F::Vx
            | F::Vy
            | F::Groundspeed
            | F::Airspeed
            | F::NavBearing
            | F::TargetBearing
            | F::WpDist
            | F::XtrackError
            | F::HomeDist
            | F::HomeLat
            | F::HomeLon
            | F::HomeAlt
            | F::MissionSeq
            | F::MissionTotal
            | F::MissionReached => Component::Navigation,
            F::WindSpeed | F::WindDirection | F::WindLean => Component::Wind,
            F::Chan1Raw | F::Chan2Raw | F::Chan3Raw | F::Chan4Raw => Component::RcInput,
            F::MessageRate => Component::Link,
            F::EkfFlags | F::Landed | F::PreArmError => Component::Other,
        }
    }
}

/// One reason a row was anomalous, in words.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    pub component: Component,
    pub severity: Severity,
    /// How far past its bound, relative to the bound: what ranks findings of different
    /// units against each other.
    pub excess: f64,
    pub text: String,
}

/// The findings of one judged row: one per broken rule, and one for the ensemble's vote
/// when it flagged the row.
pub fn findings(j: &Judged) -> Vec<Finding> {
    let d = &j.decision;
    let mut out: Vec<Finding> = d.violations.iter().map(|v| finding_of(v, &j.row)).collect();
    if d.ensemble_anomalous {
        let models: Vec<&str> = d.anomalous_models().collect();
        out.push(Finding {
            component: Component::Ensemble,
            severity: Severity::Warning,
            // Below any rule's: a rule names what went wrong, the ensemble only that
            // something did.
            excess: models.len() as f64 / d.votes.len().max(1) as f64 * 0.01,
            text: format!(
                "unusual flight data{} ({} of {} models: {})",
                d.most_unusual
                    .map(|m| most_unusual(m, &j.row))
                    .unwrap_or_default(),
                models.len(),
                d.votes.len(),
                models.join(", ")
            ),
        });
    }
    out
}

/// ", most of all roll error 28°": the feature the ensemble found farthest from its
/// training rows, with the row's value where a field of that name holds it.
fn most_unusual(m: MostUnusual, row: &Row) -> String {
    let name = m.feature.replace('_', " ");
    match Field::from_name(m.feature).and_then(|f| Some((f, row.get(f)?))) {
        Some((Field::MotorTrimShift, v)) => format!(", most of all {}", trim_phrase(v, row)),
        Some((f, v)) => format!(", most of all {name} {}", with_unit(v, f.info().unit)),
        None => format!(", most of all {name}"),
    }
}

/// "motor 5 driven harder (the motors 6.4 % off their level)": the motors' balance moved
/// from earlier in the flight, `shift` in % of the output range, naming the motor driven
/// furthest up where the row knows it.
fn trim_phrase(shift: f64, row: &Row) -> String {
    // A tenth of a per cent: healthy motors stay within a few tenths of their level.
    let off = format!("the motors {shift:.1} % off their level");
    match row.get(Field::MotorTrimMotor) {
        Some(n) => format!("motor {n:.0} driven harder ({off})"),
        None => off,
    }
}

fn finding_of(v: &Violation, row: &Row) -> Finding {
    let field = Field::from_name(&v.subject);
    let component = field.map_or(Component::Link, Component::of_field);
    Finding {
        component,
        severity: v.severity,
        excess: excess(v),
        text: field.map_or_else(|| plain_violation(v, None), |f| phrase(f, v, row)),
    }
}

/// How far a broken rule is past its bound, relative to the bound: what ranks broken
/// rules of different units against each other.
pub fn excess(v: &Violation) -> f64 {
    let field = Field::from_name(&v.subject);
    v.distance / v.bound.abs().max(scale_floor(field))
}

/// Below this a bound is too close to zero to measure excess against (a bound of 0 m
/// altitude error would make every centimetre infinite).
fn scale_floor(field: Option<Field>) -> f64 {
    match field.map(|f| f.info().unit) {
        Some("rad") => 0.1,
        Some("%") => 5.0,
        Some("us") => 50.0,
        _ => 1.0,
    }
}

/// A value as a person reads it, in the unit and with the decimals a person reads it
/// in: angles in degrees, everything with its unit.
fn shown(value: f64, unit: &str) -> (f64, &str, usize) {
    match unit {
        "rad" => (value.to_degrees(), "°", 0),
        "rad/s" => (value.to_degrees(), "°/s", 0),
        "deg" => (value, "°", 0),
        "degC" => (value, " °C", 1),
        "%" => (value, " %", 0),
        "V" => (value, " V", 2),
        "A" => (value, " A", 1),
        "us" => (value, " µs", 0),
        "s" => (value, " s", 1),
        "bool" | "enum" | "bits" | "count" | "index" => (value, "", 0),
        "ratio" => (value, "", 2),
        // One decimal for ordinary magnitudes, none for large ones.
        _ => (value, unit, usize::from(value.abs() < 100.0)),
    }
}

/// A number and its unit's suffix, with a space between them where one is read.
fn suffixed(number: &str, suffix: &str) -> String {
    if suffix.is_empty() || suffix.starts_with([' ', '°']) {
        format!("{number}{suffix}")
    } else {
        format!("{number} {suffix}")
    }
}

/// A value with its unit, as `shown`.
pub fn with_unit(value: f64, unit: &str) -> String {
    let (v, suffix, decimals) = shown(value, unit);
    suffixed(&unsigned_zero(format!("{v:.decimals$}")), suffix)
}

/// "0" for a value that rounds to zero from below, not "-0".
fn unsigned_zero(number: String) -> String {
    match number.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => number,
    }
}

/// The same with three significant digits: for a value so near its bound that the usual
/// decimals would show the two alike.
fn with_unit_precise(value: f64, unit: &str) -> String {
    let (v, suffix, _) = shown(value, unit);
    suffixed(&fmt_value(v), suffix)
}

/// A broken rule's value, its bound and how far past it the value is, as a person reads
/// them (angles in degrees, every number with its unit), with the digits that tell the
/// value from the bound: what the TUI's panes show beside the summary's words.
pub struct Evidence {
    pub value: String,
    pub bound: String,
    pub distance: String,
}

impl Evidence {
    pub fn of(v: &Violation) -> Evidence {
        // A subject that is no field is a time (a command waiting for its answer, a gap).
        let unit = Field::from_name(&v.subject).map_or("s", |f| f.info().unit);
        let (mut value, mut bound) = (with_unit(v.value, unit), with_unit(v.bound, unit));
        if value == bound {
            (value, bound) = (
                with_unit_precise(v.value, unit),
                with_unit_precise(v.bound, unit),
            );
        }
        let mut distance = with_unit(v.distance, unit);
        if distance == with_unit(0.0, unit) {
            distance = with_unit_precise(v.distance, unit);
        }
        Evidence {
            value,
            bound,
            distance,
        }
    }
}

/// "vibration z 0.9 m/s/s above 0.8 m/s/s": the field, its value and the bound it crossed.
fn plain_violation(v: &Violation, field: Option<Field>) -> String {
    let name = field
        .map_or(v.subject.as_str(), |f| f.name())
        .replace('_', " ");
    let dir = if v.value < v.bound { "below" } else { "above" };
    let Evidence { value, bound, .. } = Evidence::of(v);
    format!("{name} {value} {dir} {bound}")
}

/// The finding in plain words, with the row's related values where they explain it.
fn phrase(f: Field, v: &Violation, row: &Row) -> String {
    let deg = |x: f64| with_unit(x, "rad");
    match f {
        Field::MotorMax | Field::MotorSpread | Field::Throttle => {
            motor_phrase(row).unwrap_or_else(|| plain_violation(v, Some(f)))
        }
        Field::MotorTrimShift => format!(
            "{}, {} {}",
            trim_phrase(v.value, row),
            if v.value < v.bound { "under" } else { "over" },
            format_args!("{:.1} %", v.bound)
        ),
        // The value is what the rule judged (on short rows, the second that ends with the
        // row), so the words say that and not the row's own attitude.
        Field::RollError | Field::PitchError | Field::Roll | Field::Pitch => {
            let (axis, target) = match f {
                Field::RollError | Field::Roll => ("roll", Field::NavRoll),
                _ => ("pitch", Field::NavPitch),
            };
            match (row.get(target), f) {
                (Some(t), Field::RollError | Field::PitchError) => {
                    format!("{axis} {} off the {} commanded", deg(v.value.abs()), deg(t))
                }
                (Some(t), _) => format!("{axis} {} against {} commanded", deg(v.value), deg(t)),
                (None, _) => plain_violation(v, Some(f)),
            }
        }
        Field::AltError => {
            let e = v.value;
            // NAV_CONTROLLER_OUTPUT's error is target minus estimate: positive is low.
            let side = if e > 0.0 { "below" } else { "above" };
            let mut s = format!("altitude {:.1} m {side} its target", e.abs());
            s.push_str(&climb_clause(row));
            s
        }
        Field::RelativeAlt | Field::AltMsl | Field::Climb | Field::Vz => {
            let mut s = plain_violation(v, Some(f));
            if f != Field::Climb && f != Field::Vz {
                s.push_str(&climb_clause(row));
            }
            s
        }
        Field::VoltsPerCell | Field::CellSag | Field::BatteryVoltage => {
            battery_phrase(row).unwrap_or_else(|| plain_violation(v, Some(f)))
        }
        Field::ClipRate => format!("accelerometers clipping {:.0} times a second", v.value),
        Field::RateSwing => format!(
            "roll and pitch rates swinging {}",
            with_unit(v.value, f.info().unit)
        ),
        Field::WindLean => format!(
            "wind takes {} of the vehicle's lean limit",
            with_unit(v.value, f.info().unit)
        ),
        Field::EkfVelVariance
        | Field::EkfPosHorizVariance
        | Field::EkfPosVertVariance
        | Field::EkfCompassVariance
        | Field::EkfTerrainVariance => {
            let what = match f {
                Field::EkfVelVariance => "velocity",
                Field::EkfPosHorizVariance => "horizontal position",
                Field::EkfPosVertVariance => "height",
                Field::EkfCompassVariance => "compass",
                _ => "terrain",
            };
            format!("EKF {what} test ratio {:.2} (rejected at 1)", v.value)
        }
        Field::GpsOffset => format!("GPS {:.1} m from the fused position", v.value),
        Field::GpsEph => format!("GPS HDOP {:.1}", v.value),
        Field::SatellitesVisible => format!("{:.0} GPS satellites", v.value),
        Field::BaroHealthy => "barometer reported unhealthy".into(),
        Field::GpsHealthy => "GPS reported unhealthy".into(),
        Field::MagHealthy => "compass reported unhealthy".into(),
        Field::GyroHealthy => "gyro reported unhealthy".into(),
        Field::AccelHealthy => "accelerometer reported unhealthy".into(),
        _ => plain_violation(v, Some(f)),
    }
}

/// ", falling 2.3 m/s" or ", climbing 1.2 m/s" when the vehicle is moving vertically.
fn climb_clause(row: &Row) -> String {
    match row.get(Field::Climb) {
        Some(c) if c <= -0.5 => format!(" and falling {:.1} m/s", -c),
        Some(c) if c >= 0.5 => format!(" and climbing {c:.1} m/s"),
        _ => String::new(),
    }
}

/// "motor 3 at 100 %, lowest 52 %": the motor at the top of the spread, and the bottom.
fn motor_phrase(row: &Row) -> Option<String> {
    let max = row.get(Field::MotorMax)?;
    let spread = row.get(Field::MotorSpread)?;
    // The motor whose output is nearest the maximum: the derived fields average the
    // outputs over a second, so this row's own output is close to it, not equal.
    let top = Field::SERVOS
        .iter()
        .enumerate()
        .filter_map(|(i, f)| {
            let off = ((row.get(*f)? - 1000.0) / 10.0 - max).abs();
            (off < 10.0).then_some((i, off))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let who = top.map_or_else(
        || "a motor".to_string(),
        |(i, _)| format!("motor {}", i + 1),
    );
    Some(format!(
        "{who} at {max:.0} % output, lowest {:.0} %",
        max - spread
    ))
}

/// "battery 3.31 V/cell at 18.0 A, 0.40 V below this flight's level at that current".
fn battery_phrase(row: &Row) -> Option<String> {
    let per_cell = row.get(Field::VoltsPerCell)?;
    let mut s = format!("battery {per_cell:.2} V/cell");
    if let Some(i) = row.get(Field::BatteryCurrent) {
        s.push_str(&format!(" at {i:.1} A"));
    }
    if let Some(sag) = row.get(Field::CellSag).filter(|s| *s >= 0.05) {
        s.push_str(&format!(
            ", {sag:.2} V below this flight's level at that current"
        ));
    }
    Some(s)
}

/// An alert's reasons as they accumulate over its rows: the strongest finding of each
/// part of the vehicle, and the autopilot's warnings meanwhile.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    strongest: BTreeMap<Component, Finding>,
    texts: Vec<TextEvent>,
}

impl Summary {
    pub fn add(&mut self, findings: &[Finding]) {
        for f in findings {
            match self.strongest.get_mut(&f.component) {
                Some(kept) if rank(f) <= rank(kept) => {}
                Some(kept) => *kept = f.clone(),
                None => {
                    self.strongest.insert(f.component, f.clone());
                }
            }
        }
    }

    /// Keeps the autopilot's warnings (and worse) of a row in the alert's span.
    pub fn add_texts(&mut self, events: &[TextEvent]) {
        for e in events.iter().filter(|e| e.severity <= WARNING_OR_WORSE) {
            if self.texts.len() < QUOTED_TEXTS && !self.texts.iter().any(|k| k.text == e.text) {
                self.texts.push(e.clone());
            }
        }
    }

    /// The most serious severity among the findings.
    pub fn severity(&self) -> Option<Severity> {
        self.strongest.values().map(|f| f.severity).max()
    }

    /// The top reasons, most serious first, at most [`SUMMARY_REASONS`].
    pub fn reasons(&self) -> Vec<String> {
        let mut all: Vec<&Finding> = self.strongest.values().collect();
        all.sort_by(|a, b| {
            rank(b)
                .partial_cmp(&rank(a))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        all.iter()
            .take(SUMMARY_REASONS)
            .map(|f| f.text.clone())
            .collect()
    }

    /// The autopilot's texts quoted with the alert.
    pub fn texts(&self) -> &[TextEvent] {
        &self.texts
    }
}

fn rank(f: &Finding) -> (Severity, f64) {
    (f.severity, f.excess)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judge::matrix::Decision;

    fn judged(row: Row, violations: Vec<Violation>) -> Judged {
        Judged {
            row,
            decision: Decision::by_rules(violations),
        }
    }

    #[test]
    fn many_rules_on_one_motor_are_one_reason_naming_the_motor() {
        let mut row = Row::empty(10.0);
        for (f, us) in Field::SERVOS.iter().zip([2000.0, 1520.0, 1540.0, 1530.0]) {
            row.set(*f, us);
        }
        row.set(Field::MotorMax, 100.0);
        row.set(Field::MotorSpread, 48.0);
        let j = judged(
            row,
            vec![
                Violation::of("motor_max", 100.0, 94.0, Severity::Critical),
                Violation::of("motor_spread", 48.0, 45.0, Severity::Warning),
                Violation::of("servo1", 2000.0, 1700.0, Severity::Warning),
            ],
        );
        let mut s = Summary::default();
        s.add(&findings(&j));
        assert_eq!(s.reasons(), ["motor 1 at 100 % output, lowest 52 %"]);
        assert_eq!(s.severity(), Some(Severity::Critical));
    }

    #[test]
    fn the_motors_balance_names_the_motor_driven_harder_when_it_is_known() {
        let mut row = Row::empty(0.0);
        row.set(Field::MotorTrimShift, 6.7);
        let rule = || Violation::of("motor_trim_shift", 6.7, 1.5, Severity::Warning);
        let says = |row: &Row| findings(&judged(row.clone(), vec![rule()]))[0].text.clone();
        assert_eq!(says(&row), "the motors 6.7 % off their level, over 1.5 %");
        row.set(Field::MotorTrimMotor, 5.0);
        assert_eq!(
            says(&row),
            "motor 5 driven harder (the motors 6.7 % off their level), over 1.5 %"
        );
        let mut by_models = judged(row, vec![]);
        by_models.decision.ensemble_anomalous = true;
        by_models.decision.votes = vec![crate::judge::matrix::Vote {
            model: "LOF".into(),
            score: 9.0,
            threshold: 2.0,
            anomalous: true,
        }];
        by_models.decision.most_unusual = Some(MostUnusual {
            feature: "motor_trim_shift",
            sigma: 9.6,
        });
        assert_eq!(
            findings(&by_models)[0].text,
            "unusual flight data, most of all motor 5 driven harder (the motors 6.7 % off their level) (1 of 1 models: LOF)"
        );
    }

    #[test]
    fn reasons_are_ranked_by_severity_then_by_how_far_past_the_bound() {
        let mut row = Row::empty(0.0);
        row.set(Field::Roll, 0.9);
        row.set(Field::NavRoll, 0.0);
        row.set(Field::Climb, -2.3);
        let j = judged(
            row,
            vec![
                Violation::of("vibration_z", 90.0, 60.0, Severity::Warning),
                Violation::of("alt_error", 4.1, 2.0, Severity::Warning),
                Violation::of("roll_error", 0.9, 0.35, Severity::Critical),
            ],
        );
        let mut s = Summary::default();
        s.add(&findings(&j));
        assert_eq!(
            s.reasons(),
            [
                "roll 52° off the 0° commanded",
                "altitude 4.1 m below its target and falling 2.3 m/s",
                "vibration z 90.0 m/s/s above 60.0 m/s/s",
            ]
        );
    }

    #[test]
    fn evidence_reads_in_the_units_of_the_table() {
        let e = Evidence::of(&Violation::of(
            "roll_error",
            -1.07,
            -0.35,
            Severity::Critical,
        ));
        assert_eq!((e.value, e.bound), ("-61°".into(), "-20°".into()));
        assert_eq!(e.distance, "41°");
        // Value and bound that round alike, and a distance that rounds to nothing, get the
        // digits that tell them apart.
        let e = Evidence::of(&Violation::of("throttle", 31.2, 31.0, Severity::Warning));
        assert_eq!((e.value, e.bound), ("31.2 %".into(), "31 %".into()));
        assert_eq!(e.distance, "0.2 %");
        // Nothing rounds to "-0".
        assert_eq!(with_unit(-0.002, "rad"), "0°");
        assert_eq!(with_unit(-0.01, "m/s"), "0.0 m/s");
    }

    #[test]
    fn the_autopilots_warnings_are_quoted_once_each() {
        let mut s = Summary::default();
        let text = |sev, t: &str| TextEvent {
            t: 1.0,
            severity: sev,
            text: t.into(),
        };
        s.add_texts(&[
            text(6, "Mission: 3 WP"),
            text(2, "Potential Thrust Loss (1)"),
        ]);
        s.add_texts(&[text(2, "Potential Thrust Loss (1)")]);
        let quoted: Vec<&str> = s.texts().iter().map(|e| e.text.as_str()).collect();
        assert_eq!(quoted, ["Potential Thrust Loss (1)"]);
    }
}
