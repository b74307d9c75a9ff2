//! The continuum soil against its own other paths: condensed and direct steps, single and
//! double precision, speculative and plain steps, kept and fresh setups.

use super::*;
use tttz_protocol::ports::*;
use tttz_protocol::PortSpec;

/// A soil of `section` under `points`. The small test models (from x = 0, 8 m or longer)
/// get a gravel wedge from 1 to 5 m and no monitors unless the section names them.
fn setup(section: &str, points: Vec<[f64; 3]>, areas: Vec<f64>) -> Setup {
    let mut section = section.to_string();
    if !section.contains("monitors") {
        section = format!("monitors = []\n{section}");
    }
    if !section.contains("wedge_") {
        section = section.replace("[geometry]\n", "[geometry]\nwedge_start = 1.0\nwedge_end = 5.0\n");
    }
    let section = section.as_str();
    let n = points.len();
    Setup {
        dt: 1e-3,
        dt_r: 1e-3,
        n_tm: 1,
        duration: 1.0,
        model: "continuum".into(),
        section: section.into(),
        interfaces: "support_stiffness_per_area = 4.5e9\ntrack_soil_exchange = \"displacement\"\n".into(),
        // As the track gives them: displacement and velocity at the same points.
        upstream: [TRACK_INTERFACE_DISPLACEMENT, TRACK_INTERFACE_VELOCITY]
            .map(|name| PortSpec { name: name.into(), len: n, points: points.clone(), areas: areas.clone(), cells: None, support_areas: vec![] })
            .into(),
    }
}

/// A static load through the support springs: the factorised solve satisfies K u = f, the
/// surface under the springs settles less than the imposed 1 mm, and the deviator stress
/// peaks near the loaded surface.
#[test]
fn static_support_load_solves_and_stresses_the_surface_layer_most() {
    let section = "[geometry]\nx_min = 0.0\nx_max = 12.0\nelement_x = 2.0\n";
    let points = vec![[5.0, -0.5, 0.0], [5.0, 0.5, 0.0], [7.0, 0.0, 0.0]];
    let areas = vec![1.0, 1.0, 2.0];
    let mut soil = Continuum::new(&setup(section, points.clone(), areas.clone())).unwrap();
    let np = points.len();
    // Track side pushed down 1 mm at every point: load = k A (1 mm - u_soil).
    let mut input = vec![1e-3; np];
    input.extend(vec![0.0; np]);
    let mut out = vec![0.0; 2 * np + soil.mesh.elements.len()];
    soil.trial(0.0, 0.0, &input, &mut out).unwrap();
    let applied: f64 = (0..np).map(|i| 4.5e9 * areas[i] * (1e-3 - out[i])).sum();
    let core = soil.core.get().unwrap();
    let u = &core.history.trial().u;
    let mut ku = vec![0.0; u.len()];
    tttz_numerics::sparse::mul(&core.newmark.k, u, &mut ku, false);
    // K u = f: summing the z rows of K u minus the support springs' own share leaves the
    // boundary reaction; simply check K u = load on every DOF.
    let err = ku.iter().zip(&core.load).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let scale = core.load.iter().map(|f| f.abs()).fold(0.0, f64::max);
    assert!(err < 1e-8 * scale, "residual {err} vs {scale}");
    assert!(applied > 0.0 && out[0] > 0.0 && out[0] < 1e-3, "soil surface {} m", out[0]);
    // Deviator stress is largest near the loaded surface.
    let ne = soil.mesh.elements.len();
    let stresses = &out[2 * np..2 * np + ne];
    let max_e = (0..ne).max_by(|&a, &b| stresses[a].partial_cmp(&stresses[b]).unwrap()).unwrap();
    let depth = soil.mesh.element_coordinates(max_e).iter().map(|p| p[2]).sum::<f64>() / 8.0;
    assert!(depth < 2.0, "peak deviator stress at depth {depth} m");
    println!("soil: {} DOFs; surface settlement {:.4} mm under 1 mm imposed on the springs; peak deviator stress {:.1} kPa", soil.dofs(), out[0] * 1e3, stresses[max_e] / 1e3);
}

