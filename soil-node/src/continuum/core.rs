//! The soil's heavy part: the factorised Newmark system, the state history, the condensation's
//! `Z_E` and the stress recovery. It lives on the node's main thread or, during a speculative
//! step ([`super::speculation`]), on the worker thread.

use std::sync::Arc;

use tttz_node::history::History;
use tttz_node::SolverError;
use tttz_numerics::hex8;
use tttz_numerics::sparse::{SparseNewmark, State};

use super::condensation::{project, Condensation, Prepared};
use super::mesh::Mesh;
use super::{vertical, SupportCoupling};

pub struct Core {
    pub mesh: Arc<Mesh>,
    pub supports: Arc<[SupportCoupling]>,
    pub newmark: SparseNewmark,
    pub history: History<State>,
    /// Per element: `D B(0)` (6 x 24), the centroid stress from the element's DOFs.
    pub stress_operators: Vec<Box<[[f64; 24]; 6]>>,
    /// Surface points whose vertical displacement and acceleration are recorded.
    pub monitors: Vec<[(usize, f64); 4]>,
    pub condensation: Option<Condensation>,
    /// The interface response alone (`interface_condensation = "response"`): a step's `y⁰` by
    /// a solve at rest ([`Core::prepare`]).
    pub prepare_by_solve: bool,
    /// The `dt` of the step at rest that [`Core::prepare`] left in the trial buffer, until
    /// anything else writes the trial: [`Core::solve_full_from_rest`] adds the support
    /// forces' response to it instead of solving the whole step again.
    pub rest_trial: Option<f64>,
    /// Deviator stress per element of the trial state, when recovered.
    pub trial_stress: Vec<f64>,
    /// Scratch: the nodal load.
    pub load: Vec<f64>,
    /// What the step after the speculative trial needs of it (set by [`Core::speculate`]).
    pub prepared_next: Option<Prepared>,
}

impl Core {
    /// The trial state at `t` from the current one under the support forces `g` (no stresses).
    pub fn solve_state(&mut self, dt: f64, g: &[f64]) -> Result<(), SolverError> {
        self.rest_trial = None;
        self.support_load(g);
        if let (Some(c), true) = (self.condensation.as_mut(), dt != 0.0) {
            c.increment(&mut self.newmark, self.history.current());
        }
        let (current, trial) = self.history.current_and_trial();
        let r = self.condensation.as_ref().and_then(|c| c.increment_load());
        self.newmark.advance_with_increment_load(dt, current, r, &self.load, trial).map_err(|source| SolverError::Numerics { model: "soil", source })
    }

    /// The support forces `g` as the nodal load `Pᵀ g`, into [`Core::load`].
    fn support_load(&mut self, g: &[f64]) {
        self.load.iter_mut().for_each(|f| *f = 0.0);
        for (p, &f) in self.supports.iter().zip(g) {
            for &(node, w) in &p.weights {
                self.load[3 * node + 2] += f * w;
            }
        }
    }

    /// [`Core::solve_full`] from the step at rest in the trial buffer ([`Core::prepare`]),
    /// when it is there for this `dt`: the step is linear in its load, so the state under
    /// `g` is the state at rest plus `K_eff⁻¹ Pᵀ g` (velocity and acceleration by Newmark's
    /// `∂v/∂u`, `∂a/∂u`). This saves the history load and, with f32 factors, the `K_eff u0`
    /// product of a second whole step; the solve stays.
    pub fn solve_full_from_rest(&mut self, t: f64, dt: f64, g: &[f64]) -> Result<(), SolverError> {
        if !self.rest_trial.take().is_some_and(|d| (d - dt).abs() <= 1e-9 * d) {
            return self.solve_full(t, dt, g);
        }
        self.support_load(g);
        let mut du = std::mem::take(&mut self.load);
        // The step's own solve: refined or in f32 as the step precision says.
        self.newmark.solve_effective(&mut du);
        self.add_to_trial(&du);
        self.load = du;
        self.recover(t);
        Ok(())
    }

