//! A linear model of the interface Jacobian that preconditions the fixed point `x = H(x)`.
//!
//! With `J0 ≈ dH/dx`, the scheme iterates `G(x) = x + (I - J0)⁻¹ (H(x) - x)` instead of `H`:
//! `G` has the same fixed points, and its Jacobian `(I - J0)⁻¹ (dH/dx - J0)` is small where the
//! model is good, so the first update is a Newton step on the model and the scheme's secants
//! only have to learn what the model leaves out. For the track-soil interface the model is
//! the track's and the soil's linear response with the wheel-rail forces held (both are
//! linear and time-invariant at a fixed step; what the wheels add moves with them and is
//! local, which IQN-ILS's few columns of an instant capture). Alone (Gauss-Seidel on `G`) it
//! is the chord method with an approximate Jacobian (Kelley, Iterative Methods for Linear and
//! Nonlinear Equations, SIAM 1995, ch. 5.4); the model is probed once per run, or once per
//! study and then only near the voids that change from passage to passage ([`JacobianModel`]).

use std::io::{Read, Write};
use std::path::Path;

use faer::linalg::solvers::DenseSolveCore;
use tttz_numerics::sparse::DroppedColumns;

/// `(I - J0)⁻¹` over the iterated entries of an interface vector (unscaled).
///
/// A pass applies it as `I` plus `(I - J0)⁻¹ - I` without that part's negligible entries
/// ([`DroppedColumns`], `jacobian_drop_tolerance`): the track spreads a support point's load
/// over a few metres and the entries are numbered along the track, so on the default
/// interface 5.6% of the 2,136² entries are stored at 1e-7, and a pass reads 1 MB instead of
/// the 18 MB of the whole matrix in f32, which the orchestrator streamed twice a soil step on
/// the critical path (5% of both cores in a default passage's windows). The model's own error
/// (the wheels' response it leaves out, a contraction of about 5e-5 a pass) is far larger than
/// what the dropped entries change, and the fixed point is the same. The whole matrix, in
/// f32, is what a study keeps ([`JacobianModel::save`]).
#[derive(Debug, Clone)]
pub struct Preconditioner {
    n: usize,
    /// `(I - J0)⁻¹`, column-major, f32.
    inverse: Vec<f32>,
    /// `(I - J0)⁻¹ - I` without the entries below the drop tolerance of their column's largest.
    correction: DroppedColumns,
    /// Scratch for the residual of [`Preconditioner::apply`] (no allocation per pass).
    residual: Vec<f64>,
}

impl PartialEq for Preconditioner {
    fn eq(&self, other: &Self) -> bool {
        self.n == other.n && self.inverse == other.inverse
    }
}

impl Preconditioner {
    /// From the Jacobian model `J0` (`n x n`, column-major, iterated entries) by faer's
    /// partially pivoted LU (about a second for the default interface's 2,136 entries), its
    /// applied part without the entries below `drop_tolerance` of their column's largest;
    /// `None` when `I - J0` is singular to working precision.
    pub fn from_jacobian(n: usize, j0: &[f64], drop_tolerance: f64) -> Option<Self> {
        assert_eq!(j0.len(), n * n, "a square Jacobian");
        let a = faer::Mat::<f64>::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } - j0[i + n * j]);
        let inv = a.partial_piv_lu().inverse();
        let inverse: Vec<f32> = (0..n).flat_map(|j| (0..n).map(move |i| (i, j))).map(|(i, j)| inv[(i, j)] as f32).collect();
        inverse.iter().all(|v| v.is_finite()).then(|| Self::from_inverse(n, inverse, drop_tolerance))
    }

    fn from_inverse(n: usize, inverse: Vec<f32>, drop_tolerance: f64) -> Self {
        let correction: Vec<f64> = inverse.iter().enumerate().map(|(k, &v)| f64::from(v) - if k % n == k / n { 1.0 } else { 0.0 }).collect();
        let correction = DroppedColumns::new(&correction, n, drop_tolerance);
        Preconditioner { n, inverse, correction, residual: vec![0.0; n] }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    /// The fraction of `(I - J0)⁻¹ - I`'s entries a pass reads.
    pub fn kept_fraction(&self) -> f64 {
        self.correction.kept_fraction()
    }

    /// The preconditioned image `x + (I - J0)⁻¹ (x_tilde - x)`, in place of `x_tilde`: the
    /// image itself plus `((I - J0)⁻¹ - I) (x_tilde - x)`.
    pub fn apply(&mut self, x: &[f64], x_tilde: &mut [f64]) {
        debug_assert_eq!((x.len(), x_tilde.len()), (self.n, self.n));
        for ((r, b), a) in self.residual.iter_mut().zip(x_tilde.iter()).zip(x) {
            *r = b - a;
        }
        for (j, &rj) in self.residual.iter().enumerate() {
            if rj != 0.0 {
                self.correction.add_scaled(j, rj, x_tilde);
            }
        }
    }
}

