//! `M a + C v + K u = f` with sparse matrices and a fixed step: Newmark's method with the
//! effective stiffness factorised once per study, the history and increment loads in one pass
//! over the matrices, single-precision steps, and springs removed from the factors by a
//! low-rank correction ([`super::spring_removal`]).

use super::cholesky::{Cholesky, FactorValues, FactorValuesRef, Precision};
use super::csc::{linear_combination, mul_symmetric, Csc, Symmetric32, Triplets};
use super::error::SparseError;
use super::refinement::{self, Refinement};
use super::spring_removal::SpringRemoval;
use crate::newmark::{NewmarkCoefficients, NewmarkParameters};

/// What a [`SparseNewmark`]'s setup can keep for a later setup of the same system: the
/// factors' values and orderings (effective stiffness; static stiffness if factorised).
pub struct KeptFactors {
    pub k_eff: FactorValues,
    pub k_eff_order: Option<Vec<usize>>,
    pub k_static: Option<(FactorValues, Option<Vec<usize>>)>,
}

/// [`KeptFactors`], borrowed from the system that holds them ([`SparseNewmark::kept_factor_refs`]).
pub struct KeptFactorRefs<'a> {
    pub k_eff: FactorValuesRef<'a>,
    pub k_eff_order: Option<Vec<usize>>,
    pub k_static: Option<(FactorValuesRef<'a>, Option<Vec<usize>>)>,
}

/// How a [`SparseNewmark`] factorises ([`SparseNewmark::from_matrices`]).
#[derive(Default)]
pub struct FactorSetup {
    /// A fill-reducing ordering for both factors (`order[new] = old`), or approximate minimum
    /// degree.
    pub ordering: Option<Vec<usize>>,
    /// The factors' precision (kept values keep theirs).
    pub precision: Precision,
    /// Values kept from an earlier setup of the same system ([`SparseNewmark::kept_factor_refs`]).
    pub kept: Option<KeptFactors>,
    /// Springs the factors hold but the system does not.
    pub removed: Vec<RemovedSpring>,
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

/// `M` and `C` on the union of their patterns, an entry's two values side by side: the
/// history load `M x + C y` in one pass over one index array (the track's, several times per
/// vehicle-track step). Both are symmetric, so only the strict lower triangle is stored, with
/// the diagonal apart: the pass is bound by memory traffic, and this halves it (on the
/// default's plate track the history load went from 1.35 to about 0.7 step solves).
struct MassDamping {
    col_ptr: Vec<usize>,
    /// Rows below the diagonal, each column sorted.
    row_idx: Vec<u32>,
    values: Vec<[f64; 2]>,
    diagonal: Vec<[f64; 2]>,
    /// `[x_i, y_i]`: one gather per entry.
    x: Vec<[f64; 2]>,
}

impl MassDamping {
    fn new(m: &Csc, c: &Csc) -> Self {
        let n = m.ncols();
        let (ms, cs) = (m.symbolic(), c.symbolic());
        let (mut col_ptr, mut row_idx, mut values) = (vec![0], Vec::new(), Vec::new());
        let mut diagonal = vec![[0.0; 2]; n];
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
                if i < j {
                    continue;
                }
                if i == j {
                    diagonal[j][0] += v[0];
                    diagonal[j][1] += v[1];
                    continue;
                }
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
        MassDamping { col_ptr, row_idx, values, diagonal, x: vec![[0.0; 2]; n] }
    }

