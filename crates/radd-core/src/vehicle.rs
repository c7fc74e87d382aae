//! Who the vehicle is — its kind, frame, motors, firmware and battery — learnt from what
//! the log or link carries, with where each fact came from; and how the armed state was
//! known ([`ArmedBy`]).
//!
//! Facts arrive in any order and from several places (a HEARTBEAT's type, the firmware
//! banner, the frame text, parameters, the resting battery voltage); [`IdentityTracker`]
//! keeps the best one of each and says when the identity changed. Everything a vehicle
//! says is untrusted: strings are sanitised before they are stored.

use std::collections::BTreeMap;

use mavlink::dialects::ardupilotmega::{self as apm, MavType};
use num_traits::{FromPrimitive, ToPrimitive};
use serde::{Deserialize, Serialize};

/// What kind of vehicle: which rules and models can apply to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleKind {
    Multirotor,
    Helicopter,
    /// Fixed wing, including VTOL planes (ArduPlane's QuadPlanes).
    Plane,
    Rover,
    Boat,
    Submarine,
    /// A vehicle of a type radd has no rules for (airship, balloon, rocket…).
    Other,
    /// Nothing has said yet (a CSV, or no HEARTBEAT/banner so far).
    #[default]
    Unknown,
}

impl VehicleKind {
    pub const ALL: [VehicleKind; 8] = [
        VehicleKind::Multirotor,
        VehicleKind::Helicopter,
        VehicleKind::Plane,
        VehicleKind::Rover,
        VehicleKind::Boat,
        VehicleKind::Submarine,
        VehicleKind::Other,
        VehicleKind::Unknown,
    ];

    /// Whether the vehicle leaves the ground: a submarine, boat or rover is under way
    /// while armed, and has no take-off or touch-down. A kind not yet known is taken to
    /// fly (radd's vehicles are mostly multirotors).
    pub fn flies(self) -> bool {
        !matches!(
            self,
            VehicleKind::Submarine | VehicleKind::Boat | VehicleKind::Rover
        )
    }

    /// The kind [`VehicleKind::name`] names.
    pub fn from_name(name: &str) -> Option<VehicleKind> {
        VehicleKind::ALL.into_iter().find(|k| k.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            VehicleKind::Multirotor => "multirotor",
            VehicleKind::Helicopter => "helicopter",
            VehicleKind::Plane => "plane",
            VehicleKind::Rover => "rover",
            VehicleKind::Boat => "boat",
            VehicleKind::Submarine => "submarine",
            VehicleKind::Other => "other",
            VehicleKind::Unknown => "unknown",
        }
    }

    /// The kind of a MAVLink `MAV_TYPE`; `None` for types that are not vehicles (a ground
    /// station, a companion computer, a gimbal, a camera…), which never speak for one.
    pub fn of_mav_type(t: MavType) -> Option<VehicleKind> {
        use MavType as T;
        Some(match t {
            T::MAV_TYPE_QUADROTOR
            | T::MAV_TYPE_COAXIAL
            | T::MAV_TYPE_HEXAROTOR
            | T::MAV_TYPE_OCTOROTOR
            | T::MAV_TYPE_TRICOPTER
            | T::MAV_TYPE_DODECAROTOR
            | T::MAV_TYPE_DECAROTOR
            | T::MAV_TYPE_GENERIC_MULTIROTOR => VehicleKind::Multirotor,
            T::MAV_TYPE_HELICOPTER => VehicleKind::Helicopter,
            T::MAV_TYPE_FIXED_WING
            | T::MAV_TYPE_VTOL_TAILSITTER_DUOROTOR
            | T::MAV_TYPE_VTOL_TAILSITTER_QUADROTOR
            | T::MAV_TYPE_VTOL_TILTROTOR
            | T::MAV_TYPE_VTOL_FIXEDROTOR
            | T::MAV_TYPE_VTOL_TAILSITTER
            | T::MAV_TYPE_VTOL_TILTWING
            | T::MAV_TYPE_VTOL_RESERVED5
            | T::MAV_TYPE_FLAPPING_WING
            | T::MAV_TYPE_PARAFOIL
            | T::MAV_TYPE_VTOL_GYRODYNE => VehicleKind::Plane,
            T::MAV_TYPE_GROUND_ROVER | T::MAV_TYPE_GROUND_QUADRUPED => VehicleKind::Rover,
            T::MAV_TYPE_SURFACE_BOAT => VehicleKind::Boat,
            T::MAV_TYPE_SUBMARINE => VehicleKind::Submarine,
            T::MAV_TYPE_AIRSHIP
            | T::MAV_TYPE_FREE_BALLOON
            | T::MAV_TYPE_ROCKET
            | T::MAV_TYPE_KITE
            | T::MAV_TYPE_SPACECRAFT_ORBITER => VehicleKind::Other,
            _ => return None,
        })
    }
}

