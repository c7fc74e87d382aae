//! ArduPilot DataFlash logs (.bin), read as the log describes itself: every record is
//! `0xA3 0x95 type payload`, and the payload layout of each type comes from the log's own
//! FMT records, its units and multipliers from FMTU, UNIT and MULT. Nothing about message
//! layouts is compiled in except FMT itself.
//!
//! The reader streams through one bounded buffer. DataFlash has no checksums, so a record
//! is trusted while the stream stays aligned (each record starts where the last ended with
//! a header and a known type); after anything else the reader resynchronises on the next
//! header whose type is known and which is followed by another header (or the end of the
//! file), and reports how many bytes it skipped and where.
//!
//! Values reach rows through the mapping table (`telemetry::mapping`, `Format::DataFlash`),
//! named `MSG` or, for messages with an instance column (unit `#` in FMTU), `MSG[i]`.

use std::collections::HashMap;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

use mavlink::dialects::ardupilotmega::{MavSeverity, MavType};

use super::window::ByteWindow;
use super::{Input, Source};
use crate::event::{Event, Location, Problem, Sample, SourceStats};
use crate::telemetry::Field;
use crate::telemetry::mapping::{self, Format};
use crate::vehicle::ArmedBy;

const HEAD1: u8 = 0xA3;
const HEAD2: u8 = 0x95;
const HEADER_LEN: usize = 3;
const FMT_TYPE: u8 = 0x80;
/// FMT's own layout: type u8, length u8, name char[4], format char[16], columns char[64].
const FMT_LEN: usize = 89;
/// Samples of untimed records held for the first timed one (a log's parameters, modes
/// and events before it: a few hundred); past this they are given at once, at boot.
const MAX_UNTIMED: usize = 10_000;
/// A record's length is one byte: nothing is longer.
const MAX_RECORD: usize = 255;
const BUF_SIZE: usize = 256 * 1024;
/// Room for a whole record plus the next record's header, which resynchronisation checks.
const LOOKAHEAD: usize = MAX_RECORD + HEADER_LEN;

/// One column of a message type.
#[derive(Debug, Clone)]
struct Column {
    name: String,
    kind: u8,
    offset: usize,
    /// FMTU unit id and multiplier id, when the log declared them.
    unit: Option<u8>,
    mult: Option<u8>,
    /// The scale older firmware stored this integer column in, for a log without FMTU
    /// ([`STORED_SCALES`]).
    stored_scale: Option<f64>,
}

/// Integer columns whose scale the log says only in FMTU, which ArduPilot writes since
/// about 2017 (ArduCopter 3.5): before it they were stored in these scales (ArduCopter
/// 3.2–3.4's `Log_Write_Control_Tuning` and `Log_Write_Current`; later 3.3 builds and
/// 3.4 wrote CTUN's throttle as a float 0..1, and a float column is read as stored).
const STORED_SCALES: &[(&str, &str, f64)] = &[
    ("CTUN", "ThrOut", 1e-3),
    ("CTUN", "ThrIn", 1e-3),
    ("CTUN", "CRt", 1e-2),
    ("CTUN", "DCRt", 1e-2),
    ("CURR", "Volt", 1e-2),
    ("CURR", "Curr", 1e-2),
];

/// What the reader does with a message type beyond the numeric mapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Special {
    None,
    Fmt,
    Fmtu,
    Unit,
    Mult,
    Mode,
    Event,
    Arm,
    Text,
    Error,
    /// Mission items as uploaded (CMD); mission progress where the log has no MISE.
    Cmd,
    /// Mission item started (MISE).
    Mise,
    /// A parameter (PARM).
    Param,
    /// The firmware version (VER).
    Ver,
}

#[derive(Debug, Clone)]
struct MsgFormat {
    name: String,
    /// Record length including the header, as computed from the format string.
    len: usize,
    columns: Vec<Column>,
    /// The format string holds a character radd does not know: records are stepped over
    /// by their declared length, never decoded.
    opaque: bool,
    time: Option<usize>,
    instance: Option<usize>,
    special: Special,
    /// Resolved mapping per instance (index 0 when the type has no instance column).
    plans: Vec<Option<Plan>>,
    /// Whether the mapping table or a special handler wants this type at all.
    wanted: bool,
    /// A record of this type has been read.
    written: bool,
    /// The FMT's declared length when its format string lays the record out otherwise:
    /// which of the two the records follow is read from the first of them.
    disputed: Option<DisputedLength>,
}

/// An FMT whose length and format string disagree. A writer's format string can miss a
/// column its record carries (ArduCopter 3.4 writes BAR3 as the 33-byte BARO record and
/// describes it as "QffcfI", 29 bytes), and a damaged length byte can lie the other way.
#[derive(Debug, Clone)]
struct DisputedLength {
    declared: usize,
    /// Byte offset of the FMT record.
    fmt_at: u64,
}

/// What the mapping table takes from one message type (and instance), by column index.
#[derive(Debug, Clone, Default)]
struct Plan {
    /// (column, field, scale) of the table's bindings.
    values: Vec<(usize, Field, f64)>,
    /// (column, derived field, input) of the table's derived fields.
    derived: Vec<(usize, usize, usize)>,
}

fn kind_size(kind: u8) -> Option<usize> {
    Some(match kind {
        b'b' | b'B' | b'M' => 1,
        b'h' | b'H' | b'c' | b'C' | b'g' => 2,
        b'i' | b'I' | b'f' | b'e' | b'E' | b'L' | b'n' => 4,
        b'd' | b'q' | b'Q' => 8,
        b'N' => 16,
        b'Z' | b'a' => 64,
        _ => return None,
    })
}

/// The scale a format character implies by itself (`c` is centi-units, `L` 1e-7 degrees).
fn kind_scale(kind: u8) -> Option<f64> {
    match kind {
        b'c' | b'C' | b'e' | b'E' => Some(0.01),
        b'L' => Some(1e-7),
        _ => None,
    }
}

fn le<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut out = [0u8; N];
    if let Some(s) = b.get(at..at + N) {
        out.copy_from_slice(s);
    }
    out
}

/// A numeric column's stored value, before any multiplier.
fn raw_number(kind: u8, b: &[u8], at: usize) -> Option<f64> {
    Some(match kind {
        b'b' => f64::from(i8::from_le_bytes(le(b, at))),
        b'B' | b'M' => f64::from(u8::from_le_bytes(le(b, at))),
        b'h' | b'c' => f64::from(i16::from_le_bytes(le(b, at))),
        b'H' | b'C' => f64::from(u16::from_le_bytes(le(b, at))),
        b'i' | b'e' | b'L' => f64::from(i32::from_le_bytes(le(b, at))),
        b'I' | b'E' => f64::from(u32::from_le_bytes(le(b, at))),
        b'f' => f64::from(f32::from_le_bytes(le(b, at))),
        b'd' => f64::from_le_bytes(le(b, at)),
        b'q' => i64::from_le_bytes(le(b, at)) as f64,
        b'Q' => u64::from_le_bytes(le(b, at)) as f64,
        b'g' => half_to_f64(u16::from_le_bytes(le(b, at))),
        _ => return None,
    })
}

fn half_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f64::from(h & 0x3ff);
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        _ => (1.0 + frac / 1024.0) * 2f64.powi(exp - 15),
    }
}

fn text_of(b: &[u8]) -> String {
    crate::text::sanitize_bytes(b)
}

fn special_for(name: &str) -> Special {
    match name {
        "FMT" => Special::Fmt,
        "FMTU" => Special::Fmtu,
        "UNIT" => Special::Unit,
        "MULT" => Special::Mult,
        "MODE" => Special::Mode,
        "EV" => Special::Event,
        "ARM" => Special::Arm,
        "MSG" => Special::Text,
        "ERR" => Special::Error,
        "CMD" => Special::Cmd,
        "MISE" => Special::Mise,
        "PARM" => Special::Param,
        "VER" => Special::Ver,
        _ => Special::None,
    }
}

/// Names of ArduPilot's `LogEvent` ids (AP_Logger.h) that matter when reading a flight.
fn event_name(id: u8) -> Option<&'static str> {
    Some(match id {
        10 => "ARMED",
        11 => "DISARMED",
        15 => "AUTO_ARMED",
        17 => "LAND_COMPLETE_MAYBE",
        18 => "LAND_COMPLETE",
        19 => "LOST_GPS",
        21 => "FLIP_START",
        22 => "FLIP_END",
        25 => "SET_HOME",
        28 => "NOT_LANDED",
        41 => "FENCE_ENABLE",
        42 => "FENCE_DISABLE",
        51 => "PARACHUTE_RELEASED",
        54 => "MOTORS_EMERGENCY_STOPPED",
        55 => "MOTORS_EMERGENCY_STOP_CLEARED",
        56 => "MOTORS_INTERLOCK_DISABLED",
        57 => "MOTORS_INTERLOCK_ENABLED",
        60 => "EKF_ALT_RESET",
        61 => "LAND_CANCELLED_BY_PILOT",
        62 => "EKF_YAW_RESET",
        67 => "GPS_PRIMARY_CHANGED",
        73 => "LAND_REPO_ACTIVE",
        74 => "STANDBY_ENABLE",
        75 => "STANDBY_DISABLE",
        163 => "SURFACED",
        164 => "NOT_SURFACED",
        165 => "BOTTOMED",
        166 => "NOT_BOTTOMED",
        _ => return None,
    })
}

