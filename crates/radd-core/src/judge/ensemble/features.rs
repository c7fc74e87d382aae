//! What the detectors see: named features computed from rows. Some need the previous row
//! (airspeed change, clip increments), so extraction runs through a per-stream
//! [`FeatureState`].

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::telemetry::{Field, Row, derived};

macro_rules! features {
    ($( $variant:ident = $name:literal, $unit:literal, $doc:literal; )*) => {
        /// One feature a detector can be trained on.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(into = "&'static str", try_from = "String")]
        pub enum Feature { $( #[doc = $doc] $variant, )* }

        impl Feature {
            pub const ALL: &'static [Feature] = &[ $( Feature::$variant, )* ];

            pub fn name(self) -> &'static str {
                match self { $( Feature::$variant => $name, )* }
            }

            pub fn unit(self) -> &'static str {
                match self { $( Feature::$variant => $unit, )* }
            }

            pub fn doc(self) -> &'static str {
                match self { $( Feature::$variant => $doc, )* }
            }
        }
    };
}

features! {
    Roll = "roll", "rad", "roll angle";
    Pitch = "pitch", "rad", "pitch angle";
    YawSin = "yaw_sin", "1", "sine of yaw: the paper's yaw without the jump at ±π";
    YawCos = "yaw_cos", "1", "cosine of yaw";
    RollSpeed = "rollspeed", "rad/s", "roll rate";
    PitchSpeed = "pitchspeed", "rad/s", "pitch rate";
    YawSpeed = "yawspeed", "rad/s", "yaw rate";
    AirspeedChange = "airspeedchange", "m/s", "airspeed minus the previous row's (0 on the first row)";
    MotorSpread = "motor_spread", "us", "highest minus lowest motor output (SERVO_OUTPUT_RAW): one motor working harder than the others";
    MotorTrimShift = "motor_trim_shift", "%", "how far one motor's output has moved against the others from its level earlier in the flight, yaw turns taken out (0 until that level is known): a motor losing thrust";
    Vibration = "vibration", "m/s/s", "vibration level, length of the x/y/z vector (VIBRATION)";
    ClipRate = "clip_rate", "count", "accelerometer clip events since the previous row, all IMUs";
    AccelDisagreement = "accel_disagreement", "m/s/s", "largest difference between the acceleration vectors of two IMUs";
    GyroDisagreement = "gyro_disagreement", "rad/s", "largest difference between the rotation-rate vectors of two IMUs";
    EkfVel = "ekf_vel", "ratio", "EKF velocity innovation test ratio";
    EkfPosHoriz = "ekf_pos_horiz", "ratio", "EKF horizontal position test ratio";
    EkfPosVert = "ekf_pos_vert", "ratio", "EKF vertical position test ratio";
    EkfCompass = "ekf_compass", "ratio", "EKF compass test ratio";
    BatterySag = "battery_sag", "V", "battery voltage below the highest seen so far in the stream (sag under load plus use)";
    GpsDisagreement = "gps_disagreement", "m", "horizontal distance between the raw GPS fix and the fused position";
    RollError = "roll_error", "rad", "roll minus desired roll (NAV_CONTROLLER_OUTPUT)";
    PitchError = "pitch_error", "rad", "pitch minus desired pitch";
    HeadingError = "heading_error", "rad", "heading minus desired heading, wrapped to [-π, π)";
    AltError = "alt_error", "m", "altitude error of the position controller";
    XtrackError = "xtrack_error", "m", "cross-track error";
    AltDisagreement = "alt_disagreement", "m", "secondary estimator (AHRS2) altitude minus the fused altitude: a failed or stuck barometer";
}

impl Feature {
    pub fn from_name(name: &str) -> Option<Feature> {
        Feature::ALL.iter().copied().find(|f| f.name() == name)
    }
}

impl From<Feature> for &'static str {
    fn from(f: Feature) -> &'static str {
        f.name()
    }
}

/// A feature name radd does not know.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown feature `{0}`")]
pub struct UnknownFeature(pub String);

impl TryFrom<String> for Feature {
    type Error = UnknownFeature;
    fn try_from(s: String) -> Result<Self, UnknownFeature> {
        Feature::from_name(&s).ok_or(UnknownFeature(s))
    }
}

impl std::fmt::Display for Feature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The paper's seven variables; yaw becomes its sine and cosine so that a turn through
/// north is not a jump of 2π.
pub const PAPER: &[Feature] = &[
    Feature::Roll,
    Feature::Pitch,
    Feature::YawSin,
    Feature::YawCos,
    Feature::RollSpeed,
    Feature::PitchSpeed,
    Feature::YawSpeed,
    Feature::AirspeedChange,
];

