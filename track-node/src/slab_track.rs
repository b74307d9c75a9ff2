//! The track solver: rails, fasteners, slabs, filling layer and baseplates (or rails alone)
//! under moving wheel loads, on the soil's surface.
//!
//! Wheel loads enter through the rail's Hermite shape functions at each wheel's position, and
//! the rail deflection under a wheel is read back with the same functions (the paper's
//! `N_r` in the wheel-rail coupling). The soil enters through the springs the track holds at
//! each support point (`tttz_node::interfaces::Exchange`): with the displacement exchange the
//! support springs, loaded by `k A u_soil + c A v_soil`; with the Robin exchange the Robin
//! springs, loaded by the soil's Robin load `g`. A trial with `dt = 0` is the static
//! equilibrium under the given input.
//!
//! Displacements are measured from the equilibrium under the track's own weight: the model is
//! linear, so self-weight only shifts the reference.

use tttz_node::history::History;
use tttz_node::{Solver, SolverError};
use tttz_numerics::sparse::{SparseNewmark, State};
use tttz_protocol::ports::*;
use tttz_protocol::{CheckReport, NodeInfo, PortSpec, Setup, StudyReply, StudyRequest};

use crate::assembly::{assemble, SupportPoint};
use crate::lateral_rails::LateralRails;
use crate::receptance::{LateralReceptance, Receptance};
use crate::rest_on_settlement::RestingTrack;
use crate::mesh::TrackMesh;
use crate::section::SlabTrackSection;
use tttz_node::interfaces::{Exchange, SupportInterface};

/// A recorded quantity: a deflection `Σ w u` (or its velocity / acceleration).
struct Monitor {
    name: String,
    unit: &'static str,
    kind: Kind,
    weights: Vec<(usize, f64)>,
}

#[derive(Clone, Copy)]
enum Kind {
    Displacement,
    Acceleration,
}

pub struct SlabTrack {
    model: String,
    mesh: TrackMesh,
    newmark: SparseNewmark,
    supports: Vec<SupportPoint>,
    support: SupportInterface,
    n_wheels: usize,
    history: History<State>,
    /// The inertia and damping load of the current state (`SparseNewmark::add_history_load`),
    /// shared by the repeated trials of one step (the contact iterations); invalid whenever the
    /// current state changes.
    history_load: Vec<f64>,
    history_load_valid: bool,
    load: Vec<f64>,
    monitors: Vec<Monitor>,
    resting: RestingTrack,
    /// The rails' lateral bending and torsion, with a spatial train (the vehicle publishes
    /// lateral wheel loads); its own state history (no records).
    lateral: Option<Lateral>,
    /// With `track.receptance`: the rails' receptance, the last trial of the current step that
    /// was solved, and the inputs of a later trial answered from it (solved when accepted).
    receptance: Option<Receptance>,
    solved: Option<SolvedTrial>,
    unsolved: Option<(f64, f64, Vec<f64>)>,
    /// Trials answered by the receptance, and steps whose accepted trial was solved again.
    receptance_trials: usize,
    resolved_steps: usize,
}

/// A trial of the current step that was solved: its step, input and output, and the rails'
/// interpolation `(dof, weight)` at each wheel (the answered trials have the same positions).
struct SolvedTrial {
    dt: f64,
    input: Vec<f64>,
    output: Vec<f64>,
    wheels: Vec<Vec<(usize, f64)>>,
}

/// The lateral rails and their state.
struct Lateral {
    rails: LateralRails,
    history: History<State>,
    load: Vec<f64>,
    /// The current state's inertia and damping load, valid with the vertical one's.
    history_load: Vec<f64>,
    /// With `track.receptance`: the lateral rails' receptance, the step's last solved lateral
    /// trial, and the load change of a later trial answered from it (added to the state when
    /// accepted).
    receptance: Option<LateralReceptance>,
    solved: Option<SolvedLateral>,
    unsolved: Option<Vec<(usize, f64)>>,
    /// Lateral trials answered by the receptance.
    answered: usize,
}

/// A lateral trial of the current step that was solved: its step, the wheels' positions and
/// lateral loads (forces, then roll moments), and its outputs.
struct SolvedLateral {
    dt: f64,
    positions: Vec<f64>,
    loads: Vec<f64>,
    output: Vec<f64>,
}

impl Lateral {
    /// Forget the step's solved trial (the current state changed) and what was answered from it.
    fn forget(&mut self) {
        self.solved = None;
        self.unsolved = None;
    }

    /// Put the load change of the trial the receptance answered into the trial state.
    fn settle_unsolved(&mut self) {
        if let (Some(load), Some(r)) = (self.unsolved.take(), self.receptance.as_mut()) {
            r.add_to_state(&mut self.rails.newmark, &load, self.history.trial_mut());
        }
    }
}

/// Length of the output vector.
fn outputs_len(nw: usize, ns: usize, lateral: bool) -> usize {
    2 * nw + 2 * ns + if lateral { 2 * nw } else { 0 }
}

fn dot(w: &[(usize, f64)], u: &[f64]) -> f64 {
    w.iter().map(|(i, c)| c * u[*i]).sum()
}

/// Entries a receptance column keeps at most, for the memory estimate: on the default track
/// (0.2 ms steps) its first 0.12 s kept 277,526 entries in 860 columns, 323 a column (the
/// response to a unit load dies out within a few metres, `crate::receptance::DROP`).
const RECEPTANCE_ENTRIES: usize = 1000;

/// Entries a lateral receptance column keeps at most, for the memory estimate: on the default
/// track its first 0.15 s kept 143,134 entries in 1,482 columns, 97 a column.
const LATERAL_RECEPTANCE_ENTRIES: usize = 300;

/// The checked plan of a track: what `Check` and `Setup` both build and refuse.
struct Plan {
    section: SlabTrackSection,
    support: SupportInterface,
    mesh: TrackMesh,
    assembled: crate::assembly::Assembled,
    n_wheels: usize,
    /// The vehicle publishes lateral wheel loads: the rails bend laterally and twist.
    lateral: bool,
}

