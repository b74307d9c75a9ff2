//! `orchestrator`: what users run. A thin shell over the `orchestrator` library.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use orchestrator::run::{run, RunOptions};
use orchestrator::scenario::{built_in, Scenario, BUILT_IN};

#[derive(Parser)]
#[command(name = "orchestrator", version, about = "tttz: train-track-transition zone co-simulation")]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario (the built-in default scenario without FILE).
    Run {
        /// Scenario file (TOML), or the name of a built-in scenario (see `scenarios`).
        file: Option<PathBuf>,
        /// Output folder (default: the scenario's run.output, else results/<run id>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Simulate only this many seconds of one passage (rounded to whole soil steps), e.g. a
        /// first look; a study then runs that one passage and no jump steps.
        #[arg(long)]
        duration: Option<f64>,
        /// Run one passage of a study scenario, without jump steps.
        #[arg(long)]
        passage: bool,
    },
    /// Write the plots, the severe-settlement localisation, the ParaView files and index.html of
    /// a study's folder (a study does this at its end).
    Report {
        /// The study's output folder.
        dir: PathBuf,
    },
    /// (internal) Remove a run's shared-memory files once stdin ends: the orchestrator starts
    /// one per run, so that nothing is left behind even if it is killed.
    #[command(hide = true)]
    Reap { run_id: String },
    /// Continue an interrupted study from its last finished jump step.
    Resume {
        /// The study's output folder.
        dir: PathBuf,
    },
    /// Print a built-in scenario (default: "default"), to save and edit.
    DefaultScenario { name: Option<String> },
    /// List the built-in scenarios.
    Scenarios,
    /// Run a parameter sweep: every point of the sweep file's axes a run or study in its own
    /// folder, on a local pool of processes or (--slurm) as a Slurm job array.
    Sweep {
        /// Sweep file (TOML), or the name of a built-in sweep (see `sweeps`).
        file: PathBuf,
        /// The sweep's folder (default results/sweep-<id>); the same folder again resumes it.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Points at once (default: as many as the cores and the memory estimates allow).
        #[arg(short = 'j', long)]
        jobs: Option<usize>,
        /// Write DIR/slurm.sh, a job array of the unfinished points, instead of running them.
        #[arg(long)]
        slurm: bool,
    },
    /// Run one point of a prepared sweep (what the pool and the Slurm tasks run); without
    /// INDEX, SLURM_ARRAY_TASK_ID.
    SweepTask { dir: PathBuf, index: Option<usize> },
    /// Collect a sweep's table and plots from its points' folders.
    SweepCollect { dir: PathBuf },
    /// Print a built-in sweep (default: "table1").
    DefaultSweep { name: Option<String> },
    /// List the built-in sweeps.
    Sweeps,
    /// Fit parameters the scenario does not know (scenario keys within bounds) to observed
    /// outputs, by the fast path (Li-Selig over a simulated study's stresses, verified by a
    /// full study) or by full studies.
    Calibrate {
        /// Calibration file (TOML).
        file: PathBuf,
        /// The calibration's folder (default results/calibration-<id>); the same folder again
        /// reuses its finished studies.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Check a scenario without running it: every node checks its section and estimates its
    /// size (DOFs, memory, setup time); nothing large is built.
    Check {
        /// Scenario file (TOML), or the name of a built-in scenario.
        file: PathBuf,
    },
}

/// The scenario of `run FILE|NAME` and `check FILE|NAME`: a file, else a built-in scenario of
/// that name, else an error listing the built-in names (exit status 2). No argument: `default`.
fn load(file: Option<&std::path::Path>) -> Result<Scenario, ExitCode> {
    let Some(f) = file else { return Ok(Scenario::default_scenario()) };
    // A folder of the built-in's name (a results folder, say) does not hide the built-in.
    let result = if f.is_file() || (f.exists() && f.to_str().and_then(built_in).is_none()) {
        Scenario::from_file(f)
    } else if let Some(text) = f.to_str().and_then(built_in) {
        Scenario::parse(text, PathBuf::from("."))
    } else {
        let names: Vec<&str> = BUILT_IN.iter().map(|(n, _, _)| *n).collect();
        eprintln!("orchestrator: {} is neither a scenario file nor a built-in scenario; the built-in scenarios are: {}", f.display(), names.join(", "));
        return Err(ExitCode::from(2));
    };
    result.map_err(|e| {
        eprintln!("orchestrator: {}: {e}", f.display());
        ExitCode::from(2)
    })
}