/// ArduPilot's `LogErrorSubsystem` (AP_Logger.h).
fn subsystem_name(id: u8) -> Option<&'static str> {
    const NAMES: [&str; 31] = [
        "MAIN",
        "RADIO",
        "COMPASS",
        "OPTFLOW",
        "FAILSAFE_RADIO",
        "FAILSAFE_BATT",
        "FAILSAFE_GPS",
        "FAILSAFE_GCS",
        "FAILSAFE_FENCE",
        "FLIGHT_MODE",
        "GPS",
        "CRASH_CHECK",
        "FLIP",
        "AUTOTUNE",
        "PARACHUTES",
        "EKFCHECK",
        "FAILSAFE_EKFINAV",
        "BARO",
        "CPU",
        "FAILSAFE_ADSB",
        "TERRAIN",
        "NAVIGATION",
        "FAILSAFE_TERRAIN",
        "EKF_PRIMARY",
        "THRUST_LOSS_CHECK",
        "FAILSAFE_SENSORS",
        "FAILSAFE_LEAK",
        "PILOT_INPUT",
        "FAILSAFE_VIBE",
        "INTERNAL_ERROR",
        "FAILSAFE_DEADRECKON",
    ];
    (id as usize)
        .checked_sub(1)
        .and_then(|i| NAMES.get(i))
        .copied()
}

const ERROR: u8 = MavSeverity::MAV_SEVERITY_ERROR as u8;
const NOTICE: u8 = MavSeverity::MAV_SEVERITY_NOTICE as u8;
/// The severity of records that carry none (MSG, EV).
const INFO: u8 = MavSeverity::MAV_SEVERITY_INFO as u8;

/// An ERR record's code in words, with its severity: ArduPilot's `LogErrorCode`, whose
/// values mean something else in each subsystem (`LogErrorSubsystem`, numbered from 1 as
/// [`subsystem_name`] names them). Two subsystems log a number, not a code: the flight
/// mode that could not be entered, and the EKF core that became primary.
fn error_meaning(subsystem: u8, code: u8) -> (u8, String) {
    let name = subsystem_name(subsystem).unwrap_or("");
    // The failsafes, and the checks that log as one (a main loop locked up, the pilot's
    // input lost).
    let failsafe = name.starts_with("FAILSAFE_") || matches!(name, "CPU" | "PILOT_INPUT");
    let text = |s: &str| s.to_string();
    match (name, code) {
        ("FLIGHT_MODE", mode) => (ERROR, format!("could not enter mode {mode}")),
        ("EKF_PRIMARY", core) => (NOTICE, format!("core {core} now primary")),
        ("EKFCHECK", 0) => (INFO, text("variance cleared")),
        (_, 0) => (INFO, text("resolved")),
        (_, 1) if failsafe => (ERROR, text("failsafe on")),
        ("THRUST_LOSS_CHECK", 1) => (ERROR, text("potential thrust loss")),
        ("CRASH_CHECK", 1) => (ERROR, text("crash")),
        ("CRASH_CHECK", 2) => (ERROR, text("loss of control")),
        ("MAIN", 1) => (ERROR, text("INS delay")),
        ("INTERNAL_ERROR", 1) => (ERROR, text("internal errors detected")),
        ("RADIO", 2) => (ERROR, text("late frame")),
        ("FLIP", 2) => (ERROR, text("abandoned")),
        ("TERRAIN", 2) => (ERROR, text("missing terrain data")),
        ("NAVIGATION", 2) => (ERROR, text("failed to set destination")),
        ("NAVIGATION", 3) => (ERROR, text("restarted RTL")),
        ("NAVIGATION", 4) => (ERROR, text("failed to start circle")),
        ("NAVIGATION", 5) => (ERROR, text("destination outside fence")),
        ("NAVIGATION", 6) => (ERROR, text("RTL without rangefinder")),
        ("PARACHUTES", 2) => (ERROR, text("too low to deploy")),
        ("PARACHUTES", 3) => (ERROR, text("landed, not deployed")),
        ("EKFCHECK", 2) => (ERROR, text("bad variance")),
        ("BARO" | "GPS", 2) => (ERROR, text("glitch")),
        ("BARO", 3) => (ERROR, text("bad depth")),
        (_, 1) => (ERROR, text("failed to initialise")),
        (_, 4) => (ERROR, text("unhealthy")),
        (_, c) => (ERROR, format!("error code {c}")),
    }
}

/// The vehicle type from the firmware banner the autopilot logs at start.
pub fn vehicle_from_banner(text: &str) -> Option<MavType> {
    crate::vehicle::kind_of_banner(text).map(|(_, t)| t)
}

/// Streams a DataFlash log from any reader; memory stays at one buffer plus the log's
/// format table whatever the file's length.
pub struct DataFlashReader<R> {
    origin: String,
    win: ByteWindow<R>,
    finished: bool,
    formats: Vec<Option<MsgFormat>>,
    units: HashMap<u8, String>,
    mults: HashMap<u8, f64>,
    /// Whether the log says its columns' units and multipliers (FMTU).
    declared: Declared,
    counts: Vec<u64>,
    stats: SourceStats,
    junk_from: Option<u64>,
    /// The type that made the reader lose alignment, for the skip report.
    junk_cause: Option<String>,
    pending: std::collections::VecDeque<Event>,
    last_t: Option<f64>,
    /// What records without a time column said before any record with one (ArduCopter
    /// 3.3's MODE, EV and PARM have none): given with the first timed record, whose time
    /// is the nearest the log has, not as a row at boot.
    untimed: Vec<Sample>,
    vehicle: MavType,
    has_mise: bool,
    last_cmd: Option<(u64, f64)>,
    last_event: Option<u8>,
    records: u64,
    deriver: mapping::Deriver,
    /// The armed state as the log's own records have set it so far.
    armed: Option<bool>,
    /// How the log's armed state starts, from a pre-scan (given before the first data).
    start: ArmingStart,
    /// The armed state to give with the first data, until it is given.
    start_pending: Option<(bool, ArmedBy)>,
    /// Only the records that carry arming evidence and parameters are decoded (a
    /// pre-scan).
    evidence_only: bool,
    /// The first ARM, EV 10/11 or arming text, and when.
    first_evidence: Option<(f64, bool, ArmedBy)>,
    motors: MotorOutputs,
    /// The estimator whose records fill the row (`EKF`, `NKF`, `XKF`): the one
    /// `AHRS_EKF_TYPE` names, else the first the log holds.
    ekf_flown: Option<&'static str>,
}

/// How the armed state of a DataFlash log starts, decided by reading the file once ahead
/// for its arming evidence ([`arming_start`]). Logs written with `LOG_DISARMED = 0` begin
/// at arming and carry no ARM record for it; the logger can also drop one under load
/// while the "Arming motors" text survives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ArmingStart {
    /// Not known (the input could not be read ahead: a pipe): the records alone decide.
    #[default]
    Unknown,
    /// The first arming evidence is an arm: disarmed until it.
    Disarmed,
    /// The first arming evidence is a disarm: armed from the first record.
    ArmedBeforeDisarm,
    /// No arming evidence at all and `LOG_DISARMED` is 0: armed throughout.
    LogStart,
    /// No arming evidence and the log also records disarmed: armed while the motor
    /// outputs are above their armed idle.
    Motors,
}

/// What the motor outputs say when nothing else says whether the vehicle is armed.
#[derive(Debug, Clone, Default)]
struct MotorOutputs {
    /// Outputs (1-based) whose SERVOn_FUNCTION is a motor.
    outputs: Vec<usize>,
    pwm_min: Option<f64>,
    pwm_max: Option<f64>,
    spin_arm: Option<f64>,
}

impl MotorOutputs {
    fn param(&mut self, name: &str, value: f64) {
        match name {
            "MOT_PWM_MIN" => self.pwm_min = Some(value),
            "MOT_PWM_MAX" => self.pwm_max = Some(value),
            "MOT_SPIN_ARM" => self.spin_arm = Some(value),
            _ => {
                let n = name
                    .strip_prefix("SERVO")
                    .and_then(|r| r.strip_suffix("_FUNCTION"))
                    .and_then(|n| n.parse::<usize>().ok());
                if let Some(n) = n {
                    let motor = matches!(value as u32, 33..=40 | 82..=85);
                    self.outputs.retain(|&o| o != n);
                    if motor {
                        self.outputs.push(n);
                    }
                }
            }
        }
    }

    /// PWM above which a motor spins: half of the armed idle above the minimum (an
    /// armed ArduCopter holds its motors at MOT_SPIN_ARM; 0 or unset PWM limits are the
    /// usual 1000–2000 µs).
    fn threshold(&self) -> f64 {
        let lo = self.pwm_min.filter(|v| *v > 0.0).unwrap_or(1000.0);
        let hi = self.pwm_max.filter(|v| *v > lo).unwrap_or(2000.0);
        lo + 0.5 * self.spin_arm.unwrap_or(0.1).max(0.02) * (hi - lo)
    }

    /// The motor outputs of an RCOU record (1-based `C1`… values) say armed.
    fn armed(&self, output: impl Fn(usize) -> Option<f64>) -> Option<bool> {
        let motors: &[usize] = if self.outputs.is_empty() {
            &[1, 2, 3, 4]
        } else {
            &self.outputs
        };
        let thr = self.threshold();
        let mut any = false;
        for &m in motors {
            let v = output(m)?;
            any |= v > thr;
        }
        Some(any)
    }
}

/// Reads a DataFlash file ahead, only far enough to know how its armed state starts: the
/// first ARM record, EV 10/11 or "Arming/Disarming motors" text decides; with none in the
/// whole file, `LOG_DISARMED` does. Memory stays bounded (one buffer); it stops at the
/// first evidence.
///
/// # Errors
/// The file cannot be opened or read.
pub fn arming_start(path: &Path) -> io::Result<ArmingStart> {
    Ok(arming_start_from(File::open(path)?))
}

/// [`arming_start`] of a log's bytes.
fn arming_start_from(bytes: impl Read + Send) -> ArmingStart {
    let mut r = DataFlashReader::new(String::new(), bytes);
    r.evidence_only = true;
    let mut log_disarmed = None;
    while r.first_evidence.is_none() {
        match r.next_event() {
            Some(Event::Samples { samples, .. }) => {
                for s in samples {
                    if let Sample::Param { name, value } = s {
                        if name == "LOG_DISARMED" {
                            log_disarmed = Some(value);
                        }
                    }
                }
            }
            Some(_) => {}
            None => break,
        }
    }
    match r.first_evidence {
        Some((_, true, _)) => ArmingStart::Disarmed,
        Some((_, false, _)) => ArmingStart::ArmedBeforeDisarm,
        None if log_disarmed == Some(0.0) => ArmingStart::LogStart,
        None => ArmingStart::Motors,
    }
}

