//! Online mission-phase tracking: each row's phase is decided from that row and the
//! tracker's memory of earlier rows, never from later ones, so the same code runs on a
//! live link.
//!
//! "Flying" is [`Row::airborne`]: armed and not on the ground, where the ground comes from
//! the autopilot's landed state or the height above where it armed
//! ([`crate::landed::LandedTracker`]). The transitions, checked in order on every row,
//! are tabled once, in `docs/design/phases.md`, with what each was measured against;
//! `PhaseTracker::next_phase` follows that table.
//!
//! LANDING lasts until touch-down. A crash leaves the mission's phase standing (mode and
//! mission do not change, and ArduCopter does not declare a crashed vehicle landed)
//! until the vehicle is disarmed. Everything the tracker remembers of a flight is
//! forgotten at disarm, so a second flight in one stream gets the phases it gets alone.

use crate::telemetry::{Field, Phase, Row};
use crate::vehicle::VehicleKind;

const DESCENT_RATE: f64 = 0.3;
const HOME_RADIUS_M: f64 = 10.0;
const LEVEL_CLIMB: f64 = 0.3;
const AIRBORNE_ALT_M: f64 = 1.0;
/// How long the climb must stay level, or the descent last, to count (two 1-s rows).
const HOLD_S: f64 = 2.0;

/// The time a row stands for: the step from the previous row, at most a second (after a
/// gap the row stands for its own period, not the gap).
pub(crate) fn row_span(t: f64, last: Option<f64>) -> f64 {
    last.map_or(1.0, |l| (t - l).clamp(0.0, 1.0))
}

#[derive(Debug, Default)]
pub struct PhaseTracker {
    phase: Option<Phase>,
    armed: bool,
    mode: Option<String>,
    /// Mission item current when the vehicle armed (the takeoff item follows it).
    first_item: Option<f64>,
    /// How long the climb has been level, s.
    level_s: f64,
    /// How long the vehicle has been descending near home, s: one row is not enough,
    /// because an altitude estimate that recovers from a sensor fault also looks like a
    /// descent.
    descent_s: f64,
    /// Time of the previous row.
    last_t: Option<f64>,
    /// The span of the current row, s.
    span: f64,
    /// Fastest climb of the current takeoff, m/s.
    peak_climb: f64,
    takeoff_done: bool,
    /// A row on the ground (or disarmed) has been seen: lift-off can be told apart from
    /// joining a flight in the air.
    seen_ground: bool,
}

/// Whether in this flight mode the pilot's sticks command the attitude (or its rate)
/// rather than the autopilot: ArduCopter's STABILIZE, ACRO, ALT_HOLD, SPORT, DRIFT,
/// FLIP, POSHOLD, AUTOTUNE (whose twitches are on purpose) and TURTLE; ArduSub's and
/// ArduPlane's manual and stabilised modes. A take-off flown in one of them is piloted
/// though it is the TAKEOFF phase.
pub fn pilot_commands_attitude(mode: &str) -> bool {
    matches!(
        mode,
        "STABILIZE"
            | "ACRO"
            | "ALT_HOLD"
            | "SPORT"
            | "DRIFT"
            | "FLIP"
            | "POSHOLD"
            | "AUTOTUNE"
            | "TURTLE"
            | "MANUAL"
            | "FBWA"
            | "FBWB"
            | "TRAINING"
    )
}

fn is_return_mode(mode: &str) -> bool {
    matches!(mode, "RTL" | "SMART_RTL" | "AUTO_RTL" | "QRTL")
}

fn is_land_mode(mode: &str) -> bool {
    matches!(mode, "LAND" | "QLAND" | "SURFACE")
}

impl PhaseTracker {
    pub fn new() -> PhaseTracker {
        PhaseTracker::default()
    }

    pub fn current(&self) -> Option<Phase> {
        self.phase
    }

    /// Decides the row's phase and writes it into the row. A vehicle of a `kind` that
    /// does not fly has no TAKEOFF: under way, it is in the phase its mode implies.
    pub fn update(&mut self, row: &mut Row, kind: VehicleKind) -> Phase {
        if row.phase_given {
            self.phase = Some(row.phase);
            return row.phase;
        }
        if let Some(a) = row.armed {
            self.armed = a;
        }
        if let Some(m) = &row.mode {
            self.mode = Some(m.clone());
        }
        self.span = row_span(row.t, self.last_t);
        self.last_t = Some(row.t);
        let phase = self.next_phase(row, kind.flies());
        self.phase = Some(phase);
        row.phase = phase;
        phase
    }

