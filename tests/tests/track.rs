//! Issue 3: the track node against closed forms, through the whole process graph.

use tttz_tests::*;

/// A constant load moving on a rail on the Winkler soil node (Fryba 1972): after the start
/// transient has gone, the rail deflection under the load is `w0 / sqrt(1 - (v/v_cr)²)`.
#[test]
fn issue3_moving_load_on_rail_on_winkler_soil_matches_fryba() {
    let (k, speed, p) = (1.0e7f64, 300.0f64, 7.0e4f64);
    let (ei, m) = (2.059e11 * 3.217e-5, 60.64);
    let text = format!(
        r#"
[run]
duration = 0.2
dt_r = 1.0e-4
n_tm = 1
static_start = true

[interfaces]
# The track's support springs in series with the Winkler springs: 2k and 2k make k.
support_stiffness_per_area = {two_k}

[vehicle]
model = "moving_load"
speed = {speed}
axles = [-20.0]
wheel_load = {p}

[track]
model = "rail_beam"
x_start = -40.0
length = 120.0
rail_elements_per_fastener = 4
# 5% of critical at the cut-off frequency sqrt(k/m), so the start transient dies out.
rayleigh_alpha = {alpha}
rayleigh_beta = 0.0
monitors = []

[soil]
model = "winkler"
x = [0.0]
stiffness_per_area = [{two_k}]
damping_per_area = [0.0]
monitors = []
"#,
        two_k = 2.0 * k,
        alpha = 2.0 * 0.05 * (k / m).sqrt(),
    );
    let s = Scratch::new("fryba");
    let out = s.dir.join("out");
    let f = run(&s.write("fryba.toml", &text), &out);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    assert_clean(&f);
    let (t, cols) = read_records(&out, "vehicle");
    let lambda = (k / (4.0 * ei)).powf(0.25);
    let w0 = p * lambda / (2.0 * k);
    let v_cr = (4.0 * k * ei / (m * m)).powf(0.25);
    let alpha = speed / v_cr;
    let expected = w0 / (1.0 - alpha * alpha).sqrt();
    let static_err = (cols[0][0] - w0).abs() / w0;
    let peak = t.iter().zip(&cols[0]).filter(|(t, _)| **t >= 0.1).map(|(_, w)| *w).fold(f64::MIN, f64::max);
    let err = (peak - expected).abs() / expected;
    println!(
        "Fryba: v/v_cr = {alpha:.3}; static {:.4} mm (closed form {:.4} mm, {:.2}%); moving peak {:.4} mm (closed form {:.4} mm, {:.2}%)",
        cols[0][0] * 1e3,
        w0 * 1e3,
        static_err * 100.0,
        peak * 1e3,
        expected * 1e3,
        err * 100.0
    );
    assert!(static_err < 0.02, "static deflection off by {:.2}%", static_err * 100.0);
    assert!(err < 0.02, "moving-load peak off by {:.2}%", err * 100.0);
    let summary = read_summary(&out);
    println!("iterations: track-soil {}, contact {}", summary["track_soil"]["mean_iterations"], summary["contact"]["mean_iterations"]);
}

/// The built-in `track-winkler` scenario shortened to `duration` s, the leading wheelset at
/// x = 12 m (just before point A) on a 110 m track.
fn train_at_point_a_on_winkler(duration: f64) -> String {
    include_str!("../../orchestrator/scenarios/track-winkler.toml")
        .replace("duration = 0.1", &format!("duration = {duration}"))
        .replace("first_wheelset_x = -5.0 ", "first_wheelset_x = 12.0 ")
        .replace("x_start = -90.0 ", "x_start = -70.0 ")
        .replace("length = 150.0", "length = 110.0")
}

/// N_TM = 1, 2, 4, 6 on the train-track-Winkler system: the peak wheel-rail force and the peak
/// rail deflection at point A stay within 2% of N_TM = 1.
#[test]
fn issue3_multi_rate_keeps_peak_wheel_force_and_rail_deflection() {
    let s = Scratch::new("multirate-track");
    let base = train_at_point_a_on_winkler(0.048);
    let mut reference = None;
    println!("N_TM  peak wheel force (kN)  peak rail deflection at A (mm)  track-soil it  contact it");
    for n_tm in [1u32, 2, 4, 6] {
        let text = base.replace("n_tm = 2 ", &format!("n_tm = {n_tm} "));
        let out = s.dir.join(format!("n{n_tm}"));
        let f = run(&s.write(&format!("n{n_tm}.toml"), &text), &out);
        assert_eq!(f.code, Some(0), "N_TM = {n_tm}: {}", f.stderr);
        let vehicle = Records::read(&out, "vehicle").wheel_forces();
        let (_, track) = read_records(&out, "track");
        let force = vehicle.iter().flat_map(|c| c.iter()).cloned().fold(f64::MIN, f64::max);
        let rail = track[0].iter().cloned().fold(f64::MIN, f64::max);
        let summary = read_summary(&out);
        println!(
            "{n_tm:>4}  {:>22.3}  {:>30.4}  {:>13.2}  {:>10.2}",
            force / 1e3,
            rail * 1e3,
            summary["track_soil"]["mean_iterations"].as_f64().unwrap(),
            summary["contact"]["mean_iterations"].as_f64().unwrap()
        );
        match reference {
            None => reference = Some((force, rail)),
            Some((f1, r1)) => {
                assert!((force - f1).abs() < 0.02 * f1, "N_TM = {n_tm}: peak force {force} vs {f1}");
                assert!((rail - r1).abs() < 0.02 * r1, "N_TM = {n_tm}: peak rail deflection {rail} vs {r1}");
            }
        }
    }
}

