//! Springs removed from a factorised matrix, by the Woodbury identity.
//!
//! With `A = A_b - U D Uᵀ`, `A_b` factorised, `U`'s columns sparse (each removed spring's DOF
//! weights) and `D` diagonal (their stiffness):
//!
//! `A⁻¹ b = x + Y C⁻¹ Uᵀ x`,  `x = A_b⁻¹ b`,  `Y = A_b⁻¹ U`,  `C = D⁻¹ - Uᵀ Y`.
//!
//! `C` is `r x r` for `r` removed springs, and positive definite when `A` is (a Schur
//! complement of `[A_b U; Uᵀ D⁻¹]`). So a system that differs from a factorised one by a few
//! springs (the voids under a track, whose support springs the soil loses) needs no new
//! factor: `Y`, one column per spring, and `C`'s factor are all it takes.

use faer::linalg::solvers::Solve;

use super::error::SparseError;

/// The correction that turns solves with `A_b` into solves with `A_b - U D Uᵀ`.
pub struct SpringRemoval {
    n: usize,
    /// `U`'s columns: (DOF, weight) pairs.
    u: Vec<Vec<(usize, f64)>>,
    /// `Y C⁻¹`, `n x r` column-major.
    y_c: Vec<f64>,
}

impl SpringRemoval {
    /// From `U`'s columns, the springs' stiffnesses `d` (> 0) and `Y = A_b⁻¹ U` (`n x r`
    /// column-major). Fails when `C` is not positive definite: `A` is then not (the springs
    /// held the system).
    pub fn new(n: usize, u: Vec<Vec<(usize, f64)>>, d: &[f64], y: &[f64]) -> Result<Self, SparseError> {
        let r = u.len();
        assert!(d.len() == r && y.len() == n * r, "one stiffness and one column of Y per spring");
        if let Some(j) = d.iter().position(|&d| !(d > 0.0 && d.is_finite())) {
            return Err(SparseError::Assembly(format!("removed spring {j} has stiffness {}: it must be > 0", d[j])));
        }
        let mut c = faer::Mat::<f64>::zeros(r, r);
        for i in 0..r {
            for j in 0..r {
                let uy: f64 = u[i].iter().map(|&(dof, w)| w * y[j * n + dof]).sum();
                c[(i, j)] = if i == j { 1.0 / d[i] } else { 0.0 } - uy;
            }
        }
        // Symmetric in exact arithmetic; the factor reads one triangle.
        let llt = c.llt(faer::Side::Lower).map_err(|_| {
            SparseError::Assembly(format!("removing these {r} springs leaves a matrix that is not positive definite (the springs held it)"))
        })?;
        // Y C⁻¹ = (C⁻¹ Yᵀ)ᵀ: solve for r x n, then transpose into column-major n x r.
        let mut yt = faer::Mat::<f64>::from_fn(r, n, |j, i| y[j * n + i]);
        llt.solve_in_place(yt.as_mut());
        let mut y_c = vec![0.0; n * r];
        for j in 0..r {
            for i in 0..n {
                y_c[j * n + i] = yt[(j, i)];
            }
        }
        Ok(SpringRemoval { n, u, y_c })
    }

    /// Springs removed.
    pub fn rank(&self) -> usize {
        self.u.len()
    }

    /// Turn `x = A_b⁻¹ b` into `A⁻¹ b`.
    pub fn correct(&self, x: &mut [f64]) {
        let n = self.n;
        assert_eq!(x.len(), n, "one vector");
        let t: Vec<f64> = self.u.iter().map(|col| col.iter().map(|&(dof, w)| w * x[dof]).sum()).collect();
        for (y, &t) in self.y_c.chunks_exact(n).zip(&t) {
            for (x, y) in x.iter_mut().zip(y) {
                *x += y * t;
            }
        }
    }

    /// [`SpringRemoval::correct`] for each column of the `n x cols` column-major block.
    /// One dense product on all cores (setup work).
    pub fn correct_columns(&self, x: &mut [f64], cols: usize) {
        let (n, r) = (self.n, self.rank());
        assert_eq!(x.len(), n * cols, "an n x cols block");
        let t = faer::Mat::<f64>::from_fn(r, cols, |j, c| self.u[j].iter().map(|&(dof, w)| w * x[c * n + dof]).sum());
        let y_c = faer::MatRef::from_column_major_slice(&self.y_c, n, r);
        let xm = faer::MatMut::from_column_major_slice_mut(x, n, cols);
        faer::linalg::matmul::matmul(xm, faer::Accum::Add, y_c, t.as_ref(), 1.0, faer::Par::rayon(0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::{Cholesky, Triplets};

    /// A chain of masses on springs to ground, with extra springs at a few DOFs: removing
    /// them by the correction solves the system assembled without them.
    #[test]
    fn removed_springs_solve_the_system_without_them() {
        let n = 60;
        let (mut with, mut without) = (Triplets::new(n), Triplets::new(n));
        for t in [&mut with, &mut without] {
            for i in 0..n {
                t.add(i, i, 0.05);
                if i + 1 < n {
                    t.add_spring(i, Some(i + 1), 1.0 + 0.1 * i as f64);
                }
            }
        }
        // Springs spread over two DOFs each (as a support point between two nodes).
        let springs: Vec<(Vec<(usize, f64)>, f64)> = vec![(vec![(10, 0.7), (11, 0.3)], 20.0), (vec![(30, 1.0)], 5.0), (vec![(31, 0.5), (32, 0.5)], 50.0)];
        for (w, k) in &springs {
            for &(a, wa) in w {
                for &(b, wb) in w {
                    with.add(a, b, k * wa * wb);
                }
            }
        }
        let base = with.build().unwrap();
        let mut factor = Cholesky::new(&base, "test").unwrap();
        let r = springs.len();
        let mut y = vec![0.0; n * r];
        for (j, (w, _)) in springs.iter().enumerate() {
            for &(dof, wt) in w {
                y[j * n + dof] = wt;
            }
        }
        factor.solve_columns_in_place(&mut y, r);
        let d: Vec<f64> = springs.iter().map(|s| s.1).collect();
        let removal = SpringRemoval::new(n, springs.into_iter().map(|s| s.0).collect(), &d, &y).unwrap();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut x = b.clone();
        factor.solve_in_place(&mut x);
        removal.correct(&mut x);
        let mut direct = b.clone();
        Cholesky::new(&without.build().unwrap(), "test").unwrap().solve_in_place(&mut direct);
        let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = x.iter().zip(&direct).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-12 * scale, "Woodbury solve against the direct one: {err:e} of {scale:e}");
    }

    /// Removing a spring that alone holds a DOF leaves a singular matrix: an error, not NaNs.
    #[test]
    fn removing_the_only_support_is_refused() {
        let n = 2;
        let mut t = Triplets::new(n);
        t.add_spring(0, Some(1), 1.0);
        t.add(0, 0, 3.0);
        let mut factor = Cholesky::new(&t.build().unwrap(), "test").unwrap();
        let mut y = vec![1.0, 0.0];
        factor.solve_in_place(&mut y);
        assert!(SpringRemoval::new(n, vec![vec![(0, 1.0)]], &[3.0], &y).is_err());
    }
}
