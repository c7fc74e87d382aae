//! The rows of the last second combined as one row: what the rules and the ensemble judge
//! when rows are shorter than the one-second rows their bounds were chosen, mined and
//! trained on. Each short row is judged as the second that ends with it.

use std::borrow::Cow;
use std::collections::VecDeque;

use super::field::{Combine, FIELDS, Field};
use super::row::Row;

/// Seconds of rows the rules judge together: the defaults' bounds were chosen on
/// one-second rows, `radd mine` mines on them. A real motor touches its ceiling, and a
/// hand-flown quad lags its target by 20°, for a fraction of a second in a hard
/// manoeuvre; ArduCopter's own thrust-loss check waits for a second of saturation
/// (`THRUST_LOSS_CHECK_TRIGGER_SEC`). At 1 row/s this is the row itself.
pub const JUDGED_SPAN_S: f64 = 1.0;

/// The values of the rows of the last `length_s` seconds.
#[derive(Debug, Clone)]
pub struct Span {
    length_s: f64,
    rows: VecDeque<(f64, Box<[f64; Field::COUNT]>)>,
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
        self.rows.back().map(|(t, _)| *t)
    }

    /// Takes `row` in, forgetting rows a span or more before it and rows from after it (a
    /// clock that went back).
    pub fn push(&mut self, row: &Row) {
        let t = row.t;
        let mut freed = None;
        while self
            .rows
            .front()
            .is_some_and(|(t0, _)| !(t - t0 < self.length_s - 1e-9 && *t0 <= t))
        {
            freed = self.rows.pop_front().map(|(_, values)| values);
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
        self.rows.push_back((t, values));
    }

    /// The newest row with its values combined over the span, field by field as the
    /// assembler combines samples (means, angles on the circle, the last reading). A
    /// value the newest row lacks, or holds as no number, stays so: a row is not judged
    /// on older readings alone. A span of one row is that row, not a copy of it.
    pub fn combined<'r>(&self, newest: &'r Row) -> Cow<'r, Row> {
        if self.rows.len() < 2 {
            return Cow::Borrowed(newest);
        }
        let mut out = newest.clone();
        for (i, info) in FIELDS.iter().enumerate() {
            if !out.values[i].is_finite() {
                continue;
            }
            let mut values = self
                .rows
                .iter()
                .map(|(_, v)| v[i])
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
}
