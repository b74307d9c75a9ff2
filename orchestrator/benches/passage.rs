//! Cost of the train-track-transition zone dynamics (issues 3, 16 and 17). Prints figures;
//! asserts nothing.
//!
//! 1. The default passage with the spatial train (`crh2`, the default) and with the vertical
//!    one (`crh2_vertical`) side by side: wall time, setup, static start, time marching, each
//!    node's seconds, DOFs and the coupling iterations, and where the spatial model's extra
//!    time goes. The whole passage (1.62 s) unless `TTTZ_BENCH_MODELS_DURATION` (s) says
//!    otherwise; `TTTZ_BENCH_MODELS=0` skips this part.
//! 2. The default passage on the beam track, on the default's plates over the transition (`plate_region`)
//!    and on plates everywhere (`elements = "plate"`) side by side, the same figures (issue 17); `TTTZ_BENCH_TRACKS_DURATION` (s),
//!    `TTTZ_BENCH_TRACKS=0` skips it.
//! 3. The built-in `default` scenario (the paper's case: 3 CRH2 cars on CRTS III slab track on
//!    the 3D transition zone) for the first part of the passage with N_TM = 1, 2, 4, 6: the wall
//!    time, each node's share, the soil DOF count and the mean coupling iterations. Set
//!    `TTTZ_BENCH_SCENARIO` for another built-in scenario (`paper-resolution`: cost per soil
//!    step at the paper's size), `TTTZ_BENCH_DURATION` (s) for another window (default 0.048 s,
//!    a multiple of 12 dt_R); `TTTZ_BENCH_NTM=0` skips this part.
//!
//! Run: `cargo build --release && cargo bench -p orchestrator --bench passage`.

use std::path::PathBuf;

mod common;

use common::{node_dofs, node_seconds, peak_of};
use orchestrator::run::{run, RunOptions};
use orchestrator::scenario::{built_in, Scenario};

/// `TTTZ_BENCH_<name>` is not "0".
fn part_enabled(name: &str) -> bool {
    std::env::var(format!("TTTZ_BENCH_{name}")).map_or(true, |v| v != "0")
}

/// The default passage in two variants side by side: each a label and the scenario text with
/// one substitution made (`from` → `to`).
fn side_by_side(title: &str, duration_var: &str, variants: &[(&str, &str, &str)]) -> Vec<(String, orchestrator::results::Summary)> {
    let text = built_in("default").expect("the default scenario");
    let base = Scenario::parse(text, PathBuf::from(".")).expect("built-in scenario");
    let duration: f64 = std::env::var(duration_var).ok().and_then(|v| v.parse().ok()).unwrap_or(base.duration);
    println!("== default passage, {duration} s, {title} (one process per node)");
    let mut rows = Vec::new();
    for &(label, from, to) in variants {
        let changed = text.replacen(from, to, 1);
        assert!(changed.contains(to), "the default scenario has {from:?}");
        let mut scenario = Scenario::parse(&changed, PathBuf::from(".")).expect("built-in scenario");
        scenario.duration = duration;
        scenario.windows = (duration / scenario.dt_z()).round() as usize;
        let out = std::env::temp_dir().join(format!("tttz-passage-{}-{label}", std::process::id()));
        let outcome = run(&scenario, &RunOptions { out_dir: Some(out.clone()), progress: false, multi: None }).unwrap_or_else(|(e, _)| panic!("{label}: {e}"));
        let _ = std::fs::remove_dir_all(out);
        rows.push((label.to_string(), outcome.summary));
    }
    println!("{:<14} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>10} {:>11} {:>11} {:>10}", "variant", "wall s", "setup s", "static s", "march s", "vehicle s", "track s", "soil s", "track DOFs", "vehicle DOFs", "contact it", "ts it");
    for (label, s) in &rows {
        println!(
            "{label:<14} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10} {:>11} {:>11.2} {:>10.2}",
            s.wall_seconds,
            s.wall_seconds - s.static_start_seconds - s.windows_seconds,
            s.static_start_seconds,
            s.windows_seconds,
            node_seconds(s, "vehicle"),
            node_seconds(s, "track"),
            node_seconds(s, "soil"),
            node_dofs(s, "track"),
            node_dofs(s, "vehicle"),
            s.contact.as_ref().map_or(0.0, |c| c.mean_iterations),
            s.track_soil.as_ref().map_or(0.0, |c| c.mean_iterations),
        );
    }
    rows
}

/// The default passage with each vehicle model, side by side.
fn models() {
    let rows = side_by_side("spatial and vertical train", "TTTZ_BENCH_MODELS_DURATION", &[("crh2", "model = \"crh2\"\n", "model = \"crh2\"\n"), ("crh2_vertical", "model = \"crh2\"\n", "model = \"crh2_vertical\"\n")]);
    let (spatial, vertical) = (&rows[0].1, &rows[1].1);
    println!(
        "spatial / vertical wall time: {:.3} (budget 1.25); the extra {:.1} s: vehicle {:+.1} s, track {:+.1} s (its lateral rails and the extra contact iterations), soil {:+.1} s",
        spatial.wall_seconds / vertical.wall_seconds,
        spatial.wall_seconds - vertical.wall_seconds,
        node_seconds(spatial, "vehicle") - node_seconds(vertical, "vehicle"),
        node_seconds(spatial, "track") - node_seconds(vertical, "track"),
        node_seconds(spatial, "soil") - node_seconds(vertical, "soil"),
    );
    println!("(node seconds count the answered calls only; the soil's step solve overlaps the next window's vehicle-track work)\n");
}

