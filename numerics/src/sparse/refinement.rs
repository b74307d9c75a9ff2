//! Solves to f64 accuracy with a factor held in f32: iterative refinement against the f64
//! matrix (Wilkinson 1963; mixed precision: Higham, *Accuracy and Stability of Numerical
//! Algorithms*, 2nd ed., ch. 12).
//!
//! `x_0 = L̃⁻ᵀ L̃⁻¹ b`, then `x_{k+1} = x_k + L̃⁻ᵀ L̃⁻¹ (b - A x_k)` with the residual in f64.
//! Each pass multiplies the error by about `cond(A) x 6e-8` (the f32 factor's backward
//! error), so the soil's mass-dominated step matrix converges in two or three passes and its
//! static stiffness in a few more; a factor too inexact for it diverges, and that is reported,
//! not returned.

use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::{Accum, MatMut, MatRef, Par};

use super::cholesky::Cholesky;
use super::csc::{mul, Csc};
use super::error::SparseError;

/// When a refined solve stops: the largest correction of a pass relative to the solution
/// (max norms), below `tolerance`, or `max_passes`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refinement {
    pub tolerance: f64,
    pub max_passes: usize,
}

impl Default for Refinement {
    /// 1e-12: the f64 solve's own accuracy on the soil's matrices (cond about 1e4), well
    /// below what the tests ask (1e-7).
    fn default() -> Self {
        Refinement { tolerance: 1e-12, max_passes: 40 }
    }
}

/// Overwrite the `n x cols` column-major block `b` with `A⁻¹ b`, to `refinement`'s tolerance,
/// `factor` factorising `A` (or approximating it: a dropped or rounded factor), on all cores
/// (setup work, or a static solve while the partners wait). A factor with f64 values solves
/// directly. Returns the refinement passes made.
pub fn solve_columns(a: &Csc, factor: &mut Cholesky, b: &mut [f64], cols: usize, refinement: Refinement, what: &'static str) -> Result<usize, SparseError> {
    solve_columns_from(a, factor, b, cols, None, refinement, what)
}

/// [`solve_columns`] from the guess `initial` (a solution of a nearby right-hand side: the
/// passes then refine only the difference, so fewer reach the tolerance).
pub fn solve_columns_from(a: &Csc, factor: &mut Cholesky, b: &mut [f64], cols: usize, initial: Option<&[f64]>, refinement: Refinement, what: &'static str) -> Result<usize, SparseError> {
    if factor.has_double_values() && !factor.single_precision_solves() {
        factor.solve_columns_in_place(b, cols);
        return Ok(0);
    }
    if cols == 1 {
        // faer's parallel solve of one column spawns a task per supernode: slower than the
        // sequential one on the band of a long mesh (measured on the paper-size static factor).
        return solve_from(a, factor, b, initial, refinement, what);
    }
    let n = a.nrows();
    assert_eq!(b.len(), n * cols, "an n x cols block");
    let rhs = b.to_vec();
    let product = |x: &[f64], out: &mut [f64]| {
        out.copy_from_slice(&rhs);
        let r = MatMut::from_column_major_slice_mut(out, n, cols);
        sparse_dense_matmul(r, Accum::Add, a.as_ref(), MatRef::from_column_major_slice(x, n, cols), -1.0, Par::rayon(0));
    };
    let mut residual = vec![0.0; n * cols];
    match initial {
        Some(x0) => {
            product(x0, &mut residual);
            factor.solve_columns_in_place(&mut residual, cols);
            b.iter_mut().zip(x0.iter().zip(&residual)).for_each(|(x, (x0, d))| *x = x0 + d);
        }
        None => factor.solve_columns_in_place(b, cols),
    }
    let first = initial.map_or(1.0, |_| relative_change(&residual, b, n));
    iterate(refinement, what, first, |x, d| {
        product(x, d);
        factor.solve_columns_in_place(d, cols);
    }, b, &mut residual, n)
}

/// [`solve_columns`] for one right-hand side, by the factor's step solve (sequential: the
/// nodes share the machine while they step).
pub fn solve(a: &Csc, factor: &mut Cholesky, b: &mut [f64], refinement: Refinement, what: &'static str) -> Result<usize, SparseError> {
    solve_from(a, factor, b, None, refinement, what)
}

/// [`solve`] from the guess `initial` ([`solve_columns_from`]).
pub fn solve_from(a: &Csc, factor: &mut Cholesky, b: &mut [f64], initial: Option<&[f64]>, refinement: Refinement, what: &'static str) -> Result<usize, SparseError> {
    if factor.has_double_values() && !factor.single_precision_solves() {
        factor.solve_in_place(b);
        return Ok(0);
    }
    let n = a.nrows();
    let rhs = b.to_vec();
    let residual_of = |x: &[f64], r: &mut [f64]| {
        mul(a, x, r, false);
        r.iter_mut().zip(&rhs).for_each(|(r, f)| *r = f - *r);
    };
    let mut residual = vec![0.0; n];
    match initial {
        Some(x0) => {
            residual_of(x0, &mut residual);
            factor.solve_in_place(&mut residual);
            b.iter_mut().zip(x0.iter().zip(&residual)).for_each(|(x, (x0, d))| *x = x0 + d);
        }
        None => factor.solve_in_place(b),
    }
    let first = initial.map_or(1.0, |_| relative_change(&residual, b, n));
    iterate(refinement, what, first, |x, d| {
        residual_of(x, d);
        factor.solve_in_place(d);
    }, b, &mut residual, n)
}