/// The condensed interface is the same linear algebra as the direct step: the accepted
/// states agree to round-off and the outputs of repeated trials to the f32 rounding of
/// `Z_E`, with support damping too.
#[test]
fn condensed_soil_equals_the_direct_step() {
    // Two points beyond the mesh's ends stand on the outside ground.
    let points = vec![[3.0, -1.2, 0.0], [-1.0, 0.0, 0.0], [3.3, 0.0, 0.0], [4.1, 1.2, 0.0], [5.0, 0.4, 0.0], [9.0, 0.0, 0.0]];
    let areas = vec![0.5, 0.3, 0.6, 0.7, 0.4, 0.3];
    let np = points.len();
    let make = |condensed: &str| {
        let section = format!("interface_condensation = {condensed}\nstep_precision = \"double\"\n[geometry]\nx_min = 0.0\nx_max = 8.0\nelement_x = 1.0\n");
        let mut st = setup(&section, points.clone(), areas.clone());
        st.interfaces = "support_stiffness_per_area = 4.5e9\nsupport_damping_per_area = 2.0e6\ntrack_soil_exchange = \"displacement\"\n".into();
        Continuum::new(&st).unwrap()
    };
    let (mut direct, mut condensed, mut response) = (make("false"), make("true"), make("\"response\""));
    let ne = direct.mesh.elements.len();
    let (mut out_d, mut out_c, mut out_r) = (vec![0.0; 2 * np + ne], vec![0.0; 2 * np + ne], vec![0.0; 2 * np + ne]);
    // Static: an outside point sits at k_s x / (k_s + k_w) (springs in series).
    let mut input = vec![1e-3; np];
    input.extend(vec![0.0; np]);
    direct.trial(0.0, 0.0, &input, &mut out_d).unwrap();
    let expected = 4.5e9 * 1e-3 / (4.5e9 + crate::winkler::K30_SUBGRADE);
    assert!((out_d[1] - expected).abs() < 1e-12 && (out_d[5] - expected).abs() < 1e-12, "outside point at {} m, expected {expected}", out_d[1]);
    direct.rollback();
    let mut worst: f64 = 0.0;
    let mut worst_response: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for step in 1..=6 {
        let t = step as f64 * 1e-3;
        for iteration in 0..3 {
            let input: Vec<f64> = (0..2 * np)
                .map(|i| 1e-4 * ((i as f64 + 1.0) * 0.7 * t * 1e3 + iteration as f64 * 0.3).sin() * if i >= np { 5.0 } else { 1.0 })
                .collect();
            direct.trial(t, 1e-3, &input, &mut out_d).unwrap();
            condensed.trial(t, 1e-3, &input, &mut out_c).unwrap();
            response.trial(t, 1e-3, &input, &mut out_r).unwrap();
            for i in 0..2 * np {
                worst = worst.max((out_d[i] - out_c[i]).abs());
                worst_response = worst_response.max((out_d[i] - out_r[i]).abs());
                scale = scale.max(out_d[i].abs());
            }
        }
        // The accepted step is the step at rest plus the forces' response (Core::solve_full_from_rest).
        assert_eq!(response.core.get().unwrap().rest_trial, Some(1e-3), "the step at rest is in the trial buffer");
        for soil in [&mut direct, &mut condensed, &mut response] {
            soil.accept().unwrap();
            soil.commit().unwrap();
        }
        let a = direct.current_state().unwrap().clone();
        let sd = direct.accepted_stress().unwrap().to_vec();
        for soil in [&mut condensed, &mut response] {
            let b = soil.current_state().unwrap().clone();
            let state_err = a.u.iter().zip(&b.u).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            let state_scale = a.u.iter().map(|x| x.abs()).fold(0.0, f64::max);
            assert!(state_err <= 1e-10 * state_scale, "state differs by {state_err} (scale {state_scale})");
            let sc = soil.accepted_stress().unwrap().to_vec();
            assert_eq!(sd.len(), sc.len());
            let stress_err = sd.iter().zip(&sc).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            assert!(stress_err <= 1e-9 * sd.iter().fold(0.0, |m: f64, x| m.max(x.abs())));
        }
    }
    // The interface: Z_E is stored in f32 (condensation.rs), 1.5e-8 here, below the
    // coupling tolerance of 1e-7; the interface response alone is all f64.
    assert!(worst <= 5e-8 * scale, "interface outputs differ by {worst} (scale {scale})");
    assert!(worst_response <= 1e-11 * scale, "interface response alone: outputs differ by {worst_response} (scale {scale})");
    println!("condensed vs direct soil: interface outputs differ by {:.2e} of {:.2e} (the interface response alone: {:.2e})", worst, scale, worst_response);
}

/// Single-precision step solves (the default) against double precision: a soil of the
/// default's materials under support loads that move and oscillate over 40 steps. The
/// increment form keeps the difference at about 3e-7 of the displacement and of the
/// deviator stress (measured), far below what soil parameters are known to.
#[test]
fn single_precision_steps_match_double_precision() {
    let (u, s, _) = precision_gap("", 8.0);
    assert!(u <= 1e-5 && s <= 1e-5, "single precision: displacement {u:e}, deviator stress {s:e}");
}

/// The default step factor, f32 with the negligible rows of its panels dropped
/// (`factor_drop_tolerance = 1e-8`), against the f64 factor, on a mesh long enough for
/// the drop to matter (30 m): most of the factor goes, the steps stay within the f32
/// rounding of the whole factor.
#[test]
fn dropped_factor_steps_match_double_precision() {
    let (u0, s0, whole) = precision_gap("factor_drop_tolerance = 0.0\n", 30.0);
    let (u, s, kept) = precision_gap("", 30.0);
    println!("step factor {kept} of {whole} entries: displacement {u:.2e} (whole f32 factor {u0:.2e}), deviator stress {s:.2e} ({s0:.2e})");
    assert!(kept < whole / 2, "the drop keeps {kept} of {whole}");
    assert!(u <= 2.0 * u0 + 1e-7 && s <= 2.0 * s0 + 1e-7, "dropped factor: displacement {u:e} ({u0:e}), deviator stress {s:e} ({s0:e})");
}