/// [`arming_start`] of an opened input, read again by position: a pipe cannot be read
/// twice, and its records alone decide ([`ArmingStart::Unknown`]).
pub fn arming_start_of(input: &Input) -> ArmingStart {
    input
        .reread()
        .map_or(ArmingStart::Unknown, arming_start_from)
}

pub type DataFlashSource = DataFlashReader<Input>;

impl DataFlashReader<Input> {
    /// Opens a log file, reading it ahead once for how its armed state starts
    /// ([`arming_start_of`]).
    pub fn open(path: &Path) -> io::Result<Self> {
        let input = Input::open(path)?;
        let start = arming_start_of(&input);
        Ok(DataFlashReader::new(super::input::display_name(path), input).with_start(start))
    }
}

impl<R: Read> DataFlashReader<R> {
    pub fn new(origin: String, input: R) -> Self {
        let mut formats: Vec<Option<MsgFormat>> = vec![None; 256];
        formats[FMT_TYPE as usize] =
            Some(build_format("FMT", FMT_LEN, "BBnNZ", "Type,Length,Name,Format,Columns").0);
        DataFlashReader {
            origin,
            win: ByteWindow::new(input, BUF_SIZE),
            finished: false,
            formats,
            units: HashMap::new(),
            mults: HashMap::new(),
            declared: Declared::NotYet,
            counts: vec![0; 256],
            stats: SourceStats::default(),
            junk_from: None,
            junk_cause: None,
            pending: std::collections::VecDeque::default(),
            last_t: None,
            untimed: Vec::new(),
            vehicle: MavType::MAV_TYPE_QUADROTOR,
            has_mise: false,
            last_cmd: None,
            last_event: None,
            records: 0,
            deriver: mapping::Deriver::new(),
            armed: None,
            start: ArmingStart::Unknown,
            start_pending: None,
            evidence_only: false,
            first_evidence: None,
            motors: MotorOutputs::default(),
            ekf_flown: None,
        }
    }

    /// How the log's armed state starts (from [`arming_start`] on the same file).
    #[must_use]
    pub fn with_start(mut self, start: ArmingStart) -> Self {
        self.start = start;
        self.start_pending = match start {
            ArmingStart::Disarmed => Some((false, ArmedBy::InferredFromArm)),
            ArmingStart::ArmedBeforeDisarm => Some((true, ArmedBy::InferredFromDisarm)),
            ArmingStart::LogStart => Some((true, ArmedBy::LogStart)),
            ArmingStart::Unknown | ArmingStart::Motors => None,
        };
        self
    }

    /// Arming evidence from a record: explicit evidence (an ARM record) always counts;
    /// events and texts only where they change the state, so a log that has all three at
    /// one instant is said to be armed by its ARM record.
    fn arming(&mut self, t: f64, armed: bool, by: ArmedBy, explicit: bool, out: &mut Vec<Sample>) {
        if matches!(by, ArmedBy::ArmRecord | ArmedBy::Event | ArmedBy::Text) {
            self.first_evidence.get_or_insert((t, armed, by));
        }
        if explicit || self.armed != Some(armed) {
            self.armed = Some(armed);
            out.push(Sample::Armed(armed, by));
        }
    }

    /// The armed state at the log's first data, where the pre-scan decided it.
    fn starting_state(&mut self, t: f64, out: &mut Vec<Sample>) {
        if let Some((armed, by)) = self.start_pending.take() {
            self.arming(t, armed, by, true, out);
        }
    }

    /// Records read so far, by message name (FMT included), as `mavlogdump.py` counts them.
    pub fn counts(&self) -> Vec<(String, u64)> {
        let mut by_name: HashMap<String, u64> = HashMap::new();
        for (ty, &n) in self.counts.iter().enumerate() {
            if n > 0 {
                let name = self.formats[ty]
                    .as_ref()
                    .map_or_else(|| format!("type{ty}"), |f| f.name.clone());
                *by_name.entry(name).or_default() += n;
            }
        }
        let mut v: Vec<_> = by_name.into_iter().collect();
        v.sort();
        v
    }

    /// The unit the log's FMTU and UNIT records declare for a column (`"deg"`, `"m/s"`,
    /// `""` for none), with the multiplier that turns stored numbers into that unit.
    pub fn column_unit(&self, message: &str, column: &str) -> Option<(String, Option<f64>)> {
        let f = self.formats.iter().flatten().find(|f| f.name == message)?;
        let c = f.columns.iter().find(|c| c.name == column)?;
        let unit = self.units.get(&c.unit?)?.clone();
        let mult = kind_scale(c.kind).or_else(|| c.mult.and_then(|m| self.mults.get(&m).copied()));
        Some((unit, mult))
    }

