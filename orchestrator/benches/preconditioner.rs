//! The track-soil preconditioner's apply, `(I - J0)⁻¹` whole against without its negligible
//! entries (`[coupling.track_soil] jacobian_drop_tolerance`): what a pass costs the
//! orchestrator between the soil's image and the next pass.
//!
//! `cargo bench -p orchestrator --bench preconditioner` on a model with the default
//! interface's size (2,136 iterated entries) whose entries decay along the track;
//! `TTTZ_BENCH_JACOBIAN=<study>/state/track-soil-jacobian.bin` (with `TTTZ_BENCH_KEY` and
//! `TTTZ_BENCH_ENTRIES` if not the default's) applies a study's probed model instead.

use std::time::Instant;

use orchestrator::coupling::preconditioner::{JacobianModel, Preconditioner};

fn synthetic(n: usize) -> Vec<f64> {
    // Displacements then velocities, each numbered along the track, a column decaying over a
    // few entries on either side of its own, as the default interface's do.
    let half = n / 2;
    (0..n * n)
        .map(|k| {
            let (i, j) = (k % n, k / n);
            let d = (i % half) as f64 - (j % half) as f64;
            0.08 * (-d.abs() / 4.0).exp() * if (i < half) == (j < half) { 1.0 } else { 0.3 }
        })
        .collect()
}

fn time_apply(p: &mut Preconditioner, n: usize) -> f64 {
    let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.01).sin()).collect();
    let image: Vec<f64> = x.iter().map(|v| v * 1.01 + 1e-6).collect();
    let mut out = image.clone();
    let reps = 200;
    let started = Instant::now();
    for _ in 0..reps {
        out.copy_from_slice(&image);
        p.apply(&x, &mut out);
    }
    std::hint::black_box(&out);
    started.elapsed().as_secs_f64() / reps as f64
}

fn main() {
    let env = |k: &str| std::env::var(k).ok();
    let n: usize = env("TTTZ_BENCH_ENTRIES").and_then(|v| v.parse().ok()).unwrap_or(2136);
    let kept = env("TTTZ_BENCH_JACOBIAN").map(|path| {
        let key = env("TTTZ_BENCH_KEY").and_then(|v| v.parse().ok());
        // The key is the file's own unless given (a study's model is read whatever its key).
        let bytes = std::fs::read(&path).expect("the model file");
        let key = key.unwrap_or_else(|| u64::from_le_bytes(bytes[8..16].try_into().unwrap()));
        (path, key)
    });
    println!("preconditioner apply, {n} iterated entries ({})", kept.as_ref().map_or("synthetic model".to_string(), |(p, _)| p.clone()));
    println!("{:>10} {:>8} {:>12} {:>8}", "tolerance", "kept", "apply (µs)", "ratio");
    let mut whole = None;
    for tol in [0.0, 1e-8, 1e-7, 1e-6, 1e-5] {
        let mut p = match &kept {
            Some((path, key)) => JacobianModel::load(std::path::Path::new(path), *key, n, tol).expect("a model of this size and key").1,
            None => Preconditioner::from_jacobian(n, &synthetic(n), tol).expect("a regular model"),
        };
        let t = time_apply(&mut p, n);
        let w = *whole.get_or_insert(t);
        println!("{tol:>10.0e} {:>8.4} {:>12.1} {:>8.3}", p.kept_fraction(), t * 1e6, t / w);
    }
}
