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
//!
//! Where `Z_E` does not fit (the paper-size mesh: 4 n m bytes in f32 for m interface nodes),
//! `interface_condensation = "response"` keeps `S` alone ([`InterfaceResponse::base_response`]):
//! each step then solves twice, once at rest (`g = 0`) for `y⁰ = P u₁(g = 0)` and once when the
//! step is accepted, while the coupling passes in between cost the `m x m` product.
//! The voids (support springs removed from the base system, `K = K_b - U D Uᵀ`, `U`'s columns
//! the void points' rows of `P`) change `S` by the Woodbury identity within the interface:
//! `S = S_b + S_b[:, R] (D⁻¹ - S_b[R, R])⁻¹ S_b[R, :]`.
//!
//! For the speculative steps ([`super::speculation`]) the condensation also gives `G`, how the
//! *next* step's `y⁰` answers to this step's support forces: with `Δg` changing `u₁` by
//! `δu = Z Δg` (and `v₁`, `a₁` by the Newmark update), `y⁰` of the step from `s₁` changes by
//! `P δu + W Z_Eᵀ r(δs) = G Δg`, `G = W (E Z_E + Z_Eᵀ R) Wᵀ`, `R = [r(δs_c)]` one column per
//! interface node.

use tttz_numerics::newmark::NewmarkCoefficients;
use tttz_numerics::sparse::spring_removal::SpringRemoval;
use tttz_numerics::sparse::{SparseError, SparseNewmark, State};

use tttz_numerics::sparse::DroppedColumns;
use super::SupportCoupling;

/// Support points per blocked solve (bounds the scratch memory; all 244 of the default mesh in
/// one: 2.2 s against 2.6 s in blocks of 64, measured).
const BLOCK: usize = 256;

/// Columns per block solve of the interface response alone: at most [`BLOCK`], within about
/// 2 GB of scratch (the block, its right-hand side and the refinement's residual, f64).
pub fn response_block(n: usize, columns: usize) -> usize {
    let by_memory = (2e9 / (24.0 * n.max(1) as f64)) as usize;
    by_memory.clamp(16, BLOCK).min(columns.max(1))
}

/// What a condensation is made of, kept between the passages of a study
/// ([`super::setup_cache`]).
#[derive(serde::Serialize, serde::Deserialize)]
pub struct CondensationParts {
    n: usize,
    w: Vec<Vec<(usize, f64)>>,
    /// Kept apart from the rest in the file (raw), so skipped here.
    #[serde(skip)]
    pub z: Vec<f32>,
    s: Vec<f64>,
    g: Vec<f64>,
    dv_du: f64,
    da_du: f64,
}

/// The heavy part, with the soil's state: `Z_E` and the increment load.
pub struct Condensation {
    m: usize,
    /// `W`: each support point's (column, weight) pairs over the surface nodes `P` touches.
    w: Vec<Vec<(usize, f64)>>,
    /// `Z_E = K_eff⁻¹ Eᵀ` in f32, its negligible rows dropped (`interface_drop_tolerance`);
    /// `Z_Eᵀ r` of the current state.
    z: DroppedColumns,
    zr: Vec<f64>,
    /// The increment load `r = h - K_eff u₀` of the current state, when `valid`.
    r: Vec<f64>,
    valid: bool,
}

/// The light part, on the node's main thread: `S`, `G` and the current state's [`Prepared`].
pub struct InterfaceResponse {
    m: usize,
    /// `S = P Z` and `G` (module doc), `m x m`.
    s: Vec<f64>,
    g: Vec<f64>,
    /// `∂(v₁, a₁)/∂u₁` of the Newmark update.
    dv_du: f64,
    da_du: f64,
    pub prepared: Option<Prepared>,
}

/// What a step from a state `s₀` needs of it at the interface: `y⁰`, and `P u₀`, `P v₀`,
/// `P a₀`.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub y0: Vec<f64>,
    pub pu: Vec<f64>,
    pub pv: Vec<f64>,
    pub pa: Vec<f64>,
}

pub(super) fn project(p: &SupportCoupling, u: &[f64]) -> f64 {
    p.weights.iter().map(|(node, w)| w * u[3 * node + 2]).sum()
}

