//! One run from a checked scenario to its output folder.

use std::path::PathBuf;
use std::time::Instant;

use tttz_node::models::chain::MonolithicChains;
use tttz_protocol::{Records, Role, RunId, Setup};

use crate::error::RunError;
use crate::multirate::{Graph, MarchStats, Master, Observer, WindowReport};
use crate::results::{IterationSummary, NodeSummary, ResultsWriter, Summary, Verification};
use crate::scenario::{Scenario, Transport};
use crate::subsystem::{local_factory, LocalNode, Subsystem};
use crate::supervisor::Supervisor;

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output folder; overrides the scenario's `run.output`.
    pub out_dir: Option<PathBuf>,
    /// Show a progress bar on stderr (when it is a terminal).
    pub progress: bool,
    /// Put the progress bar under this one (a study's bar over jump steps).
    pub multi: Option<indicatif::MultiProgress>,
}

/// A finished run: where its files are and what `summary.json` says.
pub struct RunOutcome {
    pub dir: PathBuf,
    pub summary: Summary,
    /// What every node recorded.
    pub records: Vec<(Role, Records)>,
}

/// What a jump-step study adds to one passage (`study`): called with the running graph after
/// setup, at every committed window, and after the last window.
pub trait PassageHook {
    fn before(&mut self, graph: &mut Graph, master: &Master) -> Result<(), RunError>;
    fn window(&mut self, report: &WindowReport, master: &Master);
    fn after(&mut self, graph: &mut Graph, master: &Master) -> Result<(), RunError>;
}

/// The results writer, and the hook's view of every window.
struct Observers<'a, 'h> {
    writer: &'a mut ResultsWriter,
    hook: Option<&'a mut (dyn PassageHook + 'h)>,
    master: &'a Master<'a>,
}

impl Observer for Observers<'_, '_> {
    fn window(&mut self, report: &WindowReport) -> Result<(), RunError> {
        self.writer.window(report)?;
        if let Some(h) = self.hook.as_deref_mut() {
            h.window(report, self.master);
        }
        Ok(())
    }
}

/// What a node gets in `Setup`; `upstream` are the outputs of the nodes set up before it.
pub fn setup_for(scenario: &Scenario, role: Role, upstream: &[tttz_protocol::PortSpec]) -> Setup {
    let spec = scenario.node(role).expect("only called for nodes of the scenario");
    Setup {
        dt: match role {
            Role::Vehicle | Role::Track => scenario.dt_r,
            Role::Soil | Role::Settlement => scenario.dt_z(),
        },
        dt_r: scenario.dt_r,
        n_tm: scenario.n_tm,
        duration: scenario.duration,
        model: spec.model.clone(),
        section: spec.section.clone(),
        interfaces: scenario.interfaces.clone(),
        upstream: upstream.to_vec(),
    }
}

/// Run `scenario`. On failure the error comes back together with the output folder, which
/// holds everything computed up to the fault and a `summary.json` with `status = "failed"`.
pub fn run(scenario: &Scenario, options: &RunOptions) -> Result<RunOutcome, (RunError, Option<PathBuf>)> {
    run_passage(scenario, options, None)
}

