//! The local pool: up to `jobs` points at once, each a child process `orchestrator sweep-task
//! DIR INDEX` (the entry point a Slurm array task runs too), its output in the point's
//! `log.txt`; one progress bar for the sweep and a line per finished point.
//!
//! Children die with the pool (`PR_SET_PDEATHSIG`): an orchestrator that gets SIGTERM stops its
//! nodes and removes their files, and its point stays unfinished, to be run again when the
//! sweep is.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Stdio};
use std::sync::atomic::Ordering;
use std::time::Duration;

use super::{outcome, point_dir, PointOutcome, PreparedPoint, SweepState};
use crate::error::RunError;
use crate::scenario::Program;
use crate::supervisor::{resolve_program, INTERRUPTED};

/// Cores one point keeps busy: vehicle and track on one, the soil's speculative step on the other.
const CORES_PER_POINT: usize = 2;

/// The default number of points at once: as many as the cores and the memory hold (each point
/// with its check's estimate), at least one.
pub fn default_jobs(prepared: &[PreparedPoint]) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let largest = prepared.iter().map(|p| p.memory_bytes).max().unwrap_or(1).max(1);
    let memory = tttz_numerics::memory::available().map_or(usize::MAX, |a| (0.9 * a as f64 / largest as f64) as usize);
    (cores / CORES_PER_POINT).min(memory).max(1)
}

/// What the pool did.
#[derive(Debug, Clone, Default)]
pub struct PoolReport {
    /// Points that had finished before (skipped), and that finished now, by status.
    pub skipped: usize,
    pub finished: Vec<PointOutcome>,
}

/// Run the unfinished points of `state`, `jobs` at once.
pub fn run(dir: &Path, state: &SweepState, jobs: usize, progress: bool) -> Result<PoolReport, RunError> {
    crate::supervisor::install_signal_handler();
    let exe = resolve_program(&Program::Sibling("orchestrator"), Path::new(".")).map_err(|reason| RunError::NodeStart { role: tttz_protocol::Role::Track, program: "orchestrator".into(), reason })?;
    let mut pending: Vec<usize> = Vec::new();
    let mut report = PoolReport::default();
    for p in &state.points {
        if outcome(dir, p).is_some() {
            report.skipped += 1;
        } else {
            pending.push(p.index);
        }
    }
    let total = state.points.len();
    let bar = progress.then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} points  {msg}  [{elapsed_precise}]").expect("valid template"));
        b.set_position(report.skipped as u64);
        b
    });
    let say = |line: String| match &bar {
        Some(b) => b.println(line),
        None => crate::say!("{line}"),
    };
    if report.skipped > 0 {
        say(format!("sweep: {} of {total} points finished before, {} to run", report.skipped, pending.len()));
    }
    pending.reverse();
    let mut running: Vec<(usize, Child)> = Vec::new();
    let result = loop {
        if INTERRUPTED.load(Ordering::SeqCst) {
            break Err(RunError::Interrupted);
        }
        while running.len() < jobs.max(1) {
            let Some(index) = pending.pop() else { break };
            let pdir = point_dir(dir, &state.points[index]);
            let log = std::fs::File::create(pdir.join("log.txt")).map_err(|e| RunError::io(pdir.join("log.txt"), e))?;
            let err = log.try_clone().map_err(|e| RunError::io(pdir.join("log.txt"), e))?;
            let mut command = std::process::Command::new(&exe);
            command.arg("sweep-task").arg(dir).arg(index.to_string()).stdin(Stdio::null()).stdout(log).stderr(err);
            // SAFETY: prctl is async-signal-safe: the task stops (cleanly) when the pool dies.
            unsafe {
                command.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                    Ok(())
                });
            }
            let child = command.spawn().map_err(|e| RunError::io(&exe, e))?;
            tracing::info!(point = index, pid = child.id(), "sweep point started");
            running.push((index, child));
        }
        if let Some(b) = &bar {
            let names: Vec<String> = running.iter().map(|(i, _)| i.to_string()).collect();
            b.set_message(format!("running: {}", names.join(", ")));
        }
        if running.is_empty() {
            break Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut still = Vec::new();
        for (index, mut child) in running.drain(..) {
            match child.try_wait() {
                Ok(Some(status)) => {
                    let point = &state.points[index];
                    match outcome(dir, point) {
                        Some(o) => {
                            say(format!(
                                "point {index} ({}): {} in {:.1} s{}",
                                point.label(),
                                o.status,
                                o.wall_seconds,
                                o.error.as_deref().map(|e| format!(": {e}")).unwrap_or_default()
                            ));
                            report.finished.push(o);
                        }
                        None => say(format!("point {index} ({}): stopped unfinished ({status}); see {}", point.label(), point_dir(dir, point).join("log.txt").display())),
                    }
                    if let Some(b) = &bar {
                        b.inc(1);
                    }
                }
                Ok(None) => still.push((index, child)),
                Err(e) => return Err(RunError::io(&exe, e)),
            }
        }
        running = still;
    };
    // Interrupted: the children got the signal too (or get SIGTERM now); wait for them to stop.
    for (_, child) in &mut running {
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    }
    for (_, mut child) in running {
        let _ = child.wait();
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    result.map(|_| report)
}
