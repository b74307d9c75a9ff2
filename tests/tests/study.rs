//! Issue 4: the jump-step study (settlement node, Li-Selig, adaptive jump steps, settlement to
//! irregularity) through the whole process graph, on the built-in `quick` study.

use std::path::Path;
use std::time::Duration;

use tttz_tests::*;

const QUICK: &str = include_str!("../../orchestrator/scenarios/quick.toml");

fn records(out: &Path) -> Vec<serde_json::Value> {
    read_summary(out)["jump_steps"].as_array().expect("jump_steps").clone()
}

fn num(r: &serde_json::Value, key: &str) -> f64 {
    r[key].as_f64().unwrap_or_else(|| panic!("{key} missing in {r}"))
}

/// Each named scenario text run as a study to completion, one after the other, in the scratch
/// folder: their output folders.
fn run_studies(scratch: &Scratch, studies: &[(&str, &str)]) -> Vec<std::path::PathBuf> {
    studies
        .iter()
        .map(|(name, text)| {
            let out = scratch.dir.join(name);
            let f = start(&scratch.write(&format!("{name}.toml"), text), &out, &[]).finish(Duration::from_secs(1200));
            assert_eq!(f.code, Some(0), "{name}: {}\n{}", f.stdout, f.stderr);
            assert_all_clean(&f);
            out
        })
        .collect()
}