/// Single-precision step solves (`extra` in the section) against double precision: a
/// soil of the default's materials, `length` m long, under support loads that move and
/// oscillate over 40 steps. Returns the largest differences of displacement and deviator
/// stress relative to their largest values, and the entries of the step factor (of the
/// dropped one if any). The increment form keeps them at about 3e-7 (measured), far below
/// what soil parameters are known to.
fn precision_gap(extra: &str, length: f64) -> (f64, f64, usize) {
    let geometry = format!("[geometry]\nx_min = 0.0\nx_max = {length}\nelement_x = 1.0\n");
    let gap = response_gap(&format!("step_precision = \"double\"\n{extra}{geometry}"), &format!("step_precision = \"single\"\n{extra}{geometry}"), length, false, 40);
    (gap.steps.0, gap.steps.1, gap.step_factor_entries)
}

/// The interface response alone in single-precision steps on f32 factors (`paper-resolution`'s
/// setting) against f64 steps: its accepted step, the step at rest plus the support forces'
/// response (`Core::solve_full_from_rest`), keeps the f32 error of the direct soil's
/// single-precision step.
#[test]
fn interface_response_alone_keeps_the_single_precision_error() {
    let geometry = "factor_precision = \"single\"\n[geometry]\nx_min = 0.0\nx_max = 30.0\nelement_x = 1.0\n";
    let double = format!("step_precision = \"double\"\n{geometry}");
    let direct = response_gap(&double, &format!("interface_condensation = false\n{geometry}"), 30.0, true, 40);
    let response = response_gap(&double, &format!("interface_condensation = \"response\"\n{geometry}"), 30.0, true, 40);
    println!("single-precision steps against f64: direct {:.1e} / {:.1e}, interface response alone {:.1e} / {:.1e} (displacement / deviator stress)", direct.steps.0, direct.steps.1, response.steps.0, response.steps.1);
    assert!(response.steps.0 <= 2.0 * direct.steps.0 + 1e-9 && response.steps.1 <= 2.0 * direct.steps.1 + 1e-9, "response {:?}, direct {:?}", response.steps, direct.steps);
    assert!(response.steps.0 <= 1e-5 && response.steps.1 <= 1e-5, "{:?}", response.steps);
}

/// How far two soils' responses lie apart ([`response_gap`]): the largest differences of
/// displacement and of deviator stress relative to their largest values, at the static start
/// and over the steps, and the entries of the second soil's step factor (of its dropped
/// panels if any).
struct Gap {
    statics: (f64, f64),
    steps: (f64, f64),
    step_factor_entries: usize,
}

/// Soils of the sections `a` (the reference) and `b`, `length` m long, under support loads
/// that move along the track at 83 m/s and oscillate at 60 Hz: a static start under the
/// first load if `static_start`, then `steps` steps of 1 ms.
fn response_gap(a: &str, b: &str, length: f64, static_start: bool, steps: usize) -> Gap {
    let label = |s: &str| s.lines().take_while(|l| !l.starts_with('[')).collect::<Vec<_>>().join(", ");
    let count = (length / 0.63) as usize - 1;
    let points: Vec<[f64; 3]> = (0..count).map(|i| [0.3 + 0.63 * i as f64, if i % 2 == 0 { -0.6 } else { 0.6 }, 0.0]).collect();
    let areas = vec![0.6; points.len()];
    let np = points.len();
    let make = |section: &str| {
        let mut st = setup(section, points.clone(), areas.clone());
        st.interfaces = "support_stiffness_per_area = 1.0e9\ntrack_soil_exchange = \"displacement\"\n".into();
        Continuum::new(&st).unwrap()
    };
    let (mut double, mut single) = (make(a), make(b));
    let factor = single.newmark_mut().unwrap().effective_factor();
    let entries = factor.dropped_panel_entries().unwrap_or(factor.factor_nonzeros());
    let ne = double.mesh.elements.len();
    let (mut out_d, mut out_s) = (vec![0.0; 2 * np + ne], vec![0.0; 2 * np + ne]);
    let (mut statics, mut u_err, mut u_scale, mut s_err, mut s_scale): ((f64, f64), f64, f64, f64, f64) = ((0.0, 0.0), 0.0, 0.0, 0.0, 0.0);
    let first = if static_start { 0 } else { 1 };
    for step in first..=steps {
        let t = step as f64 * 1e-3;
        // A load passing along the points at 83 m/s, with a 60 Hz ripple.
        let input: Vec<f64> = (0..2 * np)
            .map(|i| {
                let x = points[i % np][0];
                let w = 1e-4 * (-(x - 83.0 * t * 0.1).powi(2)).exp() * (1.0 + 0.2 * (2.0 * std::f64::consts::PI * 60.0 * t).sin());
                if i < np { w } else { 0.0 }
            })
            .collect();
        let dt = if step == 0 { 0.0 } else { 1e-3 };
        double.trial(t, dt, &input, &mut out_d).unwrap();
        single.trial(t, dt, &input, &mut out_s).unwrap();
        for s in [&mut double, &mut single] {
            s.accept().unwrap();
            s.commit().unwrap();
        }
        let (a, b) = (double.current_state().unwrap().clone(), single.current_state().unwrap().clone());
        u_err = u_err.max(a.u.iter().zip(&b.u).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max));
        u_scale = u_scale.max(a.u.iter().map(|x| x.abs()).fold(0.0, f64::max));
        let (sd, ss) = (double.accepted_stress().unwrap().to_vec(), single.accepted_stress().unwrap().to_vec());
        s_err = s_err.max(sd.iter().zip(&ss).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max));
        s_scale = s_scale.max(sd.iter().fold(0.0, |m: f64, x| m.max(x.abs())));
        if step == 0 {
            statics = (u_err / u_scale, s_err / s_scale);
        }
    }
    println!("{} against {} ({length} m): displacement {:.2e} of {:.2e}, deviator stress {:.2e} of {:.2e} Pa", label(b), label(a), u_err, u_scale, s_err, s_scale);
    Gap { statics, steps: (u_err / u_scale, s_err / s_scale), step_factor_entries: entries }
}

