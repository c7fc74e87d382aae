//! Fields computed from other fields of the same row, each meaning the same on every
//! multirotor whatever its size, frame or battery: errors against the autopilot's own
//! targets, disagreement between redundant sensors, motor outputs relative to each other
//! and to their range, volts per cell, clipping as a rate, and the wind as a share of the
//! lean limit. The bundled rules judge these; absolute values (PWM, pack voltage,
//! current) are learnt per vehicle.

use std::collections::VecDeque;

use super::STANDARD_GRAVITY;
use super::field::Field;
use super::row::{HOLD_S, Row};

/// The fields this module fills, worked out from other fields of the row.
pub const DERIVED: &[Field] = &[
    Field::RollError,
    Field::PitchError,
    Field::AccelDisagreement,
    Field::GyroDisagreement,
    Field::GpsOffset,
    Field::GpsFixSinceArmed,
    Field::MotorMax,
    Field::MotorSpread,
    Field::MotorTrimShift,
    Field::MotorTrimMotor,
    Field::VoltsPerCell,
    Field::CellSag,
    Field::ClipRate,
    Field::WindLean,
];

/// The derived fields that also depend on earlier rows (a fit over the flight, a
/// counter's increase): a stream that lost rows, or was joined late, gives them other
/// values for a while than the whole log does.
pub const FROM_EARLIER_ROWS: &[Field] = &[
    Field::CellSag,
    Field::GpsFixSinceArmed,
    Field::ClipRate,
    Field::MotorTrimShift,
    Field::MotorTrimMotor,
];

/// GPS_RAW_INT's fix type of a 3D fix (GPS_FIX_TYPE_3D_FIX); the better ones count higher.
pub const GPS_3D_FIX: f64 = 3.0;

/// ArduPilot's motor output range in microseconds (MOT_PWM_MIN/MAX defaults): outputs
/// are shown as a share of it.
const PWM_MIN_US: f64 = 1000.0;
const PWM_RANGE_US: f64 = 1000.0;

/// ArduCopter's default ANGLE_MAX, radians: the lean limit of a vehicle whose log does not
/// carry the parameter.
const DEFAULT_ANGLE_MAX: f64 = 30.0 * std::f64::consts::PI / 180.0;
/// Ground speed below which the vehicle's track has no direction: all the push in the
/// body's plane is then the air's.
const TRACK_MIN_SPEED: f64 = 1.0;
/// Total specific force, in g, past which something besides thrust and air pushes the
/// vehicle: level flight reads 1 g and a lean at a 30° limit 1.15 g, while a touch-down
/// or an impact with the ground reads 2–3 g (the real quad's landing, the SITL crash).
const CONTACT_G: f64 = 1.5;

/// What the derived fields need besides the row: the vehicle's motors and cells, and the
/// previous row's clip counters.
#[derive(Debug, Default)]
pub struct Deriver {
    /// Clip counters summed over the IMUs, with the row time they were read at.
    last_clips: Option<(f64, f64)>,
    /// The last clip rate, with the row time it was taken at: rows between two readings
    /// of the counters carry it, as the assembler carries raw fields.
    last_clip_rate: Option<(f64, f64)>,
    pack: PackFit,
    last_t: Option<f64>,
    /// The pack's cells, taken from the vehicle at this boot's first armed row: before
    /// it, and after a reboot (perhaps on another pack), nothing is per cell.
    cells: Option<u8>,
    trim: MotorTrim,
    /// The GPS has had a 3D fix since the vehicle armed.
    gps_fixed: bool,
}

/// Seconds of flight the pack's voltage-against-current fit remembers: long enough to
/// average over manoeuvres, short enough to follow the pack discharging.
const PACK_MEMORY_S: f64 = 60.0;
/// Seconds of flight before the fit is trusted.
const PACK_WARMUP_S: f64 = 20.0;
/// Volts per cell off the line at which a row counts half in the fit: a healthy pack's
/// rows stay within a few hundredths of its line.
const PACK_OUTLIER_V: f64 = 0.1;
/// Volts per cell off the line beyond which a row does not enter the fit at all: the
/// bound of `multirotor.battery-sag`, so a row that rule flags never teaches the fit
/// that sagging is normal (the higher current a sagging pack draws would otherwise
/// steepen the line, and the pack recovered would look sagged at its usual current).
const PACK_REJECT_V: f64 = 0.25;
/// Standard deviations of the fitted currents below their mean where the line stops.
const PACK_SPREAD_SD: f64 = 2.0;

/// This flight's pack: volts per cell against current, fitted on the rows flown so far
/// with exponential forgetting (a line whose slope is the internal resistance per cell).
#[derive(Debug, Default, Clone, Copy)]
struct PackFit {
    weight: f64,
    mean_i: f64,
    mean_v: f64,
    cov_vi: f64,
    var_i: f64,
    seconds: f64,
}

impl PackFit {
    /// Volts per cell the fit expects at current `i`, once warmed up.
    fn expected(&self, i: f64) -> Option<f64> {
        if self.seconds < PACK_WARMUP_S {
            return None;
        }
        // A sagging pack only loses voltage with current: a slope of the other sign
        // is noise.
        let r = if self.var_i > 1e-6 {
            (-self.cov_vi / self.var_i).max(0.0)
        } else {
            0.0
        };
        // Below the currents the fit has seen, the line is an extrapolation that a
        // lightly loaded pack (a descent, motors spooling down at touch-down) does not
        // follow: its voltage is taken at the lowest current the fit knows, which is
        // never above what the pack gives with less load.
        let lowest = self.mean_i - PACK_SPREAD_SD * self.var_i.sqrt();
        Some(self.mean_v - r * (i.max(lowest) - self.mean_i))
    }

