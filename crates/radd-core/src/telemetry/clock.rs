//! Clocks that may lie: the vehicle's boot clock (`time_boot_ms`, DataFlash `TimeUS`) and
//! the receiver's (tlog record times, a live link's arrival times).
//!
//! One rule for both, in [`Timeline`]: a reading that does not fit the clock's timeline is
//! not believed on its own. It is held as a candidate; when the next readings agree with
//! the old timeline it was an outlier (dropped and counted), when [`CONFIRM`] readings in
//! a row agree with it the clock really jumped (a reboot, a forward jump after a lost
//! stretch). One stale message, one record days ahead, one flipped timestamp bit are
//! outliers; a reboot is many messages on a new clock.
//!
//! [`VehicleClock`] builds the row clock on top: kept increasing across reboots (each
//! reboot starts a new boot number), and following the receiver's clock while the
//! vehicle's is frozen (messages flowing, their stamps stuck).

/// Readings in a row that must agree before a jump is believed.
pub const CONFIRM: u32 = 3;
/// How far a vehicle-clock reading may fall behind the latest one and still be on the
/// timeline. Messages of one component arrive in their stamps' order (every fixture
/// flight: 0 ms behind); a reading further back is a stale message or a reboot.
pub const VEHICLE_BEHIND_S: f64 = 2.0;
/// How far a vehicle-clock reading may run ahead of the receiver's elapsed time since the
/// latest one (a radio delivering a buffered burst): the fixtures stay within 0.73 s.
pub const VEHICLE_AHEAD_S: f64 = 2.0;
/// The receiver's clock never runs backwards (tlog records are written in arrival order,
/// live arrival times are monotonic); this only absorbs rounding.
pub const RECEIVER_BEHIND_S: f64 = 0.5;
/// A receiver clock step forward beyond this needs corroboration (a recording paused,
/// one record's timestamp damaged); shorter ones are time passing.
pub const RECEIVER_AHEAD_S: f64 = 30.0;
/// Receiver time with the vehicle's clock standing still while its messages keep coming,
/// after which the vehicle's clock counts as frozen.
pub const FROZEN_AFTER_S: f64 = 2.0;
/// Readings that must arrive with the same stamp before a still clock counts as frozen
/// (a silent vehicle is not a frozen clock).
const FROZEN_MIN_READINGS: u32 = 5;
/// Receiver time with the vehicle's clock standing still after which messages are held
/// until it moves again (they go in the row of their stamp) or counts as frozen (they go
/// by their arrival times): so the rows of a freeze are cut where its messages arrived.
pub const STILL_HOLD_S: f64 = 0.5;

/// What a reading did to a [`Timeline`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// On the timeline.
    Accepted,
    /// Off the timeline: held until later readings decide.
    Held,
    /// The held readings (`outliers` of them) were outliers; this reading is on the
    /// timeline.
    Rejected { outliers: u32 },
    /// The held readings were outliers, and this reading, off the timeline too, is held
    /// in their place.
    Replaced { outliers: u32 },
    /// Not a number: never on any timeline; whatever is held stays held.
    Ignored,
    /// The held readings and this one agree: the clock jumped from `from` (the latest
    /// reading before; `None` for the first timeline) to the readings' timeline, whose
    /// earliest reading is `to`.
    Jumped { from: Option<f64>, to: f64 },
}

/// How far off the timeline a reading may be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    pub behind: f64,
    /// Ahead of the latest reading, beyond the reference's elapsed time when there is one.
    pub ahead: f64,
}

impl Tolerance {
    pub const VEHICLE: Tolerance = Tolerance {
        behind: VEHICLE_BEHIND_S,
        ahead: VEHICLE_AHEAD_S,
    };
    pub const RECEIVER: Tolerance = Tolerance {
        behind: RECEIVER_BEHIND_S,
        ahead: RECEIVER_AHEAD_S,
    };
}

