//! MAVLink from a DataFlash log: what the records of one instant said (already in the
//! row's terms, as the reader yields them) becomes the MAVLink messages a vehicle would
//! have sent for it, so that a client reads back the rows of the log.
//!
//! The message fields come from the mapping table read backwards: each row field the log
//! fills has one MAVLink binding (message, key, scale), and the value goes out in that
//! message's unit. Three things are not in the table and are written here: HEARTBEAT
//! (mode and armed state), STATUSTEXT (the log's texts, chunked as `radd watch` chunks
//! its own), and the boot clock on every message that carries one.

use std::collections::{BTreeMap, HashMap};

use mavlink::Message;
use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};

use crate::event::Sample;
use crate::telemetry::field::Field;
use crate::telemetry::mapping::{self, BINDINGS, Format};

/// Log seconds after which the next instant brings a heartbeat when nothing changed: half
/// a second, so that with records at least every half second no two heartbeats are more
/// than a second apart (a vehicle sends one a second; clients count on it).
const HEARTBEAT_S: f64 = 0.5;

/// How one MAVLink message is filled.
#[derive(Debug, Clone)]
struct Plan {
    /// The message with every key "not known" (see [`mapping::set_mavlink`]), and since
    /// the first instant, every key that has no such value at its last known value.
    last: MavMessage,
    /// The table's keys of this message: whether each has a "not known" value, and
    /// whether the log has given it yet.
    keys: Vec<Key>,
    /// Float values given at an instant that gave none of the message's integers: they
    /// ride with the message's next instant (see [`Synthesiser::finish`]).
    held: Vec<(&'static str, f64)>,
}

#[derive(Debug, Clone, Copy)]
struct Key {
    name: &'static str,
    has_unknown: bool,
    given: bool,
}

/// One message being filled for the current instant: the keys given, in row units undone.
struct Pending {
    name: &'static str,
    set: Vec<(&'static str, f64)>,
}

/// Turns the samples of a DataFlash log, instant by instant, into MAVLink messages.
pub struct Synthesiser {
    /// Row field → the MAVLink message and key that carry it, and the table's scale.
    carrier: HashMap<Field, (&'static str, &'static str, f64)>,
    /// In name order, so what is flushed at the end comes in the same order every run.
    plans: BTreeMap<&'static str, Plan>,
    vehicle: apm::MavType,
    custom_mode: u32,
    armed: bool,
    /// What the log said of the landed state (NOT_LANDED / LAND_COMPLETE), sent as
    /// EXTENDED_SYS_STATE with each HEARTBEAT.
    landed: Option<bool>,
    last_heartbeat: Option<f64>,
    text_id: u16,
}

impl Default for Synthesiser {
    fn default() -> Self {
        Self::new()
    }
}

impl Synthesiser {
    pub fn new() -> Synthesiser {
        let mut carrier = HashMap::new();
        let mut plans: BTreeMap<&'static str, Plan> = BTreeMap::new();
        for b in BINDINGS.iter().filter(|b| b.format == Format::Mavlink) {
            // A field read from two MAVLink messages would go out twice; the first wins.
            carrier
                .entry(b.field)
                .or_insert((b.message, b.key, b.scale));
            let Some(id) = MavMessage::message_id_from_name(b.message) else {
                continue;
            };
            let Some(msg) = MavMessage::default_message_from_id(id) else {
                continue;
            };
            let plan = plans.entry(b.message).or_insert(Plan {
                last: msg,
                keys: Vec::new(),
                held: Vec::new(),
            });
            if !plan.keys.iter().any(|k| k.name == b.key) {
                mapping::set_mavlink(&mut plan.last, b.key, f64::NAN);
                let mut emitted = None;
                mapping::visit_mavlink(&plan.last, &mut |k, v| {
                    if k == b.key {
                        emitted = Some(v);
                    }
                });
                let has_unknown = emitted.is_none_or(|v| !v.is_finite());
                plan.keys.push(Key {
                    name: b.key,
                    has_unknown,
                    given: false,
                });
            }
        }
        Synthesiser {
            carrier,
            plans,
            vehicle: apm::MavType::MAV_TYPE_QUADROTOR,
            custom_mode: 0,
            armed: false,
            landed: None,
            last_heartbeat: None,
            text_id: 1,
        }
    }