    /// Takes one row in, with `trust` (0–1) its weight against a row on the line.
    fn add(&mut self, i: f64, v: f64, dt: f64, trust: f64) {
        let keep = (-dt / PACK_MEMORY_S).exp();
        let w = self.weight * keep + trust;
        self.seconds += dt;
        if w <= 0.0 {
            return;
        }
        let a = trust / w;
        let (di, dv) = (i - self.mean_i, v - self.mean_v);
        self.mean_i += a * di;
        self.mean_v += a * dv;
        self.cov_vi = (1.0 - a) * (self.cov_vi + a * di * dv);
        self.var_i = (1.0 - a) * (self.var_i + a * di * di);
        self.weight = w;
    }
}

/// Seconds of flight before a row whose motors' level it is not compared with: a
/// motor that weakens shifts its share within a second, and the shift must not be in
/// the level it is compared with.
const TRIM_RECENT_S: f64 = 5.0;
/// Seconds a shift must hold before it is told.
const TRIM_HELD_S: f64 = 1.0;
/// Seconds of healthy flight, before the recent ones, whose mean is the motors' level.
const TRIM_LEVEL_S: f64 = 30.0;
/// Seconds of the level needed before the shift is told.
const TRIM_LEVEL_MIN_S: f64 = 20.0;
/// Yaw rate squared times seconds (rad²/s) the flight must have turned by before the
/// motors' spin directions are read from how their outputs follow the yaw rate: two
/// seconds at 30°/s.
const TRIM_TURN_NEEDED: f64 = 0.55;
/// A row shifted past this many times the level's mean shift, and past
/// [`TRIM_REJECT_MIN_US`], does not enter the level: the level is what the motors give
/// when healthy, so a motor that stays weak stays shifted against it, and one that
/// recovers is back at its level rather than shifted against a level that learnt the
/// fault.
const TRIM_REJECT_FACTOR: f64 = 4.0;
/// µs: a row of the simulated frames' healthy motors is within 2 µs of their level at
/// the median and 19 µs at worst (a stick put over by hand), a real quad's 30 µs at the
/// median; with the factor, ordinary rows of both enter the level and a simulated
/// motor's weakness does not.
const TRIM_REJECT_MIN_US: f64 = 10.0;

/// One flying row's motors: time, the time it stands for, each motor's output less the
/// mean of all, and the shift told for it, in [`Fixed`] units so that the level's
/// running sums are exact: the same rows give the same level however the stream came to
/// them, with no rounding left over from rows long gone.
#[derive(Debug)]
struct TrimRow {
    t: f64,
    dt: Fixed,
    deviation: Vec<Fixed>,
    shift: Option<Fixed>,
}

/// Millionths of a microsecond (or of a second, for periods): far below what a motor
/// output or a row time resolves, and a flight's sums stay within an i64.
type Fixed = i64;
const FIXED_PER_UNIT: f64 = 1e6;

fn fixed(x: f64) -> Fixed {
    // `as` saturates; inputs are bounded by the callers (outputs within PWM_SANE_US,
    // periods under ten seconds).
    (x * FIXED_PER_UNIT).round() as Fixed
}

fn unfixed(x: Fixed) -> f64 {
    x as f64 / FIXED_PER_UNIT
}

/// µs at which a motor has no headroom left (ArduCopter's MOT_SPIN_MAX, 0.95 by
/// default, less a little): the mixer then gives up yaw and balance, and which motor is
/// driven furthest up no longer says which one is weak.
const SATURATED_US: f64 = PWM_MIN_US + 0.94 * PWM_RANGE_US;
/// An output beyond this (µs) is not a motor's PWM, and its row is not taken in.
const PWM_SANE_US: f64 = 5000.0;
/// Rows the recent ones and the level each hold at most. Their times bound them in a
/// stream whose clock moves on (at 1 000 rows a second, the fastest rate radd takes,
/// the level holds 30 000); this bounds them, and keeps the level's sums well within an
/// i64, in one whose clock does not.
const TRIM_MAX_ROWS: usize = 30_000;

/// This flight's motors against each other: each motor's output less the mean of all,
/// and how far that has moved from its level over the flight's earlier half minute,
/// with the yaw pattern taken out. A yaw turn drives the motors of one spin direction
/// up and the others down, by as much as a weak motor moves them; nothing else the
/// autopilot asks of the motors in steady flight does, so what is left is a change in
/// what the motors give for the same demand: a motor, propeller or ESC losing thrust,
/// which the others make up for. The spin directions are read from the flight itself
/// (which outputs rise with the yaw rate), so no table of frames is needed and
/// remapped outputs are read as they are flown. No bundled rule judges it: how far a
/// healthy vehicle's motors move is the vehicle's own, and a profile learns it.
#[derive(Debug, Default)]
struct MotorTrim {
    /// Per motor, the sum over the flight of its deviation times the yaw rate.
    follows_yaw: Vec<f64>,
    /// The sum of the yaw rate squared times the row period.
    turned: f64,
    /// +1 or -1 per motor once read, half of them each way.
    spin: Option<Vec<f64>>,
    /// The time of the flight's previous row taken in.
    last_t: Option<f64>,
    /// Rows younger than [`TRIM_RECENT_S`].
    recent: VecDeque<TrimRow>,
    /// Rows of the level, with the running sums of their time, their deviations and
    /// the shifts told for them (and how many were told).
    level: VecDeque<TrimRow>,
    level_time: Fixed,
    level_sum: Vec<Fixed>,
    level_shifts: (Fixed, i64),
}

