//! The canonical row: the contract between every stage of radd.

use serde::{Deserialize, Serialize};

use super::field::{FIELDS, Field};
use crate::vehicle::ArmedBy;

/// A row without a reading of a field carries the field's value from a row that began
/// less than this long before it: a stream slower than the row rate (SYS_STATUS at 2 Hz
/// under 5 Hz rows) then reads as the state it last reported, as a one-second row would
/// have averaged it, instead of flickering between a value and nothing. At 1 row/s no
/// earlier row is that close, so nothing is carried.
pub const HOLD_S: f64 = 1.0;

/// A row between the ground and the air. ArduCopter's land detector waits about a second
/// before it says landed (and its take-off check lags the motors), so for a second or two
/// the phase says flying over a vehicle on the ground, or on the ground under motors that
/// are lifting it. Such a row is like neither phase's rows, and what was learnt per phase
/// (mined ranges, the ensemble) does not judge it; the rules that hold in every phase do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroundTransition {
    /// Low and with the motors at idle while the autopilot still says flying.
    TouchingDown,
    /// Armed on the ground with the motors above idle: spooling up to take off.
    LiftingOff,
}

impl GroundTransition {
    pub fn describe(self) -> &'static str {
        match self {
            GroundTransition::TouchingDown => {
                "touching down: on the ground before the autopilot's land detector says so"
            }
            GroundTransition::LiftingOff => {
                "lifting off: the motors above idle before the vehicle leaves the ground"
            }
        }
    }
}

/// Mission phase, derived online by [`crate::phase::PhaseTracker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Phase {
    #[serde(rename = "INITIALISATION")]
    Initialisation,
    #[serde(rename = "TAKEOFF")]
    Takeoff,
    #[serde(rename = "ON MISSION")]
    OnMission,
    #[serde(rename = "RETURN TO ORIGIN")]
    ReturnToOrigin,
    #[serde(rename = "LANDING")]
    Landing,
    /// Flying, but not an autonomous mission: GUIDED targets, LOITER, stick modes.
    #[serde(rename = "MANUAL")]
    Manual,
}

impl Phase {
    pub const ALL: [Phase; 6] = [
        Phase::Initialisation,
        Phase::Takeoff,
        Phase::OnMission,
        Phase::ReturnToOrigin,
        Phase::Landing,
        Phase::Manual,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Phase::Initialisation => "INITIALISATION",
            Phase::Takeoff => "TAKEOFF",
            Phase::OnMission => "ON MISSION",
            Phase::ReturnToOrigin => "RETURN TO ORIGIN",
            Phase::Landing => "LANDING",
            Phase::Manual => "MANUAL",
        }
    }

    /// Parses a phase name, accepting the paper's older `STABILISE` label and
    /// underscores or hyphens for spaces.
    pub fn from_name(s: &str) -> Option<Phase> {
        let norm: String = s
            .trim()
            .chars()
            .map(|c| {
                if c == '_' || c == '-' {
                    ' '
                } else {
                    c.to_ascii_uppercase()
                }
            })
            .collect();
        match norm.as_str() {
            "INITIALISATION" | "INITIALIZATION" | "STABILISE" | "STABILIZE" => {
                Some(Phase::Initialisation)
            }
            "TAKEOFF" => Some(Phase::Takeoff),
            "ON MISSION" => Some(Phase::OnMission),
            "RETURN TO ORIGIN" => Some(Phase::ReturnToOrigin),
            "LANDING" => Some(Phase::Landing),
            "MANUAL" | "UNKNOWN" => Some(Phase::Manual),
            _ => None,
        }
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A text message from the vehicle (STATUSTEXT, DataFlash MSG/EV/ERR), already stripped
/// of control characters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextEvent {
    /// Vehicle time, seconds.
    pub t: f64,
    /// MAVLink severity 0 (emergency) … 7 (debug).
    pub severity: u8,
    pub text: String,
}

/// A request and the time its response took (or has been waiting, when none came).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// What was asked, e.g. `COMMAND_LONG:MAV_CMD_NAV_TAKEOFF` or `SET_MODE:RTL`.
    pub request: String,
    /// What answers it, e.g. `COMMAND_ACK` or `HEARTBEAT`.
    pub response: String,
    pub seconds: f64,
    /// False while the request is still waiting: `seconds` is then its age.
    pub answered: bool,
}

