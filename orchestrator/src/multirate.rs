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
//! In the code: [`Master::march`] loops over the windows; a `Marcher` holds what the windows
//! share, the committed interface state at `t0` (`Committed`, changed only by the commit) apart
//! from the buffers the passes overwrite (`Scratch`), with one method per step: `predict` (1),
//! `pass_vehicle_track` (2, with `contact_step` per sub-step), `step_soil` (3), `iterate` (the
//! passes and the test of 4) and `commit`.
//!
//! With `[coupling.track_soil] jacobian = "probed"` the first regular window first probes the
//! track-soil Jacobian with the wheel-rail forces held (`precondition`), and every scheme then
//! iterates the map it preconditions ([`crate::coupling::preconditioner`]).
//!
//! With `run.static_start` a static window comes first: the same iterations with `dt = 0`
//! trials at t = 0, so the run starts from the static equilibrium of the coupled system under
//! the loads of t = 0 (no transient from dropping the train on the track).

use std::time::{Duration, Instant};

use tttz_protocol::Role;

use crate::coupling::convergence::Residual;
use crate::coupling::preconditioner::{JacobianModel, Preconditioner, Void};
use crate::coupling::warm_start::{KeptStaticStart, StaticStartFiles};
use crate::coupling::{Accelerator, Convergence, CouplingSettings, IterationStats, Jacobian, OnDivergence};
use crate::error::RunError;
use crate::scenario::Scenario;
use crate::subsystem::Subsystem;
use crate::supervisor::INTERRUPTED;
use crate::wiring::{shared_ports, weights, Plan};

/// How much a track-soil pass shrinks the residual, about (IQN-ILS on the default case:
/// 0.05-0.07 per pass, measured with `TTTZ_LOG=orchestrator=debug`): the contact's forcing
/// term assumes this.
const CONTRACTION: f64 = 0.05;
/// The same with the probed Jacobian (`jacobian = "probed"`): a tight pass shrinks the residual
/// 1e-4 times (the quick passage: 0.06 -> 5e-6 -> 1.5e-9), so the contact is almost tight from
/// the second pass on. Measured on the quick passage's first 0.3 s, track solves per sub-step
/// and instant (passes times contact iterations): 9.51 with 0.05, 9.59 with 1e-2, 8.76 with 1e-3.
const CONTRACTION_PRECONDITIONED: f64 = 1e-3;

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
    /// The probed track-soil Jacobian (`jacobian = "probed"`): its iterated entries (0: none)
    /// and the wall time of its probes (or of reading it from a study's cache).
    pub jacobian_seconds: f64,
    pub jacobian_entries: usize,
    /// The entries probed this run (all of them, those near the voids that changed, or 0 when
    /// the model was read).
    pub jacobian_probed_entries: usize,
    /// The fraction of `(I - J0)⁻¹ - I` a pass applies (`jacobian_drop_tolerance`).
    pub jacobian_kept_fraction: f64,
    /// Track-soil iterations of the static start, and whether it started from the last
    /// passage's (`[study] reuse_static_start`).
    pub static_start_iterations: usize,
    pub static_start_warm: bool,
    pub finish_seconds: f64,
}