/// The slab acceleration under a passing train has its spectral peaks where the spectrum of the
/// moving axle-load pattern has them (paper section 2 validation: V/20 m, V/17.5 m, V/15 m and
/// the lines of the car length). Six CRH2-pattern cars resolve the lines to V/150 m.
#[test]
fn issue3_slab_acceleration_peaks_follow_the_axle_load_pattern() {
    let speed = 300.0 / 3.6;
    let (cars, car_length, l_c, l_t) = (6usize, 25.0, 8.6875, 1.25);
    let front = -20.0;
    let mut axles = Vec::new();
    for c in 0..cars {
        let centre = front - c as f64 * car_length - (l_c + l_t);
        for s in [l_c + l_t, l_c - l_t, -l_c + l_t, -l_c - l_t] {
            axles.push(centre + s);
        }
    }
    let monitor = 20.0;
    let text = format!(
        r#"
[run]
duration = 2.4
dt_r = 2.0e-3
n_tm = 1
static_start = true

[vehicle]
model = "moving_load"
speed = {speed}
axles = {axles:?}
wheel_load = 7.0e4

[track]
model = "slab_track"
x_start = -180.0
length = 365.0                  # m: to 185 m, past the front axle at the end (180 m)
rail_elements_per_fastener = 1
monitors = [{monitor}]

[soil]
model = "winkler"
"#
    );
    let s = Scratch::new("axle-spectrum");
    let out = s.dir.join("out");
    let f = run(&s.write("spectrum.toml", &text), &out);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    let (t, cols) = read_records(&out, "track");
    // Series of the monitor: rail w, slab w, slab a, baseplate w.
    let acc = &cols[2];
    let dt = t[2] - t[1];
    let band = |f: f64| (2.0..=30.0).contains(&f);
    let freqs: Vec<f64> = (0..5600).map(|i| 2.0 + i as f64 * 0.005).filter(|f| band(*f)).collect();
    // |DFT| of the simulated acceleration, and of the axle pattern seen at the monitor
    // (unit loads passing at t_k = (monitor - x_k) / V).
    let amplitude = |series: &dyn Fn(f64) -> (f64, f64)| -> Vec<f64> {
        freqs.iter().map(|&f| { let (re, im) = series(f); (re * re + im * im).sqrt() }).collect()
    };
    let simulated = amplitude(&|f| {
        acc.iter().enumerate().fold((0.0, 0.0), |(re, im), (k, a)| {
            let w = std::f64::consts::TAU * f * k as f64 * dt;
            (re + a * w.cos(), im - a * w.sin())
        })
    });
    let pattern = amplitude(&|f| {
        axles.iter().fold((0.0, 0.0), |(re, im), x| {
            let w = std::f64::consts::TAU * f * (monitor - x) / speed;
            (re + w.cos(), im - w.sin())
        })
    });
    let peaks = |a: &[f64], threshold: f64, most: usize| -> Vec<f64> {
        let top = a.iter().cloned().fold(0.0, f64::max);
        let mut p: Vec<(f64, f64)> = (1..a.len() - 1)
            .filter(|&i| a[i] > a[i - 1] && a[i] >= a[i + 1] && a[i] > threshold * top)
            .map(|i| (a[i], freqs[i]))
            .collect();
        p.sort_by(|x, y| y.0.partial_cmp(&x.0).unwrap());
        p.into_iter().take(most).map(|(_, f)| f).collect()
    };
    // The six strongest lines of the response, against every clear line of the load pattern.
    let (sim, pat) = (peaks(&simulated, 0.2, 6), peaks(&pattern, 0.1, 40));
    println!("slab acceleration peaks (Hz): {sim:.2?}");
    println!("axle-pattern peaks (Hz):      {pat:.2?}");
    for f in &sim {
        println!("  {f:.2} Hz = {:.2} x V/25 m", f / (speed / car_length));
    }
    println!("V/20 m = {:.2} Hz, V/17.5 m = {:.2} Hz, V/15 m = {:.2} Hz, V/25 m = {:.2} Hz", speed / 20.0, speed / 17.5, speed / 15.0, speed / 25.0);
    assert!(sim.len() >= 3, "too few peaks: {sim:?}");
    for f in &sim {
        let nearest = pat.iter().map(|p| (p - f).abs() / p).fold(f64::INFINITY, f64::min);
        assert!(nearest < 0.05, "simulated peak {f:.2} Hz is {:.1}% from the nearest axle-pattern peak", nearest * 100.0);
    }
}