    /// Add the displacement `du` to the trial state, with the velocity and acceleration
    /// Newmark's update gives it (`∂v/∂u`, `∂a/∂u` of the step).
    fn add_to_trial(&mut self, du: &[f64]) {
        let (dv_du, da_du) = self.newmark.coefficients().update(0.0, 0.0, 0.0, 1.0);
        let s = self.history.trial_mut();
        for i in 0..du.len() {
            s.u[i] += du[i];
            s.v[i] += dv_du * du[i];
            s.a[i] += da_du * du[i];
        }
    }

    /// The trial state's deviator stress per element (Eq. 9) and record at `t`.
    pub fn recover(&mut self, t: f64) {
        let s = self.history.trial();
        for (e, nodes) in self.mesh.elements.iter().enumerate() {
            let op = &self.stress_operators[e];
            let mut sigma = [0.0; 6];
            for (i, si) in sigma.iter_mut().enumerate() {
                *si = (0..24).map(|c| op[i][c] * s.u[3 * nodes[c / 3] + c % 3]).sum();
            }
            self.trial_stress[e] = hex8::deviator_stress(&sigma);
        }
        let sample = self.monitors.iter().map(|w| vertical(w, &s.u)).chain(self.monitors.iter().map(|w| vertical(w, &s.a))).collect();
        self.history.set_trial(t, sample);
    }

    /// The whole soil state at `t` under the support forces `g`, into the trial buffer, with
    /// its stresses and record.
    pub fn solve_full(&mut self, t: f64, dt: f64, g: &[f64]) -> Result<(), SolverError> {
        self.solve_state(dt, g)?;
        self.recover(t);
        Ok(())
    }

    /// What the next step needs of the current state: by a pass over `Z_E`, or with the
    /// interface response alone by the step at rest (`g = 0`, into the trial buffer).
    pub fn prepare(&mut self) -> Result<Option<Prepared>, SolverError> {
        if let Some(c) = self.condensation.as_mut() {
            return Ok(Some(c.prepare(&mut self.newmark, &self.supports, self.history.current())));
        }
        if !self.prepare_by_solve {
            return Ok(None);
        }
        let dt = self.newmark.coefficients().dt;
        self.solve_state(dt, &vec![0.0; self.supports.len()])?;
        self.rest_trial = Some(dt);
        let (s0, s1) = (self.history.current(), self.history.trial());
        let on = |u: &[f64]| -> Vec<f64> { self.supports.iter().map(|p| project(p, u)).collect() };
        Ok(Some(Prepared { y0: on(&s1.u), pu: on(&s0.u), pv: on(&s0.v), pa: on(&s0.a) }))
    }

    /// Speculative step: the trial under the predicted support forces `g`, and what the
    /// step after it needs of it ([`Core::prepared_next`]).
    pub fn speculate(&mut self, dt: f64, g: &[f64]) -> Result<(), SolverError> {
        self.solve_state(dt, g)?;
        let c = self.condensation.as_mut().expect("speculation needs the condensation");
        self.prepared_next = Some(c.prepare_other(&mut self.newmark, &self.supports, self.history.trial()));
        Ok(())
    }

    /// The speculative trial under `Δg` more support force (exact: the step is linear), then
    /// its stresses and record at `t`, accepted and committed.
    pub fn commit_corrected(&mut self, t: f64, dg: &[f64]) -> Result<(), SolverError> {
        let c = self.condensation.as_ref().expect("speculation needs the condensation");
        let mut du = std::mem::take(&mut self.load);
        du.iter_mut().for_each(|v| *v = 0.0);
        c.add_response(dg, &mut du);
        self.add_to_trial(&du);
        self.load = du;
        self.recover(t);
        self.history.accept()?;
        self.history.commit()?;
        if let Some(c) = self.condensation.as_mut() {
            c.invalidate();
        }
        Ok(())
    }
}