/// Factors held in f32 (`factor_precision = "single"`, what the paper-size mesh needs)
/// against f64 factors, on a mesh of 100,000 DOFs (the default's section, 0.4 m along the
/// track, 80 m): with f64 steps (every solve refined against the f64 matrix), the static
/// start and 50 steps equal the f64 factors' within 1e-7 of the displacement and of the
/// deviator stress (measured: about 1e-12); with the default single-precision steps on the
/// f32 factor's dropped panels, within the f32 rounding the default's f64 factor has too.
#[test]
fn single_factors_equal_double_factors() {
    let geometry = "ordering = \"along-track\"\n[geometry]\nx_min = 0.0\nx_max = 80.0\nelement_x = 0.4\nwedge_start = 3.0\nwedge_end = 23.0\n";
    let g: crate::continuum::mesh::Geometry = toml::from_str(&geometry[geometry.find("[geometry]").unwrap() + 11..]).unwrap();
    let dofs = 3.0 * g.counts().nodes;
    assert!((95_000.0..130_000.0).contains(&dofs), "a mesh of about 100,000 DOFs: {dofs}");
    let double = format!("factor_precision = \"double\"\nstep_precision = \"double\"\n{geometry}");
    let refined = response_gap(&double, &format!("factor_precision = \"single\"\nstep_precision = \"double\"\n{geometry}"), 80.0, true, 50);
    println!("{dofs} DOFs, f32 factors refined: static start {:.1e} / {:.1e}, 50 steps {:.1e} / {:.1e} (displacement / deviator stress)", refined.statics.0, refined.statics.1, refined.steps.0, refined.steps.1);
    assert!(refined.statics.0 <= 1e-7 && refined.statics.1 <= 1e-7, "static start: {:?}", refined.statics);
    assert!(refined.steps.0 <= 1e-7 && refined.steps.1 <= 1e-7, "50 steps: {:?}", refined.steps);
    let fast = response_gap(&double, &format!("factor_precision = \"single\"\n{geometry}"), 80.0, true, 50);
    println!("f32 factors, single-precision steps on the dropped panels: static start {:.1e} / {:.1e}, 50 steps {:.1e} / {:.1e}", fast.statics.0, fast.statics.1, fast.steps.0, fast.steps.1);
    assert!(fast.statics.0 <= 1e-7 && fast.statics.1 <= 1e-7, "the static start is refined: {:?}", fast.statics);
    assert!(fast.steps.0 <= 1e-5 && fast.steps.1 <= 1e-5, "single-precision steps: {:?}", fast.steps);
}

/// One window as the orchestrator drives the soil: three trials at step `step`'s time (1 ms
/// steps, the static start at step 0) on `input_at(t, iteration)`, then the commit. Keeps the
/// largest interface displacement and velocity of soil 0 (`scale`) and how far each soil's are
/// from soil 0's (`worst[k]`).
fn drive_window(soils: &mut [Continuum], outs: &mut [Vec<f64>], np: usize, step: usize, input_at: &dyn Fn(f64, usize) -> Vec<f64>, worst: &mut [[f64; 2]], scale: &mut [f64; 2]) {
    let (t, dt) = (step as f64 * 1e-3, if step == 0 { 0.0 } else { 1e-3 });
    for iteration in 0..3 {
        let input = input_at(t, iteration);
        for (soil, out) in soils.iter_mut().zip(outs.iter_mut()) {
            soil.trial(t, dt, &input, out).unwrap();
        }
        // Displacement and velocity, each against its own scale.
        for (q, range) in [(0..np), (np..2 * np)].into_iter().enumerate() {
            for i in range {
                scale[q] = scale[q].max(outs[0][i].abs());
                for k in 1..soils.len() {
                    worst[k][q] = worst[k][q].max((outs[0][i] - outs[k][i]).abs());
                }
            }
        }
    }
    for soil in soils.iter_mut() {
        soil.commit().unwrap();
    }
}

