//! Parameter studies: a sweep file ([`spec`]) names a base scenario and axes of scenario keys;
//! every point is a normal run or study in its own folder, run by `orchestrator sweep-task DIR
//! INDEX`, which a local pool of processes ([`pool`]) or a Slurm job array ([`slurm`]) calls;
//! [`collect`] gathers the points' results into one table and its plots.
//!
//! The sweep's folder:
//!
//! | file | content |
//! |---|---|
//! | `sweep.toml` | the sweep file as given |
//! | `sweep.json` | the expanded points (index, axis values), the outputs to collect |
//! | `points/NNNN/` | one point: `scenario.toml` (written first: it runs alone), its run's or study's files, `point.json` when it has finished (status, exit status, wall time), `log.txt` (its output, local pool) |
//! | `table.csv`, `table.json` | one row per point: axes, status, outputs |
//! | `report/index.html`, `report/*.png` | each output against each axis |
//! | `convergence.csv`, `convergence.md` | a sweep over `soil.geometry.element_x`: the mesh convergence table ([`convergence`]) |
//! | `slurm.sh` | the job-array script (`--slurm`) |
//!
//! Before anything runs, every point's scenario is checked ([`crate::check`]); an error names
//! the axis whose value it concerns. A point that fails is recorded as failed and the others go
//! on; an interrupted sweep run again with the same folder skips the finished points (and
//! resumes an interrupted study).

pub mod collect;
pub mod convergence;
pub mod pool;
pub mod slurm;
pub mod spec;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::RunError;
use crate::results::write_atomic;
use crate::scenario::{Scenario, ScenarioError};
pub use spec::{Axis, Point, SlurmSettings, Sweep};

/// Version of `sweep.json`.
const SWEEP_VERSION: u32 = 1;

/// Built-in sweeps by name: `orchestrator sweep NAME`, `orchestrator default-sweep NAME`.
pub const BUILT_IN_SWEEPS: [(&str, &str, &str); 4] = [
    ("table1", include_str!("../../sweeps/table1.toml"), "the paper's Table 1: N_TM = 1, 2, 4, 6 on the default passage's first 0.096 s (cost, peak wheel force)"),
    ("threshold", include_str!("../../sweeps/threshold.toml"), "the paper's Fig. 19: the settlement threshold dS = 0.1, 0.2, 0.4 mm (three default studies)"),
    ("cars", include_str!("../../sweeps/cars.toml"), "the paper's Fig. 20: 3 against 8 cars (two default studies)"),
    ("mesh", include_str!("../../sweeps/mesh.toml"), "mesh convergence: soil elements of 2, 1 and 0.5 m along the track, 3 jump steps each"),
];

pub fn built_in_sweep(name: &str) -> Option<&'static str> {
    BUILT_IN_SWEEPS.iter().find(|(n, _, _)| *n == name).map(|(_, t, _)| *t)
}

/// `sweep.json`: what the tasks and the collection read.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepState {
    pub version: u32,
    pub base: String,
    pub passage: bool,
    pub axes: Vec<Axis>,
    pub outputs: Vec<String>,
    pub points: Vec<Point>,
}

/// `points/NNNN/point.json`: how a point ended.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PointOutcome {
    pub index: usize,
    /// "completed", "stopped" (a study at `study.max_jump_steps`), "failed" or "refused" (a
    /// scenario error).
    pub status: String,
    pub exit_code: u8,
    pub wall_seconds: f64,
    pub error: Option<String>,
}

pub fn point_dir(dir: &Path, point: &Point) -> PathBuf {
    dir.join("points").join(point.folder())
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |e| RunError::io(path, e)
}

/// The finished outcome of a point, if it has one.
pub fn outcome(dir: &Path, point: &Point) -> Option<PointOutcome> {
    let text = std::fs::read_to_string(point_dir(dir, point).join("point.json")).ok()?;
    serde_json::from_str(&text).ok()
}