struct Interface {
    settings: CouplingSettings,
    accelerator: Box<dyn Accelerator>,
    /// The fallback scheme's accelerator and whether the current instant runs on it.
    fallback: Option<Box<dyn Accelerator>>,
    on_fallback: bool,
    /// The accelerators' port ranges, in the vector of iterated entries.
    ranges: Vec<std::ops::Range<usize>>,
    /// The entries the schemes iterate ([`crate::wiring::iterated`]); the others (positions)
    /// take the latest image.
    iterated: Vec<usize>,
    /// The current instant's first iterate (where a fallback starts again).
    start: Vec<f64>,
    convergence: Convergence,
    /// The scaling weight of each iterated entry.
    weights: Vec<f64>,
    /// Scaled iterate, image and next iterate of the iterated entries.
    scaled: [Vec<f64>; 3],
    /// `(I - J0)⁻¹` of a probed Jacobian model, once there is one: the schemes then iterate
    /// the preconditioned map ([`Preconditioner`]).
    preconditioner: Option<Preconditioner>,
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
        let all = port_ranges(ports);
        let iterated: Vec<usize> = ports.iter().zip(&all).filter(|(p, _)| crate::wiring::iterated(p)).flat_map(|(_, r)| r.clone()).collect();
        let ranges = port_ranges(&ports.iter().filter(|p| crate::wiring::iterated(p)).cloned().collect::<Vec<_>>());
        let weights = iterated.iter().map(|&i| w[i]).collect();
        let m = iterated.len();
        Interface {
            settings,
            accelerator: settings.build(&ranges),
            fallback: settings.build_fallback(&ranges),
            on_fallback: false,
            ranges,
            iterated,
            start: vec![0.0; n],
            convergence: Convergence { relative: settings.tolerance, absolute: settings.absolute_tolerance, tested },
            weights,
            scaled: [vec![0.0; m], vec![0.0; m], vec![0.0; m]],
            preconditioner: None,
        }
    }

    /// The next iterate from `x` and `x_tilde`, in place of `x`: the scheme's for the iterated
    /// entries, the image for the others.
    fn advance(&mut self, x: &mut [f64], x_tilde: &[f64]) {
        let [xs, xts, next] = &mut self.scaled;
        let w = &self.weights;
        for (k, &i) in self.iterated.iter().enumerate() {
            xs[k] = x[i];
            xts[k] = x_tilde[i];
        }
        if let Some(p) = &mut self.preconditioner {
            p.apply(xs, xts);
        }
        for ((a, b), wk) in xs.iter_mut().zip(xts.iter_mut()).zip(w) {
            *a *= wk;
            *b *= wk;
        }
        match (&mut self.fallback, self.on_fallback) {
            (Some(f), true) => f.next(xs, xts, next),
            _ => self.accelerator.next(xs, xts, next),
        }
        x.copy_from_slice(x_tilde);
        for (k, &i) in self.iterated.iter().enumerate() {
            x[i] = next[k] / w[k];
        }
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
        // The iterated entries start again; the positions are the latest images already.
        for &i in &self.iterated {
            x[i] = self.start[i];
        }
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
        let mut m = Marcher::new(self, g)?;
        // Window -1 is the static start (every node at rest under the loads of t = 0), then
        // the regular windows.
        let first = if sc.static_start { -1i64 } else { 0 };
        for wi in first..sc.windows as i64 {
            if INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst) {
                return Err(RunError::Interrupted);
            }
            let w = Window::new(sc, wi);
            m.predict(&w);
            let passes = m.iterate(g, &w)?;
            m.commit(g, &w)?;
            if !w.is_static {
                m.stats.windows += 1;
            }
            observer.window(&WindowReport {
                window: if w.is_static { 0 } else { wi as usize + 1 },
                t: w.t1,
                iterations: passes.iterations,
                residual: passes.residual,
                converged: passes.converged,
                contact_iterations: passes.contact_sum,
                contact_max: passes.contact_max,
                contact_solves: passes.contact_solves,
                soil_interface: &m.committed.x0,
                contact_force: &m.committed.f_last,
            })?;
            if w.is_static {
                m.stats.static_start_seconds = started.elapsed().as_secs_f64();
                m.stats.static_start_iterations = passes.iterations;
                if passes.converged {
                    m.keep_static_start();
                }
                tracing::info!(iterations = passes.iterations, warm = m.stats.static_start_warm, seconds = m.stats.static_start_seconds, "static start");
            }
        }
        let mut stats = m.stats;
        stats.wall_seconds = started.elapsed().as_secs_f64();
        stats.node_seconds = [Role::Vehicle, Role::Track, Role::Soil, Role::Settlement]
            .into_iter()
            .map(|r| (r, m.clock.per_role[r as usize].as_secs_f64()))
            .collect();
        Ok(stats)
    }
}

/// One coupling window of Algorithm 2: from the common instant `t0` to `t1` in `n_sub`
/// vehicle-track steps of `h_r` and one soil step of `h_z` (the static start: one `dt = 0`
/// trial of each at t = 0).
struct Window {
    is_static: bool,
    t0: f64,
    t1: f64,
    n_sub: usize,
    h_r: f64,
    h_z: f64,
    /// The vehicle-track step number at `t0`, and the soil's step number at `t1`.
    step0: u64,
    soil_step: u64,
}

impl Window {
    fn new(sc: &Scenario, wi: i64) -> Self {
        if wi < 0 {
            return Window { is_static: true, t0: 0.0, t1: 0.0, n_sub: 1, h_r: 0.0, h_z: 0.0, step0: 0, soil_step: 0 };
        }
        let (w, n_tm) = (wi as usize, sc.n_tm as usize);
        let dt_z = sc.dt_z();
        Window { is_static: false, t0: w as f64 * dt_z, t1: (w + 1) as f64 * dt_z, n_sub: n_tm, h_r: sc.dt_r, h_z: dt_z, step0: (w * n_tm) as u64, soil_step: w as u64 + 1 }
    }

    /// Vehicle-track step number and time of sub-step `j` (1-based).
    fn sub_step(&self, j: usize) -> (u64, f64) {
        (if self.is_static { 0 } else { self.step0 + j as u64 }, self.t0 + j as f64 * self.h_r)
    }
}

/// The interface state committed at the last common instant: what the next window starts
/// from. Changed only by [`Marcher::commit`].
struct Committed {
    /// The soil interface state at `t0` and one window before (for the prediction).
    x0: Vec<f64>,
    x_prev: Vec<f64>,
    /// The wheel-rail forces of the last vehicle-track step and of the one before it.
    f_last: Vec<f64>,
    f_before: Vec<f64>,
    /// The relative track-soil residual of the last window's first pass (the contact's
    /// forcing term starts from it).
    first_residual: f64,
}

