//! The solver of the spatial train (`model = "crh2"`): the 31-DOF cars of [`crate::spatial_car`]
//! on the rails through the wheel-rail contact of [`crate::wheel_rail`] (normal Hertz force along
//! the contact normal, Kalker creep saturated by friction), at constant speed.
//!
//! Input per wheel: the rail's vertical displacement and velocity and its head's lateral
//! displacement and velocity. Output per wheel: the vertical and lateral load on its rail and
//! the moment about the rail's axis, and the wheel's position. A trial solves the Newmark step
//! with the contact forces by Newton's method on the wheelsets' DOFs only: the car's linear
//! part is condensed onto them once (`K_eff⁻¹`, per car, dense), so each iteration solves 16
//! unknowns per car. A trial with `dt = 0` is the static equilibrium under gravity (no creep).

use nalgebra::{DMatrix, DVector};
use tttz_node::history::History;
use tttz_node::{delegate_history, Solver, SolverError};
use tttz_numerics::newmark::NewmarkCoefficients;
use tttz_numerics::sparse::State;
use tttz_protocol::ports::*;
use tttz_protocol::{CheckReport, NodeInfo, PortSpec, Setup};

use crate::crh2::Crh2Section;
use crate::hertz::Hertz;
use crate::irregularity::Irregularity;
use crate::spatial_car::{SpatialTrainModel, CAR_DOFS};
use crate::wheel_rail::{WheelRail, WheelsetForces, WheelsetMotion};

/// Newton on the contact: the largest update (m or rad) relative to the largest DOF, and the
/// finite-difference steps of its Jacobian (m, rad).
const NEWTON_TOLERANCE: f64 = 1e-11;
const NEWTON_MAX: usize = 100;
/// The largest Newton update of a wheelset DOF, m or rad. The solution lies within micrometres
/// of the start (the last step, or the last iterate of the instant); a full step across a
/// kink of the contact (a wheel losing contact, the contact point jumping to the flange) can
/// land far off, where the next linearisation is worse still: the default study's third
/// passage once diverged so (an update of 8.6 after 60 iterations).
const NEWTON_STEP_LIMIT: f64 = 5.0e-4;
const FD_STEP: f64 = 1e-9;
/// Wheelset DOFs per car (4 wheelsets of y, z, φ, ψ), from DOF 15 of the car.
const WHEELSET_DOFS: usize = 16;
const FIRST_WHEELSET_DOF: usize = 15;

pub struct SpatialTrain {
    section: Crh2Section,
    model: SpatialTrainModel,
    contact: WheelRail,
    irregularity: Irregularity,
    dt: f64,
    duration: f64,
    coefficients: NewmarkCoefficients,
    /// Per car: `K_eff⁻¹` of the step (31 x 31).
    inverse: Vec<DMatrix<f64>>,
    history: History<State>,
    /// The last trial's wheelset contacts.
    contacts: Vec<WheelsetForces>,
    /// Static wheel load of each wheel, N.
    static_load: Vec<f64>,
    /// Per car: the last dynamic trial's solution and Newton matrix.
    newton: Vec<Option<NewtonCache>>,
}

