//! Exact nearest-neighbour search for scoring: a linear scan over a blocked copy of the
//! reference points.
//!
//! Training finds every reference point's neighbours with linfa-nn's k-d tree. For one
//! new row, though, a k-d tree over 17 standardised features prunes little (≈ 2 000
//! points give only 7 levels of splits): linfa-nn's query measured ≈ 19 µs of CPU against
//! ≈ 13 µs for a plain column scan. The scan here sums blocks of points in registers and
//! sorts only the few points that can be neighbours (≈ 7.7 µs for the bundled model's
//! 1 697 points; `benches/engine.rs` measures the whole per-row path). The distances and
//! neighbours are the same, to the bit, as a naive search's.

use std::borrow::Cow;

use super::detector::Points;

/// Points per block: a block's distances are summed in registers, one feature at a time,
/// so the running sums never go through memory. Eight f64 fill four SSE2 (or two AVX)
/// registers; more spills on the baseline x86-64 and ARM targets radd is built for.
const LANES: usize = 8;

/// Buffers a search reuses from row to row.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    /// Squared distance to every point.
    squared: Vec<f64>,
    /// The least squared distance in each block.
    block_least: Vec<f64>,
    selection: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Columns {
    n: usize,
    /// Features that vary; the others are 0 in every point and in every query.
    dims: Vec<usize>,
    /// Blocks of `LANES` points; within a block, feature-major (the `LANES` values of the
    /// first used feature, then the second…). The last block is padded with zeros.
    blocks: Vec<[f64; LANES]>,
}

impl Columns {
    pub fn new(p: &Points, used: impl Fn(usize) -> bool) -> Columns {
        let n = p.len();
        let dims: Vec<usize> = (0..p.dim).filter(|&j| used(j)).collect();
        let mut blocks = Vec::with_capacity(n.div_ceil(LANES) * dims.len());
        for first in (0..n).step_by(LANES) {
            for &j in &dims {
                let mut lane = [0.0; LANES];
                for (l, v) in lane.iter_mut().enumerate() {
                    if first + l < n {
                        *v = p.data[(first + l) * p.dim + j];
                    }
                }
                blocks.push(lane);
            }
        }
        Columns { n, dims, blocks }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Calls `visit(b, squared distances)` for every block of points, in index order:
    /// `distances[l]` is that of point `b * LANES + l`; lanes past the last point hold
    /// padding. Each sum runs feature by feature in feature order, as
    /// `detector::distance` does, so the results are the same to the bit.
    // Measured (benches/ensemble): the scan is the scorer's hot loop, and without the
    // hint the closure is not always inlined into it.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn for_each_block(&self, x: &[f64], mut visit: impl FnMut(usize, &[f64; LANES])) {
        let query: Cow<'_, [f64]> = if self.dims.len() == x.len() {
            Cow::Borrowed(x)
        } else {
            Cow::Owned(self.dims.iter().map(|&j| x[j]).collect())
        };
        if query.is_empty() {
            // No feature varies: every point is at distance 0.
            for b in 0..self.n.div_ceil(LANES) {
                visit(b, &[0.0; LANES]);
            }
            return;
        }
        for (b, block) in self.blocks.chunks_exact(query.len()).enumerate() {
            visit(b, &squares(block, &query));
        }
    }

    /// Calls `visit(i, squared distance)` for every point, in index order (see
    /// `for_each_block`).
    // Measured (benches/ensemble): the scan is the scorer's hot loop, and without the
    // hint the closure is not always inlined into it.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    pub fn for_each_squared(&self, x: &[f64], mut visit: impl FnMut(usize, f64)) {
        self.for_each_block(x, |b, block| {
            let first = b * LANES;
            for (l, &d) in block[..LANES.min(self.n - first)].iter().enumerate() {
                visit(first + l, d);
            }
        });
    }

    /// Fills `out` with the `k` nearest points to `x` as (index, distance), ascending,
    /// ties by index; returns the distance to the nearest of the first `n_core` points.
    pub fn search(
        &self,
        x: &[f64],
        k: usize,
        n_core: usize,
        scratch: &mut Scratch,
        out: &mut Vec<(usize, f64)>,
    ) -> f64 {
        let Scratch {
            squared,
            block_least,
            selection,
        } = scratch;
        // Every block below overwrites all its lanes: only the length needs setting, and
        // zeroing the whole buffer first was a pass over memory per search.
        squared.resize(self.n.div_ceil(LANES) * LANES, 0.0);
        block_least.clear();
        self.for_each_block(x, |b, block| {
            squared[b * LANES..(b + 1) * LANES].copy_from_slice(block);
            block_least.push(least(&block[..LANES.min(self.n - b * LANES)]));
        });
        let nearest_core = least(&squared[..n_core.min(self.n)]);
        out.clear();
        let k = k.min(self.n);
        if k > 0 {
            // The k nearest blocks' nearest points are k points, so the k-th least of the
            // blocks' least distances bounds the k-th distance: only blocks within it
            // can hold a neighbour, and only their points within it are sorted.
            let bound = if block_least.len() > k {
                selection.clear();
                selection.extend_from_slice(block_least);
                *selection.select_nth_unstable_by(k - 1, f64::total_cmp).1
            } else {
                f64::INFINITY
            };
            for (b, &l) in block_least.iter().enumerate() {
                if l <= bound {
                    let first = b * LANES;
                    let end = (first + LANES).min(self.n);
                    out.extend(
                        (first..end)
                            .zip(&squared[first..end])
                            .filter(|&(_, &d)| d <= bound)
                            .map(|(i, &d)| (i, d)),
                    );
                }
            }
            let by_distance =
                |a: &(usize, f64), b: &(usize, f64)| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0));
            if out.len() > k {
                out.select_nth_unstable_by(k - 1, by_distance);
                out.truncate(k);
            }
            out.sort_unstable_by(by_distance);
        }
        for o in out.iter_mut() {
            o.1 = o.1.sqrt();
        }
        nearest_core.sqrt()
    }
}

