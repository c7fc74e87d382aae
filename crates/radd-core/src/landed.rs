//! Whether the vehicle is on the ground, for every row: what the autopilot said
//! (EXTENDED_SYS_STATE, ArduCopter's HEARTBEAT `system_status`, DataFlash LAND_COMPLETE /
//! NOT_LANDED events — the assembler carries it into the row's `landed`), else the height
//! above where the vehicle armed. Decided online, from this row and earlier ones, so the
//! phase tracker and every rule guard can ask [`Row::airborne`].

use crate::telemetry::row::GroundTransition;
use crate::telemetry::{Field, Row};
use crate::vehicle::VehicleKind;

/// Height above the arming height that means the vehicle has left the ground.
pub const LIFTOFF_HEIGHT_M: f64 = 1.0;
/// Slower than this, up or down, is standing still.
const STILL_CLIMB: f64 = 0.3;
/// How long a vehicle that climbed by height must stay low and still to be taken as
/// landed, s (two 1-s rows).
const TOUCHDOWN_S: f64 = 2.0;
/// Throttle at or below this (%) is the motors at idle: a copter hovering near the ground
/// needs its hover throttle (20–50 %), one that has touched down drops to idle
/// (ArduCopter's own land detector also requires the throttle at its minimum).
const IDLE_THROTTLE_PCT: f64 = 15.0;

#[derive(Debug, Default)]
pub struct LandedTracker {
    /// Altitude at the first armed row of this arming.
    arm_alt: Option<f64>,
    /// The stream has shown the vehicle disarmed, so its armings began in it.
    seen_disarmed: bool,
    /// Flying, as far as the height says.
    airborne: bool,
    /// How long the vehicle has been low and still, s.
    low_s: f64,
    last_t: Option<f64>,
}

impl LandedTracker {
    pub fn new() -> LandedTracker {
        LandedTracker::default()
    }

    /// Forgets the arming (a disarm, or a reboot: the next arming starts afresh).
    pub fn reset(&mut self) {
        *self = LandedTracker {
            last_t: self.last_t,
            seen_disarmed: self.seen_disarmed,
            ..LandedTracker::default()
        };
    }

    /// Fills the row's `landed` where the source did not say, and keeps the height
    /// state in step with what the source said where it did. A vehicle that does not fly
    /// (a submarine, a boat, a rover) is "off the ground" — under way — while armed.
    /// Also marks the rows between the ground and the air ([`GroundTransition`]).
    pub fn update(&mut self, row: &mut Row, kind: VehicleKind) {
        self.place(row, kind);
        row.transition = if kind.flies() {
            self.transition(row)
        } else {
            None
        };
    }

    /// Whether the landed state the row now carries is not yet what its motors and height
    /// say: low with idle motors while flying, or above idle while on the ground.
    fn transition(&self, row: &Row) -> Option<GroundTransition> {
        // A phase the input gave (the paper's CSV) is not the land detector's.
        if row.phase_given || row.armed == Some(false) || self.arm_alt.is_none() {
            return None;
        }
        let idle = Self::idle(row)?;
        let low = row
            .get(Field::RelativeAlt)
            .or_else(|| row.get(Field::AltMsl))
            .zip(self.arm_alt)
            .is_some_and(|(alt, base)| alt - base < LIFTOFF_HEIGHT_M);
        match row.get(Field::Landed)? {
            l if l == 0.0 && low && idle => Some(GroundTransition::TouchingDown),
            l if l != 0.0 && !idle => Some(GroundTransition::LiftingOff),
            _ => None,
        }
    }