/// A car's last Newton solve: its instant, wheelset DOFs and factorised Newton matrix.
struct NewtonCache {
    t: f64,
    uw: DVector<f64>,
    lu: nalgebra::linalg::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

/// The checked plan of a spatial train: what `Check` and `Setup` both build and refuse.
pub fn check(setup: &Setup) -> Result<CheckReport, SolverError> {
    let section = Crh2Section::parse(&setup.section)?;
    // The contact geometry tables are small (a few thousand points): build them, to check the
    // profiles.
    let hertz = Hertz::new(&section.tread, section.hertz_constant, section.car(0).wheel_radius)?;
    section.contact.build(section.car(0).wheel_radius, hertz)?;
    let mut report = crate::train::check(setup)?;
    let model = SpatialTrainModel::new(&section);
    let nw = 2 * model.wheelsets.len();
    report.model = "crh2".into();
    report.dofs = model.m.nrows();
    let (inputs, outputs) = ports(&section, &model, setup.duration);
    report.inputs = inputs;
    report.outputs = outputs;
    report.memory_bytes += (8 * 6 * CAR_DOFS * CAR_DOFS * section.consist.len()) as u64;
    report.notes = vec![format!("{} spatial cars ({}), {} wheels, {} m/s", section.consist.len(), section.consist.join(", "), nw, section.speed)];
    Ok(report)
}

/// The spatial train's ports: as the vertical train's, and the lateral loads on the rails, the
/// moments about their axes, the rail heads' lateral displacement and velocity.
fn ports(section: &Crh2Section, model: &SpatialTrainModel, duration: f64) -> (Vec<PortSpec>, Vec<PortSpec>) {
    let nw = 2 * model.wheelsets.len();
    let half = section.contact.taping_line;
    let at = |t: f64| model.wheelsets.iter().flat_map(|w| [[w.x0 + section.speed * t, -half, 0.0], [w.x0 + section.speed * t, half, 0.0]]).collect();
    let inputs = vec![PortSpec::new(RAIL_DISPLACEMENT, nw), PortSpec::new(RAIL_VELOCITY, nw), PortSpec::new(RAIL_LATERAL_DISPLACEMENT, nw), PortSpec::new(RAIL_LATERAL_VELOCITY, nw)];
    let outputs = vec![
        PortSpec { points: at(0.0), ..PortSpec::new(WHEEL_RAIL_FORCE, nw) },
        PortSpec { points: at(duration), ..PortSpec::new(WHEEL_POSITION, nw) },
        PortSpec::new(WHEEL_RAIL_LATERAL_FORCE, nw),
        PortSpec::new(WHEEL_RAIL_ROLL_MOMENT, nw),
    ];
    (inputs, outputs)
}

impl SpatialTrain {
    pub fn new(setup: &Setup) -> Result<Self, SolverError> {
        crate::train::check(setup)?;
        let section = Crh2Section::parse(&setup.section)?;
        let model = SpatialTrainModel::new(&section);
        let hertz = Hertz::new(&section.tread, section.hertz_constant, section.car(0).wheel_radius)?;
        let contact = section.contact.build(section.car(0).wheel_radius, hertz)?;
        let (x_first, x_last) = crate::train::wheel_range(&section, setup.duration);
        let mut irregularity = Irregularity::new(&section.irregularity, x_first, x_last)?;
        if let Some(path) = &section.settlement_irregularity {
            let settled = Irregularity::from_csv(path, "vehicle.settlement_irregularity")?;
            irregularity = irregularity.plus(&settled, x_first, x_last);
        }
        let coefficients = NewmarkCoefficients::new(section.newmark, setup.dt.max(1e-12));
        let c = &coefficients;
        let mut inverse = Vec::new();
        for car in 0..section.consist.len() {
            let o = car * CAR_DOFS;
            let block = |a: &DMatrix<f64>| a.view((o, o), (CAR_DOFS, CAR_DOFS)).clone_owned();
            let k_eff = block(&model.k) + block(&model.m) * c.c0 + block(&model.c) * c.c1;
            inverse.push(k_eff.try_inverse().ok_or(SolverError::Singular { what: "the spatial car's step matrix", t: 0.0 })?);
        }
        let mut names = Vec::new();
        for car in 0..section.consist.len() {
            for part in ["body", "body_lateral", "front_bogie", "rear_bogie", "front_bogie_lateral", "rear_bogie_lateral"] {
                names.push((format!("car{car}_{part}_acc"), "m/s2".to_string()));
            }
        }
        let nw = 2 * model.wheelsets.len();
        for i in 0..nw {
            let side = if i % 2 == 0 { "left" } else { "right" };
            for (what, unit) in [("force", "N"), ("lateral_force", "N"), ("derailment_coefficient", "-"), ("unloading_ratio", "-"), ("creep_longitudinal", "N"), ("creep_lateral", "N")] {
                names.push((format!("wheel{i}_{side}_{what}"), unit.to_string()));
            }
        }
        for j in 0..model.wheelsets.len() {
            for (what, unit) in [("acc", "m/s2"), ("lateral_force", "N"), ("lateral_displacement", "m"), ("yaw", "rad")] {
                names.push((format!("wheelset{j}_{what}"), unit.to_string()));
            }
        }
        let static_load = model.wheelsets.iter().flat_map(|w| [0, 1].map(|_| section.car(w.car).mass() * section.gravity / 8.0)).collect();
        let zeros = vec![0.0; names.len()];
        Ok(SpatialTrain {
            history: History::new(State::zeros(model.m.nrows()), names, zeros),
            contacts: vec![WheelsetForces::default(); model.wheelsets.len()],
            static_load,
            newton: (0..section.consist.len()).map(|_| None).collect(),
            dt: setup.dt,
            duration: setup.duration,
            coefficients,
            inverse,
            irregularity,
            contact,
            model,
            section,
        })
    }