impl std::fmt::Display for VehicleKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Whether a HEARTBEAT comes from an autopilot flying a vehicle: it names an autopilot
/// and a vehicle type. Ground stations, companion computers (MAVROS sends
/// `MAV_TYPE_ONBOARD_CONTROLLER`), gimbals and cameras do not speak for the vehicle.
pub fn is_autopilot_heartbeat(hb: &apm::HEARTBEAT_DATA) -> bool {
    hb.autopilot != apm::MavAutopilot::MAV_AUTOPILOT_INVALID
        && VehicleKind::of_mav_type(hb.mavtype).is_some()
}

/// Autopilot HEARTBEATs a system must send before it is taken as the vehicle: one
/// stray or spoofed frame first in a stream must not pick the vehicle for good.
pub const CONFIRM_HEARTBEATS: u32 = 2;

/// Which system on a link speaks for the vehicle: the one given (`--vehicle-sysid`), else
/// the first to send [`CONFIRM_HEARTBEATS`] autopilot HEARTBEATs. Only that system's
/// autopilot component (the one whose HEARTBEAT names an autopilot) is the vehicle.
#[derive(Debug, Default, Clone)]
pub struct VehicleChoice {
    wanted_sysid: Option<u8>,
    chosen: Option<(u8, u8)>,
    /// (sysid, compid, autopilot heartbeats so far) of systems not yet chosen.
    candidates: Vec<(u8, u8, u32)>,
    /// Systems already reported as not the vehicle.
    reported: Vec<u8>,
}

impl VehicleChoice {
    pub fn new(wanted_sysid: Option<u8>) -> VehicleChoice {
        VehicleChoice {
            wanted_sysid,
            ..VehicleChoice::default()
        }
    }

    /// The vehicle's (sysid, compid), once chosen.
    pub fn chosen(&self) -> Option<(u8, u8)> {
        self.chosen
    }

    /// A HEARTBEAT from `(sysid, compid)`. Returns a sentence when a system that is not
    /// the vehicle claims to be an autopilot (said once per system).
    pub fn heartbeat(&mut self, sysid: u8, compid: u8, hb: &apm::HEARTBEAT_DATA) -> Option<String> {
        if !is_autopilot_heartbeat(hb) {
            return None;
        }
        let kind = format!("{:?}", hb.mavtype);
        let kind = kind.trim_start_matches("MAV_TYPE_");
        if let Some((vs, vc)) = self.chosen {
            if sysid == vs && compid == vc {
                return None;
            }
            return self.report(
                sysid,
                format!(
                    "system {sysid} (component {compid}, {kind}) also sends autopilot heartbeats; radd judges system {vs} and ignores it"
                ),
            );
        }
        if self.wanted_sysid.is_some_and(|w| w != sysid) {
            return self.report(
                sysid,
                format!(
                    "system {sysid} (component {compid}, {kind}) is not the vehicle asked for (--vehicle-sysid); ignored"
                ),
            );
        }
        let n = match self
            .candidates
            .iter_mut()
            .find(|(s, c, _)| (*s, *c) == (sysid, compid))
        {
            Some(c) => {
                c.2 += 1;
                c.2
            }
            None => {
                self.candidates.push((sysid, compid, 1));
                1
            }
        };
        if n >= CONFIRM_HEARTBEATS || self.wanted_sysid == Some(sysid) {
            self.choose(sysid, compid)
        } else {
            None
        }
    }

    /// Chooses the best candidate now (the stream holds no more waiting, or it ended):
    /// the one with the most autopilot heartbeats, the first of them on a tie.
    pub fn decide_now(&mut self) -> Option<String> {
        if self.chosen.is_some() {
            return None;
        }
        let best = self
            .candidates
            .iter()
            .enumerate()
            .max_by_key(|(i, (_, _, n))| (*n, std::cmp::Reverse(*i)))
            .map(|(_, &(s, c, _))| (s, c));
        let (s, c) = best?;
        self.choose(s, c)
    }

    fn choose(&mut self, sysid: u8, compid: u8) -> Option<String> {
        self.chosen = Some((sysid, compid));
        let others: Vec<u8> = self
            .candidates
            .iter()
            .map(|(s, _, _)| *s)
            .filter(|s| *s != sysid)
            .collect();
        self.candidates.clear();
        let mut said = None;
        for s in others {
            if let Some(line) = self.report(
                s,
                format!(
                    "system {s} sent an autopilot heartbeat before system {sysid}; radd judges system {sysid} and ignores {s}"
                ),
            ) {
                said = Some(line);
            }
        }
        said
    }

    fn report(&mut self, sysid: u8, line: String) -> Option<String> {
        if self.reported.contains(&sysid) {
            return None;
        }
        self.reported.push(sysid);
        Some(line)
    }
}

