//! The vehicle solver: a consist of CRH2 cars running at constant speed over the rails.
//!
//! Input: rail displacement and velocity under each wheel. Output: the Hertzian contact force
//! of each wheel on its rail and the wheel positions. Each trial solves the Newmark step with
//! the nonlinear contact by Newton's method; a trial with `dt = 0` is the static equilibrium
//! under gravity (the static start: no transient from dropping the train on the rails).

use nalgebra::{DMatrix, DVector};
use tttz_node::history::History;
use tttz_node::{delegate_history, Solver, SolverError};
use tttz_numerics::sparse::State;
use tttz_protocol::ports::*;
use tttz_protocol::{CheckReport, NodeInfo, PortSpec, Setup};

use crate::crh2::{Crh2Section, TrainModel, CAR_DOFS};
use crate::irregularity::{Irregularity, IrregularitySection};

/// Newton on the contact: relative tolerance on the displacement update, and the tangent that
/// keeps the Jacobian regular for a wheel out of contact (N/m, far below the Hertz stiffness).
const NEWTON_TOLERANCE: f64 = 1e-12;
const NEWTON_MAX: usize = 60;
const LIFT_OFF_TANGENT: f64 = 1.0e5;

pub struct Train {
    section: Crh2Section,
    model: TrainModel,
    irregularity: Irregularity,
    dt: f64,
    history: History<State>,
    forces: Vec<f64>,
    /// `K + c0 M + c1 C`, the Newmark step matrix (the step is fixed).
    k_eff: DMatrix<f64>,
    /// Simulated time of the run, s.
    duration: f64,
}

/// The checked plan of a train: its section, the x range its wheels cover over the run (with
/// a metre to spare), and what the setup will cost.
struct Plan {
    section: Crh2Section,
    x_range: (f64, f64),
    dofs: usize,
    memory_bytes: u64,
    setup_seconds: f64,
}

impl Plan {
    /// Everything `Check` and `Setup` refuse, before anything is built.
    fn new(setup: &Setup) -> Result<Self, SolverError> {
        let section = Crh2Section::parse(&setup.section)?;
        let x_range = wheel_range(&section, setup.duration);
        let (points, grid_bytes, seconds) = section.irregularity.cost(x_range.0, x_range.1);
        let mut grid_bytes = grid_bytes;
        if let IrregularitySection::Csv { path } = &section.irregularity {
            grid_bytes += 16 * Irregularity::from_csv(path, "vehicle.irregularity.path")?.len() as u64;
        }
        if let Some(path) = &section.settlement_irregularity {
            grid_bytes += 32 * Irregularity::from_csv(path, "vehicle.settlement_irregularity")?.len() as u64;
        }
        if points > crate::irregularity::MAX_GRID as f64 {
            return Err(SolverError::config(
                "vehicle.irregularity",
                format!("the sample would have {points:.3e} points over the {:.0} m the wheels cover (speed {} m/s for {} s): at most {}; check vehicle.speed and min_wavelength", x_range.1 - x_range.0, section.speed, setup.duration, crate::irregularity::MAX_GRID),
            ));
        }
        let dofs = CAR_DOFS * section.consist.len();
        let steps = if setup.dt > 0.0 { (setup.duration / setup.dt).ceil() + 1.0 } else { 1.0 };
        let series = (3 + 8 + 4) * section.consist.len();
        let memory_bytes = (6 * 8 * dofs * dofs) as u64 + grid_bytes + (8.0 * steps * (series + 1) as f64) as u64 + tttz_node::section::PROCESS_BYTES;
        tttz_node::section::fits_in_memory("vehicle", || format!("train of {} cars over {:.0} m", section.consist.len(), x_range.1 - x_range.0), memory_bytes as f64, None)?;
        Ok(Plan { section, x_range, dofs, memory_bytes, setup_seconds: seconds })
    }
}

/// The x range the wheels cover over a run of `duration`, with a metre to spare, m.
pub fn wheel_range(section: &Crh2Section, duration: f64) -> (f64, f64) {
    let (first, last) = crate::crh2::wheel_span(section);
    (last - 1.0, first + section.speed * duration + 1.0)
}

