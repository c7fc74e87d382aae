//! The rows of the last second combined as one row: what the rules and the ensemble judge
//! when rows are shorter than the one-second rows their bounds were chosen, mined and
//! trained on. Each short row is judged as the second that ends with it.

use std::borrow::Cow;
use std::collections::VecDeque;

use super::derived;
use super::field::{Combine, FIELDS, Field};
use super::row::{HeldFields, Row};

/// Seconds of rows the rules judge together: the defaults' bounds were chosen on
/// one-second rows, `radd mine` mines on them. A real motor touches its ceiling, and a
/// hand-flown quad lags its target by 20°, for a fraction of a second in a hard
/// manoeuvre; ArduCopter's own thrust-loss check waits for a second of saturation
/// (`THRUST_LOSS_CHECK_TRIGGER_SEC`). At 1 row/s this is the row itself.
pub const JUDGED_SPAN_S: f64 = 1.0;

/// One row's time and values, and which of them it carried from an earlier row.
#[derive(Debug, Clone)]
struct SpanRow {
    t: f64,
    values: Box<[f64; Field::COUNT]>,
    held: HeldFields,
}

/// The values of the rows of the last `length_s` seconds.
#[derive(Debug, Clone)]
pub struct Span {
    length_s: f64,
    rows: VecDeque<SpanRow>,
}

impl Span {
    pub fn new(length_s: f64) -> Span {
        Span {
            length_s,
            rows: VecDeque::new(),
        }
    }

    /// Rows in the span.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The newest row's time, if any.
    pub fn last_t(&self) -> Option<f64> {
        self.rows.back().map(|r| r.t)
    }

    /// Takes `row` in, forgetting rows a span or more before it and rows from after it (a
    /// clock that went back).
    pub fn push(&mut self, row: &Row) {
        let t = row.t;
        let mut freed = None;
        while self
            .rows
            .front()
            .is_some_and(|r| !(t - r.t < self.length_s - 1e-9 && r.t <= t))
        {
            freed = self.rows.pop_front().map(|r| r.values);
        }
        // Every row passes through here: the buffer of a row let go is reused rather
        // than another allocated.
        let values = match freed {
            Some(mut values) => {
                values.copy_from_slice(&row.values[..]);
                values
            }
            None => row.values.clone(),
        };
        self.rows.push_back(SpanRow {
            t,
            values,
            held: row.held,
        });
    }

