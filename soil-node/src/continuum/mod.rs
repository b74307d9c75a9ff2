//! The transition zone as a 3D continuum of 8-node hexahedra (paper section 2): linear elastic
//! zones of Table A.4, Rayleigh damping, viscous-spring absorbing boundaries on the truncated
//! sides and bottom, Newmark-beta with the effective stiffness factorised once per study.
//!
//! Coupling to the track: every support point of the track lies on the embankment top; the soil
//! holds its side of the support springs, `k A N Nᵀ` on the vertical DOFs of the top face under
//! the point, with `N` the face's bilinear shape functions at the point (the paper's Eq. 7:
//! overlapping meshes coupled through shape-function products, here by point quadrature at the
//! track's support points). The interface output is `N · u_z` at each point.
//!
//! Every soil step also yields the dynamic deviator stress (Eq. 9) at each element centroid,
//! published on the `soil_deviator_stress` port for the settlement node. Displacements and
//! stresses are measured from the equilibrium under self-weight (the model is linear).
//!
//! The files: [`section`] (the scenario section and its defaults), `plan` (what `Check` and
//! `Setup` both build and refuse; the ports), [`size`] (the size estimate), [`mesh`],
//! `assembly` (hexahedra) with `absorbing_boundary`, `supports` (the track's support points
//! on the soil, voids), [`condensation`] (the interface response), [`setup_cache`], and the
//! solver's state machine here, stepping through `core` on a `worker` thread with
//! [`speculation`].

mod absorbing_boundary;
mod assembly;
pub mod condensation;
mod core;
pub mod mesh;
mod plan;
pub mod section;
pub mod setup_cache;
pub mod size;
pub mod speculation;
mod supports;
mod worker;

use std::sync::Arc;

use tttz_node::history::History;
use tttz_node::interfaces::{Exchange, SupportInterface};
use tttz_node::{Solver, SolverError};
use tttz_numerics::sparse::ordering::nested_dissection;
use tttz_numerics::sparse::{FactorSetup, Precision, SparseNewmark, State, Triplets};
use tttz_protocol::{NodeInfo, Setup};

use crate::winkler::KelvinVoigtPoint;
use condensation::{Condensation, CondensationParts, InterfaceResponse};
use self::core::Core;
use speculation::Speculation;
use worker::Worker;
use mesh::Mesh;
use assembly::{assemble, damping, Assembled};
use plan::{ports, soil_error, Plan};
pub use plan::{cells, check};
pub use supports::{base_areas, SupportCoupling};
use supports::TrackSupports;
pub use section::{ContinuumSection, InterfaceCondensation, Material, Materials, Ordering, OutsideGround};

/// A condensed trial waiting for its full state: time, step and the support forces `g`.
struct Pending {
    t: f64,
    dt: f64,
    g: Vec<f64>,
}

pub struct Continuum {
    mesh: Arc<Mesh>,
    /// The soil's state and what works on it, on this thread or lent to the worker
    /// ([`speculation`]).
    core: Worker<Core, Vec<f64>>,
    dofs: usize,
    coefficients: tttz_numerics::newmark::NewmarkCoefficients,
    /// The support points on the mesh (`mesh_points[i]` is the port index of `supports[i]`)
    /// and those beyond its ends, on the Kelvin-Voigt ground of `[soil.outside]`.
    supports: Arc<[SupportCoupling]>,
    mesh_points: Vec<usize>,
    outside: Vec<(usize, KelvinVoigtPoint)>,
    /// The outside points' states: committed, current, trial (`u`, `v`, `a` per point).
    outside_states: [State; 3],
    points: Vec<[f64; 3]>,
    areas: Vec<f64>,
    /// `S`, `G` and what a step from the current state needs (condensation on).
    response: Option<InterfaceResponse>,
    speculative_steps: bool,
    /// How the interface is condensed, for the node's notes.
    condensation_note: &'static str,
    /// The fraction of `Z_E` kept (`interface_drop_tolerance`), when condensed in full.
    interface_kept: Option<f64>,
    /// The step the worker computes ahead of the partners, if any.
    speculation: Option<Speculation>,
    /// The support forces and time of the last accepted step (and of the one before, if it
    /// was the step just before): the next speculation extrapolates them.
    accepted_g: Option<(f64, Vec<f64>)>,
    accepted_before: Option<(f64, Vec<f64>)>,
    /// The support forces of the last trial solved in full.
    full_trial_g: Option<(f64, Vec<f64>)>,
    pending: Option<Pending>,
    /// A trial has been made and not accepted yet.
    unaccepted: bool,
    /// Deviator stress per element of the last accepted state; a job posts it when
    /// `stress_due` (speculative commit).
    stress: Vec<f64>,
    stress_due: bool,
    /// Deviator stress of the last trial solved in full.
    trial_stress: Vec<f64>,
    support: SupportInterface,
    /// Scratch: surface displacement and velocity at the support points.
    y: Vec<f64>,
    yv: Vec<f64>,
}

