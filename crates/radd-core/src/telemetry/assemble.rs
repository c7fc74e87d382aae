//! Turns timestamped messages into fixed-rate rows.
//!
//! Row time follows the vehicle's clock (`time_boot_ms` of the messages that carry it), so
//! a live replay at any speed gives the same rows as the file: a message without a clock
//! of its own belongs to the time of the last message that had one. Until the first such
//! message arrives, messages wait (up to [`MAX_WAITING`]); a stream that never carries the
//! vehicle's clock falls back to the receiver's.
//!
//! Neither clock is believed blindly ([`super::clock`]): a reading off the vehicle's
//! timeline holds the messages behind it until later readings say whether it was an
//! outlier (its message is dropped and counted) or a reboot or jump (a fresh row starts,
//! nothing carried across). The receiver's clock drives the silence watchdog
//! ([`super::watchdog`]) and, while the vehicle's clock is frozen, the rows.

use std::collections::{BTreeMap, HashMap, VecDeque};

use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};

use super::clock::{Received, ReceiverClock, Tick, VehicleClock};
use super::derived::ground_distance_m;
use super::field::{Combine, FIELDS, Field};
use super::mapping::{self, Format};
use super::row::{HOLD_S, Latency, MessageGap, Row, TextEvent};
use super::statustext::ChunkJoiner;
use super::swing::RateSwing;
use super::watchdog::{self, Silence, Watchdog};
use crate::event::{Event, Sample, TimedMessage};
use crate::vehicle::{
    ArmedBy, IdentityTracker, Origin, SourceKind, Vehicle as Identity, VehicleChoice, VehicleKind,
};

/// Messages held while waiting for the first vehicle-clock message.
pub const MAX_WAITING: usize = 2000;
/// Messages held behind a clock reading that is off the timeline, at most; then the
/// reading is believed (a real jump's messages are all behind it).
const MAX_HELD: usize = 512;
/// Receiver time messages without a clock wait after a break for the vehicle's next
/// clocked message, at most.
const AWAIT_CLOCK_S: f64 = 2.0;
/// Requests unanswered for this long are reported once more and then forgotten.
const FORGET_REQUEST_S: f64 = 30.0;
/// Message types whose longest silence each row reports.
pub const GAP_TRACKED: &[&str] = &["HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS"];

/// Rows per second of a MAVLink or DataFlash stream unless told otherwise: five rows a
/// second let a 2-second window alert within 2 s of a fault (docs/guide/eval.md, "Faster").
pub const DEFAULT_RATE_HZ: f64 = 5.0;

#[derive(Debug, Clone, Copy)]
pub struct AssemblerConfig {
    /// Rows per second of vehicle time.
    pub rate_hz: f64,
    /// Seconds without a watched vehicle message (receiver time) before it counts as
    /// silent ([`watchdog::WATCHED`]); 0 turns the watchdog off.
    pub silence_s: f64,
    /// The MAVLink system that is the vehicle; `None`: the first to send autopilot
    /// heartbeats ([`VehicleChoice`]).
    pub vehicle_sysid: Option<u8>,
}

impl Default for AssemblerConfig {
    fn default() -> Self {
        AssemblerConfig {
            rate_hz: 1.0,
            silence_s: watchdog::DEFAULT_SILENCE_S,
            vehicle_sysid: None,
        }
    }
}

/// What the assembler says besides rows.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// A watched vehicle message went silent or was heard again.
    Silence(Silence),
    /// Something about the stream's clocks a person should know (a reboot, a clock
    /// outlier dropped, a frozen clock).
    Clock(String),
}

/// Counters of what the clocks rejected or believed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClockStats {
    /// Vehicle messages dropped because their clock reading was an outlier.
    pub vehicle_outliers: u64,
    /// Records whose receiver time was an outlier (their message was kept).
    pub receiver_outliers: u64,
    pub reboots: u64,
    /// Times the vehicle's clock froze while its messages kept coming.
    pub frozen: u64,
    /// Forward jumps of the vehicle's clock (data lost between).
    pub jumps: u64,
}

#[derive(Debug)]
struct Bucket {
    index: i64,
    sum: Box<[f64; Field::COUNT]>,
    sin: Box<[f64; Field::COUNT]>,
    count: Box<[u32; Field::COUNT]>,
    last: Box<[f64; Field::COUNT]>,
    events: Vec<TextEvent>,
    latencies: Vec<Latency>,
    gaps: HashMap<&'static str, f64>,
    messages: u32,
    recv_t: f64,
    /// The vehicle's boot the row is in, and row time minus boot time in it (`None`:
    /// the row follows the receiver's clock).
    boot: u32,
    boot_offset: Option<f64>,
}

impl Bucket {
    fn new(index: i64, boot: u32, boot_offset: Option<f64>) -> Bucket {
        Bucket {
            boot,
            boot_offset,
            index,
            sum: Box::new([0.0; Field::COUNT]),
            sin: Box::new([0.0; Field::COUNT]),
            count: Box::new([0; Field::COUNT]),
            last: Box::new([f64::NAN; Field::COUNT]),
            events: Vec::new(),
            latencies: Vec::new(),
            gaps: HashMap::new(),
            messages: 0,
            recv_t: f64::NAN,
        }
    }

    fn add(&mut self, field: Field, v: f64) {
        if !v.is_finite() {
            return;
        }
        let i = field.index();
        match FIELDS[i].combine {
            Combine::AngleRad => {
                self.sum[i] += v.cos();
                self.sin[i] += v.sin();
            }
            Combine::AngleDeg => {
                self.sum[i] += v.to_radians().cos();
                self.sin[i] += v.to_radians().sin();
            }
            Combine::Max => {
                self.sum[i] = if self.count[i] == 0 {
                    v
                } else {
                    self.sum[i].max(v)
                }
            }
            Combine::Mean | Combine::Last => self.sum[i] += v,
        }
        self.last[i] = v;
        self.count[i] += 1;
    }

    fn value(&self, i: usize) -> f64 {
        let n = self.count[i];
        if n == 0 {
            return f64::NAN;
        }
        match FIELDS[i].combine {
            Combine::Mean => self.sum[i] / f64::from(n),
            Combine::Last => self.last[i],
            Combine::Max => self.sum[i],
            Combine::AngleRad => self.sin[i].atan2(self.sum[i]),
            Combine::AngleDeg => self.sin[i]
                .atan2(self.sum[i])
                .to_degrees()
                .rem_euclid(360.0),
        }
    }
}

