//! IQN-ILS: interface quasi-Newton with an approximation of the inverse Jacobian from a
//! least-squares model (Degroote, Bathe and Vierendeels, Comput. Struct. 87 (2009) 793-801).
//!
//! With residuals `r_k = H(x_k) - x_k`, the secant pairs `V = [r_{i+1} - r_i]` and
//! `W = [H(x_{i+1}) - H(x_i)]`, the next iterate is `x_{k+1} = H(x_k) + W c` with `c` the
//! least-squares solution of `V c = -r_k`. Pairs from the last `reuse` instants stay in the
//! model (the "IQN-ILS(q)" variant), which is what makes the scheme cheap over a time history
//! of a linear interface. Columns that are nearly linearly dependent are filtered out of the QR
//! decomposition (Haelterman et al. 2016, filter QR1).

use nalgebra::{DMatrix, DVector};

use super::Accelerator;

/// At most this many secant pairs (the newest) enter the least squares: older ones add little
/// once the model spans the interface's active subspace, and the cost grows with their square.
const MAX_COLUMNS: usize = 64;

/// A quasi-Newton update whose residual is this many times the one before it was built on
/// stale secants: the reused instants' columns are dropped (the run restarts its history).
/// Measured: with many voids under the track (the quick study with confined strengths of the
/// granular layers, 25 open voids), the first update from reused columns overshot 10-19 times
/// the residual window after window until the passage diverged; the default passage's updates
/// grow by at most 7.5 times in its first window after the static start.
const STALE_GROWTH: f64 = 10.0;

pub struct IqnIls {
    omega0: f64,
    reuse: usize,
    filter: f64,
    /// Pairs of this instant, newest last.
    v: Vec<Vec<f64>>,
    w: Vec<Vec<f64>>,
    /// Pairs of previous instants, one entry per instant, newest last.
    old: Vec<(Vec<Vec<f64>>, Vec<Vec<f64>>)>,
    previous: Option<(Vec<f64>, Vec<f64>)>,
}

impl IqnIls {
    pub fn new(omega0: f64, reuse: usize, filter: f64) -> Self {
        IqnIls { omega0, reuse, filter, v: Vec::new(), w: Vec::new(), old: Vec::new(), previous: None }
    }

    /// All secant pairs, newest first.
    fn columns(&self) -> (Vec<&Vec<f64>>, Vec<&Vec<f64>>) {
        let mut vs: Vec<&Vec<f64>> = self.v.iter().rev().collect();
        let mut ws: Vec<&Vec<f64>> = self.w.iter().rev().collect();
        for (ov, ow) in self.old.iter().rev() {
            vs.extend(ov.iter().rev());
            ws.extend(ow.iter().rev());
        }
        (vs, ws)
    }
}

impl Accelerator for IqnIls {
    fn begin(&mut self) {
        self.v.clear();
        self.w.clear();
        self.previous = None;
    }

    fn next(&mut self, x: &[f64], x_tilde: &[f64], next: &mut [f64]) {
        let n = x.len();
        let r: Vec<f64> = x_tilde.iter().zip(x).map(|(b, a)| b - a).collect();
        if let Some((r_prev, _)) = &self.previous {
            let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if !self.old.is_empty() && norm(&r) > STALE_GROWTH * norm(r_prev) {
                self.old.clear();
            }
        }
        if let Some((r_prev, xt_prev)) = &self.previous {
            self.v.push(r.iter().zip(r_prev).map(|(a, b)| a - b).collect());
            self.w.push(x_tilde.iter().zip(xt_prev).map(|(a, b)| a - b).collect());
        }
        self.previous = Some((r.clone(), x_tilde.to_vec()));

        let (mut vs, mut ws) = self.columns();
        vs.truncate(n);
        ws.truncate(n);
        vs.truncate(MAX_COLUMNS);
        ws.truncate(MAX_COLUMNS);
        if let Some(ls) = SecantLeastSquares::new(&vs, self.filter) {
            // c = argmin |V c + r|
            let c = ls.solve(&vs, &r).map(|v| -v);
            next.copy_from_slice(x_tilde);
            for (&j, cj) in ls.keep.iter().zip(c.iter()) {
                for (o, w) in next.iter_mut().zip(ws[j].iter()) {
                    *o += w * cj;
                }
            }
            return;
        }
        // No usable secant information yet: relaxed fixed-point step.
        for ((o, a), ri) in next.iter_mut().zip(x).zip(&r) {
            *o = a + self.omega0 * ri;
        }
    }

    fn end(&mut self) {
        if self.reuse == 0 {
            return;
        }
        if !self.v.is_empty() {
            self.old.push((std::mem::take(&mut self.v), std::mem::take(&mut self.w)));
        }
        while self.old.len() > self.reuse {
            self.old.remove(0);
        }
    }