/// Where a fact about the vehicle came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// The autopilot's HEARTBEAT `type`.
    Heartbeat,
    /// The firmware banner text ("ArduCopter V4.7.0-dev (…)", a STATUSTEXT or DataFlash MSG).
    Banner,
    /// The DataFlash VER record.
    VerRecord,
    /// MAVLink AUTOPILOT_VERSION.
    AutopilotVersion,
    /// The "Frame: HEXA/X" text.
    FrameText,
    /// FRAME_CLASS / FRAME_TYPE (or the old FRAME) parameters.
    FrameParams,
    /// SERVOn_FUNCTION parameters naming motors.
    ServoFunctions,
    /// The battery voltage at rest before arming.
    RestingVoltage,
    /// A vehicle profile or a command-line flag said so.
    Given,
}

impl Origin {
    pub fn name(self) -> &'static str {
        match self {
            Origin::Heartbeat => "HEARTBEAT type",
            Origin::Banner => "firmware banner",
            Origin::VerRecord => "VER record",
            Origin::AutopilotVersion => "AUTOPILOT_VERSION",
            Origin::FrameText => "frame text",
            Origin::FrameParams => "FRAME_CLASS/FRAME_TYPE",
            Origin::ServoFunctions => "SERVOn_FUNCTION",
            Origin::RestingVoltage => "resting voltage",
            Origin::Given => "given",
        }
    }

    /// Which origin wins when two say different things (higher is better).
    fn rank(self) -> u8 {
        match self {
            Origin::RestingVoltage => 1,
            Origin::Heartbeat => 2,
            Origin::FrameText | Origin::FrameParams => 3,
            Origin::Banner => 4,
            Origin::AutopilotVersion | Origin::VerRecord | Origin::ServoFunctions => 5,
            Origin::Given => 9,
        }
    }
}

/// Where each of a [`Vehicle`]'s facts came from (`None`: the fact is unknown).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Origins {
    pub kind: Option<Origin>,
    pub mav_type: Option<Origin>,
    pub frame: Option<Origin>,
    pub motors: Option<Origin>,
    pub firmware: Option<Origin>,
    pub cells: Option<Origin>,
}

/// What kind of input the rows come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    /// MAVLink: a tlog or a live link.
    Mavlink,
    DataFlash,
    Csv,
}

/// The parameters kept with the identity (what derived quantities and profiles need), by
/// name; other parameters are not kept.
pub const KEPT_PARAMS: &[&str] = &[
    "ANGLE_MAX",
    "FRAME_CLASS",
    "FRAME_TYPE",
    "LOG_DISARMED",
    "MOT_PWM_MIN",
    "MOT_PWM_MAX",
    "MOT_SPIN_ARM",
    "MOT_SPIN_MIN",
    "MOT_SPIN_MAX",
];

fn is_kept_param(name: &str) -> bool {
    KEPT_PARAMS.contains(&name) || (name.starts_with("SERVO") && name.ends_with("_FUNCTION"))
}

/// The first `major.minor[.patch]` in a version text ("ArduCopter V4.7.0-dev (…)" → 4.7.0).
pub fn parse_version(text: &str) -> Option<(u8, u8, u8)> {
    text.split(|c: char| c.is_whitespace() || c == '-' || c == '(')
        .map(|w| w.trim_start_matches(['V', 'v']))
        .find_map(|w| {
            let mut parts = w.split('.');
            let major = parts.next()?.parse().ok()?;
            let minor = parts.next()?.parse().ok()?;
            let patch = parts.next().map_or(Some(0), |p| p.parse().ok())?;
            Some((major, minor, patch))
        })
}

/// The vehicle a stream is about.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    pub kind: VehicleKind,
    /// MAVLink `MAV_TYPE` number (2 quadrotor, 13 hexarotor — also a Y6 —, 12 submarine…).
    pub mav_type: Option<u8>,
    /// Frame as the firmware names it ("HEXA/X", "VECTORED_6DOF"), sanitised.
    pub frame: Option<String>,
    pub motors: Option<u8>,
    /// Firmware banner or version ("ArduCopter V4.7.0-dev (90700977)", "4.1.1"), sanitised.
    pub firmware: Option<String>,
    /// The firmware's version number, from the banner, VER or AUTOPILOT_VERSION.
    pub version: Option<(u8, u8, u8)>,
    /// Battery cells in series.
    pub cells: Option<u8>,
    /// The parameters of [`KEPT_PARAMS`] and every SERVOn_FUNCTION the log carried.
    pub params: BTreeMap<String, f64>,
    /// What kind of input said all this.
    pub source: Option<SourceKind>,
    /// MAVLink system and component of the autopilot.
    pub sysid: Option<u8>,
    pub compid: Option<u8>,
    pub origins: Origins,
}

impl Vehicle {
    /// The lean limit, radians, from ANGLE_MAX (centidegrees) when the log carried one a
    /// multirotor can fly with: above 0° and below 90°.
    pub fn angle_max(&self) -> Option<f64> {
        self.params
            .get("ANGLE_MAX")
            .map(|centideg| (centideg / 100.0).to_radians())
            .filter(|a| *a > 0.0 && *a < std::f64::consts::FRAC_PI_2)
    }

