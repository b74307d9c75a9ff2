//! A Cholesky factor stored by its column envelope: column `j` of `L` from the diagonal down to
//! its last nonzero row, dense.
//!
//! Why: the track is a long, thin structure (rails, slabs, baseplates along x). In a
//! reverse Cuthill-McKee order its matrix is banded and its factor fills the band (on the
//! default track: 99,000 envelope entries for 95,000 nonzeros), so storing the band dense costs
//! little and lets both substitutions run as contiguous loops without index loads. The track
//! solves several times per vehicle-track step, on the critical path of a passage: its time in
//! a default passage's first 0.3 s went from 9.0 to 6.3 s (the simplicial substitutions before).

/// `P A Pᵀ = L Lᵀ` with `L` by column envelopes.
#[derive(Debug, Clone)]
pub struct EnvelopeFactor {
    /// `fwd[new] = old`, `inv[old] = new`.
    perm: Option<(Vec<usize>, Vec<usize>)>,
    /// Column `j` is `values[start[j]..start[j + 1]]`: rows `j, j + 1, ...`, diagonal first.
    start: Vec<usize>,
    values: Vec<f64>,
    /// `1 / L_jj`: a division in the substitutions' chain of dependent columns would cost more
    /// than the column's other work.
    inverse_diagonal: Vec<f64>,
    x: Vec<f64>,
}

impl EnvelopeFactor {
    /// The envelope's size (entries, zeros within it included) of the simplicial factor with
    /// column pointers `col_ptr` and row indices `row_idx` (each column sorted, diagonal
    /// first).
    pub fn size(col_ptr: &[usize], row_idx: &[usize]) -> usize {
        (0..col_ptr.len() - 1).map(|j| row_idx[col_ptr[j + 1] - 1] - j + 1).sum()
    }

    /// From a simplicial factor of `P A Pᵀ` (CSC, each column sorted, diagonal first).
    pub fn new(perm: Option<(Vec<usize>, Vec<usize>)>, col_ptr: &[usize], row_idx: &[usize], values: &[f64]) -> Self {
        let n = col_ptr.len() - 1;
        let mut start = Vec::with_capacity(n + 1);
        start.push(0);
        for j in 0..n {
            let last = row_idx[col_ptr[j + 1] - 1];
            start.push(start[j] + last - j + 1);
        }
        let mut dense = vec![0.0; start[n]];
        for j in 0..n {
            for p in col_ptr[j]..col_ptr[j + 1] {
                dense[start[j] + row_idx[p] - j] = values[p];
            }
        }
        let inverse_diagonal = (0..n).map(|j| 1.0 / dense[start[j]]).collect();
        EnvelopeFactor { perm, start, values: dense, inverse_diagonal, x: vec![0.0; n] }
    }

    /// Entries stored.
    pub fn entries(&self) -> usize {
        self.values.len()
    }

    /// Overwrite `b` with `(L Lᵀ)⁻¹ b`.
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        let n = self.x.len();
        assert_eq!(b.len(), n);
        let x = &mut self.x;
        match &self.perm {
            Some((fwd, _)) => x.iter_mut().zip(fwd).for_each(|(xi, &f)| *xi = b[f]),
            None => x.copy_from_slice(b),
        }
        substitutions(&self.start, &self.values, &self.inverse_diagonal, x);
        match &self.perm {
            Some((_, inv)) => b.iter_mut().zip(inv).for_each(|(bi, &k)| *bi = x[k]),
            None => b.copy_from_slice(x),
        }
    }
}

/// `x = (L Lᵀ)⁻¹ x`.
fn substitutions(start: &[usize], l: &[f64], inv: &[f64], x: &mut [f64]) {
    let n = x.len();
    // Forward by columns (contiguous updates below the diagonal), backward by dot products
    // over the same columns; no divisions (they would sit in the chain of dependent columns),
    // and in the backward pass the entry next to the diagonal last, so that the sum over the
    // others need not wait for the unknown computed just before.
    for j in 0..n {
        let col = &l[start[j] + 1..start[j + 1]];
        let xj = x[j] * inv[j];
        x[j] = xj;
        for (xi, &v) in x[j + 1..j + 1 + col.len()].iter_mut().zip(col) {
            *xi -= v * xj;
        }
    }
    for j in (0..n).rev() {
        let col = &l[start[j] + 1..start[j + 1]];
        let x_j = match col.split_first() {
            Some((near, far)) => x[j] - dot(far, &x[j + 2..j + 1 + col.len()]) - near * x[j + 1],
            None => x[j],
        };
        x[j] = x_j * inv[j];
    }
}

/// `Σ a_k b_k` with four partial sums (one alone is bound by the additions' latency).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (u, v) in ca.zip(cb) {
        for q in 0..4 {
            acc[q] += u[q] * v[q];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (u, v) in ra.iter().zip(rb) {
        s += u * v;
    }
    s
}
