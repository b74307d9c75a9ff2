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

/// `(I - J0)⁻¹` over the iterated entries of an interface vector (unscaled), column-major,
/// in single precision: the model's own error is far larger, and the matrix is streamed once
/// per pass (the default interface's 2,136² entries: 18 MB instead of 36, which left a tenth
/// of a default passage in the orchestrator's products).
#[derive(Debug, Clone)]
pub struct Preconditioner {
    n: usize,
    inverse: Vec<f32>,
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
    /// partially pivoted LU (about a second for the default interface's 2,136 entries);
    /// `None` when `I - J0` is singular to working precision.
    pub fn from_jacobian(n: usize, j0: &[f64]) -> Option<Self> {
        assert_eq!(j0.len(), n * n, "a square Jacobian");
        let a = faer::Mat::<f64>::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } - j0[i + n * j]);
        let inv = a.partial_piv_lu().inverse();
        let inverse: Vec<f32> = (0..n).flat_map(|j| (0..n).map(move |i| (i, j))).map(|(i, j)| inv[(i, j)] as f32).collect();
        inverse.iter().all(|v| v.is_finite()).then_some(Preconditioner { n, inverse, residual: vec![0.0; n] })
    }

    pub fn len(&self) -> usize {
        self.n
    }

    /// The preconditioned image `x + (I - J0)⁻¹ (x_tilde - x)`, in place of `x_tilde`.
    pub fn apply(&mut self, x: &[f64], x_tilde: &mut [f64]) {
        let n = self.n;
        debug_assert_eq!((x.len(), x_tilde.len()), (n, n));
        for ((r, b), a) in self.residual.iter_mut().zip(x_tilde.iter()).zip(x) {
            *r = b - a;
        }
        x_tilde.copy_from_slice(x);
        // Column by column: x_tilde += inverse * r.
        for (column, rj) in self.inverse.chunks_exact(n).zip(&self.residual) {
            if *rj != 0.0 {
                for (o, a) in x_tilde.iter_mut().zip(column) {
                    *o += f64::from(*a) * rj;
                }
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

    pub fn preconditioner(&self) -> Option<Preconditioner> {
        let j0: Vec<f64> = self.j0.iter().map(|&v| f64::from(v)).collect();
        Preconditioner::from_jacobian(self.n, &j0)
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

    /// The model and its preconditioner kept in `path` under `key` with `n` entries; None
    /// otherwise (no file, another interface, a damaged file: the caller probes again).
    pub fn load(path: &Path, key: u64, n: usize) -> Option<(Self, Preconditioner)> {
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
        Some((JacobianModel { n, j0, voids }, Preconditioner { n, inverse, residual: vec![0.0; n] }))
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
        let mut p = Preconditioner::from_jacobian(n, &column_major(&a)).unwrap();
        let mut g = h(&x0);
        p.apply(&x0, &mut g);
        for i in 0..n {
            // Single-precision storage of the inverse.
            assert!((g[i] - exact[i]).abs() < 1e-6 * exact[i].abs(), "entry {i}: {} against {}", g[i], exact[i]);
        }
        // A model 10% off: the preconditioned fixed-point iteration contracts by the spectral
        // radius of (I - 0.9 A)⁻¹ 0.1 A, 0.16, where plain iteration contracts by A's, 0.66.
        let model = &a * 0.9;
        let mut p = Preconditioner::from_jacobian(n, &column_major(&model)).unwrap();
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
        assert!(Preconditioner::from_jacobian(n, &column_major(&DMatrix::identity(n, n))).is_none());
    }

    #[test]
    fn a_kept_model_is_read_back_only_under_its_key_and_size() {
        let dir = std::env::temp_dir().join(format!("tttz-preconditioner-cache-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.bin");
        let j0: Vec<f64> = (0..9).map(|k| k as f64 * 0.05 - 0.2).collect();
        let model = JacobianModel::new(3, &j0, vec![[1.5, -0.4], [2.0, 0.0]]);
        let p = model.preconditioner().unwrap();
        let exact = Preconditioner::from_jacobian(3, &j0).unwrap();
        assert!(p.inverse.iter().zip(&exact.inverse).all(|(a, b)| (a - b).abs() < 1e-6), "the single-precision model's preconditioner");
        model.save(&p, &path, 42).unwrap();
        assert_eq!(JacobianModel::load(&path, 42, 3), Some((model.clone(), p)));
        assert_eq!(JacobianModel::load(&path, 43, 3), None, "another key");
        assert_eq!(JacobianModel::load(&path, 42, 4), None, "another size");
        std::fs::write(&path, b"TTTZPCv3 short").unwrap();
        assert_eq!(JacobianModel::load(&path, 42, 3), None, "a damaged file");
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
        assert_ne!(m.preconditioner(), model.preconditioner(), "the new column enters the preconditioner");
    }
}