    /// Whole records read so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    fn problem(&self, at: u64, what: String) -> Event {
        Event::Problem(Problem {
            origin: self.origin.clone(),
            at: Location::Byte(at),
            what,
        })
    }

    fn begin_junk(&mut self, cause: Option<String>) {
        if self.junk_from.is_none() {
            self.junk_from = Some(self.win.offset);
            self.junk_cause = cause;
        }
    }

    /// Ends a run of unreadable bytes: reports how much was skipped and where reading resumed.
    fn end_junk(&mut self) {
        let Some(from) = self.junk_from.take() else {
            return;
        };
        let skipped = self.win.offset - from;
        self.stats.skipped_bytes += skipped;
        let cause = self
            .junk_cause
            .take()
            .map(|c| format!(" ({c})"))
            .unwrap_or_default();
        let what = if self.win.eof && self.win.start == self.win.end {
            format!(
                "skipped {skipped} bytes that are not DataFlash records{cause}; no valid record follows"
            )
        } else {
            format!(
                "skipped {skipped} bytes that are not DataFlash records{cause}; resynchronised at byte {}",
                self.win.offset
            )
        };
        let ev = self.problem(from, what);
        self.pending.push_back(ev);
    }

    /// Whether `avail[at..]` starts a record of a known type (or is the end of the input).
    fn header_at(&self, avail: &[u8], at: usize) -> bool {
        if at == avail.len() {
            return self.win.eof;
        }
        match avail.get(at..at + HEADER_LEN) {
            Some([HEAD1, HEAD2, ty]) => self.formats[*ty as usize].is_some(),
            // Too close to the end of the buffer to tell (`None`): only the end of the file
            // can be.
            Some(_) | None => false,
        }
    }

    /// Whether the FMT record at `avail`'s start defines the type of the record after it
    /// (a log may declare a type just before its first record).
    fn defines_next(&self, special: Special, avail: &[u8], len: usize) -> bool {
        if special != Special::Fmt {
            return false;
        }
        let defined = self.formats[FMT_TYPE as usize]
            .as_ref()
            .and_then(|f| f.columns.iter().find(|c| c.name == "Type"))
            .and_then(|c| avail.get(c.offset));
        matches!(
            (avail.get(len..len + HEADER_LEN), defined),
            (Some([HEAD1, HEAD2, next]), Some(defined)) if next == defined
        )
    }

    /// Settles the length of a type whose FMT's length and format disagree, from its first
    /// record, at the window's start: the declared length when the next record's header
    /// follows it and not the format's, else the format's. Says once which it was.
    fn settle_length(&mut self, ty: u8) {
        let avail = &self.win.buf[self.win.start..self.win.end];
        let Some((formatted, declared)) = self.formats[ty as usize]
            .as_ref()
            .and_then(|f| Some((f.len, f.disputed.as_ref()?.declared)))
        else {
            return;
        };
        // A declared length shorter than a header would step nowhere.
        let by_declared = declared >= HEADER_LEN
            && self.header_at(avail, declared)
            && !self.header_at(avail, formatted);
        let first_at = self.win.offset;
        let Some(f) = self.formats[ty as usize].as_mut() else {
            return;
        };
        let Some(d) = f.disputed.take() else {
            return;
        };
        // A known format string is its columns' kinds, one character each.
        let format: String = f.columns.iter().map(|c| char::from(c.kind)).collect();
        let how = if by_declared {
            f.len = declared;
            let fits = f
                .columns
                .iter()
                .take_while(|c| c.offset + kind_size(c.kind).unwrap_or(0) <= declared)
                .count();
            let unread: Vec<String> = f.columns.drain(fits..).map(|c| c.name).collect();
            f.time = f.time.filter(|&i| i < fits);
            f.instance = f.instance.filter(|&i| i < fits);
            f.plans.clear();
            if unread.is_empty() {
                format!(
                    "its records are {declared} bytes apart (the first at byte {first_at}): the format's columns are read from the start of each, the {} bytes after them are not",
                    declared - formatted
                )
            } else {
                format!(
                    "its records are {declared} bytes apart (the first at byte {first_at}): the columns that do not fit ({}) are not read",
                    unread.join(", ")
                )
            }
        } else {
            format!(
                "its records are {formatted} bytes apart, as the format lays them out (the first at byte {first_at})"
            )
        };
        let what = format!(
            "FMT for {} (type {ty}) declares {declared} bytes but its format \"{format}\" needs {formatted}; {how}",
            f.name
        );
        let ev = self.problem(d.fmt_at, what);
        self.pending.push_back(ev);
    }

    fn next_inner(&mut self) -> io::Result<()> {
        while self.pending.is_empty() && !self.finished {
            self.win.fill(LOOKAHEAD + HEADER_LEN)?;
            let avail = &self.win.buf[self.win.start..self.win.end];
            if avail.len() < HEADER_LEN {
                if self.win.eof {
                    self.finish_tail();
                }
                continue;
            }
            if avail[0] != HEAD1 || avail[1] != HEAD2 {
                // Not a header: skip to the next byte that could start one.
                let step = avail[1..]
                    .iter()
                    .position(|&b| b == HEAD1)
                    .map_or(avail.len(), |p| p + 1);
                self.begin_junk(None);
                self.win.consume(step);
                continue;
            }
            let ty = avail[2];
            let Some((len, special, disputed)) = self.formats[ty as usize]
                .as_ref()
                .map(|f| (f.len, f.special, f.disputed.is_some()))
            else {
                self.begin_junk(Some(format!("record type {ty} has no FMT")));
                self.win.consume(1);
                continue;
            };
            if avail.len() < len {
                if self.win.eof {
                    self.finish_tail();
                }
                continue;
            }
            if disputed && self.junk_from.is_none() {
                self.settle_length(ty);
                continue;
            }
            let next_is_header =
                self.header_at(avail, len) || self.defines_next(special, avail, len);
            // After lost alignment a header could be a coincidence inside data: believe it
            // only when the next record starts right after it.
            if self.junk_from.is_some() && !next_is_header {
                self.win.consume(1);
                continue;
            }
            let next_ok = next_is_header || avail.len() < len + HEADER_LEN;
            self.end_junk();
            let at = self.win.offset;
            let meta = matches!(
                special,
                Special::Fmt | Special::Fmtu | Special::Unit | Special::Mult
            );
            self.counts[ty as usize] += 1;
            self.records += 1;
            self.stats.frames += 1;
            if meta {
                let rec = self.win.buf[self.win.start..self.win.start + len].to_vec();
                self.decode_meta(ty, &rec, at);
            } else {
                self.decode_data(ty, self.win.start, len);
            }
            self.win.consume(len);
            if !next_ok {
                let name = self.formats[ty as usize]
                    .as_ref()
                    .map_or_else(String::new, |f| f.name.clone());
                self.begin_junk(Some(format!("after a {name} record of {len} bytes at byte {at}, the next record does not start where it should")));
            }
        }
        Ok(())
    }

    /// The end of the file with bytes left over: a truncated last record or junk.
    fn finish_tail(&mut self) {
        let left = self.win.end - self.win.start;
        let at = self.win.offset;
        if left > 0 {
            let avail = &self.win.buf[self.win.start..self.win.end];
            let what = match avail {
                [HEAD1, HEAD2, ty, ..]
                    if self.formats[*ty as usize].is_some() && self.junk_from.is_none() =>
                {
                    let f = self.formats[*ty as usize]
                        .as_ref()
                        .map(|f| (f.name.clone(), f.len))
                        .unwrap_or_default();
                    Some(format!(
                        "truncated last record: a {} record needs {} bytes, the file ends after {left}",
                        f.0, f.1
                    ))
                }
                _ => None,
            };
            match what {
                Some(w) => {
                    self.end_junk();
                    self.win.consume(left);
                    self.stats.skipped_bytes += left as u64;
                    let ev = self.problem(at, w);
                    self.pending.push_back(ev);
                }
                None => {
                    self.begin_junk(None);
                    self.win.consume(left);
                    self.end_junk();
                }
            }
        } else {
            self.end_junk();
        }
        if !self.untimed.is_empty() {
            self.pending.push_back(Event::Samples {
                t: 0.0,
                recv_t: 0.0,
                samples: std::mem::take(&mut self.untimed),
            });
        }
        if self.records == 0 {
            let ev = self.problem(
                0,
                "no DataFlash records found: this is not a DataFlash log or it is empty".into(),
            );
            self.pending.push_back(ev);
        }
        self.finished = true;
    }

    /// FMT, FMTU, UNIT and MULT: the log describing itself.
    fn decode_meta(&mut self, ty: u8, rec: &[u8], at: u64) {
        let Some(fmt) = self.formats[ty as usize].as_ref() else {
            return;
        };
        let special = fmt.special;
        let col = |name: &str| fmt.columns.iter().find(|c| c.name == name).cloned();
        let (c1, c2, c3, c4) = match special {
            Special::Fmt => (col("Type"), col("Length"), col("Name"), col("Format")),
            Special::Fmtu => (col("FmtType"), col("UnitIds"), col("MultIds"), None),
            Special::Unit => (col("Id"), col("Label"), None, None),
            Special::Mult => (col("Id"), col("Mult"), None, None),
            _ => return,
        };
        let text = |c: &Option<Column>| {
            c.as_ref().map(|c| {
                rec.get(c.offset..c.offset + kind_size(c.kind).unwrap_or(0))
                    .map(text_of)
                    .unwrap_or_default()
            })
        };
        let byte = |c: &Option<Column>| c.as_ref().and_then(|c| rec.get(c.offset).copied());
        match special {
            Special::Fmt => {
                let (Some(new_ty), Some(declared)) = (byte(&c1), byte(&c2)) else {
                    return;
                };
                let name = text(&c3).unwrap_or_default();
                let format = text(&c4).unwrap_or_default();
                let columns = fmt.columns.iter().find(|c| c.name == "Columns").cloned();
                let columns = text(&columns).unwrap_or_default();
                if new_ty == FMT_TYPE {
                    return;
                }
                let (mut f, computed) = build_format(&name, declared as usize, &format, &columns);
                if let Some(computed) = computed {
                    if computed != declared as usize {
                        f.disputed = Some(DisputedLength {
                            declared: declared as usize,
                            fmt_at: at,
                        });
                    }
                } else {
                    let ev = self.problem(at, format!("FMT for {name} (type {new_ty}) has format \"{format}\" with a type radd does not know; its records are skipped undecoded"));
                    self.pending.push_back(ev);
                }
                // The length byte caps a record at 255 bytes; a format that needs more
                // (e.g. 16 `Z` columns) can only be a corrupt FMT, and reading it would
                // wait for a record that can never be buffered.
                if f.len < HEADER_LEN || f.len > MAX_RECORD {
                    let ev = self.problem(at, format!("FMT for {name} (type {new_ty}) declares an impossible length {} (a record is 3 to {MAX_RECORD} bytes); ignored", f.len));
                    self.pending.push_back(ev);
                    return;
                }
                if name == "MISE" {
                    self.has_mise = true;
                }
                // Units the log declared before this FMT was redefined no longer apply.
                f.plans.clear();
                self.formats[new_ty as usize] = Some(f);
            }
            Special::Fmtu => {
                self.declared = Declared::Units;
                let Some(target) = byte(&c1) else { return };
                let units = c2
                    .as_ref()
                    .and_then(|c| rec.get(c.offset..c.offset + 16))
                    .map(<[u8]>::to_vec)
                    .unwrap_or_default();
                let mults = c3
                    .as_ref()
                    .and_then(|c| rec.get(c.offset..c.offset + 16))
                    .map(<[u8]>::to_vec)
                    .unwrap_or_default();
                if let Some(f) = self.formats[target as usize].as_mut() {
                    for (i, c) in f.columns.iter_mut().enumerate() {
                        c.unit = units.get(i).copied().filter(|&u| u != 0);
                        c.mult = mults.get(i).copied().filter(|&m| m != 0);
                    }
                    f.instance = f.columns.iter().position(|c| c.unit == Some(b'#'));
                    f.plans.clear();
                }
            }
            Special::Unit => {
                if let (Some(id), Some(label)) = (byte(&c1), text(&c2)) {
                    self.units.insert(id, label);
                }
            }
            Special::Mult => {
                if let (Some(id), Some(c)) = (byte(&c1), c2.as_ref()) {
                    if let Some(m) = raw_number(c.kind, rec, c.offset) {
                        self.mults.insert(id, m);
                        self.forget_plans();
                    }
                }
            }
            _ => {}
        }
    }

    /// A column's value in the unit FMTU declares for it.
    fn value(&self, c: &Column, rec: &[u8]) -> Option<f64> {
        let raw = raw_number(c.kind, rec, c.offset)?;
        // Format characters that carry their own scale keep it (pymavlink does the same);
        // other numbers take the multiplier FMTU names, where it is a number.
        if let Some(s) = kind_scale(c.kind) {
            return Some(raw * s);
        }
        match c.mult.and_then(|m| self.mults.get(&m)) {
            Some(&m) if m != 0.0 => Some(raw * m),
            _ if self.declared != Declared::Units => Some(raw * c.stored_scale.unwrap_or(1.0)),
            _ => Some(raw),
        }
    }

    fn ensure_plan(&mut self, ty: u8, instance: usize) {
        let Some(f) = self.formats[ty as usize].as_ref() else {
            return;
        };
        if f.plans.get(instance).is_some_and(Option::is_some) {
            return;
        }
        let name = if f.instance.is_some() {
            format!("{}[{instance}]", f.name)
        } else {
            f.name.clone()
        };
        // One estimator fills the row: a log can hold two (EKF2 and EKF3 both running),
        // and their records interleaved would be neither's estimate.
        let flown = match mapping::ekf_family(&name) {
            Some(family) => *self.ekf_flown.get_or_insert(family) == family,
            None => true,
        };
        let mut plan = Plan::default();
        if flown {
            for (i, c) in f.columns.iter().enumerate() {
                let (message, column) = mapping::dataflash_modern_name(&name, &c.name);
                for (key, field, scale) in mapping::bindings_named(Format::DataFlash, &message) {
                    if key == column && !self.taken_over(&message, &column, field) {
                        plan.values.push((i, field, scale));
                    }
                }
                for (key, derived, input) in
                    mapping::derived_inputs_named(Format::DataFlash, &message)
                {
                    if key == column {
                        plan.derived.push((i, derived, input));
                    }
                }
            }
        }
        let Some(f) = self.formats[ty as usize].as_mut() else {
            return;
        };
        if f.plans.len() <= instance {
            f.plans.resize(instance + 1, None);
        }
        f.plans[instance] = Some(plan);
    }

    /// Whether a fallback binding ([`mapping::DATAFLASH_FALLBACKS`]) has given its field
    /// over to the message that carries it now. A log that declares its units declares
    /// what it writes; older firmware declared every message at the log's start, also
    /// those its bitmask never wrote, and there only a record says the message is there.
    fn taken_over(&self, message: &str, column: &str, field: Field) -> bool {
        mapping::DATAFLASH_FALLBACKS.iter().any(|&(m, k, f, by)| {
            m == message
                && k == column
                && f == field
                && self
                    .formats
                    .iter()
                    .flatten()
                    .any(|f| f.name == by && (f.written || self.declared == Declared::Units))
        })
    }

    /// Marks a type as written. The first record of a message that takes a field over
    /// from a fallback ([`mapping::DATAFLASH_FALLBACKS`]) has every mapping resolved
    /// again: a log of older firmware declares messages (every FMT at its start) that
    /// its logging bitmask never writes.
    fn note_written(&mut self, ty: u8) {
        let Some(f) = self.formats[ty as usize].as_mut() else {
            return;
        };
        if f.written {
            return;
        }
        f.written = true;
        let takes_over = mapping::DATAFLASH_FALLBACKS
            .iter()
            .any(|&(_, _, _, by)| by == f.name);
        if takes_over {
            self.forget_plans();
        }
    }

    /// Every type's mapping is resolved again at its next record: what decides it (a
    /// multiplier, the estimator flown, a message that took a field over) has changed.
    fn forget_plans(&mut self) {
        for f in self.formats.iter_mut().flatten() {
            f.plans.clear();
        }
    }

    fn decode_data(&mut self, ty: u8, start: usize, len: usize) {
        self.note_written(ty);
        let Some(fmt) = self.formats[ty as usize].as_ref() else {
            return;
        };
        if !fmt.wanted || fmt.opaque {
            return;
        }
        if self.evidence_only
            && !matches!(
                fmt.special,
                Special::Event | Special::Arm | Special::Text | Special::Param
            )
        {
            return;
        }
        let rec = &self.win.buf[start..start + len];
        let number = |name: &str| {
            fmt.columns
                .iter()
                .find(|c| c.name == name)
                .and_then(|c| raw_number(c.kind, rec, c.offset))
        };
        let t = match fmt.time {
            Some(i) => {
                let c = &fmt.columns[i];
                let raw = raw_number(c.kind, rec, c.offset).unwrap_or(0.0);
                if c.name == "TimeUS" {
                    raw / 1e6
                } else {
                    raw / 1e3
                }
            }
            None => self.last_t.unwrap_or(0.0),
        };
        let instance = match fmt.instance {
            Some(i) => {
                let c = &fmt.columns[i];
                match raw_number(c.kind, rec, c.offset) {
                    Some(v) if (0.0..16.0).contains(&v) => v as usize,
                    _ => return,
                }
            }
            None => 0,
        };
        let special = fmt.special;
        // What the special messages say, read while the record is borrowed.
        let (a, b) = match special {
            Special::Mode => (number("ModeNum").or_else(|| number("Mode")), None),
            Special::Event => (number("Id"), None),
            Special::Arm => (number("ArmState"), None),
            Special::Error => (number("Subsys"), number("ECode")),
            Special::Cmd | Special::Mise => (number("CTot"), number("CNum")),
            Special::Param => (number("Value"), None),
            _ => (None, None),
        };
        let string_of = |name: &str| {
            fmt.columns
                .iter()
                .find(|c| c.name == name)
                .and_then(|c| rec.get(c.offset..c.offset + kind_size(c.kind).unwrap_or(0)))
                .map(text_of)
        };
        let name = match special {
            Special::Param => string_of("Name"),
            Special::Ver => string_of("FWS"),
            _ => None,
        };
        let outputs: Vec<Option<f64>> = if self.start == ArmingStart::Motors && fmt.name == "RCOU" {
            let mut outputs = vec![None; 14];
            for c in &fmt.columns {
                if let Some(slot) = mapping::rcou_output(&c.name)
                    .and_then(|n| n.checked_sub(1))
                    .and_then(|i| outputs.get_mut(i))
                {
                    *slot = raw_number(c.kind, rec, c.offset);
                }
            }
            outputs
        } else {
            Vec::new()
        };
        let message = match special {
            Special::Text => fmt
                .columns
                .iter()
                .find(|c| c.name == "Message")
                .and_then(|c| rec.get(c.offset..c.offset + kind_size(c.kind).unwrap_or(0)))
                .map(text_of),
            _ => None,
        };
        let timed = fmt.time.is_some();
        if timed {
            self.last_t = Some(t);
        }
        let mut samples = Vec::new();
        if timed {
            self.starting_state(t, &mut samples);
            samples.append(&mut self.untimed);
        }
        if !outputs.is_empty() {
            if let Some(armed) = self.motors.armed(|i| outputs.get(i - 1).copied().flatten()) {
                self.arming(t, armed, ArmedBy::Motors, false, &mut samples);
            }
        }
        match special {
            Special::Mode => {
                if let Some(v) = a {
                    samples.push(Sample::Mode(mapping::mode_name(self.vehicle, v as u32)));
                }
            }
            Special::Event => {
                if let Some(id) = a {
                    let id = id as u8;
                    match id {
                        10 => self.arming(t, true, ArmedBy::Event, false, &mut samples),
                        11 => self.arming(t, false, ArmedBy::Event, false, &mut samples),
                        // AUTO_ARMED (15) is no evidence: ArduCopter logs it at the loop
                        // rate while disarmed after a crash.
                        18 => samples.push(Sample::Landed(Some(true))),
                        28 => {
                            samples.push(Sample::Landed(Some(false)));
                            // Flying: so armed (not the first evidence of it, which a
                            // pre-scan reads as how the log starts).
                            if self.armed != Some(true) {
                                self.armed = Some(true);
                                samples.push(Sample::Armed(true, ArmedBy::Event));
                            }
                        }
                        _ => {}
                    }
                    // Some events repeat at the loop rate (AUTO_ARMED after a crash): one
                    // text for each change is enough.
                    if self.last_event != Some(id) {
                        let name = event_name(id).map_or_else(
                            || format!("event {id}"),
                            std::string::ToString::to_string,
                        );
                        samples.push(Sample::Text {
                            severity: INFO,
                            text: format!("EV: {name}"),
                        });
                    }
                    self.last_event = Some(id);
                }
            }
            Special::Arm => {
                if let Some(v) = a {
                    self.arming(t, v != 0.0, ArmedBy::ArmRecord, true, &mut samples);
                }
            }
            Special::Text => {
                if let Some(text) = message {
                    if let Some(v) = vehicle_from_banner(&text) {
                        self.vehicle = v;
                    }
                    // ArduPilot's AP_Arming says these when the motors arm and disarm,
                    // also for arming paths that log no ARM record.
                    if text.starts_with("Arming motors") {
                        self.arming(t, true, ArmedBy::Text, false, &mut samples);
                    } else if text.starts_with("Disarming motors") {
                        self.arming(t, false, ArmedBy::Text, false, &mut samples);
                    }
                    samples.push(Sample::Text {
                        severity: INFO,
                        text,
                    });
                }
            }
            Special::Param => {
                if let (Some(name), Some(value)) = (name, a) {
                    self.motors.param(&name, value);
                    if name == "AHRS_EKF_TYPE" {
                        if let Some(family) = mapping::ekf_family_of_type(value) {
                            if self.ekf_flown != Some(family) {
                                self.ekf_flown = Some(family);
                                self.forget_plans();
                            }
                        }
                    }
                    samples.push(Sample::Param { name, value });
                }
            }
            Special::Ver => {
                if let Some(version) = name.filter(|v| !v.is_empty()) {
                    samples.push(Sample::Firmware {
                        version,
                        origin: crate::vehicle::Origin::VerRecord,
                    });
                }
            }
            Special::Error => {
                let sub = a.unwrap_or(0.0) as u8;
                let code = b.unwrap_or(0.0) as u8;
                let name = subsystem_name(sub).map_or_else(
                    || format!("subsystem {sub}"),
                    std::string::ToString::to_string,
                );
                let (severity, what) = error_meaning(sub, code);
                samples.push(Sample::Text {
                    severity,
                    text: format!("ERR: {name}: {what}"),
                });
            }
            Special::Cmd | Special::Mise => {
                let (total, num) = (a, b);
                // CTot counts the items with home; MAVLink's total (and the row's) is the
                // index of the last item.
                if let Some(total) = total.filter(|&n| n >= 1.0) {
                    samples.push(Sample::Value(Field::MissionTotal, total - 1.0));
                }
                let progress = if special == Special::Mise {
                    true
                } else {
                    // Older logs have no MISE: CMD is written for the whole mission at once
                    // (items 0, 1, 2… at one time) and again when an item starts.
                    let us = (t * 1e6) as u64;
                    let dump = match (self.last_cmd, num) {
                        (_, Some(0.0)) => true,
                        (Some((last_us, last_n)), Some(n)) => {
                            last_us.abs_diff(us) < 1000 && n == last_n + 1.0
                        }
                        _ => false,
                    };
                    if let Some(n) = num {
                        self.last_cmd = Some((us, n));
                    }
                    !self.has_mise && !dump
                };
                if progress {
                    if let Some(n) = num {
                        samples.push(Sample::Value(Field::MissionSeq, n));
                    }
                }
            }
            _ => {}
        }
        self.ensure_plan(ty, instance);
        let Some(fmt) = self.formats[ty as usize].as_ref() else {
            return;
        };
        let rec = &self.win.buf[start..start + len];
        if let Some(Some(plan)) = fmt.plans.get(instance) {
            for &(i, field, scale) in &plan.values {
                if let Some(v) = self.value(&fmt.columns[i], rec) {
                    let v = v * scale;
                    if v.is_finite() {
                        samples.push(Sample::Value(field, v));
                    }
                }
            }
            for &(i, derived, input) in &plan.derived {
                if let Some(v) = self.value(&fmt.columns[i], rec) {
                    self.deriver.give(derived, input, t, v, &mut |field, v| {
                        samples.push(Sample::Value(field, v));
                    });
                }
            }
        }
        if !timed && self.last_t.is_none() {
            self.untimed.append(&mut samples);
            if self.untimed.len() < MAX_UNTIMED {
                return;
            }
            samples = std::mem::take(&mut self.untimed);
        }
        if !samples.is_empty() {
            // A type's FMTU comes before its first record, so a log that declares units
            // has declared some by its first record of flight data (parameters and the
            // like may come before any). Decided once: records after that pay nothing.
            if self.declared == Declared::NotYet
                && !self.evidence_only
                && samples.iter().any(|s| matches!(s, Sample::Value(..)))
            {
                self.declared = Declared::SaidNone;
                let ev = self.problem(self.win.offset, NO_UNITS.into());
                self.pending.push_back(ev);
            }
            self.pending.push_back(Event::Samples {
                t,
                recv_t: t,
                samples,
            });
        }
    }
}