    fn carried(&self) -> Vec<(Vec<f64>, Vec<f64>)> {
        let pairs: Vec<_> = self.old.iter().flat_map(|(v, w)| v.iter().cloned().zip(w.iter().cloned())).collect();
        // The least squares takes the newest MAX_COLUMNS only.
        let skip = pairs.len().saturating_sub(MAX_COLUMNS);
        pairs.into_iter().skip(skip).collect()
    }

    fn seed(&mut self, pairs: Vec<(Vec<f64>, Vec<f64>)>) {
        if self.reuse == 0 || pairs.is_empty() {
            return;
        }
        let (v, w) = pairs.into_iter().unzip();
        self.old.push((v, w));
        while self.old.len() > self.reuse {
            self.old.remove(0);
        }
    }
}

/// The least squares `min |V c - r|` over secant columns `V`, through the Gram matrix `VᵀV`
/// (one GEMM, m x m) factorised by Cholesky column by column, in the order given (newest
/// first). A column whose part orthogonal to the ones before it is below `filter` times its
/// norm (pivot < filter² VᵢᵀVᵢ) is dropped (filter QR1 of Haelterman et al. 2016, in Gram
/// form).
pub(super) struct SecantLeastSquares {
    /// The columns kept, as indices into the given ones.
    pub keep: Vec<usize>,
    /// Cholesky factor of the kept columns' Gram matrix.
    l: DMatrix<f64>,
}