/// The longest silence of one message type that ended in, or is still open at the end
/// of, this row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MessageGap {
    pub message: String,
    pub seconds: f64,
}

/// One fixed-rate row of telemetry.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Start of the row's bucket on the vehicle's clock (seconds since boot, kept
    /// increasing across reboots).
    pub t: f64,
    /// Receiver's clock (Unix seconds) when the row's last message arrived.
    pub recv_t: f64,
    /// Which boot of the vehicle the row is in: 0 for the first one the stream shows,
    /// one more at each reboot. A change between two rows is the reboot signal.
    pub boot: u32,
    /// Seconds since that boot on the vehicle's own clock (what the autopilot itself
    /// shows); NaN when the row was placed by the receiver's clock (no vehicle clock in
    /// the stream, or a frozen one).
    pub boot_t: f64,
    /// Numeric fields, indexed by [`Field::index`]; NaN where the source had no sample.
    pub values: Box<[f64; Field::COUNT]>,
    /// Flight mode name of the autopilot's own HEARTBEAT (last in the bucket).
    pub mode: Option<String>,
    pub armed: Option<bool>,
    /// How the armed state was known (the last evidence that set it).
    pub armed_by: Option<ArmedBy>,
    pub phase: Phase,
    /// The input already said the phase (the paper's CSV `PHASE` column): the tracker
    /// keeps it instead of deriving one.
    pub phase_given: bool,
    /// STATUSTEXT and similar messages that arrived in this bucket.
    pub events: Vec<TextEvent>,
    pub latencies: Vec<Latency>,
    pub gaps: Vec<MessageGap>,
    /// True when the link dropped (or data was lost) between the previous row and this one.
    pub gap_before: bool,
    /// Between the ground and the air, where the phase the autopilot's land detector
    /// gives is not yet what the vehicle does (set by [`crate::landed::LandedTracker`]).
    pub transition: Option<GroundTransition>,
    /// The fields whose value is carried from an earlier row ([`HOLD_S`]), not sampled
    /// in this one.
    pub held: HeldFields,
}

/// A set of fields, one bit each: those a row carries from an earlier row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HeldFields([u64; Field::COUNT.div_ceil(64)]);

impl HeldFields {
    pub fn insert(&mut self, i: usize) {
        if let Some(w) = self.0.get_mut(i / 64) {
            *w |= 1 << (i % 64);
        }
    }

    pub fn contains(&self, i: usize) -> bool {
        self.0.get(i / 64).is_some_and(|w| w & (1 << (i % 64)) != 0)
    }

    /// The fields in both sets.
    #[must_use]
    pub fn intersection(self, other: HeldFields) -> HeldFields {
        let mut out = self;
        for (w, o) in out.0.iter_mut().zip(other.0) {
            *w &= o;
        }
        out
    }

    /// Every field.
    #[must_use]
    pub fn all() -> HeldFields {
        HeldFields([u64::MAX; Field::COUNT.div_ceil(64)])
    }
}

impl Row {
    pub fn empty(t: f64) -> Row {
        Row {
            t,
            recv_t: f64::NAN,
            boot: 0,
            boot_t: f64::NAN,
            values: Box::new([f64::NAN; Field::COUNT]),
            mode: None,
            armed: None,
            armed_by: None,
            phase: Phase::Initialisation,
            phase_given: false,
            events: Vec::new(),
            latencies: Vec::new(),
            gaps: Vec::new(),
            gap_before: false,
            transition: None,
            held: HeldFields::default(),
        }
    }

    /// The value of a field, `None` when missing (NaN).
    pub fn get(&self, field: Field) -> Option<f64> {
        let v = self.values[field.index()];
        (!v.is_nan()).then_some(v)
    }

    pub fn set(&mut self, field: Field, value: f64) {
        self.values[field.index()] = value;
    }

    /// Whether the vehicle is flying: armed and not on the ground. The one test every
    /// rule guard and the phase tracker use; `landed` is filled by the stream
    /// ([`crate::landed::LandedTracker`]) from the best evidence there is.
    pub fn airborne(&self) -> bool {
        self.armed == Some(true) && self.get(Field::Landed) == Some(0.0)
    }

    /// Fields that have a value, in table order.
    pub fn present(&self) -> impl Iterator<Item = (Field, f64)> + '_ {
        FIELDS
            .iter()
            .filter_map(|info| self.get(info.field).map(|v| (info.field, v)))
    }
}