/// A support point of the track without contact (a void), `[x, y]`, m.
pub type Void = [f64; 2];

/// The probed model `J0` (column-major over the iterated entries, single precision) and the
/// voids under the track it was probed with: a study keeps it, and a passage with other voids
/// probes again only the columns near the voids that opened or closed
/// ([`JacobianModel::columns_near_changed_voids`]).
#[derive(Debug, Clone, PartialEq)]
pub struct JacobianModel {
    n: usize,
    j0: Vec<f32>,
    voids: Vec<Void>,
}

impl JacobianModel {
    pub fn new(n: usize, j0: &[f64], voids: Vec<Void>) -> Self {
        assert_eq!(j0.len(), n * n, "a square Jacobian");
        JacobianModel { n, j0: j0.iter().map(|&v| v as f32).collect(), voids }
    }

    /// A model not probed yet: every column zero, no voids.
    pub fn unprobed(n: usize) -> Self {
        JacobianModel { n, j0: vec![0.0; n * n], voids: Vec::new() }
    }

    pub fn voids(&self) -> &[Void] {
        &self.voids
    }

    /// Column `k` (the image's derivative by iterated entry `k`) is zero: the entry was not
    /// probed (its port leaves the image as it was).
    pub fn column_is_zero(&self, k: usize) -> bool {
        self.j0[k * self.n..(k + 1) * self.n].iter().all(|&v| v == 0.0)
    }

    /// Column `k` probed again, for the voids `voids`.
    pub fn set_column(&mut self, k: usize, column: &[f64]) {
        for (o, &v) in self.j0[k * self.n..(k + 1) * self.n].iter_mut().zip(column) {
            *o = v as f32;
        }
    }

    pub fn set_voids(&mut self, voids: Vec<Void>) {
        self.voids = voids;
    }

    /// The model's preconditioner ([`Preconditioner::from_jacobian`]).
    pub fn preconditioner(&self, drop_tolerance: f64) -> Option<Preconditioner> {
        let j0: Vec<f64> = self.j0.iter().map(|&v| f64::from(v)).collect();
        Preconditioner::from_jacobian(self.n, &j0, drop_tolerance)
    }

    /// The iterated entries (their x along the track, m, in `entry_x`; NaN: unknown, always
    /// taken) within `radius` of a void that is in `voids` or in the model's voids but not in
    /// both. Removing a support spring changes the track's response only within a few of its
    /// characteristic lengths (a beam on springs decays as `exp(-x / L)`, `L = (4EI/k)^¼`,
    /// about 1.1 m for the default's baseplate on its support springs), so only those columns
    /// of `J0` change. Empty when the voids are the same.
    pub fn columns_near_changed_voids(&self, entry_x: &[f64], voids: &[Void], radius: f64) -> Vec<usize> {
        let changed: Vec<f64> = voids
            .iter()
            .filter(|v| !self.voids.contains(v))
            .chain(self.voids.iter().filter(|v| !voids.contains(v)))
            .map(|v| v[0])
            .collect();
        if changed.is_empty() {
            return Vec::new();
        }
        (0..entry_x.len())
            .filter(|&k| entry_x[k].is_nan() || changed.iter().any(|&x| (entry_x[k] - x).abs() <= radius))
            .filter(|&k| !self.column_is_zero(k))
            .collect()
    }

    const MAGIC: &[u8; 8] = b"TTTZPCv3";