    /// The `MAV_TYPE` as a name without its prefix ("QUADROTOR").
    pub fn mav_type_name(&self) -> Option<String> {
        let t = MavType::from_u8(self.mav_type?)?;
        Some(format!("{t:?}").trim_start_matches("MAV_TYPE_").to_string())
    }

    /// The firmware's family from its banner ("ArduSub"), when the banner said.
    pub fn firmware_family(&self) -> Option<&str> {
        let fw = self.firmware.as_deref()?;
        [
            "ArduCopter",
            "ArduPlane",
            "ArduRover",
            "ArduSub",
            "AntennaTracker",
            "Blimp",
        ]
        .into_iter()
        .find(|f| fw.starts_with(f))
    }

    /// A short line naming the vehicle: "ArduSub (submarine), frame VECTORED_6DOF, 8
    /// motors, 4S". Every part comes from sanitised strings.
    pub fn describe(&self) -> String {
        let name = self
            .firmware_family()
            .map(str::to_string)
            .or_else(|| self.mav_type_name())
            .unwrap_or_else(|| "vehicle".into());
        let mut out = format!("{name} ({})", self.kind);
        if let Some(f) = &self.frame {
            out.push_str(&format!(", frame {f}"));
        }
        if let Some(m) = self.motors {
            out.push_str(&format!(", {m} motors"));
        }
        if let Some(c) = self.cells {
            out.push_str(&format!(", {c}S"));
        }
        if let Some(fw) = &self.firmware {
            if self.firmware_family().is_none() || !fw.contains(' ') {
                out.push_str(&format!(", firmware {fw}"));
            } else if let Some(ver) = fw.split_whitespace().nth(1) {
                out.push_str(&format!(", {ver}"));
            }
        }
        out
    }
}

/// How the armed state of a row was known.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmedBy {
    /// The autopilot's HEARTBEAT (`MAV_MODE_FLAG_SAFETY_ARMED`).
    Heartbeat,
    /// A DataFlash ARM record.
    ArmRecord,
    /// A DataFlash EV record (10 ARMED, 11 DISARMED; 28 NOT_LANDED implies armed).
    Event,
    /// The autopilot's "Arming motors" / "Disarming motors" text.
    Text,
    /// The log has no arming evidence at all and `LOG_DISARMED` is 0: it began at arming.
    LogStart,
    /// The log's first arming evidence is a disarm: it was armed before.
    InferredFromDisarm,
    /// The log's first arming evidence is an arm: it was disarmed before.
    InferredFromArm,
    /// No arming evidence: motor outputs above their armed idle.
    Motors,
    /// The input's own `armed` column (CSV).
    Column,
    /// No armed column (the paper's CSV): from the throttle, 0 % while disarmed.
    FlightData,
}

impl ArmedBy {
    /// Whether this is the autopilot saying so directly (an ARM record or a HEARTBEAT;
    /// "disarmed until the first arming" too): anything else is worth saying on stderr.
    pub fn is_direct(self) -> bool {
        matches!(
            self,
            ArmedBy::Heartbeat | ArmedBy::ArmRecord | ArmedBy::Column | ArmedBy::InferredFromArm
        )
    }

    pub fn name(self) -> &'static str {
        match self {
            ArmedBy::Heartbeat => "heartbeat",
            ArmedBy::ArmRecord => "ARM record",
            ArmedBy::Event => "EV record",
            ArmedBy::Text => "arming text",
            ArmedBy::LogStart => "log start",
            ArmedBy::InferredFromDisarm => "inferred from a disarm",
            ArmedBy::InferredFromArm => "inferred from an arm",
            ArmedBy::Motors => "motor outputs",
            ArmedBy::Column => "armed column",
            ArmedBy::FlightData => "throttle",
        }
    }

    /// What it means, for one line on stderr.
    pub fn explain(self) -> &'static str {
        match self {
            ArmedBy::Heartbeat => "the autopilot's HEARTBEAT",
            ArmedBy::ArmRecord => "the log's ARM records",
            ArmedBy::Event => "the log's ARMED/DISARMED events (no ARM record)",
            ArmedBy::Text => "the \"Arming motors\"/\"Disarming motors\" texts (no ARM record)",
            ArmedBy::LogStart => {
                "the log's start: LOG_DISARMED is 0 and nothing in the log arms or disarms, so it began armed"
            }
            ArmedBy::InferredFromDisarm => {
                "the log's first arming evidence, a disarm: it was armed from its first record"
            }
            ArmedBy::InferredFromArm => {
                "the log's first arming evidence, an arm: it was disarmed until then"
            }
            ArmedBy::Motors => {
                "the motor outputs (no arming evidence in the log): armed while above idle"
            }
            ArmedBy::Column => "the file's armed column",
            ArmedBy::FlightData => {
                "the throttle (the file has no armed column): armed while above 0 %"
            }
        }
    }
}