#[derive(Debug, Clone, Copy)]
struct Track {
    /// Latest reading.
    last: f64,
    /// Reference time when `last` was reached.
    at_ref: Option<f64>,
}

impl Track {
    fn new(r: f64, reference: Option<f64>) -> Track {
        Track {
            last: r,
            at_ref: reference,
        }
    }

    fn fits(&self, r: f64, reference: Option<f64>, tol: Tolerance) -> bool {
        let elapsed = match (self.at_ref, reference) {
            (Some(a), Some(b)) => (b - a).max(0.0),
            _ => 0.0,
        };
        r >= self.last - tol.behind && r <= self.last + tol.ahead + elapsed
    }

    fn advance(&mut self, r: f64, reference: Option<f64>) {
        if r > self.last {
            self.last = r;
            self.at_ref = reference;
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    track: Track,
    first: f64,
    count: u32,
}

/// A clock's readings, filtered: outliers held and dropped, jumps believed only when
/// [`CONFIRM`] readings agree. `reference` is an independent clock read at the same
/// moment (the receiver's, for the vehicle's), which lets a reading run ahead by as much
/// time as has passed on it.
#[derive(Debug, Clone)]
pub struct Timeline {
    tolerance: Tolerance,
    track: Option<Track>,
    candidate: Option<Candidate>,
}

impl Timeline {
    pub fn new(tolerance: Tolerance) -> Timeline {
        Timeline {
            tolerance,
            track: None,
            candidate: None,
        }
    }

    /// The latest reading on the timeline.
    pub fn last(&self) -> Option<f64> {
        self.track.map(|t| t.last)
    }

    /// Readings held, waiting for a decision.
    pub fn held(&self) -> u32 {
        self.candidate.map_or(0, |c| c.count)
    }

    pub fn observe(&mut self, r: f64, reference: Option<f64>) -> Verdict {
        let tol = self.tolerance;
        if !r.is_finite() {
            return Verdict::Ignored;
        }
        if let Some(track) = self.track.as_mut() {
            if track.fits(r, reference, tol) {
                track.advance(r, reference);
                return match self.candidate.take() {
                    Some(c) => Verdict::Rejected { outliers: c.count },
                    None => Verdict::Accepted,
                };
            }
        }
        // Without a second clock, a stretch in which the writer logged only now and then
        // (a DataFlash log between flights: a parameter set, a message) runs ahead reading
        // by reading: readings that keep going forward from a jump ahead confirm it as
        // readings that agree do. A damaged stamp far ahead is followed by readings on the
        // old timeline, not by later ones.
        let quiet_stretch = |c: &Candidate| {
            reference.is_none() && self.track.is_some_and(|t| c.first > t.last) && r >= c.track.last
        };
        match self.candidate.as_mut() {
            Some(c) if c.track.fits(r, reference, tol) || quiet_stretch(c) => {
                c.track.advance(r, reference);
                c.first = c.first.min(r);
                c.count += 1;
                if c.count >= CONFIRM {
                    let c = *c;
                    self.candidate = None;
                    let from = self.track.map(|t| t.last);
                    self.track = Some(c.track);
                    return Verdict::Jumped { from, to: c.first };
                }
                Verdict::Held
            }
            Some(c) => {
                let outliers = c.count;
                *c = Candidate {
                    track: Track::new(r, reference),
                    first: r,
                    count: 1,
                };
                Verdict::Replaced { outliers }
            }
            None => {
                self.candidate = Some(Candidate {
                    track: Track::new(r, reference),
                    first: r,
                    count: 1,
                });
                Verdict::Held
            }
        }
    }

    /// The stream ended with readings held. With no timeline yet they are the only clock
    /// there is and are believed; otherwise too few agreed to believe a jump: outliers.
    pub fn finish(&mut self) -> Option<Verdict> {
        let c = self.candidate.take()?;
        Some(match self.track {
            None => {
                self.track = Some(c.track);
                Verdict::Jumped {
                    from: None,
                    to: c.first,
                }
            }
            Some(_) => Verdict::Rejected { outliers: c.count },
        })
    }

    /// Believes the held readings now (too much is waiting behind them to wait longer).
    pub fn force(&mut self) -> Option<Verdict> {
        let c = self.candidate.take()?;
        let from = self.track.map(|t| t.last);
        self.track = Some(c.track);
        Some(Verdict::Jumped { from, to: c.first })
    }
}

/// What the vehicle clock made of a reading, for the assembler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tick {
    /// The reading is on the clock: its row time.
    At(f64),
    /// Held: wait for later readings.
    Held,
    /// The held readings were outliers (dropped); this reading is at the row time given.
    Dropped { outliers: u32, at: f64 },
    /// The held readings were outliers; this one is held in their place.
    DroppedAndHeld { outliers: u32 },
    /// This reading is no time at all: dropped.
    Ignored,
    /// The clock stands still while readings come: hold this and what follows until it
    /// moves or counts as frozen.
    Still,
    /// The clock froze: what was held and what follows go by receiver time.
    Froze,
    /// The vehicle rebooted: a new boot starts (row times go on increasing).
    Rebooted,
    /// The clock jumped ahead: data between was lost.
    JumpedAhead { seconds: f64 },
    /// The first readings agreed: the clock starts.
    Started,
}

/// The row clock: the vehicle's boot clock, filtered by [`Timeline`], kept increasing
/// across reboots, and carried on the receiver's clock while the vehicle's is frozen.
#[derive(Debug, Clone)]
pub struct VehicleClock {
    timeline: Timeline,
    /// Row time = boot time + offset (the offset grows at each reboot).
    offset: f64,
    now: Option<f64>,
    boot: u32,
    /// Receiver time when the boot clock last moved forward, and readings since.
    still_since: Option<f64>,
    still_readings: u32,
    /// Standing still for [`STILL_HOLD_S`], not frozen yet.
    still: bool,
    /// While frozen: (row time, receiver time) when the freeze began.
    frozen: Option<(f64, f64)>,
    /// Receiver time of the latest reading.
    last_ref: Option<f64>,
    /// Row period: a new boot's offset is a whole number of rows, so its rows start on
    /// whole seconds of its own clock.
    period: f64,
}

impl Default for VehicleClock {
    fn default() -> Self {
        VehicleClock::new(1.0)
    }
}

impl VehicleClock {
    /// `period`: the row period (s).
    pub fn new(period: f64) -> VehicleClock {
        VehicleClock {
            period: if period.is_finite() && period > 0.0 {
                period
            } else {
                1.0
            },
            timeline: Timeline::new(Tolerance::VEHICLE),
            offset: 0.0,
            now: None,
            boot: 0,
            still_since: None,
            still_readings: 0,
            still: false,
            frozen: None,
            last_ref: None,
        }
    }

