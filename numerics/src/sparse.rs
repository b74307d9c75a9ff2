//! Sparse linear systems for the FE nodes: triplet assembly and a Newmark integrator whose
//! effective stiffness is factorised once per study (faer sparse Cholesky, symbolic analysis
//! and numeric factorisation separated; the time loop allocates nothing).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering};
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Accum, ColMut, ColRef, Conj, Par, Side};

use crate::newmark::{NewmarkCoefficients, NewmarkParameters};
use crate::envelope::EnvelopeFactor;
use crate::ordering::reverse_cuthill_mckee;
use crate::panel_factor::{PanelFactor, Supernode};
use crate::spring_removal::SpringRemoval;

/// A simplicial factor is solved by its envelope when that holds at most this many times its
/// entries (zeros within the band cost less than index loads).
const ENVELOPE_LIMIT: usize = 3;

pub type Csc = SparseColMat<usize, f64>;

#[derive(Debug, thiserror::Error)]
pub enum SparseError {
    #[error("matrix assembly failed: {0}")]
    Assembly(String),
    #[error("the {what} matrix is not positive definite (pivot {index}): check supports and parameters")]
    NotPositiveDefinite { what: &'static str, index: usize },
    #[error("sparse factorisation failed: {0}")]
    Factorisation(String),
    #[error("the {what} factor needs {:.1} GB, {:.1} GB of memory are available: use a coarser mesh", *needed as f64 / 1e9, *available as f64 / 1e9)]
    TooLarge { what: &'static str, needed: usize, available: usize },
    #[error("the system is factorised for dt = {factorised} s, asked to step {asked} s")]
    StepMismatch { factorised: f64, asked: f64 },
}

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

/// Precision of a Newmark step's solve (`step_precision` in the soil's and track's sections):
/// `single` solves for the state's increment on the f64 factor rounded to f32
/// ([`SparseNewmark::set_single_precision_steps`]), `double` on the f64 factor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    Single,
    Double,
}

/// A sparse SPD matrix factorised once; solves in place without allocating.
pub struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    mem: MemBuffer,
    /// The factor rounded to f32, with a right-hand side and scratch of that type, when solves
    /// run in single precision (see [`Cholesky::set_single_precision`]).
    single: Option<SinglePrecision>,
    /// The pattern of a simplicial factor (small, banded matrices such as the track's), solved
    /// by the plain substitutions below.
    simplicial: Option<SimplicialPattern>,
    /// A simplicial factor by its column envelopes, when that is not much larger (f64 solves).
    envelope: Option<EnvelopeFactor>,
    /// The factor with its negligible rows dropped, when step solves use it
    /// ([`Cholesky::set_dropped_panels`]).
    panels: Option<PanelFactor>,
}

/// A simplicial factor `L` in CSC form, the diagonal first in each column, and the
/// fill-reducing permutation.
struct SimplicialPattern {
    col_ptr: Vec<usize>,
    /// u32: the substitutions are bound by memory traffic, and the track's factor has to share
    /// the cache with the soil's streaming solve.
    row_idx: Vec<u32>,
    perm: Option<(Vec<usize>, Vec<usize>)>,
    x: Vec<f64>,
}

impl SimplicialPattern {
    /// `b = (L Lᵀ)⁻¹ b` with `b` in the original order. faer's generic simplicial solve takes
    /// 0.46 ms on the default track's 96,000-entry factor; these two loops take half of it,
    /// 0.23 ms (measured; equality: `simplicial_substitutions_equal_faers_solve`). `l` in f64, or rounded to
    /// f32 (half the memory traffic; the arithmetic stays f64).
    fn solve<T: Copy + Into<f64>>(&mut self, l: &[T], b: &mut [f64]) {
        let n = b.len();
        let x = &mut self.x;
        match &self.perm {
            Some((fwd, _)) => x.iter_mut().zip(fwd).for_each(|(xi, &f)| *xi = b[f]),
            None => x.copy_from_slice(b),
        }
        let (cp, ri) = (&self.col_ptr, &self.row_idx);
        for j in 0..n {
            let (start, end) = (cp[j], cp[j + 1]);
            let xj = x[j] / l[start].into();
            x[j] = xj;
            for (&i, &v) in ri[start + 1..end].iter().zip(&l[start + 1..end]) {
                x[i as usize] -= v.into() * xj;
            }
        }
        for j in (0..n).rev() {
            let (start, end) = (cp[j], cp[j + 1]);
            // Four partial sums: a single one is bound by the latency of the additions.
            let (rows, vals) = (&ri[start + 1..end], &l[start + 1..end]);
            let mut acc = [0.0; 4];
            let mut chunks = rows.chunks_exact(4).zip(vals.chunks_exact(4));
            for (r, v) in &mut chunks {
                for q in 0..4 {
                    acc[q] += v[q].into() * x[r[q] as usize];
                }
            }
            let tail = rows.len() / 4 * 4;
            let mut s = x[j] - (acc[0] + acc[1]) - (acc[2] + acc[3]);
            for (&i, &v) in rows[tail..].iter().zip(&vals[tail..]) {
                s -= v.into() * x[i as usize];
            }
            x[j] = s / l[start].into();
        }
        match &self.perm {
            Some((_, inv)) => b.iter_mut().zip(inv).for_each(|(bi, &k)| *bi = x[k]),
            None => b.copy_from_slice(x),
        }
    }
}

/// What a [`SparseNewmark`]'s setup can keep for a later setup of the same system: the
/// factors' values and orderings (effective stiffness; static stiffness if factorised).
pub struct KeptFactors {
    pub k_eff: FactorValues,
    pub k_eff_order: Option<Vec<usize>>,
    pub k_static: Option<(FactorValues, Option<Vec<usize>>)>,
}

/// A factor's numeric values, kept between runs of the same matrix (a study's passages).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum FactorValues {
    Double(Vec<f64>),
    Single(Vec<f32>),
}