impl std::fmt::Display for ArmedBy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Motors of each frame as the firmware names it in its "Frame: CLASS/TYPE" text
/// (ArduCopter classes, then ArduSub frames, whose motors are thrusters).
const FRAME_MOTORS: &[(&str, u8)] = &[
    ("QUAD", 4),
    ("HEXA", 6),
    ("Y6", 6),
    ("OCTA", 8),
    ("OCTAQUAD", 8),
    ("TRI", 3),
    ("DODECAHEXA", 12),
    ("DECA", 10),
    ("BLUEROV1", 6),
    ("VECTORED", 6),
    ("VECTORED_6DOF", 8),
    ("VECTORED_6DOF_90DEG", 8),
    ("SIMPLEROV_3", 3),
    ("SIMPLEROV_4", 4),
    ("SIMPLEROV_5", 5),
];

fn motors_of_frame_name(class: &str) -> Option<u8> {
    FRAME_MOTORS
        .iter()
        .find(|(name, _)| *name == class)
        .map(|&(_, m)| m)
}

/// ArduCopter's FRAME_CLASS values (AP_Motors_Class.h): the class's name and its motors.
fn frame_class(class: u32) -> Option<(&'static str, u8)> {
    Some(match class {
        1 => ("QUAD", 4),
        2 => ("HEXA", 6),
        3 => ("OCTA", 8),
        4 => ("OCTAQUAD", 8),
        5 => ("Y6", 6),
        7 => ("TRI", 3),
        12 => ("DODECAHEXA", 12),
        14 => ("DECA", 10),
        _ => return None,
    })
}

/// ArduCopter's FRAME_TYPE values for the common layouts.
fn frame_type(t: u32) -> Option<&'static str> {
    Some(match t {
        0 => "PLUS",
        1 => "X",
        2 => "V",
        3 => "H",
        4 => "V_TAIL",
        5 => "A_TAIL",
        10 => "Y6B",
        11 => "Y6F",
        12 => "BF_X",
        13 => "DJI_X",
        14 => "CW_X",
        _ => return None,
    })
}

/// The vehicle kind a firmware banner names.
pub fn kind_of_banner(text: &str) -> Option<(VehicleKind, MavType)> {
    let t = text.trim_start();
    let starts = |p: &[&str]| p.iter().any(|p| t.starts_with(p));
    if starts(&["ArduCopter", "APM:Copter"]) {
        Some((VehicleKind::Multirotor, MavType::MAV_TYPE_QUADROTOR))
    } else if starts(&["ArduPlane", "APM:Plane"]) {
        Some((VehicleKind::Plane, MavType::MAV_TYPE_FIXED_WING))
    } else if starts(&["ArduRover", "APM:Rover"]) {
        Some((VehicleKind::Rover, MavType::MAV_TYPE_GROUND_ROVER))
    } else if starts(&["ArduSub"]) {
        Some((VehicleKind::Submarine, MavType::MAV_TYPE_SUBMARINE))
    } else {
        None
    }
}

/// A full pack is 4.2 V a cell (LiPo, LiHV up to 4.35): dividing the resting voltage by a
/// little more than that counts the cells of any pack above 4.25·(N−1)/N V a cell.
const CELL_DIVISOR_V: f64 = 4.25;

/// Collects facts about the vehicle as they arrive and keeps the best of each.
#[derive(Debug, Default)]
pub struct IdentityTracker {
    vehicle: Vehicle,
    changed: bool,
    /// The motor each output n drives, by its SERVOn_FUNCTION.
    motor_outputs: [Option<u8>; 32],
    frame_class: Option<u32>,
    frame_type: Option<u32>,
    /// The last battery voltage seen while disarmed, before the first arming.
    resting_v: Option<f64>,
    ever_armed: bool,
}