/// `Check` of `model = "crh2_vertical"` (and the vertical part of `"crh2"`'s).
pub fn check(setup: &Setup) -> Result<CheckReport, SolverError> {
    let plan = Plan::new(setup)?;
    let model = TrainModel::new(&plan.section, setup.dt.max(1e-12))?;
    let (inputs, outputs) = ports(&plan.section, &model, setup.duration);
    Ok(CheckReport {
        model: "crh2_vertical".into(),
        dofs: plan.dofs,
        memory_bytes: plan.memory_bytes,
        setup_seconds: Some(plan.setup_seconds),
        inputs,
        outputs,
        interface_keys: Some(vec![]),
        notes: vec![format!("{} cars ({}), {} wheels, {} m/s; the wheels cover x = {:.1} to {:.1} m", plan.section.consist.len(), plan.section.consist.join(", "), model.wheels.len(), plan.section.speed, plan.x_range.0 + 1.0, plan.x_range.1 - 1.0)],
    })
}

/// The train's ports: `wheel_rail_force` with each wheel's contact point at t = 0,
/// `wheel_position` with it at the end of the run (PROTOCOL.md: where the track checks that
/// the wheels stay on its rails).
fn ports(section: &Crh2Section, model: &TrainModel, duration: f64) -> (Vec<PortSpec>, Vec<PortSpec>) {
    let nw = model.wheels.len();
    let at = |t: f64| model.wheels.iter().map(|w| [w.x0 + section.speed * t, if w.rail == 0 { -section.contact_half_spacing } else { section.contact_half_spacing }, 0.0]).collect();
    let inputs = vec![PortSpec::new(RAIL_DISPLACEMENT, nw), PortSpec::new(RAIL_VELOCITY, nw)];
    let outputs = vec![
        PortSpec { points: at(0.0), ..PortSpec::new(WHEEL_RAIL_FORCE, nw) },
        PortSpec { points: at(duration), ..PortSpec::new(WHEEL_POSITION, nw) },
    ];
    (inputs, outputs)
}

impl Train {
    pub fn new(setup: &Setup) -> Result<Self, SolverError> {
        let Plan { section, x_range: (x_first, x_last), .. } = Plan::new(setup)?;
        let model = TrainModel::new(&section, setup.dt.max(1e-12))?;
        let mut irregularity = Irregularity::new(&section.irregularity, x_first, x_last)?;
        if let Some(path) = &section.settlement_irregularity {
            let settled = Irregularity::from_csv(path, "vehicle.settlement_irregularity")?;
            irregularity = irregularity.plus(&settled, x_first, x_last);
        }
        let nw = model.wheels.len();
        let mut names = Vec::new();
        for car in 0..section.consist.len() {
            for part in ["body", "front_bogie", "rear_bogie"] {
                names.push((format!("car{car}_{part}_acc"), "m/s2".to_string()));
            }
        }
        for i in 0..nw {
            names.push((format!("wheel{i}_{}_force", if i % 2 == 0 { "left" } else { "right" }), "N".to_string()));
        }
        for j in 0..4 * section.consist.len() {
            names.push((format!("wheelset{j}_acc"), "m/s2".to_string()));
        }
        let zeros = vec![0.0; names.len()];
        // The cars are not coupled (no couplers in the model), so the contact Newton solves car
        // by car (17 x 17 blocks instead of one 17 n-square matrix): an invariant of
        // `TrainModel`, asserted here once.
        let c = &model.coefficients;
        let k_eff = &model.k + &model.m * c.c0 + &model.c * c.c1;
        for (i, j) in (0..k_eff.nrows()).flat_map(|i| (0..k_eff.ncols()).map(move |j| (i, j))) {
            let coupled = [&model.k, &model.m, &model.c].iter().any(|a| a[(i, j)] != 0.0);
            assert!(i / CAR_DOFS == j / CAR_DOFS || !coupled, "TrainModel couples DOFs {i} and {j} of different cars");
        }
        Ok(Train {
            k_eff,
            history: History::new(State::zeros(model.m.nrows()), names, zeros),
            forces: vec![0.0; nw],
            dt: setup.dt,
            duration: setup.duration,
            irregularity,
            model,
            section,
        })
    }

