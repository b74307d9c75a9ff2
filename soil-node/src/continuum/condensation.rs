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
//! `P` only touches the surface nodes around the track, fewer than the support points (about
//! 305 nodes for 582 points on the default mesh), so with `E` selecting those nodes' vertical
//! DOFs and `P = W E`: `Z = Z_E Wᵀ`, `Z_E = K_eff⁻¹ Eᵀ`, `S = W (E Z_E) Wᵀ`,
//! `y⁰ = W (Z_Eᵀ h)`. `Z_E` (one column per node) and `S` are computed once per study by
//! blocked solves; `Z_Eᵀ h(s₀)` once per soil step: a pass over `Z_E`, kept in f32 (half the
//! memory traffic) and applied to the increment load `r = h - K_eff u₀`, `y⁰ = P u₀ + W Z_Eᵀ r`,
//! so that its rounding scales with the step's change of state (f64 sums). A coupling iteration then costs a dense `m x m` product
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
    /// `W`: each support point's (column, weight) pairs over the surface nodes `P` touches.
    w: Vec<Vec<(usize, f64)>>,
    /// `Z_E = K_eff⁻¹ Eᵀ`, `n x nodes` column-major, in f32; `Z_Eᵀ r` of the current state.
    z: Vec<f32>,
    zr: Vec<f64>,
    /// `S = P Z`, `m x m` column-major.
    s: Vec<f64>,
    /// For the current state: `y⁰`, and `P u₀`, `P v₀`, `P a₀`.
    y0: Vec<f64>,
    pu: Vec<f64>,
    pv: Vec<f64>,
    pa: Vec<f64>,
    /// Whether the four above belong to the current state.
    valid: bool,
    /// The increment load `r = h - K_eff u₀` of the current state.
    r: Vec<f64>,
}

/// `Σ a_i b_i` in f64, eight partial sums (vectorised; one sum is bound by add latency).
fn dot_f32_f64(a: &[f32], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for q in 0..8 {
            acc[q] += x[q] as f64 * y[q];
        }
    }
    let tail: f64 = ar.iter().zip(br).map(|(&x, &y)| x as f64 * y).sum();
    acc.iter().sum::<f64>() + tail
}

fn project(p: &SupportCoupling, u: &[f64]) -> f64 {
    p.weights.iter().map(|(node, w)| w * u[3 * node + 2]).sum()
}

impl Condensation {
    /// The surface nodes the support points' interpolation touches (nonzero weights).
    pub fn interface_nodes(supports: &[SupportCoupling]) -> Vec<usize> {
        let mut nodes: Vec<usize> = supports.iter().flat_map(|p| p.weights.iter().filter(|(_, w)| *w != 0.0).map(|(node, _)| *node)).collect();
        nodes.sort_unstable();
        nodes.dedup();
        nodes
    }

    /// Bytes `Z_E` takes for `n` DOFs and these support points.
    pub fn memory(n: usize, supports: &[SupportCoupling]) -> usize {
        8 * n * Self::interface_nodes(supports).len()
    }

    pub fn new(newmark: &mut SparseNewmark, supports: &[SupportCoupling]) -> Self {
        let n = newmark.dofs();
        let m = supports.len();
        let nodes = Self::interface_nodes(supports);
        let ne = nodes.len();
        let column_of = |node: usize| nodes.binary_search(&node).ok();
        let w: Vec<Vec<(usize, f64)>> =
            supports.iter().map(|p| p.weights.iter().filter_map(|&(node, wt)| column_of(node).filter(|_| wt != 0.0).map(|c| (c, wt))).collect()).collect();
        let clock = std::time::Instant::now();
        let mut z = vec![0.0; n * ne];
        for first in (0..ne).step_by(BLOCK) {
            let cols = BLOCK.min(ne - first);
            let block = &mut z[first * n..(first + cols) * n];
            for (j, &node) in nodes[first..first + cols].iter().enumerate() {
                block[j * n + 3 * node + 2] = 1.0;
            }
            newmark.solve_effective_columns(block, cols);
        }
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), columns = ne, points = m, "soil interface columns solved");
        // E Z_E (ne x ne), then S = W (E Z_E) Wᵀ.
        let mut ez = vec![0.0; ne * ne];
        for c in 0..ne {
            for (r, &node) in nodes.iter().enumerate() {
                ez[c * ne + r] = z[c * n + 3 * node + 2];
            }
        }
        let mut s = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                let mut v = 0.0;
                for &(ci, wi) in &w[i] {
                    for &(cj, wj) in &w[j] {
                        v += wj * ez[ci * ne + cj] * wi;
                    }
                }
                s[i * m + j] = v;
            }
        }
        let z = z.iter().map(|&v| v as f32).collect();
        Condensation { n, m, w, z, zr: vec![0.0; ne], s, y0: vec![0.0; m], pu: vec![0.0; m], pv: vec![0.0; m], pa: vec![0.0; m], valid: false, r: vec![0.0; n] }
    }

    /// The increment load of the current state, when prepared.
    pub fn increment_load(&self) -> Option<&[f64]> {
        self.valid.then_some(&self.r[..])
    }

    /// The current state changed (accept, rollback, restore).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// `y⁰ = P u₀ + W Z_Eᵀ r(s₀)` and the interface projections of `s₀`, unless already done
    /// for it.
    pub fn prepare(&mut self, newmark: &mut SparseNewmark, supports: &[SupportCoupling], s0: &State) {
        if self.valid {
            return;
        }
        self.r.iter_mut().for_each(|v| *v = 0.0);
        newmark.add_increment_load(s0, &mut self.r);
        let n = self.n;
        for (c, zr) in self.zr.iter_mut().enumerate() {
            *zr = dot_f32_f64(&self.z[c * n..(c + 1) * n], &self.r);
        }
        for (i, p) in supports.iter().enumerate() {
            self.pu[i] = project(p, &s0.u);
            self.pv[i] = project(p, &s0.v);
            self.pa[i] = project(p, &s0.a);
        }
        for ((y, w), pu) in self.y0.iter_mut().zip(&self.w).zip(&self.pu) {
            *y = pu + w.iter().map(|&(c, wt)| wt * self.zr[c]).sum::<f64>();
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
