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
//! Nonlinear Equations, SIAM 1995, ch. 5.4); the model is probed once per run.

use std::io::{Read, Write};
use std::path::Path;

use faer::linalg::solvers::DenseSolveCore;

/// `(I - J0)⁻¹` over the iterated entries of an interface vector (unscaled), column-major,
/// in single precision: the model's own error is far larger, and the matrix is streamed once
/// per pass (the default interface's 2,136² entries: 18 MB instead of 36, which left a tenth
/// of a default passage in the orchestrator's products).
#[derive(Debug, Clone, PartialEq)]
pub struct Preconditioner {
    n: usize,
    inverse: Vec<f32>,
}

impl Preconditioner {
    /// From the Jacobian model `J0` (`n x n`, column-major, iterated entries) by faer's
    /// partially pivoted LU (a few seconds for the default interface's 2,136 entries, once per
    /// study); `None` when `I - J0` is singular to working precision.
    pub fn from_jacobian(n: usize, j0: &[f64]) -> Option<Self> {
        assert_eq!(j0.len(), n * n, "a square Jacobian");
        let a = faer::Mat::<f64>::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } - j0[i + n * j]);
        let inv = a.partial_piv_lu().inverse();
        let inverse: Vec<f32> = (0..n).flat_map(|j| (0..n).map(move |i| (i, j))).map(|(i, j)| inv[(i, j)] as f32).collect();
        inverse.iter().all(|v| v.is_finite()).then_some(Preconditioner { n, inverse })
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The preconditioned image `x + (I - J0)⁻¹ (x_tilde - x)`, in place of `x_tilde`.
    pub fn apply(&self, x: &[f64], x_tilde: &mut [f64]) {
        let n = self.n;
        debug_assert_eq!((x.len(), x_tilde.len()), (n, n));
        let r: Vec<f64> = x_tilde.iter().zip(x).map(|(b, a)| b - a).collect();
        x_tilde.copy_from_slice(x);
        // Column by column: x_tilde += inverse * r.
        for (column, rj) in self.inverse.chunks_exact(n).zip(&r) {
            if *rj != 0.0 {
                for (o, a) in x_tilde.iter_mut().zip(column) {
                    *o += f64::from(*a) * rj;
                }
            }
        }
    }

    const MAGIC: &[u8; 8] = b"TTTZPCv2";

    /// The preconditioner kept in `path` under `key` with `n` entries; None otherwise (no
    /// file, another interface, a damaged file: the caller probes again).
    pub fn load(path: &Path, key: u64, n: usize) -> Option<Self> {
        let mut bytes = Vec::new();
        std::fs::File::open(path).ok()?.read_to_end(&mut bytes).ok()?;
        let header = 8 + 8 + 8;
        if bytes.len() != header + 4 * n * n || &bytes[..8] != Self::MAGIC {
            return None;
        }
        let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
        if word(8) != key || word(16) != n as u64 {
            return None;
        }
        let inverse = bytes[header..].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
        Some(Preconditioner { n, inverse })
    }

    /// Keep it in `path` under `key` (written to a temporary file and renamed, so that a
    /// reader never sees half a file).
    pub fn save(&self, path: &Path, key: u64) -> std::io::Result<()> {
        let tmp = path.with_extension("tmp");
        {
            let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
            f.write_all(Self::MAGIC)?;
            f.write_all(&key.to_le_bytes())?;
            f.write_all(&(self.n as u64).to_le_bytes())?;
            for v in &self.inverse {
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
        let p = Preconditioner::from_jacobian(n, &column_major(&a)).unwrap();
        let mut g = h(&x0);
        p.apply(&x0, &mut g);
        for i in 0..n {
            // Single-precision storage of the inverse.
            assert!((g[i] - exact[i]).abs() < 1e-6 * exact[i].abs(), "entry {i}: {} against {}", g[i], exact[i]);
        }
        // A model 10% off: the preconditioned fixed-point iteration contracts by the spectral
        // radius of (I - 0.9 A)⁻¹ 0.1 A, 0.16, where plain iteration contracts by A's, 0.66.
        let model = &a * 0.9;
        let p = Preconditioner::from_jacobian(n, &column_major(&model)).unwrap();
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
    fn a_kept_preconditioner_is_read_back_only_under_its_key_and_size() {
        let dir = std::env::temp_dir().join(format!("tttz-preconditioner-cache-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.bin");
        let j0: Vec<f64> = (0..9).map(|k| k as f64 * 0.05 - 0.2).collect();
        let p = Preconditioner::from_jacobian(3, &j0).unwrap();
        p.save(&path, 42).unwrap();
        assert_eq!(Preconditioner::load(&path, 42, 3), Some(p));
        assert_eq!(Preconditioner::load(&path, 43, 3), None, "another key");
        assert_eq!(Preconditioner::load(&path, 42, 4), None, "another size");
        std::fs::write(&path, b"TTTZPCv2 short").unwrap();
        assert_eq!(Preconditioner::load(&path, 42, 3), None, "a damaged file");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