impl SecantLeastSquares {
    /// `None` when no column survives the filter (or there is none).
    pub fn new(vs: &[&Vec<f64>], filter: f64) -> Option<Self> {
        if vs.is_empty() {
            return None;
        }
        let (n, m) = (vs[0].len(), vs.len());
        let vmat = DMatrix::from_fn(n, m, |i, j| vs[j][i]);
        let mut gram = vmat.tr_mul(&vmat);
        let mut keep: Vec<usize> = (0..m).collect();
        // A dropped column leaves the Gram matrix by its row and column.
        let l = 'filter: loop {
            let k = keep.len();
            let mut l = DMatrix::<f64>::zeros(k, k);
            for j in 0..k {
                let mut d = gram[(j, j)];
                for q in 0..j {
                    d -= l[(j, q)] * l[(j, q)];
                }
                if !(d > filter * filter * gram[(j, j)]) {
                    gram = gram.remove_row(j).remove_column(j);
                    keep.remove(j);
                    continue 'filter;
                }
                let d = d.sqrt();
                l[(j, j)] = d;
                for i in j + 1..k {
                    let mut v = gram[(i, j)];
                    for q in 0..j {
                        v -= l[(i, q)] * l[(j, q)];
                    }
                    l[(i, j)] = v / d;
                }
            }
            break l;
        };
        (!keep.is_empty()).then_some(SecantLeastSquares { keep, l })
    }

    /// `c = (VᵀV)⁻¹ Vᵀ r` over the kept columns (`vs` as given to [`SecantLeastSquares::new`]).
    pub fn solve(&self, vs: &[&Vec<f64>], r: &[f64]) -> DVector<f64> {
        let rhs = DVector::from_iterator(self.keep.len(), self.keep.iter().map(|&j| vs[j].iter().zip(r).map(|(a, b)| a * b).sum::<f64>()));
        let k = self.keep.len();
        let y = self.l.solve_lower_triangular(&rhs).unwrap_or_else(|| DVector::zeros(k));
        self.l.transpose().solve_upper_triangular(&y).unwrap_or_else(|| DVector::zeros(k))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{aitken::Aitken, gauss_seidel::GaussSeidel, Accelerator};
    use super::*;

    /// A linear fixed point x = A x + b with spectral radius 0.9 (A symmetric).
    fn problem(n: usize) -> (DMatrix<f64>, DVector<f64>) {
        let q = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64).sin()).qr().q();
        let d = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 0.9 * (1.0 - 2.0 * (i % 2) as f64) * (1.0 - i as f64 / n as f64)));
        (&q * d * q.transpose(), DVector::from_fn(n, |i, _| 1.0 + i as f64))
    }

    fn iterations(acc: &mut dyn Accelerator, a: &DMatrix<f64>, b: &DVector<f64>) -> (usize, DVector<f64>) {
        let (k, x, _) = iterations_tracked(acc, a, b);
        (k, x)
    }

    /// Evaluations to converge, the fixed point, and the largest residual relative to `b`.
    fn iterations_tracked(acc: &mut dyn Accelerator, a: &DMatrix<f64>, b: &DVector<f64>) -> (usize, DVector<f64>, f64) {
        let n = b.len();
        let mut x = DVector::zeros(n);
        let mut worst: f64 = 0.0;
        acc.begin();
        for k in 1..=500 {
            let xt = a * &x + b;
            let r = (&xt - &x).norm();
            worst = worst.max(r / b.norm());
            if r <= 1e-10 * xt.norm() {
                acc.end();
                return (k, xt, worst);
            }
            let mut next = DVector::zeros(n);
            acc.next(x.as_slice(), xt.as_slice(), next.as_mut_slice());
            x = next;
        }
        (usize::MAX, x, worst)
    }

    #[test]
    fn schemes_reach_the_fixed_point_and_quasi_newton_is_fastest() {
        let n = 6;
        let (a, b) = problem(n);
        let exact = (DMatrix::identity(n, n) - &a).lu().solve(&b).unwrap();
        let (k_gs, x_gs) = iterations(&mut GaussSeidel::new(1.0), &a, &b);
        let (k_ai, x_ai) = iterations(&mut Aitken::new(0.5), &a, &b);
        let (k_qn, x_qn) = iterations(&mut IqnIls::new(0.5, 0, 1e-12), &a, &b);
        for x in [&x_gs, &x_ai, &x_qn] {
            assert!((x - &exact).norm() < 1e-8 * exact.norm());
        }
        // For a linear map, IQN-ILS is a Krylov method: at most n + 2 evaluations.
        assert!(k_qn <= n + 2, "IQN-ILS took {k_qn}");
        assert!(k_qn < k_ai && k_ai < k_gs, "GS {k_gs}, Aitken {k_ai}, IQN {k_qn}");
    }

    #[test]
    fn reuse_makes_later_instants_cheaper() {
        let n = 6;
        let (a, b) = problem(n);
        let mut qn = IqnIls::new(0.5, 4, 1e-12);
        let (first, _) = iterations(&mut qn, &a, &b);
        // Same operator, other load: the stored secants already span the space.
        let b2 = b.map(|v| v * 1.5 - 2.0);
        let (second, x) = iterations(&mut qn, &a, &b2);
        let exact = (DMatrix::identity(n, n) - &a).lu().solve(&b2).unwrap();
        assert!((x - exact).norm() < 1e-8 * b2.norm());
        assert!(second < first, "first {first}, second {second}");
        assert!(second <= 3, "second {second}");
    }

    /// What one run's instant carries (`carried`) seeds another run's scheme (`seed`, the
    /// study's static start from the last passage's): on the same operator under a load a
    /// little changed, as the settlement changes the static start from passage to passage, the
    /// seeded scheme converges to the new fixed point in a few evaluations, a fresh one takes
    /// as many as the first run did.
    #[test]
    fn carried_pairs_seed_another_run() {
        let n = 12;
        let (a, b) = problem(n);
        let mut first = IqnIls::new(0.5, 8, 1e-12);
        let (k_first, _) = iterations(&mut first, &a, &b);
        let pairs = first.carried();
        // One pair per update after the first (the last evaluation converged, no update).
        assert_eq!(pairs.len(), k_first - 2);
        let b2 = b.map(|v| v * 1.01 + 0.003);
        let mut seeded = IqnIls::new(0.5, 8, 1e-12);
        seeded.seed(pairs);
        let (k_seeded, x) = iterations(&mut seeded, &a, &b2);
        let (k_fresh, _) = iterations(&mut IqnIls::new(0.5, 8, 1e-12), &a, &b2);
        let exact = (DMatrix::identity(n, n) - &a).lu().solve(&b2).unwrap();
        println!("first run {k_first}, seeded {k_seeded}, fresh {k_fresh} evaluations");
        assert!((x - exact).norm() < 1e-8 * b2.norm());
        assert!(k_seeded <= 3, "seeded: {k_seeded} evaluations");
        assert!(k_fresh > 2 * k_seeded, "fresh {k_fresh} against seeded {k_seeded}");
        // Without reuse there is nothing to carry, and a seed is ignored.
        let mut none = IqnIls::new(0.5, 0, 1e-12);
        iterations(&mut none, &a, &b);
        assert!(none.carried().is_empty());
        none.seed(first.carried());
        assert!(none.old.is_empty());
    }

    /// Secants reused from an instant whose operator was another (here: the sign of the map's
    /// coupling flipped, as a support lifting off flips the track's response) make the first
    /// update overshoot. The update whose residual grows tenfold drops them, and the instant
    /// converges as without reuse; the largest residual stays bounded.
    #[test]
    fn stale_reused_secants_are_dropped() {
        let n = 8;
        let (a, b) = problem(n);
        let stale = a.map(|v| -3.0 * v);
        let mut reused = IqnIls::new(0.5, 4, 1e-12);
        iterations(&mut reused, &stale, &b);
        let (k, _, worst) = iterations_tracked(&mut reused, &a, &b);
        let (k_fresh, _) = iterations(&mut IqnIls::new(0.5, 0, 1e-12), &a, &b);
        println!("after stale secants: {k} evaluations (fresh {k_fresh}), largest residual {worst:.2} of the load");
        assert!(reused.old.len() <= 1, "the stale instant's columns were dropped");
        assert!(k <= k_fresh + 3, "{k} evaluations against {k_fresh} without reuse");
        assert!(worst < 50.0, "the residual grew to {worst} times the load");
    }
}
