//! The paper's Table 1 on the paper-size model (issue 18): 0.1 s of simulated time of the
//! `paper-resolution` scenario (750,000 soil DOFs, f32 factors ordered along the track) at
//! N_TM = 1, 2, 4, 6. Prints per N_TM the wall time with its setup, static start and time
//! marching, each node's share, each node's peak memory, and the marching time as a ratio to
//! N_TM = 1 next to the paper's (C2/C4/C6 = 50.0/25.1/16.7% of C1; C1 = 2.99 h, C6 = 0.50 h);
//! then the accuracy across N_TM at points the train passes within the window: the leading
//! wheelset starts at x = -12 m and reaches -3.7 m at 0.1 s, so the rail and the soil surface
//! are monitored at x = -6 m (passed after 0.072 s) next to A and B. Asserts nothing.
//!
//! `TTTZ_TABLE1_NTM` (e.g. "6" or "6,2") runs only those; `TTTZ_TABLE1_DURATION` (s) another
//! window (a multiple of 6 dt_R = 1.2 ms); `TTTZ_TABLE1_DROP` the soil's `factor_drop_tolerance`
//! (the scenario's 1e-8 keeps the step factor's dropped panels, whose solve is cheaper at a
//! shorter dt; 0 the whole f32 factor, whose solve costs the same at every dt, as the paper's
//! direct solver). Each run sets up the soil anew (3.5-5.5 minutes: the f32 factorisation and
//! the interface response's columns) and makes its static start (4.5-5.5 minutes).
//!
//! Run: `cargo build --release && cargo bench -p orchestrator --bench paper_table1`.

mod common;

use std::path::PathBuf;

use common::{node, node_seconds, peak_of};
use orchestrator::run::{run, RunOptions};
use orchestrator::scenario::{built_in, Scenario};

/// The paper's Table 1: N_TM and the cost relative to N_TM = 1, %; run from the largest N_TM
/// (the goal's case first).
const PAPER: [(u32, f64); 4] = [(6, 16.7), (4, 25.1), (2, 50.0), (1, 100.0)];

