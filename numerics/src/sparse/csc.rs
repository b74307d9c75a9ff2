//! Square sparse matrices in compressed-column form: triplet assembly (duplicates summed),
//! linear combinations and products.

use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Accum, ColMut, ColRef, Par};

use super::error::SparseError;

pub type Csc = SparseColMat<usize, f64>;

/// Entries of a sparse matrix in assembly; duplicates are summed.
#[derive(Debug, Clone, Default)]
pub struct Triplets {
    pub n: usize,
    entries: Vec<Triplet<usize, usize, f64>>,
}

impl Triplets {
    pub fn new(n: usize) -> Self {
        Triplets { n, entries: Vec::new() }
    }

    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        if v != 0.0 {
            self.entries.push(Triplet::new(i, j, v));
        }
    }

    /// Add a dense element matrix at the global DOFs `dofs`.
    pub fn add_element<const N: usize>(&mut self, dofs: &[usize; N], ke: &[[f64; N]; N], scale: f64) {
        for (a, &i) in dofs.iter().enumerate() {
            for (b, &j) in dofs.iter().enumerate() {
                self.add(i, j, scale * ke[a][b]);
            }
        }
    }

    /// A spring of stiffness `k` between DOF `i` and DOF `j` (or the ground if `j` is None).
    pub fn add_spring(&mut self, i: usize, j: Option<usize>, k: f64) {
        self.add(i, i, k);
        if let Some(j) = j {
            self.add(j, j, k);
            self.add(i, j, -k);
            self.add(j, i, -k);
        }
    }

    /// Sum the duplicates in place (one entry per position): an assembly that adds many small
    /// contributions to the same entries (the track's distributed springs) keeps its memory
    /// to the matrix's pattern.
    pub fn compress(&mut self) -> Result<(), SparseError> {
        let csc = self.build()?;
        let sym = csc.symbolic();
        let mut entries = Vec::with_capacity(csc.val().len());
        for j in 0..self.n {
            for p in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
                entries.push(Triplet::new(sym.row_idx()[p], j, csc.val()[p]));
            }
        }
        self.entries = entries;
        Ok(())
    }

    pub fn extend_scaled(&mut self, other: &Triplets, scale: f64) {
        self.entries.extend(other.entries.iter().map(|t| Triplet::new(t.row, t.col, t.val * scale)));
    }

    /// The assembled matrix: a counting sort by column, then each column sorted by row with
    /// duplicates summed (O(nnz); faer's generic triplet constructor sorts all entries, which
    /// took seconds for the 14 million entries of the soil's effective stiffness).
    pub fn build(&self) -> Result<Csc, SparseError> {
        let n = self.n;
        let mut count = vec![0usize; n + 1];
        for t in &self.entries {
            if t.row >= n || t.col >= n {
                return Err(SparseError::Assembly(format!("entry ({}, {}) outside {n} x {n}", t.row, t.col)));
            }
            count[t.col + 1] += 1;
        }
        for j in 0..n {
            count[j + 1] += count[j];
        }
        let mut next = count.clone();
        let mut bucket: Vec<(usize, f64)> = vec![(0, 0.0); self.entries.len()];
        for t in &self.entries {
            bucket[next[t.col]] = (t.row, t.val);
            next[t.col] += 1;
        }
        let mut csc = CscBuilder::with_capacity(n, self.entries.len());
        for j in 0..n {
            csc.push_column(&mut bucket[count[j]..count[j + 1]]);
        }
        Ok(csc.finish())
    }
}

/// A square CSC matrix built column by column from unsorted `(row, value)` entries,
/// duplicates summed.
struct CscBuilder {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

impl CscBuilder {
    fn with_capacity(n: usize, nnz: usize) -> Self {
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0);
        CscBuilder { n, col_ptr, row_idx: Vec::with_capacity(nnz), values: Vec::with_capacity(nnz) }
    }

    fn push_column(&mut self, column: &mut [(usize, f64)]) {
        column.sort_unstable_by_key(|e| e.0);
        let start = self.row_idx.len();
        for &(row, val) in column.iter() {
            if self.row_idx.len() > start && *self.row_idx.last().expect("non-empty") == row {
                *self.values.last_mut().expect("non-empty") += val;
            } else {
                self.row_idx.push(row);
                self.values.push(val);
            }
        }
        self.col_ptr.push(self.row_idx.len());
    }