impl Plan {
    fn new(setup: &Setup, rails_only: bool) -> Result<Self, SolverError> {
        let section = SlabTrackSection::parse(&setup.section)?;
        let support = SupportInterface::parse(&setup.interfaces)?;
        let mesh = if rails_only { TrackMesh::rails_only(&section) } else { TrackMesh::new(&section) };
        let assembled = assemble(&section, &support, &mesh);
        if let Some(&v) = section.support.voids.iter().find(|&&v| v >= assembled.supports.len()) {
            return Err(SolverError::config("track.support.voids", format!("support point {v} does not exist (the track has {})", assembled.supports.len())));
        }
        // Every wheel on the rails from the start of the run to its end (the vehicle's ports
        // carry the contact points then: PROTOCOL.md, "Ports").
        let (x0, x1) = (section.x_start, section.x_end());
        for (port, when) in [(WHEEL_RAIL_FORCE, "at the start of the run"), (WHEEL_POSITION, "at the end of the run")] {
            let points = setup.upstream.iter().find(|p| p.name == port).map_or(&[][..], |p| &p.points[..]);
            if let Some(p) = points.iter().find(|p| !(p[0] >= x0 - 1e-9 && p[0] <= x1 + 1e-9)) {
                return Err(SolverError::config(
                    "track.length",
                    format!("a wheel is at x = {:.2} m {when}, off the track (x_start = {x0} m to {x1} m): lengthen the track, or move the train (vehicle.first_wheelset_x, vehicle.speed, run.duration)", p[0]),
                ));
            }
        }
        let n_wheels = setup.upstream.iter().find(|p| p.name == WHEEL_RAIL_FORCE).map_or(0, |p| p.len);
        let lateral = setup.upstream.iter().any(|p| p.name == WHEEL_RAIL_LATERAL_FORCE);
        Ok(Plan { section, support, mesh, assembled, n_wheels, lateral })
    }

    /// Memory of the node, bytes: 11 kB a DOF (the triplets of M, C and K, their banded factors,
    /// the resting track's copy of K) and 18 MB besides (measured: 52 and 105 MB peak resident
    /// for the 2,244- and 7,220-DOF tracks of the `quick` and `default` scenarios), the records
    /// of every step.
    /// With `receptance`, its columns: one per rail DOF, each at most [`RECEPTANCE_ENTRIES`]
    /// entries of 12 bytes, and with a spatial train one per lateral DOF, each at most
    /// [`LATERAL_RECEPTANCE_ENTRIES`] of 8.
    fn memory_bytes(&self, setup: &Setup) -> u64 {
        let n = self.mesh.dofs as f64;
        let steps = if setup.dt > 0.0 { setup.duration / setup.dt + 1.0 } else { 1.0 };
        let rail_dofs: usize = self.mesh.rails.iter().map(|r| r.xs.len() * r.dofs_per_node).sum();
        let receptance = if self.section.receptance && setup.dt > 0.0 { 12 * rail_dofs * (rail_dofs + self.assembled.supports.len()).min(RECEPTANCE_ENTRIES) } else { 0 };
        // The lateral rails' columns, whole runs of f64.
        let lateral_dofs = if self.lateral { LateralRails::dofs_of(&self.mesh) } else { 0 };
        let receptance = receptance + if self.section.receptance && setup.dt > 0.0 { 8 * lateral_dofs * lateral_dofs.min(LATERAL_RECEPTANCE_ENTRIES) } else { 0 };
        (11.0e3 * n + 18.0e6 + 8.0 * steps * (4 * self.section.monitors.len() + 1) as f64) as u64 + receptance as u64 + tttz_node::section::PROCESS_BYTES
    }
}

/// `Check` of `model = "slab_track"` (or `"rail_beam"`, `rails_only`).
pub fn check(setup: &Setup, rails_only: bool) -> Result<CheckReport, SolverError> {
    let plan = Plan::new(setup, rails_only)?;
    let memory_bytes = plan.memory_bytes(setup);
    let (inputs, outputs) = ports(&plan.assembled.supports, &plan.support, plan.n_wheels, plan.lateral);
    // The lateral rails too when the vehicle publishes lateral wheel loads (the spatial car).
    let lateral_dofs = if plan.lateral { LateralRails::dofs_of(&plan.mesh) } else { 0 };
    Ok(CheckReport {
        model: setup.model.clone(),
        dofs: plan.mesh.dofs + lateral_dofs,
        memory_bytes,
        setup_seconds: None,
        inputs,
        outputs,
        notes: vec![describe(&plan.mesh, plan.assembled.supports.len(), lateral_dofs)],
        interface_keys: Some(SupportInterface::keys()),
    })
}

fn describe(mesh: &TrackMesh, supports: usize, lateral_dofs: usize) -> String {
    let dofs = if lateral_dofs > 0 { format!("{} vertical + {lateral_dofs} lateral and torsional DOFs", mesh.dofs) } else { format!("{} DOFs", mesh.dofs) };
    format!("{dofs}, {} slabs, {} baseplate units, {} fasteners per rail, {} support points", mesh.slabs.len(), mesh.baseplates.len(), mesh.fasteners.len(), supports)
}