/// Buffers the passes over a window overwrite.
struct Scratch {
    /// The soil interface iterate at `t1`, its image `H(x)`, and its value at a sub-step.
    x: Vec<f64>,
    x_tilde: Vec<f64>,
    x_sub: Vec<f64>,
    /// The contact forces of the current iteration's image.
    f_tilde: Vec<f64>,
    /// The contact forces converged at each sub-step of the last pass over the window (the
    /// next pass starts from them), and at the window's start.
    f_pass: Vec<Vec<f64>>,
    f_window_start: Vec<f64>,
    track_in: Vec<f64>,
    track_out: Vec<f64>,
    vehicle_in: Vec<f64>,
    soil_in: Vec<f64>,
    soil_out: Vec<f64>,
    settlement_in: Vec<f64>,
}

/// What the passes over one window did.
struct Passes {
    /// Soil solves (1 when the prediction was good enough) and the last residual.
    iterations: usize,
    residual: Residual,
    converged: bool,
    /// Contact iterations of the window's vehicle-track steps over all passes: sum, largest,
    /// and how many steps were iterated.
    contact_sum: usize,
    contact_max: usize,
    contact_solves: usize,
}

/// The state of one run's time marching: the port plans, both interfaces' iterations, the
/// committed state and the scratch buffers, and the run's counters.
struct Marcher {
    plans: Plans,
    ts: Interface,
    contact: Interface,
    committed: Committed,
    scratch: Scratch,
    clock: Clock,
    stats: MarchStats,
    /// Whether the track-soil Jacobian model has been probed or read (once per run), and
    /// where it is kept with the key of the interface it belongs to.
    jacobian_probed: bool,
    jacobian_cache: Option<(std::path::PathBuf, u64)>,
    /// x of each iterated soil interface entry, m ([`JacobianModel::columns_near_changed_voids`]).
    entry_x: Vec<f64>,
    /// Where the static start is read from and kept, with the key of the interface it belongs
    /// to (`[study] reuse_static_start`, [`crate::coupling::warm_start`]).
    static_start: Option<(StaticStartFiles, u64)>,
}

/// What a probed track-soil Jacobian depends on: the steps, the interface springs, the soil
/// (not the folder of its setup) and the track without the voids under it (a study's passages
/// differ by them, and the model is probed again near those that change) and the number of
/// iterated entries.
fn jacobian_key(sc: &Scenario, entries: usize) -> u64 {
    use std::hash::{Hash, Hasher};
    // SipHash with fixed keys: the same key from run to run of one build.
    #[allow(deprecated)]
    let mut h = std::hash::SipHasher::new();
    (sc.dt_r.to_bits(), sc.n_tm, entries, &sc.interfaces).hash(&mut h);
    for node in &sc.nodes {
        let section = match node.role {
            // Where the soil keeps its setup is not what it is (a moved study keeps its model).
            Role::Soil => {
                let mut t: toml::Table = toml::from_str(&node.section).unwrap_or_default();
                t.remove("setup_cache");
                toml::to_string(&t).unwrap_or_default()
            }
            Role::Track => {
                let mut t: toml::Table = toml::from_str(&node.section).unwrap_or_default();
                if let Some(toml::Value::Table(support)) = t.get_mut("support") {
                    support.remove("voids");
                    if support.is_empty() {
                        t.remove("support");
                    }
                }
                toml::to_string(&t).unwrap_or_default()
            }
            _ => continue,
        };
        (node.role as u8, &node.model, section).hash(&mut h);
    }
    h.finish()
}

/// The track's support points without contact (voids) as `[x, y]`, m: the entries of its
/// support port whose area is 0 where its area in contact is not (protocol version 3).
fn track_voids(track: &tttz_protocol::NodeInfo) -> Vec<Void> {
    let Some(port) = track.outputs.iter().find(|p| p.support_areas.len() == p.len && p.areas.len() == p.len && p.points.len() == p.len) else {
        return Vec::new();
    };
    (0..port.len).filter(|&i| port.areas[i] == 0.0 && port.support_areas[i] > 0.0).map(|i| [port.points[i][0], port.points[i][1]]).collect()
}

/// The x along the track of each iterated entry of the soil interface, m (NaN where its port
/// gives no points).
fn entry_x(ports: &[tttz_protocol::PortSpec]) -> Vec<f64> {
    ports
        .iter()
        .filter(|p| crate::wiring::iterated(p))
        .flat_map(|p| (0..p.len).map(move |i| if p.points.len() == p.len { p.points[i][0] } else { f64::NAN }))
        .collect()
}

