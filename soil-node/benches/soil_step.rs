//! Cost of the 3D soil: factorisation and one Newmark step by mesh size. Prints figures.
//!
//! Run: `cargo bench -p soil-node --bench soil_step` (env TTTZ_SOIL_SECTION for another
//! `[soil]` TOML text).
use std::time::Instant;

use soil_node::continuum::Continuum;
use tttz_node::Solver;
use tttz_protocol::Setup;

mod common;

fn main() {
    let section = std::env::var("TTTZ_SOIL_SECTION").unwrap_or_else(|_| "[geometry]\nx_min = -20.0\nx_max = 70.0\nelement_x = 1.0\n".into());
    let setup = common::soil_under_track(section, -20.0, 70.0, 6e-4, 6, "support_stiffness_per_area = 4.5e9\ntrack_soil_exchange = \"displacement\"\n");
    // Speculative steps pass over `Z_E` twice a step: with all of it and without its
    // negligible rows (`interface_drop_tolerance`, the default 1e-8).
    for (speculative, drop) in [(false, 1e-8), (true, 0.0), (true, 1e-8)] {
        let mut setup = setup.clone();
        setup.section = format!("speculative_steps = {speculative}\ninterface_drop_tolerance = {drop:e}\n{}", setup.section);
        run(&setup, speculative, drop);
    }
}

/// Steps as the orchestrator drives the soil: three trials, then a commit.
fn run(setup: &Setup, speculative: bool, drop: f64) {
    let n = setup.upstream[0].len;
    let t0 = Instant::now();
    let mut soil = Continuum::new(setup).expect("soil");
    let build = t0.elapsed().as_secs_f64();
    let info = soil.info();
    let ne = info.outputs[2].len;
    let mut out = vec![0.0; 2 * n + ne];
    let steps = 20;
    let (mut trial_s, mut commit_s) = (0.0, 0.0);
    let clock = Instant::now();
    for i in 0..steps {
        let input: Vec<f64> = (0..2 * n).map(|j| if j < n { 1e-4 * (1.0 + 0.1 * (i as f64 * 0.2 + j as f64).sin()) } else { 0.0 }).collect();
        let t1 = Instant::now();
        for _ in 0..3 {
            soil.trial((i + 1) as f64 * 6e-4, 6e-4, &input, &mut out).unwrap();
        }
        let t2 = Instant::now();
        soil.commit().unwrap();
        trial_s += (t2 - t1).as_secs_f64() / 3.0;
        commit_s += t2.elapsed().as_secs_f64();
    }
    soil.current_state().unwrap();
    let step = clock.elapsed().as_secs_f64() / steps as f64;
    println!(
        "speculative steps {speculative}, interface_drop_tolerance {drop:e}: per step {:.2} ms (trial {:.3} ms each of 3, commit {:.2} ms on the main thread)",
        step * 1e3,
        trial_s / steps as f64 * 1e3,
        commit_s / steps as f64 * 1e3
    );
    let nd = soil.dofs();
    let state = soil.current_state().unwrap().clone();
    let mut r = vec![0.0; nd];
    let t3 = Instant::now();
    for _ in 0..steps {
        soil.newmark_mut().unwrap().add_increment_load(&state, &mut r);
    }
    let load = t3.elapsed().as_secs_f64() / steps as f64;
    let mut b = vec![1.0; nd];
    let t2 = Instant::now();
    for _ in 0..steps {
        soil.newmark_mut().unwrap().solve_effective(&mut b);
    }
    let solve = t2.elapsed().as_secs_f64() / steps as f64;
    let nnz = soil.newmark_mut().unwrap().factor_nonzeros();
    println!("factor nonzeros {} ({:.0} MB), bare solve {:.2} ms, increment load {:.2} ms", nnz, nnz as f64 * 8e-6, solve * 1e3, load * 1e3);
    println!("soil {} DOFs, {} elements, {} support points: build+factor+condense {:.2} s ({})", soil.dofs(), ne, n, build, info.notes.join("; "));
}