/// The track's ports: wheels in, rails out (laterally too, with `lateral`); the support points
/// (with their geometry) both ways.
fn ports(supports: &[SupportPoint], support: &SupportInterface, nw: usize, lateral: bool) -> (Vec<PortSpec>, Vec<PortSpec>) {
    let ns = supports.len();
    let with_points = |name: &str| PortSpec {
        name: name.into(),
        len: ns,
        points: supports.iter().map(|p| [p.x, p.y, 0.0]).collect(),
        areas: supports.iter().map(|p| p.area).collect(),
        cells: None,
        support_areas: supports.iter().map(|p| p.support_area).collect(),
    };
    let wheels = |names: &[&str]| names.iter().map(|n| PortSpec::new(*n, nw)).collect::<Vec<_>>();
    let mut inputs = wheels(&[WHEEL_RAIL_FORCE, WHEEL_POSITION]);
    let mut outputs = wheels(&[RAIL_DISPLACEMENT, RAIL_VELOCITY]);
    if lateral {
        inputs.extend(wheels(&[WHEEL_RAIL_LATERAL_FORCE, WHEEL_RAIL_ROLL_MOMENT]));
        outputs.extend(wheels(&[RAIL_LATERAL_DISPLACEMENT, RAIL_LATERAL_VELOCITY]));
    }
    inputs.extend(match support.track_soil_exchange {
        Exchange::Displacement => vec![with_points(SOIL_INTERFACE_DISPLACEMENT), with_points(SOIL_INTERFACE_VELOCITY)],
        Exchange::Robin => vec![with_points(SOIL_INTERFACE_LOAD)],
    });
    outputs.extend([with_points(TRACK_INTERFACE_DISPLACEMENT), with_points(TRACK_INTERFACE_VELOCITY)]);
    (inputs, outputs)
}

impl SlabTrack {
    pub fn new(setup: &Setup, rails_only: bool) -> Result<Self, SolverError> {
        let Plan { section, support, mesh, assembled: a, n_wheels, lateral } = Plan::new(setup, rails_only)?;
        let lateral = if lateral {
            let rails = LateralRails::new(&section, &mesh, setup.dt)?;
            let n = rails.dofs;
            let receptance = (section.receptance && setup.dt > 0.0).then(|| LateralReceptance::new(&rails.newmark));
            Some(Lateral { history: History::new(rails.zeros(), vec![], vec![]), rails, load: vec![0.0; n], history_load: vec![0.0; n], receptance, solved: None, unsolved: None, answered: 0 })
        } else {
            None
        };
        let resting = RestingTrack::new(&mesh, &a.m, &a.k_members, &a.supports, support.support_stiffness_per_area, section.gravity)?;
        let newmark = SparseNewmark::with_ordering(&a.m, &a.c, &a.k, section.newmark, setup.dt, Some(mesh.along_track_order()))
            .map_err(|source| SolverError::Numerics { model: "track", source })?;
        let mut monitors = Vec::new();
        for &x in &section.monitors {
            if let Some(w) = mesh.rails[0].interpolation(x, 0.0) {
                monitors.push(Monitor { name: format!("rail_left_w_x{x}"), unit: "m", kind: Kind::Displacement, weights: w });
            }
            if let Some(w) = mesh.slab_at(x).and_then(|b| b.interpolation(x, 0.0)) {
                monitors.push(Monitor { name: format!("slab_w_x{x}"), unit: "m", kind: Kind::Displacement, weights: w.clone() });
                monitors.push(Monitor { name: format!("slab_a_x{x}"), unit: "m/s2", kind: Kind::Acceleration, weights: w });
            }
            if let Some(w) = mesh.baseplate_at(x).and_then(|b| b.interpolation(x, 0.0)) {
                monitors.push(Monitor { name: format!("baseplate_w_x{x}"), unit: "m", kind: Kind::Displacement, weights: w });
            }
        }
        let n = mesh.dofs;
        let names = monitors.iter().map(|m| (m.name.clone(), m.unit.to_string())).collect();
        let history = History::new(State::zeros(n), names, vec![0.0; monitors.len()]);
        let receptance = (section.receptance && setup.dt > 0.0).then(|| Receptance::new(&mesh.rails, a.supports.len(), &newmark));
        Ok(SlabTrack {
            model: setup.model.clone(),
            supports: a.supports,
            support,
            mesh,
            newmark,
            n_wheels,
            history,
            history_load: vec![0.0; n],
            history_load_valid: false,
            load: vec![0.0; n],
            monitors,
            resting,
            lateral,
            receptance,
            solved: None,
            unsolved: None,
            receptance_trials: 0,
            resolved_steps: 0,
        })
    }

    fn sample(&self, s: &State) -> Vec<f64> {
        self.monitors
            .iter()
            .map(|m| match m.kind {
                Kind::Displacement => dot(&m.weights, &s.u),
                Kind::Acceleration => dot(&m.weights, &s.a),
            })
            .collect()
    }

    /// Total vertical force the supports carry for a state and a soil input at rest (soil
    /// displacement, or Robin load), N.
    pub fn support_reaction(&self, s: &State, soil: &[f64]) -> f64 {
        let (k, _) = self.support.track_side();
        self.supports
            .iter()
            .zip(soil)
            .map(|(p, &q)| {
                let held = k * p.area * dot(&p.weights, &s.u);
                match self.support.track_soil_exchange {
                    Exchange::Displacement => held - k * p.area * q,
                    Exchange::Robin => held - q,
                }
            })
            .sum()
    }

    pub fn resting(&self) -> &RestingTrack {
        &self.resting
    }

    /// The time integrator (its factor, for the step bench).
    pub fn newmark(&self) -> &SparseNewmark {
        &self.newmark
    }

    /// Vertical DOFs and support points.
    pub fn size(&self) -> (usize, usize) {
        (self.mesh.dofs, self.supports.len())
    }

    pub fn trial_state(&self) -> &State {
        self.history.trial()
    }