/// What a log has said of its units so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Declared {
    NotYet,
    /// An FMTU record was read.
    Units,
    /// Flight data came before any FMTU, and radd has said so ([`NO_UNITS`]).
    SaidNone,
}

/// Said of a log without FMTU records, once, at its first record of flight data.
const NO_UNITS: &str = "the log declares no units (no FMTU records; ArduPilot before \
     about 2017 wrote none): its integer columns are read in the scales ArduCopter 3.2–3.4 \
     stored them in (CTUN's throttle out of 1000 and climb rate in cm/s, CURR's centivolts \
     and centiamps); a log of other firmware may be misread";

/// Builds a message format from an FMT record; returns the length the format string
/// implies, or None when it holds a character radd does not know.
fn build_format(
    name: &str,
    declared: usize,
    format: &str,
    columns: &str,
) -> (MsgFormat, Option<usize>) {
    let names: Vec<&str> = columns.split(',').collect();
    let mut cols = Vec::new();
    let mut offset = HEADER_LEN;
    let mut known = true;
    for (i, k) in format.bytes().enumerate() {
        let Some(size) = kind_size(k) else {
            known = false;
            break;
        };
        cols.push(Column {
            name: names
                .get(i)
                .map_or_else(|| format!("col{i}"), std::string::ToString::to_string),
            kind: k,
            offset,
            unit: None,
            mult: None,
            stored_scale: STORED_SCALES
                .iter()
                .find(|&&(m, c, _)| m == name && names.get(i) == Some(&c))
                .filter(|_| kind_scale(k).is_none() && !matches!(k, b'f' | b'd' | b'g'))
                .map(|&(_, _, s)| s),
        });
        offset += size;
    }
    let computed = known.then_some(offset);
    // ArduCopter 3.3 and earlier stamped GPS records with the receiver's time of week
    // (TimeMS beside Week) and their boot time in T.
    let gps_time = names.contains(&"Week") && names.contains(&"T");
    let time = cols.iter().position(|c| {
        (c.name == "TimeUS" && matches!(c.kind, b'Q' | b'q'))
            || (c.name == "TimeMS" && matches!(c.kind, b'I' | b'i') && !gps_time)
            || (c.name == "T" && matches!(c.kind, b'I' | b'i') && gps_time)
    });
    // Without FMTU (older logs) the instance column goes by its usual names.
    let instance = cols
        .iter()
        .position(|c| matches!(c.name.as_str(), "I" | "Instance" | "Inst"));
    let special = special_for(name);
    let wanted =
        special != Special::None || mapping::has_bindings_for_message(Format::DataFlash, name);
    let f = MsgFormat {
        name: name.to_string(),
        len: computed.unwrap_or(declared),
        columns: if known { cols } else { Vec::new() },
        opaque: !known,
        time,
        instance,
        special,
        plans: Vec::new(),
        wanted,
        written: false,
        disputed: None,
    };
    (f, computed)
}

