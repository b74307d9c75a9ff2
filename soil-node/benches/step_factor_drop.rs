//! The default soil's step factor with the negligible rows of its panels dropped
//! (`[soil] factor_drop_tolerance`): entries kept, solve time and solution error for a range of
//! tolerances, against the whole f32 factor. Prints figures; asserts nothing.
//!
//! Run: `cargo bench -p soil-node --bench step_factor_drop`.
use std::time::Instant;

use soil_node::continuum::Continuum;
use tttz_numerics::sparse::mul_symmetric;

mod common;

fn main() {
    let section = "factor_drop_tolerance = 0.0\n[geometry]\nx_min = -10.0\nx_max = 50.0\nelement_x = 1.0\nelements_across = 9\nlayer_elements = [2, 3, 3]\nground_depth = 8.0\nground_elements = 8\n";
    let setup = common::soil_under_track(section.into(), -10.0, 50.0, 1.2e-3, 6, "support_stiffness_per_area = 1.0e9\n");
    let mut soil = Continuum::new(&setup).expect("soil");
    let nd = soil.dofs();
    let nm = soil.newmark_mut().unwrap();
    // A realistic solution: the response to loads at a few surface points, smoothly spread.
    let mut b0 = vec![0.0; nd];
    for (i, v) in b0.iter_mut().enumerate() {
        if i % 3 == 2 {
            *v = 1e4 * ((i as f64) * 0.001).sin();
        }
    }
    for j in [3 * 700 + 2, 3 * 7000 + 2, 3 * 11000 + 2] {
        b0[j] += 1e5;
    }
    let mut x_true = b0.clone();
    nm.solve_effective(&mut x_true);
    let mut b = vec![0.0; nd];
    mul_symmetric(nm.effective_matrix(), &x_true, &mut b, false);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let err = |x: &[f64]| norm(&x.iter().zip(&x_true).map(|(a, b)| a - b).collect::<Vec<_>>()) / norm(&x_true);
    let reps = 10;
    let mut x = b.clone();
    let t = Instant::now();
    for _ in 0..reps {
        x.copy_from_slice(&b);
        nm.solve_effective(&mut x);
    }
    println!("whole f32 factor (faer's supernodal solve): {} values, solve {:.2} ms, error {:.2e}", nm.factor_nonzeros(), t.elapsed().as_secs_f64() / reps as f64 * 1e3, err(&x));
    for tol in [0.0, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4] {
        let t0 = Instant::now();
        let mut p = nm.effective_factor().panel_factor(tol).unwrap();
        let build = t0.elapsed().as_secs_f64();
        let t = Instant::now();
        for _ in 0..reps {
            x.copy_from_slice(&b);
            p.solve_in_place(&mut x);
        }
        let solve = t.elapsed().as_secs_f64() / reps as f64;
        println!(
            "tolerance {tol:.0e}: {} of {} entries ({:.1}%), {:.0} MB, build {:.2} s, solve {:.2} ms, error {:.2e}",
            p.entries(),
            p.exact_entries(),
            100.0 * p.entries() as f64 / p.exact_entries() as f64,
            p.bytes() as f64 / 1e6,
            build,
            solve * 1e3,
            err(&x)
        );
    }
}