    fn position(&self, i: usize, t: f64) -> f64 {
        self.model.wheels[i].x0 + self.section.speed * t
    }

    /// Solve `A u + Σ P_i(e_i·u - r_i) e_i = b` for u (Newton), starting from `u`.
    fn newton(&self, a: &DMatrix<f64>, b: &DVector<f64>, rail: &[f64], u: &mut DVector<f64>, t: f64) -> Result<Vec<f64>, SolverError> {
        let mut forces = vec![0.0; self.model.wheels.len()];
        for iteration in 0..NEWTON_MAX {
            let mut jac = a.clone();
            let mut res = a * &*u - b;
            for (i, w) in self.model.wheels.iter().enumerate() {
                let delta: f64 = w.weights.iter().map(|(d, c)| c * u[*d]).sum::<f64>() - rail[i];
                let (p, dp) = w.hertz.force(delta);
                forces[i] = p;
                let tangent = if delta > 0.0 { dp } else { LIFT_OFF_TANGENT };
                for &(di, ci) in &w.weights {
                    res[di] += p * ci;
                    for &(dj, cj) in &w.weights {
                        jac[(di, dj)] += tangent * ci * cj;
                    }
                }
            }
            let mut du = DVector::zeros(res.len());
            for o in (0..res.len()).step_by(CAR_DOFS) {
                let block = jac.view((o, o), (CAR_DOFS, CAR_DOFS)).clone_owned();
                let d = block.lu().solve(&res.rows(o, CAR_DOFS).clone_owned()).ok_or(SolverError::Singular { what: "the wheel-rail contact Newton", t })?;
                du.rows_mut(o, CAR_DOFS).copy_from(&d);
            }
            *u -= &du;
            if du.amax() <= NEWTON_TOLERANCE * u.amax().max(1e-6) {
                return Ok(forces);
            }
            if iteration + 1 == NEWTON_MAX {
                return Err(SolverError::NotConverged { what: "the wheel-rail contact Newton", t, detail: format!("last update {:.3e} m after {NEWTON_MAX} iterations", du.amax()) });
            }
        }
        unreachable!("the loop returns")
    }

    fn sample(&self, s: &State, forces: &[f64]) -> Vec<f64> {
        let mut v = Vec::new();
        for car in 0..self.section.consist.len() {
            let o = car * CAR_DOFS;
            v.push(s.a[o]);
            v.push(s.a[o + 3]);
            v.push(s.a[o + 6]);
        }
        v.extend_from_slice(forces);
        // Wheelset bounce accelerations, after the forces (earlier columns keep their places).
        for car in 0..self.section.consist.len() {
            for w in 0..4 {
                v.push(s.a[car * CAR_DOFS + 9 + 2 * w]);
            }
        }
        v
    }

    /// Total static wheel load of the consist, N (for checks).
    pub fn weight(&self) -> f64 {
        (0..self.section.consist.len()).map(|i| self.section.car(i).mass()).sum::<f64>() * self.section.gravity
    }
}

impl Solver for Train {
    fn info(&self) -> NodeInfo {
        let nw = self.model.wheels.len();
        let mut initial_output = vec![0.0; 2 * nw];
        for i in 0..nw {
            initial_output[nw + i] = self.position(i, 0.0);
        }
        let (inputs, outputs) = ports(&self.section, &self.model, self.duration);
        NodeInfo {
            model: "crh2_vertical".into(),
            dofs: self.model.m.nrows(),
            inputs,
            outputs,
            initial_output,
            notes: vec![format!("{} cars ({}), {} wheels, {} m/s", self.section.consist.len(), self.section.consist.join(", "), nw, self.section.speed)],
        }
    }