    /// The vertical part of a solved trial: wheel and soil loads, the Newmark step (or the
    /// static equilibrium at `dt = 0`), the rail and support outputs and the records.
    fn vertical_trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError> {
        let (nw, ns) = (self.n_wheels, self.supports.len());
        let (forces, rest) = input.split_at(nw);
        let (positions, rest) = rest.split_at(nw);
        let soil_in = &rest[if self.lateral.is_some() { 2 * nw } else { 0 }..];
        self.load.iter_mut().for_each(|f| *f = 0.0);
        // A wheel off the rails can only be a wrong input (the check keeps every wheel on them
        // for the whole run): its load would be dropped and its rail read as undeflected,
        // which a wheel-rail contact answers with an absurd force. Raised if accepted.
        let mut off_rails = None;
        for (i, (&f, &x)) in forces.iter().zip(positions).enumerate() {
            match self.mesh.rails[i % 2].interpolation(x, 0.0) {
                Some(w) => {
                    for (dof, c) in w {
                        self.load[dof] += f * c;
                    }
                }
                None => {
                    off_rails.get_or_insert((i, x, f));
                }
            }
        }
        let (k, c) = self.support.track_side();
        let robin = self.support.track_soil_exchange == Exchange::Robin;
        for (j, p) in self.supports.iter().enumerate() {
            let f = if robin { soil_in[j] } else { p.area * (k * soil_in[j] + c * soil_in[ns + j]) };
            for &(dof, w) in &p.weights {
                self.load[dof] += f * w;
            }
        }
        let (current, trial) = self.history.current_and_trial();
        if dt != 0.0 && !self.history_load_valid {
            self.history_load.iter_mut().for_each(|v| *v = 0.0);
            self.newmark.add_history_load(current, &mut self.history_load);
            self.history_load_valid = true;
        }
        self.newmark
            .advance_with_history(dt, current, Some(&self.history_load), &self.load, trial)
            .map_err(|source| SolverError::Numerics { model: "track", source })?;
        let s = self.history.trial();
        let (rail_u, rest) = output.split_at_mut(nw);
        let (rail_v, rest) = rest.split_at_mut(nw);
        let rest = &mut rest[if self.lateral.is_some() { 2 * nw } else { 0 }..];
        let (track_u, track_v) = rest.split_at_mut(ns);
        for (i, &x) in positions.iter().enumerate() {
            let w = self.mesh.rails[i % 2].interpolation(x, 0.0);
            rail_u[i] = w.as_ref().map_or(0.0, |w| dot(w, &s.u));
            rail_v[i] = w.as_ref().map_or(0.0, |w| dot(w, &s.v));
        }
        for (j, p) in self.supports.iter().enumerate() {
            track_u[j] = dot(&p.weights, &s.u);
            track_v[j] = dot(&p.weights, &s.v);
        }
        let sample = self.sample(self.history.trial());
        self.history.set_trial(t, sample);
        if let Some((i, x, f)) = off_rails {
            let rail = &self.mesh.rails[i % 2];
            self.history.set_trial_fault(SolverError::Upstream {
                port: WHEEL_POSITION.into(),
                reason: format!("wheel {i} at x = {x:.3} m (t = {t:.6} s, {f:.0} N) is off the rails, which run from {} to {} m", rail.x_min(), rail.x_max()),
            });
        }
        Ok(())
    }

    /// The lateral rails' trial under the wheels' lateral forces and roll moments (nothing
    /// without a spatial train); `fresh_history`: the step's first trial from this state. With
    /// the receptance, a trial at the positions of the step's last solved one is answered
    /// from it ([`LateralReceptance`]).
    fn lateral_trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64], fresh_history: bool) -> Result<(), SolverError> {
        let nw = self.n_wheels;
        let Some(l) = &mut self.lateral else { return Ok(()) };
        let positions = &input[nw..2 * nw];
        let lateral_in = &input[2 * nw..4 * nw];
        let lateral_out = &mut output[2 * nw..4 * nw];
        if let (Some(r), Some(solved)) = (&mut l.receptance, &l.solved) {
            if !fresh_history && solved.dt == dt && solved.positions == positions {
                let mut load = Vec::new();
                for (i, &x) in positions.iter().enumerate() {
                    let (lateral, moment) = (lateral_in[i] - solved.loads[i], lateral_in[nw + i] - solved.loads[nw + i]);
                    if lateral != 0.0 || moment != 0.0 {
                        load.extend(l.rails.wheel_load(i % 2, x, lateral, moment));
                    }
                }
                let vpd = r.velocity_per_displacement();
                for (i, &x) in positions.iter().enumerate() {
                    let head = l.rails.head_weights(i % 2, x);
                    let du = r.displacement_change(&mut l.rails.newmark, &load, &head);
                    lateral_out[i] = solved.output[i] + du;
                    lateral_out[nw + i] = solved.output[nw + i] + vpd * du;
                }
                l.unsolved = Some(load);
                l.answered += 1;
                return Ok(());
            }
        }
        l.load.iter_mut().for_each(|f| *f = 0.0);
        for (i, &x) in positions.iter().enumerate() {
            l.rails.add_wheel_load(i % 2, x, lateral_in[i], lateral_in[nw + i], &mut l.load);
        }
        let (current, trial) = l.history.current_and_trial();
        if fresh_history {
            l.history_load.iter_mut().for_each(|v| *v = 0.0);
            l.rails.add_history_load(current, &mut l.history_load);
        }
        l.rails.advance(dt, current, Some(&l.history_load), &l.load, trial)?;
        l.history.set_trial(t, vec![]);
        let s = l.history.trial();
        for (i, &x) in positions.iter().enumerate() {
            lateral_out[i] = l.rails.head(i % 2, x, &s.u);
            lateral_out[nw + i] = l.rails.head(i % 2, x, &s.v);
        }
        l.unsolved = None;
        l.solved = (l.receptance.is_some() && dt != 0.0).then(|| SolvedLateral { dt, positions: positions.to_vec(), loads: lateral_in.to_vec(), output: lateral_out.to_vec() });
        Ok(())
    }

    /// Whether a trial's vertical part may be answered by the receptance: the step's last
    /// solved trial had the same step, wheel positions and soil input, from the same current
    /// state (so only the wheel-rail forces differ; the lateral loads load only the lateral
    /// rails, which take their own trial).
    fn answers_by_receptance(&self, dt: f64, input: &[f64]) -> bool {
        let (Some(_), Some(solved)) = (&self.receptance, &self.solved) else { return false };
        let nw = self.n_wheels;
        let soil = 2 * nw + if self.lateral.is_some() { 2 * nw } else { 0 };
        dt != 0.0 && self.history_load_valid && solved.dt == dt && solved.input[nw..2 * nw] == input[nw..2 * nw] && solved.input[soil..] == input[soil..]
    }

    /// A trial answered by the receptance from the step's last solved one: its vertical outputs
    /// plus the change the new wheel-rail forces make. The lateral rails, which the forces'
    /// lateral parts load, take their own trial. The state is solved when the trial is
    /// accepted ([`SlabTrack::solve_unsolved`]).
    fn receptance_trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError> {
        let (nw, ns) = (self.n_wheels, self.supports.len());
        let solved = self.solved.take().expect("checked by answers_by_receptance");
        output.copy_from_slice(&solved.output);
        let forces = &input[..nw];
        let (rail_u, rest) = output.split_at_mut(nw);
        let (rail_v, rest) = rest.split_at_mut(nw);
        let rest = &mut rest[if self.lateral.is_some() { 2 * nw } else { 0 }..];
        let (track_u, track_v) = rest.split_at_mut(ns);
        let receptance = self.receptance.as_mut().expect("checked by answers_by_receptance");
        receptance.add_change(&solved.wheels, &solved.input[..nw], forces, &mut self.newmark, &self.supports, rail_u, rail_v, track_u, track_v);
        self.solved = Some(solved);
        self.lateral_trial(t, dt, input, output, false)?;
        self.unsolved = Some((t, dt, input.to_vec()));
        self.receptance_trials += 1;
        Ok(())
    }

    /// Solve the vertical state of a trial the receptance answered, before it is accepted.
    fn solve_unsolved(&mut self) -> Result<(), SolverError> {
        let Some((t, dt, input)) = self.unsolved.take() else { return Ok(()) };
        let mut output = vec![0.0; self.solved.as_ref().map_or(0, |s| s.output.len())];
        self.vertical_trial(t, dt, &input, &mut output)?;
        self.resolved_steps += 1;
        Ok(())
    }

    /// Trials answered by the receptance and steps solved again when accepted (for the
    /// node's notes and the tests), and the receptance's columns solved and entries kept.
    pub fn receptance_counts(&self) -> (usize, usize, usize, usize) {
        let (columns, entries) = self.receptance.as_ref().map_or((0, 0), |r| (r.solved(), r.entries()));
        (self.receptance_trials, self.resolved_steps, columns, entries)
    }
}

