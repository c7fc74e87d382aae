//! Which message fills which field: the one table for every input format, and the small
//! adapters that read values out of MAVLink messages (and DataFlash records) by the names
//! the table uses.

use std::collections::HashMap;
use std::sync::OnceLock;

use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};

use super::field::Field;

/// The input formats the table covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    Mavlink,
    DataFlash,
}

/// One line of the table: `message.key × scale` becomes `field`.
#[derive(Debug, Clone, Copy)]
pub struct Binding {
    pub format: Format,
    pub message: &'static str,
    pub key: &'static str,
    pub field: Field,
    pub scale: f64,
}

const DEG: f64 = std::f64::consts::PI / 180.0;
const E7: f64 = 1e-7;
const MILLI: f64 = 1e-3;
const CENTI: f64 = 1e-2;
/// ArduPilot sends RAW_IMU and SCALED_IMUn accelerations in milli-g.
const MILLI_G: f64 = super::STANDARD_GRAVITY * 1e-3;

macro_rules! table {
    ($( $fmt:ident $msg:literal . $key:literal => $field:ident * $scale:expr; )*) => {
        /// The mapping table.
        pub const BINDINGS: &[Binding] = &[
            $( Binding { format: Format::$fmt, message: $msg, key: $key, field: Field::$field, scale: $scale }, )*
        ];
    };
}