#[test]
fn issue4_quick_study_settles_fast_then_slower_within_the_threshold() {
    let scratch = Scratch::new("issue4-quick");
    let out = scratch.dir.join("out");
    let f = start_with(&["run".as_ref(), "quick".as_ref(), "--out".as_ref(), out.as_os_str()], &[]).finish(Duration::from_secs(900));
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    assert_all_clean(&f);
    println!("{}", f.stdout);
    let summary = read_summary(&out);
    assert_eq!(summary["status"], "completed");
    let steps = records(&out);
    let threshold_mm = 0.2;
    let (cap, total) = (40_000u64, 100_000u64);
    println!("step  dN      N_p     max S mm  A mm    B mm    bending per mille  TQI L/R mm");
    let mut n_p = 0;
    let mut last_dn = 0;
    let mut rates = Vec::new();
    let mut last_s = 0.0;
    for (i, r) in steps.iter().enumerate() {
        let dn = r["cycles"].as_u64().unwrap();
        n_p += dn;
        println!(
            "{:>3} {:>7} {:>7}  {:.4}  {:.4}  {:.4}  {:.4}  {:.3}/{:.3}",
            i + 1,
            dn,
            r["total_cycles"],
            num(r, "max_settlement_mm"),
            num(r, "settlement_a_mm"),
            num(r, "settlement_b_mm"),
            num(r, "bending_angle_permille"),
            num(r, "tqi_left_mm"),
            num(r, "tqi_right_mm")
        );
        assert_eq!(r["total_cycles"].as_u64().unwrap(), n_p, "N_p is the sum of the jump steps");
        // No jump step's increment exceeds the threshold, unless a single cycle already does.
        assert!(num(r, "max_increment_mm") <= threshold_mm * (1.0 + 1e-9) || (dn == 1 && r["threshold_exceeded"] == true), "step {}: {r}", i + 1);
        // Adaptive: the steps grow until the cap (the last one takes what is left).
        assert!(dn <= cap);
        if i + 1 < steps.len() {
            assert!(dn >= last_dn, "step {}: dN {dn} after {last_dn}", i + 1);
        }
        last_dn = dn;
        let s = num(r, "max_settlement_mm");
        rates.push((s - last_s) / dn as f64);
        last_s = s;
        // The track stays within the design limit on bending, and every record is physical.
        assert!(num(r, "bending_angle_permille") < 1.0);
        assert!(num(r, "settlement_a_mm") > 0.0 && num(r, "settlement_b_mm") > 0.0);
        for side in ["layer_shares_a", "layer_shares_b"] {
            let sum: f64 = r[side].as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum();
            assert!((sum - 1.0).abs() < 1e-9, "{side} sum to {sum}");
        }
        assert!(num(r, "max_wheel_rail_force_kn") > 70.0 && num(r, "max_wheel_rail_force_kn") < 200.0);
        let acc = r["car_body_max_acc_g"].as_array().unwrap();
        assert_eq!(acc.len(), 1, "one car in the quick study");
        assert!(acc[0].as_f64().unwrap() > 0.0 && acc[0].as_f64().unwrap() < 0.1);
        assert!(r["sperling_vertical"][0].as_f64().unwrap() > 0.5);
    }
    assert_eq!(n_p, total);
    assert_eq!(steps[0]["cycles"], 1, "the first jump step is a single cycle: the early settlement is fastest");
    // The steps grow until they reach the cap or the end of the study (the quick study on the
    // plate track ends first: 30,534 cycles in step 10, the 33,868 left in step 11).
    let reaches_cap = steps.iter().any(|r| r["cycles"].as_u64() == Some(cap));
    let before_last = steps[steps.len() - 2]["cycles"].as_u64().unwrap();
    assert!(reaches_cap || 2 * before_last > cap, "the steps grow to the cap or near it before the study ends: {before_last} cycles before the last step");
    // Grows fast, then slows: the settlement per cycle falls from step to step.
    assert!(rates.windows(2).all(|w| w[1] < w[0]), "settlement per cycle by step: {rates:?}");
    // The transition subgrade (A, over the gravel wedge) ends up settling more than the normal
    // subgrade (B), as in the paper (here about 2.26 against 1.38 mm).
    let last = steps.last().unwrap();
    assert!(num(last, "settlement_a_mm") > 1.05 * num(last, "settlement_b_mm"), "A settles more than B: {last}");
    // Files of every jump step.
    for k in 1..=steps.len() {
        for file in [format!("settlement/step-{k:03}.csv"), format!("settlement/step-{k:03}-columns.csv"), format!("irregularity/step-{k:03}.csv"), format!("passages/step-{k:03}/summary.json")] {
            assert!(out.join(&file).is_file(), "{file} missing");
        }
        // Issue 19: a study's passages keep `run.records = "summary"`: the windows, not the
        // heavy interface and node records.
        let passage = out.join(format!("passages/step-{k:03}"));
        assert!(passage.join("windows.csv").is_file(), "step {k}: windows.csv missing");
        assert!(!passage.join("interface.parquet").exists() && !passage.join("records").exists(), "step {k}: heavy records written");
    }
    // Issue 19: the probed track-soil Jacobian (quick's `jacobian = "probed"`) is probed in
    // the first passage and kept; passage k runs on the voids jump step k - 1 left open, and
    // probes nothing while there are none, then only the entries near the voids that changed.
    let mut patched = 0;
    for k in 1..=steps.len() {
        let ts = &read_summary(&out.join(format!("passages/step-{k:03}")))["track_soil"];
        let (entries, probed) = (ts["jacobian_entries"].as_u64().unwrap(), ts["jacobian_probed_entries"].as_u64().unwrap());
        let voids = if k == 1 { 0 } else { steps[k - 2]["open_voids"].as_u64().unwrap() };
        println!("passage {k}: {voids} voids, {probed} of {entries} Jacobian entries probed, {:.3} track-soil passes per soil step", ts["mean_iterations"]);
        assert!(entries > 0, "passage {k}: the model is used");
        if k == 1 {
            assert_eq!(probed, entries, "the first passage probes every entry");
        } else if steps[..k - 1].iter().all(|r| r["open_voids"] == 0) {
            assert_eq!(probed, 0, "passage {k}: no voids yet, the kept model");
        } else {
            assert!(probed < entries / 2, "passage {k}: only the entries near the changed voids");
            patched += usize::from(probed > 0);
        }
    }
    assert!(patched > 0, "some passage probed the model again near its new voids");
    // Issue 19: each jump step's wall time by phase adds up to its passage's wall time.
    for r in &steps {
        let phases = r["phase_seconds"].as_object().expect("phase_seconds");
        let sum: f64 = ["setup", "static_start", "windows", "settle_and_rest", "records"].iter().map(|k| phases[*k].as_f64().unwrap()).sum();
        assert!(sum > 0.0 && sum <= num(r, "wall_seconds") * 1.001, "phases {phases:?} against {} s", r["wall_seconds"]);
    }
    // Issue 14: each node's memory as its `Check` estimated it and as it measured it; the soil
    // (the node the size guard is for) within 25% in the passage that sets it up.
    let nodes = read_summary(&out.join("passages/step-001"))["nodes"].as_array().unwrap().clone();
    for n in &nodes {
        let (estimated, peak) = (num(n, "estimated_memory_bytes"), num(n, "peak_memory_bytes"));
        println!("{}: memory estimated {:.1} MB, peak {:.1} MB", n["role"], estimated / 1e6, peak / 1e6);
        assert!(estimated > 0.0 && peak > 0.0, "{n}");
        if n["role"] == "soil" {
            assert!((estimated / peak - 1.0).abs() < 0.25, "soil memory estimated {estimated} against {peak} measured");
        }
    }
    let profile = std::fs::read_to_string(out.join(format!("settlement/step-{:03}.csv", steps.len()))).unwrap();
    assert!(profile.starts_with("x_m,settlement_m,surface_m"), "{}", profile.lines().next().unwrap());
    check_report(&out, steps.len());
}