pub fn read_state(dir: &Path) -> Result<SweepState, RunError> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    let state: SweepState = serde_json::from_str(&text).map_err(|e| RunError::malformed(&path, format!("not a sweep: {e}")))?;
    if state.version != SWEEP_VERSION {
        return Err(RunError::malformed(&path, format!("sweep version {} (this orchestrator reads {SWEEP_VERSION})", state.version)));
    }
    Ok(state)
}

/// A checked point: its scenario and what its check estimated.
pub struct PreparedPoint {
    pub point: Point,
    pub text: String,
    pub memory_bytes: u64,
}

/// Expand the sweep and check every point before anything runs. A scenario error names the
/// axis whose value it concerns (or the point, when it is the base's).
pub fn prepare(sweep: &Sweep) -> Result<Vec<PreparedPoint>, RunError> {
    collect::outputs_of(sweep).map_err(RunError::Scenario)?;
    let mut prepared = Vec::new();
    for point in sweep.points() {
        let text = sweep.scenario_text(&point)?;
        let named = |e: RunError| name_axis(e, &point);
        let scenario = Scenario::parse(&text, sweep.base_dir.clone()).map_err(|e| named(e.into()))?;
        if sweep.passage && !scenario.is_study() {
            return Err(ScenarioError { field: "passage".into(), reason: "the base is not a study: its points are single runs already".into() }.into());
        }
        let checked = crate::check::check_scenario(&scenario).map_err(named)?;
        let memory_bytes = checked.nodes.iter().map(|n| n.report.memory_bytes).sum();
        tracing::info!(point = point.index, memory = memory_bytes, "sweep point checked");
        prepared.push(PreparedPoint { point, text, memory_bytes });
    }
    Ok(prepared)
}

/// A point's scenario error, with the axis (key and value) it concerns.
fn name_axis(e: RunError, point: &Point) -> RunError {
    let field = match &e {
        RunError::Scenario(s) => s.field.clone(),
        RunError::NodeInvalid { field, .. } => field.clone(),
        _ => return e,
    };
    let axis = point.values.iter().find(|(k, _)| field == *k || field.starts_with(&format!("{k}.")) || field.starts_with(&format!("{k}[")) || k.starts_with(&format!("{field}.")));
    let what = match axis {
        Some((key, value)) => format!("axis `{key}` = {value}"),
        None => format!("point {} ({})", point.index, point.label()),
    };
    RunError::SweepPoint { what, source: Box::new(e) }
}

/// Write the sweep's folder: the sweep file, `sweep.json`, every point's `scenario.toml`. A
/// folder that holds another sweep is refused; the same sweep again is resumed.
pub fn write_folder(sweep: &Sweep, dir: &Path, prepared: &[PreparedPoint]) -> Result<SweepState, RunError> {
    let state = SweepState {
        version: SWEEP_VERSION,
        base: sweep.base.clone(),
        passage: sweep.passage,
        axes: sweep.axes.clone(),
        outputs: collect::outputs_of(sweep).map_err(RunError::Scenario)?,
        points: prepared.iter().map(|p| p.point.clone()).collect(),
    };
    let json = serde_json::to_string_pretty(&state).expect("serialises");
    let path = dir.join("sweep.json");
    if let Ok(old) = std::fs::read_to_string(&path) {
        if old != json {
            return Err(ScenarioError { field: "--out".into(), reason: format!("{} holds another sweep; give a new folder", dir.display()) }.into());
        }
    }
    std::fs::create_dir_all(dir.join("points")).map_err(io(dir))?;
    write_atomic(&dir.join("sweep.toml"), sweep.text.as_bytes())?;
    write_atomic(&path, json.as_bytes())?;
    for p in prepared {
        let d = point_dir(dir, &p.point);
        std::fs::create_dir_all(&d).map_err(io(&d))?;
        let file = d.join("scenario.toml");
        if std::fs::read_to_string(&file).ok().as_deref() != Some(p.text.as_str()) {
            write_atomic(&file, p.text.as_bytes())?;
        }
    }
    Ok(state)
}