/// The passes: `correction(x, d)` puts the next correction of `x` into `d`, `first` the
/// relative size of the correction that made `x` (1 for a first solve). Stops when the error
/// left is below the tolerance: the last correction was, or it shrank by a rate `ρ < 1/2`
/// and the error it leaves, about `ρ` times itself (a geometric sequence), is. With an f32
/// factor `ρ` is about 1e-7, so one pass usually suffices. Fails when the corrections stop
/// shrinking.
fn iterate(refinement: Refinement, what: &'static str, first: f64, mut correction: impl FnMut(&[f64], &mut [f64]), x: &mut [f64], d: &mut [f64], n: usize) -> Result<usize, SparseError> {
    let mut last = first;
    for pass in 1..=refinement.max_passes {
        correction(x, d);
        let change = relative_change(d, x, n);
        x.iter_mut().zip(d.iter()).for_each(|(x, d)| *x += d);
        let rate = change / last;
        if change <= refinement.tolerance || (rate < 0.5 && change * rate <= refinement.tolerance) {
            return Ok(pass);
        }
        if change > 0.9 * last && pass > 2 {
            return Err(SparseError::Refinement { what, change, passes: pass });
        }
        last = change;
    }
    Err(SparseError::Refinement { what, change: last, passes: refinement.max_passes })
}

/// The largest over columns of `max |d| / max |x|` (a zero column: its correction alone).
fn relative_change(d: &[f64], x: &[f64], n: usize) -> f64 {
    d.chunks_exact(n)
        .zip(x.chunks_exact(n))
        .map(|(d, x)| {
            let (dm, xm) = (d.iter().fold(0.0f64, |m, v| m.max(v.abs())), x.iter().fold(0.0f64, |m, v| m.max(v.abs())));
            if xm > 0.0 {
                dm / xm
            } else {
                dm
            }
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::cholesky::Precision;
    use crate::sparse::csc::{linear_combination, Triplets};
    use crate::sparse::test_matrices::stencil;

    /// An f32 factor refined against the f64 matrix solves to f64 accuracy: the block and
    /// the single solve equal the f64 factor's to 1e-11, for a stiffness-like stencil (a
    /// static stiffness) and a mass-dominated one (a step matrix), in few passes.
    #[test]
    fn refined_single_factor_equals_the_double_solve() {
        let k = stencil(30, 6, 5);
        let n = k.nrows();
        let mut mass = Triplets::new(n);
        (0..n).for_each(|i| mass.add(i, i, 1000.0));
        let step = linear_combination(&[(&k, 1.0), (&mass.build().unwrap(), 1.0)]);
        for (name, a) in [("stiffness", &k), ("step", &step)] {
            let mut double = Cholesky::new(a, "test").unwrap();
            let mut single = Cholesky::with_precision(a, "test", None, Precision::Single).unwrap();
            assert!(!single.has_double_values());
            let cols = 3;
            let b: Vec<f64> = (0..n * cols).map(|i| (i as f64 * 0.37).sin()).collect();
            let mut exact = b.clone();
            double.solve_columns_in_place(&mut exact, cols);
            let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let error = |x: &[f64]| x.iter().zip(&exact).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max) / scale;
            let mut unrefined = b.clone();
            single.solve_columns_in_place(&mut unrefined, cols);
            let mut x = b.clone();
            let passes = solve_columns(a, &mut single, &mut x, cols, Refinement::default(), "test").unwrap();
            let mut x1 = b[..n].to_vec();
            let passes1 = solve(a, &mut single, &mut x1, Refinement::default(), "test").unwrap();
            println!("{name}: f32 factor alone {:.1e}, refined in {passes} passes {:.1e}, one column in {passes1} {:.1e}", error(&unrefined), error(&x), error(&x1));
            assert!(error(&unrefined) > 1e-9, "the f32 factor alone is inexact");
            assert!(error(&x) < 1e-11 && passes <= 6, "{name}: {:e} in {passes}", error(&x));
            let e1 = x1.iter().zip(&exact[..n]).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max) / scale;
            assert!(e1 < 1e-11, "{name}: one column {e1:e}");
            // A nearby right-hand side from the last solution (a static start's next trial).
            let b2: Vec<f64> = b[..n].iter().enumerate().map(|(i, v)| v * (1.0 + 1e-3 * (i as f64 * 0.11).cos())).collect();
            let mut exact2 = b2.clone();
            double.solve_in_place(&mut exact2);
            let mut x2 = b2.clone();
            let passes2 = solve_from(a, &mut single, &mut x2, Some(&x1), Refinement::default(), "test").unwrap();
            let e2 = x2.iter().zip(&exact2).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max) / scale;
            println!("{name}: from the last solution in {passes2} passes {e2:.1e}");
            assert!(e2 < 1e-11 && passes2 <= passes1, "{name}: from a guess {e2:e} in {passes2}");
        }
    }

    /// A factor of another matrix does not converge: reported, not returned.
    #[test]
    fn a_factor_too_far_from_the_matrix_is_reported() {
        let k = stencil(10, 4, 3);
        let n = k.nrows();
        let far = linear_combination(&[(&k, 0.2)]);
        let mut factor = Cholesky::with_precision(&far, "test", None, Precision::Single).unwrap();
        let mut b = vec![1.0; n];
        let e = solve(&k, &mut factor, &mut b, Refinement::default(), "static stiffness").unwrap_err();
        assert!(e.to_string().contains("static stiffness"), "{e}");
    }
}
