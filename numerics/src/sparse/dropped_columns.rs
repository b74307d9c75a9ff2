//! Dense columns without their negligible rows: each column's entries below a tolerance times
//! its largest magnitude dropped, the rest kept in f32 as runs of consecutive rows.
//!
//! Why: two matrices the coupled passage streams once or twice per soil step decay fast away
//! from their diagonal, in an order that numbers the unknowns along the track.
//! - The soil's `Z_E = K_eff⁻¹ Eᵀ` (`[soil] interface_drop_tolerance`): a column is the step's
//!   displacement under a unit load at one interface node, and the step matrix is dominated by
//!   its mass term. About 5% of its entries on the default mesh are above 1e-8 of their
//!   column's largest; as runs, 7.6% are stored.
//! - The orchestrator's track-soil preconditioner `(I - J0)⁻¹ - I`
//!   (`[coupling.track_soil] jacobian_drop_tolerance`): the track spreads a support point's
//!   load over a few metres, so 5.6% of the default interface's entries are stored at 1e-7.
//!
//! What a dropped entry changes: `(Zᵀ r)_c` by at most `τ max|Z[:, c]| Σ|r_i|` over the dropped
//! rows, with `τ` the tolerance; the f32 entries kept already round by 6e-8 of themselves.

/// Rows between two kept entries of a column up to which they stay in one run: a run's start
/// and length cost about as much as this many values read.
const RUN_GAP: usize = 32;

/// Columns of `n` rows, each as runs of consecutive rows: the entries of a run in f32.
#[derive(Debug, Clone)]
pub struct DroppedColumns {
    n: usize,
    /// Column `c`'s runs are `runs[run_start[c]..run_start[c + 1]]`, each `(first row, offset
    /// into values, length)`.
    run_start: Vec<usize>,
    runs: Vec<(u32, u32, u32)>,
    values: Vec<f32>,
}

impl DroppedColumns {
    /// The `n x cols` column-major `z` without each column's entries below `tolerance` times
    /// its largest magnitude; 0 keeps every entry (one run per column).
    pub fn new<T: Copy + Into<f64>>(z: &[T], n: usize, tolerance: f64) -> Self {
        let cols = if n == 0 { 0 } else { z.len() / n };
        let mut out = DroppedColumns { n, run_start: Vec::with_capacity(cols + 1), runs: Vec::new(), values: Vec::new() };
        out.run_start.push(0);
        for c in 0..cols {
            let column = &z[c * n..(c + 1) * n];
            let largest = column.iter().fold(0.0f64, |m, &v| m.max(v.into().abs()));
            let floor = tolerance * largest;
            let kept = |v: T| tolerance <= 0.0 || v.into().abs() >= floor;
            let mut run: Option<(usize, usize)> = None;
            for (i, &v) in column.iter().enumerate() {
                if !kept(v) {
                    continue;
                }
                run = match run {
                    Some((first, end)) if i - end <= RUN_GAP => Some((first, i + 1)),
                    Some((first, end)) => {
                        out.push_run(column, first, end);
                        Some((i, i + 1))
                    }
                    None => Some((i, i + 1)),
                };
            }
            if let Some((first, end)) = run {
                out.push_run(column, first, end);
            }
            out.run_start.push(out.runs.len());
        }
        out
    }

    fn push_run<T: Copy + Into<f64>>(&mut self, column: &[T], first: usize, end: usize) {
        self.runs.push((first as u32, self.values.len() as u32, (end - first) as u32));
        self.values.extend(column[first..end].iter().map(|&v| v.into() as f32));
    }

    pub fn columns(&self) -> usize {
        self.run_start.len().saturating_sub(1)
    }

    /// Entries stored, of `n x columns`.
    pub fn stored(&self) -> usize {
        self.values.len()
    }

    /// The fraction of the `n x columns` entries stored.
    pub fn kept_fraction(&self) -> f64 {
        self.stored() as f64 / (self.n * self.columns()).max(1) as f64
    }

    fn runs_of(&self, c: usize) -> impl Iterator<Item = (usize, &[f32])> {
        self.runs[self.run_start[c]..self.run_start[c + 1]].iter().map(|&(first, offset, len)| (first as usize, &self.values[offset as usize..(offset + len) as usize]))
    }

    /// `Z[:, c]ᵀ r`, summed in f64 (`r` of `n` rows).
    pub fn dot(&self, c: usize, r: &[f64]) -> f64 {
        self.runs_of(c).map(|(first, v)| dot_f32_f64(v, &r[first..first + v.len()])).sum()
    }

    /// `out += q Z[:, c]`.
    pub fn add_scaled(&self, c: usize, q: f64, out: &mut [f64]) {
        for (first, v) in self.runs_of(c) {
            for (o, &z) in out[first..first + v.len()].iter_mut().zip(v) {
                *o += z as f64 * q;
            }
        }
    }
}

/// `Σ a_i b_i` in f64, eight partial sums (vectorised; one sum is bound by add latency).
fn dot_f32_f64(a: &[f32], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for q in 0..8 {
            acc[q] += x[q] as f64 * y[q];
        }
    }
    let tail: f64 = ar.iter().zip(br).map(|(&x, &y)| x as f64 * y).sum();
    acc.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two columns decaying tenfold a row from rows 3 and 60: the runs hold exactly the entries
    /// within the tolerance (and the gaps between them up to `RUN_GAP`), the products equal the
    /// dense ones without the dropped entries.
    #[test]
    fn dropped_rows_leave_the_products_of_the_kept_ones() {
        let n = 100;
        let mut z = vec![0.0f64; 2 * n];
        for i in 0..n {
            z[i] = 10f64.powi(-(i as i32 - 3).abs());
            z[n + i] = -2.0 * 10f64.powi(-(i as i32 - 60).abs());
        }
        z[n + 99] = 1e-3; // a far entry above the tolerance: a run of its own
        let cols = DroppedColumns::new(&z, n, 1e-4);
        assert_eq!(cols.columns(), 2);
        assert_eq!(cols.runs_of(0).map(|(f, v)| (f, v.len())).collect::<Vec<_>>(), vec![(0, 8)], "rows 0-7: 1e-4 of the largest is row 7");
        assert_eq!(cols.runs_of(1).map(|(f, v)| (f, v.len())).collect::<Vec<_>>(), vec![(56, 9), (99, 1)]);
        let r: Vec<f64> = (0..n).map(|i| 1.0 + 0.01 * i as f64).collect();
        for c in 0..2 {
            let kept: f64 = (0..n).filter(|&i| z[c * n + i].abs() >= 1e-4 * if c == 0 { 1.0 } else { 2.0 }).map(|i| (z[c * n + i] as f32) as f64 * r[i]).sum();
            assert!((cols.dot(c, &r) - kept).abs() <= 1e-14 * kept.abs(), "column {c}: {} against {kept}", cols.dot(c, &r));
        }
        let mut out = vec![0.0; n];
        cols.add_scaled(1, 0.5, &mut out);
        assert_eq!(out[60], -1.0);
        assert_eq!(out[99], (1e-3f32 as f64) * 0.5);
        assert_eq!(out[55], 0.0);
        let dense = DroppedColumns::new(&z, n, 0.0);
        assert_eq!(dense.stored(), 2 * n, "tolerance 0 keeps every entry");
    }
}