/// Which system and component on the link is the vehicle, learnt from HEARTBEATs.
#[derive(Debug, Default)]
struct Speaker {
    choice: VehicleChoice,
    mavtype: Option<apm::MavType>,
    gcs_sysids: Vec<u8>,
    /// No system has chosen itself in time: everything that is not a ground station
    /// speaks (a stream without autopilot heartbeats).
    anyone: bool,
}

impl Speaker {
    fn decided(&self) -> bool {
        self.anyone || self.choice.chosen().is_some()
    }

    fn is_vehicle(&self, m: &TimedMessage) -> bool {
        match self.choice.chosen() {
            Some(v) => (m.sysid, m.compid) == v,
            None => !self.gcs_sysids.contains(&m.sysid),
        }
    }
}

/// Builds rows from events.
#[expect(
    clippy::struct_excessive_bools,
    reason = "independent facts about the stream, each set by a different message"
)]
pub struct Assembler {
    period: f64,
    clock: VehicleClock,
    receiver: ReceiverClock,
    watchdog: Watchdog,
    vehicle: Speaker,
    /// Messages (and the breaks between them) held until it is known which system is
    /// the vehicle.
    undecided: VecDeque<Event>,
    /// What the stream should say about other systems (a second vehicle, a spoof).
    reports: Vec<String>,
    bucket: Option<Bucket>,
    /// Events held until the vehicle's clock can place them: before its first reading,
    /// and behind a reading off its timeline.
    held: VecDeque<Event>,
    /// The stream has no vehicle clock: rows follow the receiver's, from its first time.
    use_receiver: bool,
    /// After a break (a gap, a silence, a reboot) the clock's latest time belongs to
    /// before it: messages without a clock of their own wait for the next reading.
    await_clock: bool,
    first_recv: Option<f64>,
    mode: Option<String>,
    armed: Option<bool>,
    armed_by: Option<ArmedBy>,
    /// On the ground, as the source last said (`None`: unknown or hidden for now).
    landed: Option<bool>,
    /// The vehicle sends EXTENDED_SYS_STATE's landed state: HEARTBEAT `system_status`
    /// is then not read for it.
    has_landed_state: bool,
    identity: IdentityTracker,
    /// Fields whose last value carries over to later rows (home, mission item).
    sticky: Vec<(Field, f64)>,
    /// Each field's value in the last row that had one, with that row's time ([`HOLD_S`]).
    recent: Box<[(f64, f64); Field::COUNT]>,
    /// Requests not yet answered, by key; in key order, so the rows list the ones still
    /// waiting in the same order every run.
    pending: BTreeMap<String, (f64, String, &'static str)>,
    last_seen: HashMap<&'static str, f64>,
    gap_next: bool,
    samples: Vec<Sample>,
    /// The rate samples of the last second ([`Field::RateSwing`]).
    swing: RateSwing,
    texts: ChunkJoiner,
    notices: Vec<Notice>,
    silences: Vec<Silence>,
    stats: ClockStats,
}

/// Vehicle-clock reading of an event, seconds since boot: the message's own stamp, or a
/// DataFlash record's time.
fn boot_reading(event: &Event) -> Option<f64> {
    match event {
        Event::Message(m) => mapping::mavlink_boot_ms(&m.msg).map(|ms| f64::from(ms) / 1000.0),
        Event::Samples { t, .. } => Some(*t),
        _ => None,
    }
}

fn recv_of(event: &Event) -> Option<f64> {
    match event {
        Event::Message(m) => Some(m.recv_us as f64 / 1e6),
        Event::Samples { recv_t, .. } => Some(*recv_t),
        _ => None,
    }
}

impl Assembler {
    pub fn new(config: AssemblerConfig) -> Assembler {
        let rate = if config.rate_hz.is_finite() && config.rate_hz > 0.0 {
            config.rate_hz
        } else {
            1.0
        };
        Assembler {
            period: 1.0 / rate,
            clock: VehicleClock::new(1.0 / rate),
            receiver: ReceiverClock::new(),
            watchdog: Watchdog::new(config.silence_s),
            vehicle: Speaker {
                choice: VehicleChoice::new(config.vehicle_sysid),
                ..Speaker::default()
            },
            undecided: VecDeque::new(),
            reports: Vec::new(),
            bucket: None,
            held: VecDeque::new(),
            use_receiver: false,
            await_clock: false,
            first_recv: None,
            mode: None,
            armed: None,
            armed_by: None,
            landed: None,
            has_landed_state: false,
            identity: IdentityTracker::new(),
            sticky: Vec::new(),
            recent: Box::new([(f64::NAN, f64::NAN); Field::COUNT]),
            pending: BTreeMap::new(),
            last_seen: HashMap::new(),
            gap_next: false,
            samples: Vec::new(),
            swing: RateSwing::new(),
            texts: ChunkJoiner::default(),
            notices: Vec::new(),
            silences: Vec::new(),
            stats: ClockStats::default(),
        }
    }

    /// What the clocks dropped and believed so far.
    pub fn rows_per_second(&self) -> f64 {
        1.0 / self.period
    }

    pub fn clock_stats(&self) -> ClockStats {
        ClockStats {
            receiver_outliers: self.receiver.outliers,
            ..self.stats
        }
    }

    /// Which boot of the vehicle the stream is in (0: the first seen).
    pub fn boot(&self) -> u32 {
        self.clock.boot()
    }

    /// Notices since the last call, in the order they happened.
    pub fn take_notices(&mut self, out: &mut Vec<Notice>) {
        out.append(&mut self.notices);
    }

    /// The vehicle as far as the stream has said.
    pub fn vehicle(&self) -> &Identity {
        self.identity.vehicle()
    }

    /// The row's servo fields that drive the vehicle's motors, as far as known
    /// ([`IdentityTracker::motor_servos`]).
    pub fn motor_servos(&self) -> Option<Vec<usize>> {
        self.identity.motor_servos()
    }

    /// What the stream should report about other systems since the last call.
    pub fn take_reports(&mut self) -> Vec<String> {
        std::mem::take(&mut self.reports)
    }

    /// Whether the vehicle's identity changed since the last call.
    pub fn take_vehicle_changed(&mut self) -> bool {
        self.identity.take_changed()
    }