    fn next_phase(&mut self, row: &Row, flies: bool) -> Phase {
        use Phase::{Initialisation, Landing, Manual, OnMission, ReturnToOrigin, Takeoff};
        if !self.armed {
            self.forget_flight();
            if row.armed.is_some() {
                self.seen_ground = true;
            }
            return Initialisation;
        }
        let mode = self.mode.clone().unwrap_or_default();
        let auto = mode == "AUTO";
        let prev = self.phase.unwrap_or(Initialisation);
        let seq = row.get(Field::MissionSeq);
        // Armed as last said: after a break the row's own armed state is unknown until the
        // next HEARTBEAT, which is no landing.
        let airborne = row.get(Field::Landed) == Some(0.0);
        if !airborne {
            // Armed on the ground: before lift-off, or after touch-down. The mission item
            // current when the vehicle armed is the one before its takeoff item.
            if prev != Initialisation {
                self.forget_flight();
            }
            if self.first_item.is_none() {
                self.first_item = seq;
            }
            if row.get(Field::Landed).is_some() {
                self.seen_ground = true;
            }
            return Initialisation;
        }
        if prev == Initialisation {
            if self.first_item.is_none() {
                self.first_item = seq;
            }
            if self.seen_ground && flies {
                return Takeoff;
            }
            // In the air at the first row (the stream joined a flight), or under way.
            self.seen_ground = true;
            self.takeoff_done = true;
            return if is_land_mode(&mode) {
                Landing
            } else if is_return_mode(&mode) {
                ReturnToOrigin
            } else if auto {
                OnMission
            } else {
                Manual
            };
        }
        if matches!(prev, Takeoff | OnMission | Manual) {
            if is_land_mode(&mode) {
                return Landing;
            }
            if is_return_mode(&mode) {
                return ReturnToOrigin;
            }
        }
        let piloted = !auto && !is_return_mode(&mode) && !is_land_mode(&mode);
        match prev {
            Initialisation => Takeoff,
            Takeoff => {
                // Without mission progress in the input (the paper's CSV), the takeoff
                // item is done when the climb levels off, as in a piloted takeoff.
                let no_progress = row.get(Field::MissionSeq).is_none()
                    && row.get(Field::MissionReached).is_none();
                if auto && (self.takeoff_item_done(row) || (no_progress && self.levelled(row))) {
                    self.takeoff_done = true;
                    return OnMission;
                }
                if !auto && self.levelled(row) {
                    self.takeoff_done = true;
                    return Manual;
                }
                Takeoff
            }
            OnMission => {
                if !auto {
                    return Manual;
                }
                if on_last_item(row) {
                    return ReturnToOrigin;
                }
                OnMission
            }
            Manual => {
                if auto && self.takeoff_done {
                    return if on_last_item(row) {
                        ReturnToOrigin
                    } else {
                        OnMission
                    };
                }
                Manual
            }
            ReturnToOrigin => {
                self.descent_s = if final_descent(row) {
                    self.descent_s + self.span
                } else {
                    0.0
                };
                if is_land_mode(&mode) || self.descent_s >= HOLD_S {
                    return Landing;
                }
                if piloted {
                    return Manual;
                }
                ReturnToOrigin
            }
            Landing => {
                if piloted {
                    self.takeoff_done = true;
                    return Manual;
                }
                Landing
            }
        }
    }

    /// Forgets everything about the current flight (a disarm or a touch-down).
    fn forget_flight(&mut self) {
        self.first_item = None;
        self.takeoff_done = false;
        self.level_s = 0.0;
        self.descent_s = 0.0;
        self.peak_climb = 0.0;
    }

    fn takeoff_item_done(&self, row: &Row) -> bool {
        // The takeoff item is the first one after the item current at arming (0 is home).
        let takeoff_item = self.first_item.map_or(1.0, |f| f.max(1.0));
        let reached = row
            .get(Field::MissionReached)
            .is_some_and(|r| r >= takeoff_item);
        let moved_on = row.get(Field::MissionSeq).is_some_and(|s| s > takeoff_item);
        reached || moved_on
    }