/// `orchestrator sweep-task DIR INDEX`: run one point (or resume its study) and record how it
/// ended. A point that has finished already is not run again.
pub fn run_task(dir: &Path, index: usize) -> Result<PointOutcome, RunError> {
    let state = read_state(dir)?;
    let point = state.points.get(index).ok_or_else(|| ScenarioError { field: "INDEX".into(), reason: format!("the sweep has {} points (0 to {})", state.points.len(), state.points.len().saturating_sub(1)) })?;
    if let Some(done) = outcome(dir, point) {
        return Ok(done);
    }
    let pdir = point_dir(dir, point);
    let started = std::time::Instant::now();
    let scenario = Scenario::from_file(&pdir.join("scenario.toml"))?;
    let result: Result<String, RunError> = if scenario.is_study() && !state.passage {
        let resume = pdir.join("study-state.json").is_file();
        crate::study::run_study(&scenario, &pdir, resume, false).map(|o| o.summary.status).map_err(|(e, _)| e)
    } else {
        let options = crate::run::RunOptions { out_dir: Some(pdir.clone()), progress: false, multi: None };
        crate::run::run(&scenario, &options).map(|_| "completed".to_string()).map_err(|(e, _)| e)
    };
    let wall_seconds = started.elapsed().as_secs_f64();
    let outcome = match result {
        Ok(status) => PointOutcome { index, status, exit_code: 0, wall_seconds, error: None },
        // Not finished: run again when the sweep is.
        Err(RunError::Interrupted) => return Err(RunError::Interrupted),
        Err(e) => PointOutcome { index, status: if e.exit_code() == 2 { "refused".into() } else { "failed".into() }, exit_code: e.exit_code(), wall_seconds, error: Some(e.to_string()) },
    };
    write_atomic(&pdir.join("point.json"), serde_json::to_string_pretty(&outcome).expect("serialises").as_bytes())?;
    Ok(outcome)
}

/// How `orchestrator sweep` runs.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// The sweep's folder (default `results/sweep-<id>`); the same folder again resumes.
    pub out: Option<PathBuf>,
    /// Points at once (default: [`pool::default_jobs`]).
    pub jobs: Option<usize>,
    /// Write the Slurm job-array script instead of running the points.
    pub slurm: bool,
    pub progress: bool,
}

pub enum SweepOutcome {
    /// The points ran here; the table is collected.
    Local { dir: PathBuf, report: pool::PoolReport, table: collect::SweepTable },
    /// The job array is written (none if every point has finished).
    Slurm { dir: PathBuf, script: Option<PathBuf>, tasks: usize, memory_gb: u64 },
}

/// `orchestrator sweep FILE`: check every point, write the folder, then run the unfinished
/// points on the local pool (or write the Slurm script) and collect the table.
pub fn run_sweep(sweep: &Sweep, options: &SweepOptions) -> Result<SweepOutcome, RunError> {
    let prepared = prepare(sweep)?;
    let dir = options.out.clone().unwrap_or_else(|| PathBuf::from("results").join(format!("sweep-{}", tttz_protocol::RunId::fresh().as_str())));
    let state = write_folder(sweep, &dir, &prepared)?;
    let dir = dir.canonicalize().map_err(|e| RunError::io(&dir, e))?;
    if options.slurm {
        let memory_gb = slurm::memory_gb(&sweep.slurm, &prepared);
        let tasks = state.points.iter().filter(|p| outcome(&dir, p).is_none()).count();
        let exe = std::env::current_exe().map_err(|e| RunError::io("orchestrator", e))?;
        let script = (tasks > 0).then(|| slurm::write(&dir, &exe, &state, &sweep.slurm, memory_gb)).transpose()?;
        return Ok(SweepOutcome::Slurm { dir, script, tasks, memory_gb });
    }
    let jobs = options.jobs.unwrap_or_else(|| pool::default_jobs(&prepared));
    tracing::info!(jobs, points = state.points.len(), "sweep started");
    let report = pool::run(&dir, &state, jobs, options.progress)?;
    let table = collect::collect(&dir)?;
    Ok(SweepOutcome::Local { dir, report, table })
}
