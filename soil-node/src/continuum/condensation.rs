//! Interface condensation of the linear soil, computed once per study.
//!
//! The soil's step is linear: `K_eff u₁ = h(s₀) + Pᵀ g`, with `h` the inertia and damping
//! history of the committed state `s₀`, `g = k x + c ẋ` the support-spring forces of the
//! track's displacement `x` and velocity `ẋ` at the support points, and `P` the bilinear
//! interpolation of the surface's vertical DOFs at those points. So the interface output is
//! affine in `g`:
//!
//! `y = P u₁ = P K_eff⁻¹ h(s₀) + S g = y⁰ + S g`,  `S = P Z`,  `Z = K_eff⁻¹ Pᵀ`.
//!
//! `Z` (one column per support point) and `S` are computed once per study by blocked solves;
//! `y⁰ = Zᵀ h(s₀)` once per soil step. A coupling iteration then costs a dense `m x m` product
//! instead of a sparse solve of the whole soil; the full state is solved once, when the step
//! is accepted. The result is the same linear algebra as the direct step (tested to round-off).

use tttz_numerics::newmark::NewmarkCoefficients;
use tttz_numerics::sparse::{SparseNewmark, State};

use super::SupportCoupling;

/// Support points per blocked solve (bounds the scratch memory).
const BLOCK: usize = 64;

pub struct Condensation {
    n: usize,
    m: usize,
    /// `Z = K_eff⁻¹ Pᵀ`, `n x m` column-major.
    z: Vec<f64>,
    /// `S = P Z`, `m x m` column-major.
    s: Vec<f64>,
    /// For the current state: `y⁰`, and `P u₀`, `P v₀`, `P a₀`.
    y0: Vec<f64>,
    pu: Vec<f64>,
    pv: Vec<f64>,
    pa: Vec<f64>,
    /// Whether the four above belong to the current state.
    valid: bool,
    h: Vec<f64>,
}

fn project(p: &SupportCoupling, u: &[f64]) -> f64 {
    p.weights.iter().map(|(node, w)| w * u[3 * node + 2]).sum()
}

impl Condensation {
    /// Bytes `Z` takes for `n` DOFs and `m` support points.
    pub fn memory(n: usize, m: usize) -> usize {
        8 * n * m
    }

    pub fn new(newmark: &mut SparseNewmark, supports: &[SupportCoupling]) -> Self {
        let n = newmark.dofs();
        let m = supports.len();
        let clock = std::time::Instant::now();
        let mut z = vec![0.0; n * m];
        for first in (0..m).step_by(BLOCK) {
            let cols = BLOCK.min(m - first);
            let block = &mut z[first * n..(first + cols) * n];
            for (j, p) in supports[first..first + cols].iter().enumerate() {
                for &(node, w) in &p.weights {
                    block[j * n + 3 * node + 2] += w;
                }
            }
            newmark.solve_effective_columns(block, cols);
        }
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), columns = m, "soil interface columns solved");
        let mut s = vec![0.0; m * m];
        for i in 0..m {
            let column = &z[i * n..(i + 1) * n];
            for (j, p) in supports.iter().enumerate() {
                s[i * m + j] = project(p, column);
            }
        }
        Condensation { n, m, z, s, y0: vec![0.0; m], pu: vec![0.0; m], pv: vec![0.0; m], pa: vec![0.0; m], valid: false, h: vec![0.0; n] }
    }

    /// The history load of the current state, when prepared.
    pub fn history_load(&self) -> Option<&[f64]> {
        self.valid.then_some(&self.h[..])
    }

    /// The current state changed (accept, rollback, restore).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// `y⁰ = Zᵀ h(s₀)` and the interface projections of `s₀`, unless already done for it.
    pub fn prepare(&mut self, newmark: &mut SparseNewmark, supports: &[SupportCoupling], s0: &State) {
        if self.valid {
            return;
        }
        self.h.iter_mut().for_each(|v| *v = 0.0);
        newmark.add_history_load(s0, &mut self.h);
        let n = self.n;
        let z = faer::MatRef::from_column_major_slice(&self.z, n, self.m);
        let h = faer::ColRef::from_slice(&self.h);
        let y0 = faer::ColMut::from_slice_mut(&mut self.y0);
        faer::linalg::matmul::matmul(y0.as_mat_mut(), faer::Accum::Replace, z.transpose(), h.as_mat(), 1.0, faer::Par::Seq);
        for (i, p) in supports.iter().enumerate() {
            self.pu[i] = project(p, &s0.u);
            self.pv[i] = project(p, &s0.v);
            self.pa[i] = project(p, &s0.a);
        }
        self.valid = true;
    }

    /// The interface displacement `y = y⁰ + S g` and velocity (Newmark update of the
    /// projections) for the support forces `g`. Needs [`Condensation::prepare`].
    pub fn interface(&self, k: &NewmarkCoefficients, g: &[f64], y: &mut [f64], yv: &mut [f64]) {
        debug_assert!(self.valid, "prepare before interface");
        let m = self.m;
        y.copy_from_slice(&self.y0);
        for (i, &gi) in g.iter().enumerate() {
            if gi != 0.0 {
                for (yj, sij) in y.iter_mut().zip(&self.s[i * m..(i + 1) * m]) {
                    *yj += sij * gi;
                }
            }
        }
        for i in 0..m {
            yv[i] = k.update(self.pu[i], self.pv[i], self.pa[i], y[i]).0;
        }
    }
}