/// Issue 5: the report a study writes at its end. Every plot is a PNG of its size, every VTK
/// file has the soil mesh's points and cells, the page shows every plot, and summary.json lists
/// the localisation of every jump step and band.
fn check_report(out: &Path, steps: usize) {
    let pngs = [
        "settlement_profiles", "settlement_a_b", "layer_shares_a", "layer_shares_b", "bending_angle", "tqi",
        "car_body_acceleration", "sperling", "wheel_rail_force", "soil_acceleration",
        "energy_0-2m", "energy_2-30m", "scalogram_0-2m", "scalogram_2-30m",
    ];
    let html = std::fs::read_to_string(out.join("report/index.html")).expect("index.html");
    for name in pngs {
        let bytes = std::fs::read(out.join(format!("report/{name}.png"))).unwrap_or_else(|e| panic!("{name}.png: {e}"));
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}.png is not a PNG");
        assert_eq!(&bytes[12..16], b"IHDR");
        let (w, h) = (u32::from_be_bytes(bytes[16..20].try_into().unwrap()), u32::from_be_bytes(bytes[20..24].try_into().unwrap()));
        assert_eq!((w, h), (1000, 600), "{name}.png is {w} x {h}");
        assert!(html.contains(&format!("{name}.png")), "index.html does not show {name}.png");
    }
    // The soil mesh: nodes = DOFs / 3, cells = elements of the settlement files.
    let passage = read_summary(&out.join("passages/step-001"));
    let soil_dofs = passage["nodes"].as_array().unwrap().iter().find(|n| n["role"] == "soil").unwrap()["dofs"].as_u64().unwrap();
    let pvd = std::fs::read_to_string(out.join("vtk/settlement.pvd")).expect("settlement.pvd");
    for k in 1..=steps {
        let elements = std::fs::read_to_string(out.join(format!("settlement/step-{k:03}-elements.csv"))).unwrap().lines().count() - 1;
        let vtu = std::fs::read_to_string(out.join(format!("vtk/step-{k:03}.vtu"))).unwrap_or_else(|e| panic!("step-{k:03}.vtu: {e}"));
        assert!(vtu.starts_with("<?xml") && vtu.contains("<VTKFile type=\"UnstructuredGrid\""));
        assert!(vtu.contains(&format!("NumberOfPoints=\"{}\"", soil_dofs / 3)), "step {k}: points");
        assert!(vtu.contains(&format!("NumberOfCells=\"{elements}\"")), "step {k}: {elements} cells");
        for field in ["plastic_displacement_m", "plastic_strain", "deviator_stress_cycle_pa", "peak_deviator_stress_pa", "column_settlement_m"] {
            assert!(vtu.contains(&format!("Name=\"{field}\"")), "step {k}: {field}");
        }
        assert!(pvd.contains(&format!("step-{k:03}.vtu")));
        assert!(out.join(format!("localisation/step-{k:03}-band-0-2m.csv")).is_file());
    }
    let loc = read_summary(out)["localisation"].as_array().expect("localisation in summary.json").clone();
    assert_eq!(loc.len(), steps);
    for l in &loc {
        assert_eq!(l["bands"].as_array().unwrap().len(), 2, "{l}");
        for b in l["bands"].as_array().unwrap() {
            assert!(!b["peaks"].as_array().unwrap().is_empty(), "no severe-settlement location in {b}");
        }
    }
    println!("severe settlement after the last jump step: {}", loc.last().unwrap()["bands"]);
}