impl FactorValues {
    pub fn len(&self) -> usize {
        match self {
            FactorValues::Double(v) => v.len(),
            FactorValues::Single(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

struct SinglePrecision {
    values: Vec<f32>,
    b: Vec<f32>,
    mem: MemBuffer,
}

impl Cholesky {
    pub fn new(a: &Csc, what: &'static str) -> Result<Self, SparseError> {
        Self::with_ordering(a, what, None)
    }

    /// Factorise with a given fill-reducing ordering (`order[new] = old`), or approximate
    /// minimum degree.
    pub fn with_ordering(a: &Csc, what: &'static str, order: Option<&[usize]>) -> Result<Self, SparseError> {
        Self::build(a, what, order, None)
    }

    /// The factor of `a` from values kept from an earlier factorisation of the same matrix
    /// with the same ordering ([`Cholesky::values`]): only the symbolic analysis runs.
    pub fn from_values(a: &Csc, what: &'static str, order: Option<&[usize]>, values: FactorValues) -> Result<Self, SparseError> {
        Self::build(a, what, order, Some(values))
    }

    /// The numeric factor: in f32 when the solves run in single precision (all they need),
    /// else in f64.
    pub fn values(&self) -> FactorValues {
        match &self.single {
            Some(s) => FactorValues::Single(s.values.clone()),
            None => FactorValues::Double(self.values.clone()),
        }
    }

    /// The fill-reducing ordering the factor used (`order[new] = old`), to pass back with kept
    /// values (skips the minimum-degree analysis).
    pub fn ordering(&self) -> Option<Vec<usize>> {
        self.symbolic.perm().map(|p| p.arrays().0.to_vec())
    }

    fn build(a: &Csc, what: &'static str, order: Option<&[usize]>, kept: Option<FactorValues>) -> Result<Self, SparseError> {
        // Factorisation runs once, in a node's setup while its partners wait: all cores. The
        // per-step solves stay sequential (the nodes share the machine).
        let par = Par::rayon(0);
        let inverse: Vec<usize>;
        let ordering = match order {
            Some(fwd) => {
                let mut inv = vec![0; fwd.len()];
                for (new, &old) in fwd.iter().enumerate() {
                    inv[old] = new;
                }
                inverse = inv;
                SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(fwd, &inverse, fwd.len()))
            }
            None => SymmetricOrdering::Amd,
        };
        let mut symbolic = factorize_symbolic_cholesky(a.symbolic(), Side::Lower, ordering, Default::default())
            .map_err(|e| SparseError::Factorisation(format!("{e:?}")))?;
        if order.is_none() && matches!(symbolic.raw(), SymbolicCholeskyRaw::Simplicial(_)) {
            // A small factor: a banded order whose envelope is not much larger than the
            // minimum-degree factor solves faster ([`EnvelopeFactor`]).
            let rcm = reverse_cuthill_mckee(a);
            let mut inv = vec![0; rcm.len()];
            for (new, &old) in rcm.iter().enumerate() {
                inv[old] = new;
            }
            let banded = factorize_symbolic_cholesky(a.symbolic(), Side::Lower, SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(&rcm, &inv, rcm.len())), Default::default());
            if let Ok(banded) = banded {
                if let SymbolicCholeskyRaw::Simplicial(f) = banded.raw() {
                    if EnvelopeFactor::size(f.col_ptr(), f.row_idx()) <= ENVELOPE_LIMIT * symbolic.len_val() {
                        symbolic = banded;
                    }
                }
            }
        }
        let bytes = 8 * symbolic.len_val();
        if let Some(available) = crate::memory::available().map(|a| a as usize) {
            // Refuse rather than be killed by the kernel halfway through a study.
            if bytes > available * 9 / 10 {
                return Err(SparseError::TooLarge { what, needed: bytes, available });
            }
        }
        let mut mem = MemBuffer::new(
            symbolic
                .factorize_numeric_llt_scratch::<f64>(par, Default::default())
                .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq)),
        );
        let (values, single) = match kept {
            Some(kept) => {
                if kept.len() != symbolic.len_val() {
                    return Err(SparseError::Factorisation(format!("the kept {what} factor has {} values, the matrix's needs {}", kept.len(), symbolic.len_val())));
                }
                match kept {
                    FactorValues::Double(v) => (v, None),
                    FactorValues::Single(v) => (Vec::new(), Some(v)),
                }
            }
            None => {
                let mut values = vec![0.0; symbolic.len_val()];
                symbolic
                    .factorize_numeric_llt(&mut values, a.as_ref(), Side::Lower, Default::default(), par, MemStack::new(&mut mem), Default::default())
                    .map_err(|e| match e {
                        faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                            SparseError::NotPositiveDefinite { what, index }
                        }
                    })?;
                (values, None)
            }
        };
        let simplicial = match symbolic.raw() {
            faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Simplicial(f) if f.nrows() > u32::MAX as usize => None,
            faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Simplicial(f) => Some(SimplicialPattern {
                col_ptr: f.col_ptr().to_vec(),
                row_idx: f.row_idx().iter().map(|&i| i as u32).collect(),
                perm: symbolic.perm().map(|p| (p.arrays().0.to_vec(), p.arrays().1.to_vec())),
                x: vec![0.0; f.nrows()],
            }),
            faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Supernodal(_) => None,
        };
        let envelope = match symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(f) if !values.is_empty() && EnvelopeFactor::size(f.col_ptr(), f.row_idx()) <= ENVELOPE_LIMIT * symbolic.len_val() => {
                Some(EnvelopeFactor::new(symbolic.perm().map(|p| (p.arrays().0.to_vec(), p.arrays().1.to_vec())), f.col_ptr(), f.row_idx(), &values))
            }
            _ => None,
        };
        let mut factor = Cholesky { symbolic, values, mem, single: None, simplicial, envelope, panels: None };
        if let Some(single) = single {
            factor.single = Some(factor.single_precision(single));
        }
        Ok(factor)
    }

    fn single_precision(&self, values: Vec<f32>) -> SinglePrecision {
        SinglePrecision { values, b: vec![0.0; self.symbolic.nrows()], mem: MemBuffer::new(self.symbolic.solve_in_place_scratch::<f32>(1, Par::Seq)) }
    }

    /// Solve with the factor rounded to f32 (factorised in f64 all the same). A large factor's
    /// solve is bound by memory bandwidth, so this halves its cost; the solution carries a
    /// relative error of about cond(A) x 6e-8 (the soil's effective stiffness: measured in
    /// `soil-node`'s tests). Setup-time block solves stay in f64.
    pub fn set_single_precision(&mut self, on: bool) {
        if self.values.is_empty() {
            // Only the f32 factor was kept: it stays.
            return;
        }
        self.single = on.then(|| self.single_precision(self.values.iter().map(|&v| v as f32).collect()));
    }

    /// Solve with [`PanelFactor`]: the f32 factor without the rows of its panels whose entries
    /// are all below `tolerance` times the row's diagonal entry (None, or a simplicial
    /// factor: the whole factor). For matrices whose inverse decays fast with the distance
    /// between DOFs (a mass-dominated Newmark step); block solves stay exact.
    pub fn set_dropped_panels(&mut self, tolerance: Option<f64>) {
        self.panels = tolerance.and_then(|t| self.panel_factor(t));
    }

    /// Entries of the dropped-panel factor, if step solves use one.
    pub fn dropped_panel_entries(&self) -> Option<usize> {
        self.panels.as_ref().map(|p| p.entries())
    }

    /// Whether `solve_in_place` rounds to f32 (the rounded or the dropped-panel factor).
    fn single_precision_solves(&self) -> bool {
        self.single.is_some() || self.panels.is_some()
    }

    /// Overwrite `b` with `A⁻¹ b`.
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        if let Some(panels) = &mut self.panels {
            panels.solve_in_place(b);
            return;
        }
        if let (Some(single), Some(pattern)) = (&self.single, &mut self.simplicial) {
            pattern.solve(&single.values, b);
            return;
        }
        if let Some(single) = &mut self.single {
            for (o, &x) in single.b.iter_mut().zip(b.iter()) {
                *o = x as f32;
            }
            let llt = LltRef::<usize, f32>::new(&self.symbolic, &single.values);
            llt.solve_in_place_with_conj(Conj::No, ColMut::from_slice_mut(&mut single.b).as_mat_mut(), Par::Seq, MemStack::new(&mut single.mem));
            for (o, &x) in b.iter_mut().zip(single.b.iter()) {
                *o = x as f64;
            }
            return;
        }
        if let Some(envelope) = &mut self.envelope {
            envelope.solve_in_place(b);
            return;
        }
        if let Some(pattern) = &mut self.simplicial {
            pattern.solve(&self.values, b);
            return;
        }
        self.solve_with_faer(b);
    }

    fn solve_with_faer(&mut self, b: &mut [f64]) {
        let llt = LltRef::<usize, f64>::new(&self.symbolic, &self.values);
        llt.solve_in_place_with_conj(Conj::No, ColMut::from_slice_mut(b).as_mat_mut(), Par::Seq, MemStack::new(&mut self.mem));
    }

    /// Overwrite the `n x cols` column-major block `b` with `A⁻¹ b` (all cores: this is setup
    /// work).
    pub fn solve_columns_in_place(&mut self, b: &mut [f64], cols: usize) {
        let n = self.symbolic.nrows();
        assert!(!self.values.is_empty(), "block solves need the f64 factor");
        assert_eq!(b.len(), n * cols, "an n x cols block");
        let par = Par::rayon(0);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(cols, par));
        let llt = LltRef::<usize, f64>::new(&self.symbolic, &self.values);
        let block = faer::MatMut::from_column_major_slice_mut(b, n, cols);
        llt.solve_in_place_with_conj(Conj::No, block, par, MemStack::new(&mut mem));
    }

    /// Nonzeros of the factor (memory: 8 bytes each, plus 4 in single precision).
    pub fn factor_nonzeros(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Entries of the envelope the step solves use, if the factor is solved by its envelope.
    pub fn envelope_entries(&self) -> Option<usize> {
        self.envelope.as_ref().map(|e| e.entries())
    }

    /// The factor re-blocked into panels with negligible rows dropped ([`PanelFactor`]); None
    /// for a simplicial factor.
    pub fn panel_factor(&self, tolerance: f64) -> Option<PanelFactor> {
        let SymbolicCholeskyRaw::Supernodal(sym) = self.symbolic.raw() else { return None };
        let perm = self.symbolic.perm().map(|p| {
            let (fwd, inv) = p.arrays();
            (fwd.to_vec(), inv.to_vec())
        });
        let n = self.symbolic.nrows();
        let (begin, end, ptr_row, ptr_val, row_idx) = (sym.supernode_begin(), sym.supernode_end(), sym.col_ptr_for_row_idx(), sym.col_ptr_for_val(), sym.row_idx());
        let nodes = |s: usize| (begin[s], end[s] - begin[s], &row_idx[ptr_row[s]..ptr_row[s + 1]], ptr_val[s]..ptr_val[s + 1]);
        Some(match &self.single {
            Some(single) => PanelFactor::new(
                n,
                perm,
                (0..sym.n_supernodes()).map(|s| {
                    let (start, ncols, pattern, v) = nodes(s);
                    Supernode { start, ncols, pattern, values: &single.values[v] }
                }),
                tolerance,
            ),
            None => PanelFactor::new(
                n,
                perm,
                (0..sym.n_supernodes()).map(|s| {
                    let (start, ncols, pattern, v) = nodes(s);
                    Supernode { start, ncols, pattern, values: &self.values[v] }
                }),
                tolerance,
            ),
        })
    }
}