    /// `out += M x + C y`: per column `j` of the lower triangle, a dot product with `x` for
    /// `out_j` and, by symmetry, an update of the rows below.
    fn add_product(&self, out: &mut [f64]) {
        for j in 0..out.len() {
            let (start, end) = (self.col_ptr[j], self.col_ptr[j + 1]);
            let xj = self.x[j];
            let d = self.diagonal[j];
            let (mut a, mut b) = (d[0] * xj[0], d[1] * xj[1]);
            for (&i, v) in self.row_idx[start..end].iter().zip(&self.values[start..end]) {
                let i = i as usize;
                let x = self.x[i];
                a += v[0] * x[0];
                b += v[1] * x[1];
                out[i] += v[0] * xj[0] + v[1] * xj[1];
            }
            out[j] += a + b;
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
    /// The factors' precision; with f32 factors, the solves that need f64 accuracy (block
    /// solves, static solves, and the step's with `step_precision = "double"`) are refined
    /// against the matrices ([`super::refinement`]).
    precision: Precision,
    refinement: Refinement,
    /// Step solves are refined (f32 factors, f64 steps).
    refine_steps: bool,
    /// The last static solution, the next refined static solve's first guess.
    last_static: Option<Vec<f64>>,
    /// Static solves made and their refinement passes in all.
    static_solves: (usize, usize),
    /// Springs the factors hold but the system does not (`with_removed_springs`).
    removed: Option<RemovedSprings>,
    /// The step and static factors are never held at once: the one not in use waits on disk
    /// ([`SparseNewmark::set_one_factor_resident`]).
    one_factor_resident: bool,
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
    /// `K_eff` with the springs, the step factor's matrix, kept when refined solves need it.
    k_eff_base: Option<Csc>,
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
    /// [`super::ordering`]), or approximate minimum degree.
    pub fn with_ordering(m: &Triplets, c: &Triplets, k: &Triplets, parameters: NewmarkParameters, dt: f64, ordering: Option<Vec<usize>>) -> Result<Self, SparseError> {
        Self::from_matrices(m.build()?, c.build()?, k.build()?, parameters, dt, FactorSetup { ordering, ..Default::default() })
    }

    /// The system `M, C, K` (the matrices are moved in: a caller that drops its triplets first
    /// does not hold both at once), factorised as `setup` says.
    ///
    /// With `setup.removed` springs, the factors are those of the base system
    /// `M, C + Σ c w wᵀ, K + Σ k w wᵀ` (kept values are the base's): a study whose track loses
    /// support here and there keeps one factorisation. Solves correct for the springs' removal
    /// by the Woodbury identity ([`super::spring_removal`]); everything else (history and
    /// increment loads) uses the system's own matrices.
    pub fn from_matrices(m: Csc, c: Csc, k: Csc, parameters: NewmarkParameters, dt: f64, setup: FactorSetup) -> Result<Self, SparseError> {
        let FactorSetup { ordering, precision, kept, removed } = setup;
        let coefficients = NewmarkCoefficients::new(parameters, dt);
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
        let factor_matrix = base_effective.as_ref().unwrap_or(&k_eff_matrix);
        let static_matrix = k_base.as_ref().unwrap_or(&k);
        let (k_eff, k_static) = match kept {
            Some(kept) => (
                Cholesky::from_values(factor_matrix, "effective stiffness", kept.k_eff_order.as_deref().or(ordering.as_deref()), kept.k_eff)?,
                kept.k_static.map(|(v, order)| Cholesky::from_values(static_matrix, "static stiffness", order.as_deref().or(ordering.as_deref()), v)).transpose()?,
            ),
            None => (Cholesky::with_precision(factor_matrix, "effective stiffness", ordering.as_deref(), precision)?, None),
        };
        let refined = !k_eff.has_double_values();
        let removed = k_base.map(|k_base| RemovedSprings { springs: removed, k_base, k_eff_base: base_effective.filter(|_| refined), effective: None, statics: None });
        Ok(SparseNewmark {
            m,
            c,
            k,
            rayleigh: None,
            mass_damping: None,
            coefficients,
            k_eff,
            k_eff_matrix,
            k_static,
            ordering,
            precision,
            refinement: Refinement::default(),
            refine_steps: false,
            last_static: None,
            static_solves: (0, 0),
            removed,
            one_factor_resident: false,
            rhs: vec![0.0; n],
            tmp: vec![0.0; n],
        })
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
        let matrix = r.k_eff_base.as_ref().unwrap_or(&self.k_eff_matrix);
        refinement::solve_columns(matrix, &mut self.k_eff, &mut y, cols, self.refinement, "effective stiffness").expect("the step factor refines (it did at setup)");
        self.set_effective_spring_removal(&y).expect("the removed springs leave a positive definite step matrix");
    }

    /// `K_eff⁻¹ b` of the system (the base's factor, corrected for removed springs).
    fn solve_effective_system(&mut self, b: &mut [f64]) {
        self.ensure_effective_removal();
        if self.refine_steps {
            let matrix = self.removed.as_ref().and_then(|r| r.k_eff_base.as_ref()).unwrap_or(&self.k_eff_matrix);
            refinement::solve(matrix, &mut self.k_eff, b, self.refinement, "effective stiffness").expect("the step factor refines (it did at setup)");
        } else {
            self.k_eff.solve_in_place(b);
        }
        if let Some(c) = self.removed.as_ref().and_then(|r| r.effective.as_ref()) {
            c.correct(b);
        }
    }

    /// The factors' values and orderings, to keep for a later setup of the same system (of the
    /// base system, when springs were removed).
    pub fn kept_factor_refs(&self) -> KeptFactorRefs<'_> {
        KeptFactorRefs {
            k_eff: self.k_eff.values_ref(),
            k_eff_order: self.k_eff.ordering(),
            k_static: self.k_static.as_ref().map(|f| (f.values_ref(), f.ordering())),
        }
    }

    /// Hold one factor at a time: whichever of the step and static factors a solve does not
    /// use waits in a temporary file ([`super::spill`]), for whole f32 factors (the
    /// paper-size soil with `factor_drop_tolerance = 0`: 8.5 GB each); other factors stay.
    /// Costs a write and a read of a factor when a run turns from its static start to its
    /// steps and back (a rest on the settled soil).
    pub fn set_one_factor_resident(&mut self, on: bool) {
        self.one_factor_resident = on;
    }

    /// The step factor in memory (the static one on disk if one factor is resident).
    fn step_factor_resident(&mut self) -> Result<(), SparseError> {
        if !self.k_eff.is_spilled() {
            return Ok(());
        }
        if let Some(k) = self.k_static.as_mut() {
            k.spill().map_err(SparseError::spill("static stiffness"))?;
        }
        self.k_eff.restore().map_err(SparseError::spill("effective stiffness"))?;
        Ok(())
    }

    /// The static factor in memory, if made (the step one on disk if one factor is resident).
    fn static_factor_resident(&mut self) -> Result<(), SparseError> {
        if self.one_factor_resident {
            self.k_eff.spill().map_err(SparseError::spill("effective stiffness"))?;
        }
        if let Some(k) = self.k_static.as_mut() {
            k.restore().map_err(SparseError::spill("static stiffness"))?;
        }
        Ok(())
    }

    /// Factorise the static stiffness now rather than at the first static solve.
    pub fn factorise_static(&mut self) -> Result<(), SparseError> {
        self.static_factor_resident()?;
        if self.k_static.is_none() {
            let matrix = self.removed.as_ref().map_or(&self.k, |r| &r.k_base);
            self.k_static = Some(Cholesky::with_precision(matrix, "static stiffness", self.ordering.as_deref(), self.precision)?);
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
        self.step_factor_resident().expect("the step factor is read back");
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
        // An f32 factor solves f64 steps by refinement.
        self.refine_steps = !on && !self.k_eff.has_double_values();
    }

    /// When refined solves stop ([`Refinement`]; the default: 1e-12).
    pub fn set_refinement(&mut self, refinement: Refinement) {
        self.refinement = refinement;
    }

    /// Single-precision step solves with the factor's negligible panel rows dropped
    /// ([`Cholesky::set_dropped_panels`]): `tolerance` relative to each row's diagonal entry of
    /// `L`; 0 keeps the whole factor. Only with single-precision steps (the dropped factor is
    /// f32); returns the entries kept, if any were dropped.
    pub fn set_step_factor_drop_tolerance(&mut self, tolerance: f64) -> Option<usize> {
        let on = tolerance > 0.0 && self.k_eff.is_single();
        self.k_eff.set_dropped_panels(on.then_some(tolerance));
        self.k_eff.dropped_panel_entries()
    }

    /// Keep only the dropped-panel step factor of an f32 step factor
    /// ([`Cholesky::release_whole_factor`]), after the voids' correction that needs the whole
    /// one is made. Returns the bytes freed.
    pub fn release_whole_step_factor(&mut self) -> usize {
        if self.k_eff.dropped_panel_entries().is_none() || self.k_eff.has_double_values() {
            return 0;
        }
        self.ensure_effective_removal();
        self.k_eff.release_whole_factor()
    }

    /// Static solves made, and their refinement passes in all (0 with f64 factors).
    pub fn static_solves(&self) -> (usize, usize) {
        self.static_solves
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
            let mut y = r.dense_columns(n);
            refinement::solve_columns(&r.k_base, factor, &mut y, r.springs.len(), self.refinement, "static stiffness")?;
            let d: Vec<f64> = r.springs.iter().map(|s| s.stiffness).collect();
            r.statics = Some(SpringRemoval::new(n, r.columns(), &d, &y)?);
        }
        s.u.copy_from_slice(f);
        let matrix = self.removed.as_ref().map_or(&self.k, |r| &r.k_base);
        // All cores (the partners wait for the static start), from the last static solution:
        // a static start's trials differ little, so with an f32 factor the refinement passes
        // refine only the difference.
        let passes = refinement::solve_columns_from(matrix, factor, &mut s.u, 1, self.last_static.as_deref(), self.refinement, "static stiffness")?;
        if !factor.has_double_values() {
            self.last_static = Some(s.u.clone());
        }
        self.static_solves = (self.static_solves.0 + 1, self.static_solves.1 + passes);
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
        self.step_factor_resident()?;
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
        self.step_factor_resident()?;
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
    pub fn solve_effective_columns(&mut self, b: &mut [f64], cols: usize) -> Result<(), SparseError> {
        self.solve_base_effective_columns(b, cols)?;
        self.correct_effective_columns(b, cols);
        Ok(())
    }

    /// Turn the block `b` of base solves (`K_eff,b⁻¹ x`, [`SparseNewmark::solve_base_effective_columns`])
    /// into the system's (`K_eff⁻¹ x`); nothing to do without removed springs.
    pub fn correct_effective_columns(&mut self, b: &mut [f64], cols: usize) {
        self.step_factor_resident().expect("the step factor is read back");
        self.ensure_effective_removal();
        if let Some(c) = self.removed.as_ref().and_then(|r| r.effective.as_ref()) {
            c.correct_columns(b, cols);
        }
    }

    /// [`SparseNewmark::solve_effective_columns`] with the base system's factor alone (no
    /// correction for removed springs): what a kept setup holds.
    pub fn solve_base_effective_columns(&mut self, b: &mut [f64], cols: usize) -> Result<(), SparseError> {
        self.step_factor_resident()?;
        let matrix = self.removed.as_ref().and_then(|r| r.k_eff_base.as_ref()).unwrap_or(&self.k_eff_matrix);
        refinement::solve_columns(matrix, &mut self.k_eff, b, cols, self.refinement, "effective stiffness").map(|_| ())
    }

    /// One step from `s0` under the end-of-step load `f1`, into `s1`.
    pub fn step(&mut self, s0: &State, f1: &[f64], s1: &mut State) {
        self.step_factor_resident().expect("the step factor is read back");
        let mut rhs = std::mem::take(&mut self.rhs);
        rhs.copy_from_slice(f1);
        self.add_history_load(s0, &mut rhs);
        self.solve_step(rhs, s0, s1);
    }

    /// [`SparseNewmark::step`] with the history load `h` of `s0` already at hand
    /// ([`SparseNewmark::add_history_load`]).
    pub fn step_with_history(&mut self, s0: &State, h: &[f64], f1: &[f64], s1: &mut State) {
        self.step_factor_resident().expect("the step factor is read back");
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
    use crate::sparse::csc::mul;
    use crate::sparse::test_matrices::{stencil, triplets_of};
    use nalgebra::{DMatrix, DVector};

    /// A state with every DOF displaced, moving and accelerating, none alike.
    fn some_state(n: usize) -> State {
        State {
            u: (0..n).map(|i| (i as f64 * 1.1).sin() + 0.5).collect(),
            v: (0..n).map(|i| (i as f64 * 0.3).sin()).collect(),
            a: (0..n).map(|i| (i as f64 * 0.7).cos()).collect(),
        }
    }

    /// The stencil's stiffness (`n` unknowns) and a diagonal mass, no two entries alike.
    fn stiffness_and_mass(nx: usize, ny: usize, nz: usize) -> (usize, Triplets, Triplets) {
        let k = stencil(nx, ny, nz);
        let n = k.ncols();
        let mut m = Triplets::new(n);
        (0..n).for_each(|i| m.add(i, i, 1.0 + (i % 7) as f64));
        (n, triplets_of(&k, &|i| i), m)
    }

    /// The history load in one pass over `M` and `C` equals the two products, and the
    /// increment loads of a block of displacements equal the per-state increment load.
    #[test]
    fn one_pass_loads_equal_the_products() {
        let (n, kt, mut m) = stiffness_and_mass(5, 4, 3);
        let mut c = Triplets::new(n);
        for i in 0..n {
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

    /// The increment load through the Rayleigh form equals the one through `C`, and a wrong
    /// Rayleigh form is refused.
    #[test]
    fn rayleigh_increment_load_equals_the_general_one() {
        let (n, kt, m) = stiffness_and_mass(6, 4, 3);
        let mut rest = Triplets::new(n);
        for i in 0..n {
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

    /// Whole f32 factors held one at a time (the idle one on disk) step, start and rest to the
    /// bit as when both are held, and the factor not in use is the one on disk.
    #[test]
    fn one_factor_resident_solves_as_both_resident() {
        let (n, kt, m) = stiffness_and_mass(9, 6, 5);
        let c = Triplets::new(n);
        let build = |one: bool| {
            let setup = FactorSetup { precision: Precision::Single, ..Default::default() };
            let mut nm = SparseNewmark::from_matrices(m.build().unwrap(), c.build().unwrap(), kt.build().unwrap(), NewmarkParameters::default(), 1e-3, setup).unwrap();
            nm.set_single_precision_steps(true);
            assert_eq!(nm.set_step_factor_drop_tolerance(0.0), None, "the whole factor");
            nm.set_one_factor_resident(one);
            nm
        };
        let (mut both, mut one) = (build(false), build(true));
        let load = |k: usize| -> Vec<f64> { (0..n).map(|i| 1e3 * ((k + i) as f64 * 0.37).sin()).collect() };
        let (mut a, mut b) = (State::zeros(n), State::zeros(n));
        let (mut na, mut nb) = (State::zeros(n), State::zeros(n));
        let same = |x: &State, y: &State, what: &str| {
            let bits = |s: &State| s.u.iter().chain(&s.v).chain(&s.a).map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(x), bits(y), "{what}");
        };
        for rest in 0..2 {
            // A static start (then a rest), and steps from it.
            both.static_solve(&load(100 + rest), &mut a).unwrap();
            one.static_solve(&load(100 + rest), &mut b).unwrap();
            same(&a, &b, "static equilibrium");
            assert!(one.effective_factor().is_spilled(), "the step factor waits on disk while the static one solves");
            assert!(!both.effective_factor().is_spilled());
            for k in 0..6 {
                both.step(&a, &load(k), &mut na);
                one.advance(1e-3, &b, &load(k), &mut nb).unwrap();
                std::mem::swap(&mut a, &mut na);
                std::mem::swap(&mut b, &mut nb);
                same(&a, &b, "step");
                assert!(!one.effective_factor().is_spilled(), "the step factor is back for the steps");
            }
        }
        let mut x: Vec<f64> = (0..2 * n).map(|i| (i as f64 * 0.7).sin()).collect();
        let mut y = x.clone();
        both.solve_effective_columns(&mut x, 2).unwrap();
        one.solve_effective_columns(&mut y, 2).unwrap();
        assert_eq!(x, y, "block solve");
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
        let mut removed = SparseNewmark::from_matrices(m.build().unwrap(), c.build().unwrap(), k.build().unwrap(), p, dt, FactorSetup { removed: springs.clone(), ..Default::default() }).unwrap();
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
        direct.solve_effective_columns(&mut x, 2).unwrap();
        removed.solve_effective_columns(&mut y, 2).unwrap();
        close(&y, &x, 1e-11, "block solve");
        close(&removed.base_increment_loads_of_displacements(&x, 2), &base.increment_loads_of_displacements(&x, 2), 1e-12, "base increment loads");
    }
}