/// Speculative steps (the default) give the direct step's results: a static start, then
/// windows of three trials each committed without an explicit accept (as the orchestrator
/// drives the soil), a checkpoint, two steps, a restore and the two steps again. The
/// interface outputs, states, stresses and records agree with the uncondensed soil to the
/// f32 rounding of `Z_E` applied to the correction `Z Δg`. The forces here jump by their own
/// size from step to step, so the prediction is poor and the correction as large as the
/// state: 7e-8 of the state, 2e-7 of the stress (measured; 7e-9 with forces ten times
/// smoother). In a passage the forces change by a few per cent per soil step.
#[test]
fn speculative_steps_equal_the_direct_step() {
    let points = vec![[3.0, -1.2, 0.0], [-1.0, 0.0, 0.0], [3.3, 0.0, 0.0], [4.1, 1.2, 0.0], [5.0, 0.4, 0.0], [9.0, 0.0, 0.0]];
    let areas = vec![0.5, 0.3, 0.6, 0.7, 0.4, 0.3];
    let np = points.len();
    let make = |condensed: bool, speculative: bool| {
        let section = format!("interface_condensation = {condensed}\nspeculative_steps = {speculative}\nstep_precision = \"double\"\nmonitors = [4.0]\n[geometry]\nx_min = 0.0\nx_max = 8.0\nelement_x = 1.0\n");
        let mut st = setup(&section, points.clone(), areas.clone());
        st.interfaces = "support_stiffness_per_area = 4.5e9\nsupport_damping_per_area = 2.0e6\ntrack_soil_exchange = \"displacement\"\n".into();
        Continuum::new(&st).unwrap()
    };
    let mut soils = [make(false, false), make(true, true)];
    assert!(soils[1].speculative_steps && !soils[0].speculative_steps);
    let ne = soils[0].mesh.elements.len();
    let mut outs = vec![vec![0.0; 2 * np + ne]; 2];
    let input_at = |t: f64, iteration: usize| -> Vec<f64> {
        (0..2 * np)
            .map(|i| 1e-4 * (1.0 + ((i as f64 + 1.0) * 0.7 * t * 1e3 + iteration as f64 * 0.3).sin()) * if i >= np { 5.0 } else { 1.0 })
            .collect()
    };
    let (mut worst, mut scale) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
    let (mut state_worst, mut stress_worst): (f64, f64) = (0.0, 0.0);
    let mut window = |soils: &mut [Continuum; 2], step: usize| {
        drive_window(soils, &mut outs, np, step, &input_at, &mut worst, &mut scale);
        let [a, b] = soils;
        let (sa, sb) = (a.current_state().unwrap().clone(), b.current_state().unwrap().clone());
        let u_scale = sa.u.iter().map(|x| x.abs()).fold(0.0, f64::max);
        state_worst = state_worst.max(sa.u.iter().zip(&sb.u).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / u_scale);
        let (ta, tb) = (a.accepted_stress().unwrap().to_vec(), b.accepted_stress().unwrap().to_vec());
        let t_scale = ta.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
        stress_worst = stress_worst.max(ta.iter().zip(&tb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / t_scale);
    };
    for step in 0..=4 {
        window(&mut soils, step);
    }
    let saved: Vec<Vec<u8>> = soils.iter_mut().map(|s| s.checkpoint().unwrap()).collect();
    for step in 5..=6 {
        window(&mut soils, step);
    }
    for (soil, bytes) in soils.iter_mut().zip(&saved) {
        soil.restore(bytes).unwrap();
    }
    for step in 5..=8 {
        window(&mut soils, step);
    }
    let records: Vec<_> = soils.iter_mut().map(|s| s.records()).collect();
    assert_eq!(records[0].time, records[1].time);
    assert_eq!(records[0].time.len(), 9, "the static start and steps 1-8: {:?}", records[0].time);
    let mut record_worst: f64 = 0.0;
    for (a, b) in records[0].series.iter().zip(&records[1].series) {
        let s = a.values.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
        record_worst = record_worst.max(a.values.iter().zip(&b.values).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / s);
    }
    let (du, dv) = (worst[1][0] / scale[0], worst[1][1] / scale[1]);
    println!("speculative vs direct soil (relative): interface displacement {du:.2e}, velocity {dv:.2e}; state {state_worst:.2e}, stress {stress_worst:.2e}, records {record_worst:.2e}");
    assert!(du <= 5e-7 && dv <= 5e-7, "interface outputs differ by {du:e} (displacement), {dv:e} (velocity)");
    assert!(state_worst <= 5e-7 && stress_worst <= 5e-7 && record_worst <= 5e-7, "state {state_worst:e}, stress {stress_worst:e}, records {record_worst:e}");
}

/// `Z_E` without its negligible rows (`interface_drop_tolerance`) steps as the whole `Z_E`
/// does: a 24 m soil under three lines of support points, speculative steps driven as the
/// orchestrator drives them (three trials a window, then the commit) by support forces that
/// move along the track. At the default 1e-8 (16% of `Z_E` kept on this short mesh) the
/// interface displacement, the state and the stresses stay within 1e-7 of the whole `Z_E`'s
/// (relative to their largest; measured 6e-9 to 1.2e-8), the interface velocity within 5e-7
/// (1.7e-7); at 1e-5 (6.5% kept) they move by 3e-6 to 3e-4: the error follows the tolerance.
#[test]
fn dropped_interface_rows_keep_the_steps() {
    let points: Vec<[f64; 3]> = (0..36).flat_map(|i| [-1.2, 0.0, 1.2].map(|y| [0.6 + 0.63 * i as f64, y, 0.0])).collect();
    let np = points.len();
    let make = |tolerance: f64| {
        let section = format!("interface_drop_tolerance = {tolerance:e}\nstep_precision = \"double\"\n[geometry]\nx_min = 0.0\nx_max = 24.0\nelement_x = 1.0\nwedge_start = 3.0\nwedge_end = 12.0\n");
        let mut st = setup(&section, points.clone(), vec![0.63 * 1.2; np]);
        st.interfaces = "support_stiffness_per_area = 1.0e9\ntrack_soil_exchange = \"displacement\"\n".into();
        Continuum::new(&st).unwrap()
    };
    let mut soils = [make(0.0), make(1e-8), make(1e-5)];
    let kept: Vec<f64> = soils.iter().map(|s| s.interface_kept().unwrap()).collect();
    assert_eq!(kept[0], 1.0);
    assert!(kept[1] < 0.6 && kept[2] < kept[1], "the columns decay away from their nodes: kept {kept:?}");
    let ne = soils[0].mesh.elements.len();
    let mut outs = vec![vec![0.0; 2 * np + ne]; 3];
    // A wheel-like load moving at 80 m/s, the displacement the track hands the soil.
    let input_at = |t: f64, iteration: usize| -> Vec<f64> {
        let w = |x: f64| 1e-4 * (-((x - 2.0 - 80.0 * t) / 1.5).powi(2)).exp() * (1.0 + 0.01 * iteration as f64);
        let u: Vec<f64> = points.iter().map(|p| w(p[0])).collect();
        u.iter().copied().chain(u.iter().map(|x| 10.0 * x)).collect()
    };
    // Interface displacement and velocity; state and stress.
    let (mut worst, mut scale) = ([[0.0f64; 2]; 3], [0.0f64; 2]);
    let (mut inner, mut inner_scale) = ([[0.0f64; 2]; 3], [0.0f64; 2]);
    for step in 0..=20 {
        drive_window(&mut soils, &mut outs, np, step, &input_at, &mut worst, &mut scale);
        let u: Vec<Vec<f64>> = soils.iter_mut().map(|s| s.current_state().unwrap().u.clone()).collect();
        let stress: Vec<Vec<f64>> = soils.iter_mut().map(|s| s.accepted_stress().unwrap().to_vec()).collect();
        inner_scale[0] = inner_scale[0].max(u[0].iter().fold(0.0, |m, x| m.max(x.abs())));
        inner_scale[1] = inner_scale[1].max(stress[0].iter().fold(0.0, |m, x| m.max(x.abs())));
        for k in 1..3 {
            inner[k][0] = inner[k][0].max(u[0].iter().zip(&u[k]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
            inner[k][1] = inner[k][1].max(stress[0].iter().zip(&stress[k]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
        }
    }
    let relative: Vec<[f64; 4]> = (0..3).map(|k| [worst[k][0] / scale[0], worst[k][1] / scale[1], inner[k][0] / inner_scale[0], inner[k][1] / inner_scale[1]]).collect();
    println!("Z_E kept {kept:?}; against the whole Z_E (interface displacement, velocity, state, stress): 1e-8 {:?}, 1e-5 {:?}", relative[1], relative[2]);
    // The velocity is the Newmark update of the displacement: its error is the displacement's
    // relative to the step's change (the speculative steps' test allows 5e-7 for the same).
    assert!(relative[1][0] <= 1e-7 && relative[1][1] <= 5e-7 && relative[1][2] <= 1e-7 && relative[1][3] <= 1e-7, "1e-8: {:?}", relative[1]);
    assert!(relative[2].iter().zip(&relative[1]).all(|(a, b)| a >= b), "the error grows with the tolerance: {relative:?}");
}

/// The base system's areas: the track's areas with voids in contact when it gives them,
/// else the nearest supported area on the void's line.
#[test]
fn base_areas_put_the_voids_in_contact() {
    let points = vec![[0.0, -0.5, 0.0], [0.6, -0.5, 0.0], [1.2, -0.5, 0.0], [0.0, 0.5, 0.0], [0.6, 0.5, 0.0]];
    let mut port = PortSpec { name: TRACK_INTERFACE_DISPLACEMENT.into(), len: 5, points, areas: vec![0.1, 0.0, 0.3, 0.4, 0.0], cells: None, support_areas: vec![] };
    assert_eq!(base_areas(&port), vec![0.1, 0.1, 0.3, 0.4, 0.4], "nearest supported point on the line");
    port.support_areas = vec![0.1, 0.2, 0.3, 0.4, 0.5];
    assert_eq!(base_areas(&port), port.support_areas, "the track's support areas");
}

/// A soil set up from the kept setup of an earlier run gives that run's results to the
/// bit. A void (a support point of area 0) reads the same kept setup, and its soil, with
/// the void's spring removed by the low-rank correction, equals a soil set up directly
/// without that point (static start and steps; kept setup or fresh, f64 steps).
#[test]
fn kept_setup_gives_the_same_soil() {
    let dir = std::env::temp_dir().join(format!("tttz-soil-setup-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // Two lines of support points along the track, as the track's baseplate has.
    let points: Vec<[f64; 3]> = (0..6).flat_map(|i| [-0.6, 0.6].map(|y| [2.5 + 0.63 * i as f64, y, 0.0])).collect();
    let np = points.len();
    let make_in = |points: Vec<[f64; 3]>, areas: Vec<f64>, cache: bool, factors: &str| {
        let cache = if cache { format!("setup_cache = {:?}\n", dir.display().to_string()) } else { String::new() };
        let section = format!("{cache}step_precision = \"double\"\nfactor_precision = \"{factors}\"\n[geometry]\nx_min = 0.0\nx_max = 8.0\nelement_x = 1.0\n");
        Continuum::new(&setup(&section, points, areas)).unwrap()
    };
    let make = |points: Vec<[f64; 3]>, areas: Vec<f64>, cache: bool| make_in(points, areas, cache, "double");
    let files = || std::fs::read_dir(&dir).map(|d| d.flatten().map(|e| e.file_name().into_string().unwrap()).collect::<Vec<_>>()).unwrap_or_default();
    // Interface displacements at the points `keep` (port order), and the stresses and the
    // soil's displacements, over a static start and three steps.
    let run = |soil: &mut Continuum, keep: &[usize]| -> (Vec<f64>, Vec<f64>) {
        let (n, ne) = (keep.len(), soil.mesh.elements.len());
        let (mut interface, mut rest) = (Vec::new(), Vec::new());
        for step in 0..4 {
            let mut input = vec![0.0; 2 * n];
            for (j, &i) in keep.iter().enumerate() {
                input[j] = 1e-3 * (1.0 + 0.1 * (step * np + i) as f64);
            }
            let mut out = vec![0.0; 2 * n + ne];
            soil.trial(step as f64 * 1e-3, if step == 0 { 0.0 } else { 1e-3 }, &input, &mut out).unwrap();
            soil.commit().unwrap();
            interface.push(out[..n].to_vec());
            rest.extend(&out[2 * n..]);
        }
        rest.extend(&soil.current_state().unwrap().u);
        (interface.concat(), rest)
    };
    let every: Vec<usize> = (0..np).collect();
    let first = run(&mut make(points.clone(), vec![0.3; np], true), &every);
    let kept = files();
    assert_eq!(kept.len(), 1, "one kept setup: {kept:?}");
    let second = run(&mut make(points.clone(), vec![0.3; np], true), &every);
    assert!(first == second, "the soil from the kept setup differs");
    assert_eq!(files(), kept, "the same setup is read, not written again");
    // Point 5 is a void: against the soil without that point.
    let void = 5;
    let others: Vec<usize> = (0..np).filter(|&i| i != void).collect();
    let mut areas = vec![0.3; np];
    areas[void] = 0.0;
    let without: Vec<[f64; 3]> = others.iter().map(|&i| points[i]).collect();
    let (direct_interface, direct_rest) = run(&mut make(without, vec![0.3; np - 1], false), &others);
    let close = |a: &[f64], b: &[f64], what: &str| {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(a.len() == b.len() && err <= 1e-6 * scale, "{what}: {err:e} of {scale:e}");
        err / scale
    };
    let supported = |interface: &[f64]| -> Vec<f64> { interface.chunks(np).flat_map(|step| others.iter().map(|&i| step[i])).collect() };
    for cached in [true, false] {
        let (interface, rest) = run(&mut make(points.clone(), areas.clone(), cached), &every);
        let e1 = close(&supported(&interface), &direct_interface, "interface displacements");
        let e2 = close(&rest, &direct_rest, "stresses and displacements");
        println!("void removed (kept setup {cached}): interface {e1:.1e}, stresses and displacements {e2:.1e} of the direct soil's");
    }
    // The void matters: the soil with it supported differs by far more.
    let scale = direct_rest.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let supported_err = first.1.iter().zip(&direct_rest).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(supported_err > 1e-2 * scale, "the void changes the soil: {supported_err:e} of {scale:e}");
    assert_eq!(files(), kept, "a void reads the same kept setup");
    // f32 factors keep their step factor (the static one is made anew in each run): the soil
    // from the kept setup gives the first run's results to the bit, and those of the f64
    // factors to the refinement's tolerance.
    let _ = std::fs::remove_dir_all(&dir);
    let single = run(&mut make_in(points.clone(), vec![0.3; np], true, "single"), &every);
    assert_eq!(files().len(), 1, "the f32 setup is kept");
    let again = run(&mut make_in(points.clone(), vec![0.3; np], true, "single"), &every);
    assert!(single == again, "the soil from the kept f32 setup differs");
    close(&single.1, &first.1, "f32 factors against f64 factors");
    let e = single.1.iter().zip(&first.1).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / first.1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(e < 1e-9, "f32 factors, refined: {e:e} of the f64 factors' results");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The interface response alone (`interface_condensation = "response"`, no `Z_E`), with a
/// void (removed by the Woodbury identity within the interface) and from a kept setup, equals
/// the soil set up directly without that point and solved pass by pass, with support damping:
/// static start and steps, interface, stresses and displacements. Thirty points on a few nodes take the
/// nodes' basis, twelve on two lines the points'.
#[test]
fn interface_response_alone_equals_the_direct_soil_with_voids() {
    let dir = std::env::temp_dir().join(format!("tttz-soil-response-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let lines = |per_line: usize, ys: &[f64], dx: f64| -> Vec<[f64; 3]> { (0..per_line).flat_map(|i| ys.iter().map(move |&y| [2.5 + dx * i as f64, y, 0.0])).collect() };
    for points in [lines(6, &[-0.6, 0.6], 0.63), lines(10, &[-0.5, 0.0, 0.5], 0.3)] {
        let np = points.len();
        let make = |points: Vec<[f64; 3]>, areas: Vec<f64>, mode: &str, cache: bool| {
            let cache = if cache { format!("setup_cache = {:?}\n", dir.display().to_string()) } else { String::new() };
            let section = format!("{cache}interface_condensation = {mode}\nstep_precision = \"double\"\n[geometry]\nx_min = 0.0\nx_max = 8.0\nelement_x = 1.0\n");
            // Support damping too: a removed spring takes k + c1 c from the step matrix.
            let mut st = setup(&section, points, areas);
            st.interfaces = "support_stiffness_per_area = 4.5e9\nsupport_damping_per_area = 2.0e6\ntrack_soil_exchange = \"displacement\"\n".into();
            Continuum::new(&st).unwrap()
        };
        // Three passes per step, as a coupling iteration makes, then the accepted one.
        let run = |soil: &mut Continuum, keep: &[usize]| -> (Vec<f64>, Vec<f64>) {
            let (n, ne) = (keep.len(), soil.mesh.elements.len());
            let (mut interface, mut rest) = (Vec::new(), Vec::new());
            for step in 0..5 {
                let mut out = vec![0.0; 2 * n + ne];
                for pass in 0..3 {
                    let mut input = vec![0.0; 2 * n];
                    for (j, &i) in keep.iter().enumerate() {
                        input[j] = 1e-3 * (1.0 + 0.1 * (step * np + i) as f64 + 0.01 * pass as f64);
                        input[n + j] = 1e-2 * ((step + i) as f64).sin();
                    }
                    soil.trial(step as f64 * 1e-3, if step == 0 { 0.0 } else { 1e-3 }, &input, &mut out).unwrap();
                    interface.extend(&out[..2 * n]);
                }
                soil.commit().unwrap();
                rest.extend(soil.accepted_stress().unwrap());
            }
            rest.extend(&soil.current_state().unwrap().u);
            (interface, rest)
        };
        let close = |a: &[f64], b: &[f64], what: &str| {
            let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(a.len() == b.len() && err <= 1e-9 * scale, "{what}: {err:e} of {scale:e}");
            err / scale
        };
        let every: Vec<usize> = (0..np).collect();
        let direct = run(&mut make(points.clone(), vec![0.3; np], "false", false), &every);
        let response = run(&mut make(points.clone(), vec![0.3; np], "\"response\"", true), &every);
        close(&response.0, &direct.0, "interface");
        close(&response.1, &direct.1, "stresses and displacements");
        let void = 5;
        let others: Vec<usize> = (0..np).filter(|&i| i != void).collect();
        let mut areas = vec![0.3; np];
        areas[void] = 0.0;
        let without: Vec<[f64; 3]> = others.iter().map(|&i| points[i]).collect();
        let (direct_interface, direct_rest) = run(&mut make(without, vec![0.3; np - 1], "false", false), &others);
        let supported = |interface: &[f64]| -> Vec<f64> { interface.chunks(2 * np).flat_map(|pass| others.iter().map(|&i| pass[i]).chain(others.iter().map(|&i| pass[np + i])).collect::<Vec<_>>()).collect() };
        for cached in [true, false] {
            let (interface, rest) = run(&mut make(points.clone(), areas.clone(), "\"response\"", cached), &every);
            let e1 = close(&supported(&interface), &direct_interface, "interface with a void");
            let e2 = close(&rest, &direct_rest, "stresses and displacements with a void");
            println!("{np} points, interface response alone, void removed (kept setup {cached}): interface {e1:.1e}, stresses and displacements {e2:.1e} of the direct soil's");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