impl Continuum {
    pub fn new(setup: &Setup) -> Result<Self, SolverError> {
        let clock = std::time::Instant::now();
        let Plan { section: s, support, port, mesh, placement, .. } = Plan::new(setup)?;
        let n = 3 * mesh.nodes.len();
        let Assembled { m, mut k, mut c_rest, stress_operators } = assemble(&s, &mesh)?;
        let TrackSupports { supports, removed, removed_at, mesh_points, outside } = TrackSupports::couple(&s, &support, &port, &placement, &mut k, &mut c_rest);
        // The matrices, and the triplets dropped before anything is factorised (on the
        // paper-size mesh K's triplets take 3.2 GB).
        let build = |t: Triplets| t.build().map_err(soil_error);
        let (m, k) = (build(m)?, build(k)?);
        let c = damping(&s, &m, &k, &c_rest.build().map_err(soil_error)?);
        let ordering = match s.ordering {
            Ordering::NestedDissection => {
                let coordinates: Vec<[f64; 3]> = (0..n).map(|i| mesh.nodes[i / 3]).collect();
                Some(nested_dissection(&k, &coordinates))
            }
            Ordering::AlongTrack => Some(mesh.along_track_order()),
            Ordering::MinimumDegree => None,
        };
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), "soil assembled");
        let key = setup_cache::key(setup);
        let kept = s.setup_cache.as_deref().and_then(|dir| setup_cache::load(dir, key));
        if kept.is_some() {
            tracing::info!(seconds = clock.elapsed().as_secs_f64(), "soil setup cache read");
        }
        let mode = if setup.dt > 0.0 { s.interface_condensation } else { InterfaceCondensation::Off };
        // The factors and the condensation are the base system's (every void supported), the
        // same for all voids of a study; the voids are removed by a low-rank correction.
        let voids = removed.len();
        // Each void's point and removed spring, for the interface response's correction.
        let removed_springs: Vec<(usize, f64, f64)> = removed_at.iter().zip(&removed).map(|(&i, r)| (i, r.stiffness, r.damping)).collect();
        let (mut newmark, base_condensation) = match kept {
            Some(kept) => {
                let factors = FactorSetup { ordering, precision: s.factor_precision, kept: Some(kept.factors), removed };
                let newmark = SparseNewmark::from_matrices(m, c, k, s.newmark, setup.dt, factors).map_err(soil_error)?;
                tracing::info!(seconds = clock.elapsed().as_secs_f64(), voids, "soil setup read from the cache");
                (newmark, kept.condensation.filter(|p| mode.is_on() && p.is_response() == (mode == InterfaceCondensation::Response)))
            }
            None => {
                let factors = FactorSetup { ordering, precision: s.factor_precision, kept: None, removed };
                let mut newmark = SparseNewmark::from_matrices(m, c, k, s.newmark, setup.dt, factors).map_err(soil_error)?;
                tracing::info!(seconds = clock.elapsed().as_secs_f64(), "soil factorised");
                let parts = match mode {
                    InterfaceCondensation::Full => Some(Condensation::base_parts(&mut newmark, &supports).map_err(soil_error)?),
                    InterfaceCondensation::Response => Some(CondensationParts::response(n, InterfaceResponse::base_response(&mut newmark, &supports).map_err(soil_error)?, &newmark)),
                    InterfaceCondensation::Off => None,
                };
                if let Some(dir) = &s.setup_cache {
                    // The study's passages all start from a static equilibrium: factorise it
                    // now, to keep it; f32 factors (a mesh too large for f64 ones) keep the
                    // step factor only, and each passage factorises the static stiffness after
                    // the step factor has given way to its dropped panels (both whole f32
                    // factors at once would not fit where f32 factors are needed).
                    if s.factor_precision == Precision::Double {
                        newmark.factorise_static().map_err(soil_error)?;
                    }
                    newmark.set_single_precision_steps(s.step_precision == Precision::Single);
                    if let Err(e) = setup_cache::store(dir, key, &newmark.kept_factor_refs(), parts.as_ref()) {
                        tracing::warn!("soil: could not keep the setup in {}: {e}", dir.display());
                    }
                    tracing::info!(seconds = clock.elapsed().as_secs_f64(), "soil setup kept");
                    (newmark, parts)
                } else {
                    (newmark, parts)
                }
            }
        };
        let (condensation, response) = match base_condensation {
            Some(parts) if parts.is_response() => {
                // The effective stiffness a removed spring takes from the step matrix: k + c1 c.
                let c1 = newmark.coefficients().c1;
                let voids: Vec<(usize, f64)> = removed_springs.iter().map(|&(i, k, c)| (i, k + c1 * c)).collect();
                (None, InterfaceResponse::of_base_response(parts, &supports, &voids).map_err(soil_error)?)
            }
            Some(parts) => match Condensation::of_system(parts, &mut newmark, &supports, s.interface_drop_tolerance).map_err(soil_error)? {
                Some((c, r)) => (Some(c), Some(r)),
                None => (None, None),
            },
            None => (None, None),
        };
        newmark.set_rayleigh_damping(s.rayleigh_alpha, s.rayleigh_beta, &c_rest).map_err(soil_error)?;
        newmark.set_single_precision_steps(s.step_precision == Precision::Single);
        let kept_entries = newmark.set_step_factor_drop_tolerance(s.factor_drop_tolerance);
        // Two whole f32 factors (a mesh too large for f64 ones, no dropped panels) are held one
        // at a time (`idle_factor_on_disk`).
        newmark.set_one_factor_resident(s.idle_factor_on_disk && s.factor_precision == Precision::Single && kept_entries.is_none());
        // An f32 step factor (a mesh too large for f64 factors) keeps only its dropped panels,
        // so that the static factor fits beside them.
        let released = newmark.release_whole_step_factor();
        tracing::info!(seconds = clock.elapsed().as_secs_f64(), factor = newmark.factor_nonzeros(), step_factor = kept_entries, released_gb = released as f64 / 1e9, "soil set up");
        // Surface displacement, then acceleration, under the track centre at each monitor.
        let on_mesh: Vec<(f64, [(usize, f64); 4])> = s.monitors.iter().filter_map(|&x| mesh.surface_weights(x, 0.0).map(|w| (x, w))).collect();
        let monitors: Vec<[(usize, f64); 4]> = on_mesh.iter().map(|(_, w)| *w).collect();
        let names: Vec<(String, String)> = on_mesh
            .iter()
            .map(|(x, _)| (format!("surface_w_x{x}"), "m".to_string()))
            .chain(on_mesh.iter().map(|(x, _)| (format!("surface_a_x{x}"), "m/s2".to_string())))
            .collect();
        let history = History::new(State::zeros(n), names, vec![0.0; 2 * monitors.len()]);
        let mesh_elements = mesh.elements.len();
        let mesh = Arc::new(mesh);
        let supports: Arc<[SupportCoupling]> = supports.into();
        let coefficients = *newmark.coefficients();
        let full = condensation.is_some();
        let interface_kept = condensation.as_ref().map(Condensation::kept_fraction);
        let core = Core {
            mesh: mesh.clone(),
            supports: supports.clone(),
            newmark,
            history,
            stress_operators,
            monitors,
            condensation,
            prepare_by_solve: !full && response.is_some(),
            rest_trial: None,
            trial_stress: vec![0.0; mesh_elements],
            load: vec![0.0; n],
            prepared_next: None,
        };
        Ok(Continuum {
            points: port.points.clone(),
            areas: port.areas.clone(),
            mesh,
            core: Worker::new(core, "soil-step"),
            interface_kept,
            dofs: n,
            coefficients,
            supports,
            mesh_points,
            outside_states: std::array::from_fn(|_| State::zeros(outside.len())),
            outside,
            speculative_steps: s.speculative_steps && full,
            condensation_note: match (full, response.is_some()) {
                (true, _) => "on",
                (false, true) => "on, the interface response alone (two solves per step)",
                (false, false) => "off",
            },
            response,
            speculation: None,
            accepted_g: None,
            accepted_before: None,
            full_trial_g: None,
            pending: None,
            unaccepted: false,
            stress: vec![0.0; mesh_elements],
            stress_due: false,
            trial_stress: vec![0.0; mesh_elements],
            support,
            y: vec![0.0; port.len],
            yv: vec![0.0; port.len],
        })
    }

    /// The fraction of `Z_E`'s entries the interface condensation keeps
    /// (`interface_drop_tolerance`), when it holds `Z_E`.
    pub fn interface_kept(&self) -> Option<f64> {
        self.interface_kept
    }

    pub fn dofs(&self) -> usize {
        self.dofs
    }

    /// The Newmark system (after the running step, if any).
    pub fn newmark_mut(&mut self) -> Result<&mut SparseNewmark, SolverError> {
        Ok(&mut self.core.get()?.newmark)
    }

    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The current state: displacement, velocity, acceleration per DOF (`3 node + axis`,
    /// z downward), measured from the self-weight equilibrium.
    pub fn current_state(&mut self) -> Result<&State, SolverError> {
        Ok(self.core.get()?.history.current())
    }

    /// Deviator stress per element of the last accepted state.
    pub fn accepted_stress(&mut self) -> Result<&[f64], SolverError> {
        self.take_stress()?;
        Ok(&self.stress)
    }

    /// The stresses a speculative commit's job posts.
    fn take_stress(&mut self) -> Result<(), SolverError> {
        if self.stress_due {
            self.stress = self.core.next_note()?.ok_or(SolverError::Worker { model: "soil", what: "posted no stresses for the step" })?;
            self.stress_due = false;
        }
        Ok(())
    }

    /// Before work that overwrites the core's trial state: the speculation is dropped (after
    /// its job is done, [`Worker::get`]).
    fn drop_speculation(&mut self) -> Result<(), SolverError> {
        self.take_stress()?;
        self.speculation = None;
        self.core.get().map(|_| ())
    }
}