    fn finish(self) -> Csc {
        let symbolic = faer::sparse::SymbolicSparseColMat::new_checked(self.n, self.n, self.col_ptr, None, self.row_idx);
        SparseColMat::new(symbolic, self.values)
    }
}

/// `Σ s_i A_i` of square matrices of one size, column by column (a merge of the sorted
/// columns: O(nnz), where assembling the sum from triplets sorts them).
pub fn linear_combination(terms: &[(&Csc, f64)]) -> Csc {
    let n = terms[0].0.ncols();
    let mut csc = CscBuilder::with_capacity(n, terms.iter().map(|(a, _)| a.val().len()).max().unwrap_or(0));
    let mut column: Vec<(usize, f64)> = Vec::new();
    for j in 0..n {
        column.clear();
        for (a, scale) in terms {
            let sym = a.symbolic();
            let (start, end) = (sym.col_ptr()[j], sym.col_ptr()[j + 1]);
            column.extend(sym.row_idx()[start..end].iter().zip(&a.val()[start..end]).map(|(&i, &v)| (i, scale * v)));
        }
        csc.push_column(&mut column);
    }
    csc.finish()
}

/// `y = A x` (overwrite) or `y += A x`.
pub fn mul(a: &Csc, x: &[f64], y: &mut [f64], accumulate: bool) {
    let accum = if accumulate { Accum::Add } else { Accum::Replace };
    sparse_dense_matmul(
        ColMut::from_slice_mut(y).as_mat_mut(),
        accum,
        a.as_ref(),
        ColRef::from_slice(x).as_mat(),
        1.0,
        Par::Seq,
    );
}

/// `y = A x` (overwrite) or `y += A x` for a symmetric `A` stored in full: each entry of `y`
/// is the dot product of a column with `x` (`A = Aᵀ`), a gather, which runs about three times
/// as fast as [`mul`]'s scatter over the columns (7.7 -> 2.5 ms on a 2.2-million-entry
/// stencil matrix, measured).
pub fn mul_symmetric(a: &Csc, x: &[f64], y: &mut [f64], accumulate: bool) {
    let sym = a.symbolic();
    let (col_ptr, row_idx) = (sym.col_ptr(), sym.row_idx());
    let values = a.val();
    for (j, yj) in y.iter_mut().enumerate() {
        let (start, end) = (col_ptr[j], col_ptr[j + 1]);
        let mut acc = 0.0;
        for (&i, &v) in row_idx[start..end].iter().zip(&values[start..end]) {
            acc += v * x[i];
        }
        *yj = if accumulate { *yj + acc } else { acc };
    }
}

/// A symmetric sparse matrix with u32 row indices, for products bound by memory traffic
/// (12 instead of 16 bytes an entry).
pub struct Symmetric32 {
    col_ptr: Vec<usize>,
    row_idx: Vec<u32>,
    values: Vec<f64>,
}

impl Symmetric32 {
    pub fn new(a: &Csc) -> Self {
        let sym = a.symbolic();
        Symmetric32 { col_ptr: sym.col_ptr().to_vec(), row_idx: sym.row_idx().iter().map(|&i| i as u32).collect(), values: a.val().to_vec() }
    }

    /// `out += A x` (column dot products, `A = Aᵀ`).
    pub fn add_product(&self, x: &[f64], out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            let (start, end) = (self.col_ptr[j], self.col_ptr[j + 1]);
            let mut acc = 0.0;
            for (&i, &v) in self.row_idx[start..end].iter().zip(&self.values[start..end]) {
                acc += v * x[i as usize];
            }
            *o += acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::test_matrices::stencil;

    #[test]
    fn symmetric_product_equals_the_general_one() {
        let a = stencil(5, 4, 3);
        let n = a.nrows();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).cos()).collect();
        let (mut y1, mut y2) = (vec![1.0; n], vec![1.0; n]);
        mul(&a, &x, &mut y1, true);
        mul_symmetric(&a, &x, &mut y2, true);
        assert!(y1.iter().zip(&y2).all(|(p, q)| (p - q).abs() < 1e-12));
    }
}