impl Marcher {
    fn new(master: &Master, g: &Graph) -> Result<Self, RunError> {
        let sc = master.scenario;
        let plans = master.plans(g)?;
        let nx: usize = master.soil_interface_ports.iter().map(|p| p.len).sum();
        let nf: usize = master.contact_ports.iter().map(|p| p.len).sum();
        let entries = master.soil_interface_ports.iter().filter(|p| crate::wiring::iterated(p)).map(|p| p.len).sum();
        // The Jacobian model and the static start belong to the same interface.
        let key = jacobian_key(sc, entries);
        // Committed interface states at t = 0 from the nodes' setup.
        let mut x0 = vec![0.0; nx];
        let mut f_last = vec![0.0; nf];
        if let Some(s) = &g.soil {
            plans.soil_to_x.apply(&s.info().initial_output, &mut x0);
        }
        if let Some(v) = &g.vehicle {
            plans.vehicle_to_f.apply(&v.info().initial_output, &mut f_last);
        }
        let len = |s: Option<&&mut dyn Subsystem>, input: bool| s.map_or(0, |s| if input { s.info().input_len() } else { s.info().output_len() });
        let scratch = Scratch {
            x: vec![0.0; nx],
            x_tilde: vec![0.0; nx],
            x_sub: vec![0.0; nx],
            f_tilde: vec![0.0; nf],
            f_pass: vec![vec![0.0; nf]; (sc.n_tm as usize).max(1)],
            f_window_start: vec![0.0; nf],
            track_in: vec![0.0; g.track.info().input_len()],
            track_out: vec![0.0; g.track.info().output_len()],
            vehicle_in: vec![0.0; len(g.vehicle.as_ref(), true)],
            soil_in: vec![0.0; len(g.soil.as_ref(), true)],
            soil_out: vec![0.0; len(g.soil.as_ref(), false)],
            settlement_in: vec![0.0; len(g.settlement.as_ref(), true)],
        };
        Ok(Marcher {
            plans,
            ts: Interface::new(sc.track_soil, &master.soil_interface_ports, sc.dt_z()),
            contact: Interface::new(sc.contact, &master.contact_ports, sc.dt_r),
            committed: Committed { x_prev: x0.clone(), x0, f_before: f_last.clone(), f_last, first_residual: 1.0 },
            scratch,
            clock: Clock::default(),
            stats: MarchStats::default(),
            jacobian_probed: false,
            entry_x: entry_x(&master.soil_interface_ports),
            jacobian_cache: sc.jacobian_cache.clone().map(|p| (p, key)),
            static_start: sc.static_start_files.clone().map(|f| (f, key)),
        })
    }

    /// Step 1: predict the soil interface state at `t1`, linearly from the last two
    /// committed ones (at the static start: the setup's, or the last passage's converged
    /// one, whose secant pairs then seed the scheme).
    fn predict(&mut self, w: &Window) {
        let c = &self.committed;
        for ((x, x0), xp) in self.scratch.x.iter_mut().zip(&c.x0).zip(&c.x_prev) {
            *x = if w.is_static { *x0 } else { 2.0 * x0 - xp };
        }
        if w.is_static {
            let kept = self.static_start.as_ref().and_then(|(f, key)| KeptStaticStart::load(f.from.as_deref()?, *key, self.ts.iterated.len()));
            if let Some(kept) = kept {
                for (&i, &xk) in self.ts.iterated.iter().zip(&kept.x) {
                    self.scratch.x[i] = xk;
                }
                self.ts.accelerator.seed(kept.pairs);
                self.stats.static_start_warm = true;
            }
        }
    }

    /// Keep the converged static start for the next passage (`static_start.to`). Only the
    /// primary scheme's pairs: a fallback's instant left it afresh.
    fn keep_static_start(&self) {
        let Some((files, key)) = &self.static_start else { return };
        let x = self.ts.iterated.iter().map(|&i| self.committed.x0[i]).collect();
        let pairs = if self.ts.on_fallback { Vec::new() } else { self.ts.accelerator.carried() };
        if let Err(e) = KeptStaticStart::new(*key, x, pairs).save(&files.to) {
            tracing::warn!(path = %files.to.display(), %e, "the static start could not be kept for the next passage");
        }
    }

    /// Steps 2-4, passes until the soil's image of the track agrees with the iterate.
    fn iterate(&mut self, g: &mut Graph, w: &Window) -> Result<Passes, RunError> {
        if self.ts.settings.jacobian == Jacobian::Probed && !self.jacobian_probed && !w.is_static && g.soil.is_some() {
            self.precondition(g, w)?;
        }
        self.ts.begin(&self.scratch.x);
        self.scratch.f_window_start.copy_from_slice(&self.committed.f_last);
        let mut p = Passes { iterations: 0, residual: Residual { norm: 0.0, reference: 0.0 }, converged: g.soil.is_none(), contact_sum: 0, contact_max: 0, contact_solves: 0 };
        // The residual this pass is expected to leave, for the contact's forcing term: the
        // last pass's times the usual contraction (the first pass: the last window's first).
        let tight = self.contact.convergence.relative;
        let mut expected = self.committed.first_residual;
        loop {
            p.iterations += 1;
            let forcing = self.ts.settings.contact_forcing;
            self.contact.convergence.relative = if w.is_static || forcing == 0.0 || g.soil.is_none() { tight } else { tight.max(forcing * expected) };
            let loose = self.contact.convergence.relative > tight;
            if p.iterations > 1 {
                self.roll_back(g, w)?;
            }
            self.pass_vehicle_track(g, w, p.iterations == 1, &mut p)?;
            let Some(residual) = self.step_soil(g, w)? else { break };
            p.residual = residual;
            tracing::debug!(t = w.t1, iterations = p.iterations, relative = residual.relative(), loose, "track-soil residual");
            if p.iterations == 1 && !w.is_static {
                self.committed.first_residual = residual.relative();
            }
            expected = residual.relative() * if self.ts.preconditioner.is_some() { CONTRACTION_PRECONDITIONED } else { CONTRACTION };
            if self.ts.convergence.is_converged(residual) {
                if loose {
                    // Run this interface state again with the contact at its tolerance.
                    expected = 0.0;
                    continue;
                }
                p.converged = true;
                break;
            }
            if p.iterations >= self.ts.settings.max_iterations {
                if self.ts.settings.on_divergence == OnDivergence::Error || !residual.norm.is_finite() {
                    return Err(RunError::NotConverged { interface: "track-soil", t: w.t1, iterations: p.iterations, residual: residual.norm, relative: residual.relative() });
                }
                tracing::warn!(t = w.t1, iterations = p.iterations, residual = residual.norm, "track-soil interface did not converge; going on");
                break;
            }
            self.ts.advance(&mut self.scratch.x, &self.scratch.x_tilde);
        }
        self.ts.end();
        self.contact.convergence.relative = tight;
        self.stats.track_soil.record(p.iterations, p.converged);
        Ok(p)
    }