fn vertical(w: &[(usize, f64); 4], u: &[f64]) -> f64 {
    w.iter().map(|(n, c)| c * u[3 * n + 2]).sum()
}

impl Solver for Continuum {
    fn info(&self) -> NodeInfo {
        let ne = self.mesh.elements.len();
        let (inputs, outputs) = ports(&self.mesh, &self.points, &self.areas, &self.support);
        NodeInfo {
            model: "continuum".into(),
            dofs: self.dofs(),
            inputs,
            outputs,
            initial_output: vec![0.0; self.interface_len() + ne],
            notes: vec![format!(
                "{} nodes, {} hexahedra, {} DOFs; {} support points on the mesh, {} beyond its ends on the outside ground; interface condensation {}{}, speculative steps {}",
                self.mesh.nodes.len(),
                ne,
                self.dofs(),
                self.supports.len(),
                self.outside.len(),
                self.condensation_note,
                self.interface_kept.map_or(String::new(), |k| format!(" ({:.1}% of Z_E kept)", 100.0 * k)),
                if self.speculative_steps { "on" } else { "off" }
            )],
        }
    }

    fn trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError> {
        let n = self.points.len();
        let (ut, vt) = input.split_at(n);
        self.unaccepted = true;
        let (mut y, mut yv) = (std::mem::take(&mut self.y), std::mem::take(&mut self.yv));
        let result = self.interface_trial(t, dt, ut, vt, &mut y, &mut yv);
        // Publish the surface displacement and velocity, or the Robin load (interfaces.rs).
        let interface_len = self.interface_len();
        for i in 0..n {
            let (first, second) = self.support.soil_output(self.areas[i], (y[i], yv[i]), (ut[i], vt[i]));
            output[i] = first;
            if interface_len == 2 * n {
                output[n + i] = second;
            }
        }
        (self.y, self.yv) = (y, yv);
        result?;
        self.take_stress()?;
        output[interface_len..].copy_from_slice(if self.pending.is_some() { &self.stress } else { &self.trial_stress });
        Ok(())
    }