    /// The latest row time.
    pub fn now(&self) -> Option<f64> {
        self.now
    }

    /// Which boot of the vehicle the clock is in (0: the first seen).
    pub fn boot(&self) -> u32 {
        self.boot
    }

    /// Seconds since the current boot on the vehicle's own clock; `None` while it is
    /// frozen or unknown.
    pub fn boot_time(&self) -> Option<f64> {
        if self.frozen.is_some() {
            return None;
        }
        self.now.map(|n| n - self.offset)
    }

    /// The latest boot-clock reading believed (the vehicle's own time).
    pub fn boot_reading(&self) -> Option<f64> {
        self.timeline.last()
    }

    pub fn is_frozen(&self) -> bool {
        self.frozen.is_some()
    }

    /// Readings held, waiting for later ones to say whether the clock jumped, or whether
    /// a still clock is frozen.
    pub fn holding(&self) -> bool {
        self.timeline.held() > 0 || self.still
    }

    /// Row time of a message with boot-clock reading `boot` (if it has one) that arrived
    /// at receiver time `recv`: by its arrival while the clock is frozen, else by its
    /// stamp (never before the latest row time), else the latest row time.
    pub fn time_for(&self, boot: Option<f64>, recv: Option<f64>) -> Option<f64> {
        if let (Some((t0, r0)), Some(r)) = (self.frozen, recv) {
            return Some(t0 + (r - r0).max(0.0));
        }
        match boot {
            Some(b) => Some(self.time_of(b)),
            None => self.now,
        }
    }

