//! IPC cost of the co-simulation (issue 2). Prints figures; asserts nothing.
//!
//! 1. Round trip of one coupling exchange (orchestrator -> node trial -> reply) over iceoryx2,
//!    with 1,000 and 100,000 f64 per direction, against a loopback node process, with both ends
//!    blocking at once and spinning first (`run.spin_wait`'s default).
//! 2. The default coupled system run with all subsystems in this process versus as separate
//!    processes: the IPC overhead as a ratio.
//!
//! Run: `cargo build --release && cargo bench -p orchestrator --bench coupling_ipc`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use orchestrator::run::{run, RunOptions};
use orchestrator::scenario::{NodeSpec, Program, Scenario, Transport};
use orchestrator::subsystem::Subsystem;
use orchestrator::supervisor::Supervisor;
use tttz_protocol::{Role, RunId, Setup};

fn round_trips(len: usize, exchanges: usize, spin_wait: Duration) -> (f64, f64, f64) {
    let mut supervisor = Supervisor::new(RunId::fresh()).expect("supervisor");
    let spec = NodeSpec {
        role: Role::Soil,
        program: Program::Sibling(Role::Soil.default_program()),
        model: "loopback".into(),
        section: format!("model = \"loopback\"\nlen = {len}\n"),
    };
    let setup = Setup {
        dt: 1e-3,
        dt_r: 1e-3,
        n_tm: 1,
        duration: 1.0,
        model: spec.model.clone(),
        section: spec.section.clone(),
        interfaces: String::new(),
        upstream: vec![],
    };
    supervisor.spawn(&spec, &PathBuf::from("."), Duration::from_secs(10), Duration::from_secs(30), spin_wait).expect("loopback node starts");
    supervisor.setup(spec.role, &setup).expect("loopback node sets up");
    let node = supervisor.nodes_mut().next().expect("one node");
    let input: Vec<f64> = (0..len).map(|i| i as f64).collect();
    let mut samples = Vec::with_capacity(exchanges);
    for k in 0..exchanges + 20 {
        let start = Instant::now();
        let out = node.trial(k as u64, 0.0, 1e-3, &input).expect("trial");
        assert_eq!(out[len - 1], (len - 1) as f64);
        if k >= 20 {
            samples.push(start.elapsed().as_secs_f64());
        }
    }
    supervisor.shutdown();
    samples.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let median = samples[samples.len() / 2];
    let p90 = samples[samples.len() * 9 / 10];
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    (median, p90, mean)
}

fn coupled(transport: Transport, n_tm: u32, reps: usize) -> (f64, f64) {
    let text = orchestrator::scenario::CHAINS_SCENARIO.replace("n_tm = 2 ", &format!("n_tm = {n_tm} "));
    let mut scenario = Scenario::parse(&text, PathBuf::from(".")).expect("default scenario");
    scenario.transport = transport;
    let mut times = Vec::new();
    let mut iterations = 0.0;
    for r in 0..reps {
        let out = std::env::temp_dir().join(format!("tttz-bench-{}-{r}", std::process::id()));
        let outcome = run(&scenario, &RunOptions { out_dir: Some(out.clone()), progress: false, multi: None })
            .unwrap_or_else(|(e, _)| panic!("bench run failed: {e}"));
        times.push(outcome.summary.wall_seconds);
        iterations = outcome.summary.track_soil.map(|t| t.mean_iterations).unwrap_or(0.0);
        let _ = std::fs::remove_dir_all(out);
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (times[times.len() / 2], iterations)
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else to parse.
    println!("== one coupling exchange over iceoryx2 (orchestrator -> loopback node -> orchestrator)");
    println!("{:>10} {:>10} {:>12} {:>12} {:>12} {:>14}", "f64/dir", "spin us", "median us", "p90 us", "mean us", "GB/s (2 dirs)");
    let spin = Duration::from_secs_f64(orchestrator::scenario::DEFAULT_SPIN_WAIT);
    for (len, n) in [(1_000usize, 5_000usize), (100_000, 500)] {
        for spin_wait in [Duration::ZERO, spin] {
            let (median, p90, mean) = round_trips(len, n, spin_wait);
            let gbs = 2.0 * len as f64 * 8.0 / median / 1e9;
            println!("{len:>10} {:>10} {:>12.1} {:>12.1} {:>12.1} {gbs:>14.2}", spin_wait.as_micros(), median * 1e6, p90 * 1e6, mean * 1e6);
        }
    }
    println!();
    println!("== default coupled chain system: all in one process vs one process per node");
    println!("{:>5} {:>14} {:>14} {:>8} {:>14}", "N_TM", "in-process s", "processes s", "ratio", "it/instant");
    for n_tm in [1u32, 2, 6] {
        let (local, it) = coupled(Transport::InProcess, n_tm, 3);
        let (ipc, _) = coupled(Transport::Ipc, n_tm, 3);
        println!("{n_tm:>5} {local:>14.3} {ipc:>14.3} {:>8.1} {it:>14.2}", ipc / local);
    }
}