impl IdentityTracker {
    pub fn new() -> IdentityTracker {
        IdentityTracker::default()
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The row's servo fields (0-based, of the eight the row carries) that drive the
    /// motors: the outputs SERVOn_FUNCTION names as motors, else the first `motors`
    /// outputs (ArduPilot's default assignment). `None` when the motors are unknown or
    /// some drive an output the row does not carry.
    pub fn motor_servos(&self) -> Option<Vec<usize>> {
        let named: Vec<usize> = (0..self.motor_outputs.len())
            .filter(|&i| self.motor_outputs[i].is_some())
            .collect();
        let outputs = if named.is_empty() {
            (0..usize::from(self.vehicle.motors?)).collect()
        } else {
            named
        };
        (!outputs.is_empty()
            && outputs
                .iter()
                .all(|&i| i < crate::telemetry::Field::SERVOS.len()))
        .then_some(outputs)
    }

    /// Whether the identity changed since the last call.
    pub fn take_changed(&mut self) -> bool {
        std::mem::take(&mut self.changed)
    }

    /// Replaces what the tracker knows by a given vehicle (a profile), whose facts win.
    pub fn set_given(&mut self, given: Vehicle) {
        self.vehicle = given;
        self.changed = true;
    }

    fn set<T: PartialEq>(
        changed: &mut bool,
        slot: &mut Option<T>,
        origin_slot: &mut Option<Origin>,
        value: T,
        origin: Origin,
    ) {
        if origin_slot.is_some_and(|o| o.rank() > origin.rank()) {
            return;
        }
        if slot.as_ref() != Some(&value) || *origin_slot != Some(origin) {
            *slot = Some(value);
            *origin_slot = Some(origin);
            *changed = true;
        }
    }

    fn set_kind(&mut self, kind: VehicleKind, origin: Origin) {
        let o = &mut self.vehicle.origins;
        if o.kind.is_some_and(|k| k.rank() > origin.rank()) {
            return;
        }
        if self.vehicle.kind != kind || o.kind != Some(origin) {
            self.vehicle.kind = kind;
            o.kind = Some(origin);
            self.changed = true;
        }
    }

    fn set_motors(&mut self, motors: u8, origin: Origin) {
        Self::set(
            &mut self.changed,
            &mut self.vehicle.motors,
            &mut self.vehicle.origins.motors,
            motors,
            origin,
        );
    }

    /// What kind of input the rows come from.
    pub fn source(&mut self, kind: SourceKind) {
        if self.vehicle.source != Some(kind) {
            self.vehicle.source = Some(kind);
            self.changed = true;
        }
    }

    /// The autopilot's HEARTBEAT.
    pub fn heartbeat(&mut self, sysid: u8, compid: u8, mavtype: MavType) {
        if self.vehicle.sysid != Some(sysid) || self.vehicle.compid != Some(compid) {
            self.vehicle.sysid = Some(sysid);
            self.vehicle.compid = Some(compid);
            self.changed = true;
        }
        let Some(kind) = VehicleKind::of_mav_type(mavtype) else {
            return;
        };
        self.set_kind(kind, Origin::Heartbeat);
        if let Some(n) = mavtype.to_u8() {
            Self::set(
                &mut self.changed,
                &mut self.vehicle.mav_type,
                &mut self.vehicle.origins.mav_type,
                n,
                Origin::Heartbeat,
            );
        }
        let motors = match mavtype {
            MavType::MAV_TYPE_QUADROTOR => Some(4),
            MavType::MAV_TYPE_HEXAROTOR => Some(6),
            MavType::MAV_TYPE_OCTOROTOR => Some(8),
            MavType::MAV_TYPE_TRICOPTER => Some(3),
            MavType::MAV_TYPE_DODECAROTOR => Some(12),
            MavType::MAV_TYPE_DECAROTOR => Some(10),
            MavType::MAV_TYPE_COAXIAL => Some(2),
            _ => None,
        };
        if let Some(m) = motors {
            self.set_motors(m, Origin::Heartbeat);
        }
    }

    /// A text from the autopilot (STATUSTEXT, DataFlash MSG), already sanitised: the
    /// firmware banner and the frame text are read from it.
    pub fn text(&mut self, text: &str) {
        let t = text.trim();
        if let Some((kind, mavtype)) = kind_of_banner(t) {
            self.set_kind(kind, Origin::Banner);
            if self.vehicle.origins.mav_type.is_none() {
                if let Some(n) = mavtype.to_u8() {
                    Self::set(
                        &mut self.changed,
                        &mut self.vehicle.mav_type,
                        &mut self.vehicle.origins.mav_type,
                        n,
                        Origin::Banner,
                    );
                }
            }
            let fw: String = t.chars().take(64).collect();
            self.firmware(fw, Origin::Banner);
        } else if let Some(frame) = t.strip_prefix("Frame:") {
            let frame: String = frame.trim().chars().take(32).collect();
            if frame.is_empty() {
                return;
            }
            let class = frame.split('/').next().unwrap_or_default().to_string();
            Self::set(
                &mut self.changed,
                &mut self.vehicle.frame,
                &mut self.vehicle.origins.frame,
                frame,
                Origin::FrameText,
            );
            if let Some(m) = motors_of_frame_name(&class) {
                self.set_motors(m, Origin::FrameText);
            }
        }
    }

    /// A firmware version from AUTOPILOT_VERSION or a VER record, sanitised by the caller.
    pub fn firmware(&mut self, version: String, origin: Origin) {
        if version.is_empty() {
            return;
        }
        if let Some((kind, _)) = kind_of_banner(&version) {
            self.set_kind(kind, Origin::Banner);
        }
        if self
            .vehicle
            .origins
            .firmware
            .is_some_and(|o| o.rank() > origin.rank())
        {
            return;
        }
        let parsed = parse_version(&version);
        if parsed.is_some() && self.vehicle.version != parsed {
            self.vehicle.version = parsed;
            self.changed = true;
        }
        Self::set(
            &mut self.changed,
            &mut self.vehicle.firmware,
            &mut self.vehicle.origins.firmware,
            version,
            origin,
        );
    }

    /// A parameter (PARAM_VALUE, DataFlash PARM): frame and motor outputs are read from it.
    pub fn param(&mut self, name: &str, value: f64) {
        if !value.is_finite() {
            return;
        }
        if is_kept_param(name) && self.vehicle.params.get(name) != Some(&value) {
            self.vehicle.params.insert(name.to_string(), value);
            self.changed = true;
        }
        let v = value.round();
        match name {
            "FRAME_CLASS" => self.frame_class = Some(v as u32),
            "FRAME_TYPE" => self.frame_type = Some(v as u32),
            // ArduCopter before 3.5: one FRAME parameter, 0 plus, 1 X, 2 V, 3 H.
            "FRAME" if self.frame_class.is_none() => {
                self.frame_type = Some(v as u32);
            }
            _ => {
                let output = name
                    .strip_prefix("SERVO")
                    .and_then(|r| r.strip_suffix("_FUNCTION"))
                    .and_then(|n| n.parse::<usize>().ok())
                    .filter(|n| (1..=32).contains(n));
                if let Some(n) = output {
                    // 33–40 are Motor1–8, 82–85 Motor9–12 (SRV_Channel.h).
                    let motor = match v as u32 {
                        f @ 33..=40 => Some((f - 33) as u8),
                        f @ 82..=85 => Some((f - 82 + 8) as u8),
                        _ => None,
                    };
                    self.motor_outputs[n - 1] = motor;
                    let mut motors: Vec<u8> =
                        self.motor_outputs.iter().flatten().copied().collect();
                    motors.sort_unstable();
                    motors.dedup();
                    if !motors.is_empty() {
                        self.set_motors(motors.len() as u8, Origin::ServoFunctions);
                    }
                }
                return;
            }
        }
        if let Some((class, motors)) = self.frame_class.and_then(frame_class) {
            let frame = match self.frame_type.and_then(frame_type) {
                Some(t) => format!("{class}/{t}"),
                None => class.to_string(),
            };
            Self::set(
                &mut self.changed,
                &mut self.vehicle.frame,
                &mut self.vehicle.origins.frame,
                frame,
                Origin::FrameParams,
            );
            self.set_motors(motors, Origin::FrameParams);
        }
    }

    /// The armed state and the battery voltage as rows see them: the cells are counted
    /// from the last voltage before the first arming (a pack sags under load).
    pub fn battery(&mut self, voltage: Option<f64>, armed: Option<bool>) {
        if armed == Some(true) && !self.ever_armed {
            self.ever_armed = true;
            if let Some(v) = self.resting_v {
                let cells = (v / CELL_DIVISOR_V).ceil();
                if (1.0..=24.0).contains(&cells) {
                    Self::set(
                        &mut self.changed,
                        &mut self.vehicle.cells,
                        &mut self.vehicle.origins.cells,
                        cells as u8,
                        Origin::RestingVoltage,
                    );
                }
            }
        }
        if !self.ever_armed && armed != Some(true) {
            // Under 1 V is no battery (a bench board on USB).
            if let Some(v) = voltage.filter(|v| v.is_finite() && *v > 1.0) {
                self.resting_v = Some(v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_and_kinds() {
        let mut t = IdentityTracker::new();
        t.heartbeat(1, 1, MavType::MAV_TYPE_HEXAROTOR);
        assert!(t.take_changed());
        assert_eq!(t.vehicle().kind, VehicleKind::Multirotor);
        assert_eq!(t.vehicle().motors, Some(6));
        t.text("Frame: OCTA/X");
        assert_eq!(t.vehicle().motors, Some(8));
        assert_eq!(t.vehicle().frame.as_deref(), Some("OCTA/X"));
        t.param("SERVO1_FUNCTION", 33.0);
        t.param("SERVO2_FUNCTION", 34.0);
        t.param("SERVO7_FUNCTION", 7.0);
        assert_eq!(t.vehicle().motors, Some(2));
        assert_eq!(t.vehicle().origins.motors, Some(Origin::ServoFunctions));
        assert!(t.take_changed());
        assert!(!t.take_changed());
    }

    #[test]
    fn banner_beats_heartbeat_and_names_the_kind() {
        let mut t = IdentityTracker::new();
        t.heartbeat(1, 1, MavType::MAV_TYPE_QUADROTOR);
        t.text("ArduSub V4.1.0 (89639005)");
        assert_eq!(t.vehicle().kind, VehicleKind::Submarine);
        assert_eq!(t.vehicle().firmware_family(), Some("ArduSub"));
        // A later heartbeat does not undo what the banner said.
        t.heartbeat(1, 1, MavType::MAV_TYPE_QUADROTOR);
        assert_eq!(t.vehicle().kind, VehicleKind::Submarine);
        assert!(t.vehicle().describe().starts_with("ArduSub (submarine)"));
    }

    fn autopilot(mavtype: MavType) -> apm::HEARTBEAT_DATA {
        apm::HEARTBEAT_DATA {
            mavtype,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            ..Default::default()
        }
    }

    #[test]
    fn one_stray_heartbeat_does_not_choose_the_vehicle() {
        let mut c = VehicleChoice::new(None);
        let quad = autopilot(MavType::MAV_TYPE_QUADROTOR);
        assert_eq!(c.heartbeat(42, 1, &quad), None);
        assert_eq!(c.chosen(), None);
        assert_eq!(c.heartbeat(1, 1, &quad), None);
        let said = c.heartbeat(1, 1, &quad);
        assert_eq!(c.chosen(), Some((1, 1)));
        assert!(said.is_some_and(|s| s.contains("system 42")));
        // Said once.
        assert_eq!(c.heartbeat(42, 1, &quad), None);
        // A companion computer never competes.
        let companion = apm::HEARTBEAT_DATA {
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_GENERIC,
            ..Default::default()
        };
        assert_eq!(c.heartbeat(1, 191, &companion), None);
        assert_eq!(c.chosen(), Some((1, 1)));
    }

    #[test]
    fn the_asked_for_system_is_the_vehicle() {
        let mut c = VehicleChoice::new(Some(2));
        let quad = autopilot(MavType::MAV_TYPE_QUADROTOR);
        assert!(c.heartbeat(1, 1, &quad).is_some());
        assert_eq!(c.heartbeat(1, 1, &quad), None);
        assert_eq!(c.chosen(), None);
        c.heartbeat(2, 1, &quad);
        assert_eq!(c.chosen(), Some((2, 1)));
    }

    #[test]
    fn versions_parse() {
        assert_eq!(
            parse_version("ArduCopter V4.7.0-dev (90700977)"),
            Some((4, 7, 0))
        );
        assert_eq!(
            parse_version("ArduSub V4.1.1 BETA5 (66c674c1)"),
            Some((4, 1, 1))
        );
        assert_eq!(parse_version("4.1.0"), Some((4, 1, 0)));
        assert_eq!(parse_version("APM:Copter V3.3"), Some((3, 3, 0)));
        assert_eq!(parse_version("Frame: QUAD"), None);
    }

    #[test]
    fn cells_from_the_resting_voltage() {
        let mut t = IdentityTracker::new();
        t.battery(Some(16.8), Some(false));
        t.battery(Some(12.6), Some(false));
        t.battery(Some(11.0), Some(true));
        assert_eq!(t.vehicle().cells, Some(3));
        let mut t = IdentityTracker::new();
        t.battery(Some(15.16), None);
        t.battery(Some(14.0), Some(true));
        assert_eq!(t.vehicle().cells, Some(4));
    }

    #[test]
    fn the_lean_limit_is_read_from_angle_max_when_a_multirotor_could_fly_with_it() {
        let mut t = IdentityTracker::new();
        assert_eq!(t.vehicle().angle_max(), None);
        t.param("ANGLE_MAX", 4500.0);
        let a = t.vehicle().angle_max().expect("45°");
        assert!((a - 45f64.to_radians()).abs() < 1e-12);
        for nonsense in [0.0, -3000.0, 9000.0, 12000.0] {
            t.param("ANGLE_MAX", nonsense);
            assert_eq!(t.vehicle().angle_max(), None, "{nonsense}");
        }
    }

    #[test]
    fn params_give_the_frame() {
        let mut t = IdentityTracker::new();
        t.param("FRAME_TYPE", 1.0);
        t.param("FRAME_CLASS", 2.0);
        assert_eq!(t.vehicle().frame.as_deref(), Some("HEXA/X"));
        assert_eq!(t.vehicle().motors, Some(6));
    }

    #[test]
    fn only_autopilots_of_vehicle_types_speak() {
        use apm::MavAutopilot as A;
        let hb = |mavtype, autopilot| apm::HEARTBEAT_DATA {
            mavtype,
            autopilot,
            ..Default::default()
        };
        assert!(is_autopilot_heartbeat(&hb(
            MavType::MAV_TYPE_QUADROTOR,
            A::MAV_AUTOPILOT_ARDUPILOTMEGA
        )));
        assert!(!is_autopilot_heartbeat(&hb(
            MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            A::MAV_AUTOPILOT_GENERIC
        )));
        assert!(!is_autopilot_heartbeat(&hb(
            MavType::MAV_TYPE_GCS,
            A::MAV_AUTOPILOT_ARDUPILOTMEGA
        )));
        assert!(!is_autopilot_heartbeat(&hb(
            MavType::MAV_TYPE_QUADROTOR,
            A::MAV_AUTOPILOT_INVALID
        )));
    }
}