/// The track-soil exchange is a numerical choice: the Robin exchange (soil holds the contact
/// springs, track stands on k_R springs and gets g = f + k_R A x) and the displacement exchange
/// (both hold the contact springs) converge to the same coupled solution, whatever k_R, when
/// both step together (N_TM = 1): records of the train on slab track on the Winkler soil agree
/// to the coupling tolerance. With N_TM > 1 the interpolated quantity differs (soil
/// displacement or Robin load), so the schemes differ by their multi-rate error: the peaks stay
/// within 1%.
#[test]
fn issue3_robin_and_displacement_exchanges_give_the_same_physics() {
    let s = Scratch::new("exchange");
    let base = train_at_point_a_on_winkler(0.024);
    for n_tm in [1u32, 4] {
        let mut runs = Vec::new();
        for (name, exchange) in [
            ("displacement", "track_soil_exchange = \"displacement\""),
            ("robin-k30", "track_soil_exchange = \"robin\"\nrobin_stiffness_per_area = 1.9e8"),
            ("robin-stiff", "track_soil_exchange = \"robin\"\nrobin_stiffness_per_area = 2.0e9\nrobin_damping_per_area = 1.0e5"),
        ] {
            let text = base.replace("n_tm = 2 ", &format!("n_tm = {n_tm} ")).replace("[interfaces]\n", &format!("[interfaces]\n{exchange}\n"));
            let out = s.dir.join(format!("{name}-{n_tm}"));
            let f = run(&s.write(&format!("{name}-{n_tm}.toml"), &text), &out);
            assert_eq!(f.code, Some(0), "{name}: {}", f.stderr);
            let vehicle = Records::read(&out, "vehicle").wheel_forces();
            let (_, track) = read_records(&out, "track");
            let its = read_summary(&out)["track_soil"]["mean_iterations"].as_f64().unwrap();
            runs.push((name, vehicle, track, its));
        }
        let peak = |c: &[Vec<f64>]| c.iter().flat_map(|x| x.iter()).fold(0.0f64, |m, x| m.max(x.abs()));
        let (_, v0, t0, _) = &runs[0];
        for (name, v, t, its) in &runs {
            // Wheel forces and the rail deflection at A.
            let force_diff = v0.iter().zip(v).flat_map(|(a, b)| a.iter().zip(b)).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            let rail_diff = t0[0].iter().zip(&t[0]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            let (force_scale, rail_scale) = (peak(v0), peak(&t0[..1]));
            let peak_diff = ((peak(v) - force_scale) / force_scale).abs().max(((peak(&t[..1]) - rail_scale) / rail_scale).abs());
            println!(
                "N_TM = {n_tm}, {name:>13}: track-soil iterations {its:.2}; wheel force differs by {:.2e}, rail deflection at A by {:.2e} (relative); peaks by {peak_diff:.2e}",
                force_diff / force_scale,
                rail_diff / rail_scale
            );
            if n_tm == 1 {
                assert!(force_diff < 1e-5 * force_scale, "{name}: wheel forces differ by {force_diff} N");
                assert!(rail_diff < 1e-5 * rail_scale, "{name}: rail deflection differs by {rail_diff} m");
            } else {
                assert!(peak_diff < 0.01, "N_TM = {n_tm}, {name}: peaks differ by {peak_diff}");
            }
        }
    }
}

/// Inexact contact in the early track-soil passes (`contact_forcing`, the default) gives the
/// solution of tight contact in every pass: the committed pass always has the contact at its
/// own tolerance, so wheel forces and rail deflection agree to the coupling tolerances; the
/// contact needs fewer iterations.
#[test]
fn issue3_inexact_contact_in_early_passes_gives_the_tight_solution() {
    let s = Scratch::new("forcing");
    // Aitken contact, whose iteration count the forcing term lowers; block Broyden, the default,
    // already converges the contact in about two passes either way.
    let base = train_at_point_a_on_winkler(0.024)
        .replace("n_tm = 2 ", "n_tm = 6 ")
        .replace("[coupling.contact]\nscheme = \"block-broyden\"", "[coupling.contact]\nscheme = \"aitken\"");
    assert!(base.contains("[coupling.contact]\nscheme = \"aitken\""));
    let mut runs = Vec::new();
    for forcing in ["0.0", "1.0e-2"] {
        let text = base.replace("[coupling.track_soil]\n", &format!("[coupling.track_soil]\ncontact_forcing = {forcing}\n"));
        let out = s.dir.join(format!("forcing-{forcing}"));
        let f = run(&s.write(&format!("forcing-{forcing}.toml"), &text), &out);
        assert_eq!(f.code, Some(0), "contact_forcing = {forcing}: {}", f.stderr);
        let vehicle = Records::read(&out, "vehicle").wheel_forces();
        let (_, track) = read_records(&out, "track");
        let summary = read_summary(&out);
        let its = (summary["track_soil"]["mean_iterations"].as_f64().unwrap(), summary["contact"]["mean_iterations"].as_f64().unwrap());
        runs.push((vehicle, track, its));
    }
    let peak = |c: &[Vec<f64>]| c.iter().flat_map(|x| x.iter()).fold(0.0f64, |m, x| m.max(x.abs()));
    let ((v0, t0, its0), (v1, t1, its1)) = (&runs[0], &runs[1]);
    let force_diff = v0.iter().zip(v1).flat_map(|(a, b)| a.iter().zip(b)).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / peak(v0);
    let rail_diff = t0[0].iter().zip(&t1[0]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / peak(&t0[..1]);
    println!("tight contact: {its0:?} (track-soil, contact iterations); inexact early passes: {its1:?}; wheel forces differ by {force_diff:.2e}, rail deflection at A by {rail_diff:.2e} (relative)");
    assert!(force_diff < 1e-5 && rail_diff < 1e-5, "wheel forces differ by {force_diff:e}, rail deflection by {rail_diff:e}");
    assert!(its1.1 < its0.1, "the inexact passes need fewer contact iterations: {its1:?} against {its0:?}");
}

/// Issue 17: the plate track (Mindlin-plate slabs, double-beam baseplates, Eq. 7 over the
/// footprint) through the whole process graph: one jump step of the `quick` study on plates
/// and on beams. The soil's stresses and the first settlement agree to some percent (the
/// plates spread the wheel loads a little differently), the plate track has more DOFs and
/// more support points, and the report draws the paper's Fig. 26 depth lines.
#[test]
fn issue17_the_plate_track_runs_a_jump_step_next_to_the_beam_track() {
    const QUICK: &str = include_str!("../../orchestrator/scenarios/quick.toml");
    let s = Scratch::new("issue17-plate");
    let mut results = Vec::new();
    for elements in ["plate", "beam"] {
        let text = QUICK.replacen("elements = \"plate\"", &format!("elements = \"{elements}\""), 1).replacen("total_cycles = 100000", "total_cycles = 1", 1);
        assert!(text.contains(&format!("elements = \"{elements}\"")) && !text.contains("total_cycles = 100000"), "the quick scenario's keys");
        let out = s.dir.join(elements);
        let f = run(&s.write(&format!("{elements}.toml"), &text), &out);
        assert_eq!(f.code, Some(0), "{elements}: {}\n{}", f.stdout, f.stderr);
        assert_all_clean(&f);
        let summary = read_summary(&out);
        let step = summary["jump_steps"][0].clone();
        let passage = read_summary(&out.join("passages").join("step-001"));
        let track_dofs = passage["nodes"].as_array().unwrap().iter().find(|n| n["role"] == "track").unwrap()["dofs"].as_u64().unwrap();
        let profiles = std::fs::read_to_string(out.join("report").join("depth_profiles.csv")).expect("Fig. 26 table");
        for x in ["5.5", "13", "18", "28"] {
            assert!(profiles.lines().any(|l| l.split(',').nth(1) == Some(x)), "{elements}: depth line at x = {x} m");
        }
        let (a, b) = (step["settlement_a_mm"].as_f64().unwrap(), step["settlement_b_mm"].as_f64().unwrap());
        println!("{elements}: track {track_dofs} DOFs, S at A {a:.4} mm, B {b:.4} mm, soil acceleration {:.3} m/s2", step["max_soil_acc_m_s2"].as_f64().unwrap());
        results.push((track_dofs, a, b));
    }
    let ((plate_dofs, pa, pb), (beam_dofs, ba, bb)) = (results[0], results[1]);
    assert!(plate_dofs > beam_dofs);
    assert!((pa - ba).abs() < 0.15 * ba && (pb - bb).abs() < 0.15 * bb, "plate A {pa} B {pb} against beam A {ba} B {bb}");
}