/// `W A Wᵀ` for an `ne x ne` column-major `a` (`m x m`, column-major).
fn congruence(w: &[Vec<(usize, f64)>], a: &[f64], ne: usize) -> Vec<f64> {
    let m = w.len();
    let mut out = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            let mut v = 0.0;
            for &(ci, wi) in &w[i] {
                for &(cj, wj) in &w[j] {
                    v += wj * a[ci * ne + cj] * wi;
                }
            }
            out[i * m + j] = v;
        }
    }
    out
}

impl Condensation {
    /// The surface nodes the support points' interpolation touches (nonzero weights).
    pub fn interface_nodes(supports: &[SupportCoupling]) -> Vec<usize> {
        let mut nodes: Vec<usize> = supports.iter().flat_map(|p| p.weights.iter().filter(|(_, w)| *w != 0.0).map(|(node, _)| *node)).collect();
        nodes.sort_unstable();
        nodes.dedup();
        nodes
    }

    /// Peak bytes of the setup for `n` DOFs and these support points: `Z_E` and the scratch
    /// of `G` in f64, and `Z_E`'s f32 copy.
    pub fn memory(n: usize, supports: &[SupportCoupling]) -> usize {
        20 * n * Self::interface_nodes(supports).len()
    }

    /// `W`: each support point's (column of `Z_E`, weight) pairs.
    fn interface_weights(supports: &[SupportCoupling], nodes: &[usize]) -> Vec<Vec<(usize, f64)>> {
        let column_of = |node: usize| nodes.binary_search(&node).ok();
        supports.iter().map(|p| p.weights.iter().filter_map(|&(node, wt)| column_of(node).filter(|_| wt != 0.0).map(|c| (c, wt))).collect()).collect()
    }