impl MotorTrim {
    /// Takes in one flying row's motor outputs (µs, one per motor) and its yaw rate, and
    /// returns the largest shift of one motor from its level (µs) that has held for a
    /// second, once known, with the motor this row drives furthest up (its index among
    /// the outputs).
    fn shift(&mut self, t: f64, outputs: &[f64], yaw_rate: Option<f64>) -> Option<(f64, usize)> {
        let n = outputs.len();
        if self.follows_yaw.len() != n {
            *self = MotorTrim {
                follows_yaw: vec![0.0; n],
                level_sum: vec![0; n],
                ..MotorTrim::default()
            };
        }
        if outputs.iter().any(|o| !(*o > 0.0 && *o < PWM_SANE_US)) {
            return None;
        }
        // The time a row stands for is measured from the flight's own previous row (the
        // first stands for none), so that the level is the same however the stream
        // came to the flight.
        let dt = self
            .last_t
            .map(|t0| t - t0)
            .filter(|dt| *dt > 0.0 && *dt < 10.0)
            .unwrap_or(0.0);
        self.last_t = Some(t);
        let mean = outputs.iter().sum::<f64>() / n as f64;
        let deviation: Vec<Fixed> = outputs.iter().map(|o| fixed(o - mean)).collect();
        if let (None, Some(r)) = (&self.spin, yaw_rate) {
            self.read_spin(&deviation, r, dt);
        }
        self.settle(t);
        let moved = self.against_level(&deviation);
        let shift = moved.map(|(largest, _)| fixed(largest));
        self.recent.push_back(TrimRow {
            t,
            dt: fixed(dt),
            deviation,
            shift,
        });
        if self.recent.len() > TRIM_MAX_ROWS {
            self.recent.pop_front();
        }
        Some((self.held(t)?, moved?.1))
    }

    /// The smallest shift over the last [`TRIM_HELD_S`], this row's included: `None`
    /// unless every row of that second has one and a row that old is known. A
    /// manoeuvre's torque moves the motors for a row or two (a stick put over by hand,
    /// a yaw turn begun); a motor that lost thrust moves them for as long as it is weak.
    fn held(&self, t: f64) -> Option<f64> {
        let mut smallest = Fixed::MAX;
        let mut reaches_back = false;
        // Back to the first row at least that old: at under a row a second, the row
        // before this one.
        for r in self.recent.iter().rev() {
            smallest = smallest.min(r.shift?);
            if fixed(t - r.t) >= fixed(TRIM_HELD_S) {
                reaches_back = true;
                break;
            }
        }
        reaches_back.then(|| unfixed(smallest))
    }

    fn read_spin(&mut self, deviation: &[Fixed], yaw_rate: f64, dt: f64) {
        for (f, d) in self.follows_yaw.iter_mut().zip(deviation) {
            *f += unfixed(*d) * yaw_rate;
        }
        self.turned += yaw_rate * yaw_rate * dt;
        if self.turned >= TRIM_TURN_NEEDED {
            let spin: Vec<f64> = self.follows_yaw.iter().map(|f| f.signum()).collect();
            // Yaw is balanced by as many motors spinning one way as the other; a split
            // that is not even was read from noise, and reading goes on.
            if spin.iter().sum::<f64>() == 0.0 && spin.iter().all(|s| *s != 0.0) {
                self.spin = Some(spin);
            }
        }
    }

    /// Moves the rows that are no longer recent into the level, as far as they are
    /// healthy, and keeps the level to the last half minute of healthy flight: while
    /// rows are kept out, the level stays what the motors last gave healthy.
    fn settle(&mut self, t: f64) {
        while self
            .recent
            .front()
            .is_some_and(|r| fixed(t - r.t) >= fixed(TRIM_RECENT_S))
        {
            let Some(row) = self.recent.pop_front() else {
                break;
            };
            let (sum, told) = self.level_shifts;
            let mean_shift = unfixed(sum) / told.max(1) as f64;
            let ordinary = TRIM_REJECT_MIN_US.max(TRIM_REJECT_FACTOR * mean_shift);
            if row.shift.is_some_and(|s| unfixed(s) > ordinary) {
                continue;
            }
            self.add_to_level(row, 1);
            while let Some(front) = self.level.front() {
                if self.level_time - front.dt < fixed(TRIM_LEVEL_S)
                    && self.level.len() <= TRIM_MAX_ROWS
                {
                    break;
                }
                if let Some(old) = self.level.pop_front() {
                    self.add_to_level(old, -1);
                }
            }
        }
    }

    /// Adds a row's sums to the level's (`sign` 1, and the row is kept) or takes them
    /// out (`sign` -1, the row already popped).
    fn add_to_level(&mut self, row: TrimRow, sign: i64) {
        self.level_time += sign * row.dt;
        for (s, d) in self.level_sum.iter_mut().zip(&row.deviation) {
            *s += sign * d;
        }
        if let Some(shift) = row.shift {
            let (sum, told) = self.level_shifts;
            self.level_shifts = (sum + sign * shift, told + sign);
        }
        if sign > 0 {
            self.level.push_back(row);
        }
    }