/// Kill the orchestrator between jump steps, resume, and compare with an uninterrupted study.
#[test]
fn issue4_resumed_study_gives_the_same_results_as_an_uninterrupted_one() {
    let scratch = Scratch::new("issue4-resume");
    // Four jump steps: 1, 42, 458 and the 99 cycles left to 600.
    let text = QUICK.replace("total_cycles = 100000 ", "total_cycles = 600 ");
    assert_ne!(text, QUICK);
    let file = scratch.write("study.toml", &text);
    let whole = scratch.dir.join("whole");
    let f = start(&file, &whole, &[]).finish(Duration::from_secs(900));
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    assert_all_clean(&f);

    let cut = scratch.dir.join("cut");
    let mut running = start(&file, &cut, &[]);
    let state = cut.join("study-state.json");
    let deadline = std::time::Instant::now() + Duration::from_secs(600);
    loop {
        let next = std::fs::read_to_string(&state).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()).and_then(|v| v["next_step"].as_u64());
        if next >= Some(3) {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "the study did not reach its second jump step");
        std::thread::sleep(Duration::from_millis(20));
    }
    running.child.kill().expect("SIGKILL the orchestrator");
    let killed = running.finish(Duration::from_secs(30));
    assert_ne!(killed.code, Some(0));
    // The nodes notice their orchestrator is gone and leave.
    std::thread::sleep(Duration::from_secs(3));
    for pid in &killed.pids {
        assert!(!is_alive(*pid), "node {pid} outlived its orchestrator");
    }
    // Nor any file of its runs, also of a passage whose nodes had not started yet.
    assert_all_clean(&killed);
    // What the checkpoint holds (summary.json is rewritten right after it, and may lag by one).
    let done_before = serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&state).unwrap()).unwrap()["records"].as_array().unwrap().len();
    assert!((2..4).contains(&done_before), "killed after {done_before} jump steps");

    let resumed = start_with(&["resume".as_ref(), cut.as_os_str()], &[]).finish(Duration::from_secs(900));
    assert_eq!(resumed.code, Some(0), "{}", resumed.stderr);
    assert_all_clean(&resumed);
    let (a, b) = (records(&whole), records(&cut));
    assert_eq!(a.len(), b.len(), "same number of jump steps");
    println!("resumed after {done_before} of {} jump steps", a.len());
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.iter().zip(&b) {
        for (key, va) in ra.as_object().unwrap() {
            if key == "wall_seconds" || key == "node_seconds" || key == "phase_seconds" {
                continue;
            }
            let vb = &rb[key];
            match (va.as_f64(), vb.as_f64()) {
                (Some(x), Some(y)) => {
                    let d = (x - y).abs() / x.abs().max(1e-30);
                    worst = worst.max(if x == y { 0.0 } else { d });
                    assert!(x == y || d < 1e-9, "{key}: {x} vs {y}");
                }
                _ => assert_eq!(va, vb, "{key}"),
            }
        }
    }
    println!("largest relative difference between the resumed and the uninterrupted study: {worst:.2e}");
}