    /// The track-soil Jacobian model `J0 = dH/dx` at this window's prediction with the
    /// wheel-rail forces held at the last committed ones, as the interface's preconditioner:
    /// one pass of the track's sub-steps and one soil trial per iterated entry. Track and soil
    /// are linear at a fixed step (up to the voids' contact, which the small probe keeps), so
    /// the difference quotients are the derivatives, and the model holds for the whole run;
    /// what it leaves out is the wheels' response, which the scheme's secants learn. Leaves
    /// the track rolled back to `t0` (the window's first pass starts there).
    fn precondition(&mut self, g: &mut Graph, w: &Window) -> Result<(), RunError> {
        /// Probe of an entry, as a fraction of the largest scaled iterated entry (a velocity
        /// entry's probe is the same over `dt/2`): large against the soil's single-precision
        /// rounding of a step (3e-7 of its increment, itself a few per cent of the state), and
        /// exact for any size as long as no void under the track opens or closes. An interface
        /// at rest is probed by 1e-9 of its unit (m or N).
        const PROBE: f64 = 1e-3;
        let started = Instant::now();
        let iterated = self.ts.iterated.clone();
        let weights = self.ts.weights.clone();
        let m = iterated.len();
        self.jacobian_probed = true;
        let voids = track_voids(g.track.info());
        let radius = self.ts.settings.jacobian_void_radius;
        let kept = self.jacobian_cache.as_ref().and_then(|(path, key)| JacobianModel::load(path, *key, m, self.ts.settings.jacobian_drop_tolerance));
        // Which columns to probe: none if the kept model's voids are these, those near the
        // voids that changed, or all without a kept model.
        let (mut model, columns) = match kept {
            Some((model, p)) => {
                let columns = if radius > 0.0 { model.columns_near_changed_voids(&self.entry_x, &voids, radius) } else { Vec::new() };
                if columns.is_empty() {
                    self.stats.jacobian_kept_fraction = p.kept_fraction();
                    self.ts.preconditioner = Some(p);
                    self.stats.jacobian_seconds = started.elapsed().as_secs_f64();
                    self.stats.jacobian_entries = m;
                    tracing::info!(entries = m, kept = self.stats.jacobian_kept_fraction, seconds = self.stats.jacobian_seconds, "track-soil Jacobian read from the study's cache");
                    return Ok(());
                }
                (model, columns)
            }
            None => (JacobianModel::unprobed(m), (0..m).collect()),
        };
        let full = columns.len() == m;
        let mut x = self.scratch.x.clone();
        let scale = iterated.iter().zip(&weights).map(|(&i, wk)| (x[i] * wk).abs()).fold(0.0, f64::max);
        let probe = if scale > 0.0 { PROBE * scale } else { 1e-9 };
        let base = self.probe_image(g, w, &x)?;
        // A port whose entries, all probed at once, leave the image as it was has zero
        // columns (the soil velocities when the track-soil contact has no damping): its
        // entries are not probed one by one (and their columns, zero, not again).
        let mut probed = vec![true; m];
        if full {
            for range in self.ts.ranges.clone() {
                for k in range.clone() {
                    x[iterated[k]] += probe / weights[k];
                }
                let image = self.probe_image(g, w, &x)?;
                for k in range.clone() {
                    x[iterated[k]] = self.scratch.x[iterated[k]];
                }
                if image == base {
                    probed[range].fill(false);
                }
            }
        }
        let mut column = vec![0.0; m];
        let mut probes = 0;
        for &k in &columns {
            if !probed[k] {
                continue;
            }
            let i = iterated[k];
            let h = probe / weights[k];
            let x_i = x[i];
            x[i] = x_i + h;
            let image = self.probe_image(g, w, &x)?;
            x[i] = x_i;
            for (c, &ir) in column.iter_mut().zip(&iterated) {
                *c = (image[ir] - base[ir]) / h;
            }
            model.set_column(k, &column);
            probes += 1;
        }
        self.clock.time(Role::Track, || g.track.rollback(w.step0, w.t0))?;
        model.set_voids(voids);
        self.ts.preconditioner = model.preconditioner(self.ts.settings.jacobian_drop_tolerance);
        if let (Some((path, key)), Some(p)) = (&self.jacobian_cache, &self.ts.preconditioner) {
            let saved = path.parent().map_or(Ok(()), std::fs::create_dir_all).and_then(|_| model.save(p, path, *key));
            if let Err(e) = saved {
                tracing::warn!(path = %path.display(), %e, "the probed track-soil Jacobian could not be kept for the next passages");
            }
        }
        self.stats.jacobian_seconds = started.elapsed().as_secs_f64();
        self.stats.jacobian_probed_entries = probes;
        match &self.ts.preconditioner {
            Some(p) => {
                self.stats.jacobian_entries = m;
                self.stats.jacobian_kept_fraction = p.kept_fraction();
                let what = if full { "track-soil Jacobian probed" } else { "track-soil Jacobian probed again near the voids that changed" };
                tracing::info!(entries = m, probed = probes, voids = model.voids().len(), kept = p.kept_fraction(), seconds = self.stats.jacobian_seconds, "{what}");
            }
            None => tracing::warn!(entries = m, "the probed track-soil Jacobian leaves I - J0 singular; the interface iterates without it"),
        }
        Ok(())
    }