    /// The largest shift of one motor's deviation from its level, the yaw pattern taken
    /// out, and the motor (its index among the outputs) shifted furthest up: `None`
    /// until the spin directions and enough of a level are known.
    fn against_level(&self, deviation: &[Fixed]) -> Option<(f64, usize)> {
        let spin = self.spin.as_ref()?;
        if self.level_time < fixed(TRIM_LEVEL_MIN_S) {
            return None;
        }
        let rows = self.level.len() as f64;
        let mut left: Vec<f64> = deviation
            .iter()
            .zip(&self.level_sum)
            .map(|(d, s)| unfixed(*d) - unfixed(*s) / rows)
            .collect();
        let yaw = left.iter().zip(spin).map(|(m, s)| m * s).sum::<f64>() / spin.len() as f64;
        for (m, s) in left.iter_mut().zip(spin) {
            *m -= yaw * s;
        }
        let largest = left.iter().map(|m| m.abs()).reduce(f64::max)?;
        // A motor that loses thrust is driven harder and the one across from it softer,
        // by about as much: the one driven harder is the one to look at.
        let hardest = (0..left.len()).max_by(|&a, &b| left[a].total_cmp(&left[b]))?;
        Some((largest, hardest))
    }
}

impl Deriver {
    /// A break in the stream (a gap): counters read before it are not compared with
    /// counters after it. The pack is the same one.
    pub fn reset(&mut self) {
        self.last_clips = None;
        self.last_clip_rate = None;
        self.last_t = None;
    }

    /// A new flight (the vehicle landed or disarmed): the pack is judged afresh.
    fn new_flight(&mut self) {
        self.pack = PackFit::default();
    }

    /// Seconds since the previous row (one second when unknown).
    fn period(&self, t: f64) -> f64 {
        self.last_t
            .map(|t0| t - t0)
            .filter(|dt| *dt > 0.0 && *dt < 10.0)
            .unwrap_or(1.0)
    }

    /// Fills the derived fields of `row`. `motor_servos` are the servo fields (0-based)
    /// that drive motors, `cells` the pack's cells in series and `angle_max` the lean
    /// limit (radians, [`Vehicle::angle_max`]) as the vehicle's identity knows them.
    ///
    /// [`Vehicle::angle_max`]: crate::vehicle::Vehicle::angle_max
    pub fn derive(
        &mut self,
        row: &mut Row,
        motor_servos: Option<&[usize]>,
        cells: Option<u8>,
        angle_max: Option<f64>,
    ) {
        derive_instant(row);
        if let Some(push) = unexplained_push(row) {
            let limit = angle_max.unwrap_or(DEFAULT_ANGLE_MAX);
            set(
                row,
                Field::WindLean,
                push / (STANDARD_GRAVITY * limit.tan()) * 100.0,
            );
        }
        // Disarmed motors sit at their minimum; the spread means nothing then.
        if let (Some(true), Some(servos)) = (row.armed, motor_servos) {
            if let Some((min, max)) = motor_range(row, servos) {
                set(row, Field::MotorMax, max);
                set(row, Field::MotorSpread, max - min);
            }
        }
        let flying = row.armed == Some(true) && row.get(Field::Landed) == Some(0.0);
        match motor_servos.and_then(|s| Some((s, motor_outputs(row, s)?))) {
            Some((servos, outputs)) if flying => {
                let yaw_rate = row.get(Field::YawSpeed);
                if let Some((us, hardest)) = self.trim.shift(row.t, &outputs, yaw_rate) {
                    set(row, Field::MotorTrimShift, us / PWM_RANGE_US * 100.0);
                    let saturated = outputs.iter().any(|o| *o >= SATURATED_US);
                    if let (false, Some(servo)) = (saturated, servos.get(hardest)) {
                        set(row, Field::MotorTrimMotor, (servo + 1) as f64);
                    }
                }
            }
            _ if !flying => self.trim = MotorTrim::default(),
            _ => {}
        }
        match row.armed {
            Some(true) => {
                self.gps_fixed |= row.get(Field::FixType).is_some_and(|f| f >= GPS_3D_FIX);
                set(
                    row,
                    Field::GpsFixSinceArmed,
                    if self.gps_fixed { 1.0 } else { 0.0 },
                );
            }
            Some(false) => self.gps_fixed = false,
            None => {}
        }
        if row.armed == Some(true) && self.cells.is_none() {
            self.cells = cells.filter(|c| *c > 0);
        }
        if let (Some(v), Some(c)) = (row.get(Field::BatteryVoltage), self.cells) {
            let per_cell = v / f64::from(c);
            set(row, Field::VoltsPerCell, per_cell);
            match (flying, row.get(Field::BatteryCurrent)) {
                (true, Some(i)) if i >= 0.0 => {
                    let sag = self.pack.expected(i).map(|e| e - per_cell);
                    if let Some(sag) = sag {
                        set(row, Field::CellSag, sag);
                    }
                    // A row far off the line (a sagging cell) weighs little in the fit:
                    // the fit is what the pack should give, not what it gives while
                    // failing.
                    let trust = sag.map_or(1.0, |s| {
                        if s.abs() > PACK_REJECT_V {
                            0.0
                        } else {
                            1.0 / (1.0 + (s / PACK_OUTLIER_V).powi(2))
                        }
                    });
                    self.pack.add(i, per_cell, self.period(row.t), trust);
                }
                (false, _) => self.new_flight(),
                _ => {}
            }
        }
        self.last_t = Some(row.t);
        let clips = [Field::Clipping0, Field::Clipping1, Field::Clipping2]
            .iter()
            .filter_map(|&f| row.get(f))
            .reduce(|a, b| a + b);
        if let Some(c) = clips {
            if let Some((t0, c0)) = self.last_clips {
                let dt = row.t - t0;
                // A counter that went down was reset (a reboot the stream did not mark).
                if dt > 0.0 && c >= c0 {
                    let rate = (c - c0) / dt;
                    set(row, Field::ClipRate, rate);
                    self.last_clip_rate = Some((row.t, rate));
                }
            }
            self.last_clips = Some((row.t, c));
        } else if let Some((t0, rate)) = self.last_clip_rate {
            if row.t - t0 < HOLD_S - 1e-9 {
                set(row, Field::ClipRate, rate);
            }
        }
    }
}