    /// Row time minus boot time in the current boot; `None` while frozen.
    pub fn offset(&self) -> Option<f64> {
        self.frozen.is_none().then_some(self.offset)
    }

    /// Row time of a boot-clock reading on the current timeline (for readings that were
    /// held and are now believed), never before the latest row time.
    pub fn time_of(&self, boot_s: f64) -> f64 {
        let t = boot_s + self.offset;
        self.now.map_or(t, |n| n.max(t))
    }

    /// Sets the row time directly (the receiver's clock, when the stream has no vehicle
    /// clock at all).
    pub fn set_now(&mut self, t: f64) {
        self.now = Some(self.now.map_or(t, |n| n.max(t)));
    }

    /// One boot-clock reading (s) at receiver time `reference` (s; `None` when there is
    /// no independent receiver clock, as in a DataFlash log).
    pub fn observe(&mut self, boot_s: f64, reference: Option<f64>) -> Tick {
        let before = self.timeline.last();
        let verdict = self.timeline.observe(boot_s, reference);
        match verdict {
            Verdict::Accepted => {
                let was_frozen = self.frozen.is_some();
                self.moved(before, reference);
                if !was_frozen && self.frozen.is_some() {
                    return Tick::Froze;
                }
                if self.still {
                    return Tick::Still;
                }
                Tick::At(self.advance(boot_s, reference))
            }
            Verdict::Rejected { outliers } => {
                self.moved(before, reference);
                Tick::Dropped {
                    outliers,
                    at: self.advance(boot_s, reference),
                }
            }
            Verdict::Held => Tick::Held,
            Verdict::Replaced { outliers } => Tick::DroppedAndHeld { outliers },
            Verdict::Ignored => Tick::Ignored,
            Verdict::Jumped { from, to } => self.jumped(from, to, reference),
        }
    }

    /// The stream ended: decides what is still held.
    pub fn finish(&mut self) -> Option<Tick> {
        match self.timeline.finish()? {
            Verdict::Jumped { from, to } => Some(self.jumped(from, to, self.last_ref)),
            Verdict::Rejected { outliers } => Some(Tick::Dropped {
                outliers,
                at: self.now.unwrap_or(0.0),
            }),
            _ => None,
        }
    }

    /// Believes what is held now (a clock standing still counts as frozen).
    pub fn force(&mut self) -> Option<Tick> {
        if self.still {
            self.still = false;
            let r0 = self.still_since.or(self.last_ref).unwrap_or(0.0);
            self.frozen = Some((self.now.unwrap_or(0.0), r0));
            return Some(Tick::Froze);
        }
        match self.timeline.force()? {
            Verdict::Jumped { from, to } => Some(self.jumped(from, to, self.last_ref)),
            _ => None,
        }
    }

    fn jumped(&mut self, from: Option<f64>, to: f64, reference: Option<f64>) -> Tick {
        let Some(from) = from else {
            self.offset = 0.0;
            self.now = None;
            self.still_since = reference;
            self.last_ref = reference;
            self.advance(to, reference);
            return Tick::Started;
        };
        self.frozen = None;
        self.still = false;
        self.still_since = reference;
        self.still_readings = 0;
        if to < from {
            let now = self.now.unwrap_or(from + self.offset);
            // The reboot took at least one row; on a receiver clock, as long as it took.
            let took = match (self.last_ref, reference) {
                (Some(a), Some(b)) => (b - a).max(1.0),
                _ => 1.0,
            };
            self.offset = ((now + took - to) / self.period).ceil() * self.period;
            self.boot += 1;
            self.last_ref = reference;
            self.now = Some(to + self.offset);
            Tick::Rebooted
        } else {
            self.last_ref = reference;
            let before = self.now;
            let t = self.advance(to, reference);
            Tick::JumpedAhead {
                seconds: t - before.unwrap_or(t),
            }
        }
    }