    fn position(&self, w: usize, t: f64) -> f64 {
        self.model.wheelsets[w].x0 + self.section.speed * t
    }

    /// The rails under wheelset `w` at `t` from the input (displacements and velocities per
    /// wheel) and the irregularity.
    fn rails(&self, w: usize, t: f64, input: &[f64]) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let nw = 2 * self.model.wheelsets.len();
        let x = self.position(w, t);
        let v = self.section.speed;
        let h = 0.01;
        let (mut z, mut y, mut vy) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for side in 0..2 {
            let i = 2 * w + side;
            z[side] = input[i] + self.irregularity.at(side, x);
            y[side] = input[2 * nw + i] + self.irregularity.lateral_at(side, x);
            // The alignment's rate under the moving wheel.
            let slope = (self.irregularity.lateral_at(side, x + h) - self.irregularity.lateral_at(side, x - h)) / (2.0 * h);
            vy[side] = input[3 * nw + i] + v * slope;
        }
        (z, y, vy)
    }

    /// The contact forces of wheelset `w` with its DOFs at `u4` and rates `v4`.
    fn wheelset_contact(&self, _w: usize, u4: [f64; 4], v4: [f64; 4], rails: ([f64; 2], [f64; 2], [f64; 2]), creep: bool) -> WheelsetForces {
        let motion = WheelsetMotion { u: u4, v: v4, rail_z: rails.0, rail_y: rails.1, rail_vy: rails.2 };
        self.contact.wheelset(&motion, self.section.speed, creep)
    }

    fn dof4(&self, w: usize) -> [usize; 4] {
        let d = &self.model.wheelsets[w].dofs;
        [d.y, d.z, d.roll, d.yaw]
    }

    /// The contact forces of car `car`'s four wheelsets at the wheelset DOFs `uw` and the rates
    /// Newmark gives them, into `q` (generalized forces) and `contacts`.
    fn car_contacts(&self, car: usize, s0: &State, uw: &DVector<f64>, bump: Option<(usize, f64)>, rails: &[([f64; 2], [f64; 2], [f64; 2])], q: &mut DVector<f64>, contacts: &mut [WheelsetForces]) {
        let c = &self.coefficients;
        for k in 0..4 {
            let w = 4 * car + k;
            let dofs = self.dof4(w);
            let mut u4 = [0.0; 4];
            let mut v4 = [0.0; 4];
            for i in 0..4 {
                u4[i] = uw[4 * k + i] + bump.filter(|b| b.0 == 4 * k + i).map_or(0.0, |b| b.1);
                let g = dofs[i];
                v4[i] = c.update(s0.u[g], s0.v[g], s0.a[g], u4[i]).0;
            }
            contacts[k] = self.wheelset_contact(w, u4, v4, rails[k], true);
            for i in 0..4 {
                q[4 * k + i] = contacts[k].q[i];
            }
        }
    }