/// Sets a derived field, leaving it missing where the arithmetic gave no number.
/// The derived fields that are functions of the row's own values alone, with nothing
/// of the vehicle or of earlier rows: what a span of rows combined into one second
/// works out again from its combined values ([`crate::telemetry::span::Span`]), as the
/// one-second row does from its samples.
pub fn derive_instant(row: &mut Row) {
    if let (Some(a), Some(t)) = (row.get(Field::Roll), row.get(Field::NavRoll)) {
        set(row, Field::RollError, a - t);
    }
    if let (Some(a), Some(t)) = (row.get(Field::Pitch), row.get(Field::NavPitch)) {
        set(row, Field::PitchError, a - t);
    }
    if let Some((accel, gyro)) = imu_disagreement(row) {
        set(row, Field::AccelDisagreement, accel);
        set(row, Field::GyroDisagreement, gyro);
    }
    if let Some(d) = gps_offset(row) {
        set(row, Field::GpsOffset, d);
    }
}

fn set(row: &mut Row, field: Field, v: f64) {
    if v.is_finite() {
        row.set(field, v);
    }
}

/// Distance from the raw GPS position to the fused one, with a 3D fix and both known.
fn gps_offset(row: &Row) -> Option<f64> {
    if !row.get(Field::FixType).is_some_and(|f| f >= GPS_3D_FIX) {
        return None;
    }
    let (glat, glon) = (row.get(Field::GpsLat)?, row.get(Field::GpsLon)?);
    let (lat, lon) = (row.get(Field::Lat)?, row.get(Field::Lon)?);
    ((glat != 0.0 || glon != 0.0) && (lat != 0.0 || lon != 0.0))
        .then(|| ground_distance_m(glat, glon, lat, lon))
}

/// The push (m/s/s) of the air on the vehicle that its own motion does not explain.
///
/// A multirotor's thrust is along its body's z axis, so what its accelerometer reads in
/// the body's plane is aerodynamic force: drag. Drag against the vehicle's own ground
/// velocity is what flying through still air gives, at any speed and on any airframe;
/// what is left over (drag across the track, from behind, or while holding still) is air
/// moving over the ground: wind. An accelerating vehicle tilts its thrust, which the
/// accelerometer does not see in the body's plane, so acceleration is not mistaken for it.
/// A row that reads the ground's push as well (a touch-down, an impact) says nothing of
/// the air.
fn unexplained_push(row: &Row) -> Option<f64> {
    let (fx, fy) = (row.get(Field::Accel0X)?, row.get(Field::Accel0Y)?);
    let fz = row.get(Field::Accel0Z)?;
    if fx.hypot(fy).hypot(fz) > CONTACT_G * STANDARD_GRAVITY {
        return None;
    }
    let ned = [
        row.get(Field::Vx)?,
        row.get(Field::Vy)?,
        row.get(Field::Vz)?,
    ];
    let (roll, pitch, yaw) = (
        row.get(Field::Roll)?,
        row.get(Field::Pitch)?,
        row.get(Field::Yaw)?,
    );
    let [bx, by] = ned_to_body_plane(ned, roll, pitch, yaw);
    let speed = bx.hypot(by);
    let (mut ux, mut uy) = (fx, fy);
    if speed >= TRACK_MIN_SPEED {
        let (tx, ty) = (bx / speed, by / speed);
        let against = (-(fx * tx + fy * ty)).max(0.0);
        ux += against * tx;
        uy += against * ty;
    }
    Some(ux.hypot(uy))
}

/// The body-frame x and y of a north-east-down vector, for attitude roll, pitch, yaw
/// (ArduPilot's Euler angles, applied yaw then pitch then roll).
fn ned_to_body_plane(v: [f64; 3], roll: f64, pitch: f64, yaw: f64) -> [f64; 2] {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let x = cp * cy * v[0] + cp * sy * v[1] - sp * v[2];
    let y = (sr * sp * cy - cr * sy) * v[0] + (sr * sp * sy + cr * cy) * v[1] + sr * cp * v[2];
    [x, y]
}

/// The motors' outputs, µs; `None` unless at least two motors report, every one of
/// them driven (an output at 0 is not).
fn motor_outputs(row: &Row, servos: &[usize]) -> Option<Vec<f64>> {
    if servos.len() < 2 {
        return None;
    }
    servos
        .iter()
        .map(|&i| row.get(*Field::SERVOS.get(i)?).filter(|v| *v > 0.0))
        .collect()
}

/// Lowest and highest output of the motors, as a share of their range.
fn motor_range(row: &Row, servos: &[usize]) -> Option<(f64, f64)> {
    let share = |us: f64| (us - PWM_MIN_US) / PWM_RANGE_US * 100.0;
    motor_outputs(row, servos)?
        .into_iter()
        .fold(None, |range, us| {
            let (lo, hi) = range.unwrap_or((f64::MAX, f64::MIN));
            Some((lo.min(share(us)), hi.max(share(us))))
        })
}

/// Distance on the ground between two WGS-84 points, metres (equirectangular: exact
/// enough within the few kilometres a multicopter flies from home).
pub fn ground_distance_m(lat: f64, lon: f64, lat0: f64, lon0: f64) -> f64 {
    const R: f64 = 6_371_000.0;
    let x = (lon - lon0).to_radians() * f64::midpoint(lat, lat0).to_radians().cos();
    let y = (lat - lat0).to_radians();
    R * x.hypot(y)
}