    /// Tracks whether the boot clock stands still while readings keep coming.
    fn moved(&mut self, before: Option<f64>, reference: Option<f64>) {
        self.last_ref = reference.or(self.last_ref);
        let Some(r) = reference else {
            return;
        };
        let advanced = match (before, self.timeline.last()) {
            (Some(b), Some(a)) => a > b,
            _ => true,
        };
        if advanced {
            if let Some((t0, r0)) = self.frozen.take() {
                // The clock runs again: row time goes on from where the receiver's took
                // it, whatever the vehicle's clock now says.
                let now = t0 + (r - r0).max(0.0);
                let boot = self.timeline.last().unwrap_or(0.0);
                if boot + self.offset < now - VEHICLE_BEHIND_S {
                    self.offset = ((now - boot) / self.period).ceil() * self.period;
                }
            }
            self.still_since = Some(r);
            self.still_readings = 0;
            self.still = false;
            return;
        }
        self.still_readings += 1;
        let since = *self.still_since.get_or_insert(r);
        if self.frozen.is_some() {
            return;
        }
        if r - since >= FROZEN_AFTER_S && self.still_readings >= FROZEN_MIN_READINGS {
            // Row time when the stamp stopped, and the receiver's time then.
            let t = self.now.unwrap_or(0.0);
            self.still = false;
            self.frozen = Some((t, since));
        } else if r - since >= STILL_HOLD_S {
            self.still = true;
        }
    }

    /// Moves the row clock to a reading's time: its stamp, or while frozen its arrival.
    fn advance(&mut self, boot_s: f64, reference: Option<f64>) -> f64 {
        let t = self
            .time_for(Some(boot_s), reference)
            .unwrap_or(boot_s + self.offset);
        self.set_now(t);
        self.now.unwrap_or(t)
    }
}

/// The receiver's clock, filtered by [`Timeline`]: a record whose time is off is given
/// the latest good time instead (its message is fine; only its stamp is not).
#[derive(Debug, Clone)]
pub struct ReceiverClock {
    timeline: Timeline,
    now: Option<f64>,
    /// Readings dropped as outliers so far.
    pub outliers: u64,
}

impl Default for ReceiverClock {
    fn default() -> Self {
        ReceiverClock::new()
    }
}

/// What a receiver-clock reading did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Received {
    /// The time to use for the record.
    At(f64),
    /// The clock jumped (by `seconds`, negative: back): time before it and after it do
    /// not compare.
    Jumped { at: f64, seconds: f64 },
}

impl ReceiverClock {
    pub fn new() -> ReceiverClock {
        ReceiverClock {
            timeline: Timeline::new(Tolerance::RECEIVER),
            now: None,
            outliers: 0,
        }
    }

    pub fn now(&self) -> Option<f64> {
        self.now
    }