    /// The Newton matrix `I - S_ww dq/du_w` of car `car` at `uw` by finite differences (each
    /// wheelset's forces depend on its own DOFs only: four bumps per wheelset).
    fn newton_matrix(&self, car: usize, s0: &State, uw: &DVector<f64>, q: &DVector<f64>, rails: &[([f64; 2], [f64; 2], [f64; 2])], s_ww: &DMatrix<f64>) -> DMatrix<f64> {
        let mut jq = DMatrix::zeros(WHEELSET_DOFS, WHEELSET_DOFS);
        let mut qj = DVector::zeros(WHEELSET_DOFS);
        let mut scratch = [WheelsetForces::default(); 4];
        for j in 0..4 {
            // Bump DOF j of all four wheelsets at once: they do not interact through the contact.
            let mut bumped = uw.clone();
            for k in 0..4 {
                bumped[4 * k + j] += FD_STEP;
            }
            self.car_contacts(car, s0, &bumped, None, rails, &mut qj, &mut scratch);
            for k in 0..4 {
                for i in 0..4 {
                    jq[(4 * k + i, 4 * k + j)] = (qj[4 * k + i] - q[4 * k + i]) / FD_STEP;
                }
            }
        }
        DMatrix::identity(WHEELSET_DOFS, WHEELSET_DOFS) - s_ww * jq
    }

    /// The dynamic step of one car (`car`): Newton on its wheelset DOFs. A trial at the same
    /// instant as the car's last one (the next iterate of the contact or of the track-soil
    /// interface) starts from that trial's solution and reuses its Newton matrix (a chord
    /// iteration: the matrix hardly changes with the rails' small corrections); otherwise, and
    /// whenever the chord iteration stalls, the matrix is formed afresh. A Newton that does not
    /// converge gives its last iterate and the fault, which ends the run only if this trial is
    /// accepted (an intermediate iterate of the coupling may ask for rails no wheel can follow).
    fn step_car(&self, car: usize, t: f64, s0: &State, rhs: &DVector<f64>, input: &[f64], u_out: &mut [f64], cache: &mut Option<NewtonCache>) -> Result<(Vec<WheelsetForces>, Option<SolverError>), SolverError> {
        let o = car * CAR_DOFS;
        let inv = &self.inverse[car];
        let u_lin = inv * rhs.rows(o, CAR_DOFS);
        let u_lin_w = u_lin.rows(FIRST_WHEELSET_DOF, WHEELSET_DOFS).clone_owned();
        // The wheelset DOFs' response to unit generalized forces on them.
        let s_ww = inv.view((FIRST_WHEELSET_DOF, FIRST_WHEELSET_DOF), (WHEELSET_DOFS, WHEELSET_DOFS)).clone_owned();
        let rails: Vec<_> = (4 * car..4 * car + 4).map(|w| self.rails(w, t, input)).collect();
        let same_instant = cache.as_ref().is_some_and(|c| c.t == t);
        let mut uw = match cache {
            Some(c) if same_instant => c.uw.clone(),
            _ => DVector::from_fn(WHEELSET_DOFS, |i, _| s0.u[o + FIRST_WHEELSET_DOF + i]),
        };
        let mut lu = match cache.take() {
            Some(c) if same_instant => Some(c.lu),
            _ => None,
        };
        let mut q = DVector::zeros(WHEELSET_DOFS);
        let mut contacts = vec![WheelsetForces::default(); 4];
        let mut last_update = f64::INFINITY;
        let mut fault = None;
        for iteration in 0..NEWTON_MAX {
            self.car_contacts(car, s0, &uw, None, &rails, &mut q, &mut contacts);
            let residual = &uw - &u_lin_w - &s_ww * &q;
            let matrix = match lu.take() {
                Some(m) => m,
                None => self.newton_matrix(car, s0, &uw, &q, &rails, &s_ww).lu(),
            };
            let mut du = matrix.solve(&residual).ok_or(SolverError::Singular { what: "the spatial contact Newton", t })?;
            let update = du.amax();
            if update > NEWTON_STEP_LIMIT {
                du *= NEWTON_STEP_LIMIT / update;
            }
            uw -= &du;
            // A chord step that shrinks the update by less than half: form the matrix anew.
            lu = if update > 0.5 * last_update { None } else { Some(matrix) };
            last_update = update;
            if update <= NEWTON_TOLERANCE * uw.amax().max(1e-6) {
                break;
            }
            if iteration + 1 == NEWTON_MAX {
                fault = Some(SolverError::NotConverged { what: "the spatial wheel-rail contact Newton", t, detail: format!("last update {update:.3e} after {NEWTON_MAX} iterations") });
                lu = None;
            }
        }
        // The contacts at the converged DOFs, and the whole car's state.
        self.car_contacts(car, s0, &uw, None, &rails, &mut q, &mut contacts);
        let u = u_lin + inv.columns(FIRST_WHEELSET_DOF, WHEELSET_DOFS) * &q;
        u_out[o..o + CAR_DOFS].copy_from_slice(u.as_slice());
        *cache = lu.map(|lu| NewtonCache { t, uw, lu });
        Ok((contacts, fault))
    }