    fn accept(&mut self) -> Result<(), SolverError> {
        let pending = self.pending.take();
        self.drop_speculation()?;
        let core = self.core.get()?;
        let accepted = match pending {
            Some(Pending { t, dt, g }) => {
                core.solve_full_from_rest(t, dt, &g)?;
                self.trial_stress.copy_from_slice(&core.trial_stress);
                Some((t, g))
            }
            None => self.full_trial_g.take(),
        };
        core.history.accept()?;
        if let Some(c) = core.condensation.as_mut() {
            c.invalidate();
        }
        if let Some(r) = self.response.as_mut() {
            r.prepared = None;
        }
        self.unaccepted = false;
        self.outside_states.swap(1, 2);
        std::mem::swap(&mut self.stress, &mut self.trial_stress);
        self.remember(accepted);
        Ok(())
    }

    fn commit(&mut self) -> Result<(), SolverError> {
        if self.unaccepted && self.pending.as_ref().zip(self.speculation.as_ref()).is_some_and(|(p, s)| s.matches(p.t, p.dt)) {
            return self.commit_speculated();
        }
        if self.unaccepted {
            self.accept()?;
        }
        self.drop_speculation()?;
        let core = self.core.get()?;
        core.history.commit()?;
        let prepared = core.prepare()?;
        let [committed, current, _] = &mut self.outside_states;
        committed.clone_from(current);
        if let Some(r) = self.response.as_mut() {
            r.prepared = prepared;
        }
        // Commit is not answered: the next step goes ahead while the partners work.
        self.speculate()
    }

