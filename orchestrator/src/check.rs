//! The check of a scenario before anything runs, the first stage of every run and all of
//! `orchestrator check`.
//!
//! 1. The scenario's own fields (`scenario`), and every node's program: it must exist and be
//!    executable.
//! 2. Every node checks its own section through the protocol (`Check`, PROTOCOL.md), in set-up
//!    order, so each sees the ports, with their geometry, of the nodes before it: the track
//!    checks that the wheels stay on its rails, the soil that the track covers it, the
//!    settlement node that the layers it names exist. A node answers with its size (DOFs,
//!    memory, setup time) or the field it refuses; nothing large is built.
//! 3. How the nodes fit together ([`check_graph`]): port lengths, the `[interfaces]` keys some
//!    node reads, what a jump-step study needs, the study's points on the soil model, the
//!    nodes' memory together and their setup time against `run.node_timeout`.
//!
//! Every error of the three stages is the scenario's: exit status 2, naming the field.

use std::collections::BTreeSet;

use tttz_protocol::ports::{SOIL_DEVIATOR_STRESS, TRACK_INTERFACE_DISPLACEMENT, WHEEL_POSITION};
use tttz_protocol::{CheckReport, Role, RunId, Setup};

use crate::error::RunError;
use crate::run::setup_for;
use crate::scenario::{NodeSpec, Scenario, ScenarioError, Transport};
use crate::supervisor::{program_label, resolve_program, Supervisor};

/// One node's answer to `Check`.
#[derive(Debug, Clone)]
pub struct NodeCheck {
    pub role: Role,
    pub program: String,
    pub report: CheckReport,
}

/// A checked scenario: every node's report.
#[derive(Debug, Clone)]
pub struct Checked {
    pub nodes: Vec<NodeCheck>,
}

fn err(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError { field: field.into(), reason: reason.into() }
}

/// Every node's program exists and is executable (before any is started).
pub fn check_programs(scenario: &Scenario) -> Result<(), ScenarioError> {
    for spec in &scenario.nodes {
        resolve_program(&spec.program, &scenario.base_dir).map_err(|reason| err(format!("{}.program", spec.role), reason))?;
    }
    Ok(())
}

/// Check `scenario` through its nodes (started for `Check` only, then shut down).
pub fn check_scenario(scenario: &Scenario) -> Result<Checked, RunError> {
    match scenario.transport {
        Transport::Ipc => {
            check_programs(scenario)?;
            let mut supervisor = Supervisor::new(RunId::fresh())?;
            for spec in &scenario.nodes {
                supervisor.spawn(spec, &scenario.base_dir, scenario.startup_timeout, scenario.node_timeout, scenario.spin_wait)?;
            }
            let checked = check_nodes(scenario, &mut |spec, setup| supervisor.check(spec.role, setup))?;
            supervisor.shutdown();
            Ok(checked)
        }
        Transport::InProcess => check_nodes(scenario, &mut |spec, setup| {
            crate::subsystem::local_factory(spec.role)?.check(spec.role, setup).map_err(|source| in_process_error(spec.role, source))
        }),
    }
}

/// A node's error in this process: a scenario error names its field as a node's `Invalid` does.
pub fn in_process_error(role: Role, source: tttz_node::SolverError) -> RunError {
    match source.field_error() {
        Some(f) => RunError::NodeInvalid { role, program: "in-process".into(), field: f.field, reason: f.reason },
        None => RunError::Solver { role, source },
    }
}

/// Every node's `Check` in set-up order (each gets the outputs of the nodes before it), then
/// [`check_graph`].
pub fn check_nodes(scenario: &Scenario, check: &mut dyn FnMut(&NodeSpec, &Setup) -> Result<CheckReport, RunError>) -> Result<Checked, RunError> {
    let mut upstream = Vec::new();
    let mut nodes = Vec::new();
    for spec in &scenario.nodes {
        let setup = setup_for(scenario, spec.role, &upstream);
        let report = check(spec, &setup)?;
        tracing::info!(role = %spec.role, dofs = report.dofs, memory = report.memory_bytes, "node checked");
        upstream.extend(report.outputs.iter().cloned());
        nodes.push(NodeCheck { role: spec.role, program: program_label(&spec.program), report });
    }
    check_graph(scenario, &nodes)?;
    Ok(Checked { nodes })
}

fn node<'a>(nodes: &'a [NodeCheck], role: Role) -> Option<&'a NodeCheck> {
    nodes.iter().find(|n| n.role == role)
}

/// x range of the points of an output port.
fn x_range(n: &NodeCheck, port: &str) -> Option<(f64, f64)> {
    let p = n.report.outputs.iter().find(|p| p.name == port)?;
    let xs = p.cells.as_ref().map(|c| c.columns.iter().map(|c| c[0]).collect::<Vec<_>>()).unwrap_or_else(|| p.points.iter().map(|p| p[0]).collect());
    xs.iter().copied().fold(None, |r, x| Some(r.map_or((x, x), |(a, b): (f64, f64)| (a.min(x), b.max(x)))))
}

