//! The multi-time-step co-simulation of the paper's Algorithm 2.
//!
//! Vehicle and track advance together with dt_R; the soil advances with dt_Z = N_TM dt_R. One
//! *window* spans one soil step, from the common instant t0 to t1 = t0 + dt_Z:
//!
//! 1. predict the soil interface state at t1 (`x`, linear extrapolation of the last two);
//! 2. march vehicle and track through the N_TM sub-steps of the window, with the soil interface
//!    interpolated linearly between its committed value at t0 and `x` (Algorithm 2, the
//!    `mod(n_Z, N_TM) != 0` branch); at every sub-step iterate the wheel-rail contact to
//!    convergence (vehicle and track trial steps in turn);
//! 3. step the soil to t1 with the track interface state at t1, which gives `H(x)`;
//! 4. if `x` and `H(x)` agree (absolute-or-relative test on the interface displacement) commit
//!    all three; otherwise roll vehicle and track back to t0, let the coupling scheme choose
//!    the next `x` and repeat from 2 (Algorithm 2 (iii), with Gauss-Seidel, Aitken or IQN-ILS).
//!
//! With N_TM = 1 and converged interfaces this is the monolithic Newmark solution of the
//! coupled system, which is what `tests/` checks.
//!
//! With `run.static_start` a static window comes first: the same iterations with `dt = 0`
//! trials at t = 0, so the run starts from the static equilibrium of the coupled system under
//! the loads of t = 0 (no transient from dropping the train on the track).

use std::time::{Duration, Instant};

use tttz_protocol::Role;

use crate::coupling::convergence::Residual;
use crate::coupling::{Accelerator, Convergence, CouplingSettings, IterationStats, OnDivergence, Scaling};
use crate::error::RunError;
use crate::scenario::Scenario;
use crate::subsystem::Subsystem;
use crate::supervisor::INTERRUPTED;
use crate::wiring::{shared_ports, weights, Plan};

/// How much a track-soil pass shrinks the residual, about (IQN-ILS on the default case:
/// 0.05-0.07 per pass, measured with `TTTZ_LOG=orchestrator=debug`): the contact's forcing
/// term assumes this.
const CONTRACTION: f64 = 0.05;

/// The nodes one run couples. Vehicle, soil and settlement are optional.
pub struct Graph<'a> {
    pub vehicle: Option<&'a mut dyn Subsystem>,
    pub track: &'a mut dyn Subsystem,
    pub soil: Option<&'a mut dyn Subsystem>,
    pub settlement: Option<&'a mut dyn Subsystem>,
}

/// What the master reports after every committed window.
pub struct WindowReport<'a> {
    pub window: usize,
    pub t: f64,
    /// Soil solves in this window (1 when the first prediction was good enough).
    pub iterations: usize,
    pub residual: Residual,
    pub converged: bool,
    /// Contact iterations of this window's sub-steps: sum over all passes and largest.
    pub contact_iterations: usize,
    pub contact_max: usize,
    pub contact_solves: usize,
    /// The committed soil interface state at `t` (layout of [`Master::soil_interface_ports`]).
    pub soil_interface: &'a [f64],
    /// The committed wheel-rail forces at `t`.
    pub contact_force: &'a [f64],
}

/// Receives every committed window (writes results as the run goes).
pub trait Observer {
    fn window(&mut self, report: &WindowReport) -> Result<(), RunError>;
}

/// Totals of a run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct MarchStats {
    pub windows: usize,
    pub track_soil: IterationStats,
    pub contact: IterationStats,
    /// Wall time spent in each node's calls (trial round trips included).
    pub node_seconds: Vec<(Role, f64)>,
    /// Wall time of the march (static start and windows) and of the static start alone.
    pub wall_seconds: f64,
    pub static_start_seconds: f64,
    /// Set by the run after the march: a study's settle and rest, and collecting the records.
    pub settle_and_rest_seconds: f64,
    pub finish_seconds: f64,
}