    /// Feeds one event; returns the rows it completed (at most a few).
    pub fn push(&mut self, event: Event, out: &mut Vec<Row>) {
        let source = match &event {
            Event::Message(_) => Some(SourceKind::Mavlink),
            Event::Samples { .. } => Some(SourceKind::DataFlash),
            Event::Row(_) => Some(SourceKind::Csv),
            _ => None,
        };
        if let Some(kind) = source {
            self.identity.source(kind);
        }
        match event {
            Event::Message(mut m) => {
                let recv = self.receive(m.recv_us as f64 / 1e6, out);
                m.recv_us = (recv * 1e6).round() as u64;
                self.push_message(m, out);
            }
            Event::Samples { .. } => self.push_clocked(event, out),
            Event::Row(row) => {
                self.flush(out);
                let mut row = *row;
                row.gap_before |= std::mem::take(&mut self.gap_next);
                out.push(row);
            }
            // In order with what is held: the break falls between the same messages.
            Event::Gap { .. } if !self.undecided.is_empty() => self.undecided.push_back(event),
            Event::Gap { .. } => self.push_break(event, out),
            Event::Tick { recv_us } => {
                self.receive(recv_us as f64 / 1e6, out);
            }
            Event::Connected { .. } | Event::Problem(_) | Event::LinkLost { .. } => {}
        }
    }

    /// Completes the row still open at the end of the stream.
    pub fn finish(&mut self, out: &mut Vec<Row>) {
        if !self.vehicle.decided() {
            self.decide_speaker_now();
            self.release_undecided(out);
        }
        self.receiver.finish();
        if self.clock.holding() {
            match self.clock.finish() {
                Some(tick) => self.decided(tick, out),
                // Held for a still clock or after a break, not for a doubtful reading.
                None => self.release(true, out),
            }
        }
        if self.clock.now().is_none() && !self.held.is_empty() {
            self.fall_back_to_receiver(out);
        }
        if !self.held.is_empty() {
            self.release(true, out);
        }
        let mut cut = Vec::new();
        self.texts.flush(&mut cut);
        if let (Some(t), Some(recv_t)) = (self.clock.now(), self.bucket.as_ref().map(|b| b.recv_t))
        {
            for s in cut {
                self.apply(t, recv_t, s);
            }
        }
        self.flush(out);
    }

    /// The receiver's clock at an event: filtered, then given to the silence watchdog.
    /// Returns the time to use.
    fn receive(&mut self, raw: f64, out: &mut Vec<Row>) -> f64 {
        let recv = match self.receiver.observe(raw) {
            Received::At(t) => t,
            Received::Jumped { at, seconds } => {
                if seconds < 0.0 {
                    self.watchdog.rebase(at);
                }
                self.notices.push(Notice::Clock(format!(
                    "the receiver's clock jumped {} by {:.1} s (the recording's timestamps); silence is measured from here",
                    if seconds < 0.0 { "back" } else { "ahead" },
                    seconds.abs()
                )));
                at
            }
        };
        if self.use_receiver {
            let first = *self.first_recv.get_or_insert(recv);
            self.clock.set_now(recv - first);
        }
        if self.await_clock
            && !self.clock.holding()
            && self
                .held
                .front()
                .and_then(recv_of)
                .is_some_and(|first| recv - first > AWAIT_CLOCK_S)
        {
            // The vehicle talks but sends nothing with a clock (its streams are off): the
            // latest time is the best there is.
            self.await_clock = false;
            self.release(true, out);
        }
        let whole = self.watchdog.tick(recv, &mut self.silences);
        if whole {
            // Nothing more will land in the open row: it is complete, and what comes
            // after the silence starts a fresh one.
            self.break_rows(out);
        }
        self.notices
            .extend(self.silences.drain(..).map(Notice::Silence));
        recv
    }

    /// Data may be missing from here: the open row is complete (nothing after the break
    /// lands in it), the next row is marked, and what the vehicle said before — mode,
    /// armed state, when each message type was last seen — is not carried across. (How
    /// long the vehicle was not heard is the silence watchdog's to say, once, not every
    /// row's after it.)
    fn break_rows(&mut self, out: &mut Vec<Row>) {
        self.flush(out);
        self.mark_gap();
        self.mode = None;
        self.armed = None;
        self.armed_by = None;
        self.landed = None;
        self.last_seen.clear();
        self.swing.clear();
        self.await_clock = true;
    }

    /// An event that may carry the vehicle's clock: placed by it, or held until it can be.
    fn push_clocked(&mut self, event: Event, out: &mut Vec<Row>) {
        if let Event::Message(m) = &event {
            if !self.accept(m) {
                return;
            }
        }
        let reading = boot_reading(&event).filter(|_| match &event {
            Event::Message(m) => self.is_vehicle(m),
            _ => true,
        });
        let Some(boot_s) = reading else {
            if self.use_receiver {
                self.place(event, out);
            } else if self.clock.now().is_none() || self.clock.holding() || self.await_clock {
                self.hold(event, out);
            } else {
                self.place(event, out);
            }
            return;
        };
        let reference = match &event {
            Event::Message(m) => Some(m.recv_us as f64 / 1e6),
            // A DataFlash log's only clock is the vehicle's: nothing to hold it against.
            _ => None,
        };
        if self.use_receiver {
            self.place(event, out);
            return;
        }
        let was_frozen = self.clock.is_frozen();
        let tick = self.clock.observe(boot_s, reference);
        match tick {
            Tick::Held | Tick::Still => self.hold(event, out),
            Tick::DroppedAndHeld { outliers } => {
                self.release(false, out);
                self.count_outliers(outliers);
                self.hold(event, out);
            }
            Tick::Ignored => self.count_outliers(1),
            Tick::At(_)
            | Tick::Dropped { .. }
            | Tick::Froze
            | Tick::Rebooted
            | Tick::JumpedAhead { .. }
            | Tick::Started => {
                self.decided(tick, out);
                self.place(event, out);
            }
        }
        if was_frozen && !self.clock.is_frozen() {
            self.notices.push(Notice::Clock(format!(
                "the vehicle's clock runs again ({boot_s:.3} s)"
            )));
        }
    }