/// Issue 19: each passage's static start begins at the last passage's converged one, with
/// the secant pairs its iterations learned (`[study] reuse_static_start`, the default). The
/// quick study's first four jump steps, once so and once with every static start cold: the
/// first passages' static starts are the same, the later ones take fewer track-soil
/// iterations, and every jump step's settlement, bending angle, TQI and cycles agree to the
/// order of the coupling tolerance (1e-7 of the interface state). Only the last passage's
/// static start stays in the study's folder.
#[test]
fn issue19_static_start_from_the_last_passage_reaches_the_same_results() {
    let scratch = Scratch::new("issue19-static-start");
    let warm = QUICK.replace("total_cycles = 100000 ", "total_cycles = 600 ");
    let cold = warm.replace("[study]\n", "[study]\nreuse_static_start = false\n");
    assert_ne!(warm, cold);
    let outs = run_studies(&scratch, &[("warm", warm.as_str()), ("cold", cold.as_str())]);
    let (w, c) = (records(&outs[0]), records(&outs[1]));
    assert_eq!(w.len(), c.len(), "the same jump steps");
    assert!(w.len() >= 3, "{} jump steps", w.len());
    let iterations = |r: &serde_json::Value| r["static_start_iterations"].as_u64().expect("static_start_iterations");
    println!("step  static start iterations warm / cold");
    let mut worst: f64 = 0.0;
    for (k, (rw, rc)) in w.iter().zip(&c).enumerate() {
        println!("{:>3}  {:>3} / {:>3}", k + 1, iterations(rw), iterations(rc));
        if k == 0 {
            assert_eq!(iterations(rw), iterations(rc), "the first passage starts cold in both");
        } else {
            assert!(2 * iterations(rw) <= iterations(rc), "step {}: {} against {} iterations cold", k + 1, iterations(rw), iterations(rc));
        }
        let (nw, nc) = (rw["total_cycles"].as_u64().unwrap(), rc["total_cycles"].as_u64().unwrap());
        assert!(nw.abs_diff(nc) as f64 <= 1e-6 * nc as f64 + 1.0, "step {}: N_p {nw} against {nc}", k + 1);
        for key in ["settlement_a_mm", "settlement_b_mm", "max_settlement_mm", "bending_angle_permille", "tqi_left_mm", "tqi_right_mm", "tqi_settlement_left_mm", "tqi_settlement_right_mm"] {
            let (a, b) = (num(rw, key), num(rc, key));
            let d = (a - b).abs() / b.abs().max(1e-12);
            worst = worst.max(d);
            assert!(d < 1e-5, "step {}: {key} {a} against {b} cold", k + 1);
        }
    }
    println!("largest relative difference, warm against cold: {worst:.2e}");
    let kept: Vec<String> = std::fs::read_dir(outs[0].join("state")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with("static-start")).collect();
    assert_eq!(kept, vec![format!("static-start-{:03}.bin", w.len())], "only the last passage's static start is kept");
    assert!(!outs[1].join("state").read_dir().unwrap().any(|e| e.unwrap().file_name().to_string_lossy().starts_with("static-start")), "cold: none kept");
}