/// How the checked nodes fit together and with the scenario's own fields.
pub fn check_graph(scenario: &Scenario, nodes: &[NodeCheck]) -> Result<(), ScenarioError> {
    // Ports of the same name carry the same number of values.
    for consumer in nodes {
        for input in &consumer.report.inputs {
            for producer in nodes.iter().filter(|p| p.role != consumer.role) {
                if let Some(output) = producer.report.outputs.iter().find(|o| o.name == input.name) {
                    if output.len != input.len {
                        return Err(err(
                            format!("{}.model", consumer.role),
                            format!(
                                "port `{}`: the {} node's `{}` model gives {} values, the {} node's `{}` model expects {}: these models do not fit together",
                                input.name, producer.role, producer.report.model, output.len, consumer.role, consumer.report.model, input.len
                            ),
                        ));
                    }
                }
            }
        }
    }
    // A key of `[interfaces]` that no node reads is a typo (when every node can tell).
    if let Some(read) = nodes.iter().map(|n| n.report.interface_keys.clone()).collect::<Option<Vec<_>>>() {
        let read: BTreeSet<String> = read.into_iter().flatten().collect();
        let table: toml::Table = toml::from_str(&scenario.interfaces).unwrap_or_default();
        if let Some(key) = table.keys().find(|k| !read.contains(*k)) {
            let known = if read.is_empty() { "none".to_string() } else { read.iter().cloned().collect::<Vec<_>>().join(", ") };
            return Err(err(format!("interfaces.{key}"), format!("no node of this scenario reads it; they read: {known}")));
        }
    }
    // The track covers the soil model's surface (the track's ends rest on the ground beyond
    // it): a stretch of soil without track would carry no load and show no settlement.
    if let (Some(track), Some(soil)) = (node(nodes, Role::Track), node(nodes, Role::Soil)) {
        if let (Some((t0, t1)), Some((s0, s1))) = (x_range(track, TRACK_INTERFACE_DISPLACEMENT), x_range(soil, SOIL_DEVIATOR_STRESS)) {
            if t0 > s0 || t1 < s1 {
                return Err(err(
                    "track.length",
                    format!("the track's support points run from x = {t0:.2} to {t1:.2} m, the soil model's surface columns from {s0:.2} to {s1:.2} m: the track must cover the soil model (track.x_start, track.length, soil.geometry.x_min, x_max)"),
                ));
            }
        }
    }
    if scenario.is_study() {
        check_study(scenario, nodes)?;
    }
    // The nodes run at once: their memory together.
    let total: u64 = nodes.iter().map(|n| n.report.memory_bytes).sum();
    if let Some(available) = tttz_numerics::memory::available() {
        if total as f64 > 0.9 * available as f64 {
            let largest = nodes.iter().max_by_key(|n| n.report.memory_bytes).expect("the track is always there");
            let parts: Vec<String> = nodes.iter().map(|n| format!("{} {}", n.role, tttz_node::solver::gigabytes(n.report.memory_bytes))).collect();
            return Err(err(
                largest.role.as_str(),
                format!("the nodes together would need {} of memory ({}), {} are available", tttz_node::solver::gigabytes(total), parts.join(", "), tttz_node::solver::gigabytes(available)),
            ));
        }
    }
    // A setup longer than the node may take to answer would end as a hung node.
    let timeout = scenario.node_timeout.as_secs_f64();
    for n in nodes {
        if let Some(s) = n.report.setup_seconds.filter(|&s| s > timeout) {
            return Err(err("run.node_timeout", format!("{timeout} s is shorter than the {} node's setup, estimated at {s:.0} s: raise run.node_timeout or use a smaller model", n.role)));
        }
    }
    Ok(())
}