struct Interface {
    settings: CouplingSettings,
    accelerator: Box<dyn Accelerator>,
    /// The fallback scheme's accelerator and whether the current instant runs on it.
    fallback: Option<Box<dyn Accelerator>>,
    on_fallback: bool,
    ranges: Vec<std::ops::Range<usize>>,
    /// The current instant's first iterate (where a fallback starts again).
    start: Vec<f64>,
    convergence: Convergence,
    scaling: Scaling,
    scaled: [Vec<f64>; 3],
}

/// The entry range of each port in an interface vector laid out as `ports`.
fn port_ranges(ports: &[tttz_protocol::PortSpec]) -> Vec<std::ops::Range<usize>> {
    let mut start = 0;
    ports
        .iter()
        .map(|p| {
            start += p.len;
            start - p.len..start
        })
        .collect()
}

impl Interface {
    fn new(settings: CouplingSettings, ports: &[tttz_protocol::PortSpec], dt: f64) -> Self {
        let (w, tested) = weights(ports, dt);
        let n = w.len();
        let ranges = port_ranges(ports);
        Interface {
            settings,
            accelerator: settings.build(&ranges),
            fallback: settings.build_fallback(&ranges),
            on_fallback: false,
            ranges,
            start: vec![0.0; n],
            convergence: Convergence { relative: settings.tolerance, absolute: settings.absolute_tolerance, tested },
            scaling: Scaling { weights: w },
            scaled: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
        }
    }

    /// The next iterate from `x` and `x_tilde`, in place of `x`.
    fn advance(&mut self, x: &mut [f64], x_tilde: &[f64]) {
        let [xs, xts, next] = &mut self.scaled;
        self.scaling.scale(x, xs);
        self.scaling.scale(x_tilde, xts);
        match (&mut self.fallback, self.on_fallback) {
            (Some(f), true) => f.next(xs, xts, next),
            _ => self.accelerator.next(xs, xts, next),
        }
        self.scaling.unscale(next, x);
    }

    /// An instant starts at `x`.
    fn begin(&mut self, x: &[f64]) {
        self.on_fallback = false;
        self.start.copy_from_slice(x);
        self.accelerator.begin();
    }

    /// The instant did not converge: if there is a fallback scheme it takes over from the
    /// instant's first iterate (returned in `x`), and the primary scheme starts afresh at the
    /// next instant (its learned state misled it). False: no fallback left.
    fn fall_back(&mut self, x: &mut [f64]) -> bool {
        if self.on_fallback {
            return false;
        }
        let Some(f) = self.fallback.as_mut() else { return false };
        self.on_fallback = true;
        f.begin();
        x.copy_from_slice(&self.start);
        self.accelerator = self.settings.build(&self.ranges);
        true
    }

    /// The instant converged (or was given up).
    fn end(&mut self) {
        match (&mut self.fallback, self.on_fallback) {
            (Some(f), true) => f.end(),
            _ => self.accelerator.end(),
        }
    }
}

/// The time marching of one run.
pub struct Master<'s> {
    scenario: &'s Scenario,
    soil_interface_ports: Vec<tttz_protocol::PortSpec>,
    contact_ports: Vec<tttz_protocol::PortSpec>,
}

#[derive(Default)]
struct Plans {
    vehicle_to_f: Plan,
    f_to_track: Plan,
    track_to_vehicle: Plan,
    soil_to_x: Plan,
    x_to_track: Plan,
    track_to_soil: Plan,
    soil_to_settlement: Plan,
}

#[derive(Default)]
struct Clock {
    per_role: [Duration; 4],
}

impl Clock {
    fn time<T>(&mut self, role: Role, f: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let r = f();
        self.per_role[role as usize] += start.elapsed();
        r
    }
}

impl<'s> Master<'s> {
    pub fn new(scenario: &'s Scenario, graph: &Graph) -> Self {
        let track_inputs = &graph.track.info().inputs;
        let soil_interface_ports = graph
            .soil
            .as_ref()
            .map(|s| shared_ports(&s.info().outputs, track_inputs))
            .unwrap_or_default();
        let contact_ports =
            graph.vehicle.as_ref().map(|v| shared_ports(&v.info().outputs, track_inputs)).unwrap_or_default();
        Master { scenario, soil_interface_ports, contact_ports }
    }