/// The IMUs of a row whose accelerometer reports something: an instance that is not
/// fitted sends zeros (SITL's third IMU does), which must not count as a disagreement.
fn imus(row: &Row) -> Vec<([f64; 3], [f64; 3])> {
    const IMU: [[Field; 6]; 3] = [
        [
            Field::Accel0X,
            Field::Accel0Y,
            Field::Accel0Z,
            Field::Gyro0X,
            Field::Gyro0Y,
            Field::Gyro0Z,
        ],
        [
            Field::Accel1X,
            Field::Accel1Y,
            Field::Accel1Z,
            Field::Gyro1X,
            Field::Gyro1Y,
            Field::Gyro1Z,
        ],
        [
            Field::Accel2X,
            Field::Accel2Y,
            Field::Accel2Z,
            Field::Gyro2X,
            Field::Gyro2Y,
            Field::Gyro2Z,
        ],
    ];
    let mut out = Vec::new();
    for f in IMU {
        let v: Vec<f64> = f.iter().map(|&f| row.get(f).unwrap_or(f64::NAN)).collect();
        if v.iter().any(|x| !x.is_finite()) || v[..3].iter().all(|&x| x == 0.0) {
            continue;
        }
        out.push(([v[0], v[1], v[2]], [v[3], v[4], v[5]]));
    }
    out
}