    /// The soil's image `H(x)` of one track pass over the window with the wheel-rail forces
    /// held (the probes of [`Marcher::precondition`]).
    fn probe_image(&mut self, g: &mut Graph, w: &Window, x: &[f64]) -> Result<Vec<f64>, RunError> {
        self.clock.time(Role::Track, || g.track.rollback(w.step0, w.t0))?;
        let sc = &mut self.scratch;
        self.plans.f_to_track.apply(&self.committed.f_last, &mut sc.track_in);
        for j in 1..=w.n_sub {
            let (step, t) = w.sub_step(j);
            let s = j as f64 / w.n_sub as f64;
            for ((xs, x0), xi) in sc.x_sub.iter_mut().zip(&self.committed.x0).zip(x) {
                *xs = x0 + (xi - x0) * s;
            }
            self.plans.x_to_track.apply(&sc.x_sub, &mut sc.track_in);
            let out = self.clock.time(Role::Track, || g.track.trial(step, t, w.h_r, &sc.track_in))?;
            sc.track_out.copy_from_slice(out);
            if j < w.n_sub {
                self.clock.time(Role::Track, || g.track.accept(step, t))?;
            }
        }
        let soil = g.soil.as_deref_mut().expect("probed with a soil node");
        self.plans.track_to_soil.apply(&sc.track_out, &mut sc.soil_in);
        let out = self.clock.time(Role::Soil, || soil.trial(w.soil_step, w.t1, w.h_z, &sc.soil_in))?;
        let mut image = vec![0.0; x.len()];
        self.plans.soil_to_x.apply(out, &mut image);
        Ok(image)
    }

    /// Back to `t0` for another pass.
    fn roll_back(&mut self, g: &mut Graph, w: &Window) -> Result<(), RunError> {
        if let Some(v) = g.vehicle.as_deref_mut() {
            self.clock.time(Role::Vehicle, || v.rollback(w.step0, w.t0))?;
        }
        self.clock.time(Role::Track, || g.track.rollback(w.step0, w.t0))
    }

    /// Step 2: vehicle and track through the window's sub-steps, the soil interface
    /// interpolated linearly between its committed value at `t0` and the iterate at `t1`
    /// (Algorithm 2's `mod(n_Z, N_TM) != 0` branch), the contact converged at each.
    fn pass_vehicle_track(&mut self, g: &mut Graph, w: &Window, first_pass: bool, p: &mut Passes) -> Result<(), RunError> {
        for j in 1..=w.n_sub {
            let (step, t) = w.sub_step(j);
            let s = j as f64 / w.n_sub as f64;
            let sc = &mut self.scratch;
            for ((xs, x0), x) in sc.x_sub.iter_mut().zip(&self.committed.x0).zip(&sc.x) {
                *xs = x0 + (x - x0) * s;
            }
            self.plans.x_to_track.apply(&sc.x_sub, &mut sc.track_in);
            // Initial contact forces: the previous pass's at this sub-step, else the linear
            // extrapolation of the last two sub-steps.
            let c = &mut self.committed;
            if !first_pass {
                c.f_last.copy_from_slice(&sc.f_pass[j - 1]);
            } else {
                for (f, b) in c.f_last.iter_mut().zip(&mut c.f_before) {
                    let last = *f;
                    if !w.is_static && step > 1 {
                        *f = 2.0 * last - *b;
                    }
                    *b = last;
                }
            }
            let k = self.contact_step(g, step, t, w.h_r)?;
            p.contact_sum += k;
            p.contact_max = p.contact_max.max(k);
            p.contact_solves += 1;
            self.scratch.f_pass[j - 1].copy_from_slice(&self.committed.f_last);
            if j < w.n_sub {
                if let Some(v) = g.vehicle.as_deref_mut() {
                    self.clock.time(Role::Vehicle, || v.accept(step, t))?;
                }
                self.clock.time(Role::Track, || g.track.accept(step, t))?;
            }
        }
        Ok(())
    }