    /// The condensation of the factorised base system (without the correction for removed
    /// springs, [`SparseNewmark::from_matrices`]): what a kept setup holds, the same
    /// for every set of voids.
    pub fn base_parts(newmark: &mut SparseNewmark, supports: &[SupportCoupling]) -> Result<CondensationParts, SparseError> {
        let n = newmark.dofs();
        let nodes = Self::interface_nodes(supports);
        let ne = nodes.len();
        let w = Self::interface_weights(supports, &nodes);
        let clock = std::time::Instant::now();
        let mut z = vec![0.0; n * ne];
        for first in (0..ne).step_by(BLOCK) {
            let cols = BLOCK.min(ne - first);
            let block = &mut z[first * n..(first + cols) * n];
            for (j, &node) in nodes[first..first + cols].iter().enumerate() {
                block[j * n + 3 * node + 2] = 1.0;
            }
            newmark.solve_base_effective_columns(block, cols)?;
        }
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), columns = ne, points = supports.len(), "soil interface columns solved");
        let rz = newmark.base_increment_loads_of_displacements(&z, ne);
        let (s, g) = Self::responses(&w, &nodes, &z, &rz, n);
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), "soil interface response of the next step");
        let (dv_du, da_du) = newmark.coefficients().update(0.0, 0.0, 0.0, 1.0);
        Ok(CondensationParts { n, w, z: z.iter().map(|&v| v as f32).collect(), s, g, dv_du, da_du })
    }

    /// `S = W (E Z_E) Wᵀ` and `G = W (E Z_E + Z_Eᵀ R) Wᵀ` (module doc) from `Z_E` and `R`, the
    /// increment loads of the states its columns make.
    fn responses(w: &[Vec<(usize, f64)>], nodes: &[usize], z: &[f64], rz: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
        let ne = nodes.len();
        let mut ez = vec![0.0; ne * ne];
        for c in 0..ne {
            for (r, &node) in nodes.iter().enumerate() {
                ez[c * ne + r] = z[c * n + 3 * node + 2];
            }
        }
        let s = congruence(w, &ez, ne);
        let mut zr = faer::Mat::<f64>::zeros(ne, ne);
        let zm = faer::MatRef::from_column_major_slice(z, n, ne);
        let rm = faer::MatRef::from_column_major_slice(rz, n, ne);
        faer::linalg::matmul::matmul(zr.as_mut(), faer::Accum::Replace, zm.transpose(), rm, 1.0, faer::Par::rayon(0));
        let ge: Vec<f64> = (0..ne * ne).map(|i| ez[i] + zr[(i % ne, i / ne)]).collect();
        (s, congruence(w, &ge, ne))
    }

    /// The system's condensation from the base's parts: as they are when no springs were
    /// removed; else `Z_E` corrected by the Woodbury identity, whose `Y = K_eff,b⁻¹ U` is made
    /// of `Z_E`'s columns (each removed spring's weights over the interface nodes), and `S`,
    /// `G` formed anew (a few seconds at most on the default mesh against 10 s for a new setup). None if
    /// the parts do not fit. `Z_E` keeps its entries from `drop_tolerance` of each column's
    /// largest up ([`DroppedColumns`]).
    pub fn of_system(p: CondensationParts, newmark: &mut SparseNewmark, supports: &[SupportCoupling], drop_tolerance: f64) -> Result<Option<(Self, InterfaceResponse)>, SparseError> {
        let n = newmark.dofs();
        if newmark.removed_springs().is_empty() {
            return Ok(Self::from_parts(p, n, supports, drop_tolerance));
        }
        let nodes = Self::interface_nodes(supports);
        let ne = nodes.len();
        if p.n != n || p.w.len() != supports.len() || p.z.len() != n * ne {
            return Ok(None);
        }
        let clock = std::time::Instant::now();
        let mut z: Vec<f64> = p.z.iter().map(|&v| v as f64).collect();
        let removed = newmark.removed_springs();
        let mut y = vec![0.0; n * removed.len()];
        for (j, spring) in removed.iter().enumerate() {
            for &(dof, wt) in &spring.weights {
                let column = (dof % 3 == 2).then(|| nodes.binary_search(&(dof / 3)).ok()).flatten();
                let Some(c) = column else { return Ok(None) };
                for (yi, zi) in y[j * n..(j + 1) * n].iter_mut().zip(&z[c * n..(c + 1) * n]) {
                    *yi += wt * zi;
                }
            }
        }
        newmark.set_effective_spring_removal(&y)?;
        drop(y);
        newmark.correct_effective_columns(&mut z, ne);
        let rz = newmark.increment_loads_of_displacements(&z, ne);
        let (s, g) = Self::responses(&p.w, &nodes, &z, &rz, n);
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), removed = newmark.removed_springs().len(), "soil interface corrected for the voids");
        Ok(Some((
            Condensation { m: supports.len(), w: p.w, z: Self::dropped(&z, n, drop_tolerance), zr: vec![0.0; ne], r: vec![0.0; n], valid: false },
            InterfaceResponse { m: supports.len(), s, g, dv_du: p.dv_du, da_du: p.da_du, prepared: None },
        )))
    }

    /// `Z_E` without the entries below `tolerance` of their column's largest, and what that kept.
    fn dropped<T: Copy + Into<f64>>(z: &[T], n: usize, tolerance: f64) -> DroppedColumns {
        let kept = DroppedColumns::new(z, n, tolerance);
        tracing::info!(tolerance, kept = kept.kept_fraction(), "soil interface columns without their negligible rows");
        kept
    }

    /// The condensation from kept parts, if they fit `n` DOFs and these support points.
    fn from_parts(p: CondensationParts, n: usize, supports: &[SupportCoupling], drop_tolerance: f64) -> Option<(Self, InterfaceResponse)> {
        let m = supports.len();
        let ne = Self::interface_nodes(supports).len();
        if p.n != n || p.w.len() != m || p.z.len() != n * ne || p.s.len() != m * m || p.g.len() != m * m {
            return None;
        }
        Some((
            Condensation { m, w: p.w, z: Self::dropped(&p.z, n, drop_tolerance), zr: vec![0.0; ne], r: vec![0.0; n], valid: false },
            InterfaceResponse { m, s: p.s, g: p.g, dv_du: p.dv_du, da_du: p.da_du, prepared: None },
        ))
    }

    /// The fraction of `Z_E`'s entries kept ([`DroppedColumns`]).
    pub fn kept_fraction(&self) -> f64 {
        self.z.kept_fraction()
    }

    /// The increment load of the current state, when computed.
    pub fn increment_load(&self) -> Option<&[f64]> {
        self.valid.then_some(&self.r[..])
    }

    /// The current state changed (accept, rollback, restore).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// The increment load `r(s₀)` of the current state `s₀`, unless already computed.
    pub fn increment(&mut self, newmark: &mut SparseNewmark, s0: &State) {
        if !self.valid {
            self.r.iter_mut().for_each(|v| *v = 0.0);
            newmark.add_increment_load(s0, &mut self.r);
            self.valid = true;
        }
    }

    /// `y⁰ = P u₀ + W Z_Eᵀ r(s₀)` and the interface projections of the current state `s₀`.
    pub fn prepare(&mut self, newmark: &mut SparseNewmark, supports: &[SupportCoupling], s0: &State) -> Prepared {
        self.increment(newmark, s0);
        self.prepare_from_load(supports, s0)
    }

    /// [`Condensation::prepare`] for a state other than the current one (a speculative step):
    /// its increment load goes into the scratch, so the current state's is lost.
    pub fn prepare_other(&mut self, newmark: &mut SparseNewmark, supports: &[SupportCoupling], s: &State) -> Prepared {
        self.valid = false;
        self.r.iter_mut().for_each(|v| *v = 0.0);
        newmark.add_increment_load(s, &mut self.r);
        self.prepare_from_load(supports, s)
    }

    fn prepare_from_load(&mut self, supports: &[SupportCoupling], s0: &State) -> Prepared {
        for (c, zr) in self.zr.iter_mut().enumerate() {
            *zr = self.z.dot(c, &self.r);
        }
        let m = self.m;
        let mut p = Prepared { y0: vec![0.0; m], pu: vec![0.0; m], pv: vec![0.0; m], pa: vec![0.0; m] };
        for (i, sp) in supports.iter().enumerate() {
            p.pu[i] = project(sp, &s0.u);
            p.pv[i] = project(sp, &s0.v);
            p.pa[i] = project(sp, &s0.a);
            p.y0[i] = p.pu[i] + self.w[i].iter().map(|&(c, wt)| wt * self.zr[c]).sum::<f64>();
        }
        p
    }

    /// `δu += Z Δg = Z_E Wᵀ Δg`: the displacement the support forces `Δg` add to a step.
    pub fn add_response(&self, dg: &[f64], du: &mut [f64]) {
        let mut q = vec![0.0; self.zr.len()];
        for (wi, &gi) in self.w.iter().zip(dg) {
            for &(c, wt) in wi {
                q[c] += wt * gi;
            }
        }
        for (c, &qc) in q.iter().enumerate() {
            if qc != 0.0 {
                self.z.add_scaled(c, qc, du);
            }
        }
    }
}