    fn place(&mut self, row: &mut Row, kind: VehicleKind) {
        let span = crate::phase::row_span(row.t, self.last_t);
        self.last_t = Some(row.t);
        let said = row.get(Field::Landed);
        if !kind.flies() {
            if let (None, Some(armed)) = (said, row.armed) {
                row.set(Field::Landed, if armed { 0.0 } else { 1.0 });
            }
            return;
        }
        match row.armed {
            Some(true) => {}
            Some(false) => {
                self.reset();
                self.seen_disarmed = true;
                // Disarmed motors do not fly: ArduPilot sets land_complete on disarm.
                if said.is_none() {
                    row.set(Field::Landed, 1.0);
                }
                return;
            }
            // Unknown after a break in the stream (until the next HEARTBEAT): an arming
            // seen before it still places the vehicle by its height.
            None if self.arm_alt.is_some() => {}
            None => return,
        }
        let relative_alt = row.get(Field::RelativeAlt);
        let alt = relative_alt.or_else(|| row.get(Field::AltMsl));
        if self.arm_alt.is_none() {
            // A stream that begins armed may have joined the flight at any height (a link
            // connected in the air, a log cut from a flight). The height above home is
            // then the height above where the vehicle armed: ArduPilot sets home at
            // arming.
            self.arm_alt = match relative_alt {
                Some(_) if !self.seen_disarmed => Some(0.0),
                _ => alt,
            };
        }
        if let Some(landed) = said {
            self.airborne = landed == 0.0;
            self.low_s = 0.0;
            return;
        }
        let (Some(alt), Some(base)) = (alt, self.arm_alt) else {
            // A row without a height reading (a lost or slower position stream) is where
            // the last height put the vehicle; before any height, nothing is known.
            if self.arm_alt.is_some() {
                row.set(Field::Landed, if self.airborne { 0.0 } else { 1.0 });
            }
            return;
        };
        let height = alt - base;
        let climb = row
            .get(Field::Climb)
            .or_else(|| row.get(Field::Vz).map(|v| -v))
            .unwrap_or(0.0);
        if !self.airborne {
            if height > LIFTOFF_HEIGHT_M {
                self.airborne = true;
                self.low_s = 0.0;
            }
        } else if height < LIFTOFF_HEIGHT_M && Self::still(row, climb) {
            self.low_s += span;
            let idle = Self::idle(row) == Some(true);
            // Idle motors low down are a touch-down at once; a still climb rate alone
            // also fits a hover, so it must last.
            if idle || self.low_s >= TOUCHDOWN_S {
                self.airborne = false;
                self.low_s = 0.0;
            }
        } else {
            self.low_s = 0.0;
        }
        row.set(Field::Landed, if self.airborne { 0.0 } else { 1.0 });
    }

    /// Whether the motors are at idle; `None` without a throttle.
    fn idle(row: &Row) -> Option<bool> {
        row.get(Field::Throttle).map(|t| t <= IDLE_THROTTLE_PCT)
    }

    /// Not flying, as far as one row shows: the motors at idle where the throttle is
    /// known (a low hover holds its climb rate at 0 too), else standing still.
    fn still(row: &Row, climb: f64) -> bool {
        Self::idle(row).unwrap_or(climb.abs() < STILL_CLIMB)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, armed: Option<bool>, alt: f64, climb: f64) -> Row {
        let mut r = Row::empty(t);
        r.armed = armed;
        r.set(Field::RelativeAlt, alt);
        r.set(Field::Climb, climb);
        r
    }

    #[test]
    fn height_above_the_arming_height_says_flying() {
        let mut t = LandedTracker::new();
        let mut seen = Vec::new();
        for (i, (armed, alt, climb)) in [
            (Some(false), 5.0, 0.0),
            (Some(true), 5.0, 0.0),
            (Some(true), 5.5, 0.5),
            (Some(true), 7.0, 1.5),
            (Some(true), 15.0, 0.0),
            (Some(true), 5.5, -0.1),
            (Some(true), 5.4, 0.0),
            (Some(true), 5.4, 0.0),
        ]
        .into_iter()
        .enumerate()
        {
            let mut r = row(i as f64, armed, alt, climb);
            t.update(&mut r, VehicleKind::Multirotor);
            seen.push((r.get(Field::Landed), r.airborne()));
        }
        let landed: Vec<_> = seen.iter().map(|s| s.0).collect();
        assert_eq!(
            landed,
            [1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0].map(Some).to_vec()
        );
    }

    #[test]
    fn what_the_autopilot_said_wins() {
        let mut t = LandedTracker::new();
        let mut r = row(0.0, Some(true), 0.0, 0.0);
        r.set(Field::Landed, 0.0);
        t.update(&mut r, VehicleKind::Multirotor);
        assert!(r.airborne());
        // The autopilot's state is hidden (a failsafe): the height takes over from flying.
        let mut r = row(1.0, Some(true), 0.2, 0.0);
        t.update(&mut r, VehicleKind::Multirotor);
        assert!(r.airborne(), "one low row is not a touch-down");
        let mut r = row(2.0, Some(true), 0.2, 0.0);
        t.update(&mut r, VehicleKind::Multirotor);
        assert!(!r.airborne());
    }

