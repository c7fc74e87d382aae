//! The canonical row's numeric fields: one table with each field's name, unit, how samples
//! within a bucket are combined, and what it means. Everything that names a field (CSV
//! headers, rules, features, JSON output) goes through this table.

use serde::{Deserialize, Serialize};

/// How the samples of one field that fall into one row's bucket become the row's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Combine {
    /// Arithmetic mean.
    Mean,
    /// Circular mean of an angle in radians (yaw, bearings): a plain mean of 350° and 10°
    /// would say 180°.
    AngleRad,
    /// Circular mean of an angle in degrees.
    AngleDeg,
    /// The last sample: counters, flags and bit sets, which must not be averaged.
    Last,
    /// The largest sample: latencies and gaps, where the worst case is what matters.
    Max,
}

macro_rules! fields {
    ($( $variant:ident = $name:literal, $unit:literal, $combine:ident, $doc:literal; )*) => {
        /// A numeric field of the canonical row.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(into = "&'static str", try_from = "String")]
        pub enum Field { $( #[doc = $doc] $variant, )* }

        /// Name, unit, combination and meaning of every field, in row order.
        pub const FIELDS: &[FieldInfo] = &[
            $( FieldInfo { field: Field::$variant, name: $name, unit: $unit, combine: Combine::$combine, doc: $doc }, )*
        ];
    };
}

/// What the table says about one field.
#[derive(Debug, Clone, Copy)]
pub struct FieldInfo {
    pub field: Field,
    pub name: &'static str,
    pub unit: &'static str,
    pub combine: Combine,
    pub doc: &'static str,
}

fields! {
    Roll = "roll", "rad", Mean, "roll angle (ATTITUDE)";
    Pitch = "pitch", "rad", Mean, "pitch angle (ATTITUDE)";
    Yaw = "yaw", "rad", AngleRad, "yaw angle (ATTITUDE)";
    RollSpeed = "rollspeed", "rad/s", Mean, "roll rate (ATTITUDE)";
    PitchSpeed = "pitchspeed", "rad/s", Mean, "pitch rate (ATTITUDE)";
    YawSpeed = "yawspeed", "rad/s", Mean, "yaw rate (ATTITUDE)";
    Lat = "lat", "deg", Mean, "latitude of the fused position (GLOBAL_POSITION_INT)";
    Lon = "lon", "deg", Mean, "longitude of the fused position (GLOBAL_POSITION_INT)";
    AltMsl = "alt_msl", "m", Mean, "altitude above mean sea level (GLOBAL_POSITION_INT)";
    RelativeAlt = "relative_alt", "m", Mean, "altitude above home (GLOBAL_POSITION_INT)";
    Vx = "vx", "m/s", Mean, "velocity north (GLOBAL_POSITION_INT, DataFlash XKF1)";
    Vy = "vy", "m/s", Mean, "velocity east (GLOBAL_POSITION_INT, DataFlash XKF1)";
    Vz = "vz", "m/s", Mean, "velocity down (GLOBAL_POSITION_INT, DataFlash XKF1)";
    NavRoll = "nav_roll", "rad", Mean, "desired roll (NAV_CONTROLLER_OUTPUT)";
    NavPitch = "nav_pitch", "rad", Mean, "desired pitch (NAV_CONTROLLER_OUTPUT)";
    NavBearing = "nav_bearing", "deg", AngleDeg, "current desired heading (NAV_CONTROLLER_OUTPUT)";
    TargetBearing = "target_bearing", "deg", AngleDeg, "bearing to the current waypoint (NAV_CONTROLLER_OUTPUT)";
    WpDist = "wp_dist", "m", Mean, "distance to the current waypoint (NAV_CONTROLLER_OUTPUT)";
    AltError = "alt_error", "m", Mean, "altitude error (NAV_CONTROLLER_OUTPUT)";
    XtrackError = "xtrack_error", "m", Mean, "cross-track error (NAV_CONTROLLER_OUTPUT)";
    Chan1Raw = "chan1_raw", "us", Mean, "RC input channel 1 (RC_CHANNELS)";
    Chan2Raw = "chan2_raw", "us", Mean, "RC input channel 2 (RC_CHANNELS)";
    Chan3Raw = "chan3_raw", "us", Mean, "RC input channel 3 (RC_CHANNELS)";
    Chan4Raw = "chan4_raw", "us", Mean, "RC input channel 4 (RC_CHANNELS)";
    Airspeed = "airspeed", "m/s", Mean, "airspeed (VFR_HUD)";
    Groundspeed = "groundspeed", "m/s", Mean, "ground speed (VFR_HUD)";
    Throttle = "throttle", "%", Mean, "throttle output (VFR_HUD)";
    Climb = "climb", "m/s", Mean, "climb rate, up positive (VFR_HUD)";
    Heading = "heading", "deg", AngleDeg, "heading (VFR_HUD)";
    SatellitesVisible = "satellites_visible", "count", Last, "satellites used by GPS 1 (GPS_RAW_INT)";
    FixType = "fix_type", "enum", Last, "GPS 1 fix type: 0-1 none, 2 2D, 3 3D, 4+ DGPS/RTK (GPS_RAW_INT)";
    GpsEph = "gps_eph", "ratio", Mean, "GPS 1 horizontal dilution of precision, HDOP (GPS_RAW_INT eph/100, DataFlash GPS HDop)";
    GpsLat = "gps_lat", "deg", Mean, "raw GPS 1 latitude (GPS_RAW_INT)";
    GpsLon = "gps_lon", "deg", Mean, "raw GPS 1 longitude (GPS_RAW_INT)";
    GpsHAcc = "gps_hacc", "m", Mean, "GPS 1 horizontal position accuracy (DataFlash GPA HAcc)";
    GpsVAcc = "gps_vacc", "m", Mean, "GPS 1 vertical position accuracy (DataFlash GPA VAcc)";
    BatteryVoltage = "battery_voltage", "V", Mean, "battery voltage (SYS_STATUS)";
    BatteryCurrent = "battery_current", "A", Mean, "battery current (SYS_STATUS)";
    BatteryRemaining = "battery_remaining", "%", Last, "battery remaining (SYS_STATUS)";
    VibrationX = "vibration_x", "m/s/s", Mean, "vibration level, x (VIBRATION)";
    VibrationY = "vibration_y", "m/s/s", Mean, "vibration level, y (VIBRATION)";
    VibrationZ = "vibration_z", "m/s/s", Mean, "vibration level, z (VIBRATION)";
    Clipping0 = "clipping_0", "count", Last, "accelerometer 0 clip count since boot (VIBRATION)";
    Clipping1 = "clipping_1", "count", Last, "accelerometer 1 clip count since boot (VIBRATION)";
    Clipping2 = "clipping_2", "count", Last, "accelerometer 2 clip count since boot (VIBRATION)";
    Servo1 = "servo1", "us", Mean, "servo/motor output 1 (SERVO_OUTPUT_RAW)";
    Servo2 = "servo2", "us", Mean, "servo/motor output 2 (SERVO_OUTPUT_RAW)";
    Servo3 = "servo3", "us", Mean, "servo/motor output 3 (SERVO_OUTPUT_RAW)";
    Servo4 = "servo4", "us", Mean, "servo/motor output 4 (SERVO_OUTPUT_RAW)";
    Servo5 = "servo5", "us", Mean, "servo/motor output 5 (SERVO_OUTPUT_RAW)";
    Servo6 = "servo6", "us", Mean, "servo/motor output 6 (SERVO_OUTPUT_RAW)";
    Servo7 = "servo7", "us", Mean, "servo/motor output 7 (SERVO_OUTPUT_RAW)";
    Servo8 = "servo8", "us", Mean, "servo/motor output 8 (SERVO_OUTPUT_RAW)";
    PressAbs = "press_abs", "hPa", Mean, "barometer 1 absolute pressure (SCALED_PRESSURE)";
    BaroTemp = "baro_temp", "degC", Mean, "barometer 1 temperature (SCALED_PRESSURE)";
    PressAbs2 = "press_abs2", "hPa", Mean, "barometer 2 absolute pressure (SCALED_PRESSURE2)";
    Accel0X = "accel0_x", "m/s/s", Mean, "IMU 0 acceleration x (RAW_IMU)";
    Accel0Y = "accel0_y", "m/s/s", Mean, "IMU 0 acceleration y (RAW_IMU)";
    Accel0Z = "accel0_z", "m/s/s", Mean, "IMU 0 acceleration z (RAW_IMU)";
    Gyro0X = "gyro0_x", "rad/s", Mean, "IMU 0 rotation rate x (RAW_IMU)";
    Gyro0Y = "gyro0_y", "rad/s", Mean, "IMU 0 rotation rate y (RAW_IMU)";
    Gyro0Z = "gyro0_z", "rad/s", Mean, "IMU 0 rotation rate z (RAW_IMU)";
    Accel1X = "accel1_x", "m/s/s", Mean, "IMU 1 acceleration x (SCALED_IMU2)";
    Accel1Y = "accel1_y", "m/s/s", Mean, "IMU 1 acceleration y (SCALED_IMU2)";
    Accel1Z = "accel1_z", "m/s/s", Mean, "IMU 1 acceleration z (SCALED_IMU2)";
    Gyro1X = "gyro1_x", "rad/s", Mean, "IMU 1 rotation rate x (SCALED_IMU2)";
    Gyro1Y = "gyro1_y", "rad/s", Mean, "IMU 1 rotation rate y (SCALED_IMU2)";
    Gyro1Z = "gyro1_z", "rad/s", Mean, "IMU 1 rotation rate z (SCALED_IMU2)";
    Accel2X = "accel2_x", "m/s/s", Mean, "IMU 2 acceleration x (SCALED_IMU3)";
    Accel2Y = "accel2_y", "m/s/s", Mean, "IMU 2 acceleration y (SCALED_IMU3)";
    Accel2Z = "accel2_z", "m/s/s", Mean, "IMU 2 acceleration z (SCALED_IMU3)";
    Gyro2X = "gyro2_x", "rad/s", Mean, "IMU 2 rotation rate x (SCALED_IMU3)";
    Gyro2Y = "gyro2_y", "rad/s", Mean, "IMU 2 rotation rate y (SCALED_IMU3)";
    Gyro2Z = "gyro2_z", "rad/s", Mean, "IMU 2 rotation rate z (SCALED_IMU3)";
    EkfFlags = "ekf_flags", "bits", Last, "EKF status flags (EKF_STATUS_REPORT)";
    EkfVelVariance = "ekf_vel_variance", "ratio", Mean, "EKF velocity innovation test ratio (EKF_STATUS_REPORT)";
    EkfPosHorizVariance = "ekf_pos_horiz_variance", "ratio", Mean, "EKF horizontal position test ratio (EKF_STATUS_REPORT)";
    EkfPosVertVariance = "ekf_pos_vert_variance", "ratio", Mean, "EKF vertical position test ratio (EKF_STATUS_REPORT)";
    EkfCompassVariance = "ekf_compass_variance", "ratio", Mean, "EKF compass test ratio (EKF_STATUS_REPORT)";
    EkfTerrainVariance = "ekf_terrain_variance", "ratio", Mean, "EKF terrain altitude test ratio (EKF_STATUS_REPORT)";
    Ahrs2Roll = "ahrs2_roll", "rad", Mean, "secondary estimator roll (AHRS2)";
    Ahrs2Pitch = "ahrs2_pitch", "rad", Mean, "secondary estimator pitch (AHRS2)";
    Ahrs2Alt = "ahrs2_alt", "m", Mean, "secondary estimator altitude MSL (AHRS2)";
    WindSpeed = "wind_speed", "m/s", Mean, "estimated wind speed (WIND)";
    WindDirection = "wind_direction", "deg", AngleDeg, "estimated wind direction, from (WIND)";
    GyroPresent = "gyro_present", "bool", Last, "a 3D gyro is present (SYS_STATUS)";
    GyroEnabled = "gyro_enabled", "bool", Last, "the 3D gyro is enabled (SYS_STATUS)";
    GyroHealthy = "gyro_healthy", "bool", Last, "the 3D gyro is healthy (SYS_STATUS)";
    AccelPresent = "accel_present", "bool", Last, "a 3D accelerometer is present (SYS_STATUS)";
    AccelEnabled = "accel_enabled", "bool", Last, "the 3D accelerometer is enabled (SYS_STATUS)";
    AccelHealthy = "accel_healthy", "bool", Last, "the 3D accelerometer is healthy (SYS_STATUS)";
    MagPresent = "mag_present", "bool", Last, "a 3D magnetometer is present (SYS_STATUS)";
    MagEnabled = "mag_enabled", "bool", Last, "the 3D magnetometer is enabled (SYS_STATUS)";
    MagHealthy = "mag_healthy", "bool", Last, "the 3D magnetometer is healthy (SYS_STATUS)";
    BaroPresent = "baro_present", "bool", Last, "an absolute pressure sensor is present (SYS_STATUS)";
    BaroEnabled = "baro_enabled", "bool", Last, "the absolute pressure sensor is enabled (SYS_STATUS)";
    BaroHealthy = "baro_healthy", "bool", Last, "the absolute pressure sensor is healthy (SYS_STATUS)";
    GpsPresent = "gps_present", "bool", Last, "a GPS is present (SYS_STATUS)";
    GpsEnabled = "gps_enabled", "bool", Last, "the GPS is enabled (SYS_STATUS)";
    GpsHealthy = "gps_healthy", "bool", Last, "the GPS is healthy (SYS_STATUS; ArduPilot keeps it set while the fix is lost)";
    GpsStatus = "GPS_status", "bool", Last, "the paper's GPS status flag (1 = fine); CSV input only";
    GyroStatus = "Gyro_status", "bool", Last, "the paper's gyro status flag (1 = fine); CSV input only";
    AccelStatus = "Accel_status", "bool", Last, "the paper's accelerometer status flag (1 = fine); CSV input only";
    BaroStatus = "Baro_status", "bool", Last, "the paper's barometer status flag (1 = fine); CSV input only";
    PreArmError = "PreArm_error", "bool", Last, "the paper's pre-arm error flag; CSV input only";
    HomeLat = "home_lat", "deg", Last, "home latitude (HOME_POSITION)";
    HomeLon = "home_lon", "deg", Last, "home longitude (HOME_POSITION)";
    HomeAlt = "home_alt", "m", Last, "home altitude MSL (HOME_POSITION)";
    HomeDist = "home_dist", "m", Mean, "horizontal distance from home, derived from position and home";
    MissionSeq = "mission_seq", "index", Last, "current mission item (MISSION_CURRENT)";
    MissionTotal = "mission_total", "index", Last, "index of the mission's last item (MISSION_CURRENT total)";
    MissionReached = "mission_reached", "index", Last, "last mission item reached (MISSION_ITEM_REACHED)";
    Landed = "landed", "bool", Last, "1 on the ground, 0 flying (EXTENDED_SYS_STATE, HEARTBEAT system_status, DataFlash EV, else the height above where the vehicle armed); missing when unknown";
    MessageRate = "message_rate", "msg/s", Last, "vehicle messages received during the row";
    RollError = "roll_error", "rad", Mean, "roll minus the autopilot's desired roll (derived)";
    PitchError = "pitch_error", "rad", Mean, "pitch minus the autopilot's desired pitch (derived)";
    AccelDisagreement = "accel_disagreement", "m/s/s", Last, "largest distance between the acceleration vectors of two IMUs that report (derived)";
    GyroDisagreement = "gyro_disagreement", "rad/s", Last, "largest distance between the rotation-rate vectors of two IMUs that report (derived)";
    GpsFixSinceArmed = "gps_fix_since_armed", "bool", Last, "1 once the GPS has had a 3D fix since the vehicle armed, 0 before (derived): a vehicle armed without a fix (indoors, in a mode that needs none) has no fix to lose";
    GpsOffset = "gps_offset", "m", Last, "distance from the raw GPS 1 position to the fused one, with a 3D fix (derived)";
    MotorMax = "motor_max", "%", Mean, "highest motor output, as a share of 1000-2000 us, while armed (derived; the motors from the frame or SERVOn_FUNCTION)";
    MotorSpread = "motor_spread", "%", Mean, "highest minus lowest motor output, as a share of 1000-2000 us, while armed (derived)";
    MotorTrimShift = "motor_trim_shift", "%", Mean, "how far one motor's output has moved against the others from its level over this flight's earlier half minute (the last 5 s left out), yaw turns taken out, held for a second, as a share of 1000-2000 us (derived): a motor, propeller or ESC losing thrust, made up for by the others";
    MotorTrimMotor = "motor_trim_motor", "index", Last, "with motor_trim_shift, the motor (its output number) driven furthest up against its level, unless a motor is at the top of its range (derived): a motor losing thrust is driven harder, the one across from it softer";
    VoltsPerCell = "volts_per_cell", "V", Last, "battery voltage per cell, the cells counted from the resting voltage before arming (derived)";
    CellSag = "cell_sag", "V", Last, "volts per cell below what this flight's pack gave at the same current (derived: the pack fitted over the last minute of flight)";
    ClipRate = "clip_rate", "count/s", Last, "accelerometer clipping events per second, all IMUs (derived from the clip counters)";
    WindLean = "wind_lean", "%", Mean, "share of the vehicle's lean limit (ANGLE_MAX, 30 degrees unless the log says) that the air takes: the accelerometers' push in the body's plane that does not oppose the vehicle's own ground velocity (derived)";
    RateSwing = "rate_swing", "rad/s", Last, "how far the roll and pitch rates swing: the standard deviation of their samples over the last second, combined (derived)";
}

impl Field {
    pub const COUNT: usize = FIELDS.len();

    /// The servo (motor) outputs a row carries, output 1 first.
    pub const SERVOS: [Field; 8] = [
        Field::Servo1,
        Field::Servo2,
        Field::Servo3,
        Field::Servo4,
        Field::Servo5,
        Field::Servo6,
        Field::Servo7,
        Field::Servo8,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn info(self) -> &'static FieldInfo {
        &FIELDS[self.index()]
    }

    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// Looks a field up by its name as written in CSV headers and rules files.
    pub fn from_name(name: &str) -> Option<Field> {
        FIELDS.iter().find(|f| f.name == name).map(|f| f.field)
    }

    pub fn all() -> impl Iterator<Item = Field> {
        FIELDS.iter().map(|f| f.field)
    }
}

impl From<Field> for &'static str {
    fn from(f: Field) -> &'static str {
        f.name()
    }
}

/// A row field name radd does not know.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown field `{0}`")]
pub struct UnknownField(pub String);

impl TryFrom<String> for Field {
    type Error = UnknownField;
    fn try_from(s: String) -> Result<Self, UnknownField> {
        Field::from_name(&s).ok_or(UnknownField(s))
    }
}

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_in_enum_order_with_unique_names() {
        for (i, info) in FIELDS.iter().enumerate() {
            assert_eq!(info.field.index(), i, "{} out of order", info.name);
            assert_eq!(Field::from_name(info.name), Some(info.field));
        }
        let mut names: Vec<_> = FIELDS.iter().map(|f| f.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), FIELDS.len());
    }
}