    /// What the vehicle clock decided about the readings held: dropped as outliers, or
    /// believed as a start, a reboot or a jump. The held events are then placed.
    fn decided(&mut self, tick: Tick, out: &mut Vec<Row>) {
        self.await_clock = false;
        match tick {
            Tick::Dropped { outliers, .. } => {
                // The outliers' messages go; what arrived with them is placed.
                self.release(false, out);
                self.count_outliers(outliers);
            }
            Tick::Rebooted => {
                self.stats.reboots += 1;
                self.flush(out);
                self.reset_for_new_boot();
                self.samples.push(Sample::Text {
                    severity: 5,
                    text: "radd: the autopilot rebooted (its clock restarted)".into(),
                });
                let t = self.clock.now().unwrap_or(0.0);
                self.notices.push(Notice::Clock(format!(
                    "the autopilot rebooted at {t:.1} s: rows of boot {} follow its own clock, from {:.1} s",
                    self.clock.boot(),
                    self.clock.boot_time().unwrap_or(0.0)
                )));
                self.release(true, out);
            }
            Tick::JumpedAhead { seconds } => {
                // A DataFlash log between flights jumps ahead at every record it wrote
                // (a parameter set, a message): one line says what, the summary how often.
                if self.stats.jumps == 0 {
                    self.notices.push(Notice::Clock(format!(
                        "the vehicle's clock jumped {seconds:.1} s ahead, to {:.1} s: nothing between was received or logged; further jumps are counted in the summary",
                        self.clock.now().unwrap_or(0.0)
                    )));
                }
                self.stats.jumps += 1;
                self.flush(out);
                self.mark_gap();
                self.release(true, out);
            }
            Tick::Froze => {
                self.stats.frozen += 1;
                // What was held since the stamps stopped goes by its arrival times, on
                // from the row time they stopped at: no row is lost or doubled, and the
                // rows so placed have no boot time (`boot_t` NaN).
                self.notices.push(Notice::Clock(format!(
                    "the vehicle's clock stopped at {:.3} s while its messages kept coming; rows follow the receiver's clock until it moves again",
                    self.clock.boot_reading().unwrap_or(0.0)
                )));
                self.release(true, out);
            }
            Tick::Started => self.release(true, out),
            Tick::At(_)
            | Tick::Held
            | Tick::Still
            | Tick::DroppedAndHeld { .. }
            | Tick::Ignored => {
                self.release(true, out);
            }
        }
    }

    fn count_outliers(&mut self, n: u32) {
        if n == 0 {
            return;
        }
        if self.stats.vehicle_outliers == 0 {
            self.notices.push(Notice::Clock(format!(
                "a vehicle message whose clock disagrees with the messages around it was dropped (at {:.1} s); further ones are counted in the summary",
                self.clock.now().unwrap_or(0.0)
            )));
        }
        self.stats.vehicle_outliers += u64::from(n);
    }

    /// Holds an event until the clock decides; too many held and the clock is made to.
    fn hold(&mut self, event: Event, out: &mut Vec<Row>) {
        self.held.push_back(event);
        if self.clock.now().is_none() && !self.clock.holding() {
            if self.held.len() >= MAX_WAITING {
                // Nothing here carries the vehicle's clock: the receiver's is all there is.
                self.fall_back_to_receiver(out);
            }
        } else if self.held.len() >= MAX_HELD {
            match self.clock.force() {
                Some(tick) => self.decided(tick, out),
                // Only waiting for a reading after a break: none comes, so the latest
                // time is the best there is.
                None => {
                    self.await_clock = false;
                    self.release(true, out);
                }
            }
        }
    }

    fn fall_back_to_receiver(&mut self, out: &mut Vec<Row>) {
        self.use_receiver = true;
        let held: Vec<_> = self.held.drain(..).collect();
        for e in held {
            if let Some(recv) = recv_of(&e) {
                let first = *self.first_recv.get_or_insert(recv);
                self.clock.set_now(recv - first);
            }
            self.place(e, out);
        }
    }

    /// Places the held events. `clocks_believed`: their clock readings are on the clock's
    /// timeline now (else they were the outliers, and are dropped).
    fn release(&mut self, clocks_believed: bool, out: &mut Vec<Row>) {
        let held: Vec<_> = self.held.drain(..).collect();
        for e in held {
            let clocked = boot_reading(&e).is_some()
                && match &e {
                    Event::Message(m) => self.is_vehicle(m),
                    _ => true,
                };
            if clocked && !clocks_believed {
                continue;
            }
            self.place(e, out);
        }
    }

    /// Puts an event into the row of its time.
    fn place(&mut self, event: Event, out: &mut Vec<Row>) {
        match event {
            Event::Message(m) => {
                let recv = m.recv_us as f64 / 1e6;
                let t = if self.use_receiver {
                    self.clock.now()
                } else {
                    let boot = mapping::mavlink_boot_ms(&m.msg)
                        .filter(|_| self.is_vehicle(&m))
                        .map(|ms| f64::from(ms) / 1000.0);
                    self.clock.time_for(boot, Some(recv))
                };
                let Some(t) = t else {
                    return;
                };
                // Row time never runs back, whichever clock placed the message.
                self.clock.set_now(t);
                let t = self.clock.now().unwrap_or(t);
                self.handle(t, recv, &m, out);
            }
            Event::Samples { t, recv_t, samples } => {
                let t = self.clock.time_of(t);
                self.advance_to(t, recv_t, out);
                let pending = std::mem::take(&mut self.samples);
                for s in pending.into_iter().chain(samples) {
                    self.apply(t, recv_t, s);
                }
            }
            Event::Gap { .. } => self.break_rows(out),
            _ => {}
        }
    }

    /// A new boot: nothing the vehicle said before it describes the vehicle after it.
    fn reset_for_new_boot(&mut self) {
        self.mark_gap();
        self.mode = None;
        self.armed = None;
        self.armed_by = None;
        self.landed = None;
        self.sticky.clear();
        self.recent.fill((f64::NAN, f64::NAN));
        self.pending.clear();
        self.last_seen.clear();
        self.swing.clear();
        self.texts = ChunkJoiner::default();
    }