    /// The static equilibrium of one car under gravity on the rails (no creep): Newton on its
    /// vertical DOFs (bounce, roll, pitch), `K u = g + q(u)`, with the lateral shifts and yaws
    /// held at zero: without creep (a train at rest) a wheelset on coned profiles has next to
    /// no lateral stiffness (the contact angle hardly changes near the centre), so its lateral
    /// position at rest is not determined; the motion starts centred and finds its own.
    fn static_car(&self, car: usize, input: &[f64], u_out: &mut [f64]) -> Result<Vec<WheelsetForces>, SolverError> {
        let o = car * CAR_DOFS;
        let k = self.model.k.view((o, o), (CAR_DOFS, CAR_DOFS)).clone_owned();
        let g = self.model.gravity.rows(o, CAR_DOFS).clone_owned();
        let wheelsets: Vec<usize> = (4 * car..4 * car + 4).collect();
        let rails: Vec<_> = wheelsets.iter().map(|&w| self.rails(w, 0.0, input)).collect();
        // The statically determinate guess: every body down by its load path on level rails.
        let p = self.section.car(car);
        let gr = self.section.gravity;
        let hertz = self.contact.hertz;
        let z_w = (0..8).map(|i| rails[i / 2].0[i % 2]).sum::<f64>() / 8.0 + hertz.compression(p.mass() * gr / 8.0);
        let z_b = z_w + (p.body_mass / 2.0 + p.bogie_mass) * gr / 4.0 / p.primary_stiffness;
        let z_c = z_b + p.body_mass * gr / 4.0 / p.secondary_stiffness;
        let mut u = DVector::zeros(CAR_DOFS);
        let frames = self.model.frames[car];
        u[frames[0].z - o] = z_c;
        u[frames[1].z - o] = z_b;
        u[frames[2].z - o] = z_b;
        for &w in &wheelsets {
            u[self.model.wheelsets[w].dofs.z - o] = z_w;
        }
        let mut contacts = vec![WheelsetForces::default(); 4];
        let mut held: Vec<usize> = frames.iter().flat_map(|f| [f.y - o, f.yaw - o]).collect();
        held.extend(wheelsets.iter().flat_map(|&w| [self.model.wheelsets[w].dofs.y - o, self.model.wheelsets[w].dofs.yaw - o]));
        for iteration in 0..NEWTON_MAX {
            let mut jac = k.clone();
            let mut residual = &k * &u - &g;
            for (kk, &w) in wheelsets.iter().enumerate() {
                let dofs: Vec<usize> = self.dof4(w).iter().map(|d| d - o).collect();
                let u4 = |bump: Option<(usize, f64)>| std::array::from_fn(|i| u[dofs[i]] + bump.filter(|b| b.0 == i).map_or(0.0, |b| b.1));
                let f = self.wheelset_contact(w, u4(None), [0.0; 4], rails[kk], false);
                contacts[kk] = f;
                for i in 0..4 {
                    residual[dofs[i]] -= f.q[i];
                }
                for j in 0..4 {
                    let fj = self.wheelset_contact(w, u4(Some((j, FD_STEP))), [0.0; 4], rails[kk], false);
                    for i in 0..4 {
                        jac[(dofs[i], dofs[j])] -= (fj.q[i] - f.q[i]) / FD_STEP;
                    }
                }
            }
            // Lateral shifts and yaws held: their rows and columns are the identity.
            for d in held.iter().copied() {
                jac.row_mut(d).fill(0.0);
                jac.column_mut(d).fill(0.0);
                jac[(d, d)] = 1.0;
                residual[d] = 0.0;
            }
            let du = jac.lu().solve(&residual).ok_or(SolverError::Singular { what: "the spatial car's static contact", t: 0.0 })?;
            u -= &du;
            if du.amax() <= NEWTON_TOLERANCE * u.amax().max(1e-6) {
                break;
            }
            if iteration + 1 == NEWTON_MAX {
                return Err(SolverError::NotConverged { what: "the spatial car's static contact", t: 0.0, detail: format!("last update {:.3e}", du.amax()) });
            }
        }
        u_out[o..o + CAR_DOFS].copy_from_slice(u.as_slice());
        Ok(contacts)
    }