fn largest_pair_distance(vs: &[[f64; 3]]) -> f64 {
    let mut best = 0.0f64;
    for i in 0..vs.len() {
        for j in i + 1..vs.len() {
            let d = (0..3)
                .map(|k| (vs[i][k] - vs[j][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            best = best.max(d);
        }
    }
    best
}

/// How far apart the IMUs that report are: the largest distance between two of their
/// acceleration vectors and between two of their rotation-rate vectors. `None` with
/// fewer than two.
pub fn imu_disagreement(row: &Row) -> Option<(f64, f64)> {
    let imus = imus(row);
    if imus.len() < 2 {
        return None;
    }
    let accel: Vec<[f64; 3]> = imus.iter().map(|i| i.0).collect();
    let gyro: Vec<[f64; 3]> = imus.iter().map(|i| i.1).collect();
    Some((largest_pair_distance(&accel), largest_pair_distance(&gyro)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, values: &[(Field, f64)]) -> Row {
        let mut r = Row::empty(t);
        r.armed = Some(true);
        for &(f, v) in values {
            r.set(f, v);
        }
        r
    }

    #[test]
    fn motors_relative_to_each_other_and_the_range() {
        let mut d = Deriver::default();
        let mut r = row(
            0.0,
            &[
                (Field::Servo1, 2000.0),
                (Field::Servo2, 1500.0),
                (Field::Servo3, 1400.0),
                (Field::Servo4, 1500.0),
                // A camera trigger on output 7 is not a motor.
                (Field::Servo7, 1900.0),
            ],
        );
        d.derive(&mut r, Some(&[0, 1, 2, 3]), Some(4), None);
        assert_eq!(r.get(Field::MotorMax), Some(100.0));
        assert_eq!(r.get(Field::MotorSpread), Some(60.0));
        // No voltage, no volts per cell.
        assert_eq!(r.get(Field::VoltsPerCell), None);
        let mut idle = row(1.0, &[(Field::Servo1, 1500.0), (Field::Servo2, 0.0)]);
        d.derive(&mut idle, Some(&[0, 1]), None, None);
        assert_eq!(
            idle.get(Field::MotorSpread),
            None,
            "an output at 0 is not driven"
        );
    }

    #[test]
    fn a_gps_fix_counts_from_arming_to_disarming() {
        let mut d = Deriver::default();
        let mut fixed = |armed: Option<bool>, fix: Option<f64>| {
            let mut r = row(0.0, &[]);
            r.armed = armed;
            if let Some(f) = fix {
                r.set(Field::FixType, f);
            }
            d.derive(&mut r, None, None, None);
            r.get(Field::GpsFixSinceArmed)
        };
        assert_eq!(
            fixed(Some(true), Some(1.0)),
            Some(0.0),
            "armed without a fix"
        );
        assert_eq!(fixed(Some(true), None), Some(0.0), "no GPS reading yet");
        assert_eq!(fixed(Some(true), Some(3.0)), Some(1.0));
        assert_eq!(fixed(Some(true), Some(0.0)), Some(1.0), "the fix lost");
        assert_eq!(fixed(None, Some(0.0)), None, "armed state unknown");
        assert_eq!(fixed(Some(true), None), Some(1.0), "still the same flight");
        assert_eq!(fixed(Some(false), Some(6.0)), None, "disarmed");
        assert_eq!(
            fixed(Some(true), Some(1.0)),
            Some(0.0),
            "armed again, no fix since"
        );
    }

    /// A flying quad's row at `t`: motors spinning +1, +1, -1, -1, a yaw demand that
    /// follows the yaw rate, and `extra` µs on each motor besides.
    fn quad_in_flight(t: f64, yaw_rate: f64, extra: [f64; 4]) -> Row {
        const SPIN: [f64; 4] = [1.0, 1.0, -1.0, -1.0];
        let mut values = vec![(Field::Landed, 0.0), (Field::YawSpeed, yaw_rate)];
        for (i, f) in Field::SERVOS[..4].iter().enumerate() {
            values.push((*f, 1500.0 + 80.0 * yaw_rate * SPIN[i] + extra[i]));
        }
        row(t, &values)
    }

    fn trim_shift(d: &mut Deriver, r: &mut Row) -> Option<f64> {
        d.derive(r, Some(&[0, 1, 2, 3]), None, None);
        r.get(Field::MotorTrimShift)
    }

    #[test]
    fn a_motor_that_weakens_shifts_against_its_level_and_yaw_turns_do_not() {
        let mut d = Deriver::default();
        let turning = |t: f64| 0.6 * (t / 3.0).sin();
        // Turning teaches the spin directions, and 20 s of flight before the last 5 the
        // level; nothing is told before.
        for k in 0..120 {
            let t = f64::from(k) * 0.2;
            let told = trim_shift(&mut d, &mut quad_in_flight(t, turning(t), [0.0; 4]));
            assert_eq!(told, None, "at {t} s, before a level is known");
        }
        for k in 120..150 {
            let t = f64::from(k) * 0.2;
            trim_shift(&mut d, &mut quad_in_flight(t, turning(t), [0.0; 4]));
        }
        let mut healthy_turns = 0.0f64;
        for k in 150..300 {
            let t = f64::from(k) * 0.2;
            let shift = trim_shift(&mut d, &mut quad_in_flight(t, turning(t), [0.0; 4]));
            healthy_turns = healthy_turns.max(shift.expect("the level is known"));
        }
        assert!(
            healthy_turns < 0.01,
            "yaw turns moved the trim {healthy_turns} %"
        );
        // A stick put over moves the motors for a row: not told.
        let jab = trim_shift(
            &mut d,
            &mut quad_in_flight(60.0, turning(60.0), [0.0, 0.0, 40.0, -40.0]),
        );
        assert!(jab.is_some_and(|s| s < 0.01), "a one-row jab: {jab:?}");
        // Motor 1 loses thrust: the autopilot drives it 60 µs harder, and the motor
        // diagonally across (the same spin direction) 60 µs softer, turning or not. It
        // is told once it has held for a second, and for as long as it lasts.
        let weak = [60.0, -60.0, 0.0, 0.0];
        for k in 301..450 {
            let t = f64::from(k) * 0.2;
            let mut r = quad_in_flight(t, turning(t), weak);
            let shift = trim_shift(&mut d, &mut r).expect("still known");
            if k > 305 {
                assert!((shift - 6.0).abs() < 0.01, "at {t} s: {shift} %");
                assert_eq!(
                    r.get(Field::MotorTrimMotor),
                    Some(1.0),
                    "at {t} s: the motor driven harder"
                );
            } else {
                assert!(shift < 5.0, "at {t} s, before a second of it: {shift} %");
            }
        }
        // Half a minute on, the level has not learnt the weak motor: once it recovers,
        // it is back at its level at once.
        let mut r = quad_in_flight(90.0, turning(90.0), [0.0; 4]);
        let recovered = trim_shift(&mut d, &mut r).expect("known");
        assert!(recovered < 0.01, "recovered: {recovered} %");
        // A landing ends the flight: the next one learns its own level.
        let mut landed = quad_in_flight(91.0, 0.0, [0.0; 4]);
        landed.set(Field::Landed, 1.0);
        assert_eq!(trim_shift(&mut d, &mut landed), None);
        let again = trim_shift(&mut d, &mut quad_in_flight(92.0, 0.3, weak));
        assert_eq!(again, None, "a new flight has no level yet");
    }

    #[test]
    fn a_clock_that_stands_still_or_runs_back_does_not_grow_the_motors_memory() {
        let mut trim = MotorTrim::default();
        for k in 0..TRIM_MAX_ROWS + 10 {
            let t = if k % 2 == 0 { 5.0 } else { 4.0 };
            trim.shift(t, &[1500.0, 1500.0, 1600.0, 1400.0], Some(0.5));
        }
        assert!(trim.recent.len() <= TRIM_MAX_ROWS);
        assert!(trim.level.len() <= TRIM_MAX_ROWS);
        // Outputs that are no PWM are not taken in.
        assert_eq!(trim.shift(6.0, &[1500.0, f64::MAX], Some(0.5)), None);
    }

    #[test]
    fn disarmed_motors_are_not_judged() {
        let mut d = Deriver::default();
        let mut r = row(0.0, &[(Field::Servo1, 1000.0), (Field::Servo2, 1000.0)]);
        r.armed = Some(false);
        d.derive(&mut r, Some(&[0, 1]), None, None);
        assert_eq!(r.get(Field::MotorSpread), None);
    }

    #[test]
    fn clipping_as_a_rate_across_rows_and_not_across_a_break() {
        let mut d = Deriver::default();
        let mut a = row(0.0, &[(Field::Clipping0, 10.0), (Field::Clipping1, 2.0)]);
        d.derive(&mut a, None, None, None);
        assert_eq!(a.get(Field::ClipRate), None);
        let mut b = row(2.0, &[(Field::Clipping0, 14.0), (Field::Clipping1, 4.0)]);
        d.derive(&mut b, None, None, None);
        assert_eq!(b.get(Field::ClipRate), Some(3.0));
        d.reset();
        let mut c = row(3.0, &[(Field::Clipping0, 100.0)]);
        d.derive(&mut c, None, None, None);
        assert_eq!(c.get(Field::ClipRate), None);
    }

    /// A level vehicle heading east (yaw 90°) at `ve` m/s east, reading `fx`, `fy` m/s/s
    /// in its body's plane.
    fn heading_east(ve: f64, fx: f64, fy: f64) -> Row {
        row(
            0.0,
            &[
                (Field::Accel0X, fx),
                (Field::Accel0Y, fy),
                (Field::Accel0Z, -9.8),
                (Field::Vx, 0.0),
                (Field::Vy, ve),
                (Field::Vz, 0.0),
                (Field::Roll, 0.0),
                (Field::Pitch, 0.0),
                (Field::Yaw, 90f64.to_radians()),
            ],
        )
    }

    fn wind_lean(mut r: Row, angle_max: Option<f64>) -> f64 {
        Deriver::default().derive(&mut r, None, None, angle_max);
        r.get(Field::WindLean).expect("wind_lean derived")
    }

    #[test]
    fn drag_against_the_track_is_still_air_and_drag_across_or_behind_it_is_wind() {
        let full = STANDARD_GRAVITY * DEFAULT_ANGLE_MAX.tan();
        // Flying nose first into still air: all the drag opposes the track.
        assert!(wind_lean(heading_east(8.0, -3.0, 0.0), None) < 1e-9);
        // The same drag from the side, and from behind: the air is moving.
        assert!((wind_lean(heading_east(8.0, 0.0, full / 2.0), None) - 50.0).abs() < 1e-6);
        assert!((wind_lean(heading_east(8.0, full, 0.0), None) - 100.0).abs() < 1e-6);
        // Holding still, every push is the air's; against a 45° limit it is a smaller share.
        assert!((wind_lean(heading_east(0.2, -full, 0.0), None) - 100.0).abs() < 1e-6);
        let of_45 = wind_lean(heading_east(0.2, -full, 0.0), Some(45f64.to_radians()));
        assert!(
            (of_45 - 100.0 * DEFAULT_ANGLE_MAX.tan()).abs() < 1e-6,
            "{of_45}"
        );
        // The track is the velocity seen from the body: heading east, flying north is
        // flying to the left, so drag pointing right (+y) opposes it.
        let mut sideways = heading_east(0.0, 0.0, 3.0);
        sideways.set(Field::Vx, 8.0);
        assert!(wind_lean(sideways, None) < 1e-9);
        // Hitting the ground is not wind.
        let mut impact = heading_east(0.0, 18.0, -12.0);
        impact.set(Field::Accel0Z, -0.6);
        Deriver::default().derive(&mut impact, None, None, None);
        assert_eq!(impact.get(Field::WindLean), None);
    }

    /// Volts per cell of a 4S pack with 5 mΩ a cell, at `amps`.
    fn healthy(amps: f64) -> f64 {
        4.1 - 0.005 * amps
    }

    fn flying(t: f64, amps: f64, per_cell: f64) -> Row {
        let mut r = row(
            t,
            &[
                (Field::BatteryVoltage, per_cell * 4.0),
                (Field::BatteryCurrent, amps),
                (Field::Landed, 0.0),
            ],
        );
        r.armed = Some(true);
        r
    }

    #[test]
    fn a_sag_does_not_teach_the_pack_fit_and_a_light_load_is_not_a_sag() {
        let mut d = Deriver::default();
        let mut t = 0.0;
        let mut step = |d: &mut Deriver, amps: f64, per_cell: f64| {
            let mut r = flying(t, amps, per_cell);
            d.derive(&mut r, None, Some(4), None);
            t += 0.2;
            r.get(Field::CellSag)
        };
        // A minute of ordinary flight, 20–22 A.
        for i in 0..300 {
            let amps = 21.0 + f64::from(i % 5) * 0.5 - 1.0;
            step(&mut d, amps, healthy(amps));
        }
        // 40 s of a failing pack: 0.6 V per cell down, drawing more current to make up.
        let mut during = Vec::new();
        for _ in 0..200 {
            during.extend(step(&mut d, 25.0, healthy(25.0) - 0.6));
        }
        assert!(during.iter().all(|s| *s > 0.5), "{during:?}");
        // Recovered at its usual current: on its line again.
        for _ in 0..50 {
            let sag = step(&mut d, 19.0, healthy(19.0)).unwrap_or(f64::NAN);
            assert!(sag.abs() < 0.05, "{sag}");
        }
        // Motors spooling down at touch-down, far below any current the fit saw.
        let sag = step(&mut d, 0.5, healthy(0.5)).unwrap_or(f64::NAN);
        assert!(sag < 0.05, "{sag}");
    }

    #[test]
    fn errors_disagreements_and_cells() {
        let mut d = Deriver::default();
        let mut r = row(
            0.0,
            &[
                (Field::Roll, 0.30),
                (Field::NavRoll, 0.10),
                (Field::Accel0X, 1.0),
                (Field::Accel0Y, 0.0),
                (Field::Accel0Z, -9.8),
                (Field::Accel1X, 1.0),
                (Field::Accel1Y, 3.0),
                (Field::Accel1Z, -5.8),
                (Field::Gyro0X, 0.0),
                (Field::Gyro0Y, 0.0),
                (Field::Gyro0Z, 0.0),
                (Field::Gyro1X, 0.3),
                (Field::Gyro1Y, 0.0),
                (Field::Gyro1Z, 0.4),
                (Field::BatteryVoltage, 15.2),
                (Field::FixType, 3.0),
                (Field::GpsLat, 51.0),
                (Field::GpsLon, 0.0),
                (Field::Lat, 51.0),
                (Field::Lon, 0.0),
            ],
        );
        d.derive(&mut r, None, Some(4), None);
        assert!((r.get(Field::RollError).unwrap_or(f64::NAN) - 0.2).abs() < 1e-12);
        assert!((r.get(Field::AccelDisagreement).unwrap_or(f64::NAN) - 5.0).abs() < 1e-9);
        assert!((r.get(Field::GyroDisagreement).unwrap_or(f64::NAN) - 0.5).abs() < 1e-9);
        assert_eq!(r.get(Field::VoltsPerCell), Some(3.8));
        assert_eq!(r.get(Field::GpsOffset), Some(0.0));
    }
}