fn main() {
    let chosen: Vec<u32> = std::env::var("TTTZ_TABLE1_NTM").map_or(PAPER.iter().map(|p| p.0).collect(), |v| v.split(',').filter_map(|s| s.trim().parse().ok()).collect());
    let duration: f64 = std::env::var("TTTZ_TABLE1_DURATION").ok().and_then(|v| v.parse().ok()).unwrap_or(0.1);
    // The rail and the soil surface monitored where the leading wheels pass within the window.
    let text = built_in("paper-resolution").expect("the paper-resolution scenario");
    let text = text.replace("monitors = [14.2, 31.7]         # m: the paper's points A and B", "monitors = [-6.0, 14.2, 31.7]");
    let text = text.replacen("monitors = [14.2, 31.7]\n", "monitors = [-6.0, 14.2, 31.7]\n", 1);
    assert_eq!(text.matches("monitors = [-6.0, 14.2, 31.7]").count(), 2, "the track's and the soil's monitors");
    // The soil's step factor: its dropped panels (the scenario's), or another tolerance (0: the
    // whole f32 factor, whose solve costs the same at every dt, as the paper's direct solver).
    let drop = std::env::var("TTTZ_TABLE1_DROP").ok();
    let text = match &drop {
        Some(d) => text.replacen("interface_condensation = \"response\"\n", &format!("interface_condensation = \"response\"\nfactor_drop_tolerance = {d}\n"), 1),
        None => text,
    };
    assert_eq!(text.matches("factor_drop_tolerance").count(), usize::from(drop.is_some()), "TTTZ_TABLE1_DROP goes into the soil's section");
    println!("== paper-resolution, {duration} s simulated, one process per node, the soil's factor_drop_tolerance {}", drop.as_deref().unwrap_or("as the scenario's"));
    println!(
        "{:>5} {:>8} {:>8} {:>8} {:>10} {:>8} {:>8} {:>8} {:>10} {:>10} {:>9} {:>10}",
        "N_TM", "wall s", "setup s", "static s", "windows s", "vehicle", "track", "soil", "soil peak", "track peak", "it/inst", "contact it"
    );
    let mut windows = Vec::new();
    let mut accuracy = Vec::new();
    for &(n_tm, paper) in PAPER.iter().filter(|p| chosen.contains(&p.0)) {
        let mut scenario = Scenario::parse(&text, PathBuf::from(".")).expect("built-in scenario");
        scenario.n_tm = n_tm;
        scenario.duration = duration;
        scenario.windows = (duration / scenario.dt_z()).round() as usize;
        let out = std::env::temp_dir().join(format!("tttz-table1-{}-{n_tm}", std::process::id()));
        let outcome = run(&scenario, &RunOptions { out_dir: Some(out.clone()), progress: false, multi: None }).unwrap_or_else(|(e, _)| panic!("N_TM = {n_tm}: {e}"));
        let s = &outcome.summary;
        let share = |role: &str| 100.0 * node_seconds(s, role) / s.wall_seconds;
        let peak_gb = |role: &str| node(s, role).map_or(0.0, |n| n.peak_memory_bytes as f64 / 1e9);
        windows.push((n_tm, paper, s.windows_seconds));
        println!(
            "{n_tm:>5} {:>8.1} {:>8.1} {:>8.1} {:>10.1} {:>7.1}% {:>7.1}% {:>7.1}% {:>8.2} GB {:>7.2} GB {:>9.2} {:>10.2}",
            s.wall_seconds,
            s.setup_seconds,
            s.static_start_seconds,
            s.windows_seconds,
            share("vehicle"),
            share("track"),
            share("soil"),
            peak_gb("soil"),
            peak_gb("track"),
            s.track_soil.as_ref().map_or(0.0, |t| t.mean_iterations),
            s.contact.as_ref().map_or(0.0, |c| c.mean_iterations),
        );
        let force = peak_of(&out, "vehicle", |name| name.starts_with("wheel") && name.ends_with("_force_N") && !name.contains("lateral"));
        let rail = peak_of(&out, "track", |name| name.starts_with("rail_left_w_x-6"));
        let soil = peak_of(&out, "soil", |name| name.starts_with("surface_w_x-6"));
        accuracy.push((n_tm, force, rail, soil));
        let _ = std::fs::remove_dir_all(out);
    }
    if let Some(&(_, _, c1)) = windows.iter().find(|w| w.0 == 1) {
        println!("N_TM  time marching  of N_TM = 1  the paper's");
        for &(n_tm, paper, w) in windows.iter().rev() {
            println!("{n_tm:>4}  {w:>11.1} s  {:>9.1}%  {paper:>8.1}%", 100.0 * w / c1);
        }
    }
    println!("N_TM  peak wheel-rail normal force (kN)  peak rail deflection at x = -6 m (mm)  peak soil surface deflection at x = -6 m (mm)  (vs the first N_TM)");
    let (f0, r0, s0) = accuracy.first().map_or((1.0, 1.0, 1.0), |a| (a.1, a.2, a.3));
    for &(n_tm, force, rail, soil) in &accuracy {
        println!(
            "{n_tm:>4}  {:>33.3}  {:>37.4}  {:>44.4}  ({:+.3}%, {:+.3}%, {:+.3}%)",
            force / 1e3,
            rail * 1e3,
            soil * 1e3,
            100.0 * (force / f0 - 1.0),
            100.0 * (rail / r0 - 1.0),
            100.0 * (soil / s0 - 1.0)
        );
    }
    println!("(\"of N_TM = 1\" compares the time marching after the static start; the paper's C1 = 2.99 h, C6 = 0.50 h for 0.1 s.");
    println!(" node shares are of the whole wall time, setup included, and count only the answered calls.)");
}