    fn check_divergence(&self, t: f64, s: &State) -> Result<(), SolverError> {
        let ratio = self.section.divergence_force_ratio;
        for (j, c) in self.contacts.iter().enumerate() {
            for side in 0..2 {
                let (f, load) = (c.wheels[side].rail_vertical, self.static_load[2 * j + side]);
                if f > ratio * load {
                    let w = &c.wheels[side];
                    let d = &self.model.wheelsets[j].dofs;
                    // Where the wheel was: what tells a flange impact from a deep tread contact.
                    let state = format!(
                        "at x = {:.2} m, shifted {:.2} mm toward its flange, contact angle {:.1} deg, approach {:.3} mm, lateral load {:.0} N; wheelset lateral {:.2} mm, yaw {:.2} mrad",
                        self.position(j, t),
                        1e3 * w.shift,
                        w.angle.to_degrees(),
                        1e3 * w.approach,
                        w.rail_lateral,
                        1e3 * s.u[d.y],
                        1e3 * s.u[d.yaw]
                    );
                    return Err(SolverError::Diverged {
                        t,
                        reason: format!("wheel {} (car {}) carries {f:.0} N, more than {ratio} times its static load of {load:.0} N (vehicle.divergence_force_ratio), {state}; a smaller run.dt_r or run.n_tm, or a softer interfaces.support_stiffness_per_area, may help", 2 * j + side, self.model.wheelsets[j].car),
                    });
                }
            }
        }
        Ok(())
    }

    fn sample(&self, s: &State) -> Vec<f64> {
        let mut v = Vec::new();
        for frames in &self.model.frames {
            let [body, front, rear] = frames;
            v.extend([s.a[body.z], s.a[body.y], s.a[front.z], s.a[rear.z], s.a[front.y], s.a[rear.y]]);
        }
        for (j, c) in self.contacts.iter().enumerate() {
            for side in 0..2 {
                let w = &c.wheels[side];
                let (p, q) = (w.rail_vertical, w.rail_lateral);
                let load = self.static_load[2 * j + side];
                v.extend([p, q, if p > 0.0 { q.abs() / p } else { 0.0 }, (load - p) / load, w.creep.fx, w.creep.feta]);
            }
        }
        for (j, c) in self.contacts.iter().enumerate() {
            let d = &self.model.wheelsets[j].dofs;
            // The wheelset's lateral force: the rails' lateral loads on it, summed.
            let h = -(c.wheels[0].rail_lateral + c.wheels[1].rail_lateral);
            v.extend([s.a[d.z], h, s.u[d.y], s.u[d.yaw]]);
        }
        v
    }

    /// Total static wheel load of the consist, N.
    pub fn weight(&self) -> f64 {
        self.static_load.iter().sum()
    }