    fn rollback(&mut self) {
        self.pending = None;
        self.unaccepted = false;
        self.speculation = None;
        if let Some(r) = self.response.as_mut() {
            r.prepared = None;
        }
        // A failed job reports at the next call that needs the core.
        if self.take_stress().is_ok() {
            if let Ok(core) = self.core.get() {
                core.rest_trial = None;
                core.history.rollback();
                if let Some(c) = core.condensation.as_mut() {
                    c.invalidate();
                }
            }
        }
        let [committed, current, _] = &mut self.outside_states;
        current.clone_from(committed);
    }

    fn checkpoint(&mut self) -> Result<Vec<u8>, SolverError> {
        let core = self.core.get()?;
        let both = (core.history.checkpoint()?, &self.outside_states[0]);
        bincode::serde::encode_to_vec(&both, bincode::config::standard()).map_err(|e| SolverError::Checkpoint { what: "soil", reason: e.to_string() })
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), SolverError> {
        let ((history, outside), _): ((Vec<u8>, State), usize) =
            bincode::serde::decode_from_slice(bytes, bincode::config::standard()).map_err(|e| SolverError::Checkpoint { what: "soil", reason: format!("cannot be read: {e}") })?;
        self.drop_speculation()?;
        self.core.get()?.history.restore(&history)?;
        self.outside_states[0] = outside;
        self.accepted_g = None;
        self.accepted_before = None;
        self.rollback();
        Ok(())
    }

    fn records(&mut self) -> tttz_protocol::Records {
        match self.core.get() {
            Ok(core) => core.history.records(),
            Err(e) => {
                tracing::error!("soil: {e}");
                tttz_protocol::Records::default()
            }
        }
    }
}

impl Continuum {
    /// Output values of the track-soil interface: 2 per point (displacement exchange) or 1
    /// (Robin load).
    fn interface_len(&self) -> usize {
        match self.support.track_soil_exchange {
            Exchange::Displacement => 2 * self.points.len(),
            Exchange::Robin => self.points.len(),
        }
    }