/// `orchestrator sweep FILE|NAME`.
fn sweep(file: &std::path::Path, out: Option<PathBuf>, jobs: Option<usize>, slurm: bool) -> ExitCode {
    use orchestrator::sweep::{built_in_sweep, run_sweep, Sweep, SweepOptions, SweepOutcome};
    let parsed = if file.is_file() || (file.exists() && file.to_str().and_then(built_in_sweep).is_none()) {
        Sweep::from_file(file)
    } else if let Some(text) = file.to_str().and_then(built_in_sweep) {
        Sweep::parse(text, PathBuf::from("."))
    } else {
        let names: Vec<&str> = orchestrator::sweep::BUILT_IN_SWEEPS.iter().map(|(n, _, _)| *n).collect();
        eprintln!("orchestrator: {} is neither a sweep file nor a built-in sweep; the built-in sweeps are: {}", file.display(), names.join(", "));
        return ExitCode::from(2);
    };
    let sweep = match parsed {
        Ok(s) => s,
        Err(e) => {
            eprintln!("orchestrator: {}: {e}", file.display());
            return ExitCode::from(2);
        }
    };
    if slurm {
        if let Some(gb) = sweep.slurm.memory_gb {
            // The points are checked against the cluster node's memory, not this machine's.
            // SAFETY: no other thread of this process exists yet, none reads the environment.
            unsafe { std::env::set_var(tttz_numerics::memory::AVAILABLE_MEMORY_VARIABLE, format!("{}", gb * 1e9)) };
        }
    }
    let options = SweepOptions { out, jobs, slurm, progress: std::io::stderr().is_terminal() };
    match run_sweep(&sweep, &options) {
        Ok(SweepOutcome::Local { dir, report, table }) => {
            let failed = report.finished.iter().filter(|o| o.exit_code != 0).count();
            orchestrator::say!("sweep: {} points ({} run now, {} finished before), {failed} failed; {}", table.rows.len(), report.finished.len(), report.skipped, dir.display());
            orchestrator::say!("table: {}, {}; plots: {}", dir.join("table.csv").display(), dir.join("table.json").display(), dir.join("report/index.html").display());
            if failed > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS }
        }
        Ok(SweepOutcome::Slurm { dir, script, tasks, memory_gb }) => {
            match script {
                Some(s) => orchestrator::say!("slurm: {} ({tasks} tasks of {memory_gb} GB); submit with `sbatch {}`, then `orchestrator sweep-collect {}`", s.display(), s.display(), dir.display()),
                None => orchestrator::say!("slurm: every point of {} has finished; `orchestrator sweep-collect {}` gathers them", dir.display(), dir.display()),
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("orchestrator: sweep {}: {e}", file.display());
            ExitCode::from(e.exit_code())
        }
    }
}