    pub fn contacts(&self) -> &[WheelsetForces] {
        &self.contacts
    }

    pub fn model(&self) -> &SpatialTrainModel {
        &self.model
    }

    pub fn state(&self) -> &State {
        self.history.trial()
    }

    /// Start from `state` (committed), e.g. a kicked equilibrium.
    pub fn set_state(&mut self, state: State) {
        self.history.reset_to(state);
        self.newton.iter_mut().for_each(|c| *c = None);
    }
}

impl Solver for SpatialTrain {
    fn info(&self) -> NodeInfo {
        let nw = 2 * self.model.wheelsets.len();
        let mut initial_output = vec![0.0; 4 * nw];
        for i in 0..nw {
            initial_output[nw + i] = self.position(i / 2, 0.0);
        }
        let (inputs, outputs) = ports(&self.section, &self.model, self.duration);
        NodeInfo {
            model: "crh2".into(),
            dofs: self.model.m.nrows(),
            inputs,
            outputs,
            initial_output,
            notes: vec![format!("{} spatial cars ({}), {} wheels, {} m/s", self.section.consist.len(), self.section.consist.join(", "), nw, self.section.speed)],
        }
    }

    fn trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError> {
        let n = self.model.m.nrows();
        let cars = self.section.consist.len();
        let mut u = vec![0.0; n];
        let mut contacts = Vec::with_capacity(4 * cars);
        let mut newton_fault = None;
        let state = if dt == 0.0 {
            for car in 0..cars {
                contacts.extend(self.static_car(car, input, &mut u)?);
            }
            State { u, v: vec![0.0; n], a: vec![0.0; n] }
        } else {
            if (dt - self.dt).abs() > 1e-9 * self.dt {
                return Err(SolverError::StepSize { model: "vehicle", set_up: self.dt, asked: dt });
            }
            let s0 = self.history.current().clone();
            let k = &self.coefficients;
            let m = &self.model;
            let (u0, v0, a0) = (DVector::from_column_slice(&s0.u), DVector::from_column_slice(&s0.v), DVector::from_column_slice(&s0.a));
            let rhs = &m.gravity + &m.m * (&u0 * k.c0 + &v0 * k.c2 + &a0 * k.c3) + &m.c * (&u0 * k.c1 + &v0 * k.c4 + &a0 * k.c5);
            let mut newton = std::mem::take(&mut self.newton);
            let stepped: Result<(), SolverError> = newton.iter_mut().enumerate().try_for_each(|(car, cache)| {
                let (car_contacts, fault) = self.step_car(car, t, &s0, &rhs, input, &mut u, cache)?;
                contacts.extend(car_contacts);
                newton_fault = newton_fault.take().or(fault);
                Ok(())
            });
            self.newton = newton;
            stepped?;
            let mut s1 = State { u, v: vec![0.0; n], a: vec![0.0; n] };
            for i in 0..n {
                let (v, a) = k.update(s0.u[i], s0.v[i], s0.a[i], s1.u[i]);
                s1.v[i] = v;
                s1.a[i] = a;
            }
            s1
        };
        self.contacts = contacts;
        let fault = if dt != 0.0 { newton_fault.or_else(|| self.check_divergence(t, &state).err()) } else { None };
        let nw = 2 * self.model.wheelsets.len();
        for (j, c) in self.contacts.iter().enumerate() {
            for side in 0..2 {
                let i = 2 * j + side;
                output[i] = c.wheels[side].rail_vertical;
                output[nw + i] = self.position(j, t);
                output[2 * nw + i] = c.wheels[side].rail_lateral;
                output[3 * nw + i] = c.wheels[side].rail_moment;
            }
        }
        let sample = self.sample(&state);
        *self.history.trial_mut() = state;
        self.history.set_trial(t, sample);
        if let Some(fault) = fault {
            self.history.set_trial_fault(fault);
        }
        Ok(())
    }

    delegate_history!(history);
}