table! {
    Mavlink "ATTITUDE"."roll" => Roll * 1.0;
    Mavlink "ATTITUDE"."pitch" => Pitch * 1.0;
    Mavlink "ATTITUDE"."yaw" => Yaw * 1.0;
    Mavlink "ATTITUDE"."rollspeed" => RollSpeed * 1.0;
    Mavlink "ATTITUDE"."pitchspeed" => PitchSpeed * 1.0;
    Mavlink "ATTITUDE"."yawspeed" => YawSpeed * 1.0;
    Mavlink "GLOBAL_POSITION_INT"."lat" => Lat * E7;
    Mavlink "GLOBAL_POSITION_INT"."lon" => Lon * E7;
    Mavlink "GLOBAL_POSITION_INT"."alt" => AltMsl * MILLI;
    Mavlink "GLOBAL_POSITION_INT"."relative_alt" => RelativeAlt * MILLI;
    Mavlink "GLOBAL_POSITION_INT"."vx" => Vx * CENTI;
    Mavlink "GLOBAL_POSITION_INT"."vy" => Vy * CENTI;
    Mavlink "GLOBAL_POSITION_INT"."vz" => Vz * CENTI;
    Mavlink "NAV_CONTROLLER_OUTPUT"."nav_roll" => NavRoll * DEG;
    Mavlink "NAV_CONTROLLER_OUTPUT"."nav_pitch" => NavPitch * DEG;
    Mavlink "NAV_CONTROLLER_OUTPUT"."nav_bearing" => NavBearing * 1.0;
    Mavlink "NAV_CONTROLLER_OUTPUT"."target_bearing" => TargetBearing * 1.0;
    Mavlink "NAV_CONTROLLER_OUTPUT"."wp_dist" => WpDist * 1.0;
    Mavlink "NAV_CONTROLLER_OUTPUT"."alt_error" => AltError * 1.0;
    Mavlink "NAV_CONTROLLER_OUTPUT"."xtrack_error" => XtrackError * 1.0;
    Mavlink "RC_CHANNELS"."chan1_raw" => Chan1Raw * 1.0;
    Mavlink "RC_CHANNELS"."chan2_raw" => Chan2Raw * 1.0;
    Mavlink "RC_CHANNELS"."chan3_raw" => Chan3Raw * 1.0;
    Mavlink "RC_CHANNELS"."chan4_raw" => Chan4Raw * 1.0;
    Mavlink "VFR_HUD"."airspeed" => Airspeed * 1.0;
    Mavlink "VFR_HUD"."groundspeed" => Groundspeed * 1.0;
    Mavlink "VFR_HUD"."throttle" => Throttle * 1.0;
    Mavlink "VFR_HUD"."climb" => Climb * 1.0;
    Mavlink "VFR_HUD"."heading" => Heading * 1.0;
    Mavlink "GPS_RAW_INT"."satellites_visible" => SatellitesVisible * 1.0;
    Mavlink "GPS_RAW_INT"."fix_type" => FixType * 1.0;
    Mavlink "GPS_RAW_INT"."eph" => GpsEph * CENTI;
    Mavlink "GPS_RAW_INT"."lat" => GpsLat * E7;
    Mavlink "GPS_RAW_INT"."lon" => GpsLon * E7;
    Mavlink "SYS_STATUS"."voltage_battery" => BatteryVoltage * MILLI;
    Mavlink "SYS_STATUS"."current_battery" => BatteryCurrent * CENTI;
    Mavlink "SYS_STATUS"."battery_remaining" => BatteryRemaining * 1.0;
    Mavlink "SYS_STATUS"."gyro_present" => GyroPresent * 1.0;
    Mavlink "SYS_STATUS"."gyro_enabled" => GyroEnabled * 1.0;
    Mavlink "SYS_STATUS"."gyro_healthy" => GyroHealthy * 1.0;
    Mavlink "SYS_STATUS"."accel_present" => AccelPresent * 1.0;
    Mavlink "SYS_STATUS"."accel_enabled" => AccelEnabled * 1.0;
    Mavlink "SYS_STATUS"."accel_healthy" => AccelHealthy * 1.0;
    Mavlink "SYS_STATUS"."mag_present" => MagPresent * 1.0;
    Mavlink "SYS_STATUS"."mag_enabled" => MagEnabled * 1.0;
    Mavlink "SYS_STATUS"."mag_healthy" => MagHealthy * 1.0;
    Mavlink "SYS_STATUS"."baro_present" => BaroPresent * 1.0;
    Mavlink "SYS_STATUS"."baro_enabled" => BaroEnabled * 1.0;
    Mavlink "SYS_STATUS"."baro_healthy" => BaroHealthy * 1.0;
    Mavlink "SYS_STATUS"."gps_present" => GpsPresent * 1.0;
    Mavlink "SYS_STATUS"."gps_enabled" => GpsEnabled * 1.0;
    Mavlink "SYS_STATUS"."gps_healthy" => GpsHealthy * 1.0;
    Mavlink "VIBRATION"."vibration_x" => VibrationX * 1.0;
    Mavlink "VIBRATION"."vibration_y" => VibrationY * 1.0;
    Mavlink "VIBRATION"."vibration_z" => VibrationZ * 1.0;
    Mavlink "VIBRATION"."clipping_0" => Clipping0 * 1.0;
    Mavlink "VIBRATION"."clipping_1" => Clipping1 * 1.0;
    Mavlink "VIBRATION"."clipping_2" => Clipping2 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo1_raw" => Servo1 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo2_raw" => Servo2 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo3_raw" => Servo3 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo4_raw" => Servo4 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo5_raw" => Servo5 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo6_raw" => Servo6 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo7_raw" => Servo7 * 1.0;
    Mavlink "SERVO_OUTPUT_RAW"."servo8_raw" => Servo8 * 1.0;
    Mavlink "SCALED_PRESSURE"."press_abs" => PressAbs * 1.0;
    Mavlink "SCALED_PRESSURE"."temperature" => BaroTemp * CENTI;
    Mavlink "SCALED_PRESSURE2"."press_abs" => PressAbs2 * 1.0;
    Mavlink "RAW_IMU"."xacc" => Accel0X * MILLI_G;
    Mavlink "RAW_IMU"."yacc" => Accel0Y * MILLI_G;
    Mavlink "RAW_IMU"."zacc" => Accel0Z * MILLI_G;
    Mavlink "RAW_IMU"."xgyro" => Gyro0X * MILLI;
    Mavlink "RAW_IMU"."ygyro" => Gyro0Y * MILLI;
    Mavlink "RAW_IMU"."zgyro" => Gyro0Z * MILLI;
    Mavlink "SCALED_IMU2"."xacc" => Accel1X * MILLI_G;
    Mavlink "SCALED_IMU2"."yacc" => Accel1Y * MILLI_G;
    Mavlink "SCALED_IMU2"."zacc" => Accel1Z * MILLI_G;
    Mavlink "SCALED_IMU2"."xgyro" => Gyro1X * MILLI;
    Mavlink "SCALED_IMU2"."ygyro" => Gyro1Y * MILLI;
    Mavlink "SCALED_IMU2"."zgyro" => Gyro1Z * MILLI;
    Mavlink "SCALED_IMU3"."xacc" => Accel2X * MILLI_G;
    Mavlink "SCALED_IMU3"."yacc" => Accel2Y * MILLI_G;
    Mavlink "SCALED_IMU3"."zacc" => Accel2Z * MILLI_G;
    Mavlink "SCALED_IMU3"."xgyro" => Gyro2X * MILLI;
    Mavlink "SCALED_IMU3"."ygyro" => Gyro2Y * MILLI;
    Mavlink "SCALED_IMU3"."zgyro" => Gyro2Z * MILLI;
    Mavlink "EKF_STATUS_REPORT"."flags" => EkfFlags * 1.0;
    Mavlink "EKF_STATUS_REPORT"."velocity_variance" => EkfVelVariance * 1.0;
    Mavlink "EKF_STATUS_REPORT"."pos_horiz_variance" => EkfPosHorizVariance * 1.0;
    Mavlink "EKF_STATUS_REPORT"."pos_vert_variance" => EkfPosVertVariance * 1.0;
    Mavlink "EKF_STATUS_REPORT"."compass_variance" => EkfCompassVariance * 1.0;
    Mavlink "EKF_STATUS_REPORT"."terrain_alt_variance" => EkfTerrainVariance * 1.0;
    Mavlink "AHRS2"."roll" => Ahrs2Roll * 1.0;
    Mavlink "AHRS2"."pitch" => Ahrs2Pitch * 1.0;
    Mavlink "AHRS2"."altitude" => Ahrs2Alt * 1.0;
    Mavlink "WIND"."speed" => WindSpeed * 1.0;
    Mavlink "WIND"."direction" => WindDirection * 1.0;
    Mavlink "HOME_POSITION"."latitude" => HomeLat * E7;
    Mavlink "HOME_POSITION"."longitude" => HomeLon * E7;
    Mavlink "HOME_POSITION"."altitude" => HomeAlt * MILLI;
    Mavlink "MISSION_CURRENT"."seq" => MissionSeq * 1.0;
    Mavlink "MISSION_CURRENT"."total" => MissionTotal * 1.0;
    Mavlink "MISSION_ITEM_REACHED"."seq" => MissionReached * 1.0;
    // DataFlash: values arrive in the unit the log's FMTU declares (deg, m/s, Pa…);
    // messages with an instance column are named MSG[i] and kept apart.
    DataFlash "ATT"."Roll" => Roll * DEG;
    DataFlash "ATT"."Pitch" => Pitch * DEG;
    DataFlash "ATT"."Yaw" => Yaw * DEG;
    DataFlash "ATT"."Yaw" => Heading * 1.0;
    DataFlash "ATT"."DesRoll" => NavRoll * DEG;
    DataFlash "ATT"."DesPitch" => NavPitch * DEG;
    DataFlash "ATT"."DesYaw" => NavBearing * 1.0;
    DataFlash "RATE"."R" => RollSpeed * DEG;
    DataFlash "RATE"."P" => PitchSpeed * DEG;
    DataFlash "RATE"."Y" => YawSpeed * DEG;
    // Only where the log has no RATE (DATAFLASH_FALLBACKS): the first IMU's rates, which
    // are the body rates ATTITUDE sends.
    DataFlash "IMU[0]"."GyrX" => RollSpeed * 1.0;
    DataFlash "IMU[0]"."GyrY" => PitchSpeed * 1.0;
    DataFlash "IMU[0]"."GyrZ" => YawSpeed * 1.0;
    DataFlash "CTUN"."ThO" => Throttle * 100.0;
    DataFlash "CTUN"."CRt" => Climb * 1.0;
    DataFlash "POS"."Lat" => Lat * 1.0;
    DataFlash "POS"."Lng" => Lon * 1.0;
    DataFlash "POS"."Alt" => AltMsl * 1.0;
    DataFlash "POS"."RelHomeAlt" => RelativeAlt * 1.0;
    // Only where the log has no POS (DATAFLASH_FALLBACKS): ArduCopter 3.3 and
    // earlier, or a logging bitmask without it.
    DataFlash "CTUN"."Alt" => RelativeAlt * 1.0;
    DataFlash "XKF1[0]"."VN" => Vx * 1.0;
    DataFlash "XKF1[0]"."VE" => Vy * 1.0;
    DataFlash "XKF1[0]"."VD" => Vz * 1.0;
    DataFlash "GPS[0]"."NSats" => SatellitesVisible * 1.0;
    DataFlash "GPS[0]"."Status" => FixType * 1.0;
    DataFlash "GPS[0]"."HDop" => GpsEph * 1.0;
    DataFlash "GPS[0]"."Lat" => GpsLat * 1.0;
    DataFlash "GPS[0]"."Lng" => GpsLon * 1.0;
    DataFlash "GPS[0]"."Spd" => Groundspeed * 1.0;
    DataFlash "GPA[0]"."HAcc" => GpsHAcc * 1.0;
    DataFlash "GPA[0]"."VAcc" => GpsVAcc * 1.0;
    DataFlash "RCIN"."C1" => Chan1Raw * 1.0;
    DataFlash "RCIN"."C2" => Chan2Raw * 1.0;
    DataFlash "RCIN"."C3" => Chan3Raw * 1.0;
    DataFlash "RCIN"."C4" => Chan4Raw * 1.0;
    DataFlash "RCOU"."C1" => Servo1 * 1.0;
    DataFlash "RCOU"."C2" => Servo2 * 1.0;
    DataFlash "RCOU"."C3" => Servo3 * 1.0;
    DataFlash "RCOU"."C4" => Servo4 * 1.0;
    DataFlash "RCOU"."C5" => Servo5 * 1.0;
    DataFlash "RCOU"."C6" => Servo6 * 1.0;
    DataFlash "RCOU"."C7" => Servo7 * 1.0;
    DataFlash "RCOU"."C8" => Servo8 * 1.0;
    DataFlash "BAT[0]"."Volt" => BatteryVoltage * 1.0;
    DataFlash "BAT[0]"."Curr" => BatteryCurrent * 1.0;
    DataFlash "BAT[0]"."RemPct" => BatteryRemaining * 1.0;
    DataFlash "VIBE[0]"."VibeX" => VibrationX * 1.0;
    DataFlash "VIBE[0]"."VibeY" => VibrationY * 1.0;
    DataFlash "VIBE[0]"."VibeZ" => VibrationZ * 1.0;
    DataFlash "VIBE[0]"."Clip" => Clipping0 * 1.0;
    DataFlash "VIBE[1]"."Clip" => Clipping1 * 1.0;
    DataFlash "VIBE[2]"."Clip" => Clipping2 * 1.0;
    DataFlash "BARO[0]"."Press" => PressAbs * CENTI;
    DataFlash "BARO[0]"."Temp" => BaroTemp * 1.0;
    DataFlash "BARO[1]"."Press" => PressAbs2 * CENTI;
    DataFlash "IMU[0]"."AccX" => Accel0X * 1.0;
    DataFlash "IMU[0]"."AccY" => Accel0Y * 1.0;
    DataFlash "IMU[0]"."AccZ" => Accel0Z * 1.0;
    DataFlash "IMU[0]"."GyrX" => Gyro0X * 1.0;
    DataFlash "IMU[0]"."GyrY" => Gyro0Y * 1.0;
    DataFlash "IMU[0]"."GyrZ" => Gyro0Z * 1.0;
    DataFlash "IMU[1]"."AccX" => Accel1X * 1.0;
    DataFlash "IMU[1]"."AccY" => Accel1Y * 1.0;
    DataFlash "IMU[1]"."AccZ" => Accel1Z * 1.0;
    DataFlash "IMU[1]"."GyrX" => Gyro1X * 1.0;
    DataFlash "IMU[1]"."GyrY" => Gyro1Y * 1.0;
    DataFlash "IMU[1]"."GyrZ" => Gyro1Z * 1.0;
    DataFlash "IMU[2]"."AccX" => Accel2X * 1.0;
    DataFlash "IMU[2]"."AccY" => Accel2Y * 1.0;
    DataFlash "IMU[2]"."AccZ" => Accel2Z * 1.0;
    DataFlash "IMU[2]"."GyrX" => Gyro2X * 1.0;
    DataFlash "IMU[2]"."GyrY" => Gyro2Y * 1.0;
    DataFlash "IMU[2]"."GyrZ" => Gyro2Z * 1.0;
    DataFlash "AHR2"."Roll" => Ahrs2Roll * DEG;
    DataFlash "AHR2"."Pitch" => Ahrs2Pitch * DEG;
    DataFlash "AHR2"."Alt" => Ahrs2Alt * 1.0;
    // EKF3 core 0's test ratios (stored ×100 as int16, so 0.01 steps); EKF_STATUS_REPORT
    // sends the primary core's, which is core 0 until a lane switch.
    DataFlash "XKF4[0]"."SV" => EkfVelVariance * 1.0;
    DataFlash "XKF4[0]"."SP" => EkfPosHorizVariance * 1.0;
    DataFlash "XKF4[0]"."SH" => EkfPosVertVariance * 1.0;
    DataFlash "XKF4[0]"."SM" => EkfCompassVariance * 1.0;
    DataFlash "ORGN[1]"."Lat" => HomeLat * 1.0;
    DataFlash "ORGN[1]"."Lng" => HomeLon * 1.0;
    DataFlash "ORGN[1]"."Alt" => HomeAlt * 1.0;
}