    fn trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError> {
        let nw = self.model.wheels.len();
        let rail: Vec<f64> = (0..nw)
            .map(|i| input[i] + self.irregularity.at(self.model.wheels[i].rail, self.position(i, t)))
            .collect();
        let m = &self.model;
        let s0 = self.history.current();
        let mut u = DVector::from_column_slice(&s0.u);
        let mut fault = None;
        let state = if dt == 0.0 {
            // Static: K u + contact = gravity, from the statically determinate solution of a
            // symmetric car on a level rail (every wheel in contact) as the first guess.
            let g = self.section.gravity;
            for car in 0..self.section.consist.len() {
                let p = self.section.car(car);
                let o = car * CAR_DOFS;
                let wheel_rail: f64 = (0..8).map(|i| rail[car * 8 + i]).sum::<f64>() / 8.0;
                let z_w = wheel_rail + m.wheels[car * 8].hertz.compression(p.mass() * g / 8.0);
                let z_b = z_w + (p.body_mass / 2.0 + p.bogie_mass) * g / 4.0 / p.primary_stiffness;
                let z_c = z_b + p.body_mass * g / 4.0 / p.secondary_stiffness;
                u[o] = z_c;
                u[o + 3] = z_b;
                u[o + 6] = z_b;
                for w in 0..4 {
                    u[o + 9 + 2 * w] = z_w;
                }
            }
            let forces = self.newton(&m.k, &m.gravity, &rail, &mut u, t)?;
            self.forces = forces;
            let n = u.len();
            State { u: u.as_slice().to_vec(), v: vec![0.0; n], a: vec![0.0; n] }
        } else {
            if (dt - self.dt).abs() > 1e-9 * self.dt {
                return Err(SolverError::StepSize { model: "vehicle", set_up: self.dt, asked: dt });
            }
            let k = &m.coefficients;
            let (u0, v0, a0) = (DVector::from_column_slice(&s0.u), DVector::from_column_slice(&s0.v), DVector::from_column_slice(&s0.a));
            let rhs = &m.gravity + &m.m * (&u0 * k.c0 + &v0 * k.c2 + &a0 * k.c3) + &m.c * (&u0 * k.c1 + &v0 * k.c4 + &a0 * k.c5);
            let forces = self.newton(&self.k_eff, &rhs, &rail, &mut u, t)?;
            fault = self.check_divergence(&forces, t).err();
            self.forces = forces;
            let mut s1 = State { u: u.as_slice().to_vec(), v: vec![0.0; u.len()], a: vec![0.0; u.len()] };
            for i in 0..u.len() {
                let (v, a) = k.update(s0.u[i], s0.v[i], s0.a[i], s1.u[i]);
                s1.v[i] = v;
                s1.a[i] = a;
            }
            s1
        };
        output[..nw].copy_from_slice(&self.forces);
        for i in 0..nw {
            output[nw + i] = self.position(i, t);
        }
        let sample = self.sample(&state, &self.forces);
        *self.history.trial_mut() = state;
        self.history.set_trial(t, sample);
        if let Some(fault) = fault {
            self.history.set_trial_fault(fault);
        }
        Ok(())
    }

    delegate_history!(history);
}

