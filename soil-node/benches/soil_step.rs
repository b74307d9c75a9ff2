//! Cost of the 3D soil: factorisation and one Newmark step by mesh size. Prints figures.
//!
//! Run: `cargo bench -p soil-node --bench soil_step` (env TTTZ_SOIL_SECTION for another
//! `[soil]` TOML text).
use std::time::Instant;

use soil_node::continuum::Continuum;
use tttz_node::Solver;
use tttz_protocol::ports::TRACK_INTERFACE_DISPLACEMENT;
use tttz_protocol::{PortSpec, Setup};

fn main() {
    let section = std::env::var("TTTZ_SOIL_SECTION").unwrap_or_else(|_| "[geometry]\nx_min = -20.0\nx_max = 70.0\nelement_x = 1.0\n".into());
    let mut points = Vec::new();
    let mut x = -19.8;
    while x < 69.8 {
        for y in [-1.2, 0.0, 1.2] {
            points.push([x, y, 0.0]);
        }
        x += 0.63;
    }
    let n = points.len();
    let areas = vec![0.63 * 1.0; n];
    let setup = Setup {
        dt: 6e-4,
        dt_r: 1e-4,
        n_tm: 6,
        duration: 1.0,
        model: "continuum".into(),
        section,
        interfaces: "support_stiffness_per_area = 4.5e9\ntrack_soil_exchange = \"displacement\"\n".into(),
        upstream: vec![PortSpec { name: TRACK_INTERFACE_DISPLACEMENT.into(), len: n, points, areas, cells: None }],
    };
    let t0 = Instant::now();
    let mut soil = Continuum::new(&setup).expect("soil");
    let build = t0.elapsed().as_secs_f64();
    let info = soil.info();
    let ne = info.outputs[2].len;
    let mut input = vec![1e-4; 2 * n];
    input[n..].iter_mut().for_each(|v| *v = 0.0);
    let mut out = vec![0.0; 2 * n + ne];
    let steps = 20;
    let (mut trial_s, mut commit_s) = (0.0, 0.0);
    for i in 0..steps {
        let t1 = Instant::now();
        for _ in 0..3 {
            soil.trial(i as f64 * 6e-4, 6e-4, &input, &mut out).unwrap();
        }
        let t2 = Instant::now();
        soil.accept().unwrap();
        soil.commit().unwrap();
        trial_s += (t2 - t1).as_secs_f64() / 3.0;
        commit_s += t2.elapsed().as_secs_f64();
    }
    let step = (trial_s + commit_s) / steps as f64;
    println!("per step: trial {:.3} ms (each of 3), accept + commit {:.2} ms", trial_s / steps as f64 * 1e3, commit_s / steps as f64 * 1e3);
    let nd = soil.dofs();
    let mut b = vec![1.0; nd];
    let t2 = Instant::now();
    for _ in 0..steps {
        soil.newmark_mut().solve_effective(&mut b);
    }
    let solve = t2.elapsed().as_secs_f64() / steps as f64;
    println!("factor nonzeros {} ({:.0} MB), bare solve {:.2} ms", soil.newmark_mut().factor_nonzeros(), soil.newmark_mut().factor_nonzeros() as f64 * 8e-6, solve * 1e3);
    println!("soil {} DOFs, {} elements, {} support points: build+factor {:.2} s, step {:.2} ms ({})", soil.dofs(), ne, n, build, step * 1e3, info.notes.join("; "));
}
