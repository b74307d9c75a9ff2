//! The sparse Cholesky factor `P A Pᵀ = L Lᵀ` (faer's symbolic analysis and numeric
//! factorisation), factorised once and solved in place without allocating: by faer's
//! substitutions, by plain ones over a simplicial pattern, by column envelopes
//! ([`super::envelope`]), in f32, or with negligible panels dropped ([`super::panel_factor`]).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering};
use faer::{ColMut, Conj, Par, Side};

use super::csc::Csc;
use super::envelope::EnvelopeFactor;
use super::error::SparseError;
use super::ordering::reverse_cuthill_mckee;
use super::panel_factor::{PanelFactor, Supernode};
use super::spill::Spilled;

/// A simplicial factor is solved by its envelope when that holds at most this many times its
/// entries (zeros within the band cost less than index loads).
const ENVELOPE_LIMIT: usize = 3;

/// Precision of a factor or of a Newmark step's solve. A step (`step_precision` in the soil's
/// and track's sections): `single` solves for the state's increment on the factor in f32,
/// `double` to f64 accuracy. A factor (`factor_precision`): `single` computes and holds it in
/// f32 (half the memory; solves that need f64 accuracy are refined against the matrix,
/// [`super::refinement`]), `double` in f64.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    Single,
    #[default]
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

/// A factor's numeric values, kept between runs of the same matrix (a study's passages).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum FactorValues {
    Double(Vec<f64>),
    Single(Vec<f32>),
}