    /// The soil surface displacement `y` and velocity `yv` at every support point for the
    /// track side `(ut, vt)`: points beyond the mesh on the outside ground, the others from the
    /// condensed interface (the full state follows on commit) or a full solve.
    fn interface_trial(&mut self, t: f64, dt: f64, ut: &[f64], vt: &[f64], y: &mut [f64], yv: &mut [f64]) -> Result<(), SolverError> {
        let g: Vec<f64> = self.supports.iter().zip(&self.mesh_points).map(|(p, &i)| p.k * ut[i] + p.c * vt[i]).collect();
        let [_, current, trial] = &mut self.outside_states;
        for (j, (i, point)) in self.outside.iter().enumerate() {
            let (u, v, a) = point.step(dt, ut[*i], vt[*i], (current.u[j], current.v[j]));
            (trial.u[j], trial.v[j], trial.a[j]) = (u, v, a);
            (y[*i], yv[*i]) = (u, v);
        }
        if let (Some(response), true) = (self.response.as_mut(), dt != 0.0) {
            if response.prepared.is_none() {
                // After a rollback or restore: the current state is here, not speculated on.
                response.prepared = self.core.get()?.prepare()?;
            }
            let (mut ym, mut yvm) = (vec![0.0; g.len()], vec![0.0; g.len()]);
            response.interface(&self.coefficients, &g, &mut ym, &mut yvm);
            for (j, &i) in self.mesh_points.iter().enumerate() {
                (y[i], yv[i]) = (ym[j], yvm[j]);
            }
            self.pending = Some(Pending { t, dt, g });
            return Ok(());
        }
        self.pending = None;
        self.drop_speculation()?;
        let core = self.core.get()?;
        let clock = std::time::Instant::now();
        core.solve_full(t, dt, &g)?;
        if dt == 0.0 {
            let (solves, passes) = core.newmark.static_solves();
            tracing::debug!(seconds = clock.elapsed().as_secs_f64(), solves, passes, "soil static trial");
        }
        self.trial_stress.copy_from_slice(&core.trial_stress);
        let s = core.history.trial();
        for (p, &i) in self.supports.iter().zip(&self.mesh_points) {
            y[i] = vertical(&p.weights, &s.u);
            yv[i] = vertical(&p.weights, &s.v);
        }
        self.full_trial_g = Some((t, g));
        Ok(())
    }

    /// Keep the forces of an accepted step for the next prediction.
    fn remember(&mut self, accepted: Option<(f64, Vec<f64>)>) {
        let Some((t, g)) = accepted else { return };
        let dt = self.coefficients.dt;
        self.accepted_before = self.accepted_g.take().filter(|(tb, _)| (t - tb - dt).abs() <= 1e-9 * dt);
        self.accepted_g = Some((t, g));
    }

    /// The step after the last accepted one, from its forces extrapolated (if speculating).
    fn next_speculation(&self) -> Option<Speculation> {
        let (t, g) = self.accepted_g.as_ref().filter(|_| self.speculative_steps)?;
        Some(Speculation::after(*t, self.coefficients.dt, g, self.accepted_before.as_ref().map(|(_, b)| &b[..])))
    }

    /// Start the step after the current state on the worker, from extrapolated forces.
    fn speculate(&mut self) -> Result<(), SolverError> {
        let Some(next) = self.next_speculation() else { return Ok(()) };
        self.core.lend(next.job())?;
        self.speculation = Some(next);
        Ok(())
    }

    /// Commit the window's trial through the speculation of its step (module
    /// [`speculation`]): the next step's interface by `G Δg` here, the state's correction,
    /// stresses and the next speculation on the worker.
    fn commit_speculated(&mut self) -> Result<(), SolverError> {
        let (Some(p), Some(sp)) = (self.pending.take(), self.speculation.take()) else { unreachable!("checked by commit") };
        self.take_stress()?;
        let predicted = self.core.get()?.prepared_next.take().ok_or(SolverError::Worker { model: "soil", what: "left no interface for the speculative step" })?;
        let dg: Vec<f64> = p.g.iter().zip(&sp.g).map(|(a, b)| a - b).collect();
        let response = self.response.as_mut().expect("speculation needs the condensation");
        response.prepared = Some(response.corrected(predicted, &dg));
        self.unaccepted = false;
        self.outside_states.swap(1, 2);
        let [committed, current, _] = &mut self.outside_states;
        committed.clone_from(current);
        self.remember(Some((p.t, p.g)));
        let next = self.next_speculation().expect("speculating, and a step just accepted");
        self.core.lend(Speculation::commit_job(dg, p.t, &next))?;
        self.stress_due = true;
        self.speculation = Some(next);
        Ok(())
    }
}

#[cfg(test)]
mod tests;