    /// Step 3: the soil's trial step to `t1` with the track's interface state there; its
    /// image `H(x)` in `x_tilde` and the residual. None without a soil node.
    fn step_soil(&mut self, g: &mut Graph, w: &Window) -> Result<Option<Residual>, RunError> {
        let Some(soil) = g.soil.as_deref_mut() else { return Ok(None) };
        let sc = &mut self.scratch;
        self.plans.track_to_soil.apply(&sc.track_out, &mut sc.soil_in);
        let out = self.clock.time(Role::Soil, || soil.trial(w.soil_step, w.t1, w.h_z, &sc.soil_in))?;
        sc.soil_out.copy_from_slice(out);
        self.plans.soil_to_x.apply(&sc.soil_out, &mut sc.x_tilde);
        Ok(Some(self.ts.convergence.residual(&sc.x, &sc.x_tilde)))
    }

    /// Step 4 once converged: commit every node at `t1` and take the window's interface state
    /// as the committed one; the settlement node records the soil's stresses.
    fn commit(&mut self, g: &mut Graph, w: &Window) -> Result<(), RunError> {
        let sc = &self.scratch;
        let c = &mut self.committed;
        // The force one sub-step before the window's end, for the next extrapolation.
        c.f_before.copy_from_slice(if w.n_sub >= 2 { &sc.f_pass[w.n_sub - 2] } else { &sc.f_window_start });
        let step1 = w.step0 + if w.is_static { 0 } else { w.n_sub as u64 };
        if let Some(v) = g.vehicle.as_deref_mut() {
            self.clock.time(Role::Vehicle, || v.commit(step1, w.t1))?;
        }
        self.clock.time(Role::Track, || g.track.commit(step1, w.t1))?;
        if let Some(soil) = g.soil.as_deref_mut() {
            self.clock.time(Role::Soil, || soil.commit(w.soil_step, w.t1))?;
            if w.is_static {
                c.x_prev.copy_from_slice(&sc.x_tilde);
            } else {
                c.x_prev.copy_from_slice(&c.x0);
            }
            c.x0.copy_from_slice(&sc.x_tilde);
        }
        if let Some(st) = g.settlement.as_deref_mut() {
            let sc = &mut self.scratch;
            self.plans.soil_to_settlement.apply(&sc.soil_out, &mut sc.settlement_in);
            self.clock.time(Role::Settlement, || -> Result<(), RunError> {
                st.trial(w.soil_step, w.t1, w.h_z, &sc.settlement_in)?;
                st.commit(w.soil_step, w.t1)
            })?;
        }
        Ok(())
    }

    /// One vehicle-track step at `t`: iterate the wheel-rail forces (`committed.f_last`, the
    /// starting guess in, the converged forces out) to convergence. Leaves both nodes with a
    /// pending trial and `track_out` with the track's output. Returns the number of track
    /// solves.
    fn contact_step(&mut self, g: &mut Graph, step: u64, t: f64, dt: f64) -> Result<usize, RunError> {
        let (plans, contact, clock, stats) = (&self.plans, &mut self.contact, &mut self.clock, &mut self.stats);
        let sc = &mut self.scratch;
        let f = &mut self.committed.f_last;
        let Some(vehicle) = g.vehicle.as_deref_mut() else {
            let out = clock.time(Role::Track, || g.track.trial(step, t, dt, &sc.track_in))?;
            sc.track_out.copy_from_slice(out);
            return Ok(1);
        };
        contact.begin(f);
        let (mut k, mut before_fallback) = (0, 0);
        loop {
            k += 1;
            plans.f_to_track.apply(f, &mut sc.track_in);
            let out = clock.time(Role::Track, || g.track.trial(step, t, dt, &sc.track_in))?;
            sc.track_out.copy_from_slice(out);
            plans.track_to_vehicle.apply(&sc.track_out, &mut sc.vehicle_in);
            let out = clock.time(Role::Vehicle, || vehicle.trial(step, t, dt, &sc.vehicle_in))?;
            plans.vehicle_to_f.apply(out, &mut sc.f_tilde);
            let r = contact.convergence.residual(f, &sc.f_tilde);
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
                    return Err(RunError::NotConverged { interface: "wheel-rail contact", t, iterations: k, residual: r.norm, relative: r.relative() });
                }
                if !done {
                    tracing::warn!(t, iterations = k, residual = r.norm, "contact did not converge; going on");
                }
                contact.end();
                stats.contact.record(k, done);
                f.copy_from_slice(&sc.f_tilde);
                return Ok(k);
            }
            contact.advance(f, &sc.f_tilde);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::{Fallback, Scheme};