    /// Layout of the soil interface vector the track-soil iteration works on.
    pub fn soil_interface_ports(&self) -> &[tttz_protocol::PortSpec] {
        &self.soil_interface_ports
    }

    pub fn contact_ports(&self) -> &[tttz_protocol::PortSpec] {
        &self.contact_ports
    }

    fn plans(&self, g: &Graph) -> Result<Plans, RunError> {
        let track = ("track node", g.track.info().inputs.as_slice());
        let track_out = ("track node", g.track.info().outputs.as_slice());
        let x = ("soil interface", self.soil_interface_ports.as_slice());
        let f = ("contact interface", self.contact_ports.as_slice());
        let mut p = Plans::default();
        if let Some(v) = &g.vehicle {
            let vo = ("vehicle node", v.info().outputs.as_slice());
            p.vehicle_to_f = Plan::between(vo, f)?;
            p.f_to_track = Plan::between(f, track)?;
            p.track_to_vehicle = Plan::between(track_out, ("vehicle node", v.info().inputs.as_slice()))?;
        }
        if let Some(s) = &g.soil {
            let so = ("soil node", s.info().outputs.as_slice());
            p.soil_to_x = Plan::between(so, x)?;
            p.x_to_track = Plan::between(x, track)?;
            p.track_to_soil = Plan::between(track_out, ("soil node", s.info().inputs.as_slice()))?;
            if let Some(st) = &g.settlement {
                p.soil_to_settlement = Plan::between(so, ("settlement node", st.info().inputs.as_slice()))?;
            }
        }
        Ok(p)
    }