    /// Which system speaks for the vehicle is decided first: until then messages wait.
    fn push_message(&mut self, m: TimedMessage, out: &mut Vec<Row>) {
        if let MavMessage::HEARTBEAT(hb) = &m.msg {
            if hb.mavtype == apm::MavType::MAV_TYPE_GCS
                && !self.vehicle.gcs_sysids.contains(&m.sysid)
            {
                self.vehicle.gcs_sysids.push(m.sysid);
            }
            let said = self.vehicle.choice.heartbeat(m.sysid, m.compid, hb);
            self.reports.extend(said);
        }
        if !self.vehicle.decided() {
            if self.undecided.len() < MAX_WAITING {
                self.undecided.push_back(Event::Message(m));
                return;
            }
            self.decide_speaker_now();
        }
        self.release_undecided(out);
        self.push_clocked(Event::Message(m), out);
    }

    /// No more waiting for a system to confirm itself: the best candidate, or anyone.
    fn decide_speaker_now(&mut self) {
        let said = self.vehicle.choice.decide_now();
        self.reports.extend(said);
        if self.vehicle.choice.chosen().is_none() {
            self.vehicle.anyone = true;
        }
    }

    /// What waited for the vehicle to be known, in the order it came.
    fn release_undecided(&mut self, out: &mut Vec<Row>) {
        while let Some(event) = self.undecided.pop_front() {
            match event {
                Event::Message(_) => self.push_clocked(event, out),
                _ => self.push_break(event, out),
            }
        }
    }

    /// A break in the stream, in order with what the clock holds: it falls between the
    /// same messages.
    fn push_break(&mut self, event: Event, out: &mut Vec<Row>) {
        if self.held.is_empty() {
            self.break_rows(out);
        } else {
            self.held.push_back(event);
        }
    }

    /// Drops what the ground station, a companion computer or any other system says
    /// about itself: only the vehicle's autopilot component sets the clock and values.
    #[allow(deprecated)]
    fn accept(&mut self, m: &TimedMessage) -> bool {
        let own = self.vehicle.is_vehicle(m);
        if own {
            if let MavMessage::HEARTBEAT(hb) = &m.msg {
                self.vehicle.mavtype = Some(hb.mavtype);
            }
        }
        // Commands sent to the vehicle come from the GCS: they are timed, not dropped.
        own || matches!(
            m.msg,
            MavMessage::COMMAND_LONG(_) | MavMessage::COMMAND_INT(_) | MavMessage::SET_MODE(_)
        )
    }

    /// Data may be missing from here on: the next row gets `gap_before`.
    fn mark_gap(&mut self) {
        self.gap_next = true;
    }

    /// Whether a command sent to system `target` is one the vehicle must answer: sent to
    /// it, or broadcast (0). Before the vehicle is known, every command may be.
    fn targets_vehicle(&self, target: u8) -> bool {
        target == 0
            || self
                .vehicle
                .choice
                .chosen()
                .is_none_or(|(id, _)| id == target)
    }

    fn is_vehicle(&self, m: &TimedMessage) -> bool {
        self.vehicle.anyone || self.vehicle.is_vehicle(m)
    }

    fn handle(&mut self, t: f64, recv_s: f64, m: &TimedMessage, out: &mut Vec<Row>) {
        self.open_bucket(t, recv_s, out);
        if self.is_vehicle(m) {
            let name = <MavMessage as mavlink::Message>::message_name(&m.msg);
            self.watchdog.heard(name, recv_s, t, &mut self.silences);
            self.notices
                .extend(self.silences.drain(..).map(Notice::Silence));
        }
        let mut samples = std::mem::take(&mut self.samples);
        self.samples_of(m, recv_s, &mut samples);
        for s in samples.drain(..) {
            self.apply(t, recv_s, s);
        }
        self.samples = samples;
    }

    /// Makes the bucket of row time `t` the open one (completing the one before) and
    /// counts a message in it.
    fn open_bucket(&mut self, t: f64, recv_s: f64, out: &mut Vec<Row>) {
        let index = (t / self.period).floor() as i64;
        if self.bucket.as_ref().is_some_and(|b| b.index != index) {
            self.flush(out);
        }
        let boot = self.clock.boot();
        let offset = if self.use_receiver {
            None
        } else {
            self.clock.offset()
        };
        let bucket = self
            .bucket
            .get_or_insert_with(|| Bucket::new(index, boot, offset));
        bucket.messages += 1;
        bucket.recv_t = recv_s;
    }