/// Displacement, velocity, acceleration of a sparse system.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
}

impl State {
    pub fn zeros(n: usize) -> Self {
        State { u: vec![0.0; n], v: vec![0.0; n], a: vec![0.0; n] }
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

/// `M` and `C` on the union of their patterns, an entry's two values side by side: the
/// history load `M x + C y` in one pass over one index array (the track's, several times per
/// vehicle-track step).
struct MassDamping {
    col_ptr: Vec<usize>,
    row_idx: Vec<u32>,
    values: Vec<[f64; 2]>,
    /// `[x_i, y_i]`: one gather per entry.
    x: Vec<[f64; 2]>,
}

impl MassDamping {
    fn new(m: &Csc, c: &Csc) -> Self {
        let n = m.ncols();
        let (ms, cs) = (m.symbolic(), c.symbolic());
        let (mut col_ptr, mut row_idx, mut values) = (vec![0], Vec::new(), Vec::new());
        for j in 0..n {
            let mut entries: Vec<(usize, [f64; 2])> = Vec::new();
            for (&i, &v) in ms.row_idx()[ms.col_ptr()[j]..ms.col_ptr()[j + 1]].iter().zip(&m.val()[ms.col_ptr()[j]..ms.col_ptr()[j + 1]]) {
                entries.push((i, [v, 0.0]));
            }
            for (&i, &v) in cs.row_idx()[cs.col_ptr()[j]..cs.col_ptr()[j + 1]].iter().zip(&c.val()[cs.col_ptr()[j]..cs.col_ptr()[j + 1]]) {
                entries.push((i, [0.0, v]));
            }
            entries.sort_by_key(|e| e.0);
            for (i, v) in entries {
                match row_idx.last() {
                    Some(&last) if values.len() > col_ptr[j] && last as usize == i => {
                        let e: &mut [f64; 2] = values.last_mut().expect("an entry");
                        e[0] += v[0];
                        e[1] += v[1];
                    }
                    _ => {
                        row_idx.push(i as u32);
                        values.push(v);
                    }
                }
            }
            col_ptr.push(row_idx.len());
        }
        MassDamping { col_ptr, row_idx, values, x: vec![[0.0; 2]; n] }
    }

    /// `out += M x + C y` (column dot products: both are symmetric).
    fn add_product(&self, out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            let (start, end) = (self.col_ptr[j], self.col_ptr[j + 1]);
            let (mut a, mut b) = (0.0, 0.0);
            for (&i, v) in self.row_idx[start..end].iter().zip(&self.values[start..end]) {
                let x = self.x[i as usize];
                a += v[0] * x[0];
                b += v[1] * x[1];
            }
            *o += a + b;
        }
    }
}

/// Damping of the Rayleigh form plus a remainder, `C = alpha M + beta K + C_r`, which the
/// increment load uses to pass over `K`'s pattern once instead of over `K` and `C`
/// ([`SparseNewmark::set_rayleigh_damping`]).
struct RayleighDamping {
    alpha: f64,
    beta: f64,
    rest: Csc,
    k: Symmetric32,
}

/// `M a + C v + K u = f` with sparse matrices and a fixed step.
pub struct SparseNewmark {
    pub m: Csc,
    pub c: Csc,
    pub k: Csc,
    /// `C`'s Rayleigh form, when known: the increment load's fast path.
    rayleigh: Option<RayleighDamping>,
    /// `M` and `C` on one pattern, built at the first history load.
    mass_damping: Option<MassDamping>,
    coefficients: NewmarkCoefficients,
    k_eff: Cholesky,
    /// `K_eff` itself, for the increment form of single-precision steps.
    k_eff_matrix: Csc,
    /// Factorised on the first static solve.
    k_static: Option<Cholesky>,
    ordering: Option<Vec<usize>>,
    /// Springs the factors hold but the system does not (`with_removed_springs`).
    removed: Option<RemovedSprings>,
    rhs: Vec<f64>,
    tmp: Vec<f64>,
}

/// A spring `k (wᵀu)` (with dashpot `c (wᵀu̇)`) over the DOFs of `weights`.
#[derive(Debug, Clone)]
pub struct RemovedSpring {
    pub weights: Vec<(usize, f64)>,
    pub stiffness: f64,
    pub damping: f64,
}

/// The factors are those of a base system with these springs; solves correct for their
/// removal ([`SpringRemoval`], built at the first solve that needs it).
struct RemovedSprings {
    springs: Vec<RemovedSpring>,
    /// `K` with the springs, the static factor's matrix.
    k_base: Csc,
    effective: Option<SpringRemoval>,
    statics: Option<SpringRemoval>,
}

impl RemovedSprings {
    fn columns(&self) -> Vec<Vec<(usize, f64)>> {
        self.springs.iter().map(|s| s.weights.clone()).collect()
    }

    /// `U`'s columns as an `n x r` block.
    fn dense_columns(&self, n: usize) -> Vec<f64> {
        let mut y = vec![0.0; n * self.springs.len()];
        for (j, s) in self.springs.iter().enumerate() {
            for &(dof, w) in &s.weights {
                y[j * n + dof] += w;
            }
        }
        y
    }
}

impl SparseNewmark {
    pub fn new(m: &Triplets, c: &Triplets, k: &Triplets, parameters: NewmarkParameters, dt: f64) -> Result<Self, SparseError> {
        Self::with_ordering(m, c, k, parameters, dt, None)
    }

    /// With a fill-reducing ordering for both factors (`order[new] = old`; see
    /// [`crate::ordering`]), or approximate minimum degree.
    pub fn with_ordering(m: &Triplets, c: &Triplets, k: &Triplets, parameters: NewmarkParameters, dt: f64, ordering: Option<Vec<usize>>) -> Result<Self, SparseError> {
        Self::with_kept_factors(m, c, k, parameters, dt, ordering, None)
    }