    /// The model and its preconditioner (applied without the entries below `drop_tolerance`)
    /// kept in `path` under `key` with `n` entries; None otherwise (no file, another
    /// interface, a damaged file: the caller probes again).
    pub fn load(path: &Path, key: u64, n: usize, drop_tolerance: f64) -> Option<(Self, Preconditioner)> {
        let mut bytes = Vec::new();
        std::fs::File::open(path).ok()?.read_to_end(&mut bytes).ok()?;
        let word = |at: usize| bytes.get(at..at + 8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
        if bytes.get(..8) != Some(Self::MAGIC.as_slice()) || word(8)? != key || word(16)? != n as u64 {
            return None;
        }
        let nv = usize::try_from(word(24)?).ok()?;
        let header = 32 + 16 * nv;
        if bytes.len() != header.checked_add(8 * n * n)? {
            return None;
        }
        let float = |b: &[u8]| f64::from_le_bytes(b.try_into().expect("8 bytes"));
        let voids = bytes[32..header].chunks_exact(16).map(|c| [float(&c[..8]), float(&c[8..])]).collect();
        let single = |b: &[u8]| b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect::<Vec<f32>>();
        let j0 = single(&bytes[header..header + 4 * n * n]);
        let inverse = single(&bytes[header + 4 * n * n..]);
        Some((JacobianModel { n, j0, voids }, Preconditioner::from_inverse(n, inverse, drop_tolerance)))
    }

    /// Keep the model and its preconditioner in `path` under `key` (written to a temporary
    /// file and renamed, so that a reader never sees half a file).
    pub fn save(&self, p: &Preconditioner, path: &Path, key: u64) -> std::io::Result<()> {
        assert_eq!(p.n, self.n, "the model's preconditioner");
        let tmp = path.with_extension("tmp");
        {
            let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
            f.write_all(Self::MAGIC)?;
            for word in [key, self.n as u64, self.voids.len() as u64] {
                f.write_all(&word.to_le_bytes())?;
            }
            for v in self.voids.iter().flatten() {
                f.write_all(&v.to_le_bytes())?;
            }
            for v in self.j0.iter().chain(&p.inverse) {
                f.write_all(&v.to_le_bytes())?;
            }
            f.flush()?;
        }
        std::fs::rename(&tmp, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn column_major(a: &DMatrix<f64>) -> Vec<f64> {
        a.iter().copied().collect()
    }

    /// On a linear map `H(x) = A x + b` with the exact Jacobian, the first preconditioned
    /// image is the fixed point (one Newton step), and with a perturbed model the
    /// preconditioned map contracts by the model's error.
    #[test]
    fn the_exact_model_gives_the_fixed_point_in_one_step() {
        let n = 5;
        let a = DMatrix::from_fn(n, n, |i, j| 0.3 / (1.0 + (i as f64 - j as f64).abs()) * if (i + j) % 2 == 0 { 1.0 } else { -0.7 });
        let b: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let h = |x: &[f64]| -> Vec<f64> { (0..n).map(|i| b[i] + (0..n).map(|j| a[(i, j)] * x[j]).sum::<f64>()).collect() };
        // The fixed point, (I - A) x = b.
        let exact = (DMatrix::identity(n, n) - &a).lu().solve(&nalgebra::DVector::from_vec(b.clone())).unwrap();
        let x0 = vec![0.3; n];
        let mut p = Preconditioner::from_jacobian(n, &column_major(&a), 0.0).unwrap();
        let mut g = h(&x0);
        p.apply(&x0, &mut g);
        for i in 0..n {
            // Single-precision storage of the inverse.
            assert!((g[i] - exact[i]).abs() < 1e-6 * exact[i].abs(), "entry {i}: {} against {}", g[i], exact[i]);
        }
        // A model 10% off: the preconditioned fixed-point iteration contracts by the spectral
        // radius of (I - 0.9 A)⁻¹ 0.1 A, 0.16, where plain iteration contracts by A's, 0.66.
        let model = &a * 0.9;
        let mut p = Preconditioner::from_jacobian(n, &column_major(&model), 0.0).unwrap();
        let err = |x: &[f64]| (0..n).map(|i| (x[i] - exact[i]).powi(2)).sum::<f64>().sqrt();
        let (mut x, mut plain) = (x0.clone(), x0.clone());
        for _ in 0..6 {
            let mut g = h(&x);
            p.apply(&x, &mut g);
            x = g;
            plain = h(&plain);
        }
        assert!(err(&x) < 1e-4 * err(&x0), "preconditioned: {:e}", err(&x));
        assert!(err(&plain) > 1e-2 * err(&x0), "plain iteration is slower: {:e}", err(&plain));
        // I - J0 singular: no preconditioner.
        assert!(Preconditioner::from_jacobian(n, &column_major(&DMatrix::identity(n, n)), 0.0).is_none());
    }

    /// A model whose entries decay along the interface (as the track's do: a support point's
    /// load spreads over a few metres): `(I - J0)⁻¹ - I` without the entries below 1e-7 of
    /// their column's largest keeps a small part of the matrix, each preconditioned image is
    /// within what the dropped entries can change of the whole matrix's, and the iteration
    /// reaches the same fixed point in the same number of steps.
    #[test]
    fn the_dropped_preconditioner_keeps_the_images_and_the_fixed_point() {
        let n = 200;
        // A banded, decaying model and a map that differs from it by 5% (the wheels' part).
        let a = DMatrix::from_fn(n, n, |i, j| 0.45 * (-((i as f64) - (j as f64)).abs() / 1.5).exp() * if (i + j) % 3 == 0 { -0.6 } else { 1.0 } / 3.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.07).sin() + 0.2).collect();
        let h = |x: &[f64]| -> Vec<f64> { (0..n).map(|i| b[i] + 1.05 * (0..n).map(|j| a[(i, j)] * x[j]).sum::<f64>()).collect() };
        let exact = (DMatrix::identity(n, n) - &a * 1.05).lu().solve(&nalgebra::DVector::from_vec(b.clone())).unwrap();
        let mut whole = Preconditioner::from_jacobian(n, &column_major(&a), 0.0).unwrap();
        let mut dropped = Preconditioner::from_jacobian(n, &column_major(&a), 1e-7).unwrap();
        assert_eq!(whole.kept_fraction(), 1.0);
        assert!(dropped.kept_fraction() < 0.4, "kept {}", dropped.kept_fraction());
        let (mut xw, mut xd) = (vec![0.0; n], vec![0.0; n]);
        let norm = |v: &[f64]| v.iter().map(|e| e * e).sum::<f64>().sqrt();
        for step in 0..8 {
            let (mut gw, mut gd) = (h(&xw), h(&xd));
            let residual: Vec<f64> = gd.iter().zip(&xd).map(|(g, x)| g - x).collect();
            let mut gd_whole = gd.clone();
            whole.apply(&xd, &mut gd_whole);
            dropped.apply(&xd, &mut gd);
            whole.apply(&xw, &mut gw);
            // What the dropped entries can change: 1e-7 of a column's largest, summed over
            // the residual (the columns' largest entries are below 1).
            let bound = 1e-7 * residual.iter().map(|r| r.abs()).sum::<f64>() * (n as f64).sqrt() + 1e-15;
            let diff: Vec<f64> = gd.iter().zip(&gd_whole).map(|(p, q)| p - q).collect();
            assert!(norm(&diff) <= bound, "step {step}: {:e} against {bound:e}", norm(&diff));
            (xw, xd) = (gw, gd);
        }
        let err = |x: &[f64]| (0..n).map(|i| (x[i] - exact[i]).powi(2)).sum::<f64>().sqrt() / exact.norm();
        assert!(err(&xw) < 1e-10 && err(&xd) < 1e-10, "both reach the fixed point: {:e}, {:e}", err(&xw), err(&xd));
    }

    #[test]
    fn a_kept_model_is_read_back_only_under_its_key_and_size() {
        let dir = std::env::temp_dir().join(format!("tttz-preconditioner-cache-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.bin");
        let j0: Vec<f64> = (0..9).map(|k| k as f64 * 0.05 - 0.2).collect();
        let model = JacobianModel::new(3, &j0, vec![[1.5, -0.4], [2.0, 0.0]]);
        let p = model.preconditioner(1e-7).unwrap();
        let exact = Preconditioner::from_jacobian(3, &j0, 1e-7).unwrap();
        assert!(p.inverse.iter().zip(&exact.inverse).all(|(a, b)| (a - b).abs() < 1e-6), "the single-precision model's preconditioner");
        model.save(&p, &path, 42).unwrap();
        assert_eq!(JacobianModel::load(&path, 42, 3, 1e-7), Some((model.clone(), p)));
        assert_eq!(JacobianModel::load(&path, 43, 3, 1e-7), None, "another key");
        assert_eq!(JacobianModel::load(&path, 42, 4, 1e-7), None, "another size");
        std::fs::write(&path, b"TTTZPCv3 short").unwrap();
        assert_eq!(JacobianModel::load(&path, 42, 3, 1e-7), None, "a damaged file");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The columns to probe again are those of the entries near a void that opened or closed
    /// (not near one that stayed), never a column that was zero (not probed), and every
    /// column of an entry without a position.
    #[test]
    fn a_model_is_probed_again_only_near_the_voids_that_changed() {
        let n = 6;
        let mut j0 = vec![0.1; n * n];
        j0[4 * n..5 * n].fill(0.0);
        let model = JacobianModel::new(n, &j0, vec![[10.0, 0.0], [20.0, 0.0]]);
        let x = [0.0, 9.0, 11.5, 19.0, 20.5, f64::NAN];
        assert!(model.columns_near_changed_voids(&x, &[[10.0, 0.0], [20.0, 0.0]], 2.0).is_empty(), "the same voids");
        // The void at 10 m closed, one at 20 m opened on the other side of the track (y): the
        // entries within 2 m of either, but entry 4's column is zero.
        assert_eq!(model.columns_near_changed_voids(&x, &[[20.0, 0.0], [20.0, 1.2]], 2.0), vec![1, 2, 3, 5]);
        assert_eq!(model.columns_near_changed_voids(&x, &[[20.0, 0.0]], 0.5), vec![5], "the closed void at 10 m is 1 m from entry 1");
        let mut m = model.clone();
        m.set_column(0, &[1.0; 6]);
        assert!(!m.column_is_zero(0) && m.column_is_zero(4));
        assert_ne!(m.preconditioner(0.0), model.preconditioner(0.0), "the new column enters the preconditioner");
    }
}