    /// The MAVLink adapter: what a message says, as samples.
    // SET_MODE is deprecated in MAVLink but ground stations still send it to change mode.
    #[allow(deprecated)]
    fn samples_of(&mut self, m: &TimedMessage, recv_s: f64, out: &mut Vec<Sample>) {
        let from_vehicle = self.is_vehicle(m);
        self.texts.expire(recv_s, out);
        let name = <MavMessage as mavlink::Message>::message_name(&m.msg);
        if from_vehicle {
            mapping::map_values(
                Format::Mavlink,
                name,
                |emit| mapping::visit_mavlink(&m.msg, emit),
                &mut |f, v| out.push(Sample::Value(f, v)),
            );
            if let Some(tracked) = GAP_TRACKED.iter().find(|n| **n == name) {
                out.push(Sample::Seen(tracked));
            }
        }
        match &m.msg {
            MavMessage::HEARTBEAT(hb) if from_vehicle => {
                let vehicle = self.vehicle.mavtype.unwrap_or(hb.mavtype);
                let mode = mapping::mode_name(vehicle, hb.custom_mode);
                out.push(Sample::Response {
                    key: format!("mode:{}", hb.custom_mode),
                });
                out.push(Sample::Mode(mode));
                out.push(Sample::Armed(
                    hb.base_mode
                        .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
                    ArmedBy::Heartbeat,
                ));
                self.identity.heartbeat(m.sysid, m.compid, hb.mavtype);
                if !self.has_landed_state {
                    if let Some(landed) = landed_of_status(self.identity.vehicle().kind, hb) {
                        out.push(landed);
                    }
                }
            }
            MavMessage::EXTENDED_SYS_STATE(s) if from_vehicle => {
                let landed = match s.landed_state {
                    apm::MavLandedState::MAV_LANDED_STATE_ON_GROUND => Some(true),
                    apm::MavLandedState::MAV_LANDED_STATE_IN_AIR
                    | apm::MavLandedState::MAV_LANDED_STATE_TAKEOFF
                    | apm::MavLandedState::MAV_LANDED_STATE_LANDING => Some(false),
                    apm::MavLandedState::MAV_LANDED_STATE_UNDEFINED => None,
                };
                // A vehicle that sends it says its landed state here, also "undefined":
                // its HEARTBEAT status is then not read for it.
                self.has_landed_state = true;
                out.push(Sample::Landed(landed));
            }
            MavMessage::PARAM_VALUE(p) if from_vehicle => {
                let name = crate::text::sanitize_bytes(&p.param_id[..]);
                out.push(Sample::Param {
                    name,
                    value: f64::from(p.param_value),
                });
            }
            MavMessage::AUTOPILOT_VERSION(v) if from_vehicle => {
                let ver = v.flight_sw_version;
                let (major, minor, patch) =
                    ((ver >> 24) & 0xff, (ver >> 16) & 0xff, (ver >> 8) & 0xff);
                if ver != 0 {
                    out.push(Sample::Firmware {
                        version: format!("{major}.{minor}.{patch}"),
                        origin: Origin::AutopilotVersion,
                    });
                }
            }
            MavMessage::STATUSTEXT(st) if from_vehicle => {
                self.texts.push(m.sysid, m.compid, st, recv_s, out);
            }
            MavMessage::COMMAND_LONG(c)
                if (!from_vehicle || self.vehicle.choice.chosen().is_none())
                    && self.targets_vehicle(c.target_system) =>
            {
                let name = format!("{:?}", c.command);
                if c.command == apm::MavCmd::MAV_CMD_DO_SET_MODE {
                    let mode = c.param2 as u32;
                    out.push(Sample::Request {
                        key: format!("mode:{mode}"),
                        request: format!(
                            "MAV_CMD_DO_SET_MODE:{}",
                            mapping::mode_name(
                                self.vehicle
                                    .mavtype
                                    .unwrap_or(apm::MavType::MAV_TYPE_QUADROTOR),
                                mode
                            )
                        ),
                        response: "HEARTBEAT",
                    });
                }
                out.push(Sample::Request {
                    key: format!("cmd:{name}"),
                    request: format!("COMMAND_LONG:{name}"),
                    response: "COMMAND_ACK",
                });
            }
            MavMessage::COMMAND_INT(c)
                if (!from_vehicle || self.vehicle.choice.chosen().is_none())
                    && self.targets_vehicle(c.target_system) =>
            {
                let name = format!("{:?}", c.command);
                out.push(Sample::Request {
                    key: format!("cmd:{name}"),
                    request: format!("COMMAND_INT:{name}"),
                    response: "COMMAND_ACK",
                });
            }
            MavMessage::SET_MODE(sm)
                if (!from_vehicle || self.vehicle.choice.chosen().is_none())
                    && self.targets_vehicle(sm.target_system) =>
            {
                out.push(Sample::Request {
                    key: format!("mode:{}", sm.custom_mode),
                    request: format!(
                        "SET_MODE:{}",
                        mapping::mode_name(
                            self.vehicle
                                .mavtype
                                .unwrap_or(apm::MavType::MAV_TYPE_QUADROTOR),
                            sm.custom_mode
                        )
                    ),
                    response: "HEARTBEAT",
                });
            }
            MavMessage::COMMAND_ACK(a) if from_vehicle => {
                out.push(Sample::Response {
                    key: format!("cmd:{:?}", a.command),
                });
            }
            _ => {}
        }
        let _ = recv_s;
    }

    /// Applies one sample at vehicle time `t` (the DataFlash reader feeds samples here too).
    pub fn apply(&mut self, t: f64, recv_s: f64, sample: Sample) {
        let Some(bucket) = self.bucket.as_mut() else {
            return;
        };
        match sample {
            Sample::Value(field, v) => {
                bucket.add(field, v);
                self.swing.push(field, t, v);
                if matches!(
                    field,
                    Field::HomeLat
                        | Field::HomeLon
                        | Field::HomeAlt
                        | Field::MissionSeq
                        | Field::MissionTotal
                        | Field::MissionReached
                ) {
                    match self.sticky.iter_mut().find(|(f, _)| *f == field) {
                        Some(slot) => slot.1 = v,
                        None => self.sticky.push((field, v)),
                    }
                }
            }
            Sample::Mode(m) => self.mode = Some(m),
            Sample::Armed(a, by) => {
                if a && self.armed == Some(false) {
                    // The items the last flight reached say nothing about this one. (An
                    // armed state learnt again after a break is no new flight.)
                    self.sticky.retain(|(f, _)| *f != Field::MissionReached);
                }
                self.armed = Some(a);
                self.armed_by = Some(by);
            }
            Sample::Landed(l) => self.landed = l,
            Sample::Param { name, value } => self.identity.param(&name, value),
            Sample::Firmware { version, origin } => self.identity.firmware(version, origin),
            Sample::Text { severity, text } => {
                self.identity.text(&text);
                bucket.events.push(TextEvent { t, severity, text });
            }
            Sample::Request {
                key,
                request,
                response,
            } => {
                self.pending
                    .entry(key)
                    .or_insert((recv_s, request, response));
            }
            Sample::Response { key } => {
                if let Some((asked, request, response)) = self.pending.remove(&key) {
                    bucket.latencies.push(Latency {
                        request,
                        response: response.into(),
                        seconds: (recv_s - asked).max(0.0),
                        answered: true,
                    });
                }
            }
            Sample::Seen(name) => {
                if let Some(prev) = self.last_seen.insert(name, t) {
                    let gap = t - prev;
                    let slot = bucket.gaps.entry(name).or_insert(0.0);
                    *slot = slot.max(gap);
                }
            }
        }
    }

    /// Opens the bucket for vehicle time `t` (closing the previous one) without a MAVLink
    /// message: for adapters that produce samples themselves.
    pub fn advance_to(&mut self, t: f64, recv_s: f64, out: &mut Vec<Row>) {
        self.open_bucket(t, recv_s, out);
        self.clock.set_now(t);
    }