/// How a derived field is computed from its inputs (in the order a [`Derived`] names them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Formula {
    /// `a − b`.
    Difference,
    /// ArduPilot's `AC_PosControl::crosstrack_error`, from (target N, position N, desired
    /// velocity N, target E, position E, desired velocity E): the part of the horizontal
    /// position error across the desired velocity, or all of it when that velocity is
    /// zero (the vehicle holds a point).
    CrossTrack,
}

impl Formula {
    /// How many inputs the formula takes.
    pub const fn arity(self) -> usize {
        match self {
            Formula::Difference => 2,
            Formula::CrossTrack => 6,
        }
    }

    /// The formula's value, or None for the wrong number of inputs or a non-finite result.
    pub fn apply(self, v: &[f64]) -> Option<f64> {
        if v.len() != self.arity() {
            return None;
        }
        let out = match self {
            Formula::Difference => v[0] - v[1],
            Formula::CrossTrack => {
                let (en, ee) = (v[0] - v[1], v[3] - v[4]);
                let (vn, ve) = (v[2], v[5]);
                let speed = vn.hypot(ve);
                if speed == 0.0 {
                    en.hypot(ee)
                } else {
                    let along = (en * vn + ee * ve) / speed;
                    (en * en + ee * ee - along * along).max(0.0).sqrt()
                }
            }
        };
        out.is_finite().then_some(out)
    }
}

/// A field no single column carries: `formula(inputs) × scale`, from columns of records
/// the log wrote at one instant (see [`Deriver`]).
#[derive(Debug, Clone, Copy)]
pub struct Derived {
    pub format: Format,
    /// (message, key) of each input.
    pub inputs: &'static [(&'static str, &'static str)],
    pub formula: Formula,
    pub field: Field,
    pub scale: f64,
}

/// ArduCopter 4.7's NAV_CONTROLLER_OUTPUT carries the cross-track error in metres × 0.01:
/// the mode's `crosstrack_error()` now returns metres, and the send still multiplies by
/// 1e-2 for the centimetres it used to return. Measured on the SITL fixtures (same
/// flight, both logs): tlog ÷ PSCN/PSCE cross-track has a median of 0.0096 (normal_01) and
/// 0.0100 (motor_failure_crash_01). Rows from a .bin carry the number the tlog carries,
/// so that one model reads both; firmware that sends metres would need 1.0 here.
pub const XTRACK_AS_SENT: f64 = 0.01;

/// The derived fields. The controller's errors are what NAV_CONTROLLER_OUTPUT sends
/// (`pos_control->get_pos_error_U`, the mode's `crosstrack_error`); the log has the
/// position controller's targets and estimates (PSCN/PSCE/PSCD, in m, down positive for
/// PSCD), which give them. PSC* records are written only while that axis of the position
/// controller runs, so a row outside it has no such error, as it should.
pub const DERIVED: &[Derived] = &[
    // Up error = target up − estimate up = (−TPD) − (−PD).
    Derived {
        format: Format::DataFlash,
        inputs: &[("PSCD", "PD"), ("PSCD", "TPD")],
        formula: Formula::Difference,
        field: Field::AltError,
        scale: 1.0,
    },
    Derived {
        format: Format::DataFlash,
        inputs: &[
            ("PSCN", "TPN"),
            ("PSCN", "PN"),
            ("PSCN", "DVN"),
            ("PSCE", "TPE"),
            ("PSCE", "PE"),
            ("PSCE", "DVE"),
        ],
        formula: Formula::CrossTrack,
        field: Field::XtrackError,
        scale: XTRACK_AS_SENT,
    },
];

/// The most inputs a [`Formula`] takes.
const MAX_INPUTS: usize = Formula::CrossTrack.arity();

/// Records closer in time than this were written at one instant (one controller update
/// writes PSCN and PSCE together; the fastest loop ArduPilot logs runs at 400 Hz, 2.5 ms).
const SAME_INSTANT_S: f64 = 1e-3;

/// Which derived inputs a message's columns give: (key, index into [`DERIVED`], index of
/// the input), for readers that resolve them once per message type.
pub fn derived_inputs_named(format: Format, message: &str) -> Vec<(&'static str, usize, usize)> {
    let mut out = Vec::new();
    for (d, derived) in DERIVED.iter().enumerate() {
        if derived.format != format {
            continue;
        }
        for (i, &(m, key)) in derived.inputs.iter().enumerate() {
            if m == message {
                out.push((key, d, i));
            }
        }
    }
    out
}

/// Gathers the inputs of the derived fields as records arrive; a field comes out once
/// every one of its inputs has been given at one instant, and each input is used once (a
/// record missing at an instant gives no value rather than a stale one).
#[derive(Debug, Clone)]
pub struct Deriver {
    /// Per derived field, per input: (time s, value) last given and not yet used.
    slots: Vec<Vec<Option<(f64, f64)>>>,
}

impl Default for Deriver {
    fn default() -> Self {
        Self::new()
    }
}

impl Deriver {
    pub fn new() -> Deriver {
        Deriver {
            slots: DERIVED.iter().map(|d| vec![None; d.inputs.len()]).collect(),
        }
    }

    /// Input `input` of derived field `derived` (indices from [`derived_inputs_named`])
    /// is `value` at time `t`; `out` gets the field when that completes an instant.
    pub fn give(
        &mut self,
        derived: usize,
        input: usize,
        t: f64,
        value: f64,
        out: &mut impl FnMut(Field, f64),
    ) {
        let (Some(def), Some(slots)) = (DERIVED.get(derived), self.slots.get_mut(derived)) else {
            return;
        };
        let Some(slot) = slots.get_mut(input) else {
            return;
        };
        *slot = Some((t, value));
        let mut values = [0.0; MAX_INPUTS];
        for (s, v) in slots.iter().zip(values.iter_mut()) {
            match s {
                Some((ts, given)) if (ts - t).abs() < SAME_INSTANT_S => *v = *given,
                _ => return,
            }
        }
        slots.fill(None);
        if let Some(v) = def.formula.apply(&values[..slots.len().min(MAX_INPUTS)]) {
            let v = v * def.scale;
            if v.is_finite() {
                out(def.field, v);
            }
        }
    }
}