    #[test]
    fn a_row_without_a_height_is_where_the_last_height_put_the_vehicle() {
        let mut t = LandedTracker::new();
        let mut seen = Vec::new();
        for (i, alt) in [Some(5.0), Some(5.0), Some(9.0), None, Some(9.1), None]
            .into_iter()
            .enumerate()
        {
            let mut r = Row::empty(i as f64);
            r.armed = Some(i > 0);
            if let Some(a) = alt {
                r.set(Field::RelativeAlt, a);
            }
            t.update(&mut r, VehicleKind::Multirotor);
            seen.push(r.get(Field::Landed));
        }
        assert_eq!(seen, [1.0, 1.0, 0.0, 0.0, 0.0, 0.0].map(Some).to_vec());
        // Before any height, nothing is known.
        let mut t = LandedTracker::new();
        let mut r = Row::empty(0.0);
        r.armed = Some(true);
        t.update(&mut r, VehicleKind::Multirotor);
        assert_eq!(r.get(Field::Landed), None);
    }

    #[test]
    fn rows_between_ground_and_air_are_marked_while_the_autopilot_lags() {
        use GroundTransition::{LiftingOff, TouchingDown};
        let mut t = LandedTracker::new();
        let mut seen = Vec::new();
        // (autopilot's landed, height, throttle %): armed idle on the ground, spooling up
        // before the autopilot says airborne, climbing, hovering low, touching down (idle
        // while the autopilot still says flying), then landed.
        for (i, (landed, alt, throttle)) in [
            (1.0, 0.0, 0.0),
            (1.0, 0.0, 45.0),
            (0.0, 0.4, 60.0),
            (0.0, 0.5, 35.0),
            (0.0, 0.0, 5.0),
            (1.0, 0.0, 0.0),
        ]
        .into_iter()
        .enumerate()
        {
            let mut r = row(i as f64, Some(true), alt, 0.0);
            r.set(Field::Landed, landed);
            r.set(Field::Throttle, throttle);
            t.update(&mut r, VehicleKind::Multirotor);
            seen.push(r.transition);
        }
        assert_eq!(
            seen,
            [None, Some(LiftingOff), None, None, Some(TouchingDown), None]
        );
        // Disarmed motors, and a phase the input gave, are no transition.
        let mut r = row(9.0, Some(false), 0.0, 0.0);
        r.set(Field::Throttle, 45.0);
        t.update(&mut r, VehicleKind::Multirotor);
        assert_eq!(r.transition, None);
        let mut t = LandedTracker::new();
        let mut r = row(0.0, Some(true), 20.0, 0.0);
        r.set(Field::Throttle, 40.0);
        r.phase_given = true;
        t.update(&mut r, VehicleKind::Multirotor);
        assert_eq!(r.transition, None);
    }

    #[test]
    fn a_stream_that_begins_armed_is_placed_by_the_height_above_home() {
        // Joined in the air: 70 m above home is flying from the first row.
        let mut t = LandedTracker::new();
        let mut r = row(0.0, Some(true), 70.0, -1.5);
        t.update(&mut r, VehicleKind::Multirotor);
        assert!(r.airborne());
        // Joined on the ground, armed: home is where it stands.
        let mut t = LandedTracker::new();
        let mut seen = Vec::new();
        for (i, alt) in [0.1, 0.2, 3.0].into_iter().enumerate() {
            let mut r = row(i as f64, Some(true), alt, 0.0);
            t.update(&mut r, VehicleKind::Multirotor);
            seen.push(r.airborne());
        }
        assert_eq!(seen, [false, false, true]);
        // An arming the stream saw begin is placed by the height it armed at.
        let mut t = LandedTracker::new();
        let mut seen = Vec::new();
        for (i, (armed, alt)) in [(false, 70.0), (true, 70.0), (true, 70.5)]
            .into_iter()
            .enumerate()
        {
            let mut r = row(i as f64, Some(armed), alt, 0.0);
            t.update(&mut r, VehicleKind::Multirotor);
            seen.push(r.airborne());
        }
        assert_eq!(seen, [false, false, false]);
    }

    #[test]
    fn unknown_armed_state_leaves_landed_unknown() {
        let mut t = LandedTracker::new();
        let mut r = row(0.0, None, 30.0, 0.0);
        t.update(&mut r, VehicleKind::Multirotor);
        assert_eq!(r.get(Field::Landed), None);
        assert!(!r.airborne());
    }
}