    fn flush(&mut self, out: &mut Vec<Row>) {
        let Some(b) = self.bucket.take() else {
            return;
        };
        let t = b.index as f64 * self.period;
        let mut row = Row::empty(t);
        row.recv_t = b.recv_t;
        for (i, info) in FIELDS.iter().enumerate() {
            let v = b.value(i);
            let recent = &mut self.recent[i];
            row.values[i] = if v.is_finite() {
                *recent = (v, t);
                v
            } else if held(info.field) && t - recent.1 < HOLD_S - 1e-9 {
                row.held.insert(i);
                recent.0
            } else {
                v
            };
        }
        for &(f, v) in &self.sticky {
            if row.get(f).is_none() {
                row.set(f, v);
            }
        }
        if let (Some(lat), Some(lon), Some(hlat), Some(hlon)) = (
            row.get(Field::Lat),
            row.get(Field::Lon),
            row.get(Field::HomeLat),
            row.get(Field::HomeLon),
        ) {
            if lat != 0.0 || lon != 0.0 {
                row.set(Field::HomeDist, ground_distance_m(lat, lon, hlat, hlon));
            }
        }
        row.set(Field::MessageRate, f64::from(b.messages) / self.period);
        if let Some(swing) = self.swing.before(t + self.period) {
            row.set(Field::RateSwing, swing);
        }
        row.mode.clone_from(&self.mode);
        row.armed = self.armed;
        row.armed_by = self.armed_by;
        if let Some(landed) = self.landed {
            row.set(Field::Landed, if landed { 1.0 } else { 0.0 });
        }
        self.identity
            .battery(row.get(Field::BatteryVoltage), row.armed);
        row.events = b.events;
        row.latencies = b.latencies;
        row.boot = b.boot;
        row.boot_t = b.boot_offset.map_or(f64::NAN, |o| t - o);
        let end = t + self.period;
        // Requests still waiting are reported with their age so a rule can see them late.
        let recv_now = b.recv_t;
        self.pending.retain(|_, (asked, request, response)| {
            let age = recv_now - *asked;
            if age > 0.0 {
                row.latencies.push(Latency {
                    request: request.clone(),
                    response: (*response).into(),
                    seconds: age,
                    answered: false,
                });
            }
            age < FORGET_REQUEST_S
        });
        let mut gaps: Vec<MessageGap> = GAP_TRACKED
            .iter()
            .filter_map(|name| {
                let closed = b.gaps.get(name).copied().unwrap_or(0.0);
                let open = self.last_seen.get(name).map_or(0.0, |seen| {
                    (end.min(self.clock.now().unwrap_or(end)) - seen).max(0.0)
                });
                let worst = closed.max(open);
                self.last_seen.contains_key(name).then(|| MessageGap {
                    message: (*name).to_string(),
                    seconds: worst,
                })
            })
            .collect();
        gaps.sort_by(|a, b| a.message.cmp(&b.message));
        row.gaps = gaps;
        row.gap_before = std::mem::take(&mut self.gap_next);
        out.push(row);
    }
}

/// Whether a row without a reading of `field` carries its recent value. Counters since
/// boot are not: a rate is taken between two readings, not between a reading and its copy.
fn held(field: Field) -> bool {
    !matches!(
        field,
        Field::Clipping0 | Field::Clipping1 | Field::Clipping2 | Field::MessageRate
    )
}

/// ArduCopter's landed state from its HEARTBEAT (`GCS_MAVLINK_Copter::vehicle_system_status`):
/// STANDBY while `land_complete`, ACTIVE once it is cleared at lift-off, CRITICAL or
/// EMERGENCY in a failsafe, which hides it. Other vehicles use `system_status`
/// differently: nothing is read from theirs.
fn landed_of_status(kind: VehicleKind, hb: &apm::HEARTBEAT_DATA) -> Option<Sample> {
    if !matches!(kind, VehicleKind::Multirotor | VehicleKind::Helicopter) {
        return None;
    }
    let landed = match hb.system_status {
        apm::MavState::MAV_STATE_STANDBY => Some(true),
        apm::MavState::MAV_STATE_ACTIVE => Some(false),
        apm::MavState::MAV_STATE_CRITICAL | apm::MavState::MAV_STATE_EMERGENCY => None,
        _ => return None,
    };
    Some(Sample::Landed(landed))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_average_on_the_circle() {
        let mut b = Bucket::new(0, 0, Some(0.0));
        b.add(Field::Heading, 350.0);
        b.add(Field::Heading, 10.0);
        let h = b.value(Field::Heading.index());
        assert!(!(0.5..=359.5).contains(&h), "{h}");
        b.add(Field::Yaw, 3.1);
        b.add(Field::Yaw, -3.1);
        assert!(b.value(Field::Yaw.index()).abs() > 3.1);
    }

    fn attitude(boot_ms: u32) -> Event {
        Event::Message(TimedMessage {
            recv_us: u64::from(boot_ms) * 1000,
            sysid: 1,
            compid: 1,
            msg: MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: boot_ms,
                ..Default::default()
            }),
        })
    }

    fn gap_marks(events: Vec<Event>) -> Vec<(f64, bool)> {
        let mut a = Assembler::new(AssemblerConfig::default());
        let mut rows = Vec::new();
        for e in events {
            a.push(e, &mut rows);
        }
        a.finish(&mut rows);
        rows.iter().map(|r| (r.t, r.gap_before)).collect()
    }

    #[test]
    fn a_chunked_statustext_is_one_event_and_a_cut_one_is_kept() {
        let text = format!("PreArm: {}end", "compass not calibrated, ".repeat(4));
        let chunk = |c: apm::STATUSTEXT_DATA, ms: u64| {
            Event::Message(TimedMessage {
                recv_us: ms * 1000,
                sysid: 1,
                compid: 1,
                msg: MavMessage::STATUSTEXT(c),
            })
        };
        let chunks = crate::mavlink::statustext::statustext_chunks(
            &text,
            apm::MavSeverity::MAV_SEVERITY_CRITICAL,
            4,
        );
        assert!(chunks.len() > 2);
        let mut events = vec![attitude(1000)];
        events.extend(chunks.iter().cloned().map(|c| chunk(c, 1200)));
        // The same text again, its stream ending after the first chunk.
        events.push(attitude(2000));
        events.push(chunk(chunks[0].clone(), 2100));
        let mut a = Assembler::new(AssemblerConfig::default());
        let mut rows = Vec::new();
        for e in events {
            a.push(e, &mut rows);
        }
        a.finish(&mut rows);
        let texts: Vec<(f64, &str)> = rows
            .iter()
            .flat_map(|r| r.events.iter().map(|e| (r.t, e.text.as_str())))
            .collect();
        let cut = format!("{}[…]", &text[..50]);
        assert_eq!(texts, [(1.0, text.as_str()), (2.0, cut.as_str())]);
    }

    #[test]
    fn a_gap_completes_the_open_row_and_marks_the_next() {
        let gap = || Event::Gap {
            reason: "link dropped".into(),
        };
        let marks = gap_marks(vec![
            attitude(1000),
            attitude(2100),
            attitude(2500),
            gap(),
            attitude(7200),
            attitude(8100),
        ]);
        assert_eq!(
            marks,
            [(1.0, false), (2.0, false), (7.0, true), (8.0, false)]
        );
        // Data from after the gap in the same second: a row of its own, never mixed with
        // what came before the gap.
        let marks = gap_marks(vec![
            attitude(1000),
            attitude(2100),
            gap(),
            attitude(2900),
            attitude(3100),
        ]);
        assert_eq!(
            marks,
            [(1.0, false), (2.0, false), (2.0, true), (3.0, false)]
        );
        // A gap at the very end marks nothing.
        let marks = gap_marks(vec![attitude(1000), attitude(2100), gap()]);
        assert_eq!(marks, [(1.0, false), (2.0, false)]);
    }

    fn attitude_at(boot_ms: u32, recv_ms: u64, roll: f32) -> Event {
        Event::Message(TimedMessage {
            recv_us: recv_ms * 1000,
            sysid: 1,
            compid: 1,
            msg: MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: boot_ms,
                roll,
                ..Default::default()
            }),
        })
    }

    fn rows_of(events: Vec<Event>) -> (Vec<Row>, ClockStats) {
        let mut a = Assembler::new(AssemblerConfig::default());
        let mut rows = Vec::new();
        for e in events {
            a.push(e, &mut rows);
        }
        a.finish(&mut rows);
        (rows, a.clock_stats())
    }

    fn vfr_hud_at(boot_ms: u32, throttle: u16) -> Event {
        Event::Message(TimedMessage {
            recv_us: u64::from(boot_ms) * 1000,
            sysid: 1,
            compid: 1,
            msg: MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
                throttle,
                ..Default::default()
            }),
        })
    }

    #[test]
    fn a_row_carries_a_slower_stream_for_under_a_second_and_then_drops_it() {
        // ATTITUDE at 10 Hz from 100 s; VFR_HUD twice, at 100.05 s and 100.55 s.
        let mut events: Vec<Event> = Vec::new();
        for i in 0..30u32 {
            let ms = 100_000 + i * 100;
            events.push(attitude_at(ms, u64::from(ms), 0.1));
            if i == 0 || i == 5 {
                events.push(vfr_hud_at(ms + 50, 40 + i as u16));
            }
        }
        let mut a = Assembler::new(AssemblerConfig {
            rate_hz: 5.0,
            ..AssemblerConfig::default()
        });
        let mut rows = Vec::new();
        for e in events {
            a.push(e, &mut rows);
        }
        a.finish(&mut rows);
        let throttle: Vec<(f64, Option<f64>)> = rows
            .iter()
            .map(|r| (((r.t * 10.0).round() / 10.0), r.get(Field::Throttle)))
            .collect();
        // The second reading (100.55 s) is in the row of 100.4; the rows that began under
        // a second after it carry it (100.6–101.2); 101.4 is a second after it and is
        // left without.
        let want: Vec<(f64, Option<f64>)> = vec![
            (100.0, Some(40.0)),
            (100.2, Some(40.0)),
            (100.4, Some(45.0)),
            (100.6, Some(45.0)),
            (100.8, Some(45.0)),
            (101.0, Some(45.0)),
            (101.2, Some(45.0)),
            (101.4, None),
            (101.6, None),
            (101.8, None),
            (102.0, None),
            (102.2, None),
            (102.4, None),
            (102.6, None),
            (102.8, None),
        ];
        assert_eq!(throttle, want);
        // At 1 row/s no row is under a second after another: nothing is carried.
        let mut events: Vec<Event> = (0..30u32)
            .map(|i| attitude_at(100_000 + i * 100, u64::from(100_000 + i * 100), 0.1))
            .collect();
        events.insert(1, vfr_hud_at(100_050, 40));
        let (rows, _) = rows_of(events);
        let with: Vec<bool> = rows
            .iter()
            .map(|r| r.get(Field::Throttle).is_some())
            .collect();
        assert_eq!(with, [true, false, false]);
    }

    #[test]
    fn a_stale_message_is_dropped_and_counted_and_the_rows_kept() {
        let clean: Vec<Event> = (0..50u32)
            .map(|i| attitude_at(100_000 + i * 100, 5_000 + u64::from(i) * 100, 0.1))
            .collect();
        let mut spliced = clean.clone();
        spliced.insert(25, attitude_at(20_000, 7_500, 3.0));
        let (want, _) = rows_of(clean);
        let (got, stats) = rows_of(spliced);
        assert_eq!(stats.vehicle_outliers, 1);
        assert_eq!(stats.reboots, 0);
        // Rows hold NaN for missing fields: compared as printed.
        assert_eq!(
            format!("{got:?}"),
            format!("{want:?}"),
            "the outlier's roll of 3 rad is in no row"
        );
    }

    #[test]
    fn a_reboot_is_believed_after_several_messages_and_starts_a_fresh_boot() {
        let mut events: Vec<Event> = (0..30u32)
            .map(|i| attitude_at(100_000 + i * 100, u64::from(i) * 100, 0.2))
            .collect();
        events.extend(
            (0..30u32).map(|i| attitude_at(500 + i * 100, 8_000 + u64::from(i) * 100, -0.2)),
        );
        let (rows, stats) = rows_of(events);
        assert_eq!(stats.reboots, 1);
        assert_eq!(stats.vehicle_outliers, 0);
        let boots: Vec<u32> = rows.iter().map(|r| r.boot).collect();
        let first_new = boots.iter().position(|&b| b == 1).unwrap();
        assert!(boots[..first_new].iter().all(|&b| b == 0));
        let r = &rows[first_new];
        assert!(r.gap_before);
        assert!(r.t > rows[first_new - 1].t, "row time keeps increasing");
        assert_eq!(r.boot_t, 0.0, "rows of the new boot start on its own clock");
        assert_eq!(rows[first_new + 1].boot_t, 1.0);
        // No row holds rolls of both boots.
        for r in &rows {
            let roll = r.get(Field::Roll).unwrap();
            assert!((roll.abs() - 0.2).abs() < 1e-6, "{} at {}", roll, r.t);
        }
    }
}