type Lookup = HashMap<(Format, &'static str), Vec<(&'static str, Field, f64)>>;

fn lookup() -> &'static Lookup {
    static LOOKUP: OnceLock<Lookup> = OnceLock::new();
    LOOKUP.get_or_init(|| {
        let mut map: Lookup = HashMap::new();
        for b in BINDINGS {
            map.entry((b.format, b.message))
                .or_default()
                .push((b.key, b.field, b.scale));
        }
        map
    })
}

/// The bindings of one message, resolved once per message type by the caller.
pub fn bindings_for(
    format: Format,
    message: &'static str,
) -> Option<&'static [(&'static str, Field, f64)]> {
    lookup().get(&(format, message)).map(Vec::as_slice)
}

/// The bindings of a message named at run time (DataFlash `IMU[1]`), for readers that
/// resolve them once per message type and instance.
pub fn bindings_named(format: Format, message: &str) -> Vec<(&'static str, Field, f64)> {
    BINDINGS
        .iter()
        .filter(|b| b.format == format && b.message == message)
        .map(|b| (b.key, b.field, b.scale))
        .collect()
}

/// DataFlash bindings that fill their field only where the log lacks the message
/// carrying it now (declared, in a log with FMTU; written, in one without): (message,
/// key, field, that message). ArduCopter before 3.4
/// logged no POS; its CTUN.Alt is the inertial navigation's altitude above home, which
/// POS's RelHomeAlt is since. Before about 3.4, and in logs whose bitmask leaves RATE
/// out, the body rates are the first IMU's gyro (what ATTITUDE sends as rollspeed…).
pub const DATAFLASH_FALLBACKS: &[(&str, &str, Field, &str)] = &[
    ("CTUN", "Alt", Field::RelativeAlt, "POS"),
    ("IMU[0]", "GyrX", Field::RollSpeed, "RATE"),
    ("IMU[0]", "GyrY", Field::PitchSpeed, "RATE"),
    ("IMU[0]", "GyrZ", Field::YawSpeed, "RATE"),
];

/// Older firmware's DataFlash names, as (old message, modern message). Before messages
/// carried an instance column (ArduPilot 4.0 and earlier) a second sensor was a message
/// of its own (IMU2, BAR2, GPS2), and CURR held what BAT holds now. The estimator's
/// records are EKF1… (ArduCopter 3.2–3.4), NKF1… (EKF2) or XKF1… (EKF3), core 0 unless
/// an instance says otherwise; the row takes the one the autopilot flies on
/// (`AHRS_EKF_TYPE`, [`ekf_family`]).
const DATAFLASH_OLD_MESSAGES: &[(&str, &str)] = &[
    ("IMU", "IMU[0]"),
    ("IMU2", "IMU[1]"),
    ("IMU3", "IMU[2]"),
    ("GPS", "GPS[0]"),
    ("GPS2", "GPS[1]"),
    ("GPA", "GPA[0]"),
    ("GPA2", "GPA[1]"),
    ("BARO", "BARO[0]"),
    ("BAR2", "BARO[1]"),
    ("BAR3", "BARO[2]"),
    ("CURR", "BAT[0]"),
    ("BAT", "BAT[0]"),
    ("VIBE", "VIBE[0]"),
    ("EKF1", "XKF1[0]"),
    ("EKF4", "XKF4[0]"),
    ("NKF1", "XKF1[0]"),
    ("NKF1[0]", "XKF1[0]"),
    ("NKF4", "XKF4[0]"),
    ("NKF4[0]", "XKF4[0]"),
    ("XKF1", "XKF1[0]"),
    ("XKF4", "XKF4[0]"),
];

/// The (message, column) the table names for a column of a DataFlash log, which may be
/// of older firmware: its messages as `DATAFLASH_OLD_MESSAGES` says, RCOU's outputs as
/// `C1`… ([`rcou_output`]), CTUN's `ThrOut` as `ThO` (3.3 and earlier), POS's `RelAlt`
/// as `RelHomeAlt` (3.4–3.6), and the one VIBE record of ArduCopter 3.3–4.0, whose
/// `Clip0`…`Clip2` are the clip counts of IMUs 0–2, as the `Clip` of `VIBE[0]`…`VIBE[2]`.
pub fn dataflash_modern_name(message: &str, column: &str) -> (String, String) {
    if message == "VIBE" {
        if let Some(i @ ('0' | '1' | '2')) = column.strip_prefix("Clip").and_then(|n| {
            let mut c = n.chars();
            c.next().filter(|_| c.next().is_none())
        }) {
            return (format!("VIBE[{i}]"), "Clip".to_string());
        }
    }
    let modern = DATAFLASH_OLD_MESSAGES
        .iter()
        .find(|(old, _)| *old == message)
        .map_or(message, |&(_, new)| new);
    let column = match (message, column) {
        ("RCOU", c) => rcou_output(c).map_or_else(|| c.to_string(), |n| format!("C{n}")),
        ("CTUN", "ThrOut") => "ThO".to_string(),
        ("POS", "RelAlt") => "RelHomeAlt".to_string(),
        (_, c) => c.to_string(),
    };
    (modern.to_string(), column)
}

/// The output number (1-based) of an RCOU column: `C1` today, `Ch1` in ArduCopter
/// 3.2–3.4, `Chan1` in older logs still.
pub fn rcou_output(column: &str) -> Option<usize> {
    ["C", "Ch", "Chan"]
        .into_iter()
        .filter_map(|prefix| column.strip_prefix(prefix))
        .find(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        .and_then(|n| n.parse().ok())
}

/// Which estimator a DataFlash message's records come from: `EKF` (ArduCopter 3.2–3.4's
/// EKF1), `NKF` (EKF2) or `XKF` (EKF3), for messages of the estimator's own (`XKF4`,
/// `NKF1[0]`).
pub fn ekf_family(message: &str) -> Option<&'static str> {
    ["EKF", "NKF", "XKF"].into_iter().find(|f| {
        message
            .strip_prefix(f)
            .is_some_and(|rest| rest.starts_with(|c: char| c.is_ascii_digit()))
    })
}

/// The estimator family the autopilot flies on, from `AHRS_EKF_TYPE` (1 EKF1, 2 EKF2,
/// 3 EKF3); other values (DCM, external, SITL's own) name none.
pub fn ekf_family_of_type(ahrs_ekf_type: f64) -> Option<&'static str> {
    match ahrs_ekf_type as i64 {
        1 => Some("EKF"),
        2 => Some("NKF"),
        3 => Some("XKF"),
        _ => None,
    }
}

/// Whether any binding (or derived field's input) names this message, with or without an instance (`IMU` covers
/// `IMU[0]`, `IMU[1]`…), under its modern name when it is older firmware's
/// ([`dataflash_modern_name`]).
pub fn has_bindings_for_message(format: Format, base: &str) -> bool {
    let modern = (format == Format::DataFlash).then(|| dataflash_modern_name(base, "").0);
    let base = modern
        .as_deref()
        .map_or(base, |m| m.split('[').next().unwrap_or(m));
    let names = |message: &str| {
        message
            .strip_prefix(base)
            .is_some_and(|rest| rest.is_empty() || (rest.starts_with('[') && rest.ends_with(']')))
    };
    BINDINGS
        .iter()
        .any(|b| b.format == format && names(b.message))
        || DERIVED
            .iter()
            .any(|d| d.format == format && d.inputs.iter().any(|&(m, _)| names(m)))
}