    /// [`SparseNewmark::with_ordering`] with the factors' values kept from an earlier setup of
    /// the same system ([`SparseNewmark::factor_values`]): the effective stiffness, and the
    /// static stiffness if it was factorised.
    pub fn with_kept_factors(
        m: &Triplets,
        c: &Triplets,
        k: &Triplets,
        parameters: NewmarkParameters,
        dt: f64,
        ordering: Option<Vec<usize>>,
        kept: Option<KeptFactors>,
    ) -> Result<Self, SparseError> {
        Self::with_removed_springs(m, c, k, parameters, dt, ordering, kept, Vec::new())
    }

    /// [`SparseNewmark::with_kept_factors`] for the system `M, C, K`, whose factors are those
    /// of the base system `M, C + Σ c w wᵀ, K + Σ k w wᵀ` with the `removed` springs (kept
    /// values are the base's): a study whose track loses support here and there keeps one
    /// factorisation. Solves correct for the springs' removal by the Woodbury identity
    /// ([`crate::spring_removal`]); everything else (history and increment loads) uses the
    /// system's own matrices.
    #[allow(clippy::too_many_arguments)]
    pub fn with_removed_springs(
        m: &Triplets,
        c: &Triplets,
        k: &Triplets,
        parameters: NewmarkParameters,
        dt: f64,
        ordering: Option<Vec<usize>>,
        kept: Option<KeptFactors>,
        removed: Vec<RemovedSpring>,
    ) -> Result<Self, SparseError> {
        let coefficients = NewmarkCoefficients::new(parameters, dt);
        let (m, c, k) = (m.build()?, c.build()?, k.build()?);
        let n = k.ncols();
        let k_eff_matrix = linear_combination(&[(&k, 1.0), (&m, coefficients.c0), (&c, coefficients.c1)]);
        // `a + Σ value(s) w wᵀ` over the removed springs.
        let with_springs = |a: &Csc, value: &dyn Fn(&RemovedSpring) -> f64| -> Result<Csc, SparseError> {
            let mut t = Triplets::new(n);
            for s in &removed {
                for &(i, wi) in &s.weights {
                    for &(j, wj) in &s.weights {
                        t.add(i, j, value(s) * wi * wj);
                    }
                }
            }
            Ok(linear_combination(&[(a, 1.0), (&t.build()?, 1.0)]))
        };
        let (k_base, base_effective) = if removed.is_empty() {
            (None, None)
        } else {
            // The effective stiffness's springs are `(k + c1 c) w wᵀ`.
            (Some(with_springs(&k, &|s| s.stiffness)?), Some(with_springs(&k_eff_matrix, &|s| s.stiffness + coefficients.c1 * s.damping)?))
        };
        let removed = k_base.map(|k_base| RemovedSprings { springs: removed, k_base, effective: None, statics: None });
        let factor_matrix = base_effective.as_ref().unwrap_or(&k_eff_matrix);
        let static_matrix = removed.as_ref().map_or(&k, |r| &r.k_base);
        let (k_eff, k_static) = match kept {
            Some(kept) => (
                Cholesky::from_values(factor_matrix, "effective stiffness", kept.k_eff_order.as_deref().or(ordering.as_deref()), kept.k_eff)?,
                kept.k_static.map(|(v, order)| Cholesky::from_values(static_matrix, "static stiffness", order.as_deref().or(ordering.as_deref()), v)).transpose()?,
            ),
            None => (Cholesky::with_ordering(factor_matrix, "effective stiffness", ordering.as_deref())?, None),
        };
        Ok(SparseNewmark { m, c, k, rayleigh: None, mass_damping: None, coefficients, k_eff, k_eff_matrix, k_static, ordering, removed, rhs: vec![0.0; n], tmp: vec![0.0; n] })
    }

    /// Springs removed from the factorised base system.
    pub fn removed_springs(&self) -> &[RemovedSpring] {
        self.removed.as_ref().map_or(&[], |r| &r.springs)
    }

    /// Set the effective stiffness's correction for the removed springs from `Y = K_eff,b⁻¹ U`
    /// (`n x r` column-major, `U`'s columns the springs' weights), when the caller has it
    /// (the interface condensation's columns); else the first step solve computes it.
    pub fn set_effective_spring_removal(&mut self, y: &[f64]) -> Result<(), SparseError> {
        let n = self.dofs();
        let c1 = self.coefficients.c1;
        let Some(r) = &mut self.removed else { return Ok(()) };
        let d: Vec<f64> = r.springs.iter().map(|s| s.stiffness + c1 * s.damping).collect();
        r.effective = Some(SpringRemoval::new(n, r.columns(), &d, y)?);
        Ok(())
    }

    /// Build the effective stiffness's correction if it is due: `Y` by a block solve with the
    /// f64 factor, or column by column with a rounded one (kept in f32 only).
    fn ensure_effective_removal(&mut self) {
        let n = self.dofs();
        let Some(r) = &self.removed else { return };
        if r.effective.is_some() {
            return;
        }
        let cols = r.springs.len();
        let mut y = r.dense_columns(n);
        if self.k_eff.values.is_empty() {
            for col in y.chunks_exact_mut(n) {
                self.k_eff.solve_in_place(col);
            }
        } else {
            self.k_eff.solve_columns_in_place(&mut y, cols);
        }
        self.set_effective_spring_removal(&y).expect("the removed springs leave a positive definite step matrix");
    }

    /// `K_eff⁻¹ b` of the system (the base's factor, corrected for removed springs).
    fn solve_effective_system(&mut self, b: &mut [f64]) {
        self.ensure_effective_removal();
        self.k_eff.solve_in_place(b);
        if let Some(c) = self.removed.as_ref().and_then(|r| r.effective.as_ref()) {
            c.correct(b);
        }
    }

    /// The factors' values and orderings, to keep for a later setup of the same system (of the
    /// base system, when springs were removed).
    pub fn kept_factors(&self) -> KeptFactors {
        KeptFactors {
            k_eff: self.k_eff.values(),
            k_eff_order: self.k_eff.ordering(),
            k_static: self.k_static.as_ref().map(|f| (f.values(), f.ordering())),
        }
    }

    /// Factorise the static stiffness now rather than at the first static solve.
    pub fn factorise_static(&mut self) -> Result<(), SparseError> {
        if self.k_static.is_none() {
            let matrix = self.removed.as_ref().map_or(&self.k, |r| &r.k_base);
            self.k_static = Some(Cholesky::with_ordering(matrix, "static stiffness", self.ordering.as_deref())?);
        }
        Ok(())
    }

    pub fn dofs(&self) -> usize {
        self.k.ncols()
    }

    pub fn coefficients(&self) -> &NewmarkCoefficients {
        &self.coefficients
    }

    /// Overwrite `b` with `K_eff⁻¹ b` (the factorised step matrix).
    pub fn solve_effective(&mut self, b: &mut [f64]) {
        self.solve_effective_system(b);
    }

    /// Step solves with the effective-stiffness factor rounded to f32
    /// ([`Cholesky::set_single_precision`]); block solves stay in f64. The step then solves
    /// for the increment, `K_eff (u1 - u0) = f1 + h - K_eff u0`, so that the rounding error
    /// scales with the step's change of state, not with the state.
    pub fn set_single_precision_steps(&mut self, on: bool) {
        self.k_eff.set_single_precision(on);
        if !on {
            self.k_eff.set_dropped_panels(None);
        }
    }

    /// Single-precision step solves with the factor's negligible panel rows dropped
    /// ([`Cholesky::set_dropped_panels`]): `tolerance` relative to each row's diagonal entry of
    /// `L`; 0 keeps the whole factor. Only with single-precision steps (the dropped factor is
    /// f32); returns the entries kept, if any were dropped.
    pub fn set_step_factor_drop_tolerance(&mut self, tolerance: f64) -> Option<usize> {
        let on = tolerance > 0.0 && self.k_eff.single.is_some();
        self.k_eff.set_dropped_panels(on.then_some(tolerance));
        self.k_eff.dropped_panel_entries()
    }

