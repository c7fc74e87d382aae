//! Exact nearest-neighbour search for scoring: a linear scan over a column-major copy of
//! the reference points.
//!
//! Training finds every reference point's neighbours with linfa-nn's k-d tree. For one
//! new row, though, a k-d tree over 17 standardised features prunes little (≈ 2 000
//! points give only 7 levels of splits): linfa-nn's query measured ≈ 19 µs of CPU against
//! ≈ 13 µs for the same exact search by the scan below, whose inner loop runs down one
//! feature's column for all points and vectorises.

use super::detector::Points;

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Columns {
    n: usize,
    /// Features that vary; the others are 0 in every point and in every query.
    dims: Vec<usize>,
    cols: Vec<f64>,
}

impl Columns {
    pub fn new(p: &Points, used: impl Fn(usize) -> bool) -> Columns {
        let n = p.len();
        let dims: Vec<usize> = (0..p.dim).filter(|&j| used(j)).collect();
        let mut cols = Vec::with_capacity(dims.len() * n);
        for &j in &dims {
            cols.extend((0..n).map(|i| p.data[i * p.dim + j]));
        }
        Columns { n, dims, cols }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Fills `out` with the `k` nearest points to `x` as (index, distance), ascending,
    /// ties by index; returns the distance to the nearest of the first `n_core` points.
    pub fn search(
        &self,
        x: &[f64],
        k: usize,
        n_core: usize,
        acc: &mut Vec<f64>,
        out: &mut Vec<(usize, f64)>,
    ) -> f64 {
        acc.clear();
        acc.resize(self.n, 0.0);
        for (c, &j) in self.dims.iter().enumerate() {
            let col = &self.cols[c * self.n..(c + 1) * self.n];
            let xj = x[j];
            for (a, &v) in acc.iter_mut().zip(col) {
                let d = v - xj;
                *a += d * d;
            }
        }
        out.clear();
        let mut worst = f64::INFINITY;
        for (i, &d) in acc.iter().enumerate() {
            if out.len() < k || d < worst {
                if out.len() == k {
                    out.pop();
                }
                let pos = out.partition_point(|&(_, e)| e <= d);
                out.insert(pos, (i, d));
                if out.len() == k {
                    worst = out[k - 1].1;
                }
            }
        }
        for o in out.iter_mut() {
            o.1 = o.1.sqrt();
        }
        acc[..n_core.min(self.n)]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_same_neighbours_as_sorting_everything() {
        let mut p = Points::new(3);
        for i in 0..200 {
            let f = i as f64;
            p.push(&[(f * 0.37).sin() * 3.0, (f * 0.11).cos(), 0.0]);
        }
        let c = Columns::new(&p, |j| j != 2);
        let x = [0.5, -0.2, 0.0];
        let (mut acc, mut out) = (Vec::new(), Vec::new());
        let core = c.search(&x, 7, 50, &mut acc, &mut out);
        let mut all: Vec<(usize, f64)> = (0..p.len())
            .map(|i| (i, super::super::detector::distance(p.row(i), &x)))
            .collect();
        all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        assert_eq!(
            out.iter().map(|o| o.0).collect::<Vec<_>>(),
            all[..7].iter().map(|o| o.0).collect::<Vec<_>>()
        );
        for (a, b) in out.iter().zip(&all) {
            assert!((a.1 - b.1).abs() < 1e-12);
        }
        let best_core = all
            .iter()
            .filter(|o| o.0 < 50)
            .map(|o| o.1)
            .fold(f64::INFINITY, f64::min);
        assert!((core - best_core).abs() < 1e-12);
    }
}