impl CondensationParts {
    /// The parts of the interface response alone (`interface_condensation = "response"`):
    /// the base system's `S_b`, no `Z_E`, no `G`.
    pub fn response(n: usize, s: Vec<f64>, newmark: &SparseNewmark) -> Self {
        let (dv_du, da_du) = newmark.coefficients().update(0.0, 0.0, 0.0, 1.0);
        CondensationParts { n, w: Vec::new(), z: Vec::new(), s, g: Vec::new(), dv_du, da_du }
    }

    /// Parts of the interface response alone.
    pub fn is_response(&self) -> bool {
        self.z.is_empty() && self.g.is_empty()
    }
}

impl InterfaceResponse {
    /// `S_b = P K_eff,b⁻¹ Pᵀ` of the base system without `Z_E`: blocks of unit loads, on the
    /// interface nodes' vertical DOFs or on the support points (`Pᵀ`'s columns), whichever
    /// are fewer, each solved column kept only as its projection on the interface.
    pub fn base_response(newmark: &mut SparseNewmark, supports: &[SupportCoupling]) -> Result<Vec<f64>, SparseError> {
        let n = newmark.dofs();
        let m = supports.len();
        let nodes = Condensation::interface_nodes(supports);
        let ne = nodes.len();
        let by_nodes = ne < m;
        let columns = if by_nodes { ne } else { m };
        let cols_per_block = response_block(n, columns);
        let clock = std::time::Instant::now();
        // The interface's columns of the solution: `E Z_E` (ne x ne) or `S` (m x m).
        let mut kept = vec![0.0; columns * columns];
        let mut block = vec![0.0; n * cols_per_block];
        for first in (0..columns).step_by(cols_per_block) {
            let cols = cols_per_block.min(columns - first);
            let block = &mut block[..n * cols];
            block.iter_mut().for_each(|v| *v = 0.0);
            for j in 0..cols {
                let column = &mut block[j * n..(j + 1) * n];
                if by_nodes {
                    column[3 * nodes[first + j] + 2] = 1.0;
                } else {
                    for &(node, w) in &supports[first + j].weights {
                        column[3 * node + 2] += w;
                    }
                }
            }
            newmark.solve_base_effective_columns(block, cols)?;
            for j in 0..cols {
                let column = &block[j * n..(j + 1) * n];
                let out = &mut kept[(first + j) * columns..(first + j + 1) * columns];
                if by_nodes {
                    for (o, &node) in out.iter_mut().zip(&nodes) {
                        *o = column[3 * node + 2];
                    }
                } else {
                    for (o, p) in out.iter_mut().zip(supports) {
                        *o = project(p, column);
                    }
                }
            }
            tracing::debug!(seconds = clock.elapsed().as_secs_f64(), done = first + cols, columns, "soil interface response columns");
        }
        let s = if by_nodes { congruence(&Condensation::interface_weights(supports, &nodes), &kept, ne) } else { kept };
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), columns, points = m, block = cols_per_block, "soil interface response solved (no Z_E)");
        Ok(s)
    }

    /// The system's interface response alone from the base's parts
    /// ([`CondensationParts::response`]) and its voids: `(support index, effective stiffness
    /// removed)`, the stiffness `k + c1 c` of each removed spring (module doc). None if the
    /// parts are not for these support points.
    pub fn of_base_response(p: CondensationParts, supports: &[SupportCoupling], voids: &[(usize, f64)]) -> Result<Option<Self>, SparseError> {
        let m = supports.len();
        if !p.is_response() || p.s.len() != m * m {
            return Ok(None);
        }
        let mut s = p.s;
        if !voids.is_empty() {
            // The Woodbury correction within the interface: `U` the unit vectors at the void
            // points, `Y = S_b[:, R]`.
            let u: Vec<Vec<(usize, f64)>> = voids.iter().map(|&(i, _)| vec![(i, 1.0)]).collect();
            let d: Vec<f64> = voids.iter().map(|&(_, d)| d).collect();
            let y: Vec<f64> = voids.iter().flat_map(|&(i, _)| s[i * m..(i + 1) * m].to_vec()).collect();
            SpringRemoval::new(m, u, &d, &y)?.correct_columns(&mut s, m);
        }
        Ok(Some(InterfaceResponse { m, s, g: Vec::new(), dv_du: p.dv_du, da_du: p.da_du, prepared: None }))
    }

    /// The interface displacement `y = y⁰ + S g` and velocity (Newmark update of the
    /// projections) for the support forces `g`, from the current state's [`Prepared`].
    pub fn interface(&self, k: &NewmarkCoefficients, g: &[f64], y: &mut [f64], yv: &mut [f64]) {
        let p = self.prepared.as_ref().expect("prepare before interface");
        y.copy_from_slice(&p.y0);
        add_product(&self.s, self.m, g, 1.0, y);
        for i in 0..self.m {
            yv[i] = k.update(p.pu[i], p.pv[i], p.pa[i], y[i]).0;
        }
    }

    /// `p` of a step's speculative state, for its state under `Δg` more support force:
    /// `y⁰ += G Δg`, `P u += S Δg`, and `P v`, `P a` by the Newmark update.
    pub fn corrected(&self, mut p: Prepared, dg: &[f64]) -> Prepared {
        add_product(&self.g, self.m, dg, 1.0, &mut p.y0);
        add_product(&self.s, self.m, dg, 1.0, &mut p.pu);
        add_product(&self.s, self.m, dg, self.dv_du, &mut p.pv);
        add_product(&self.s, self.m, dg, self.da_du, &mut p.pa);
        p
    }
}

/// `y += c A x` for a symmetric `m x m` `A`.
fn add_product(a: &[f64], m: usize, x: &[f64], c: f64, y: &mut [f64]) {
    for (i, &xi) in x.iter().enumerate() {
        if xi != 0.0 {
            for (yj, aij) in y.iter_mut().zip(&a[i * m..(i + 1) * m]) {
                *yj += c * aij * xi;
            }
        }
    }
}