    /// The newest row with its values combined over the span, field by field as the
    /// assembler combines samples (means, angles on the circle, the last reading), from
    /// the rows that sampled the field: a value a row carried from an earlier one counts
    /// only when no row of the span sampled it. The derived fields of the row's own
    /// values are then worked out again from the combined ones, as a one-second row's
    /// are from its samples ([`derived::derive_instant`]). A value the newest row lacks,
    /// or holds as no number, stays so: a row is not judged on older readings alone. A
    /// span of one row is that row, not a copy of it.
    pub fn combined<'r>(&self, newest: &'r Row) -> Cow<'r, Row> {
        if self.rows.len() < 2 {
            return Cow::Borrowed(newest);
        }
        let mut out = newest.clone();
        // Fields every row carried: then the carried values are all there is.
        let held_by_all = self
            .rows
            .iter()
            .fold(HeldFields::all(), |all, r| all.intersection(r.held));
        for (i, info) in FIELDS.iter().enumerate() {
            if !out.values[i].is_finite() {
                continue;
            }
            let skip_held = !held_by_all.contains(i);
            let mut values = self
                .rows
                .iter()
                .filter(|r| !(skip_held && r.held.contains(i)))
                .map(|r| r.values[i])
                .filter(|v| v.is_finite());
            out.values[i] = match info.combine {
                Combine::Last => values.next_back().unwrap_or(f64::NAN),
                Combine::Max => values.fold(f64::NAN, f64::max),
                Combine::Mean => {
                    let (sum, n) = values.fold((0.0, 0u32), |(s, n), v| (s + v, n + 1));
                    if n == 0 { f64::NAN } else { sum / f64::from(n) }
                }
                Combine::AngleRad | Combine::AngleDeg => {
                    let deg = info.combine == Combine::AngleDeg;
                    let (c, s, n) = values.fold((0.0, 0.0, 0u32), |(c, s, n), v| {
                        let r = if deg { v.to_radians() } else { v };
                        (c + r.cos(), s + r.sin(), n + 1)
                    });
                    if n == 0 {
                        f64::NAN
                    } else if deg {
                        s.atan2(c).to_degrees().rem_euclid(360.0)
                    } else {
                        s.atan2(c)
                    }
                }
            };
        }
        derived::derive_instant(&mut out);
        Cow::Owned(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, roll: f64, heading: f64) -> Row {
        let mut r = Row::empty(t);
        r.set(Field::Roll, roll);
        r.set(Field::Heading, heading);
        r
    }

    #[test]
    fn a_short_row_is_judged_as_the_second_that_ends_with_it() {
        let mut span = Span::new(JUDGED_SPAN_S);
        for (i, (roll, heading)) in [
            (0.0, 350.0),
            (0.2, 10.0),
            (0.4, 350.0),
            (0.6, 10.0),
            (0.8, 350.0),
            (1.0, 10.0),
        ]
        .into_iter()
        .enumerate()
        {
            span.push(&row(i as f64 * 0.2, roll, heading));
        }
        // The rows of 0.2–1.0 s: the first is a second before the newest and has gone.
        assert_eq!(span.len(), 5);
        let newest = row(1.0, 1.0, 10.0);
        let c = span.combined(&newest);
        let roll = c.get(Field::Roll).unwrap_or(f64::NAN);
        assert!((roll - 0.6).abs() < 1e-9, "{roll}");
        let heading = c.get(Field::Heading).unwrap_or(f64::NAN);
        assert!(!(5.0..=355.0).contains(&heading), "{heading}");
        // What the newest row lacks stays missing.
        let mut blank = Row::empty(1.0);
        blank.set(Field::Heading, 10.0);
        assert_eq!(span.combined(&blank).get(Field::Roll), None);
        // At one row a second the span is the row itself.
        let mut one = Span::new(JUDGED_SPAN_S);
        one.push(&row(0.0, 0.5, 0.0));
        let newest = row(1.0, 0.1, 0.0);
        one.push(&newest);
        assert_eq!(one.len(), 1);
        assert!(matches!(one.combined(&newest), Cow::Borrowed(_)));
    }
    #[test]
    fn the_second_counts_only_sampled_values_and_derives_its_errors_from_them() {
        let mut span = Span::new(JUDGED_SPAN_S);
        // The attitude is sampled every row, the target in every other one; the rows
        // between carry the target of the row before, and their own error with it.
        for (i, (roll, target)) in [(0.1, 0.0), (0.2, 0.0), (0.3, 0.2), (0.4, 0.2), (0.5, 0.4)]
            .into_iter()
            .enumerate()
        {
            let mut r = row(i as f64 * 0.2, roll, 0.0);
            r.set(Field::NavRoll, target);
            if i % 2 == 1 {
                r.held.insert(Field::NavRoll.index());
            }
            super::derived::derive_instant(&mut r);
            span.push(&r);
        }
        let newest = {
            let mut r = row(0.8, 0.5, 0.0);
            r.set(Field::NavRoll, 0.4);
            r.set(Field::RollError, 0.1);
            r
        };
        let c = span.combined(&newest);
        // The target's mean over the rows that sampled it: 0.0, 0.2, 0.4.
        let target = c.get(Field::NavRoll).unwrap_or(f64::NAN);
        assert!((target - 0.2).abs() < 1e-9, "{target}");
        // The error is the second's attitude (0.3) less its target, not the mean of the
        // rows' errors (0.14, with the carried targets in it).
        let error = c.get(Field::RollError).unwrap_or(f64::NAN);
        assert!((error - 0.1).abs() < 1e-9, "{error}");
        // A field no row of the second sampled keeps the values carried.
        let mut held_only = Span::new(JUDGED_SPAN_S);
        for t in [0.0, 0.2] {
            let mut r = row(t, 0.0, 0.0);
            r.set(Field::NavRoll, 0.3);
            r.held.insert(Field::NavRoll.index());
            held_only.push(&r);
        }
        let mut r = row(0.2, 0.0, 0.0);
        r.set(Field::NavRoll, 0.3);
        assert_eq!(held_only.combined(&r).get(Field::NavRoll), Some(0.3));
    }
}