    /// Run all windows of the scenario.
    pub fn march(&self, g: &mut Graph, observer: &mut dyn Observer) -> Result<MarchStats, RunError> {
        let started = Instant::now();
        let sc = self.scenario;
        let (n_tm, dt_r, dt_z) = (sc.n_tm as usize, sc.dt_r, sc.dt_z());
        let plans = self.plans(g)?;
        let mut clock = Clock::default();
        let mut stats = MarchStats::default();

        let nx: usize = self.soil_interface_ports.iter().map(|p| p.len).sum();
        let nf: usize = self.contact_ports.iter().map(|p| p.len).sum();
        let mut ts = Interface::new(sc.track_soil, &self.soil_interface_ports, dt_z);
        let mut contact = Interface::new(sc.contact, &self.contact_ports, dt_r);

        // Committed interface states at t0 and one window before; initial values from setup.
        let mut x0 = vec![0.0; nx];
        let mut f_last = vec![0.0; nf];
        if let Some(s) = &g.soil {
            plans.soil_to_x.apply(&s.info().initial_output, &mut x0);
        }
        if let Some(v) = &g.vehicle {
            plans.vehicle_to_f.apply(&v.info().initial_output, &mut f_last);
        }
        let mut x_prev = x0.clone();
        // Contact forces: converged at each sub-step of the last pass over the window (the
        // next pass starts from them), and at the sub-step before the current one.
        let mut f_pass = vec![vec![0.0; nf]; n_tm.max(1)];
        let mut f_before = f_last.clone();
        let mut x = vec![0.0; nx];
        let mut x_tilde = vec![0.0; nx];
        let mut x_sub = vec![0.0; nx];
        let mut f_tilde = vec![0.0; nf];
        let mut track_in = vec![0.0; g.track.info().input_len()];
        let mut track_out = vec![0.0; g.track.info().output_len()];
        let mut vehicle_in = vec![0.0; g.vehicle.as_ref().map_or(0, |v| v.info().input_len())];
        let mut soil_in = vec![0.0; g.soil.as_ref().map_or(0, |s| s.info().input_len())];
        let mut soil_out = vec![0.0; g.soil.as_ref().map_or(0, |s| s.info().output_len())];
        let mut settlement_in = vec![0.0; g.settlement.as_ref().map_or(0, |s| s.info().input_len())];
        let mut first_residual = 1.0;

        // Window -1 is the static start (every node at rest under the loads of t = 0), then
        // the regular windows.
        let first = if sc.static_start { -1i64 } else { 0 };
        for wi in first..sc.windows as i64 {
            if INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst) {
                return Err(RunError::Interrupted);
            }
            let is_static = wi < 0;
            let w = wi.max(0) as usize;
            let (t0, t1, n_sub, h_r, h_z) = if is_static {
                (0.0, 0.0, 1, 0.0, 0.0)
            } else {
                (w as f64 * dt_z, (w + 1) as f64 * dt_z, n_tm, dt_r, dt_z)
            };
            let step0 = if is_static { 0 } else { (w * n_tm) as u64 };
            let soil_step = if is_static { 0 } else { w as u64 + 1 };
            for i in 0..nx {
                x[i] = if is_static { x0[i] } else { 2.0 * x0[i] - x_prev[i] };
            }
            ts.accelerator.begin();
            let f_window_start = f_last.clone();
            let (mut iterations, mut converged) = (0, g.soil.is_none());
            let mut residual = Residual { norm: 0.0, reference: 0.0 };
            let (mut c_sum, mut c_max, mut c_solves) = (0, 0, 0);
            // The residual this pass is expected to leave, for the contact's forcing term: the
            // last pass's times the usual contraction (the first pass: the last window's first).
            let tight = contact.convergence.relative;
            let mut expected = first_residual;
            let mut loose;
            loop {
                iterations += 1;
                contact.convergence.relative = if is_static || ts.settings.contact_forcing == 0.0 || g.soil.is_none() {
                    tight
                } else {
                    tight.max(ts.settings.contact_forcing * expected)
                };
                loose = contact.convergence.relative > tight;
                if iterations > 1 {
                    if let Some(v) = g.vehicle.as_deref_mut() {
                        clock.time(Role::Vehicle, || v.rollback(step0, t0))?;
                    }
                    clock.time(Role::Track, || g.track.rollback(step0, t0))?;
                }
                for j in 1..=n_sub {
                    let step = if is_static { 0 } else { step0 + j as u64 };
                    let t = t0 + j as f64 * h_r;
                    let s = j as f64 / n_sub as f64;
                    for i in 0..nx {
                        x_sub[i] = x0[i] + (x[i] - x0[i]) * s;
                    }
                    plans.x_to_track.apply(&x_sub, &mut track_in);
                    // Initial contact forces: the previous pass's at this sub-step, else the
                    // linear extrapolation of the last two sub-steps.
                    if iterations > 1 {
                        f_last.copy_from_slice(&f_pass[j - 1]);
                    } else {
                        for (f, b) in f_last.iter_mut().zip(&mut f_before) {
                            let last = *f;
                            if !is_static && step > 1 {
                                *f = 2.0 * last - *b;
                            }
                            *b = last;
                        }
                    }
                    let k = self.contact_step(g, &plans, &mut contact, &mut clock, step, t, h_r, &mut f_last, &mut f_tilde, &mut track_in, &mut track_out, &mut vehicle_in, &mut stats)?;
                    c_sum += k;
                    c_max = c_max.max(k);
                    f_pass[j - 1].copy_from_slice(&f_last);
                    c_solves += 1;
                    if j < n_sub {
                        if let Some(v) = g.vehicle.as_deref_mut() {
                            clock.time(Role::Vehicle, || v.accept(step, t))?;
                        }
                        clock.time(Role::Track, || g.track.accept(step, t))?;
                    }
                }
                let Some(soil) = g.soil.as_deref_mut() else { break };
                plans.track_to_soil.apply(&track_out, &mut soil_in);
                let out = clock.time(Role::Soil, || soil.trial(soil_step, t1, h_z, &soil_in))?;
                soil_out.copy_from_slice(out);
                plans.soil_to_x.apply(&soil_out, &mut x_tilde);
                residual = ts.convergence.residual(&x, &x_tilde);
                tracing::debug!(window = wi, iterations, relative = residual.relative(), loose, "track-soil residual");
                if iterations == 1 && !is_static {
                    first_residual = residual.relative();
                }
                expected = residual.relative() * CONTRACTION;
                if ts.convergence.is_converged(residual) {
                    if loose {
                        // Run this interface state again with the contact at its tolerance.
                        expected = 0.0;
                        continue;
                    }
                    converged = true;
                    break;
                }
                if iterations >= ts.settings.max_iterations {
                    if ts.settings.on_divergence == OnDivergence::Error || !residual.norm.is_finite() {
                        return Err(RunError::NotConverged {
                            interface: "track-soil",
                            t: t1,
                            iterations,
                            residual: residual.norm,
                            relative: residual.relative(),
                        });
                    }
                    tracing::warn!(t = t1, iterations, residual = residual.norm, "track-soil interface did not converge; going on");
                    break;
                }
                ts.advance(&mut x, &x_tilde);
            }
            ts.accelerator.end();
            contact.convergence.relative = tight;
            stats.track_soil.record(iterations, converged);
            // The force one sub-step before the window's end, for the next extrapolation.
            f_before.copy_from_slice(if n_sub >= 2 { &f_pass[n_sub - 2] } else { &f_window_start });

            let step1 = step0 + if is_static { 0 } else { n_sub as u64 };
            if let Some(v) = g.vehicle.as_deref_mut() {
                clock.time(Role::Vehicle, || v.commit(step1, t1))?;
            }
            clock.time(Role::Track, || g.track.commit(step1, t1))?;
            if let Some(soil) = g.soil.as_deref_mut() {
                clock.time(Role::Soil, || soil.commit(soil_step, t1))?;
                x_prev.copy_from_slice(if is_static { &x_tilde } else { &x0 });
                x0.copy_from_slice(&x_tilde);
            }
            if let Some(st) = g.settlement.as_deref_mut() {
                plans.soil_to_settlement.apply(&soil_out, &mut settlement_in);
                clock.time(Role::Settlement, || -> Result<(), RunError> {
                    st.trial(soil_step, t1, h_z, &settlement_in)?;
                    st.commit(soil_step, t1)
                })?;
            }
            if !is_static {
                stats.windows += 1;
            }
            observer.window(&WindowReport {
                window: if is_static { 0 } else { w + 1 },
                t: t1,
                iterations,
                residual,
                converged,
                contact_iterations: c_sum,
                contact_max: c_max,
                contact_solves: c_solves,
                soil_interface: &x0,
                contact_force: &f_last,
            })?;
            if is_static {
                stats.static_start_seconds = started.elapsed().as_secs_f64();
            }
        }
        stats.wall_seconds = started.elapsed().as_secs_f64();
        stats.node_seconds = [Role::Vehicle, Role::Track, Role::Soil, Role::Settlement]
            .into_iter()
            .map(|r| (r, clock.per_role[r as usize].as_secs_f64()))
            .collect();
        Ok(stats)
    }

    /// One vehicle-track step at `t`: iterate the wheel-rail forces to convergence. Leaves both
    /// nodes with a pending trial and `track_out` with the track's output. Returns the number of
    /// track solves.
    #[allow(clippy::too_many_arguments)]
    fn contact_step(
        &self,
        g: &mut Graph,
        plans: &Plans,
        contact: &mut Interface,
        clock: &mut Clock,
        step: u64,
        t: f64,
        dt: f64,
        f: &mut Vec<f64>,
        f_tilde: &mut [f64],
        track_in: &mut [f64],
        track_out: &mut [f64],
        vehicle_in: &mut [f64],
        stats: &mut MarchStats,
    ) -> Result<usize, RunError> {
        let Some(vehicle) = g.vehicle.as_deref_mut() else {
            let out = clock.time(Role::Track, || g.track.trial(step, t, dt, track_in))?;
            track_out.copy_from_slice(out);
            return Ok(1);
        };
        contact.begin(f);
        let (mut k, mut before_fallback) = (0, 0);
        loop {
            k += 1;
            plans.f_to_track.apply(f, track_in);
            let out = clock.time(Role::Track, || g.track.trial(step, t, dt, track_in))?;
            track_out.copy_from_slice(out);
            plans.track_to_vehicle.apply(track_out, vehicle_in);
            let out = clock.time(Role::Vehicle, || vehicle.trial(step, t, dt, vehicle_in))?;
            plans.vehicle_to_f.apply(out, f_tilde);
            let r = contact.convergence.residual(f, f_tilde);
            let done = contact.convergence.is_converged(r);
            if !done && k >= contact.settings.max_iterations && contact.fall_back(f) {
                tracing::warn!(t, iterations = k, relative = r.relative(), fallback = ?contact.settings.fallback, "contact did not converge; the step starts again with the fallback scheme");
                stats.contact.fallbacks += 1;
                before_fallback = k;
                k = 0;
                continue;
            }
            if done || k >= contact.settings.max_iterations {
                let k = k + before_fallback;
                if !done && (contact.settings.on_divergence == OnDivergence::Error || !r.norm.is_finite()) {
                    return Err(RunError::NotConverged {
                        interface: "wheel-rail contact",
                        t,
                        iterations: k,
                        residual: r.norm,
                        relative: r.relative(),
                    });
                }
                if !done {
                    tracing::warn!(t, iterations = k, residual = r.norm, "contact did not converge; going on");
                }
                contact.end();
                stats.contact.record(k, done);
                f.copy_from_slice(f_tilde);
                return Ok(k);
            }
            contact.advance(f, f_tilde);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::{Fallback, Scheme};

    /// A contact whose fixed-point gain is -3 (the spatial car's lateral contact, see
    /// `block_broyden`): undamped Gauss-Seidel diverges; the fallback, Aitken, takes over from
    /// the instant's first iterate and converges; the next instant starts on the primary again.
    #[test]
    fn a_diverging_instant_starts_again_on_the_fallback_scheme() {
        let n = 4;
        let settings = CouplingSettings { scheme: Scheme::GaussSeidel, fallback: Fallback::Aitken, max_iterations: 20, ..CouplingSettings::contact_default() };
        let ports = [tttz_protocol::PortSpec::new(tttz_protocol::ports::WHEEL_RAIL_FORCE, n)];
        let mut interface = Interface::new(settings, &ports, 2e-4);
        let b: Vec<f64> = (0..n).map(|i| 7e4 + 1e3 * i as f64).collect();
        let h = |x: &[f64]| -> Vec<f64> { x.iter().zip(&b).map(|(x, b)| b - 3.0 * x).collect() };
        let exact: Vec<f64> = b.iter().map(|b| b / 4.0).collect();
        for instant in 0..2 {
            let start: Vec<f64> = exact.iter().map(|e| e * 1.01).collect();
            let mut x = start.clone();
            interface.begin(&x);
            let (mut k, mut fell_back) = (0, false);
            loop {
                k += 1;
                let xt = h(&x);
                if interface.convergence.is_converged(interface.convergence.residual(&x, &xt)) {
                    x = xt;
                    break;
                }
                if k >= settings.max_iterations {
                    assert!(interface.fall_back(&mut x), "instant {instant}: a fallback is there once");
                    assert_eq!(x, start, "the fallback starts from the instant's first iterate");
                    assert!(!interface.fall_back(&mut x.clone()), "and only once per instant");
                    fell_back = true;
                    k = 0;
                    continue;
                }
                interface.advance(&mut x, &xt);
            }
            interface.end();
            assert!(fell_back, "instant {instant}: Gauss-Seidel with a gain of -3 cannot converge");
            assert!(k < settings.max_iterations, "Aitken took {k}");
            for (a, e) in x.iter().zip(&exact) {
                assert!((a - e).abs() <= 1e-6 * e, "{a} against {e}");
            }
        }
    }
}