/// A factor's numeric values, borrowed (to write them without a copy: the paper-size
/// factor alone takes 8.5 GB).
#[derive(Debug, Clone, Copy)]
pub enum FactorValuesRef<'a> {
    Double(&'a [f64]),
    Single(&'a [f32]),
}

impl FactorValuesRef<'_> {
    pub fn len(&self) -> usize {
        match self {
            FactorValuesRef::Double(v) => v.len(),
            FactorValuesRef::Single(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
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
    /// `values` while they wait on disk ([`Cholesky::spill`]; `values` is empty then).
    spilled: Option<Spilled>,
}

impl Cholesky {
    pub fn new(a: &Csc, what: &'static str) -> Result<Self, SparseError> {
        Self::with_ordering(a, what, None)
    }

    /// Factorise with a given fill-reducing ordering (`order[new] = old`), or approximate
    /// minimum degree.
    pub fn with_ordering(a: &Csc, what: &'static str, order: Option<&[usize]>) -> Result<Self, SparseError> {
        Self::build(a, what, order, None, Precision::Double)
    }

    /// [`Cholesky::with_ordering`], the numeric factorisation in `precision`: in f32 it needs
    /// half the memory, and its solves carry an error of about cond(A) x 6e-8 (callers that
    /// need f64 accuracy refine them, [`super::refinement`]).
    pub fn with_precision(a: &Csc, what: &'static str, order: Option<&[usize]>, precision: Precision) -> Result<Self, SparseError> {
        Self::build(a, what, order, None, precision)
    }

    /// The factor of `a` from values kept from an earlier factorisation of the same matrix
    /// with the same ordering ([`Cholesky::values_ref`]): only the symbolic analysis runs.
    pub fn from_values(a: &Csc, what: &'static str, order: Option<&[usize]>, values: FactorValues) -> Result<Self, SparseError> {
        Self::build(a, what, order, Some(values), Precision::Double)
    }

    /// The numeric factor, borrowed: in f32 when the solves run in single precision (all they
    /// need), else in f64.
    pub fn values_ref(&self) -> FactorValuesRef<'_> {
        self.assert_resident();
        assert!(!self.values.is_empty() || self.single.is_some(), "the whole factor was released");
        match &self.single {
            Some(s) => FactorValuesRef::Single(&s.values),
            None => FactorValuesRef::Double(&self.values),
        }
    }

    /// The fill-reducing ordering the factor used (`order[new] = old`), to pass back with kept
    /// values (skips the minimum-degree analysis).
    pub fn ordering(&self) -> Option<Vec<usize>> {
        self.symbolic.perm().map(|p| p.arrays().0.to_vec())
    }

    fn build(a: &Csc, what: &'static str, order: Option<&[usize]>, kept: Option<FactorValues>, precision: Precision) -> Result<Self, SparseError> {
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
        let single_values = precision == Precision::Single || matches!(kept, Some(FactorValues::Single(_)));
        let bytes = if single_values { 4 } else { 8 } * symbolic.len_val();
        if let Some(available) = crate::memory::available().map(|a| a as usize) {
            // Refuse rather than be killed by the kernel halfway through a study.
            if bytes > available * 9 / 10 {
                return Err(SparseError::TooLarge { what, needed: bytes, available });
            }
        }
        let mut mem = MemBuffer::new(match kept {
            // Only the solves' scratch.
            Some(_) => symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
            None if precision == Precision::Single => symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
            None => symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()).or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq)),
        });
        let not_positive = |e| match e {
            faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => SparseError::NotPositiveDefinite { what, index },
        };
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
            None if precision == Precision::Single => {
                // The matrix rounded to f32 (its pattern shared), factorised in f32: the f64
                // factor is never held.
                let a32 = faer::sparse::SparseColMat::<usize, f32>::new(a.symbolic().to_owned().expect("a valid pattern"), a.val().iter().map(|&v| v as f32).collect());
                let mut scratch = MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f32>(par, Default::default()));
                let mut values = vec![0.0f32; symbolic.len_val()];
                symbolic
                    .factorize_numeric_llt(&mut values, a32.as_ref(), Side::Lower, Default::default(), par, MemStack::new(&mut scratch), Default::default())
                    .map_err(not_positive)?;
                (Vec::new(), Some(values))
            }
            None => {
                let mut values = vec![0.0; symbolic.len_val()];
                symbolic
                    .factorize_numeric_llt(&mut values, a.as_ref(), Side::Lower, Default::default(), par, MemStack::new(&mut mem), Default::default())
                    .map_err(not_positive)?;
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
        SinglePrecision { values, b: vec![0.0; self.symbolic.nrows()], mem: MemBuffer::new(self.symbolic.solve_in_place_scratch::<f32>(1, Par::Seq)), spilled: None }
    }

    /// Move a whole f32 factor's values (a factor held in f32 only, without dropped panels) to
    /// a temporary file ([`super::spill`]) while another factor needs the memory; nothing for
    /// any other factor. Solves need [`Cholesky::restore`] first. Returns the bytes freed.
    pub fn spill(&mut self) -> std::io::Result<usize> {
        if !self.values.is_empty() || self.panels.is_some() {
            return Ok(0);
        }
        let Some(single) = self.single.as_mut().filter(|s| s.spilled.is_none()) else { return Ok(0) };
        single.spilled = Some(Spilled::write(&single.values)?);
        Ok(4 * std::mem::take(&mut single.values).len())
    }

    /// Read spilled values back ([`Cholesky::spill`]); returns the bytes read.
    pub fn restore(&mut self) -> std::io::Result<usize> {
        let Some(single) = self.single.as_mut() else { return Ok(0) };
        let Some(spilled) = single.spilled.take() else { return Ok(0) };
        single.values = spilled.read()?;
        Ok(4 * single.values.len())
    }

    /// Whether the values wait on disk ([`Cholesky::spill`]).
    pub fn is_spilled(&self) -> bool {
        self.single.as_ref().is_some_and(|s| s.spilled.is_some())
    }

    fn assert_resident(&self) {
        assert!(!self.is_spilled(), "a spilled factor is restored before it solves or is kept");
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

    /// Free the whole factor's values when step solves use the dropped-panel factor and the
    /// whole one is held in f32 only (a factor too large for f64): block solves then run column
    /// by column on the dropped one (callers refine them, [`super::refinement`]), and
    /// [`Cholesky::values_ref`] has nothing left to keep. Returns the bytes freed.
    pub fn release_whole_factor(&mut self) -> usize {
        if self.panels.is_none() || !self.values.is_empty() {
            return 0;
        }
        self.single.take().map_or(0, |s| 4 * s.values.len())
    }

    /// Entries of the dropped-panel factor, if step solves use one.
    pub fn dropped_panel_entries(&self) -> Option<usize> {
        self.panels.as_ref().map(|p| p.entries())
    }

    /// Whether `solve_in_place` rounds to f32 (the rounded or the dropped-panel factor).
    pub fn single_precision_solves(&self) -> bool {
        self.single.is_some() || self.panels.is_some()
    }

    /// Whether the factor holds its f64 values (block solves need them), or only the f32 ones
    /// kept from an earlier setup.
    pub fn has_double_values(&self) -> bool {
        !self.values.is_empty()
    }

    /// Whether the factor is rounded to f32 for solves.
    pub(super) fn is_single(&self) -> bool {
        self.single.is_some()
    }

    /// Overwrite `b` with `A⁻¹ b`.
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        if let Some(panels) = &mut self.panels {
            panels.solve_in_place(b);
            return;
        }
        self.assert_resident();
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
    /// work), by the f64 factor, or by the f32 one when only that is held (to f32 accuracy:
    /// [`super::refinement`] refines it).
    pub fn solve_columns_in_place(&mut self, b: &mut [f64], cols: usize) {
        let n = self.symbolic.nrows();
        assert_eq!(b.len(), n * cols, "an n x cols block");
        self.assert_resident();
        let par = Par::rayon(0);
        if self.values.is_empty() && self.single.is_none() {
            // Only the dropped-panel factor is left ([`Cholesky::release_whole_factor`]).
            let panels = self.panels.as_mut().expect("a factor holds f64 or f32 values, or its dropped panels");
            b.chunks_exact_mut(n).for_each(|col| panels.solve_in_place(col));
            return;
        }
        if self.values.is_empty() {
            let single = self.single.as_ref().expect("a factor holds f64 or f32 values");
            let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f32>(cols, par));
            let mut b32: Vec<f32> = b.iter().map(|&v| v as f32).collect();
            let llt = LltRef::<usize, f32>::new(&self.symbolic, &single.values);
            llt.solve_in_place_with_conj(Conj::No, faer::MatMut::from_column_major_slice_mut(&mut b32, n, cols), par, MemStack::new(&mut mem));
            b.iter_mut().zip(&b32).for_each(|(o, &v)| *o = v as f64);
            return;
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::csc::{linear_combination, mul, Triplets};
    use crate::sparse::test_matrices::{stencil, triplets_of};

    /// `chol`'s own solve of `b`, its largest difference to faer's solve, and the largest
    /// entry of faer's solution.
    fn against_faer(chol: &mut Cholesky, b: &[f64]) -> (Vec<f64>, f64, f64) {
        let (mut x1, mut x2) = (b.to_vec(), b.to_vec());
        chol.solve_with_faer(&mut x1);
        chol.solve_in_place(&mut x2);
        let diff = x1.iter().zip(&x2).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        let scale = x1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        (x2, diff, scale)
    }

    #[test]
    fn simplicial_substitutions_equal_faers_solve() {
        for (nx, ny, nz) in [(40, 2, 2), (6, 5, 4)] {
            let a = stencil(nx, ny, nz);
            let mut chol = Cholesky::new(&a, "test").unwrap();
            let n = a.nrows();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let (x2, diff, scale) = against_faer(&mut chol, &b);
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
        let order = crate::sparse::ordering::reverse_cuthill_mckee(&a);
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
        let (_, diff, scale) = against_faer(&mut chol, &b);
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

    #[test]
    fn singular_stiffness_is_reported() {
        let mut k = Triplets::new(2);
        k.add_spring(0, Some(1), 1.0); // floating: singular
        let e = Cholesky::new(&k.build().unwrap(), "static stiffness").err().unwrap();
        assert!(matches!(e, SparseError::NotPositiveDefinite { .. }), "{e}");
    }
}