impl<R: Read + Send> Source for DataFlashReader<R> {
    fn next_event(&mut self) -> Option<Event> {
        if let Err(e) = self.next_inner() {
            self.finished = true;
            let ev = self.problem(self.win.offset, format!("read error: {e}"));
            self.pending.push_back(ev);
        }
        self.pending.pop_front()
    }

    fn describe(&self) -> String {
        self.origin.clone()
    }

    fn stats(&self) -> SourceStats {
        SourceStats {
            bytes: self.win.bytes_read,
            ..self.stats.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(ty: u8, name: &str, format: &str, cols: &str) -> Vec<u8> {
        let (_, len) = build_format(name, 0, format, cols);
        let mut r = vec![HEAD1, HEAD2, FMT_TYPE, ty, len.expect("known format") as u8];
        for (text, n) in [(name, 4), (format, 16), (cols, 64)] {
            let mut f = text.as_bytes().to_vec();
            f.resize(n, 0);
            r.extend(f);
        }
        r
    }

    fn rec(ty: u8, t_us: u64, rest: &[u8]) -> Vec<u8> {
        let mut r = vec![HEAD1, HEAD2, ty];
        r.extend(t_us.to_le_bytes());
        r.extend(rest);
        r
    }

    fn cmd(ty: u8, t_us: u64, total: u16, num: u16) -> Vec<u8> {
        let mut rest = Vec::new();
        rest.extend(total.to_le_bytes());
        rest.extend(num.to_le_bytes());
        rest.extend(16u16.to_le_bytes());
        rest.extend([0u8; 16 + 8 + 4 + 1]);
        rec(ty, t_us, &rest)
    }

    fn samples(log: Vec<u8>) -> Vec<(f64, Sample)> {
        let mut r = DataFlashReader::new("synthetic".into(), io::Cursor::new(log));
        let mut out = Vec::new();
        while let Some(ev) = r.next_event() {
            match ev {
                Event::Samples { t, samples, .. } => {
                    out.extend(samples.into_iter().map(|s| (t, s)));
                }
                // These logs are written without FMTU, as old firmware wrote them.
                Event::Problem(p) if p.what == NO_UNITS => {}
                Event::Problem(p) => panic!("{p}"),
                _ => {}
            }
        }
        out
    }

    /// The problems reading `log` gives, as (byte, text).
    fn problems(log: Vec<u8>) -> Vec<(Location, String)> {
        let mut r = DataFlashReader::new("synthetic".into(), io::Cursor::new(log));
        let mut out = Vec::new();
        while let Some(ev) = r.next_event() {
            if let Event::Problem(p) = ev {
                out.push((p.at, p.what));
            }
        }
        out
    }

    #[test]
    fn a_log_that_declares_no_units_is_told_so_once_at_its_first_flight_data() {
        let mut log = fmt(7, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds");
        log.extend(fmt(6, "CTUN", "Qff", "TimeUS,ThO,CRt"));
        log.extend(fmt(1, "MSG", "QZ", "TimeUS,Message"));
        let head = log.clone();
        let ctun = |t_us: u64| {
            let mut rest = 0.5f32.to_le_bytes().to_vec();
            rest.extend(1.0f32.to_le_bytes());
            rec(6, t_us, &rest)
        };
        let mut unitless = head.clone();
        let first = unitless.len() as u64;
        unitless.extend(ctun(1_000_000));
        unitless.extend(ctun(2_000_000));
        assert_eq!(
            problems(unitless),
            [(Location::Byte(first), NO_UNITS.to_string())]
        );
        // With the FMTU of CTUN before its records: nothing to say.
        let mut declared = head;
        let mut fmtu = vec![6u8];
        fmtu.extend(b"-%n".iter().copied().chain([0; 13]));
        fmtu.extend(b"-00".iter().copied().chain([0; 13]));
        declared.extend(rec(7, 500_000, &fmtu));
        declared.extend(ctun(1_000_000));
        assert_eq!(problems(declared), []);
    }

    /// A record of older firmware, stamped in milliseconds (`TimeMS`, u32).
    fn rec_ms(ty: u8, t_ms: u32, rest: &[u8]) -> Vec<u8> {
        let mut r = vec![HEAD1, HEAD2, ty];
        r.extend(t_ms.to_le_bytes());
        r.extend(rest);
        r
    }

    fn i16s(values: &[i16]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    fn f32s(values: &[f32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// The values each field got, in order.
    fn values(s: &[(f64, Sample)], field: Field) -> Vec<f64> {
        s.iter()
            .filter_map(|(_, x)| match x {
                Sample::Value(f, v) if *f == field => Some(*v),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn an_arducopter_3_3_log_is_read_in_the_names_and_scales_it_was_written_in() {
        // Layouts as ArduCopter 3.3 wrote them (erlerobot/logs, "ArduCopter V3.3-dev"):
        // no FMTU, TimeMS, a second IMU as IMU2, the outputs as Ch1…, CTUN's throttle
        // out of 1000 and climb in cm/s, CURR in centivolts and centiamps.
        let mut log = Vec::new();
        log.extend(fmt(
            1,
            "RCOU",
            "Ihhhhhhhhhhhh",
            "TimeMS,Ch1,Ch2,Ch3,Ch4,Ch5,Ch6,Ch7,Ch8,Ch9,Ch10,Ch11,Ch12",
        ));
        log.extend(fmt(
            2,
            "CTUN",
            "Ihhhffecchh",
            "TimeMS,ThrIn,AngBst,ThrOut,DAlt,Alt,BarAlt,DSAlt,SAlt,DCRt,CRt",
        ));
        log.extend(fmt(
            3,
            "CURR",
            "IhIhhhf",
            "TimeMS,ThrOut,ThrInt,Volt,Curr,Vcc,CurrTot",
        ));
        log.extend(fmt(
            4,
            "IMU2",
            "Iffffff",
            "TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ",
        ));
        log.extend(fmt(
            5,
            "GPS",
            "BIhBcLLeeEefI",
            "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T",
        ));
        log.extend(fmt(
            6,
            "EKF4",
            "IcccccccbbBB",
            "TimeMS,SV,SP,SH,SMX,SMY,SMZ,SVT,OFN,EFE,FS,DS",
        ));
        log.extend(fmt(
            7,
            "VIBE",
            "QfffIII",
            "TimeUS,VibeX,VibeY,VibeZ,Clip0,Clip1,Clip2",
        ));
        let outputs = [1500, 1510, 1490, 1505, 0, 0, 0, 0, 0, 0, 0, 0];
        log.extend(rec_ms(1, 1000, &i16s(&outputs)));
        let mut ctun = i16s(&[500, 0, 520]);
        ctun.extend(f32s(&[10.0, 9.5]));
        ctun.extend(950i32.to_le_bytes());
        ctun.extend(i16s(&[0, 0, 40, 150]));
        log.extend(rec_ms(2, 1000, &ctun));
        let mut curr = i16s(&[520]);
        curr.extend(0u32.to_le_bytes());
        curr.extend(i16s(&[1254, 1830, 500]));
        curr.extend(f32s(&[300.0]));
        log.extend(rec_ms(3, 1000, &curr));
        log.extend(rec_ms(4, 1000, &f32s(&[0.0, 0.0, 0.1, 0.2, 0.3, -9.8])));
        // GPS's time is its second column: the record is built whole.
        let mut gps = vec![HEAD1, HEAD2, 5, 3];
        // TimeMS is the receiver's time of the GPS week (38.7 h in); T the boot time.
        gps.extend(139_473_200u32.to_le_bytes());
        gps.extend(1800i16.to_le_bytes());
        gps.push(11);
        gps.extend(i16s(&[85]));
        gps.extend(473_977_000i32.to_le_bytes());
        gps.extend(85_455_000i32.to_le_bytes());
        gps.extend(950i32.to_le_bytes());
        gps.extend(45_000i32.to_le_bytes());
        gps.extend(420u32.to_le_bytes());
        gps.extend(9000i32.to_le_bytes());
        gps.extend(f32s(&[0.1]));
        gps.extend(1000u32.to_le_bytes());
        log.extend(gps);
        let mut ekf4 = i16s(&[35, 12, 80, 10, 10, 10, 0]);
        ekf4.extend([0, 0, 0, 0]);
        log.extend(rec_ms(6, 1000, &ekf4));
        let mut vibe = f32s(&[4.0, 5.0, 12.0]);
        vibe.extend([2u32, 7, 9].iter().flat_map(|v| v.to_le_bytes()));
        log.extend(rec(7, 1_000_000, &vibe));
        let s = samples(log);
        assert_eq!(values(&s, Field::Servo1), [1500.0]);
        assert_eq!(values(&s, Field::Servo4), [1505.0]);
        let close = |got: Vec<f64>, want: f64| {
            assert!(
                got.len() == 1 && (got[0] - want).abs() < 1e-6,
                "{got:?} against {want}"
            );
        };
        close(values(&s, Field::Throttle), 52.0);
        close(values(&s, Field::Climb), 1.5);
        close(values(&s, Field::RelativeAlt), 9.5);
        close(values(&s, Field::BatteryVoltage), 12.54);
        close(values(&s, Field::BatteryCurrent), 18.3);
        close(values(&s, Field::Accel1Z), -9.8);
        close(values(&s, Field::SatellitesVisible), 11.0);
        assert!(
            s.iter()
                .any(|(t, x)| *t == 1.0 && matches!(x, Sample::Value(Field::SatellitesVisible, _))),
            "the GPS record is stamped with its boot time"
        );
        close(values(&s, Field::GpsEph), 0.85);
        close(values(&s, Field::Groundspeed), 4.2);
        close(values(&s, Field::EkfVelVariance), 0.35);
        close(values(&s, Field::EkfPosVertVariance), 0.8);
        close(values(&s, Field::VibrationZ), 12.0);
        close(values(&s, Field::Clipping0), 2.0);
        close(values(&s, Field::Clipping1), 7.0);
        close(values(&s, Field::Clipping2), 9.0);
        assert!(
            values(&s, Field::Accel0Z).is_empty(),
            "IMU2 is the second IMU"
        );
    }

    #[test]
    fn untimed_records_before_the_first_timed_one_are_given_with_it() {
        // ArduCopter 3.3 writes EV and MODE without a time column; a log that starts
        // with them (armed as the log began) has no row at boot for them.
        let mut log = Vec::new();
        log.extend(fmt(1, "EV", "B", "Id"));
        log.extend(fmt(2, "MODE", "Mh", "Mode,ThrCrs"));
        log.extend(fmt(3, "CTUN", "Iff", "TimeMS,DAlt,Alt"));
        log.extend([HEAD1, HEAD2, 2, 2, 0, 1]);
        log.extend([HEAD1, HEAD2, 1, 10]);
        log.extend(rec_ms(3, 14_600, &f32s(&[0.0, 0.0])));
        let s = samples(log);
        assert!(!s.is_empty());
        assert!(
            s.iter().all(|(t, _)| *t == 14.6),
            "every sample at the first timed record: {s:?}"
        );
        assert!(s.iter().any(|(_, x)| matches!(x, Sample::Armed(true, _))));
        assert!(
            s.iter()
                .any(|(_, x)| matches!(x, Sample::Mode(m) if m == "ALT_HOLD"))
        );
    }

    #[test]
    fn the_estimator_the_autopilot_flies_on_fills_the_row() {
        // EKF2 and EKF3 both running (ArduCopter 3.6–4.x with both enabled): their test
        // ratios interleaved would be neither's.
        let head = || {
            let mut log = Vec::new();
            log.extend(fmt(1, "PARM", "QNf", "TimeUS,Name,Value"));
            log.extend(fmt(2, "NKF4", "Qccc", "TimeUS,SV,SP,SH"));
            log.extend(fmt(3, "XKF4", "Qccc", "TimeUS,SV,SP,SH"));
            log
        };
        let ratios = |log: &mut Vec<u8>| {
            log.extend(rec(2, 1_000_000, &i16s(&[20, 0, 0])));
            log.extend(rec(3, 1_000_000, &i16s(&[60, 0, 0])));
            log.extend(rec(2, 1_200_000, &i16s(&[21, 0, 0])));
            log.extend(rec(3, 1_200_000, &i16s(&[61, 0, 0])));
        };
        let param = |value: f32| {
            let mut name = b"AHRS_EKF_TYPE".to_vec();
            name.resize(16, 0);
            name.extend(value.to_le_bytes());
            rec(1, 500_000, &name)
        };
        for (ekf_type, want) in [
            (Some(2.0), [0.2, 0.21]),
            (Some(3.0), [0.6, 0.61]),
            (None, [0.2, 0.21]),
        ] {
            let mut log = head();
            if let Some(t) = ekf_type {
                log.extend(param(t));
            }
            ratios(&mut log);
            let got = values(&samples(log), Field::EkfVelVariance);
            assert_eq!(got.len(), 2, "AHRS_EKF_TYPE {ekf_type:?}: {got:?}");
            for (g, w) in got.iter().zip(want) {
                assert!(
                    (g - w).abs() < 1e-9,
                    "AHRS_EKF_TYPE {ekf_type:?}: {got:?}, want {want:?}"
                );
            }
        }
    }

    #[test]
    fn a_record_right_after_the_fmt_of_its_type_is_read_as_aligned() {
        let mut log = fmt(1, "CTUN", "Qff", "TimeUS,DAlt,Alt");
        log.extend(rec(1, 1_000_000, &f32s(&[10.0, 9.0])));
        log.extend(fmt(2, "MSG", "QZ", "TimeUS,Message"));
        log.extend(rec(2, 1_100_000, &[b'h'; 64]));
        log.extend(rec(1, 1_200_000, &f32s(&[10.0, 9.5])));
        assert_eq!(values(&samples(log), Field::RelativeAlt), [9.0, 9.5]);
    }

    #[test]
    fn records_are_as_far_apart_as_the_next_header_when_their_fmt_disagrees_with_itself() {
        let ctun_fmt = |declared: u8| {
            let mut f = fmt(1, "CTUN", "Qff", "TimeUS,DAlt,Alt");
            f[4] = declared;
            f
        };
        let log_of = |declared: u8, records: &[Vec<u8>]| {
            let mut log = fmt(2, "MSG", "QZ", "TimeUS,Message");
            let fmt_at = log.len() as u64;
            log.extend(ctun_fmt(declared));
            let first_at = log.len() as u64;
            for r in records {
                log.extend(r);
            }
            (log, fmt_at, first_at)
        };
        let altitudes = |log: Vec<u8>| {
            let mut r = DataFlashReader::new("synthetic".into(), io::Cursor::new(log));
            let mut out = Vec::new();
            while let Some(ev) = r.next_event() {
                if let Event::Samples { samples, .. } = ev {
                    out.extend(samples.into_iter().filter_map(|s| match s {
                        Sample::Value(Field::RelativeAlt, v) => Some(v),
                        _ => None,
                    }));
                }
            }
            out
        };
        let said = |log: Vec<u8>| -> Vec<(Location, String)> {
            problems(log)
                .into_iter()
                .filter(|(_, w)| w != NO_UNITS)
                .collect()
        };
        let every_altitude_and_one_problem_at = |log: Vec<u8>, fmt_at: u64| {
            assert_eq!(altitudes(log.clone()), [9.0, 9.5]);
            let told = said(log);
            assert_eq!(told.len(), 1, "{told:?}");
            assert_eq!(told[0].0, Location::Byte(fmt_at));
            told[0].1.clone()
        };
        // ArduCopter 3.4 describes BAR3, which it writes as the longer BARO record, without
        // BARO's last column: the records carry 4 bytes the format does not name.
        let longer = |t_us: u64, alt: f32| {
            let mut r = rec(1, t_us, &f32s(&[10.0, alt]));
            r.extend([0; 4]);
            r
        };
        let (log, fmt_at, first_at) = log_of(23, &[longer(1_000_000, 9.0), longer(1_200_000, 9.5)]);
        let told = every_altitude_and_one_problem_at(log, fmt_at);
        assert!(
            told.contains("declares 23 bytes")
                && told.contains("needs 19")
                && told.contains(&format!("23 bytes apart (the first at byte {first_at})")),
            "{told}"
        );
        // A length byte that lies: the records are laid out as the format says.
        let plain = |t_us: u64, alt: f32| rec(1, t_us, &f32s(&[10.0, alt]));
        let (log, fmt_at, _) = log_of(23, &[plain(1_000_000, 9.0), plain(1_200_000, 9.5)]);
        let told = every_altitude_and_one_problem_at(log, fmt_at);
        assert!(told.contains("as the format lays them out"), "{told}");
        // Records shorter than their format: the columns past their end are not read.
        let shorter = |t_us: u64| rec(1, t_us, &f32s(&[10.0]));
        let (log, _, _) = log_of(15, &[shorter(1_000_000), shorter(1_200_000)]);
        assert!(altitudes(log.clone()).is_empty());
        let told = said(log);
        assert!(told[0].1.contains("do not fit (Alt)"), "{told:?}");
        // A length byte of 0 would put the next header at the record's own, and a
        // reader that believed it would step nowhere: the format's length, and the junk
        // byte after the first record skipped.
        let mut first = plain(1_000_000, 9.0);
        first.push(0);
        let (log, _, _) = log_of(0, &[first, plain(1_200_000, 9.5)]);
        assert_eq!(altitudes(log), [9.0, 9.5]);
        // A type declared and never written: nothing to say.
        let (log, _, _) = log_of(23, &[]);
        assert_eq!(said(log), []);
    }

    #[test]
    fn ctun_gives_the_altitude_only_where_the_log_writes_no_pos() {
        let mut log = Vec::new();
        log.extend(fmt(1, "CTUN", "Qff", "TimeUS,DAlt,Alt"));
        log.extend(fmt(2, "POS", "Qf", "TimeUS,RelHomeAlt"));
        log.extend(rec(1, 1_000_000, &f32s(&[10.0, 9.0])));
        log.extend(rec(2, 1_000_000, &f32s(&[8.5])));
        log.extend(rec(1, 1_200_000, &f32s(&[10.0, 9.1])));
        // CTUN's altitude until the log's first POS record, POS's from then on.
        assert_eq!(values(&samples(log), Field::RelativeAlt), [9.0, 8.5]);
        let mut old = Vec::new();
        old.extend(fmt(1, "CTUN", "Qff", "TimeUS,DAlt,Alt"));
        old.extend(fmt(3, "MSG", "QZ", "TimeUS,Message"));
        old.extend(rec(1, 1_000_000, &f32s(&[10.0, 9.0])));
        assert_eq!(values(&samples(old), Field::RelativeAlt), [9.0]);
        // POS declared (ArduCopter 3.4 wrote every FMT at the start) but never written.
        let mut unwritten = Vec::new();
        unwritten.extend(fmt(1, "CTUN", "Qff", "TimeUS,DAlt,Alt"));
        unwritten.extend(fmt(2, "POS", "Qf", "TimeUS,RelHomeAlt"));
        unwritten.extend(rec(1, 1_000_000, &f32s(&[10.0, 9.0])));
        unwritten.extend(rec(1, 1_200_000, &f32s(&[10.0, 9.5])));
        assert_eq!(values(&samples(unwritten), Field::RelativeAlt), [9.0, 9.5]);
        // A log that declares its units (FMTU) declares what it writes: POS from the start.
        let mut declared = Vec::new();
        declared.extend(fmt(7, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds"));
        declared.extend(fmt(1, "CTUN", "Qff", "TimeUS,DAlt,Alt"));
        declared.extend(fmt(2, "POS", "Qf", "TimeUS,RelHomeAlt"));
        let mut fmtu = vec![1u8];
        fmtu.extend(b"smm".iter().copied().chain([0; 13]));
        fmtu.extend(b"F00".iter().copied().chain([0; 13]));
        declared.extend(rec(7, 500_000, &fmtu));
        declared.extend(rec(1, 1_000_000, &f32s(&[10.0, 9.0])));
        declared.extend(rec(2, 1_000_000, &f32s(&[8.5])));
        assert_eq!(values(&samples(declared), Field::RelativeAlt), [8.5]);
    }

    #[test]
    fn the_first_imus_gyro_gives_the_body_rates_only_where_the_log_writes_no_rate() {
        let imu = |log: &mut Vec<u8>| {
            log.extend(fmt(1, "IMU", "Qfff", "TimeUS,GyrX,GyrY,GyrZ"));
            log.extend(fmt(3, "MSG", "QZ", "TimeUS,Message"));
        };
        let mut old = Vec::new();
        imu(&mut old);
        old.extend(rec(1, 1_000_000, &f32s(&[0.25, -0.5, 0.125])));
        let s = samples(old);
        assert_eq!(values(&s, Field::RollSpeed), [0.25]);
        assert_eq!(values(&s, Field::YawSpeed), [0.125]);
        assert_eq!(values(&s, Field::Gyro0X), [0.25]);
        let mut new = Vec::new();
        imu(&mut new);
        new.extend(fmt(2, "RATE", "Qfff", "TimeUS,R,P,Y"));
        new.extend(rec(1, 1_000_000, &f32s(&[0.25, -0.5, 0.125])));
        new.extend(rec(2, 1_000_000, &f32s(&[10.0, 0.0, 0.0])));
        new.extend(rec(1, 1_200_000, &f32s(&[0.25, -0.5, 0.125])));
        let s = samples(new);
        assert_eq!(
            values(&s, Field::RollSpeed),
            [0.25, 10f64.to_radians()],
            "the gyro's until the log's first RATE record, RATE's from then on"
        );
        assert_eq!(
            values(&s, Field::Gyro0X),
            [0.25, 0.25],
            "the IMU's own field stays"
        );
    }

    #[test]
    fn events_errors_modes_and_old_style_mission_progress() {
        let mut log = Vec::new();
        log.extend(fmt(1, "MSG", "QZ", "TimeUS,Message"));
        log.extend(fmt(2, "MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn"));
        log.extend(fmt(3, "ERR", "QBB", "TimeUS,Subsys,ECode"));
        log.extend(fmt(4, "EV", "QB", "TimeUS,Id"));
        log.extend(fmt(
            5,
            "CMD",
            "QHHHffffLLfB",
            "TimeUS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt,Frame",
        ));
        let mut banner = b"ArduSub V4.1.0 (f2af3c7e)".to_vec();
        banner.resize(64, 0);
        log.extend(rec(1, 1_000_000, &banner));
        log.extend(rec(2, 1_000_000, &[19, 19, 1]));
        log.extend(rec(3, 2_000_000, &[12, 1]));
        log.extend(rec(4, 2_000_000, &[10]));
        log.extend(rec(4, 2_100_000, &[10]));
        // The whole mission at once (0, 1, 2 at one time), then items 1 and 2 starting.
        for n in 0..3 {
            log.extend(cmd(5, 3_000_000, 3, n));
        }
        log.extend(cmd(5, 5_000_000, 3, 1));
        log.extend(cmd(5, 8_000_000, 3, 2));
        log.extend(rec(3, 9_000_000, &[12, 0]));
        let s = samples(log);
        let modes: Vec<_> = s
            .iter()
            .filter_map(|(_, x)| {
                if let Sample::Mode(m) = x {
                    Some(m.as_str())
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(
            modes,
            ["MANUAL"],
            "ModeNum 19 is ArduSub's MANUAL once the banner said ArduSub"
        );
        let texts: Vec<_> = s
            .iter()
            .filter_map(|(_, x)| {
                if let Sample::Text { severity, text } = x {
                    Some((*severity, text.as_str()))
                } else {
                    None
                }
            })
            .collect();
        assert!(texts.contains(&(3, "ERR: CRASH_CHECK: crash")), "{texts:?}");
        assert!(
            texts.contains(&(6, "ERR: CRASH_CHECK: resolved")),
            "{texts:?}"
        );
        assert_eq!(
            texts.iter().filter(|t| t.1 == "EV: ARMED").count(),
            1,
            "a repeated event is one text"
        );
        assert_eq!(
            s.iter()
                .filter(|(_, x)| matches!(x, Sample::Armed(true, _)))
                .count(),
            1,
            "an event that repeats the armed state is not new evidence"
        );
        let seq: Vec<_> = s
            .iter()
            .filter_map(|(t, x)| {
                if let Sample::Value(Field::MissionSeq, v) = x {
                    Some((*t, *v))
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(
            seq,
            [(5.0, 1.0), (8.0, 2.0)],
            "the mission dump is not progress"
        );
        assert!(
            s.iter()
                .all(|(_, x)| !matches!(x, Sample::Value(Field::MissionTotal, v) if *v != 2.0))
        );
    }

    #[test]
    fn half_floats_decode() {
        assert_eq!(half_to_f64(0x3c00), 1.0);
        assert_eq!(half_to_f64(0xc000), -2.0);
        assert!(half_to_f64(0x7e00).is_nan());
    }

    #[test]
    fn subsystems_are_named_from_one() {
        assert_eq!(subsystem_name(1), Some("MAIN"));
        assert_eq!(subsystem_name(12), Some("CRASH_CHECK"));
        assert_eq!(error_meaning(11, 2), (3, "glitch".into()));
        assert_eq!(error_meaning(16, 2), (3, "bad variance".into()));
        assert_eq!(error_meaning(7, 1), (3, "failsafe on".into()));
        assert_eq!(error_meaning(7, 0), (6, "resolved".into()));
        // Numbers, not codes: mode 0 is STABILIZE, core 0 the first EKF core.
        assert_eq!(error_meaning(10, 0), (3, "could not enter mode 0".into()));
        assert_eq!(error_meaning(24, 0), (5, "core 0 now primary".into()));
        assert_eq!(error_meaning(3, 4), (3, "unhealthy".into()));
        assert_eq!(error_meaning(200, 9), (3, "error code 9".into()));
        assert_eq!(subsystem_name(0), None);
    }

    #[test]
    fn banner_tells_the_vehicle() {
        assert_eq!(
            vehicle_from_banner("ArduSub V4.1.0 (f2af3c7e)"),
            Some(MavType::MAV_TYPE_SUBMARINE)
        );
        assert_eq!(
            vehicle_from_banner("ArduCopter V4.7.0-dev"),
            Some(MavType::MAV_TYPE_QUADROTOR)
        );
        assert_eq!(vehicle_from_banner("Frame: QUAD"), None);
    }
}