    /// Nonzeros of the effective-stiffness factor.
    pub fn factor_nonzeros(&self) -> usize {
        self.k_eff.factor_nonzeros()
    }

    /// The effective-stiffness factor.
    pub fn effective_factor(&self) -> &Cholesky {
        &self.k_eff
    }

    /// The effective stiffness `K + c0 M + c1 C`.
    pub fn effective_matrix(&self) -> &Csc {
        &self.k_eff_matrix
    }

    /// The static equilibrium under `f` (`K u = f`, at rest), into `s`: the state a static
    /// start commits.
    pub fn static_solve(&mut self, f: &[f64], s: &mut State) -> Result<(), SparseError> {
        self.factorise_static()?;
        let n = self.dofs();
        let factor = self.k_static.as_mut().expect("just built");
        if let Some(r) = self.removed.as_mut().filter(|r| r.statics.is_none()) {
            // The static factor is kept in f64: one block solve.
            let mut y = r.dense_columns(n);
            factor.solve_columns_in_place(&mut y, r.springs.len());
            let d: Vec<f64> = r.springs.iter().map(|s| s.stiffness).collect();
            r.statics = Some(SpringRemoval::new(n, r.columns(), &d, &y)?);
        }
        s.u.copy_from_slice(f);
        factor.solve_in_place(&mut s.u);
        if let Some(c) = self.removed.as_ref().and_then(|r| r.statics.as_ref()) {
            c.correct(&mut s.u);
        }
        s.v.iter_mut().for_each(|v| *v = 0.0);
        s.a.iter_mut().for_each(|a| *a = 0.0);
        Ok(())
    }

    /// What a solver's trial does: `dt = 0` is the static equilibrium under `f1`, any other `dt`
    /// must be the factorised step.
    pub fn advance(&mut self, dt: f64, s0: &State, f1: &[f64], s1: &mut State) -> Result<(), SparseError> {
        self.advance_with_history(dt, s0, None, f1, s1)
    }

    /// [`SparseNewmark::advance`], with the history load `h` of `s0` when the caller keeps it
    /// ([`SparseNewmark::add_history_load`]; ignored for `dt = 0`).
    pub fn advance_with_history(&mut self, dt: f64, s0: &State, h: Option<&[f64]>, f1: &[f64], s1: &mut State) -> Result<(), SparseError> {
        if dt == 0.0 {
            return self.static_solve(f1, s1);
        }
        self.check_step(dt)?;
        match h {
            Some(h) => self.step_with_history(s0, h, f1, s1),
            None => self.step(s0, f1, s1),
        }
        Ok(())
    }

    /// The inertia and damping part of the step's right-hand side from `s0`:
    /// `h = M (c0 u + c2 v + c3 a) + C (c1 u + c4 v + c5 a)`, so `K_eff u1 = f1 + h`; added to
    /// `out`.
    pub fn add_history_load(&mut self, s0: &State, out: &mut [f64]) {
        let k = self.coefficients;
        let pair = self.mass_damping.get_or_insert_with(|| MassDamping::new(&self.m, &self.c));
        for (i, x) in pair.x.iter_mut().enumerate() {
            *x = [k.c0 * s0.u[i] + k.c2 * s0.v[i] + k.c3 * s0.a[i], k.c1 * s0.u[i] + k.c4 * s0.v[i] + k.c5 * s0.a[i]];
        }
        pair.add_product(out);
    }

    /// The step's load on the increment of the state, `h - K_eff u0 = M (c2 v + c3 a) +
    /// C (c4 v + c5 a) - K u`, so that `K_eff (u1 - u0) = f1 + (h - K_eff u0)`; added to `out`.
    pub fn add_increment_load(&mut self, s0: &State, out: &mut [f64]) {
        let k = self.coefficients;
        let n = self.tmp.len();
        if let Some(r) = &self.rayleigh {
            // M (x + alpha y) + C_r y + K (beta y - u), x = c2 v + c3 a, y = c4 v + c5 a.
            let mut y = std::mem::take(&mut self.rhs);
            for i in 0..n {
                y[i] = k.c4 * s0.v[i] + k.c5 * s0.a[i];
                self.tmp[i] = k.c2 * s0.v[i] + k.c3 * s0.a[i] + r.alpha * y[i];
            }
            mul_symmetric(&self.m, &self.tmp, out, true);
            mul_symmetric(&r.rest, &y, out, true);
            for i in 0..n {
                self.tmp[i] = r.beta * y[i] - s0.u[i];
            }
            r.k.add_product(&self.tmp, out);
            self.rhs = y;
            return;
        }
        for i in 0..n {
            self.tmp[i] = k.c2 * s0.v[i] + k.c3 * s0.a[i];
        }
        mul_symmetric(&self.m, &self.tmp, out, true);
        for i in 0..n {
            self.tmp[i] = k.c4 * s0.v[i] + k.c5 * s0.a[i];
        }
        mul_symmetric(&self.c, &self.tmp, out, true);
        for i in 0..n {
            self.tmp[i] = -s0.u[i];
        }
        mul_symmetric(&self.k, &self.tmp, out, true);
    }

    /// The increment loads ([`SparseNewmark::add_increment_load`]) of the states a step makes
    /// from rest by the displacements `u` (the `n x cols` column-major block): `v` and `a`
    /// follow `u` as in a step. They are one matrix times `u`,
    /// `((c2 v_u + c3 a_u) M + (c4 v_u + c5 a_u) C - K) u`, formed once and applied to the
    /// block's columns on all cores (setup work).
    pub fn increment_loads_of_displacements(&self, u: &[f64], cols: usize) -> Vec<f64> {
        let n = self.tmp.len();
        assert_eq!(u.len(), n * cols, "an n x cols block");
        let k = self.coefficients;
        let (v_u, a_u) = k.update(0.0, 0.0, 0.0, 1.0);
        let a = linear_combination(&[(&self.m, k.c2 * v_u + k.c3 * a_u), (&self.c, k.c4 * v_u + k.c5 * a_u), (&self.k, -1.0)]);
        let mut out = vec![0.0; n * cols];
        // Column by column with the symmetric gather product, the columns split over the
        // cores (faer's general sparse-dense product scatters, and is slower here).
        let threads = std::thread::available_parallelism().map_or(1, |p| p.get()).min(cols.max(1));
        let per = cols.div_ceil(threads.max(1)).max(1);
        std::thread::scope(|scope| {
            for (out, u) in out.chunks_mut(per * n).zip(u.chunks(per * n)) {
                let a = &a;
                scope.spawn(move || {
                    for (o, x) in out.chunks_mut(n).zip(u.chunks(n)) {
                        mul_symmetric(a, x, o, false);
                    }
                });
            }
        });
        out
    }

    /// [`SparseNewmark::increment_loads_of_displacements`] of the base system, with the
    /// removed springs: `-K` and `C` gain `-k w wᵀ` and `c w wᵀ`.
    pub fn base_increment_loads_of_displacements(&self, u: &[f64], cols: usize) -> Vec<f64> {
        let mut out = self.increment_loads_of_displacements(u, cols);
        let n = self.dofs();
        let k = self.coefficients;
        let (v_u, a_u) = k.update(0.0, 0.0, 0.0, 1.0);
        for s in self.removed_springs() {
            let scale = (k.c4 * v_u + k.c5 * a_u) * s.damping - s.stiffness;
            for (o, x) in out.chunks_exact_mut(n).zip(u.chunks_exact(n)) {
                let t: f64 = s.weights.iter().map(|&(dof, w)| w * x[dof]).sum();
                for &(dof, w) in &s.weights {
                    o[dof] += scale * w * t;
                }
            }
        }
        out
    }