/// The default passage on the plate track (plates over the soil model, and everywhere) and
/// on the beam track, side by side (issue 17).
fn tracks() {
    // The default scenario's track: plates over the transition (3 baseplate units).
    let region = "elements = \"plate\"\nplate_region = [0.0, 40.0]";
    let (beam, everywhere) = ("elements = \"beam\"\n# plate_region = [0.0, 40.0]", "elements = \"plate\"\n# plate_region = [0.0, 40.0]");
    let rows = side_by_side("plate and beam track", "TTTZ_BENCH_TRACKS_DURATION", &[("beam", region, beam), ("plate-region", region, region), ("plate", region, everywhere)]);
    let b = &rows[0].1;
    for (label, p) in &rows[1..] {
        println!(
            "{label} / beam wall time: {:.3} (goal 1.3); track node {:.3}; the extra {:.1} s: track {:+.1} s, soil {:+.1} s, vehicle {:+.1} s",
            p.wall_seconds / b.wall_seconds,
            node_seconds(p, "track") / node_seconds(b, "track"),
            p.wall_seconds - b.wall_seconds,
            node_seconds(p, "track") - node_seconds(b, "track"),
            node_seconds(p, "soil") - node_seconds(b, "soil"),
            node_seconds(p, "vehicle") - node_seconds(b, "vehicle"),
        );
    }
    println!();
}

fn main() {
    if part_enabled("TRACKS") {
        tracks();
    }
    if part_enabled("MODELS") {
        models();
    }
    if part_enabled("NTM") {
        n_tm_table();
    }
}

/// The N_TM table of issue 3.
fn n_tm_table() {
    let name = std::env::var("TTTZ_BENCH_SCENARIO").unwrap_or_else(|_| "default".into());
    let duration: f64 = std::env::var("TTTZ_BENCH_DURATION").ok().and_then(|v| v.parse().ok()).unwrap_or(0.048);
    let text = built_in(&name).unwrap_or_else(|| panic!("no built-in scenario {name}"));
    println!("== {name}: {duration} s of the passage, one process per node");
    println!(
        "{:>5} {:>8} {:>8} {:>8} {:>10} {:>10} {:>9} {:>9} {:>9} {:>10} {:>12} {:>10}",
        "N_TM", "wall s", "setup s", "static s", "windows s", "vs N_TM=1", "vehicle", "track", "soil", "soil DOFs", "it/instant", "contact it"
    );
    let mut first = None;
    let mut peaks = Vec::new();
    for n_tm in [1u32, 2, 4, 6] {
        let mut scenario = Scenario::parse(text, PathBuf::from(".")).expect("built-in scenario");
        scenario.n_tm = n_tm;
        scenario.duration = duration;
        scenario.windows = (duration / scenario.dt_z()).round() as usize;
        let out = std::env::temp_dir().join(format!("tttz-passage-{}-{n_tm}", std::process::id()));
        let outcome = run(&scenario, &RunOptions { out_dir: Some(out.clone()), progress: false, multi: None })
            .unwrap_or_else(|(e, _)| panic!("N_TM = {n_tm}: {e}"));
        let s = &outcome.summary;
        let share = |role: &str| s.nodes.iter().find(|n| format!("{:?}", n.role).to_lowercase() == role).map_or(0.0, |n| n.seconds / s.wall_seconds * 100.0);
        let soil_dofs = s.nodes.iter().find(|n| format!("{:?}", n.role) == "Soil").map_or(0, |n| n.dofs);
        let base = *first.get_or_insert(s.windows_seconds);
        println!(
            "{n_tm:>5} {:>8.2} {:>8.2} {:>8.2} {:>10.2} {:>9.1}% {:>8.1}% {:>8.1}% {:>8.1}% {soil_dofs:>10} {:>12.2} {:>10.2}",
            s.wall_seconds,
            s.wall_seconds - s.static_start_seconds - s.windows_seconds,
            s.static_start_seconds,
            s.windows_seconds,
            100.0 * s.windows_seconds / base,
            share("vehicle"),
            share("track"),
            share("soil"),
            s.track_soil.as_ref().map_or(0.0, |t| t.mean_iterations),
            s.contact.as_ref().map_or(0.0, |c| c.mean_iterations),
        );
        peaks.push((n_tm, peak_of(&out, "vehicle", |name| name.starts_with("wheel")), peak_of(&out, "track", |name| name.starts_with("rail_left_w_x14.2"))));
        let _ = std::fs::remove_dir_all(out);
    }
    println!("N_TM  peak wheel-rail force (kN)  peak rail deflection at A (mm)  (vs N_TM = 1)");
    for &(n_tm, force, rail) in &peaks {
        println!("{n_tm:>4}  {:>26.3}  {:>30.4}  ({:+.3}%, {:+.3}%)", force / 1e3, rail * 1e3, 100.0 * (force / peaks[0].1 - 1.0), 100.0 * (rail / peaks[0].2 - 1.0));
    }
    println!("(vs N_TM=1 compares the windows after the static start; the paper's Table 1: 100%, 50%, 25%, 16.7% of N_TM = 1.");
    println!(" node shares are of the whole wall time and count only the answered calls: the soil's step solve runs after its unanswered commit.)");
}
