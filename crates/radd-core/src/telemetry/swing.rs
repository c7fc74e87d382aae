//! How far the body rates swing within the last second, from the rate samples themselves.
//!
//! A row's roll rate is the mean of its samples, and a rate loop that oscillates faster
//! than the telemetry samples it averages out of that mean (two samples of opposite sign
//! make a row of nothing). The spread of the samples does not average out: a sinusoid
//! sampled at any rate has a spread of about its amplitude over √2 (between half of it
//! and all of it over one second, when the samples alias it).
//! Manoeuvres swing the rates too, but slowly and by less: the simulated quads' normal
//! flights stay under 0.31 rad/s and a real quad flown by hand under 0.46
//! (docs/guide/vehicles.md).

use std::collections::VecDeque;

use super::field::Field;

/// The trailing time the spread is taken over, s: one second, as rules judge.
pub const SWING_S: f64 = 1.0;
/// Fewest samples of each rate in that second for a spread to mean anything: a link that
/// carries ATTITUDE at 4 Hz gives four.
const MIN_SAMPLES: usize = 4;

/// The roll and pitch rate samples of the last [`SWING_S`].
#[derive(Debug, Default)]
pub struct RateSwing {
    roll: VecDeque<(f64, f64)>,
    pitch: VecDeque<(f64, f64)>,
}

impl RateSwing {
    pub fn new() -> RateSwing {
        RateSwing::default()
    }

    /// Takes a sample of `field` at vehicle time `t`; other fields are ignored.
    pub fn push(&mut self, field: Field, t: f64, v: f64) {
        let ring = match field {
            Field::RollSpeed => &mut self.roll,
            Field::PitchSpeed => &mut self.pitch,
            _ => return,
        };
        if !(v.is_finite() && t.is_finite()) {
            return;
        }
        ring.push_back((t, v));
        while ring.front().is_some_and(|&(t0, _)| t0 <= t - SWING_S) {
            ring.pop_front();
        }
    }

    /// Forgets every sample (a break in the stream, a reboot).
    pub fn clear(&mut self) {
        self.roll.clear();
        self.pitch.clear();
    }

    /// The spread of the rates over the second before `end`, rad/s: the roll and pitch
    /// rates' standard deviations combined (the root of the summed variances). `None`
    /// with fewer than `MIN_SAMPLES` of either.
    pub fn before(&self, end: f64) -> Option<f64> {
        let var = |ring: &VecDeque<(f64, f64)>| {
            let (n, sum, sq) = ring
                .iter()
                .filter(|&&(t, _)| t > end - SWING_S && t < end)
                .fold((0usize, 0.0, 0.0), |(n, s, q), &(_, v)| {
                    (n + 1, s + v, q + v * v)
                });
            (n >= MIN_SAMPLES).then(|| {
                let mean = sum / n as f64;
                (sq / n as f64 - mean * mean).max(0.0)
            })
        };
        Some((var(&self.roll)? + var(&self.pitch)?).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples of `f` at `rate_hz` from 0 until just before `end`.
    fn fed_until(end: f64, rate_hz: f64, f: impl Fn(f64) -> f64) -> RateSwing {
        let mut s = RateSwing::new();
        let n = (end * rate_hz).ceil() as usize;
        for i in 0..n {
            let t = i as f64 / rate_hz;
            s.push(Field::RollSpeed, t, f(t));
            s.push(Field::PitchSpeed, t, 0.0);
        }
        s
    }

    fn fed(rate_hz: f64, f: impl Fn(f64) -> f64) -> RateSwing {
        fed_until(3.0, rate_hz, f)
    }

    #[test]
    fn an_oscillation_faster_than_the_samples_keeps_its_spread() {
        // Oscillations of 1 rad/s near and past half the sample rate: a row's mean of
        // their samples is near nothing, but the samples' spread stays between half the
        // amplitude and all of it (1/√2 on average; an aliased wave beats), at any rate
        // and wherever the second ends.
        for hz in [3.3, 4.7, 7.9] {
            let wave = |t: f64| (std::f64::consts::TAU * hz * t).sin();
            for rate in [10.0, 25.0, 400.0] {
                for end in [1.5, 2.0, 2.35, 3.0] {
                    let got = fed_until(end, rate, wave).before(end).unwrap();
                    assert!(
                        got > 0.5 && got <= 1.0,
                        "{hz} Hz at {rate} Hz to {end}: {got}"
                    );
                }
            }
        }
        // A steady turn swings nothing.
        assert!(fed(10.0, |_| 0.5).before(3.0).unwrap() < 1e-9);
    }

    #[test]
    fn too_few_samples_or_old_ones_say_nothing() {
        let s = fed(2.0, |t| t);
        assert_eq!(s.before(3.0), None, "two samples a second");
        let s = fed(10.0, |t| t);
        assert_eq!(s.before(10.0), None, "nothing in the last second");
        let mut s = fed(10.0, |t| t);
        s.clear();
        assert_eq!(s.before(3.0), None);
    }
}