    /// The messages for what the log's records at boot time `t` (seconds) said, in the
    /// order to send them: first one that carries the boot clock (a SYSTEM_TIME when
    /// none of them does), so that a client files the rest under this instant.
    pub fn instant(&mut self, t: f64, samples: &[Sample], out: &mut Vec<MavMessage>) {
        let start = out.len();
        let boot_us = (t.max(0.0) * 1e6).round() as u64;
        let mut pending: Vec<Pending> = Vec::new();
        let mut texts = Vec::new();
        let before = (self.custom_mode, self.armed, self.landed);
        for s in samples {
            match s {
                Sample::Value(field, v) => {
                    let Some(&(name, key, scale)) = self.carrier.get(field) else {
                        continue;
                    };
                    let raw = v / scale;
                    let at = match pending.iter().position(|p| p.name == name) {
                        // The same key again with another value (two records of one type
                        // at one time): each sample is its own message, as in the log.
                        Some(i)
                            if pending[i]
                                .set
                                .iter()
                                .any(|&(k, old)| k == key && old != raw) =>
                        {
                            let done = pending.remove(i);
                            self.finish(done, out);
                            None
                        }
                        found => found,
                    };
                    let i = match at {
                        Some(i) => i,
                        None if self.plans.contains_key(name) => {
                            pending.push(Pending {
                                name,
                                set: Vec::new(),
                            });
                            pending.len() - 1
                        }
                        None => continue,
                    };
                    let p = &mut pending[i];
                    p.set.retain(|&(k, _)| k != key);
                    p.set.push((key, raw));
                }
                Sample::Mode(name) => {
                    if let Some(n) = mapping::mode_number(self.vehicle, name) {
                        self.custom_mode = n;
                    }
                }
                Sample::Armed(a, _) => self.armed = *a,
                Sample::Text { severity, text } => {
                    if let Some(v) = crate::source::dataflash::vehicle_from_banner(text) {
                        self.vehicle = v;
                    }
                    texts.push((*severity, text.clone()));
                }
                Sample::Landed(l) => self.landed = *l,
                Sample::Request { .. }
                | Sample::Response { .. }
                | Sample::Seen(_)
                | Sample::Param { .. }
                | Sample::Firmware { .. } => {}
            }
        }
        for p in pending {
            self.finish(p, out);
        }
        for (severity, text) in texts {
            use num_traits::FromPrimitive;
            let severity =
                apm::MavSeverity::from_u8(severity).unwrap_or(apm::MavSeverity::MAV_SEVERITY_INFO);
            let chunks = super::statustext::statustext_chunks(&text, severity, self.text_id);
            if chunks.len() > 1 {
                self.text_id = self.text_id.checked_add(1).unwrap_or(1);
            }
            out.extend(chunks.into_iter().map(MavMessage::STATUSTEXT));
        }
        // A change goes out at once, as the autopilot sends it: a row must not wait for the
        // next heartbeat's mode, armed or landed state.
        let changed = (self.custom_mode, self.armed, self.landed) != before;
        let due = self
            .last_heartbeat
            .is_none_or(|last| t - last >= HEARTBEAT_S || t < last);
        if changed || due {
            out.push(self.heartbeat());
            out.push(MavMessage::EXTENDED_SYS_STATE(
                apm::EXTENDED_SYS_STATE_DATA {
                    vtol_state: apm::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                    landed_state: match self.landed {
                        Some(true) => apm::MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                        Some(false) => apm::MavLandedState::MAV_LANDED_STATE_IN_AIR,
                        None => apm::MavLandedState::MAV_LANDED_STATE_UNDEFINED,
                    },
                },
            ));
            self.last_heartbeat = Some(t);
        }
        for m in &mut out[start..] {
            mapping::set_mavlink_time(m, boot_us);
        }
        match out[start..]
            .iter()
            .position(|m| mapping::mavlink_boot_ms(m).is_some())
        {
            Some(i) => out[start..=start + i].rotate_right(1),
            None if out.len() > start => out.insert(
                start,
                MavMessage::SYSTEM_TIME(apm::SYSTEM_TIME_DATA {
                    time_unix_usec: 0,
                    time_boot_ms: (boot_us / 1000).min(u64::from(u32::MAX)) as u32,
                }),
            ),
            None => {}
        }
    }

    /// Sends one message of this instant: the keys it was given are kept for the next
    /// instant's copy; keys it was not given say "not known" where MAVLink can, and
    /// integers, which cannot, repeat their last value. A repeated value would weigh
    /// twice in a row's mean, so an instant that gives only floats of a message whose
    /// integers the log gives elsewhere (VFR_HUD's groundspeed from GPS, its throttle and
    /// heading from CTUN and ATT) holds them back for the message's next instant.
    fn finish(&mut self, mut p: Pending, out: &mut Vec<MavMessage>) {
        let Some(plan) = self.plans.get_mut(p.name) else {
            return;
        };
        if !plan.held.is_empty() {
            if plan
                .held
                .iter()
                .any(|&(k, _)| p.set.iter().any(|&(s, _)| s == k))
            {
                // Given again before the integers came: the held values go as they are.
                let held = std::mem::take(&mut plan.held);
                out.push(build(plan, &held));
            } else {
                p.set.append(&mut plan.held);
            }
        }
        let gives_int = p
            .set
            .iter()
            .any(|&(s, _)| plan.keys.iter().any(|k| k.name == s && !k.has_unknown));
        let repeats_int = plan
            .keys
            .iter()
            .any(|k| !k.has_unknown && k.given && !p.set.iter().any(|&(s, _)| s == k.name));
        if repeats_int && !gives_int {
            plan.held = p.set;
            return;
        }
        out.push(build(plan, &p.set));
    }