/// Issue 19: predicted passages. The quick study with its jump steps at a cap of 500 cycles
/// from step 5 on, once simulating every passage (`[study] predicted_capped_steps = 0`) and once
/// predicting up to two steps after each simulated capped one (`= 2`): the same cycles at every step,
/// fewer passages, the last step simulated, and S at A and B, the largest settlement, the bending
/// angles and the TQIs within the error the simulated passages estimate for the predicted steps
/// before them (S within 1%). A third study with a tolerance far below those estimates
/// (`prediction_tolerance = 1e-9`) predicts the first group only: the passage that estimates it
/// stops the predictions at once.
#[test]
fn issue19_predicted_capped_passages_stay_within_their_error_estimate() {
    let scratch = Scratch::new("issue19-predicted");
    let capped = QUICK.replace("max_cycles_per_step = 40000 ", "max_cycles_per_step = 500 ").replace("total_cycles = 100000 ", "total_cycles = 3000 ");
    let predicted = capped.replace("[study]\n", "[study]\npredicted_capped_steps = 2\n");
    let strict = capped.replace("[study]\n", "[study]\npredicted_capped_steps = 2\nprediction_tolerance = 1e-9\n");
    let capped = capped.replace("[study]\n", "[study]\npredicted_capped_steps = 0\n");
    assert_ne!(predicted, capped);
    let outs = run_studies(&scratch, &[("every", capped.as_str()), ("predicted", predicted.as_str()), ("strict", strict.as_str())]);
    let (every, pred) = (records(&outs[0]), records(&outs[1]));
    assert_eq!(every.len(), pred.len());
    let flags: Vec<bool> = pred.iter().map(|r| r["predicted"] == true).collect();
    println!("step  N_p   predicted  A every / predicted (estimate) mm  B every / predicted (estimate) mm");
    for (i, (a, b)) in every.iter().zip(&pred).enumerate() {
        assert_eq!(a["total_cycles"], b["total_cycles"], "step {}", i + 1);
        assert!(a["predicted"] != true);
        // The error estimate of a step: the one the next simulated passage gives.
        let estimate = |key: &str| pred[i..].iter().find(|r| r["predicted"] != true).map(|r| num(r, key)).expect("the last step is simulated");
        let (ea, eb) = (estimate("prediction_error_a_mm"), estimate("prediction_error_b_mm"));
        let (da, db) = ((num(a, "settlement_a_mm") - num(b, "settlement_a_mm")).abs(), (num(a, "settlement_b_mm") - num(b, "settlement_b_mm")).abs());
        println!("{:>3} {:>6} {:>5}  {:.5} / {:.5} ({:.1e})  {:.5} / {:.5} ({:.1e})", i + 1, b["total_cycles"], flags[i], num(a, "settlement_a_mm"), num(b, "settlement_a_mm"), ea, num(a, "settlement_b_mm"), num(b, "settlement_b_mm"), eb);
        assert!(da <= ea + 1e-9 && db <= eb + 1e-9, "step {}: S moved by {da:.2e} / {db:.2e} mm, estimated {ea:.2e} / {eb:.2e}", i + 1);
        assert!(da <= 0.01 * num(a, "settlement_a_mm") && db <= 0.01 * num(a, "settlement_b_mm"));
        // The profile's other quantities (TQIs, bending angles, largest settlement) within theirs.
        let later = pred[i..].iter().find(|r| r["predicted"] != true).expect("the last step is simulated");
        let errors = later["prediction_errors"].as_object().expect("a map");
        for key in ["max_settlement_mm", "bending_angle_permille", "bending_angle_secant_permille", "tqi_left_mm", "tqi_right_mm", "tqi_settlement_left_mm", "tqi_settlement_right_mm"] {
            let d = (num(a, key) - num(b, key)).abs();
            let e = errors.get(key).and_then(|v| v.as_f64()).unwrap_or(0.0);
            println!("      {key}: {:.5} / {:.5} (estimate {e:.1e})", num(a, key), num(b, key));
            assert!(d <= e + 1e-9, "step {}: {key} moved by {d:.2e}, estimated {e:.2e}", i + 1);
        }
    }
    // Steps 1-4 run below the cap, 5 at it: 6 and 7 predicted, 8 simulated, 9 predicted, 10 (the last) simulated.
    let expected: Vec<bool> = (1..=every.len()).map(|k| [6, 7, 9].contains(&k)).collect();
    assert_eq!(flags, expected);
    let passages = std::fs::read_dir(outs[1].join("passages")).unwrap().count();
    assert_eq!(passages, every.len() - 3, "a passage folder per simulated step");
    // The strict tolerance: 6 and 7 predicted (nothing estimated yet), 8 estimates them beyond it,
    // so 9 is simulated.
    let strict = records(&outs[2]);
    let flags: Vec<bool> = strict.iter().map(|r| r["predicted"] == true).collect();
    assert_eq!(flags, (1..=every.len()).map(|k| [6, 7].contains(&k)).collect::<Vec<bool>>());
    assert!(num(&strict[7], "prediction_error_a_mm") > 0.0);
    for (a, b) in every.iter().zip(&strict).skip(8) {
        assert_eq!(a["total_cycles"], b["total_cycles"]);
    }
}