impl Solver for SlabTrack {
    fn info(&self) -> NodeInfo {
        let (nw, ns) = (self.n_wheels, self.supports.len());
        let (inputs, outputs) = ports(&self.supports, &self.support, nw, self.lateral.is_some());
        let lateral_dofs = self.lateral.as_ref().map_or(0, |l| l.rails.dofs);
        NodeInfo {
            model: self.model.clone(),
            dofs: self.mesh.dofs + lateral_dofs,
            inputs,
            outputs,
            initial_output: vec![0.0; outputs_len(nw, ns, self.lateral.is_some())],
            notes: vec![describe(&self.mesh, ns, lateral_dofs)],
        }
    }

    fn trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError> {
        if self.answers_by_receptance(dt, input) {
            return self.receptance_trial(t, dt, input, output);
        }
        let fresh_history = dt != 0.0 && !self.history_load_valid;
        self.vertical_trial(t, dt, input, output)?;
        self.lateral_trial(t, dt, input, output, fresh_history)?;
        self.unsolved = None;
        let nw = self.n_wheels;
        self.solved = (self.receptance.is_some() && dt != 0.0).then(|| {
            let wheels = input[nw..2 * nw].iter().enumerate().map(|(i, &x)| self.mesh.rails[i % 2].interpolation(x, 0.0).unwrap_or_default()).collect();
            SolvedTrial { dt, input: input.to_vec(), output: output.to_vec(), wheels }
        });
        Ok(())
    }