    /// The wheels' positions are not iterated: every iterate carries the vehicle's latest
    /// positions, so an accelerator cannot move a wheel off its rail. A contact of four wheels
    /// on a rail that ends at x = 10 m (off it: no rail deflection), gain -3 on it, the train
    /// moving 0.4 m per instant: every iterate's positions equal their image and every
    /// instant converges to the exact force on the rail, also the instants the first iterate's
    /// stale positions would put a wheel past the rail's end.
    #[test]
    fn positions_pass_through_and_the_contact_converges_on_the_rail() {
        let n = 4;
        let ports = [tttz_protocol::PortSpec::new(tttz_protocol::ports::WHEEL_RAIL_FORCE, n), tttz_protocol::PortSpec::new(tttz_protocol::ports::WHEEL_POSITION, n)];
        // Relaxed (a user's choice): a scheme that iterated the positions would leave them
        // behind their image.
        let settings = CouplingSettings { relaxation: 0.5, ..CouplingSettings::contact_default() };
        let mut interface = Interface::new(settings, &ports, 2e-4);
        let (load, gain, rail_end) = (7e4, 3.0, 10.0);
        // The vehicle's forces from the iterate: the rail under a wheel deflects with the force
        // on it (the gain) if the track has the wheel on it.
        let image = |x: &[f64], at: &[f64]| -> Vec<f64> {
            let mut y = vec![0.0; 2 * n];
            for i in 0..n {
                let on_rail = x[n + i] <= rail_end;
                y[i] = load * (1.0 + 0.01 * i as f64) - if on_rail { gain * (x[i] - load / 4.0) } else { 0.0 };
                y[n + i] = at[i];
            }
            y
        };
        let mut x: Vec<f64> = (0..2 * n).map(|i| if i < n { load } else { -2.5 * (i - n) as f64 }).collect();
        for instant in 1..=20 {
            let at: Vec<f64> = (0..n).map(|i| 0.4 * instant as f64 - 2.5 * i as f64).collect();
            interface.begin(&x);
            let mut k = 0;
            let xt = loop {
                k += 1;
                let xt = image(&x, &at);
                if interface.convergence.is_converged(interface.convergence.residual(&x, &xt)) {
                    break xt;
                }
                assert!(k < 100, "instant {instant}: no convergence");
                interface.advance(&mut x, &xt);
                assert_eq!(&x[n..], &at[..], "instant {instant}, iteration {k}: the positions are the image's");
            };
            interface.end();
            for i in 0..n {
                // On the rail: f = b - g (f - load/4), so f = (b + g load/4) / (1 + g).
                let b = load * (1.0 + 0.01 * i as f64);
                let exact = if at[i] <= rail_end { (b + gain * load / 4.0) / (1.0 + gain) } else { b };
                assert!((xt[i] - exact).abs() <= 1e-6 * exact, "instant {instant}, wheel {i}: {} against {exact}", xt[i]);
            }
            x = xt;
        }
    }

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

#[cfg(test)]
mod jacobian_key_tests {
    use super::*;

    /// A study's passages share the probed Jacobian: its key ignores the voids under the track
    /// (none, or a list) and changes with the step and the interface springs.
    #[test]
    fn the_key_ignores_the_voids_and_follows_the_steps() {
        let text = crate::scenario::built_in("quick").unwrap();
        let base = Scenario::parse(text, std::path::PathBuf::from(".")).unwrap();
        let key = |sc: &Scenario| jacobian_key(sc, 816);
        let mut voids = base.clone();
        let track = voids.nodes.iter_mut().find(|n| n.role == Role::Track).unwrap();
        let mut t: toml::Table = toml::from_str(&track.section).unwrap();
        let support = t.entry("support").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        support.as_table_mut().unwrap().insert("voids".into(), toml::Value::Array(vec![toml::Value::Integer(3), toml::Value::Integer(7)]));
        track.section = toml::to_string(&t).unwrap();
        assert_eq!(key(&voids), key(&base), "the voids do not change the key");
        let mut moved = base.clone();
        let soil = moved.nodes.iter_mut().find(|n| n.role == Role::Soil).unwrap();
        let mut t: toml::Table = toml::from_str(&soil.section).unwrap();
        t.insert("setup_cache".into(), toml::Value::String("/elsewhere/state/soil-setup".into()));
        soil.section = toml::to_string(&t).unwrap();
        assert_eq!(key(&moved), key(&base), "nor does the folder of the soil's setup");
        let mut dt = base.clone();
        dt.dt_r *= 0.5;
        assert_ne!(key(&dt), key(&base));
        let mut springs = base.clone();
        let mut t: toml::Table = toml::from_str(&springs.interfaces).unwrap();
        t.insert("support_stiffness_per_area".into(), toml::Value::Float(2.0e9));
        springs.interfaces = toml::to_string(&t).unwrap();
        assert_ne!(springs.interfaces, base.interfaces);
        assert_ne!(key(&springs), key(&base));
        assert_ne!(jacobian_key(&base, 815), key(&base));
    }
}