/// Applies the table to one message whose values are read by `visit`.
pub fn map_values(
    format: Format,
    message: &'static str,
    visit: impl FnOnce(&mut dyn FnMut(&'static str, f64)),
    out: &mut impl FnMut(Field, f64),
) {
    let Some(bindings) = bindings_for(format, message) else {
        return;
    };
    visit(&mut |key, value| {
        for &(k, field, scale) in bindings {
            if k == key {
                out(field, value * scale);
            }
        }
    });
}

fn bit(set: bool) -> f64 {
    if set { 1.0 } else { 0.0 }
}

/// SYS_STATUS sensor bits and the row keys of their present / enabled / healthy bits,
/// read by [`visit_mavlink`] and written by [`set_mavlink`].
const SYS_STATUS_SENSORS: [(apm::MavSysStatusSensor, [&str; 3]); 5] = {
    use apm::MavSysStatusSensor as S;
    [
        (
            S::MAV_SYS_STATUS_SENSOR_3D_GYRO,
            ["gyro_present", "gyro_enabled", "gyro_healthy"],
        ),
        (
            S::MAV_SYS_STATUS_SENSOR_3D_ACCEL,
            ["accel_present", "accel_enabled", "accel_healthy"],
        ),
        (
            S::MAV_SYS_STATUS_SENSOR_3D_MAG,
            ["mag_present", "mag_enabled", "mag_healthy"],
        ),
        (
            S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
            ["baro_present", "baro_enabled", "baro_healthy"],
        ),
        (
            S::MAV_SYS_STATUS_SENSOR_GPS,
            ["gps_present", "gps_enabled", "gps_healthy"],
        ),
    ]
};

/// Reads the values of the MAVLink messages the table names, by their MAVLink field names.
pub fn visit_mavlink(msg: &MavMessage, emit: &mut dyn FnMut(&'static str, f64)) {
    use MavMessage as M;
    match msg {
        M::ATTITUDE(m) => {
            emit("roll", f64::from(m.roll));
            emit("pitch", f64::from(m.pitch));
            emit("yaw", f64::from(m.yaw));
            emit("rollspeed", f64::from(m.rollspeed));
            emit("pitchspeed", f64::from(m.pitchspeed));
            emit("yawspeed", f64::from(m.yawspeed));
        }
        M::GLOBAL_POSITION_INT(m) => {
            emit("lat", f64::from(m.lat));
            emit("lon", f64::from(m.lon));
            emit("alt", f64::from(m.alt));
            emit("relative_alt", f64::from(m.relative_alt));
            emit("vx", f64::from(m.vx));
            emit("vy", f64::from(m.vy));
            emit("vz", f64::from(m.vz));
        }
        M::NAV_CONTROLLER_OUTPUT(m) => {
            emit("nav_roll", f64::from(m.nav_roll));
            emit("nav_pitch", f64::from(m.nav_pitch));
            emit("nav_bearing", f64::from(m.nav_bearing));
            emit("target_bearing", f64::from(m.target_bearing));
            emit("wp_dist", f64::from(m.wp_dist));
            emit("alt_error", f64::from(m.alt_error));
            emit("xtrack_error", f64::from(m.xtrack_error));
        }
        M::RC_CHANNELS(m) => {
            emit("chan1_raw", f64::from(m.chan1_raw));
            emit("chan2_raw", f64::from(m.chan2_raw));
            emit("chan3_raw", f64::from(m.chan3_raw));
            emit("chan4_raw", f64::from(m.chan4_raw));
        }
        M::VFR_HUD(m) => {
            emit("airspeed", f64::from(m.airspeed));
            emit("groundspeed", f64::from(m.groundspeed));
            emit("throttle", f64::from(m.throttle));
            emit("climb", f64::from(m.climb));
            emit("heading", f64::from(m.heading));
        }
        M::GPS_RAW_INT(m) => {
            emit("satellites_visible", f64::from(m.satellites_visible));
            emit("fix_type", f64::from(m.fix_type as u32));
            if m.eph != u16::MAX {
                emit("eph", f64::from(m.eph));
            }
            emit("lat", f64::from(m.lat));
            emit("lon", f64::from(m.lon));
        }
        M::SYS_STATUS(m) => {
            if m.voltage_battery != u16::MAX {
                emit("voltage_battery", f64::from(m.voltage_battery));
            }
            if m.current_battery != -1 {
                emit("current_battery", f64::from(m.current_battery));
            }
            if m.battery_remaining != -1 {
                emit("battery_remaining", f64::from(m.battery_remaining));
            }
            let sets = [
                m.onboard_control_sensors_present,
                m.onboard_control_sensors_enabled,
                m.onboard_control_sensors_health,
            ];
            for (sensor, keys) in SYS_STATUS_SENSORS {
                for (set, key) in sets.iter().zip(keys) {
                    emit(key, bit(set.contains(sensor)));
                }
            }
        }
        M::VIBRATION(m) => {
            emit("vibration_x", f64::from(m.vibration_x));
            emit("vibration_y", f64::from(m.vibration_y));
            emit("vibration_z", f64::from(m.vibration_z));
            emit("clipping_0", f64::from(m.clipping_0));
            emit("clipping_1", f64::from(m.clipping_1));
            emit("clipping_2", f64::from(m.clipping_2));
        }
        M::SERVO_OUTPUT_RAW(m) if m.port == 0 => {
            emit("servo1_raw", f64::from(m.servo1_raw));
            emit("servo2_raw", f64::from(m.servo2_raw));
            emit("servo3_raw", f64::from(m.servo3_raw));
            emit("servo4_raw", f64::from(m.servo4_raw));
            emit("servo5_raw", f64::from(m.servo5_raw));
            emit("servo6_raw", f64::from(m.servo6_raw));
            emit("servo7_raw", f64::from(m.servo7_raw));
            emit("servo8_raw", f64::from(m.servo8_raw));
        }
        M::SCALED_PRESSURE(m) => {
            emit("press_abs", f64::from(m.press_abs));
            emit("temperature", f64::from(m.temperature));
        }
        M::SCALED_PRESSURE2(m) => emit("press_abs", f64::from(m.press_abs)),
        M::RAW_IMU(m) => imu(emit, m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro),
        M::SCALED_IMU2(m) => imu(emit, m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro),
        M::SCALED_IMU3(m) => imu(emit, m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro),
        M::EKF_STATUS_REPORT(m) => {
            emit("flags", f64::from(m.flags.bits()));
            emit("velocity_variance", f64::from(m.velocity_variance));
            emit("pos_horiz_variance", f64::from(m.pos_horiz_variance));
            emit("pos_vert_variance", f64::from(m.pos_vert_variance));
            emit("compass_variance", f64::from(m.compass_variance));
            emit("terrain_alt_variance", f64::from(m.terrain_alt_variance));
        }
        M::AHRS2(m) => {
            emit("roll", f64::from(m.roll));
            emit("pitch", f64::from(m.pitch));
            emit("altitude", f64::from(m.altitude));
        }
        M::WIND(m) => {
            emit("speed", f64::from(m.speed));
            emit("direction", f64::from(m.direction));
        }
        M::HOME_POSITION(m) => {
            emit("latitude", f64::from(m.latitude));
            emit("longitude", f64::from(m.longitude));
            emit("altitude", f64::from(m.altitude));
        }
        M::MISSION_CURRENT(m) => {
            emit("seq", f64::from(m.seq));
            // MAVLink: 0 is "not supported" (and what a MAVLink 1 frame, which has no
            // such field, decodes to), UINT16_MAX "no mission": neither is a total.
            if m.total != u16::MAX && m.total != 0 {
                emit("total", f64::from(m.total));
            }
        }
        M::MISSION_ITEM_REACHED(m) => emit("seq", f64::from(m.seq)),
        _ => {}
    }
}

fn imu(
    emit: &mut dyn FnMut(&'static str, f64),
    ax: i16,
    ay: i16,
    az: i16,
    gx: i16,
    gy: i16,
    gz: i16,
) {
    emit("xacc", f64::from(ax));
    emit("yacc", f64::from(ay));
    emit("zacc", f64::from(az));
    emit("xgyro", f64::from(gx));
    emit("ygyro", f64::from(gy));
    emit("zgyro", f64::from(gz));
}

/// A MAVLink integer field from a number in its own unit: rounded, saturating at the
/// type's range; NaN ("not known") becomes `unknown`.
macro_rules! int {
    ($raw:expr, $t:ty, $unknown:expr) => {
        if $raw.is_nan() {
            $unknown
        } else {
            $raw.round() as $t
        }
    };
}

/// The six raw axes of an IMU message (RAW_IMU, SCALED_IMU2/3 share their names).
macro_rules! imu_axes {
    ($m:expr) => {
        [
            &mut $m.xacc,
            &mut $m.yacc,
            &mut $m.zacc,
            &mut $m.xgyro,
            &mut $m.ygyro,
            &mut $m.zgyro,
        ]
    };
}

/// Writes one of the values [`visit_mavlink`] reads, by the same key: the table read
/// backwards, for serving a log that is not MAVLink as MAVLink (`radd replay` of a .bin).
/// `raw` is in the message's own unit (the table's scale undone); integers are rounded.
/// NaN writes the field's "not known" value: NaN in a float, the value MAVLink reserves
/// for it where there is one (`eph`, the battery fields, the mission total — the ones the
/// visitor skips), and 0 where MAVLink has none. False for a key the message lacks.
pub fn set_mavlink(msg: &mut MavMessage, key: &str, raw: f64) -> bool {
    use MavMessage as M;
    let f = raw as f32;
    match msg {
        M::ATTITUDE(m) => match key {
            "roll" => m.roll = f,
            "pitch" => m.pitch = f,
            "yaw" => m.yaw = f,
            "rollspeed" => m.rollspeed = f,
            "pitchspeed" => m.pitchspeed = f,
            "yawspeed" => m.yawspeed = f,
            _ => return false,
        },
        M::GLOBAL_POSITION_INT(m) => match key {
            "lat" => m.lat = int!(raw, i32, 0),
            "lon" => m.lon = int!(raw, i32, 0),
            "alt" => m.alt = int!(raw, i32, 0),
            "relative_alt" => m.relative_alt = int!(raw, i32, 0),
            "vx" => m.vx = int!(raw, i16, 0),
            "vy" => m.vy = int!(raw, i16, 0),
            "vz" => m.vz = int!(raw, i16, 0),
            _ => return false,
        },
        M::NAV_CONTROLLER_OUTPUT(m) => match key {
            "nav_roll" => m.nav_roll = f,
            "nav_pitch" => m.nav_pitch = f,
            "nav_bearing" => m.nav_bearing = int!(raw, i16, 0),
            "target_bearing" => m.target_bearing = int!(raw, i16, 0),
            "wp_dist" => m.wp_dist = int!(raw, u16, 0),
            "alt_error" => m.alt_error = f,
            "xtrack_error" => m.xtrack_error = f,
            _ => return false,
        },
        M::RC_CHANNELS(m) => match key {
            "chan1_raw" => m.chan1_raw = int!(raw, u16, 0),
            "chan2_raw" => m.chan2_raw = int!(raw, u16, 0),
            "chan3_raw" => m.chan3_raw = int!(raw, u16, 0),
            "chan4_raw" => m.chan4_raw = int!(raw, u16, 0),
            _ => return false,
        },
        M::VFR_HUD(m) => match key {
            "airspeed" => m.airspeed = f,
            "groundspeed" => m.groundspeed = f,
            "throttle" => m.throttle = int!(raw, u16, 0),
            "climb" => m.climb = f,
            "heading" => m.heading = int!(raw, i16, 0),
            _ => return false,
        },
        M::GPS_RAW_INT(m) => match key {
            "satellites_visible" => m.satellites_visible = int!(raw, u8, 0),
            "fix_type" => {
                use num_traits::FromPrimitive;
                m.fix_type = apm::GpsFixType::from_u32(int!(raw, u32, 0)).unwrap_or_default();
            }
            "eph" => m.eph = int!(raw, u16, u16::MAX),
            "lat" => m.lat = int!(raw, i32, 0),
            "lon" => m.lon = int!(raw, i32, 0),
            _ => return false,
        },
        M::SYS_STATUS(m) => match key {
            "voltage_battery" => m.voltage_battery = int!(raw, u16, u16::MAX),
            "current_battery" => m.current_battery = int!(raw, i16, -1),
            "battery_remaining" => m.battery_remaining = int!(raw, i8, -1),
            _ => {
                let Some((sensor, set)) = SYS_STATUS_SENSORS.iter().find_map(|(sensor, keys)| {
                    keys.iter()
                        .position(|k| *k == key)
                        .map(|set| (*sensor, set))
                }) else {
                    return false;
                };
                let bits = [
                    &mut m.onboard_control_sensors_present,
                    &mut m.onboard_control_sensors_enabled,
                    &mut m.onboard_control_sensors_health,
                ];
                if let Some(b) = bits.into_iter().nth(set) {
                    b.set(sensor, raw.is_finite() && raw != 0.0);
                }
            }
        },
        M::VIBRATION(m) => match key {
            "vibration_x" => m.vibration_x = f,
            "vibration_y" => m.vibration_y = f,
            "vibration_z" => m.vibration_z = f,
            "clipping_0" => m.clipping_0 = int!(raw, u32, 0),
            "clipping_1" => m.clipping_1 = int!(raw, u32, 0),
            "clipping_2" => m.clipping_2 = int!(raw, u32, 0),
            _ => return false,
        },
        M::SERVO_OUTPUT_RAW(m) => {
            let servo = match key {
                "servo1_raw" => &mut m.servo1_raw,
                "servo2_raw" => &mut m.servo2_raw,
                "servo3_raw" => &mut m.servo3_raw,
                "servo4_raw" => &mut m.servo4_raw,
                "servo5_raw" => &mut m.servo5_raw,
                "servo6_raw" => &mut m.servo6_raw,
                "servo7_raw" => &mut m.servo7_raw,
                "servo8_raw" => &mut m.servo8_raw,
                _ => return false,
            };
            *servo = int!(raw, u16, 0);
        }
        M::SCALED_PRESSURE(m) => match key {
            "press_abs" => m.press_abs = f,
            "temperature" => m.temperature = int!(raw, i16, 0),
            _ => return false,
        },
        M::SCALED_PRESSURE2(m) => match key {
            "press_abs" => m.press_abs = f,
            _ => return false,
        },
        M::RAW_IMU(m) => return set_imu(key, raw, &mut imu_axes!(m)),
        M::SCALED_IMU2(m) => return set_imu(key, raw, &mut imu_axes!(m)),
        M::SCALED_IMU3(m) => return set_imu(key, raw, &mut imu_axes!(m)),
        M::EKF_STATUS_REPORT(m) => match key {
            "flags" => m.flags = apm::EkfStatusFlags::from_bits_truncate(int!(raw, u16, 0)),
            "velocity_variance" => m.velocity_variance = f,
            "pos_horiz_variance" => m.pos_horiz_variance = f,
            "pos_vert_variance" => m.pos_vert_variance = f,
            "compass_variance" => m.compass_variance = f,
            "terrain_alt_variance" => m.terrain_alt_variance = f,
            _ => return false,
        },
        M::AHRS2(m) => match key {
            "roll" => m.roll = f,
            "pitch" => m.pitch = f,
            "altitude" => m.altitude = f,
            _ => return false,
        },
        M::WIND(m) => match key {
            "speed" => m.speed = f,
            "direction" => m.direction = f,
            _ => return false,
        },
        M::HOME_POSITION(m) => match key {
            "latitude" => m.latitude = int!(raw, i32, 0),
            "longitude" => m.longitude = int!(raw, i32, 0),
            "altitude" => m.altitude = int!(raw, i32, 0),
            _ => return false,
        },
        M::MISSION_CURRENT(m) => match key {
            "seq" => m.seq = int!(raw, u16, 0),
            "total" => m.total = int!(raw, u16, u16::MAX),
            _ => return false,
        },
        M::MISSION_ITEM_REACHED(m) => match key {
            "seq" => m.seq = int!(raw, u16, 0),
            _ => return false,
        },
        _ => return false,
    }
    true
}

fn set_imu(key: &str, raw: f64, fields: &mut [&mut i16; 6]) -> bool {
    let i = match key {
        "xacc" => 0,
        "yacc" => 1,
        "zacc" => 2,
        "xgyro" => 3,
        "ygyro" => 4,
        "zgyro" => 5,
        _ => return false,
    };
    *fields[i] = int!(raw, i16, 0);
    true
}

/// Stamps a message with the vehicle's boot clock where it carries one (`time_boot_ms`,
/// or `time_usec`, which ArduPilot also fills from the boot clock in these messages):
/// the writing side of [`mavlink_boot_ms`].
pub fn set_mavlink_time(msg: &mut MavMessage, boot_us: u64) {
    use MavMessage as M;
    let ms = (boot_us / 1000).min(u64::from(u32::MAX)) as u32;
    match msg {
        M::ATTITUDE(m) => m.time_boot_ms = ms,
        M::GLOBAL_POSITION_INT(m) => m.time_boot_ms = ms,
        M::RC_CHANNELS(m) => m.time_boot_ms = ms,
        M::SCALED_IMU2(m) => m.time_boot_ms = ms,
        M::SCALED_IMU3(m) => m.time_boot_ms = ms,
        M::SCALED_PRESSURE(m) => m.time_boot_ms = ms,
        M::SCALED_PRESSURE2(m) => m.time_boot_ms = ms,
        M::SYSTEM_TIME(m) => m.time_boot_ms = ms,
        M::LOCAL_POSITION_NED(m) => m.time_boot_ms = ms,
        M::GPS_RAW_INT(m) => m.time_usec = boot_us,
        M::RAW_IMU(m) => m.time_usec = boot_us,
        M::VIBRATION(m) => m.time_usec = boot_us,
        M::HOME_POSITION(m) => m.time_usec = boot_us,
        // A 32-bit microsecond clock: it wraps after 71 minutes, as the autopilot's does.
        M::SERVO_OUTPUT_RAW(m) => m.time_usec = boot_us as u32,
        _ => {}
    }
}

/// The vehicle's own clock carried by a message, in ms since boot, where it has one that
/// ArduPilot fills from the boot clock.
pub fn mavlink_boot_ms(msg: &MavMessage) -> Option<u32> {
    use MavMessage as M;
    match msg {
        M::ATTITUDE(m) => Some(m.time_boot_ms),
        M::GLOBAL_POSITION_INT(m) => Some(m.time_boot_ms),
        M::RC_CHANNELS(m) => Some(m.time_boot_ms),
        M::SCALED_IMU2(m) => Some(m.time_boot_ms),
        M::SCALED_IMU3(m) => Some(m.time_boot_ms),
        M::SCALED_PRESSURE(m) => Some(m.time_boot_ms),
        M::SCALED_PRESSURE2(m) => Some(m.time_boot_ms),
        M::SYSTEM_TIME(m) => Some(m.time_boot_ms),
        M::LOCAL_POSITION_NED(m) => Some(m.time_boot_ms),
        _ => None,
    }
}

/// The flight mode's name for a vehicle type, from the dialect's mode enums.
pub fn mode_name(vehicle: apm::MavType, custom_mode: u32) -> String {
    use apm::MavType as T;
    use num_traits::FromPrimitive;
    let named = match vehicle {
        T::MAV_TYPE_FIXED_WING => apm::PlaneMode::from_u32(custom_mode).map(|m| format!("{m:?}")),
        T::MAV_TYPE_GROUND_ROVER | T::MAV_TYPE_SURFACE_BOAT => {
            apm::RoverMode::from_u32(custom_mode).map(|m| format!("{m:?}"))
        }
        T::MAV_TYPE_SUBMARINE => apm::SubMode::from_u32(custom_mode).map(|m| format!("{m:?}")),
        _ => apm::CopterMode::from_u32(custom_mode).map(|m| format!("{m:?}")),
    };
    match named {
        Some(n) => n
            .trim_start_matches("COPTER_MODE_")
            .trim_start_matches("PLANE_MODE_")
            .trim_start_matches("ROVER_MODE_")
            .trim_start_matches("SUB_MODE_")
            .to_string(),
        None => format!("MODE_{custom_mode}"),
    }
}

/// The custom_mode number of a flight mode's name, the inverse of [`mode_name`] (and so
/// from the same dialect enums): `MODE_42` is 42.
pub fn mode_number(vehicle: apm::MavType, name: &str) -> Option<u32> {
    if let Some(n) = name.strip_prefix("MODE_").and_then(|n| n.parse().ok()) {
        return Some(n);
    }
    // ArduPilot's mode numbers are small; the enums are the one list of them.
    (0..=255).find(|&n| mode_name(vehicle, n) == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn older_firmwares_dataflash_names_read_as_todays() {
        let modern = |m, c| dataflash_modern_name(m, c);
        assert_eq!(modern("RCOU", "Ch12"), ("RCOU".into(), "C12".into()));
        assert_eq!(modern("RCOU", "Chan3"), ("RCOU".into(), "C3".into()));
        assert_eq!(modern("RCOU", "C3"), ("RCOU".into(), "C3".into()));
        assert_eq!(modern("POS", "RelAlt"), ("POS".into(), "RelHomeAlt".into()));
        assert_eq!(modern("IMU2", "AccZ"), ("IMU[1]".into(), "AccZ".into()));
        assert_eq!(modern("VIBE", "Clip2"), ("VIBE[2]".into(), "Clip".into()));
        assert_eq!(modern("VIBE", "VibeX"), ("VIBE[0]".into(), "VibeX".into()));
        assert_eq!(modern("NKF4[0]", "SV"), ("XKF4[0]".into(), "SV".into()));
        // Today's names and instances pass unchanged; another EKF core is not core 0.
        assert_eq!(modern("IMU[1]", "AccZ"), ("IMU[1]".into(), "AccZ".into()));
        assert_eq!(modern("NKF4[1]", "SV"), ("NKF4[1]".into(), "SV".into()));
        assert_eq!(rcou_output("Cx"), None);
        assert_eq!(rcou_output("Ch"), None);
        assert!(has_bindings_for_message(Format::DataFlash, "CURR"));
        assert!(has_bindings_for_message(Format::DataFlash, "BAR2"));
        assert!(!has_bindings_for_message(Format::DataFlash, "NKF6"));
        assert_eq!(ekf_family("NKF1[0]"), Some("NKF"));
        assert_eq!(ekf_family("XKFS"), None);
    }

    #[test]
    fn cross_track_is_the_error_across_the_desired_velocity() {
        let ct = |v: [f64; 6]| Formula::CrossTrack.apply(&v).unwrap();
        // Flying north, 3 m east of the target and 4 m behind it: 3 m across the track.
        assert!((ct([4.0, 0.0, 5.0, 0.0, 3.0, 0.0]) - 3.0).abs() < 1e-12);
        // Same error, flying east: the 4 m north is what lies across.
        assert!((ct([4.0, 0.0, 0.0, 0.0, 3.0, 2.0]) - 4.0).abs() < 1e-12);
        // Holding a point: the whole horizontal error.
        assert!((ct([4.0, 0.0, 0.0, 0.0, 3.0, 0.0]) - 5.0).abs() < 1e-12);
        // On the track: rounding must not give the root of a negative number (NaN).
        for (n, e) in [(0.1, 0.2), (0.3, 0.1), (7.0, -0.7)] {
            assert!(ct([n, 0.0, 3.0 * n, e, 0.0, 3.0 * e]) < 1e-6);
        }
        assert_eq!(Formula::CrossTrack.apply(&[1.0; 5]), None);
        assert_eq!(Formula::Difference.apply(&[3.0, 5.0]), Some(-2.0));
        assert_eq!(Formula::Difference.apply(&[f64::INFINITY, 1.0]), None);
    }

    #[test]
    fn derived_fields_combine_one_instant_and_use_each_input_once() {
        let xtrack = DERIVED
            .iter()
            .position(|d| d.field == Field::XtrackError)
            .unwrap();
        // Gives one PSCN or PSCE record's (target, position, desired velocity).
        let give = |d: &mut Deriver, t: f64, message: &str, values: [f64; 3]| {
            let mut got = Vec::new();
            for (key, di, i) in derived_inputs_named(Format::DataFlash, message) {
                if di != xtrack {
                    continue;
                }
                let k = ["TP", "P", "DV"]
                    .iter()
                    .position(|p| key.strip_prefix(p).is_some_and(|r| r.len() == 1))
                    .unwrap();
                d.give(di, i, t, values[k], &mut |f, v| got.push((f, v)));
            }
            got
        };
        let mut deriver = Deriver::new();
        // North at one instant, east 0.1 s later: not one instant, nothing comes out.
        assert!(give(&mut deriver, 1.0, "PSCN", [4.0, 0.0, 5.0]).is_empty());
        assert!(give(&mut deriver, 1.1, "PSCE", [0.0, 3.0, 0.0]).is_empty());
        // Both at 1.2 s (whichever comes first): one value, in the tlog's scale.
        assert!(give(&mut deriver, 1.2, "PSCE", [0.0, 3.0, 0.0]).is_empty());
        let got = give(&mut deriver, 1.2, "PSCN", [4.0, 0.0, 5.0]);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, Field::XtrackError);
        assert!((got[0].1 - 3.0 * XTRACK_AS_SENT).abs() < 1e-12);
        // A lone east record at the next instant reuses nothing from the last one.
        assert!(give(&mut deriver, 1.3, "PSCE", [0.0, 3.0, 0.0]).is_empty());
    }

    #[test]
    fn every_mavlink_binding_is_emitted_by_the_visitor() {
        // A binding whose key the visitor never emits would silently leave a field empty.
        for b in BINDINGS.iter().filter(|b| b.format == Format::Mavlink) {
            let id = <MavMessage as mavlink::Message>::message_id_from_name(b.message)
                .unwrap_or_else(|| panic!("{} is not a MAVLink message", b.message));
            let mut msg = <MavMessage as mavlink::Message>::default_message_from_id(id)
                .expect("default message");
            // A value that means something: some zeros stand for "not supported".
            set_mavlink(&mut msg, b.key, 1.0);
            let mut seen = false;
            visit_mavlink(&msg, &mut |k, _| seen |= k == b.key);
            assert!(seen, "{}.{} is never emitted", b.message, b.key);
        }
    }

    fn default_of(name: &str) -> MavMessage {
        let id = <MavMessage as mavlink::Message>::message_id_from_name(name)
            .unwrap_or_else(|| panic!("{name} is not a MAVLink message"));
        <MavMessage as mavlink::Message>::default_message_from_id(id).expect("default message")
    }

    fn read_back(msg: &MavMessage, key: &str) -> Option<f64> {
        let mut got = None;
        visit_mavlink(msg, &mut |k, v| {
            if k == key {
                got = Some(v);
            }
        });
        got
    }

    #[test]
    fn every_mavlink_binding_can_be_written_and_read_back() {
        for b in BINDINGS.iter().filter(|b| b.format == Format::Mavlink) {
            let bit = ["_present", "_enabled", "_healthy"]
                .iter()
                .any(|s| b.key.ends_with(s));
            for (raw, want) in [(3.0, 3.0), (2.6, 3.0)] {
                let (raw, want) = if bit { (1.0, 1.0) } else { (raw, want) };
                let mut msg = default_of(b.message);
                assert!(set_mavlink(&mut msg, b.key, raw), "{}.{}", b.message, b.key);
                let got = read_back(&msg, b.key).unwrap_or(f64::NAN);
                // Floats keep 2.6 (to f32 precision), integers round it.
                let ok = (got - want).abs() < 1e-9 || (got - raw).abs() < 1e-6;
                assert!(ok, "{}.{}: wrote {raw}, read {got}", b.message, b.key);
            }
        }
    }

    #[test]
    fn not_known_is_written_as_what_the_reader_skips_where_mavlink_has_it() {
        // The keys MAVLink gives no "not known" value: a message that must carry one the
        // log did not give carries 0 there (what `radd replay` of a .bin cannot avoid).
        let mut zero = Vec::new();
        for b in BINDINGS.iter().filter(|b| b.format == Format::Mavlink) {
            let mut msg = default_of(b.message);
            set_mavlink(&mut msg, b.key, 7.0);
            set_mavlink(&mut msg, b.key, f64::NAN);
            match read_back(&msg, b.key) {
                Some(v) if v.is_finite() => {
                    assert_eq!(v, 0.0, "{}.{}", b.message, b.key);
                    zero.push(format!("{}.{}", b.message, b.key));
                }
                _ => {}
            }
        }
        for skipped in [
            "ATTITUDE.roll",
            "VFR_HUD.airspeed",
            "GPS_RAW_INT.eph",
            "SYS_STATUS.voltage_battery",
            "SYS_STATUS.current_battery",
            "SYS_STATUS.battery_remaining",
            "MISSION_CURRENT.total",
            "NAV_CONTROLLER_OUTPUT.alt_error",
        ] {
            assert!(!zero.iter().any(|z| z == skipped), "{skipped}");
        }
        for zeroed in [
            "GLOBAL_POSITION_INT.vx",
            "NAV_CONTROLLER_OUTPUT.wp_dist",
            "EKF_STATUS_REPORT.flags",
            "SYS_STATUS.baro_healthy",
        ] {
            assert!(zero.iter().any(|z| z == zeroed), "{zeroed}");
        }
    }

    #[test]
    fn the_boot_clock_is_written_where_it_is_read() {
        for name in [
            "ATTITUDE",
            "GLOBAL_POSITION_INT",
            "SCALED_PRESSURE",
            "SYSTEM_TIME",
        ] {
            let mut msg = default_of(name);
            set_mavlink_time(&mut msg, 123_456_789);
            assert_eq!(mavlink_boot_ms(&msg), Some(123_456), "{name}");
        }
        let mut msg = default_of("GPS_RAW_INT");
        set_mavlink_time(&mut msg, 123_456_789);
        let MavMessage::GPS_RAW_INT(m) = msg else {
            unreachable!()
        };
        assert_eq!(m.time_usec, 123_456_789);
    }

    #[test]
    fn mode_numbers_invert_mode_names() {
        use apm::MavType as T;
        for vehicle in [
            T::MAV_TYPE_QUADROTOR,
            T::MAV_TYPE_FIXED_WING,
            T::MAV_TYPE_SUBMARINE,
        ] {
            for n in 0..40 {
                assert_eq!(mode_number(vehicle, &mode_name(vehicle, n)), Some(n));
            }
        }
        assert_eq!(mode_number(T::MAV_TYPE_QUADROTOR, "AUTO"), Some(3));
        assert_eq!(mode_number(T::MAV_TYPE_QUADROTOR, "MODE_999"), Some(999));
        assert_eq!(mode_number(T::MAV_TYPE_QUADROTOR, "NO SUCH MODE"), None);
    }

    #[test]
    fn copter_modes_have_plain_names() {
        assert_eq!(mode_name(apm::MavType::MAV_TYPE_QUADROTOR, 3), "AUTO");
        assert_eq!(mode_name(apm::MavType::MAV_TYPE_QUADROTOR, 6), "RTL");
        assert_eq!(mode_name(apm::MavType::MAV_TYPE_QUADROTOR, 999), "MODE_999");
    }
}