    /// Declare `C = alpha M + beta K + C_r` (`rest` = `C_r`): the increment load then passes
    /// over `K`'s pattern once (with u32 indices) instead of over `K` and `C`, which is what
    /// bounds it (one pass of the default soil's 3.6-million-entry matrices takes about 3 ms).
    /// Checked: `C x` must equal the Rayleigh form's on a test vector, else an error names the
    /// mismatch.
    pub fn set_rayleigh_damping(&mut self, alpha: f64, beta: f64, rest: &Triplets) -> Result<(), SparseError> {
        let rest = rest.build()?;
        let n = self.tmp.len();
        let x: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.618).sin() + 0.5).collect();
        let mut products = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        for (a, y) in [&self.c, &self.m, &self.k, &rest].into_iter().zip(products.iter_mut()) {
            mul_symmetric(a, &x, y, false);
        }
        let [cx, mx, kx, rx] = &products;
        let scale = cx.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        let err = (0..n).map(|i| (cx[i] - (alpha * mx[i] + beta * kx[i] + rx[i])).abs()).fold(0.0, f64::max);
        if err > 1e-10 * scale {
            return Err(SparseError::Assembly(format!("the damping matrix is not alpha M + beta K + the given rest (differs by {err:e} of {scale:e})")));
        }
        self.rayleigh = Some(RayleighDamping { alpha, beta, rest, k: Symmetric32::new(&self.k) });
        Ok(())
    }

    /// [`SparseNewmark::advance`] with the increment load `r` of `s0` when the caller keeps it
    /// ([`SparseNewmark::add_increment_load`]; ignored for `dt = 0`).
    pub fn advance_with_increment_load(&mut self, dt: f64, s0: &State, r: Option<&[f64]>, f1: &[f64], s1: &mut State) -> Result<(), SparseError> {
        let Some(r) = r else { return self.advance(dt, s0, f1, s1) };
        if dt == 0.0 {
            return self.static_solve(f1, s1);
        }
        self.check_step(dt)?;
        let mut rhs = std::mem::take(&mut self.rhs);
        for ((x, a), b) in rhs.iter_mut().zip(f1).zip(r) {
            *x = a + b;
        }
        self.solve_increment(rhs, s0, s1);
        Ok(())
    }

    /// A step must be the factorised one.
    fn check_step(&self, dt: f64) -> Result<(), SparseError> {
        let factorised = self.coefficients.dt;
        if (dt - factorised).abs() > 1e-9 * factorised {
            return Err(SparseError::StepMismatch { factorised, asked: dt });
        }
        Ok(())
    }

    /// Overwrite the `n x cols` column-major block `b` with `K_eff⁻¹ b` (one pass over the
    /// factor for all columns).
    pub fn solve_effective_columns(&mut self, b: &mut [f64], cols: usize) {
        self.ensure_effective_removal();
        self.k_eff.solve_columns_in_place(b, cols);
        if let Some(c) = self.removed.as_ref().and_then(|r| r.effective.as_ref()) {
            c.correct_columns(b, cols);
        }
    }

    /// Turn the block `b` of base solves (`K_eff,b⁻¹ x`, [`SparseNewmark::solve_base_effective_columns`])
    /// into the system's (`K_eff⁻¹ x`); nothing to do without removed springs.
    pub fn correct_effective_columns(&mut self, b: &mut [f64], cols: usize) {
        self.ensure_effective_removal();
        if let Some(c) = self.removed.as_ref().and_then(|r| r.effective.as_ref()) {
            c.correct_columns(b, cols);
        }
    }

    /// [`SparseNewmark::solve_effective_columns`] with the base system's factor alone (no
    /// correction for removed springs): what a kept setup holds.
    pub fn solve_base_effective_columns(&mut self, b: &mut [f64], cols: usize) {
        self.k_eff.solve_columns_in_place(b, cols);
    }

    /// One step from `s0` under the end-of-step load `f1`, into `s1`.
    pub fn step(&mut self, s0: &State, f1: &[f64], s1: &mut State) {
        let mut rhs = std::mem::take(&mut self.rhs);
        rhs.copy_from_slice(f1);
        self.add_history_load(s0, &mut rhs);
        self.solve_step(rhs, s0, s1);
    }

    /// [`SparseNewmark::step`] with the history load `h` of `s0` already at hand
    /// ([`SparseNewmark::add_history_load`]).
    pub fn step_with_history(&mut self, s0: &State, h: &[f64], f1: &[f64], s1: &mut State) {
        let mut rhs = std::mem::take(&mut self.rhs);
        for ((r, a), b) in rhs.iter_mut().zip(f1).zip(h) {
            *r = a + b;
        }
        self.solve_step(rhs, s0, s1);
    }

    /// `K_eff u1 = rhs`; in single precision through the increment (`rhs - K_eff u0`).
    fn solve_step(&mut self, mut rhs: Vec<f64>, s0: &State, s1: &mut State) {
        if self.k_eff.single_precision_solves() {
            mul_symmetric(&self.k_eff_matrix, &s0.u, &mut self.tmp, false);
            for (r, t) in rhs.iter_mut().zip(&self.tmp) {
                *r -= t;
            }
            return self.solve_increment(rhs, s0, s1);
        }
        self.solve_effective_system(&mut rhs);
        s1.u.copy_from_slice(&rhs);
        self.finish_step(rhs, s0, s1);
    }

    /// `K_eff (u1 - u0) = rhs`.
    fn solve_increment(&mut self, mut rhs: Vec<f64>, s0: &State, s1: &mut State) {
        self.solve_effective_system(&mut rhs);
        for ((u1, u0), d) in s1.u.iter_mut().zip(&s0.u).zip(&rhs) {
            *u1 = u0 + d;
        }
        self.finish_step(rhs, s0, s1);
    }

    /// Velocity and acceleration of `s1` from its displacement (Newmark); keeps the buffer.
    fn finish_step(&mut self, rhs: Vec<f64>, s0: &State, s1: &mut State) {
        let k = self.coefficients;
        for i in 0..rhs.len() {
            let (v, a) = k.update(s0.u[i], s0.v[i], s0.a[i], s1.u[i]);
            s1.v[i] = v;
            s1.a[i] = a;
        }
        self.rhs = rhs;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::newmark::{DenseNewmark, NewmarkState};
    use nalgebra::{DMatrix, DVector};

    /// A 3D-like SPD band matrix (a 27-point stencil of 3 x 3 blocks).
    fn stencil(nx: usize, ny: usize, nz: usize) -> Csc {
        let id = |i: usize, j: usize, k: usize| (i * ny + j) * nz + k;
        let mut t = Triplets::new(3 * nx * ny * nz);
        for (i, j, k) in (0..nx).flat_map(|i| (0..ny).flat_map(move |j| (0..nz).map(move |k| (i, j, k)))) {
            for (di, dj, dk) in (-1i64..=1).flat_map(|a| (-1i64..=1).flat_map(move |b| (-1i64..=1).map(move |c| (a, b, c)))) {
                let (a, b, c) = (i as i64 + di, j as i64 + dj, k as i64 + dk);
                if a < 0 || b < 0 || c < 0 || a >= nx as i64 || b >= ny as i64 || c >= nz as i64 {
                    continue;
                }
                for p in 0..3 {
                    for q in 0..3 {
                        let v = if (di, dj, dk) == (0, 0, 0) && p == q { 30.0 } else { -0.1 * (1 + p + q) as f64 };
                        t.add(3 * id(i, j, k) + p, 3 * id(a as usize, b as usize, c as usize) + q, v);
                    }
                }
            }
        }
        t.build().unwrap()
    }

    /// The entries of `a` as triplets, unknown `i` renumbered `to(i)`.
    fn triplets_of(a: &Csc, to: &dyn Fn(usize) -> usize) -> Triplets {
        let n = a.ncols();
        let mut t = Triplets::new(n);
        let sym = a.symbolic();
        for j in 0..n {
            for p in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
                t.add(to(sym.row_idx()[p]), to(j), a.val()[p]);
            }
        }
        t
    }

    #[test]
    fn simplicial_substitutions_equal_faers_solve() {
        for (nx, ny, nz) in [(40, 2, 2), (6, 5, 4)] {
            let a = stencil(nx, ny, nz);
            let mut chol = Cholesky::new(&a, "test").unwrap();
            let n = a.nrows();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let (mut x1, mut x2) = (b.clone(), b.clone());
            chol.solve_with_faer(&mut x1);
            chol.solve_in_place(&mut x2);
            let diff = x1.iter().zip(&x2).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            let scale = x1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(diff <= 1e-13 * scale, "{nx}x{ny}x{nz}: {diff:e}");
            // And it solves A x = b.
            let mut ax = vec![0.0; n];
            mul(&a, &x2, &mut ax, false);
            let res = ax.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            assert!(res < 1e-12, "residual {res:e}");
            println!("{nx}x{ny}x{nz}: simplicial {}, difference to faer {diff:e}", chol.simplicial.is_some());
        }
    }

    /// A banded matrix given in a scrambled order: reverse Cuthill-McKee restores a band no
    /// wider than the natural one, the factor is solved by its envelope, and the solve equals
    /// faer's.
    #[test]
    fn banded_matrix_is_solved_by_its_envelope() {
        let natural = stencil(60, 2, 2);
        let n = natural.nrows();
        let scramble: Vec<usize> = (0..n).map(|i| (i * 7919) % n).collect();
        let a = triplets_of(&natural, &|i| scramble[i]).build().unwrap();
        let bandwidth = |a: &Csc, position: &dyn Fn(usize) -> usize| {
            let sym = a.symbolic();
            (0..n).flat_map(|j| sym.row_idx()[sym.col_ptr()[j]..sym.col_ptr()[j + 1]].iter().map(move |&i| (i, j))).map(|(i, j)| position(i).abs_diff(position(j))).max().unwrap()
        };
        let order = crate::ordering::reverse_cuthill_mckee(&a);
        let mut at = vec![0; n];
        for (new, &old) in order.iter().enumerate() {
            at[old] = new;
        }
        let (b0, b_rcm, b_scrambled) = (bandwidth(&natural, &|i| i), bandwidth(&a, &|i| at[i]), bandwidth(&a, &|i| i));
        println!("bandwidth: natural {b0}, scrambled {b_scrambled}, reverse Cuthill-McKee {b_rcm}");
        assert!(b_rcm <= b0 && b_scrambled > 10 * b0);
        let mut chol = Cholesky::new(&a, "test").unwrap();
        assert!(chol.envelope.is_some(), "a banded factor is solved by its envelope");
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let (mut x1, mut x2) = (b.clone(), b.clone());
        chol.solve_with_faer(&mut x1);
        chol.solve_in_place(&mut x2);
        let diff = x1.iter().zip(&x2).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        let scale = x1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(diff <= 1e-13 * scale, "envelope differs from faer by {diff:e} of {scale:e}");
    }

    /// The rows of the panels of a supernodal factor: kept whole, the f32 panels solve to the
    /// f32 rounding; with the rows below 1e-8 of their diagonal dropped, a matrix whose
    /// inverse decays with distance (a mass-dominated step matrix, like the soil's) loses most
    /// of its factor's entries and keeps its solution to the same rounding.
    #[test]
    fn dropped_panels_keep_the_solution_of_a_decaying_inverse() {
        // The stencil plus a mass-like diagonal that dominates it, as `c0 M` does the soil's.
        let k = stencil(30, 9, 9);
        let n = k.nrows();
        let mut mass = Triplets::new(n);
        (0..n).for_each(|i| mass.add(i, i, 1000.0));
        let a = linear_combination(&[(&k, 1.0), (&mass.build().unwrap(), 1.0)]);
        let mut chol = Cholesky::new(&a, "test").unwrap();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() + if i == n / 2 { 10.0 } else { 0.0 }).collect();
        let mut exact = b.clone();
        chol.solve_in_place(&mut exact);
        let scale = exact.iter().map(|v| v * v).sum::<f64>().sqrt();
        let error = |p: &mut PanelFactor| {
            let mut x = b.clone();
            p.solve_in_place(&mut x);
            x.iter().zip(&exact).map(|(p, q)| (p - q) * (p - q)).sum::<f64>().sqrt() / scale
        };
        let mut whole = chol.panel_factor(0.0).expect("a supernodal factor");
        let mut dropped = chol.panel_factor(1e-8).unwrap();
        let mut coarse = chol.panel_factor(1e-2).unwrap();
        let (e_whole, e_dropped, e_coarse) = (error(&mut whole), error(&mut dropped), error(&mut coarse));
        let kept = dropped.entries() as f64 / dropped.exact_entries() as f64;
        println!("panels: whole {e_whole:.2e} ({} entries), 1e-8: {e_dropped:.2e} ({:.0}% kept), 1e-2: {e_coarse:.2e}", whole.entries(), 100.0 * kept);
        assert!(whole.entries() as f64 > 0.9 * whole.exact_entries() as f64 && e_whole < 1e-6, "only the factor's exact zeros are left out");
        assert!(kept < 0.5, "{:.0}% kept", 100.0 * kept);
        assert!(e_dropped < 2.0 * e_whole + 1e-7, "dropping at 1e-8 costs {e_dropped:e} against {e_whole:e}");
        assert!(e_coarse > 10.0 * e_dropped, "a coarse tolerance is an approximation ({e_coarse:e})");
    }

    /// A state with every DOF displaced, moving and accelerating, none alike.
    fn some_state(n: usize) -> State {
        State {
            u: (0..n).map(|i| (i as f64 * 1.1).sin() + 0.5).collect(),
            v: (0..n).map(|i| (i as f64 * 0.3).sin()).collect(),
            a: (0..n).map(|i| (i as f64 * 0.7).cos()).collect(),
        }
    }

    /// The history load in one pass over `M` and `C` equals the two products, and the
    /// increment loads of a block of displacements equal the per-state increment load.
    #[test]
    fn one_pass_loads_equal_the_products() {
        let k = stencil(5, 4, 3);
        let n = k.ncols();
        let kt = triplets_of(&k, &|i| i);
        let (mut m, mut c) = (Triplets::new(n), Triplets::new(n));
        for i in 0..n {
            m.add(i, i, 1.0 + (i % 7) as f64);
            if i + 3 < n {
                m.add(i, i + 3, 0.1);
                m.add(i + 3, i, 0.1);
            }
            if i % 5 == 0 && i + 1 < n {
                c.add(i, i, 3.0);
                c.add(i, i + 1, -1.0);
                c.add(i + 1, i, -1.0);
                c.add(i + 1, i + 1, 1.0);
            }
        }
        let mut nm = SparseNewmark::new(&m, &c, &kt, NewmarkParameters::default(), 1e-3).unwrap();
        let s = some_state(n);
        let co = *nm.coefficients();
        let mut expected = vec![1.0; n];
        let x: Vec<f64> = (0..n).map(|i| co.c0 * s.u[i] + co.c2 * s.v[i] + co.c3 * s.a[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| co.c1 * s.u[i] + co.c4 * s.v[i] + co.c5 * s.a[i]).collect();
        mul(&nm.m, &x, &mut expected, true);
        mul(&nm.c, &y, &mut expected, true);
        let mut got = vec![1.0; n];
        nm.add_history_load(&s, &mut got);
        let scale = expected.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        assert!(expected.iter().zip(&got).all(|(p, q)| (p - q).abs() <= 1e-13 * scale), "history load");
        let cols = 3;
        let block: Vec<f64> = (0..n * cols).map(|i| (i as f64 * 0.61).sin()).collect();
        let loads = nm.increment_loads_of_displacements(&block, cols);
        let (v_u, a_u) = co.update(0.0, 0.0, 0.0, 1.0);
        for c in 0..cols {
            let u = &block[c * n..(c + 1) * n];
            let state = State { u: u.to_vec(), v: u.iter().map(|x| v_u * x).collect(), a: u.iter().map(|x| a_u * x).collect() };
            let mut r = vec![0.0; n];
            nm.add_increment_load(&state, &mut r);
            let scale = r.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
            assert!(r.iter().zip(&loads[c * n..(c + 1) * n]).all(|(p, q)| (p - q).abs() <= 1e-12 * scale), "increment load of column {c}");
        }
    }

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

    /// The increment load through the Rayleigh form equals the one through `C`, and a wrong
    /// Rayleigh form is refused.
    #[test]
    fn rayleigh_increment_load_equals_the_general_one() {
        let k = stencil(6, 4, 3);
        let n = k.ncols();
        let kt = triplets_of(&k, &|i| i);
        let (mut m, mut rest) = (Triplets::new(n), Triplets::new(n));
        for i in 0..n {
            m.add(i, i, 1.0 + (i % 7) as f64);
            if i % 5 == 0 {
                rest.add(i, i, 3.0);
            }
        }
        let (alpha, beta) = (0.7, 2e-3);
        let mut c = rest.clone();
        c.extend_scaled(&m, alpha);
        c.extend_scaled(&kt, beta);
        let mut general = SparseNewmark::new(&m, &c, &kt, NewmarkParameters::default(), 1e-3).unwrap();
        let mut fast = SparseNewmark::new(&m, &c, &kt, NewmarkParameters::default(), 1e-3).unwrap();
        assert!(fast.set_rayleigh_damping(alpha, 2.0 * beta, &rest).is_err());
        fast.set_rayleigh_damping(alpha, beta, &rest).unwrap();
        let s = some_state(n);
        let (mut a, mut b) = (vec![1.0; n], vec![1.0; n]);
        general.add_increment_load(&s, &mut a);
        fast.add_increment_load(&s, &mut b);
        let scale = a.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
        let err = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(err < 1e-13 * scale, "Rayleigh increment load differs by {err} of {scale}");
    }

    #[test]
    fn sparse_newmark_equals_dense_newmark() {
        let n = 6;
        let (mut m, mut c, mut k) = (Triplets::new(n), Triplets::new(n), Triplets::new(n));
        for i in 0..n {
            m.add(i, i, 1.0 + i as f64);
            k.add_spring(i, if i + 1 < n { Some(i + 1) } else { None }, 1e4 * (1.0 + i as f64));
            c.add_spring(i, if i + 1 < n { Some(i + 1) } else { None }, 10.0);
        }
        let dt = 1e-3;
        let mut sparse = SparseNewmark::new(&m, &c, &k, NewmarkParameters::default(), dt).unwrap();
        let dense_of = |t: &Triplets| {
            let a = t.build().unwrap();
            DMatrix::from_fn(n, n, |i, j| a.get(i, j).copied().unwrap_or(0.0))
        };
        let dense = DenseNewmark::new(dense_of(&m), dense_of(&c), dense_of(&k), NewmarkParameters::default(), dt);
        let (mut s, mut d) = (State::zeros(n), NewmarkState::zeros(n));
        let mut next = State::zeros(n);
        for step in 1..50 {
            let f: Vec<f64> = (0..n).map(|i| ((step + i) as f64).sin()).collect();
            sparse.step(&s, &f, &mut next);
            std::mem::swap(&mut s, &mut next);
            d = dense.step(&d, &DVector::from_column_slice(&f));
        }
        for i in 0..n {
            assert!((s.u[i] - d.u[i]).abs() < 1e-12 * d.u.amax());
            assert!((s.v[i] - d.v[i]).abs() < 1e-10 * d.v.amax());
        }
    }

    /// A system factorised with extra springs, which it then removes (Woodbury), steps, sets
    /// up its static equilibrium, and forms the base's increment loads as the system built
    /// without (or with) those springs does.
    #[test]
    fn removed_springs_step_as_the_system_without_them() {
        let n = 40;
        let springs = vec![
            RemovedSpring { weights: vec![(7, 0.6), (8, 0.4)], stiffness: 3e5, damping: 40.0 },
            RemovedSpring { weights: vec![(20, 1.0)], stiffness: 1e5, damping: 0.0 },
        ];
        let assemble = |with: bool| {
            let (mut m, mut c, mut k) = (Triplets::new(n), Triplets::new(n), Triplets::new(n));
            for i in 0..n {
                m.add(i, i, 1.0 + 0.1 * i as f64);
                k.add_spring(i, if i + 1 < n { Some(i + 1) } else { None }, 1e4 * (1.0 + (i % 3) as f64));
                c.add_spring(i, if i + 1 < n { Some(i + 1) } else { None }, 10.0);
            }
            if with {
                for s in &springs {
                    for &(a, wa) in &s.weights {
                        for &(b, wb) in &s.weights {
                            k.add(a, b, s.stiffness * wa * wb);
                            c.add(a, b, s.damping * wa * wb);
                        }
                    }
                }
            }
            (m, c, k)
        };
        let dt = 1e-3;
        let p = NewmarkParameters::default();
        let (m, c, k) = assemble(false);
        let mut direct = SparseNewmark::new(&m, &c, &k, p, dt).unwrap();
        let mut removed = SparseNewmark::with_removed_springs(&m, &c, &k, p, dt, None, None, springs.clone()).unwrap();
        let (mb, cb, kb) = assemble(true);
        let base = SparseNewmark::new(&mb, &cb, &kb, p, dt).unwrap();
        let close = |a: &[f64], b: &[f64], tol: f64, what: &str| {
            let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(err <= tol * scale, "{what}: {err:e} of {scale:e}");
        };
        // Static equilibrium.
        let f: Vec<f64> = (0..n).map(|i| 1e3 * (i as f64 * 0.3).cos()).collect();
        let (mut a, mut b) = (State::zeros(n), State::zeros(n));
        direct.static_solve(&f, &mut a).unwrap();
        removed.static_solve(&f, &mut b).unwrap();
        close(&b.u, &a.u, 1e-11, "static equilibrium");
        // Steps, through both the history and the increment form.
        let (mut na, mut nb) = (State::zeros(n), State::zeros(n));
        for step in 1..40 {
            let f: Vec<f64> = (0..n).map(|i| 1e3 * ((step + i) as f64).sin()).collect();
            direct.step(&a, &f, &mut na);
            if step % 2 == 0 {
                removed.step(&b, &f, &mut nb);
            } else {
                let mut r = vec![0.0; n];
                removed.add_increment_load(&b, &mut r);
                removed.advance_with_increment_load(dt, &b, Some(&r), &f, &mut nb).unwrap();
            }
            std::mem::swap(&mut a, &mut na);
            std::mem::swap(&mut b, &mut nb);
        }
        close(&b.u, &a.u, 1e-10, "displacement after 39 steps");
        close(&b.v, &a.v, 1e-9, "velocity after 39 steps");
        // Block solves, and the base's increment loads of displacements.
        let mut x: Vec<f64> = (0..2 * n).map(|i| (i as f64 * 0.7).sin()).collect();
        let mut y = x.clone();
        direct.solve_effective_columns(&mut x, 2);
        removed.solve_effective_columns(&mut y, 2);
        close(&y, &x, 1e-11, "block solve");
        close(&removed.base_increment_loads_of_displacements(&x, 2), &base.increment_loads_of_displacements(&x, 2), 1e-12, "base increment loads");
    }

    #[test]
    fn singular_stiffness_is_reported() {
        let mut k = Triplets::new(2);
        k.add_spring(0, Some(1), 1.0); // floating: singular
        let e = Cholesky::new(&k.build().unwrap(), "static stiffness").err().unwrap();
        assert!(matches!(e, SparseError::NotPositiveDefinite { .. }), "{e}");
    }
}