    /// One record time (s); returns the time to use for it.
    pub fn observe(&mut self, r: f64) -> Received {
        let verdict = self.timeline.observe(r, None);
        match verdict {
            Verdict::Accepted | Verdict::Held | Verdict::Jumped { from: None, .. } => {}
            Verdict::Rejected { outliers } | Verdict::Replaced { outliers } => {
                self.outliers += u64::from(outliers);
            }
            Verdict::Ignored => self.outliers += 1,
            Verdict::Jumped { from: Some(_), .. } => {
                let before = self.now.unwrap_or(r);
                let at = self.timeline.last().unwrap_or(r);
                self.now = Some(at);
                return Received::Jumped {
                    at,
                    seconds: at - before,
                };
            }
        }
        match verdict {
            Verdict::Accepted | Verdict::Rejected { .. } => {
                let t = self.timeline.last().unwrap_or(r);
                self.now = Some(self.now.map_or(t, |n| n.max(t)));
            }
            Verdict::Jumped { from: None, .. } => {
                self.now = Some(self.timeline.last().unwrap_or(r));
            }
            _ => {}
        }
        // Held readings take the latest good time; before any, their own.
        Received::At(self.now.unwrap_or(r))
    }

    /// The stream ended: what is held was too little to believe a jump.
    pub fn finish(&mut self) {
        if let Some(Verdict::Rejected { outliers }) = self.timeline.finish() {
            self.outliers += u64::from(outliers);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(tl: &mut Timeline, readings: &[f64]) -> Vec<Verdict> {
        readings.iter().map(|&r| tl.observe(r, None)).collect()
    }

    #[test]
    fn one_outlier_is_dropped_and_the_timeline_kept() {
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        let v = run(&mut tl, &[10.0, 10.1, 10.2, 10.3, 90.0, 10.4, 10.5]);
        assert_eq!(v[3], Verdict::Accepted);
        assert_eq!(v[4], Verdict::Held);
        assert_eq!(v[5], Verdict::Rejected { outliers: 1 });
        assert_eq!(tl.last(), Some(10.5));
        // A stale one (far back) is the same.
        let v = run(&mut tl, &[1.0, 10.6]);
        assert_eq!(v, [Verdict::Held, Verdict::Rejected { outliers: 1 }]);
    }

    #[test]
    fn a_jump_needs_readings_that_agree() {
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        run(&mut tl, &[100.0, 100.1, 100.2]);
        let v = run(&mut tl, &[0.5, 0.6, 0.7, 0.8]);
        assert_eq!(
            v,
            [
                Verdict::Held,
                Verdict::Held,
                Verdict::Jumped {
                    from: Some(100.2),
                    to: 0.5
                },
                Verdict::Accepted
            ]
        );
    }

    #[test]
    fn the_first_reading_is_not_believed_alone() {
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        let v = run(&mut tl, &[21.0, 101.0, 101.1, 101.2]);
        assert_eq!(v[0], Verdict::Held);
        assert_eq!(v[1], Verdict::Replaced { outliers: 1 });
        assert_eq!(
            v[3],
            Verdict::Jumped {
                from: None,
                to: 101.0
            }
        );
        // A stream with a single reading still has a clock at its end.
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        tl.observe(5.0, None);
        assert_eq!(
            tl.finish(),
            Some(Verdict::Jumped {
                from: None,
                to: 5.0
            })
        );
    }

    #[test]
    fn without_a_reference_readings_that_keep_going_ahead_confirm_a_jump() {
        // A DataFlash log between flights: a record every 30 s.
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        let v = run(&mut tl, &[10.0, 10.1, 10.2, 40.0, 70.0, 100.0, 130.0]);
        assert_eq!(v[3..5], [Verdict::Held, Verdict::Held]);
        assert_eq!(
            v[5],
            Verdict::Jumped {
                from: Some(10.2),
                to: 40.0
            }
        );
        assert_eq!(v[6], Verdict::Held);
        // One stamp far ahead and then the old timeline: an outlier still.
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        let v = run(&mut tl, &[10.0, 10.1, 10.2, 9e5, 10.3]);
        assert_eq!(v[4], Verdict::Rejected { outliers: 1 });
        // With the receiver's clock standing still, readings 30 s apart are not time passing.
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        for r in [10.0, 10.1, 10.2] {
            tl.observe(r, Some(0.0));
        }
        assert_eq!(tl.observe(40.0, Some(0.0)), Verdict::Held);
        assert_eq!(
            tl.observe(70.0, Some(0.0)),
            Verdict::Replaced { outliers: 1 }
        );
    }

    #[test]
    fn a_reference_lets_readings_run_ahead_by_the_time_passed() {
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        for (i, r) in [10.0, 10.1, 10.2].iter().enumerate() {
            tl.observe(*r, Some(i as f64 * 0.1));
        }
        // 40 s of silence on both clocks: on the timeline.
        assert_eq!(tl.observe(50.3, Some(40.3)), Verdict::Accepted);
        // 40 s ahead on the vehicle's clock alone: held.
        assert_eq!(tl.observe(90.4, Some(40.4)), Verdict::Held);
    }

    #[test]
    fn garbage_readings_are_never_believed() {
        let mut tl = Timeline::new(Tolerance::VEHICLE);
        run(&mut tl, &[1.0, 1.1, 1.2]);
        assert_eq!(tl.observe(f64::NAN, None), Verdict::Ignored);
        assert_eq!(tl.last(), Some(1.2));
    }

    fn clock_run(c: &mut VehicleClock, readings: &[(f64, f64)]) -> Vec<Tick> {
        readings
            .iter()
            .map(|&(b, r)| c.observe(b, Some(r)))
            .collect()
    }

    #[test]
    fn reboot_keeps_time_increasing_and_counts_the_boot() {
        let mut c = VehicleClock::new(1.0);
        clock_run(&mut c, &[(100.0, 0.0), (100.1, 0.1), (100.2, 0.2)]);
        assert_eq!(c.boot(), 0);
        let t = clock_run(&mut c, &[(2.0, 5.0), (2.1, 5.1), (2.2, 5.2)]);
        assert_eq!(t[2], Tick::Rebooted);
        assert_eq!(c.boot(), 1);
        let now = c.now().unwrap();
        assert!(
            now > 100.2 + 4.0,
            "{now}: the reboot took 5 s of receiver time"
        );
        assert!((c.boot_time().unwrap() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_frozen_clock_follows_the_receiver() {
        let mut c = VehicleClock::new(1.0);
        let mut readings: Vec<(f64, f64)> = (0..30)
            .map(|i| (10.0 + f64::from(i) * 0.1, f64::from(i) * 0.1))
            .collect();
        // Stuck at 12.9 for 10 s of receiver time, messages at 10 Hz.
        readings.extend((30..130).map(|i| (12.9, f64::from(i) * 0.1)));
        clock_run(&mut c, &readings);
        assert!(c.is_frozen());
        let now = c.now().unwrap();
        assert!((now - (10.0 + 12.9)).abs() < 0.2, "{now}");
        assert_eq!(c.boot_time(), None);
        // It runs again at the real time: no jump, no reboot.
        let t = clock_run(&mut c, &[(23.1, 13.1), (23.2, 13.2)]);
        assert_eq!(t, [Tick::At(23.1), Tick::At(23.2)]);
        assert!(!c.is_frozen());
    }

    #[test]
    fn the_receiver_clock_drops_a_flipped_bit_and_keeps_real_jumps() {
        let mut rc = ReceiverClock::new();
        let base = 1.7e9;
        for i in 0..5 {
            assert_eq!(
                rc.observe(base + f64::from(i)),
                Received::At(base + f64::from(i))
            );
        }
        let flipped = base + 2f64.powi(50) / 1e6;
        assert_eq!(rc.observe(flipped), Received::At(base + 4.0));
        assert_eq!(rc.observe(base + 5.0), Received::At(base + 5.0));
        assert_eq!(rc.outliers, 1);
        // A recording paused for an hour: a jump, after corroboration.
        let later = base + 3600.0;
        rc.observe(later);
        rc.observe(later + 0.1);
        assert!(matches!(rc.observe(later + 0.2), Received::Jumped { .. }));
        assert_eq!(rc.now(), Some(later + 0.2));
    }
}