/// [`run`], with a study's hook into the running graph.
///
/// Every node checks its section first (`check::check_nodes`); a scenario error ends the run
/// before anything is written or set up.
pub fn run_passage(scenario: &Scenario, options: &RunOptions, hook: Option<&mut dyn PassageHook>) -> Result<RunOutcome, (RunError, Option<PathBuf>)> {
    let started = Instant::now();
    let run_id = RunId::fresh();
    let dir = options
        .out_dir
        .clone()
        .or_else(|| scenario.output.clone())
        .unwrap_or_else(|| PathBuf::from("results").join(run_id.as_str()));
    let (supervisor, checked) = match scenario.transport {
        Transport::Ipc => start_and_check(scenario, &run_id).map(|(s, c)| (Some(s), c)).map_err(|e| (e, None))?,
        Transport::InProcess => (None, crate::check::check_scenario(scenario).map_err(|e| (e, None))?),
    };
    let mut writer = ResultsWriter::create(&dir, &scenario.text, scenario.record_level()).map_err(|e| (e, None))?;
    let mut nodes: Vec<NodeSummary> = Vec::new();
    let mut salvaged = Vec::new();
    let result = match supervisor {
        Some(supervisor) => run_processes(scenario, supervisor, &mut writer, &mut nodes, options, hook, &mut salvaged),
        None => run_local(scenario, &mut writer, &mut nodes, options, hook, &mut salvaged),
    };
    for n in &mut nodes {
        n.estimated_memory_bytes = checked.nodes.iter().find(|c| c.role == n.role).map_or(0, |c| c.report.memory_bytes);
    }
    writer.finish_progress();
    let streams_closed = writer.finish_streams();
    let mut summary = Summary {
        status: "completed".into(),
        error: None,
        run_id: run_id.to_string(),
        transport: format!("{:?}", scenario.transport).to_lowercase(),
        dt_r_s: scenario.dt_r,
        n_tm: scenario.n_tm,
        dt_z_s: scenario.dt_z(),
        windows_planned: scenario.windows,
        windows_completed: writer.completed_windows,
        track_soil: None,
        contact: None,
        wall_seconds: 0.0,
        setup_seconds: 0.0,
        static_start_seconds: 0.0,
        windows_seconds: 0.0,
        settle_and_rest_seconds: 0.0,
        records_seconds: 0.0,
        nodes,
        verification: None,
    };
    let mut kept = Vec::new();
    let outcome = match result {
        Ok((stats, records)) => {
            let writing = Instant::now();
            for (role, r) in &records {
                if let Err(e) = writer.write_records(*role, r) {
                    return Err((e, Some(dir)));
                }
            }
            if let Err(e) = streams_closed {
                return Err((e, Some(dir)));
            }
            if scenario.node(Role::Soil).is_some() {
                let mut ts = IterationSummary::new(scenario.track_soil.scheme.as_str(), &stats.track_soil);
                (ts.jacobian_entries, ts.jacobian_seconds, ts.jacobian_probed_entries, ts.jacobian_kept_fraction) = (stats.jacobian_entries, stats.jacobian_seconds, stats.jacobian_probed_entries, stats.jacobian_kept_fraction);
                (ts.static_start_iterations, ts.static_start_warm) = (stats.static_start_iterations, stats.static_start_warm);
                summary.track_soil = Some(ts);
            }
            if scenario.node(Role::Vehicle).is_some() {
                summary.contact = Some(IterationSummary::new(scenario.contact.scheme.as_str(), &stats.contact));
            }
            for n in &mut summary.nodes {
                n.seconds = stats.node_seconds.iter().find(|(r, _)| *r == n.role).map_or(0.0, |(_, s)| *s);
                n.peak_memory_bytes = records.iter().find(|(r, _)| *r == n.role).map_or(0, |(_, r)| r.peak_memory_bytes);
            }
            summary.verification = verify_chains(scenario, &records);
            summary.static_start_seconds = stats.static_start_seconds;
            summary.windows_seconds = stats.wall_seconds - stats.static_start_seconds;
            summary.settle_and_rest_seconds = stats.settle_and_rest_seconds;
            summary.records_seconds = stats.finish_seconds + writing.elapsed().as_secs_f64();
            let after_setup = stats.wall_seconds + summary.settle_and_rest_seconds + summary.records_seconds;
            summary.setup_seconds = (started.elapsed().as_secs_f64() - after_setup).max(0.0);
            kept = records;
            Ok(())
        }
        Err(e) => {
            summary.status = "failed".into();
            summary.error = Some(e.to_string());
            // What the nodes had committed before the fault (a node that died has none).
            for (role, r) in &salvaged {
                if let Err(write) = writer.write_records(*role, r) {
                    tracing::warn!(%role, %write, "the records salvaged after the fault could not be written");
                }
            }
            Err(e)
        }
    };
    summary.wall_seconds = started.elapsed().as_secs_f64();
    if let Err(e) = writer.write_summary(&summary) {
        return Err((outcome.err().unwrap_or(e), Some(dir)));
    }
    match outcome {
        Ok(()) => Ok(RunOutcome { dir, summary, records: kept }),
        Err(e) => Err((e, Some(dir))),
    }
}

type Finished = (MarchStats, Vec<(Role, Records)>);

/// Start every node's process and check the scenario through them.
fn start_and_check(scenario: &Scenario, run_id: &RunId) -> Result<(Supervisor, crate::check::Checked), RunError> {
    crate::check::check_programs(scenario)?;
    let mut supervisor = Supervisor::new(run_id.clone())?;
    for spec in &scenario.nodes {
        supervisor.spawn(spec, &scenario.base_dir, scenario.startup_timeout, scenario.node_timeout, scenario.spin_wait)?;
    }
    let checked = crate::check::check_nodes(scenario, &mut |spec, setup| supervisor.check(spec.role, setup))?;
    Ok((supervisor, checked))
}

fn run_processes(
    scenario: &Scenario,
    mut supervisor: Supervisor,
    writer: &mut ResultsWriter,
    nodes: &mut Vec<NodeSummary>,
    options: &RunOptions,
    hook: Option<&mut dyn PassageHook>,
    salvaged: &mut Vec<(Role, Records)>,
) -> Result<Finished, RunError> {
    let mut upstream = Vec::new();
    for spec in &scenario.nodes {
        let info = supervisor.setup(spec.role, &setup_for(scenario, spec.role, &upstream))?;
        upstream.extend(info.outputs);
    }
    tracing::info!(pids = ?supervisor.pids(), run = %supervisor.run_id(), "all nodes set up");
    let subsystems: Vec<&mut dyn Subsystem> = supervisor.nodes_mut().map(|n| n as &mut dyn Subsystem).collect();
    let finished = drive(scenario, subsystems, writer, nodes, options, hook, salvaged)?;
    supervisor.shutdown();
    Ok(finished)
}