impl Train {
    /// A clear error instead of results that have lost all meaning.
    fn check_divergence(&self, forces: &[f64], t: f64) -> Result<(), SolverError> {
        let ratio = self.section.divergence_force_ratio;
        for (i, &f) in forces.iter().enumerate() {
            let car = i / 8;
            let static_load = self.section.car(car).mass() * self.section.gravity / 8.0;
            if f > ratio * static_load {
                return Err(SolverError::Diverged {
                    t,
                    reason: format!("wheel {i} (car {car}) carries {f:.0} N, more than {ratio} times its static load of {static_load:.0} N (vehicle.divergence_force_ratio); a smaller run.dt_r or run.n_tm, or a softer interfaces.support_stiffness_per_area, may help"),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(section: &str) -> Setup {
        Setup {
            dt: 1e-4,
            dt_r: 1e-4,
            n_tm: 1,
            duration: 0.1,
            model: "crh2".into(),
            section: section.into(),
            interfaces: String::new(),
            upstream: vec![],
        }
    }

    #[test]
    fn static_wheel_loads_equal_the_car_weights() {
        let mut train = Train::new(&setup("irregularity = { kind = \"none\" }\n")).unwrap();
        let nw = train.model.wheels.len();
        assert_eq!(nw, 24);
        let mut out = vec![0.0; 2 * nw];
        train.trial(0.0, 0.0, &vec![0.0; 2 * nw], &mut out).unwrap();
        let total: f64 = out[..nw].iter().sum();
        let weight = train.weight();
        println!("static wheel loads: total {total:.1} N, consist weight {weight:.1} N");
        assert!((total - weight).abs() < 1e-3 * weight, "total {total} vs weight {weight}");
        // Per car, and symmetric between left and right.
        for car in 0..3 {
            let car_sum: f64 = out[car * 8..car * 8 + 8].iter().sum();
            let w = train.section.car(car).mass() * 9.81;
            assert!((car_sum - w).abs() < 1e-3 * w, "car {car}: {car_sum} vs {w}");
        }
        assert!((out[0] - out[1]).abs() < 1e-6 * out[0]);
    }

    #[test]
    fn at_rest_on_a_rigid_smooth_rail_the_train_stays_in_equilibrium() {
        let mut train = Train::new(&setup("irregularity = { kind = \"none\" }\n")).unwrap();
        let nw = train.model.wheels.len();
        let mut out = vec![0.0; 2 * nw];
        let rail = vec![0.0; 2 * nw];
        train.trial(0.0, 0.0, &rail, &mut out).unwrap();
        let f0 = out[0];
        train.commit().unwrap();
        for i in 1..=200 {
            train.trial(i as f64 * 1e-4, 1e-4, &rail, &mut out).unwrap();
            train.commit().unwrap();
        }
        assert!((out[0] - f0).abs() < 1e-6 * f0, "force drifted from {f0} to {}", out[0]);
        assert!(train.history.current().a[0].abs() < 1e-9);
    }

    /// One motor car committed at static equilibrium on a smooth rigid rail: the train, its
    /// wheel count and an output buffer.
    fn motor_car_at_rest() -> (Train, usize, Vec<f64>) {
        let mut train = Train::new(&setup("irregularity = { kind = \"none\" }\nconsist = [\"motor\"]\n")).unwrap();
        let nw = train.model.wheels.len();
        let mut out = vec![0.0; 2 * nw];
        train.trial(0.0, 0.0, &vec![0.0; 2 * nw], &mut out).unwrap();
        train.commit().unwrap();
        (train, nw, out)
    }

    /// A rail that jumps up by 5 cm under a wheel (what a diverging scheme feeds the vehicle)
    /// ends the run with an error naming the wheel and the setting, not with numbers.
    #[test]
    fn absurd_contact_force_is_reported_as_divergence() {
        let (mut train, nw, mut out) = motor_car_at_rest();
        let mut rail = vec![0.0; 2 * nw];
        rail[0] = -5e-2;
        // A wild iterate of a coupling iteration is not yet a divergence: accepting it is.
        train.trial(1e-4, 1e-4, &rail, &mut out).unwrap();
        let e = train.accept().unwrap_err().to_string();
        assert!(e.contains("diverged") && e.contains("wheel 0") && e.contains("divergence_force_ratio"), "{e}");
    }

    #[test]
    fn wheel_lifts_off_when_the_rail_drops_away() {
        let (mut train, nw, mut out) = motor_car_at_rest();
        // The left rail under the first wheel drops 5 mm at once: that wheel loses contact.
        let mut rail = vec![0.0; 2 * nw];
        rail[0] = 5e-3;
        train.trial(1e-4, 1e-4, &rail, &mut out).unwrap();
        assert_eq!(out[0], 0.0);
        assert!(out[1] > 0.0);
    }
}