/// What the paper ignored: motors, vibration, sensor and estimator disagreement, EKF
/// health, battery, and errors against the controller's targets. None of them depends on
/// where the mission goes.
pub const EXTENDED: &[Feature] = &[
    Feature::MotorSpread,
    Feature::MotorTrimShift,
    Feature::Vibration,
    Feature::ClipRate,
    Feature::AccelDisagreement,
    Feature::GyroDisagreement,
    Feature::EkfVel,
    Feature::EkfPosHoriz,
    Feature::EkfPosVert,
    Feature::EkfCompass,
    Feature::BatterySag,
    Feature::GpsDisagreement,
    Feature::RollError,
    Feature::PitchError,
    Feature::HeadingError,
    Feature::AltError,
    Feature::XtrackError,
    Feature::AltDisagreement,
];

/// A `--features` list that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FeatureListError {
    #[error("unknown feature `{0}` (known: paper, extended, {known})", known = known_features())]
    Unknown(String),
    #[error("feature `{0}` is listed twice")]
    Twice(String),
    #[error("no features given")]
    Empty,
}

fn known_features() -> String {
    Feature::ALL
        .iter()
        .map(|f| f.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Parses `paper`, `extended`, or a comma-separated list of feature names.
///
/// # Errors
/// A name is unknown or given twice, or the list is empty.
pub fn parse_feature_list(s: &str) -> Result<Vec<Feature>, FeatureListError> {
    match s.trim() {
        "paper" => return Ok(PAPER.to_vec()),
        "extended" => return Ok(EXTENDED.to_vec()),
        _ => {}
    }
    let mut out = Vec::new();
    for name in s.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let f = Feature::from_name(name).ok_or_else(|| FeatureListError::Unknown(name.into()))?;
        if out.contains(&f) {
            return Err(FeatureListError::Twice(name.into()));
        }
        out.push(f);
    }
    if out.is_empty() {
        return Err(FeatureListError::Empty);
    }
    Ok(out)
}

/// What extraction remembers from one row to the next within one stream.
#[derive(Debug, Clone, Default)]
pub struct FeatureState {
    prev_airspeed: Option<f64>,
    prev_clips: Option<f64>,
    max_voltage: Option<f64>,
}

fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Why one feature of a row cannot be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Unavailable {
    #[error("{} missing", .0.name())]
    Missing(Field),
    #[error("value is {0}")]
    NotFinite(f64),
    #[error("fewer than two motor outputs (SERVO_OUTPUT_RAW)")]
    FewMotors,
    #[error("fewer than two IMUs report")]
    FewImus,
    #[error("no 3D GPS fix")]
    NoGpsFix,
    #[error("no position yet")]
    NoPosition,
}

/// The first feature of a row that cannot be computed, and why.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{feature}: {why}")]
pub struct FeatureError {
    pub feature: Feature,
    pub why: Unavailable,
}

fn need(row: &Row, field: Field) -> Result<f64, Unavailable> {
    row.get(field).ok_or(Unavailable::Missing(field))
}

const CLIPS: [Field; 3] = [Field::Clipping0, Field::Clipping1, Field::Clipping2];

impl FeatureState {
    pub fn new() -> FeatureState {
        FeatureState::default()
    }

    /// Remembers what the next row's features need. Called once per row, whether or not
    /// the row could be scored, so a missing value does not shift the next difference.
    fn advance(&mut self, row: &Row) {
        self.prev_airspeed = row.get(Field::Airspeed);
        let clips: Option<f64> = CLIPS.iter().map(|&f| row.get(f)).sum();
        if clips.is_some() {
            self.prev_clips = clips;
        }
        if let Some(v) = row.get(Field::BatteryVoltage).filter(|v| v.is_finite()) {
            self.max_voltage = Some(self.max_voltage.map_or(v, |m| m.max(v)));
        }
    }

    fn value(&self, f: Feature, row: &Row) -> Result<f64, Unavailable> {
        Ok(match f {
            Feature::Roll => need(row, Field::Roll)?,
            Feature::Pitch => need(row, Field::Pitch)?,
            Feature::YawSin => need(row, Field::Yaw)?.sin(),
            Feature::YawCos => need(row, Field::Yaw)?.cos(),
            Feature::RollSpeed => need(row, Field::RollSpeed)?,
            Feature::PitchSpeed => need(row, Field::PitchSpeed)?,
            Feature::YawSpeed => need(row, Field::YawSpeed)?,
            Feature::AirspeedChange => {
                let a = need(row, Field::Airspeed)?;
                self.prev_airspeed.map_or(0.0, |p| a - p)
            }
            Feature::MotorSpread => {
                // Outputs at 0 are channels with nothing configured, not stopped motors
                // (a stopped motor still gets its minimum PWM).
                let active: Vec<f64> = Field::SERVOS
                    .iter()
                    .filter_map(|&m| row.get(m))
                    .filter(|&v| v > 0.0)
                    .collect();
                if active.len() < 2 {
                    return Err(Unavailable::FewMotors);
                }
                let max = active.iter().copied().fold(f64::MIN, f64::max);
                let min = active.iter().copied().fold(f64::MAX, f64::min);
                max - min
            }
            Feature::MotorTrimShift => match row.get(Field::MotorTrimShift) {
                Some(shift) => shift,
                // The shift needs half a minute of this flight's motors; before that,
                // and on the ground, nothing has moved from a level yet.
                None if row.get(Field::MotorSpread).is_some() || row.armed == Some(false) => 0.0,
                None => return Err(Unavailable::FewMotors),
            },
            Feature::Vibration => {
                let x = need(row, Field::VibrationX)?;
                let y = need(row, Field::VibrationY)?;
                let z = need(row, Field::VibrationZ)?;
                (x * x + y * y + z * z).sqrt()
            }
            Feature::ClipRate => {
                let now: f64 = CLIPS
                    .iter()
                    .map(|&c| need(row, c))
                    .sum::<Result<f64, Unavailable>>()?;
                // Counters restart at a reboot: a drop is not negative clipping.
                self.prev_clips.map_or(0.0, |p| (now - p).max(0.0))
            }
            Feature::AccelDisagreement => {
                derived::imu_disagreement(row)
                    .ok_or(Unavailable::FewImus)?
                    .0
            }
            Feature::GyroDisagreement => {
                derived::imu_disagreement(row)
                    .ok_or(Unavailable::FewImus)?
                    .1
            }
            Feature::EkfVel => need(row, Field::EkfVelVariance)?,
            Feature::EkfPosHoriz => need(row, Field::EkfPosHorizVariance)?,
            Feature::EkfPosVert => need(row, Field::EkfPosVertVariance)?,
            Feature::EkfCompass => need(row, Field::EkfCompassVariance)?,
            Feature::BatterySag => {
                let v = need(row, Field::BatteryVoltage)?;
                self.max_voltage.map_or(0.0, |m| (m - v).max(0.0))
            }
            Feature::GpsDisagreement => {
                const M_PER_DEG: f64 = 111_320.0;
                if row
                    .get(Field::FixType)
                    .is_some_and(|f| f < derived::GPS_3D_FIX)
                {
                    return Err(Unavailable::NoGpsFix);
                }
                let (lat, lon) = (need(row, Field::Lat)?, need(row, Field::Lon)?);
                let (glat, glon) = (need(row, Field::GpsLat)?, need(row, Field::GpsLon)?);
                if (glat == 0.0 && glon == 0.0) || (lat == 0.0 && lon == 0.0) {
                    return Err(Unavailable::NoPosition);
                }
                let dn = (glat - lat) * M_PER_DEG;
                let de = wrap_pi((glon - lon).to_radians()).to_degrees()
                    * M_PER_DEG
                    * lat.to_radians().cos();
                dn.hypot(de)
            }
            Feature::RollError => need(row, Field::RollError)?,
            Feature::PitchError => need(row, Field::PitchError)?,
            Feature::HeadingError => {
                wrap_pi((need(row, Field::Heading)? - need(row, Field::NavBearing)?).to_radians())
            }
            Feature::AltError => need(row, Field::AltError)?,
            Feature::XtrackError => need(row, Field::XtrackError)?,
            Feature::AltDisagreement => need(row, Field::Ahrs2Alt)? - need(row, Field::AltMsl)?,
        })
    }

    /// Computes `features` of `row` into `out` (same length) and moves the state on.
    /// `Err` names the first feature that cannot be computed and why.
    pub fn extract(
        &mut self,
        features: &[Feature],
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), FeatureError> {
        self.extract_except(features, row, out, |_| false)
    }

    /// As [`FeatureState::extract`], but a feature `unused(index)` may be missing: it
    /// is set to 0 and does not make the row fail.
    pub fn extract_except(
        &mut self,
        features: &[Feature],
        row: &Row,
        out: &mut [f64],
        unused: impl Fn(usize) -> bool,
    ) -> Result<(), FeatureError> {
        let mut result = Ok(());
        for (j, (f, slot)) in features.iter().zip(out.iter_mut()).enumerate() {
            if unused(j) {
                *slot = 0.0;
                continue;
            }
            match self.value(*f, row) {
                Ok(v) if v.is_finite() => *slot = v,
                Ok(v) => {
                    *slot = f64::NAN;
                    if result.is_ok() {
                        result = Err(FeatureError {
                            feature: *f,
                            why: Unavailable::NotFinite(v),
                        });
                    }
                }
                Err(why) => {
                    *slot = f64::NAN;
                    if result.is_ok() {
                        result = Err(FeatureError { feature: *f, why });
                    }
                }
            }
        }
        self.advance(row);
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64) -> Row {
        let mut r = Row::empty(t);
        r.set(Field::Yaw, 3.1);
        r.set(Field::Airspeed, 5.0);
        r
    }

    #[test]
    fn names_round_trip_and_lists_parse() {
        for f in Feature::ALL {
            assert_eq!(Feature::from_name(f.name()), Some(*f));
        }
        assert_eq!(parse_feature_list("paper").unwrap(), PAPER);
        assert_eq!(
            parse_feature_list("roll, motor_spread").unwrap(),
            vec![Feature::Roll, Feature::MotorSpread]
        );
        assert!(
            parse_feature_list("roll,rol")
                .unwrap_err()
                .to_string()
                .contains("`rol`")
        );
        assert!(parse_feature_list("roll,roll").is_err());
    }

    #[test]
    fn yaw_has_no_jump_at_pi_and_heading_error_wraps() {
        let mut s = FeatureState::new();
        let mut a = [0.0; 2];
        let mut b = [0.0; 2];
        let mut r = row(0.0);
        s.extract(&[Feature::YawSin, Feature::YawCos], &r, &mut a)
            .unwrap();
        r.set(Field::Yaw, -3.1);
        s.extract(&[Feature::YawSin, Feature::YawCos], &r, &mut b)
            .unwrap();
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!(d < 0.1, "yaw 3.1 and -3.1 are 0.08 rad apart, got {d}");

        r.set(Field::Heading, 359.0);
        r.set(Field::NavBearing, 1.0);
        let mut e = [0.0];
        s.extract(&[Feature::HeadingError], &r, &mut e).unwrap();
        assert!((e[0] + 2f64.to_radians()).abs() < 1e-9, "{}", e[0]);
    }

    #[test]
    fn airspeed_change_uses_previous_row_and_missing_is_named() {
        let mut s = FeatureState::new();
        let mut out = [0.0];
        let r = row(0.0);
        s.extract(&[Feature::AirspeedChange], &r, &mut out).unwrap();
        assert_eq!(out[0], 0.0);
        let mut r2 = row(1.0);
        r2.set(Field::Airspeed, 6.5);
        s.extract(&[Feature::AirspeedChange], &r2, &mut out)
            .unwrap();
        assert_eq!(out[0], 1.5);
        let err = s
            .extract(
                &[Feature::AirspeedChange, Feature::Roll],
                &row(2.0),
                &mut [0.0; 2],
            )
            .unwrap_err();
        assert_eq!(err.to_string(), "roll: roll missing");
        let mut bad = row(3.0);
        bad.set(Field::Roll, f64::INFINITY);
        let err = s.extract(&[Feature::Roll], &bad, &mut out).unwrap_err();
        assert_eq!(err.to_string(), "roll: value is inf");
    }

    #[test]
    fn motor_spread_and_imu_disagreement() {
        let mut r = row(0.0);
        for (m, v) in Field::SERVOS
            .iter()
            .zip([1500.0, 1520.0, 1700.0, 1490.0, 0.0, 0.0, 0.0, 0.0])
        {
            r.set(*m, v);
        }
        for (f, v) in [
            (Field::Accel0X, 0.1),
            (Field::Accel0Y, 0.0),
            (Field::Accel0Z, -9.8),
        ] {
            r.set(f, v);
        }
        for (f, v) in [
            (Field::Accel1X, 0.4),
            (Field::Accel1Y, 0.4),
            (Field::Accel1Z, -9.8),
        ] {
            r.set(f, v);
        }
        for f in [
            Field::Accel2X,
            Field::Accel2Y,
            Field::Accel2Z,
            Field::Gyro2X,
            Field::Gyro2Y,
            Field::Gyro2Z,
        ] {
            r.set(f, 0.0);
        }
        for f in [
            Field::Gyro0X,
            Field::Gyro0Y,
            Field::Gyro0Z,
            Field::Gyro1X,
            Field::Gyro1Y,
        ] {
            r.set(f, 0.0);
        }
        r.set(Field::Gyro1Z, 0.2);
        let mut out = [0.0; 3];
        let feats = [
            Feature::MotorSpread,
            Feature::AccelDisagreement,
            Feature::GyroDisagreement,
        ];
        FeatureState::new().extract(&feats, &r, &mut out).unwrap();
        assert_eq!(out[0], 210.0);
        assert!(
            (out[1] - 0.5).abs() < 1e-12,
            "the absent third IMU must not count: {}",
            out[1]
        );
        assert!((out[2] - 0.2).abs() < 1e-12);
    }
}