/// `orchestrator calibrate FILE`.
fn calibrate(file: &std::path::Path, out: Option<PathBuf>) -> ExitCode {
    use orchestrator::calibrate::{run_calibration, Calibration, CalibrationOptions};
    let c = match Calibration::from_file(file) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("orchestrator: {}: {e}", file.display());
            return ExitCode::from(2);
        }
    };
    match run_calibration(&c, &CalibrationOptions { out, progress: std::io::stderr().is_terminal() }) {
        Ok(report) => {
            for (key, v) in &report.calibrated {
                orchestrator::say!("calibrated: {key} = {v:.6e}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("orchestrator: calibrate {}: {e}", file.display());
            ExitCode::from(e.exit_code())
        }
    }
}

/// Run or resume the jump-step study of `scenario` in `dir`.
fn study(scenario: &Scenario, dir: &std::path::Path, resume: bool) -> ExitCode {
    match orchestrator::study::run_study(scenario, dir, resume, std::io::stderr().is_terminal()) {
        Ok(outcome) => {
            let s = &outcome.summary;
            orchestrator::say!("results: {}", outcome.dir.display());
            if let Some(last) = s.jump_steps.last() {
                orchestrator::say!(
                    "study {}: {} jump steps, {} load cycles; settlement A {:.3} mm, B {:.3} mm, max {:.3} mm; bending angle {:.3} per mille; {:.0} s",
                    s.status,
                    s.jump_steps.len(),
                    s.total_cycles,
                    last.settlement_a_mm,
                    last.settlement_b_mm,
                    last.max_settlement_mm,
                    last.bending_angle_permille,
                    s.wall_seconds
                );
                let shares: Vec<String> = s.node_shares.iter().map(|(role, f)| format!("{role} {:.0}%", 100.0 * f)).collect();
                orchestrator::say!("time in each node's calls: {} (of {:.0} s)", shares.join(", "), s.node_seconds.values().sum::<f64>());
            }
            ExitCode::SUCCESS
        }
        Err((e, dir)) => {
            eprintln!("orchestrator: error: {e}");
            if let Some(dir) = dir {
                eprintln!("orchestrator: what was computed is in {}; `orchestrator resume {}` continues", dir.display(), dir.display());
            }
            ExitCode::from(e.exit_code())
        }
    }
}

fn main() -> ExitCode {
    let filter = tracing_subscriber::EnvFilter::try_from_env("TTTZ_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr())).init();
    let cli = Cli::parse();
    match cli.command.unwrap_or(Cmd::Run { file: None, out: None, duration: None, passage: false }) {
        Cmd::Report { dir } => match orchestrator::report::report(&dir) {
            Ok(files) => {
                orchestrator::say!("report: {} files in {}", files.len(), dir.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("orchestrator: report: {e}");
                ExitCode::from(e.exit_code())
            }
        },
        Cmd::Reap { run_id } => match tttz_protocol::RunId::new(run_id) {
            Ok(run) => {
                orchestrator::supervisor::reap(&run);
                ExitCode::SUCCESS
            }
            Err(_) => ExitCode::from(2),
        },
        Cmd::Resume { dir } => {
            let path = dir.join("scenario.toml");
            let scenario = match Scenario::from_file(&path) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("orchestrator: {}: {e}", path.display());
                    return ExitCode::from(2);
                }
            };
            study(&scenario, &dir, true)
        }
        Cmd::DefaultScenario { name } => match built_in(name.as_deref().unwrap_or("default")) {
            Some(text) => {
                orchestrator::say_part!("{text}");
                ExitCode::SUCCESS
            }
            None => {
                eprintln!("orchestrator: no built-in scenario {:?}; see `orchestrator scenarios`", name.unwrap_or_default());
                ExitCode::from(2)
            }
        },
        Cmd::Sweep { file, out, jobs, slurm } => sweep(&file, out, jobs, slurm),
        Cmd::SweepTask { dir, index } => {
            let index = match index.or_else(|| std::env::var("SLURM_ARRAY_TASK_ID").ok().and_then(|v| v.parse().ok())) {
                Some(i) => i,
                None => {
                    eprintln!("orchestrator: sweep-task: give INDEX, or run it as a Slurm array task (SLURM_ARRAY_TASK_ID)");
                    return ExitCode::from(2);
                }
            };
            match orchestrator::sweep::run_task(&dir, index) {
                Ok(o) => {
                    orchestrator::say!("point {index}: {}{}", o.status, o.error.as_deref().map(|e| format!(": {e}")).unwrap_or_default());
                    ExitCode::from(o.exit_code)
                }
                Err(e) => {
                    eprintln!("orchestrator: sweep-task {} {index}: {e}", dir.display());
                    ExitCode::from(e.exit_code())
                }
            }
        }
        Cmd::SweepCollect { dir } => match orchestrator::sweep::collect::collect(&dir) {
            Ok(t) => {
                orchestrator::say!("{}: {} points; table.csv, table.json and report/ written", dir.display(), t.rows.len());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("orchestrator: sweep-collect {}: {e}", dir.display());
                ExitCode::from(e.exit_code())
            }
        },
        Cmd::DefaultSweep { name } => match orchestrator::sweep::built_in_sweep(name.as_deref().unwrap_or("table1")) {
            Some(text) => {
                orchestrator::say_part!("{text}");
                ExitCode::SUCCESS
            }
            None => {
                eprintln!("orchestrator: no built-in sweep {:?}; see `orchestrator sweeps`", name.unwrap_or_default());
                ExitCode::from(2)
            }
        },
        Cmd::Sweeps => {
            for (name, _, about) in orchestrator::sweep::BUILT_IN_SWEEPS {
                orchestrator::say!("{name:<16} {about}");
            }
            ExitCode::SUCCESS
        }
        Cmd::Scenarios => {
            for (name, _, about) in BUILT_IN {
                orchestrator::say!("{name:<16} {about}");
            }
            ExitCode::SUCCESS
        }
        Cmd::Calibrate { file, out } => calibrate(&file, out),
        Cmd::Check { file } => {
            let scenario = match load(Some(&file)) {
                Ok(s) => s,
                Err(code) => return code,
            };
            match orchestrator::check::check_scenario(&scenario) {
                Ok(checked) => {
                    orchestrator::say!("{}: ok", file.display());
                    orchestrator::say_part!("{}", checked.summary(&scenario));
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("orchestrator: {}: {e}", file.display());
                    ExitCode::from(e.exit_code())
                }
            }
        }
        Cmd::Run { file, out, duration, passage } => {
            let scenario = match load(file.as_deref()) {
                Ok(s) => s,
                Err(code) => return code,
            };
            let mut scenario = scenario;
            if scenario.is_study() && !passage && duration.is_none() {
                let dir = out.or_else(|| scenario.output.clone()).unwrap_or_else(|| PathBuf::from("results").join(tttz_protocol::RunId::fresh().as_str()));
                return study(&scenario, &dir, false);
            }
            if let Some(d) = duration {
                if let Err(e) = scenario.set_duration(d) {
                    eprintln!("orchestrator: --duration: {e}");
                    return ExitCode::from(2);
                }
            }
            let options = RunOptions { out_dir: out, progress: std::io::stderr().is_terminal(), multi: None };
            match run(&scenario, &options) {
                Ok(outcome) => {
                    let s = &outcome.summary;
                    orchestrator::say!("results: {}", outcome.dir.display());
                    orchestrator::say_part!("{} soil steps of {} s (N_TM = {}) in {:.2} s", s.windows_completed, s.dt_z_s, s.n_tm, s.wall_seconds);
                    if let Some(ts) = &s.track_soil {
                        orchestrator::say_part!("; track-soil {}: {:.2} iterations per instant (max {})", ts.scheme, ts.mean_iterations, ts.max_iterations);
                    }
                    if let Some(c) = &s.contact {
                        orchestrator::say_part!("; contact {}: {:.2} per step (max {})", c.scheme, c.mean_iterations, c.max_iterations);
                    }
                    orchestrator::say!();
                    if let Some(v) = &s.verification {
                        for (role, e) in &v.max_relative_error {
                            orchestrator::say!("  {role} chain vs monolithic Newmark: max relative difference {e:.3e}");
                        }
                    }
                    ExitCode::SUCCESS
                }
                Err((e, dir)) => {
                    eprintln!("orchestrator: error: {e}");
                    if let Some(dir) = dir {
                        eprintln!("orchestrator: what was computed is in {}", dir.display());
                    }
                    ExitCode::from(e.exit_code())
                }
            }
        }
    }
}