/// The least value, lane by lane so that the comparisons do not wait on each other.
fn least(values: &[f64]) -> f64 {
    let mut lanes = [f64::INFINITY; LANES];
    let chunks = values.chunks_exact(LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for (m, &v) in lanes.iter_mut().zip(chunk) {
            if v < *m {
                *m = v;
            }
        }
    }
    lanes
        .iter()
        .chain(rest)
        .fold(f64::INFINITY, |m, &v| if v < m { v } else { m })
}

/// Each lane's squared distance to `query`, summed feature by feature.
#[allow(clippy::inline_always)]
#[inline(always)]
fn squares(block: &[[f64; LANES]], query: &[f64]) -> [f64; LANES] {
    let mut sum = [0.0f64; LANES];
    for (lane, &xj) in block.iter().zip(query) {
        for (s, &v) in sum.iter_mut().zip(lane) {
            let d = v - xj;
            *s += d * d;
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The k nearest by (distance, index), by sorting every point.
    fn naive(p: &Points, x: &[f64], k: usize, n_core: usize) -> (Vec<(usize, f64)>, f64) {
        let mut all: Vec<(usize, f64)> = (0..p.len())
            .map(|i| (i, super::super::detector::distance(p.row(i), x)))
            .collect();
        all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let core = all
            .iter()
            .filter(|o| o.0 < n_core)
            .map(|o| o.1)
            .fold(f64::INFINITY, f64::min);
        all.truncate(k);
        (all, core)
    }

    fn assert_same(got: &[(usize, f64)], core: f64, want: &(Vec<(usize, f64)>, f64)) {
        assert_eq!(
            got.iter().map(|o| o.0).collect::<Vec<_>>(),
            want.0.iter().map(|o| o.0).collect::<Vec<_>>()
        );
        for (a, b) in got.iter().zip(&want.0) {
            assert_eq!(a.1.to_bits(), b.1.to_bits());
        }
        assert_eq!(core.to_bits(), want.1.to_bits());
    }

    #[test]
    fn finds_the_same_neighbours_as_sorting_everything() {
        let mut p = Points::new(3);
        // Not a multiple of the block size: the padded last block must not leak in.
        for i in 0..203 {
            let f = f64::from(i);
            p.push(&[(f * 0.37).sin() * 3.0, (f * 0.11).cos(), 0.0]);
        }
        let c = Columns::new(&p, |j| j != 2);
        let (mut scratch, mut out) = (Scratch::default(), Vec::new());
        // The origin is where the padding lanes sit.
        for x in [[0.5, -0.2, 0.0], [0.0, 0.0, 0.0], [9.0, 9.0, 0.0]] {
            for (k, n_core) in [(7, 50), (19, 203), (1, 0), (250, 7)] {
                let core = c.search(&x, k, n_core, &mut scratch, &mut out);
                assert_same(&out, core, &naive(&p, &x, k, n_core));
            }
        }
    }

    #[test]
    fn ties_go_to_the_lower_index() {
        // Many copies of few points: every bound falls on a tie.
        let mut p = Points::new(2);
        for i in 0..100 {
            p.push(&[f64::from(i % 3), 0.0]);
        }
        let c = Columns::new(&p, |_| true);
        let (mut scratch, mut out) = (Scratch::default(), Vec::new());
        for k in [0, 1, 5, 33, 34, 40, 100] {
            let core = c.search(&[1.0, 0.0], k, 10, &mut scratch, &mut out);
            assert_same(&out, core, &naive(&p, &[1.0, 0.0], k, 10));
        }
    }
}