fn run_local(
    scenario: &Scenario,
    writer: &mut ResultsWriter,
    nodes: &mut Vec<NodeSummary>,
    options: &RunOptions,
    hook: Option<&mut dyn PassageHook>,
    salvaged: &mut Vec<(Role, Records)>,
) -> Result<Finished, RunError> {
    let mut locals = Vec::new();
    let mut upstream = Vec::new();
    for spec in &scenario.nodes {
        let node = LocalNode::new(spec.role, local_factory(spec.role)?, &setup_for(scenario, spec.role, &upstream))?;
        upstream.extend(node.info().outputs.iter().cloned());
        locals.push(node);
    }
    let subsystems: Vec<&mut dyn Subsystem> = locals.iter_mut().map(|n| n as &mut dyn Subsystem).collect();
    drive(scenario, subsystems, writer, nodes, options, hook, salvaged)
}

/// March the graph. On a fault during the march, `salvaged` gets the committed records of
/// every node that still answers.
fn drive(
    scenario: &Scenario,
    subsystems: Vec<&mut dyn Subsystem>,
    writer: &mut ResultsWriter,
    nodes: &mut Vec<NodeSummary>,
    options: &RunOptions,
    mut hook: Option<&mut dyn PassageHook>,
    salvaged: &mut Vec<(Role, Records)>,
) -> Result<Finished, RunError> {
    let (mut vehicle, mut track, mut soil, mut settlement) = (None, None, None, None);
    for s in subsystems {
        let spec = scenario.node(s.role()).expect("every subsystem comes from the scenario");
        nodes.push(NodeSummary {
            role: s.role(),
            program: match scenario.transport {
                Transport::Ipc => crate::supervisor::program_label(&spec.program),
                Transport::InProcess => "in-process".into(),
            },
            model: s.info().model.clone(),
            dofs: s.info().dofs,
            seconds: 0.0,
            estimated_memory_bytes: 0,
            peak_memory_bytes: 0,
        });
        match s.role() {
            Role::Vehicle => vehicle = Some(s),
            Role::Track => track = Some(s),
            Role::Soil => soil = Some(s),
            Role::Settlement => settlement = Some(s),
        }
    }
    let track = track.ok_or_else(|| crate::scenario::ScenarioError { field: "track".into(), reason: "the graph has no track node".into() })?;
    let mut graph = Graph { vehicle, track, soil, settlement };
    let master = Master::new(scenario, &graph);
    writer.open_streams(master.soil_interface_ports(), master.contact_ports(), scenario.windows, options.progress, options.multi.as_ref())?;
    if let Some(h) = hook.as_deref_mut() {
        h.before(&mut graph, &master)?;
    }
    let marched = {
        let mut observers = Observers { writer, hook: hook.as_deref_mut(), master: &master };
        master.march(&mut graph, &mut observers)
    };
    let stats = match marched {
        Ok(stats) => stats,
        Err(e) => {
            // Every node that still answers hands over its committed records.
            for s in [graph.vehicle, Some(graph.track), graph.soil, graph.settlement].into_iter().flatten() {
                if let Some(records) = s.salvage() {
                    salvaged.push((s.role(), records));
                }
            }
            return Err(e);
        }
    };
    let mut stats = stats;
    let after = std::time::Instant::now();
    if let Some(h) = hook.as_deref_mut() {
        h.after(&mut graph, &master)?;
    }
    stats.settle_and_rest_seconds = after.elapsed().as_secs_f64();
    let finish = std::time::Instant::now();
    let mut records = Vec::new();
    for s in [graph.vehicle, Some(graph.track), graph.soil, graph.settlement].into_iter().flatten() {
        records.push((s.role(), s.finish()?));
    }
    stats.finish_seconds = finish.elapsed().as_secs_f64();
    Ok((stats, records))
}

/// For the chain verification system, compare every chain with the monolithic solve.
fn verify_chains(scenario: &Scenario, records: &[(Role, Records)]) -> Option<Verification> {
    let roles = [Role::Vehicle, Role::Track, Role::Soil];
    let sections: Vec<&str> = roles
        .iter()
        .map(|r| scenario.node(*r).filter(|n| n.model == "chain").map(|n| n.section.as_str()))
        .collect::<Option<_>>()?;
    let mono = MonolithicChains::from_sections(sections[0], sections[1], sections[2], &scenario.interfaces, scenario.dt_r).ok()?;
    let steps = scenario.windows * scenario.n_tm as usize;
    let history = mono.simulate(steps);
    let max_relative_error = roles
        .iter()
        .enumerate()
        .filter_map(|(i, role)| {
            let (_, r) = records.iter().find(|(rr, _)| rr == role)?;
            Some((*role, mono.max_relative_error(&history, i, scenario.dt_r, r)))
        })
        .collect();
    Some(Verification { max_relative_error })
}