/// The spatial train linearised about a state on rigid, smooth, straight rails (the hunting
/// stability of issue 16): `M ü + C u̇ + K u = 0` with the contact forces' derivatives by
/// their displacements and rates added to the suspension's `K` and `C` (linear creep: Kalker's
/// law without saturation, the tangent at zero creepage).
pub struct Linearised {
    pub m: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub k: DMatrix<f64>,
}

impl Linearised {
    /// The eigenvalues of the first-order system `[u, u̇]`, 1/s (complex: real part the decay
    /// rate, imaginary part the circular frequency).
    pub fn eigenvalues(&self) -> Vec<nalgebra::Complex<f64>> {
        let n = self.m.nrows();
        let m_inv = self.m.clone().try_inverse().expect("the mass matrix is diagonal and positive");
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        a.view_mut((0, n), (n, n)).copy_from(&DMatrix::identity(n, n));
        a.view_mut((n, 0), (n, n)).copy_from(&(-&m_inv * &self.k));
        a.view_mut((n, n), (n, n)).copy_from(&(-&m_inv * &self.c));
        a.complex_eigenvalues().iter().copied().collect()
    }

    /// The largest real part of the eigenvalues, 1/s (positive: unstable).
    pub fn largest_growth_rate(&self) -> f64 {
        self.eigenvalues().iter().map(|e| e.re).fold(f64::NEG_INFINITY, f64::max)
    }
}

impl SpatialTrain {
    /// The static equilibrium on rigid, smooth rails (a static trial, committed).
    pub fn rest_on_rigid_rails(&mut self) -> Result<State, SolverError> {
        let nw = 2 * self.model.wheelsets.len();
        let mut out = vec![0.0; 4 * nw];
        self.trial(0.0, 0.0, &vec![0.0; 4 * nw], &mut out)?;
        self.commit()?;
        Ok(self.history.current().clone())
    }

    /// The linearisation about `at` (on rigid, smooth rails) at the train's speed: the tangent
    /// of the contact forces.
    pub fn linearised(&self, at: &State) -> Linearised {
        self.linearised_at(at, None)
    }

    /// The quasi-linearisation for a lateral motion of `amplitude`, m: the contact forces' secant
    /// over ±amplitude in each wheelset's lateral shift (the equivalent-conicity linearisation of
    /// hunting analyses: the profiles' geometry is far from linear about the centre), their
    /// tangent in the other DOFs; `None`: the tangent in all.
    pub fn linearised_at(&self, at: &State, amplitude: Option<f64>) -> Linearised {
        let mut law = self.contact.clone();
        law.creep.saturation = crate::wheel_rail::creep::Saturation::Linear;
        let (mut k, mut c) = (self.model.k.clone(), self.model.c.clone());
        let rails = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for w in 0..self.model.wheelsets.len() {
            let dofs = self.dof4(w);
            let u4: [f64; 4] = std::array::from_fn(|i| at.u[dofs[i]]);
            let forces = |u4: [f64; 4], v4: [f64; 4]| {
                let motion = WheelsetMotion { u: u4, v: v4, rail_z: rails.0, rail_y: rails.1, rail_vy: rails.2 };
                law.wheelset(&motion, self.section.speed, true).q
            };
            let base = forces(u4, [0.0; 4]);
            for j in 0..4 {
                let step = if j == 0 { amplitude.unwrap_or(FD_STEP) } else { FD_STEP };
                let (mut up, mut um) = (u4, u4);
                up[j] += step;
                um[j] -= step;
                let mut vp = [0.0; 4];
                vp[j] = 1e-6;
                let (fu, fm, fv) = (forces(up, [0.0; 4]), forces(um, [0.0; 4]), forces(u4, vp));
                for i in 0..4 {
                    // The contact forces act on the train: -dq/du stiffens, -dq/dv damps.
                    k[(dofs[i], dofs[j])] -= (fu[i] - fm[i]) / (2.0 * step);
                    c[(dofs[i], dofs[j])] -= (fv[i] - base[i]) / 1e-6;
                }
            }
        }
        Linearised { m: self.model.m.clone(), c, k }
    }
}