/// What a jump-step study needs of its nodes, and its points on the soil model.
fn check_study(scenario: &Scenario, nodes: &[NodeCheck]) -> Result<(), ScenarioError> {
    let has = |role: Role, port: &str| node(nodes, role).is_some_and(|n| n.report.outputs.iter().any(|p| p.name == port));
    if !has(Role::Vehicle, WHEEL_POSITION) {
        return Err(err("vehicle.model", "a jump-step study needs a vehicle node that publishes wheel_position (crh2 or moving_load)"));
    }
    if !has(Role::Track, TRACK_INTERFACE_DISPLACEMENT) {
        return Err(err("track.model", "a jump-step study needs a track node with support points (slab_track or rail_beam)"));
    }
    let soil = node(nodes, Role::Soil).filter(|n| n.report.outputs.iter().any(|p| p.name == SOIL_DEVIATOR_STRESS && p.cells.is_some()));
    let Some(soil) = soil else {
        return Err(err("soil.model", "a jump-step study needs a soil node that publishes its elements' deviator stress with their cells (continuum)"));
    };
    let st = &scenario.study;
    let (x0, x1) = x_range(soil, SOIL_DEVIATOR_STRESS).expect("the soil has cells");
    for (field, x) in [("study.point_a", st.point_a), ("study.point_b", st.point_b)] {
        if !(x >= x0 && x <= x1) {
            return Err(err(field, format!("x = {x} m lies outside the soil model's surface columns (x = {x0} to {x1} m)")));
        }
    }
    let track = node(nodes, Role::Track).expect("checked above");
    let (t0, t1) = x_range(track, TRACK_INTERFACE_DISPLACEMENT).expect("the track has support points");
    if st.tqi_x[0] < t0 - 1e-9 || st.tqi_x[1] > t1 + 1e-9 {
        return Err(err("study.tqi_x", format!("{:?} m must lie on the track (its support points run from x = {t0:.2} to {t1:.2} m)", st.tqi_x)));
    }
    if !(x0..x1).contains(&st.bending_secant_from) {
        return Err(err("study.bending_secant_from", format!("{} m lies outside the soil model's surface ({x0:.2} to {x1:.2} m)", st.bending_secant_from)));
    }
    if st.bending_chord > x1 - x0 {
        return Err(err("study.bending_chord", format!("{} m is longer than the soil model's surface ({:.2} m)", st.bending_chord, x1 - x0)));
    }
    if st.localisation_dx > (x1 - x0) / 4.0 {
        return Err(err("study.localisation_dx", format!("{} m leaves fewer than 4 samples over the soil model's surface ({:.2} m)", st.localisation_dx, x1 - x0)));
    }
    Ok(())
}

/// A number without the float's last-digit noise (0.0012000000000000001 -> 0.0012).
fn rounded(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(9 - x.abs().log10().ceil() as i32);
    (x * scale).round() / scale
}

impl Checked {
    /// The table `orchestrator check` prints.
    pub fn summary(&self, scenario: &Scenario) -> String {
        let mut out = format!("{:<11} {:<20} {:<12} {:>9} {:>10} {:>10}\n", "node", "program", "model", "DOFs", "memory", "setup");
        for n in &self.nodes {
            let r = &n.report;
            let setup = r.setup_seconds.map_or("-".to_string(), |s| if s < 0.1 { "< 0.1 s".into() } else { tttz_node::solver::duration_text(s) });
            out.push_str(&format!("{:<11} {:<20} {:<12} {:>9} {:>10} {:>10}\n", n.role.as_str(), n.program, r.model, r.dofs, tttz_node::solver::gigabytes(r.memory_bytes), setup));
            for note in &r.notes {
                out.push_str(&format!("{:<11} {note}\n", ""));
            }
        }
        let total: u64 = self.nodes.iter().map(|n| n.report.memory_bytes).sum();
        let available = tttz_numerics::memory::available().map_or("unknown".to_string(), tttz_node::solver::gigabytes);
        out.push_str(&format!(
            "in all: {} DOFs, memory about {} ({available} available); {} soil steps of {} ms ({} s simulated, N_TM = {}, dt_R = {} ms){}\n",
            self.nodes.iter().map(|n| n.report.dofs).sum::<usize>(),
            tttz_node::solver::gigabytes(total),
            scenario.windows,
            rounded(1e3 * scenario.dt_z()),
            rounded(scenario.duration),
            scenario.n_tm,
            rounded(1e3 * scenario.dt_r),
            if scenario.is_study() { format!(" per passage; a jump-step study of at most {} passages", scenario.study.max_jump_steps) } else { String::new() }
        ));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn checked(text: &str) -> Result<Checked, RunError> {
        let mut s = Scenario::parse(text, PathBuf::from(".")).unwrap();
        s.transport = Transport::InProcess;
        check_scenario(&s)
    }

    #[test]
    fn built_in_scenarios_pass_their_check_in_process() {
        for (name, text, _) in crate::scenario::BUILT_IN {
            if name == "paper-resolution" {
                continue; // refused where its factor does not fit: its own test below
            }
            let c = checked(text).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(c.nodes.iter().any(|n| n.role == Role::Track), "{name}");
        }
    }

    #[test]
    fn a_bad_node_field_is_a_scenario_error_naming_it() {
        let quick = crate::scenario::built_in("quick").unwrap();
        for (from, to, field) in [
            ("threshold = 0.2e-3", "threshold = -1.0", "settlement.threshold"),
            ("element_x = 2.0", "element_x = 0.0", "soil.geometry.element_x"),
            ("speed = 83.333333", "speed = 0.0", "vehicle.speed"),
            ("point_a = 14.2", "point_a = 900.0", "study.point_a"),
        ] {
            let e = checked(&quick.replace(from, to)).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{e}");
            assert!(e.to_string().contains(field), "{field}: {e}");
        }
    }

    #[test]
    fn an_interface_key_no_node_reads_is_refused() {
        let quick = crate::scenario::built_in("quick").unwrap().replace("support_damping_per_area = 0.0", "support_damping_per_aera = 0.0");
        let e = checked(&quick).unwrap_err();
        assert!(e.to_string().contains("interfaces.support_damping_per_aera"), "{e}");
    }
}