    fn levelled(&mut self, row: &Row) -> bool {
        let alt = row.get(Field::RelativeAlt).unwrap_or(0.0);
        let climb = row
            .get(Field::Climb)
            .or_else(|| row.get(Field::Vz).map(|v| -v));
        let Some(climb) = climb else {
            return false;
        };
        if alt > AIRBORNE_ALT_M && climb.abs() < LEVEL_CLIMB {
            self.level_s += self.span;
        } else {
            self.level_s = 0.0;
        }
        let slowing =
            alt > AIRBORNE_ALT_M && self.peak_climb > 1.0 && climb < self.peak_climb / 3.0;
        self.peak_climb = self.peak_climb.max(climb);
        self.level_s >= HOLD_S || slowing
    }
}

fn on_last_item(row: &Row) -> bool {
    match (row.get(Field::MissionSeq), row.get(Field::MissionTotal)) {
        (Some(seq), Some(total)) if total > 1.0 => seq >= total,
        _ => false,
    }
}

fn final_descent(row: &Row) -> bool {
    let descending = row
        .get(Field::Climb)
        .map(|c| c < -DESCENT_RATE)
        .or_else(|| row.get(Field::Vz).map(|vz| vz > DESCENT_RATE))
        .unwrap_or(false);
    let near_home = row.get(Field::HomeDist).is_none_or(|d| d < HOME_RADIUS_M);
    descending && near_home
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::landed::LandedTracker;
    use crate::vehicle::VehicleKind;
    use Phase::{Initialisation, Manual, OnMission, Takeoff};

    /// The phases of rows 5 s apart, each (armed, mode, height above home), holding
    /// still, as the stream decides them for a vehicle of `kind`.
    fn phases_of(steps: &[(Option<bool>, &str, f64)], kind: VehicleKind) -> Vec<Phase> {
        let mut landed = LandedTracker::new();
        let mut phases = PhaseTracker::new();
        steps
            .iter()
            .enumerate()
            .map(|(i, (armed, mode, alt))| {
                let mut r = Row::empty(i as f64 * 5.0);
                r.armed = *armed;
                r.mode = Some((*mode).into());
                r.set(Field::RelativeAlt, *alt);
                r.set(Field::Climb, 0.0);
                landed.update(&mut r, kind);
                phases.update(&mut r, kind)
            })
            .collect()
    }

    #[test]
    fn rows_whose_armed_state_a_break_left_unknown_keep_the_flight_going() {
        // Armed on the ground, a climb to 10 m in STABILIZE; then a break in the link:
        // the rows after it know the height but not yet the armed state (the next
        // HEARTBEAT tells it), and then it is known again.
        let steps = [
            (Some(false), "STABILIZE", 0.0),
            (Some(true), "STABILIZE", 0.0),
            (Some(true), "STABILIZE", 5.0),
            (Some(true), "STABILIZE", 10.0),
            (Some(true), "STABILIZE", 10.0),
            (None, "STABILIZE", 10.0),
            (None, "STABILIZE", 10.0),
            (Some(true), "STABILIZE", 10.0),
        ];
        assert_eq!(
            phases_of(&steps, VehicleKind::Multirotor),
            [
                Initialisation,
                Initialisation,
                Takeoff,
                Takeoff,
                Manual,
                Manual,
                Manual,
                Manual
            ]
        );
    }

    #[test]
    fn a_vehicle_that_does_not_fly_is_under_way_in_its_modes_phase_without_a_takeoff() {
        // A submarine: disarmed at the surface, armed and diving in MANUAL, then a
        // mission in AUTO, then disarmed.
        let steps = [
            (Some(false), "MANUAL", 0.0),
            (Some(true), "MANUAL", 0.0),
            (Some(true), "MANUAL", -3.0),
            (Some(true), "AUTO", -5.0),
            (Some(true), "AUTO", -5.0),
            (Some(false), "MANUAL", 0.0),
        ];
        assert_eq!(
            phases_of(&steps, VehicleKind::Submarine),
            [
                Initialisation,
                Manual,
                Manual,
                OnMission,
                OnMission,
                Initialisation
            ]
        );
    }
}