    fn accept(&mut self) -> Result<(), SolverError> {
        self.solve_unsolved()?;
        self.history_load_valid = false;
        self.solved = None;
        if let Some(l) = &mut self.lateral {
            l.settle_unsolved();
            l.forget();
            l.history.accept()?;
        }
        self.history.accept()
    }
    fn commit(&mut self) -> Result<(), SolverError> {
        self.solve_unsolved()?;
        self.history_load_valid = false;
        self.solved = None;
        if let Some(l) = &mut self.lateral {
            l.settle_unsolved();
            l.forget();
            l.history.commit()?;
        }
        self.history.commit()
    }
    fn rollback(&mut self) {
        self.history_load_valid = false;
        self.solved = None;
        self.unsolved = None;
        if let Some(l) = &mut self.lateral {
            l.forget();
            l.history.rollback();
        }
        self.history.rollback()
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SolverError> {
        let lateral = self.lateral.as_ref().map(|l| l.history.checkpoint()).transpose()?;
        bincode::serde::encode_to_vec((self.history.checkpoint()?, lateral), bincode::config::standard()).map_err(|e| SolverError::Checkpoint { what: "track", reason: e.to_string() })
    }
    fn restore(&mut self, bytes: &[u8]) -> Result<(), SolverError> {
        self.history_load_valid = false;
        self.solved = None;
        self.unsolved = None;
        let ((vertical, lateral), _): ((Vec<u8>, Option<Vec<u8>>), usize) =
            bincode::serde::decode_from_slice(bytes, bincode::config::standard()).map_err(|e| SolverError::Checkpoint { what: "track", reason: format!("cannot be read: {e}") })?;
        match (&mut self.lateral, lateral) {
            (Some(l), Some(bytes)) => {
                l.forget();
                l.history.restore(&bytes)?
            }
            (None, None) => {}
            _ => return Err(SolverError::Checkpoint { what: "track", reason: "the checkpoint's lateral rails do not match the track's".into() }),
        }
        self.history.restore(&vertical)
    }
    fn records(&mut self) -> tttz_protocol::Records {
        if let Some(r) = &self.receptance {
            let (lateral_answered, lateral_columns, lateral_entries) = self.lateral.as_ref().map_or((0, 0, 0), |l| (l.answered, l.receptance.as_ref().map_or(0, |r| r.solved()), l.receptance.as_ref().map_or(0, |r| r.entries())));
            tracing::info!(answered = self.receptance_trials, solved_again = self.resolved_steps, columns = r.solved(), entries = r.entries(), lateral_answered, lateral_columns, lateral_entries, "track trials answered by the rails' receptance");
        }
        self.history.records()
    }
    fn study(&mut self, request: StudyRequest) -> Result<StudyReply, SolverError> {
        match request {
            StudyRequest::RestOn { columns, settlement } => self.resting.rest_on_surface(&columns, &settlement).map(StudyReply::Rested),
            other @ (StudyRequest::Settle(_) | StudyRequest::Resettle) => Err(SolverError::NoStudyStep { model: self.model.clone(), step: other.name() }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tttz_protocol::PortSpec;

    fn setup(section: &str, interfaces: &str, wheels: usize) -> Setup {
        Setup {
            dt: 1e-4,
            dt_r: 1e-4,
            n_tm: 1,
            duration: 1.0,
            model: "slab_track".into(),
            section: section.into(),
            interfaces: interfaces.into(),
            upstream: vec![PortSpec::new(WHEEL_RAIL_FORCE, wheels)],
        }
    }

    /// The static equilibrium (a trial with dt = 0) under wheel loads `forces` at `xs` (one per
    /// wheel, left and right alternating), the soil at rest; the track's output vector.
    fn static_trial(track: &mut SlabTrack, forces: &[f64], xs: &[f64]) -> Vec<f64> {
        let ns = track.supports.len();
        let mut input: Vec<f64> = forces.iter().chain(xs).copied().collect();
        input.extend(vec![0.0; 2 * ns]);
        let mut out = vec![0.0; 2 * forces.len() + 2 * ns];
        track.trial(0.0, 0.0, &input, &mut out).unwrap();
        out
    }

    /// A void stands for no contact area, and for its tributary area among the support areas
    /// (protocol version 3), which equal the areas of the track without voids.
    #[test]
    fn voids_keep_their_support_area() {
        let interfaces = "track_soil_exchange = \"displacement\"\n";
        let port = |section: &str| {
            let track = SlabTrack::new(&setup(section, interfaces, 2), false).unwrap();
            track.info().outputs.into_iter().find(|p| p.name == TRACK_INTERFACE_DISPLACEMENT).unwrap()
        };
        let whole = port("");
        let voided = port("[support]\nvoids = [3, 40]\n");
        assert_eq!(whole.support_areas, whole.areas);
        assert_eq!(voided.support_areas, whole.areas);
        for (i, (&a, &b)) in voided.areas.iter().zip(&whole.areas).enumerate() {
            assert_eq!(a, if i == 3 || i == 40 { 0.0 } else { b }, "point {i}");
        }
        assert!(whole.areas[3] > 0.0 && whole.areas[40] > 0.0);
    }

    /// Hetenyi (1946): a point load P on an infinite beam on a Winkler foundation of modulus k
    /// deflects `w_max = P beta / (2k)`, `beta = (k / 4EI)^(1/4)`.
    #[test]
    fn static_rail_on_winkler_foundation_matches_hetenyi() {
        let k: f64 = 6.0e7 / 0.63; // fasteners smeared per length, N/m²
        let interfaces = format!("support_stiffness_per_area = {k}\ntrack_soil_exchange = \"displacement\"\n");
        let mut track = SlabTrack::new(&setup("x_start = -30.0\nlength = 60.0\nrail_elements_per_fastener = 4\nmonitors = []\n", &interfaces, 2), true).unwrap();
        let ns = track.supports.len();
        let p = 7.0e4;
        let out = static_trial(&mut track, &[p, p], &[0.0, 0.0]);
        let ei = 2.059e11 * 3.217e-5;
        let beta = (k / (4.0 * ei)).powf(0.25);
        let w_max = p * beta / (2.0 * k);
        let err = (out[0] - w_max).abs() / w_max;
        println!("Hetenyi: rail deflection {:.4e} m, closed form {w_max:.4e} m, difference {:.3}%", out[0], 100.0 * err);
        assert!(err < 0.02, "rail deflection {} vs Hetenyi {w_max}: {:.2}%", out[0], 100.0 * err);
        assert!((out[0] - out[1]).abs() < 1e-12, "left and right rails alike");
        // Equilibrium: the supports carry both wheel loads.
        let reaction = track.support_reaction(track.trial_state(), &vec![0.0; ns]);
        assert!((reaction - 2.0 * p).abs() < 1e-6 * p, "reaction {reaction}");
    }

    /// A wheel position off the rails is a fault of the trial: an iterate may carry one, an
    /// accepted step may not (its load would be dropped and its rail read as undeflected).
    #[test]
    fn a_wheel_off_the_rails_fails_the_accepted_step() {
        let mut track = SlabTrack::new(&setup("x_start = -30.0\nlength = 60.0\nmonitors = []\n", "track_soil_exchange = \"displacement\"\n", 2), true).unwrap();
        let out = static_trial(&mut track, &[7e4, 7e4], &[0.0, 31.0]);
        assert_eq!(out[1], 0.0, "no rail under the wheel: no deflection");
        let e = track.accept().unwrap_err().to_string();
        assert!(e.contains("wheel_position") && e.contains("wheel 1 at x = 31.000 m") && e.contains("from -30 to 30 m"), "{e}");
        // On the rails the same trial is sound.
        static_trial(&mut track, &[7e4, 7e4], &[0.0, 29.0]);
        track.accept().unwrap();
    }

    #[test]
    fn slab_track_carries_the_wheel_loads_to_the_soil() {
        let mut track = SlabTrack::new(&setup("", "track_soil_exchange = \"displacement\"\n", 4), false).unwrap();
        let ns = track.supports.len();
        let p = 7.0e4;
        // Two wheelsets 2.5 m apart at x = 14.2 m (point A), one of them over a slab gap.
        let mut input = vec![p, p, p, p, 14.2, 14.2, 16.7, 16.7];
        input.extend(vec![0.0; 2 * ns]);
        let mut out = vec![0.0; 8 + 2 * ns];
        track.trial(0.0, 0.0, &input, &mut out).unwrap();
        let reaction = track.support_reaction(track.trial_state(), &vec![0.0; ns]);
        println!("slab track: rail deflection under 70 kN {:.3} mm, support reaction {reaction:.1} N", out[0] * 1e3);
        assert!((reaction - 4.0 * p).abs() < 1e-6 * 4.0 * p, "reaction {reaction} vs {}", 4.0 * p);
        // Rail deflection under a 70 kN wheel on CRTS III track: of the order of 1 mm
        // (fastener 60 kN/mm carries about half the load: ~0.6 mm plus the slab's share).
        assert!(out[0] > 3e-4 && out[0] < 2e-3, "rail deflection {} m", out[0]);
    }

    /// The slab's deflection under one wheel load converges with the plate mesh: four meshes,
    /// each twice as fine along and across (the double-beam baseplate refined alike), one
    /// wheel of 70 kN over a fastener at the middle of a baseplate unit, on a soil at rest.
    /// Under the rail seat the slab dents into the stiff filling layer (E/t = 3.6e11 N/m³: a
    /// characteristic length (D/k)^¼ of 0.1 m, shorter than the default's elements), so the
    /// slab's own deflection converges slowly and the default mesh has it 6% short;
    /// the baseplate (what loads the soil) and the rail are within 1% and 0.2% (README, "The
    /// plate track").
    #[test]
    fn slab_deflection_under_a_wheel_converges_with_the_plate_mesh() {
        let interfaces = "track_soil_exchange = \"displacement\"\nsupport_stiffness_per_area = 1.0e9\n";
        // (plate elements per fastener, between the rails, outside them; double-beam elements
        // per fastener): the default, then each twice as fine.
        let meshes = [(2, 1, 1, 1), (4, 2, 2, 2), (8, 4, 4, 4), (16, 8, 8, 8)];
        let mut results = Vec::new();
        for (along, between, outside, base_elements) in meshes {
            let section = format!(
                "x_start = 0.0\nlength = 17.0\nmonitors = []\nrail_elements_per_fastener = 4\nbaseplate.elements_per_fastener = {base_elements}\nslab.plate = {{ elements_per_fastener = {along}, elements_between_rails = {between}, elements_outside_rails = {outside} }}\n"
            );
            let mut track = SlabTrack::new(&setup(&section, interfaces, 2), false).unwrap();
            let ns = track.supports.len();
            let (x, p) = (8.5, 7.0e4);
            let out = static_trial(&mut track, &[p, 0.0], &[x, x]);
            let u = &track.trial_state().u;
            let y = track.mesh.rail_y[0];
            let slab = dot(&track.mesh.slab_at(x).unwrap().interpolation(x, y).unwrap(), u);
            let base = dot(&track.mesh.baseplate_at(x).unwrap().interpolation(x, y).unwrap(), u);
            let reaction = track.support_reaction(track.trial_state(), &vec![0.0; ns]);
            assert!((reaction - p).abs() < 1e-6 * p, "reaction {reaction}");
            println!("plate mesh {along}/{between}/{outside}/{base_elements}: {} DOFs, under the wheel: slab {:.5} mm, baseplate {:.5} mm, rail {:.5} mm", track.mesh.dofs, slab * 1e3, base * 1e3, out[0] * 1e3);
            results.push([slab, base, out[0]]);
        }
        let finest = results[3];
        for (q, name, tolerance) in [(0, "slab", 0.07), (1, "baseplate", 0.01), (2, "rail", 0.002)] {
            let changes: Vec<f64> = results.windows(2).map(|w| (w[1][q] - w[0][q]).abs()).collect();
            println!("{name}: changes {:?} µm; the default mesh {:.2}% from the finest", changes.iter().map(|c| c * 1e6).collect::<Vec<_>>(), 100.0 * (results[0][q] - finest[q]).abs() / finest[q]);
            // The rail's own mesh is fixed: its changes are round-off-sized (0.04% of it).
            assert!(q == 2 || (changes[1] < changes[0] && changes[2] < changes[1]), "{name} converges: {changes:?}");
            assert!((results[0][q] - finest[q]).abs() < tolerance * finest[q], "{name}: default mesh off the finest by more than {tolerance}");
        }
    }

    /// A trial that changes only the wheel-rail forces of a step, answered by the receptance,
    /// gives the outputs a solve gives (to rounding), and the state it is accepted with is the
    /// solved one: on the plate track with a spatial train's lateral loads and a moving soil,
    /// two steps of four wheels, three force iterates each, against a track that solves every
    /// trial (`receptance = false`).
    #[test]
    fn the_receptance_answers_a_force_iterate_as_a_solve() {
        let interfaces = "track_soil_exchange = \"displacement\"\nsupport_stiffness_per_area = 1.0e9\n";
        let build = |receptance: bool| {
            let mut s = setup(&format!("x_start = 0.0\nlength = 17.0\nmonitors = [8.0]\nreceptance = {receptance}\n"), interfaces, 4);
            s.dt = 2e-4;
            s.dt_r = 2e-4;
            s.upstream.push(PortSpec::new(WHEEL_RAIL_LATERAL_FORCE, 4));
            SlabTrack::new(&s, false).unwrap()
        };
        let (mut fast, mut solving) = (build(true), build(false));
        let ns = fast.supports.len();
        let out_len = outputs_len(4, ns, true);
        let mut worst: f64 = 0.0;
        for step in 0..2 {
            let t = 2e-4 * (step + 1) as f64;
            let xs = [7.1 + 0.017 * step as f64, 7.1 + 0.017 * step as f64, 9.6, 9.6];
            for k in 0..3 {
                let f = 7.0e4 * (1.0 + 0.01 * k as f64);
                let mut input = vec![f, 1.02 * f, 0.97 * f, f];
                input.extend(xs);
                input.extend([1e3 * k as f64, -2e3, 0.0, 5e2, 10.0, 0.0, -20.0, 0.0]);
                input.extend((0..2 * ns).map(|j| 1e-5 * ((j as f64) * 0.37 + step as f64).sin()));
                let (mut a, mut b) = (vec![0.0; out_len], vec![0.0; out_len]);
                fast.trial(t, 2e-4, &input, &mut a).unwrap();
                solving.trial(t, 2e-4, &input, &mut b).unwrap();
                let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                    worst = worst.max((x - y).abs() / scale);
                    assert!((x - y).abs() <= 1e-12 * scale, "step {step}, iterate {k}, output {i}: {x:e} against {y:e}");
                }
                // The lateral outputs (rail heads' lateral displacement, then velocity), against
                // their own size.
                for port in [8..12, 12..16] {
                    let scale = b[port.clone()].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    for i in port {
                        assert!((a[i] - b[i]).abs() <= 1e-11 * scale, "step {step}, iterate {k}, lateral output {i}: {:e} against {:e}", a[i], b[i]);
                    }
                }
            }
            fast.accept().unwrap();
            solving.accept().unwrap();
            let (u, v) = (&fast.history.current().u, &solving.history.current().u);
            assert!(u.iter().zip(v).all(|(x, y)| x == y), "step {step}: the accepted state is the solved one");
            // The lateral rails' accepted state is the solved one plus the columns' sum.
            let (a, b) = (fast.lateral.as_ref().unwrap().history.current(), solving.lateral.as_ref().unwrap().history.current());
            for (name, x, y) in [("u", &a.u, &b.u), ("v", &a.v, &b.v), ("a", &a.a, &b.a)] {
                let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let diff = x.iter().zip(y).fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
                assert!(scale > 0.0 && diff <= 1e-12 * scale, "step {step}: lateral {name} {diff:e} of {scale:e}");
            }
        }
        let (answered, resolved, columns, entries) = fast.receptance_counts();
        let lateral = fast.lateral.as_ref().unwrap();
        let (lateral_answered, lateral_columns) = (lateral.answered, lateral.receptance.as_ref().unwrap().solved());
        println!("receptance: {answered} trials answered, {resolved} steps solved again, {columns} columns, {entries} entries kept; lateral: {lateral_answered} answered, {lateral_columns} columns; worst output difference {worst:e} of the largest");
        assert_eq!((answered, resolved), (4, 2));
        assert_eq!(lateral_answered, 4, "the lateral rails' later trials of each step are answered too");
        assert!(columns > 0 && columns <= 16, "{columns} columns for 4 wheels on 2 elements' 8 DOFs each, two positions");
    }

    /// The plate track and the beam track carry the same wheelset to the soil with nearly the
    /// same rail deflection (the rail's own bending and the fasteners dominate it).
    #[test]
    fn plate_and_beam_tracks_carry_a_wheelset_alike() {
        let interfaces = "track_soil_exchange = \"displacement\"\nsupport_stiffness_per_area = 1.0e9\n";
        let mut rails = Vec::new();
        for elements in ["plate", "beam"] {
            let mut track = SlabTrack::new(&setup(&format!("elements = \"{elements}\"\nx_start = 0.0\nlength = 17.0\nmonitors = []\n"), interfaces, 2), false).unwrap();
            let ns = track.supports.len();
            let p = 7.0e4;
            let out = static_trial(&mut track, &[p, p], &[8.5, 8.5]);
            let reaction = track.support_reaction(track.trial_state(), &vec![0.0; ns]);
            assert!((reaction - 2.0 * p).abs() < 1e-6 * 2.0 * p, "{elements}: reaction {reaction}");
            println!("{elements} track: rail under the wheel {:.4} mm, {} DOFs, {ns} support points", out[0] * 1e3, track.mesh.dofs);
            rails.push(out[0]);
        }
        assert!((rails[0] - rails[1]).abs() < 0.05 * rails[1], "rail deflections {rails:?}");
    }

    /// `plate_region` makes the units there plates and leaves the others beams: under a wheel
    /// in the region the rail deflects as on the all-plate track, under one far outside as on
    /// the beam track, and the supports carry the load either way.
    #[test]
    fn a_plate_region_mixes_plate_and_beam_units() {
        let interfaces = "track_soil_exchange = \"displacement\"\nsupport_stiffness_per_area = 1.0e9\n";
        let rail_under = |section: &str, x: f64| {
            let mut track = SlabTrack::new(&setup(&format!("x_start = 0.0\nlength = 51.0\nmonitors = []\n{section}"), interfaces, 2), false).unwrap();
            let ns = track.supports.len();
            let p = 7.0e4;
            let out = static_trial(&mut track, &[p, p], &[x, x]);
            let reaction = track.support_reaction(track.trial_state(), &vec![0.0; ns]);
            assert!((reaction - 2.0 * p).abs() < 1e-6 * 2.0 * p, "{section}: reaction {reaction}");
            (out[0], track.mesh.dofs)
        };
        let region = "plate_region = [20.0, 30.0]\n";
        for x in [25.5, 5.0] {
            let (mixed, dofs) = rail_under(region, x);
            let (plate, plate_dofs) = rail_under("", x);
            let (beam, beam_dofs) = rail_under("elements = \"beam\"\n", x);
            println!("wheel at {x} m: rail {:.5} mm mixed ({dofs} DOFs), {:.5} mm plate ({plate_dofs}), {:.5} mm beam ({beam_dofs})", mixed * 1e3, plate * 1e3, beam * 1e3);
            assert!(dofs > beam_dofs && dofs < plate_dofs);
            let like = if x > 20.0 { plate } else { beam };
            assert!((mixed - like).abs() < 1e-3 * like, "wheel at {x}: {mixed} vs {like}");
        }
    }
}