    /// Sends what is still held back at the end of the log.
    pub fn flush(&mut self, out: &mut Vec<MavMessage>) {
        for plan in self.plans.values_mut() {
            if !plan.held.is_empty() {
                let held = std::mem::take(&mut plan.held);
                out.push(build(plan, &held));
            }
        }
    }

    /// A HEARTBEAT with the log's latest mode and armed state: ArduPilot's, as the
    /// vehicle the log's banner names (a quadrotor when it names none).
    pub fn heartbeat(&self) -> MavMessage {
        use apm::MavModeFlag as F;
        let mut base_mode = F::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            base_mode |= F::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: self.custom_mode,
            mavtype: self.vehicle,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode,
            system_status: if self.armed {
                apm::MavState::MAV_STATE_ACTIVE
            } else {
                apm::MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }
}

/// The message with the keys given, the others "not known" or at their last value; the
/// keys given become the last values.
fn build(plan: &mut Plan, set: &[(&'static str, f64)]) -> MavMessage {
    for &(key, raw) in set {
        mapping::set_mavlink(&mut plan.last, key, raw);
        if let Some(k) = plan.keys.iter_mut().find(|k| k.name == key) {
            k.given = true;
        }
    }
    let mut msg = plan.last.clone();
    for k in &plan.keys {
        if k.has_unknown && !set.iter().any(|&(s, _)| s == k.name) {
            mapping::set_mavlink(&mut msg, k.name, f64::NAN);
        }
    }
    msg
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(field: Field, x: f64) -> Sample {
        Sample::Value(field, x)
    }

    fn names(msgs: &[MavMessage]) -> Vec<&'static str> {
        msgs.iter().map(mavlink::Message::message_name).collect()
    }

    #[test]
    fn one_instant_becomes_messages_stamped_with_its_time_clock_first() {
        let mut s = Synthesiser::new();
        let mut out = Vec::new();
        let deg = std::f64::consts::PI / 180.0;
        s.instant(
            12.345_678,
            &[
                v(Field::SatellitesVisible, 10.0),
                v(Field::Roll, 10.0 * deg),
                v(Field::Pitch, -5.0 * deg),
                v(Field::Yaw, 90.0 * deg),
                v(Field::RollSpeed, 0.1),
                v(Field::PitchSpeed, 0.2),
                v(Field::YawSpeed, 0.3),
            ],
            &mut out,
        );
        assert_eq!(
            names(&out),
            ["ATTITUDE", "GPS_RAW_INT", "HEARTBEAT", "EXTENDED_SYS_STATE"]
        );
        let MavMessage::ATTITUDE(a) = &out[0] else {
            unreachable!()
        };
        assert_eq!(a.time_boot_ms, 12_345);
        assert!((f64::from(a.roll) - 10.0 * deg).abs() < 1e-6);
        assert!((a.yawspeed - 0.3).abs() < 1e-6);
        let MavMessage::GPS_RAW_INT(g) = &out[1] else {
            unreachable!()
        };
        assert_eq!((g.satellites_visible, g.time_usec), (10, 12_345_678));
        // Not given: the "not known" value where MAVLink has one.
        assert_eq!(g.eph, u16::MAX);
    }

    fn hud(m: &MavMessage) -> &apm::VFR_HUD_DATA {
        match m {
            MavMessage::VFR_HUD(h) => h,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn floats_given_without_their_messages_integers_ride_with_its_next_instant() {
        let mut s = Synthesiser::new();
        let mut out = Vec::new();
        let ctun_att = [
            v(Field::Throttle, 41.6),
            v(Field::Climb, 0.5),
            v(Field::Heading, 359.6),
        ];
        s.instant(1.0, &ctun_att, &mut out);
        out.clear();
        // GPS alone: a VFR_HUD now would repeat throttle and heading.
        s.instant(1.02, &[v(Field::Groundspeed, 3.5)], &mut out);
        assert!(out.is_empty(), "{out:?}");
        s.instant(
            1.1,
            &[v(Field::Throttle, 44.0), v(Field::Heading, 1.2)],
            &mut out,
        );
        assert_eq!(names(&out), ["SYSTEM_TIME", "VFR_HUD"]);
        let h = hud(&out[1]);
        assert_eq!((h.groundspeed, h.throttle, h.heading), (3.5, 44, 1));
        // Not given: "not known" where MAVLink has it.
        assert!(h.climb.is_nan() && h.airspeed.is_nan());
        // Given again while held: the held value goes out as it is, with the last
        // integers (rounded: 41.6 % is 42).
        out.clear();
        s.instant(1.2, &[v(Field::Groundspeed, 3.6)], &mut out);
        s.instant(1.4, &[v(Field::Groundspeed, 3.7)], &mut out);
        assert_eq!(names(&out), ["SYSTEM_TIME", "VFR_HUD"]);
        let h = hud(&out[1]);
        assert_eq!((h.groundspeed, h.throttle, h.heading), (3.6, 44, 1));
        // And at the end of the log.
        out.clear();
        s.flush(&mut out);
        assert_eq!(hud(&out[0]).groundspeed, 3.7);
        // A message whose integers the log never gave goes out at once.
        let mut s = Synthesiser::new();
        out.clear();
        s.instant(2.0, &[v(Field::Groundspeed, 3.5)], &mut out);
        assert_eq!(
            names(&out),
            ["SYSTEM_TIME", "VFR_HUD", "HEARTBEAT", "EXTENDED_SYS_STATE"]
        );
        assert_eq!((hud(&out[1]).throttle, hud(&out[1]).groundspeed), (0, 3.5));
    }

    #[test]
    fn the_same_key_twice_at_one_instant_is_two_messages() {
        let mut s = Synthesiser::new();
        let mut out = Vec::new();
        s.instant(
            2.0,
            &[
                v(Field::MissionTotal, 6.0),
                v(Field::MissionTotal, 6.0),
                v(Field::Accel0X, 0.1),
                v(Field::Accel0X, 0.3),
            ],
            &mut out,
        );
        assert_eq!(
            names(&out),
            [
                "SYSTEM_TIME",
                "RAW_IMU",
                "MISSION_CURRENT",
                "RAW_IMU",
                "HEARTBEAT",
                "EXTENDED_SYS_STATE"
            ]
        );
    }

    #[test]
    fn heartbeats_carry_mode_and_armed_at_each_change_and_twice_a_second() {
        let mut s = Synthesiser::new();
        let mut out = Vec::new();
        let beats = |out: &[MavMessage]| -> Vec<(u32, bool)> {
            out.iter()
                .filter_map(|m| match m {
                    MavMessage::HEARTBEAT(h) => Some((
                        h.custom_mode,
                        h.base_mode
                            .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
                    )),
                    _ => None,
                })
                .collect()
        };
        s.instant(
            1.0,
            &[
                Sample::Text {
                    severity: 6,
                    text: "ArduCopter V4.7.0-dev".into(),
                },
                Sample::Mode("GUIDED".into()),
            ],
            &mut out,
        );
        s.instant(1.3, &[v(Field::Roll, 0.0)], &mut out);
        s.instant(
            1.6,
            &[Sample::Armed(true, crate::vehicle::ArmedBy::ArmRecord)],
            &mut out,
        );
        s.instant(1.7, &[Sample::Mode("AUTO".into())], &mut out);
        s.instant(2.0, &[v(Field::Roll, 0.0)], &mut out);
        s.instant(2.3, &[v(Field::Roll, 0.0)], &mut out);
        assert_eq!(beats(&out), [(4, false), (4, true), (3, true), (3, true)]);
        let MavMessage::HEARTBEAT(h) = s.heartbeat() else {
            unreachable!()
        };
        assert_eq!(h.mavtype, apm::MavType::MAV_TYPE_QUADROTOR);
        assert_eq!(h.autopilot, apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    }

    #[test]
    fn a_text_longer_than_statustext_goes_out_in_chunks() {
        let mut s = Synthesiser::new();
        let mut out = Vec::new();
        let text = "PreArm: a DataFlash MSG can hold 64 characters, more than 50";
        s.instant(
            3.0,
            &[Sample::Text {
                severity: 4,
                text: text.into(),
            }],
            &mut out,
        );
        let chunks: Vec<_> = out
            .iter()
            .filter_map(|m| match m {
                MavMessage::STATUSTEXT(t) => Some(t),
                _ => None,
            })
            .collect();
        assert_eq!(chunks.len(), 2);
        assert!(chunks.iter().all(|c| c.id != 0 && c.id == chunks[0].id));
        let joined: Vec<u8> = chunks
            .iter()
            .flat_map(|c| {
                c.text
                    .iter()
                    .copied()
                    .take_while(|&b| b != 0)
                    .collect::<Vec<_>>()
            })
            .collect();
        assert_eq!(joined, text.as_bytes());
        assert_eq!(chunks[0].severity, apm::MavSeverity::MAV_SEVERITY_WARNING);
    }
}
