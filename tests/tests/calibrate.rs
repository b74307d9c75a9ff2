//! Issue 20: calibration. Known parameters are recovered from synthetic targets made with the
//! `quick` study (within 2%), by the fast path (Li-Selig replayed over a simulated study's
//! stresses) and by full studies; the fast path's answer moves by less than its estimate when a
//! full study verifies it; bad parameters and targets are refused before anything runs.

use std::path::Path;
use std::time::Duration;

use tttz_tests::*;

const QUICK: &str = include_str!("../../orchestrator/scenarios/quick.toml");

fn orchestrator(args: &[&str], timeout: Duration) -> Finished {
    let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| std::ffi::OsStr::new(*a)).collect();
    start_with(&args, &[]).finish(timeout)
}

/// The quick study shortened to `cycles` load cycles, with `layers` appended to its
/// `[settlement]` (TOML tables such as `[settlement.layers.body]`).
fn quick(cycles: u64, layers: &str) -> String {
    let text = QUICK.replace("total_cycles = 100000 ", &format!("total_cycles = {cycles} "));
    assert_ne!(text, QUICK);
    let at = text.find("\n[study]").expect("quick has [study]");
    format!("{}\n{layers}\n{}", &text[..at], &text[at..])
}

fn last_step(dir: &Path) -> serde_json::Value {
    read_summary(dir)["jump_steps"].as_array().expect("jump steps").last().expect("one jump step").clone()
}

fn calibration(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("calibration.json")).expect("calibration.json")).expect("json")
}

/// Fit `parameters` (`[[parameter]]` tables) of the study `base` by the fast path to the truth's
/// S at A and B; the calibration's `calibration.json`.
fn fast_fit(s: &Scratch, base: &Path, parameters: &str, truth: &serde_json::Value) -> serde_json::Value {
    let file = s.write(
        "calibration.toml",
        &format!(
            "base = \"{}\"\n{parameters}\
             [[target]]\noutput = \"settlement_a_mm\"\nvalue = {}\n\
             [[target]]\noutput = \"settlement_b_mm\"\nvalue = {}\n",
            base.display(),
            truth["settlement_a_mm"],
            truth["settlement_b_mm"]
        ),
    );
    let out = s.dir.join("calibration");
    let f = orchestrator(&["calibrate", file.to_str().unwrap(), "--out", out.to_str().unwrap()], Duration::from_secs(1200));
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    calibration(&out)
}

const TRUTH: &str = "[settlement.layers.subsoil]\nstatic_strength = 60.0e3\n[settlement.layers.body]\nm = 1.40\n";

/// The subsoil's static strength (60 kPa instead of 100) and the body's stress exponent m (1.40
/// instead of 1.16) from S at A and B after 600 cycles: the fast path fits them on the
/// stresses of the base study (the defaults), m weighing the stored cycle amplitudes again; a
/// full study at the fit verifies it.
#[test]
fn issue20_fast_path_recovers_known_parameters_within_its_estimate() {
    let s = Scratch::new("calibrate-fast");
    let truth_dir = s.dir.join("truth");
    let truth_file = s.write("truth.toml", &quick(600, TRUTH));
    let f = run(&truth_file, &truth_dir);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    let truth = last_step(&truth_dir);
    let base = s.write("base.toml", &quick(600, ""));
    let parameters = "[[parameter]]\nkey = \"settlement.layers.subsoil.static_strength\"\nbounds = [30e3, 300e3]\nscale = \"log\"\n\
                      [[parameter]]\nkey = \"settlement.layers.body.m\"\nbounds = [0.8, 2.5]\n";
    let c = fast_fit(&s, &base, parameters, &truth);
    let fit = &c["fits"][0];
    let out = s.dir.join("calibration");
    // The replay at the base study's own parameters is the base study.
    assert!(fit["replay_check"].as_f64().unwrap() < 1e-6, "{fit}");
    for (value, truth) in fit["values"].as_array().unwrap().iter().zip([60e3, 1.40]) {
        let v = value.as_f64().unwrap();
        assert!((v / truth - 1.0).abs() < 0.02, "fitted {v}, truth {truth}");
    }
    for t in fit["targets"].as_array().unwrap() {
        let (moved, estimate) = (t["moved"].as_f64().unwrap(), t["estimate"].as_f64().unwrap());
        assert!(moved.abs() <= estimate, "{}: the verifying study moved {moved:.3e}, more than the estimate {estimate:.3e}", t["name"]);
    }
    let calibrated = std::fs::read_to_string(out.join("calibrated.toml")).unwrap();
    assert!(calibrated.starts_with("# CALIBRATED"), "{calibrated}");
    assert!(out.join("studies/verify-1/summary.json").is_file());
}

/// Graded Li-Selig layers (issue 18: `material_assignment = "gauss-points"`, the settlement
/// node's default `cell_layers = "graded"`): the fast path's replay over the elements' parts
/// reproduces the study, and weighs each part's cycles with its own layer's m: the body's m
/// (1.40 instead of 1.16, in the body's parts of the wedge's cut elements too) from S at A and B.
#[test]
fn issue18_graded_layers_replay_their_study_and_recover_a_known_m() {
    let s = Scratch::new("calibrate-graded");
    let graded = |layers: &str| quick(60, layers).replace("wedge_end = 23.0\n", "wedge_end = 23.0\nmaterial_assignment = \"gauss-points\"\n");
    assert_ne!(graded(""), quick(60, ""));
    let truth_dir = s.dir.join("truth");
    let truth_file = s.write("truth.toml", &graded("[settlement.layers.body]\nm = 1.40\n"));
    let f = run(&truth_file, &truth_dir);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    let truth = last_step(&truth_dir);
    let base = s.write("base.toml", &graded(""));
    let c = fast_fit(&s, &base, "[[parameter]]\nkey = \"settlement.layers.body.m\"\nbounds = [0.8, 2.5]\n", &truth);
    let fit = &c["fits"][0];
    assert!(fit["replay_check"].as_f64().unwrap() < 1e-6, "{fit}");
    let v = fit["values"][0].as_f64().unwrap();
    assert!((v / 1.40 - 1.0).abs() < 0.02, "fitted {v}, truth 1.40");
    for t in fit["targets"].as_array().unwrap() {
        let (moved, estimate) = (t["moved"].as_f64().unwrap(), t["estimate"].as_f64().unwrap());
        assert!(moved.abs() <= estimate, "{}: the verifying study moved {moved:.3e}, more than the estimate {estimate:.3e}", t["name"]);
    }
}

/// One static strength (body, 140 kPa) from S at B, every evaluation a full study.
#[test]
fn issue20_full_studies_recover_a_known_parameter() {
    let s = Scratch::new("calibrate-full");
    let truth_dir = s.dir.join("truth");
    let truth_file = s.write("truth.toml", &quick(60, "[settlement.layers.body]\nstatic_strength = 140.0e3\n"));
    let f = run(&truth_file, &truth_dir);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    let truth = last_step(&truth_dir);
    let base = s.write("base.toml", &quick(60, ""));
    let file = s.write(
        "calibration.toml",
        &format!(
            "base = \"{}\"\nmethod = \"full\"\nmax_evaluations = 12\ninitial_step = 0.05\n\
             [[parameter]]\nkey = \"settlement.layers.body.static_strength\"\nbounds = [50e3, 500e3]\nscale = \"log\"\nstart = 125e3\n\
             [[target]]\noutput = \"settlement_b_mm\"\nvalue = {}\n",
            base.display(),
            truth["settlement_b_mm"]
        ),
    );
    let out = s.dir.join("calibration");
    let f = orchestrator(&["calibrate", file.to_str().unwrap(), "--out", out.to_str().unwrap()], Duration::from_secs(1800));
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    let c = calibration(&out);
    let v = c["fits"][0]["values"][0].as_f64().unwrap();
    assert!((v / 140e3 - 1.0).abs() < 0.02, "fitted {v}, truth 140e3: {c}");
}

/// The subsoil's Young's modulus (15 MPa instead of 30), which changes the dynamics, and the
/// body's static strength (at its default 200 kPa, started there) from S at A and B and the
/// subsoil's share at A after 600 cycles: each outer evaluation simulates one passage, the inner
/// fast fit replays it; the full study at the fit gives the targets within 1%.
#[test]
fn issue20_nested_fit_recovers_a_stiffness_from_one_passage_per_evaluation() {
    let s = Scratch::new("calibrate-nested");
    let truth_dir = s.dir.join("truth");
    let stiffness = "[soil.materials.subsoil]\nyoungs_modulus = 15.0e6\n";
    let text = quick(600, "");
    let at = text.find("\n[settlement]").expect("quick has [settlement]");
    let truth_file = s.write("truth.toml", &format!("{}\n{stiffness}{}", &text[..at], &text[at..]));
    let f = run(&truth_file, &truth_dir);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    let truth = last_step(&truth_dir);
    let base = s.write("base.toml", &text);
    let file = s.write(
        "calibration.toml",
        &format!(
            "base = \"{}\"\nmethod = \"nested\"\nmax_evaluations = 14\ninitial_step = 0.1\n\
             [[parameter]]\nkey = \"soil.materials.subsoil.youngs_modulus\"\nbounds = [5e6, 1e8]\nscale = \"log\"\nstart = 30e6\n\
             [[parameter]]\nkey = \"settlement.layers.body.static_strength\"\nbounds = [50e3, 500e3]\nscale = \"log\"\nstart = 200e3\n\
             [[target]]\noutput = \"settlement_a_mm\"\nvalue = {}\n\
             [[target]]\noutput = \"settlement_b_mm\"\nvalue = {}\n\
             [[target]]\noutput = \"layer_shares_a.subsoil\"\nvalue = {}\n",
            base.display(),
            truth["settlement_a_mm"],
            truth["settlement_b_mm"],
            truth["layer_shares_a"]["subsoil"]
        ),
    );
    let out = s.dir.join("calibration");
    let f = orchestrator(&["calibrate", file.to_str().unwrap(), "--out", out.to_str().unwrap()], Duration::from_secs(1800));
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    let c = calibration(&out);
    let fit = &c["fits"][0];
    assert!(fit["replay_check"].as_f64().unwrap() < 1e-6, "{fit}");
    for (value, truth) in fit["values"].as_array().unwrap().iter().zip([15e6, 200e3]) {
        let v = value.as_f64().unwrap();
        assert!((v / truth - 1.0).abs() < 0.02, "fitted {v}, truth {truth}");
    }
    for t in fit["targets"].as_array().unwrap() {
        let (observed, verified) = (t["observed"].as_f64().unwrap(), t["verified"].as_f64().unwrap());
        assert!((verified / observed - 1.0).abs() < 0.01, "{}: the verifying study gives {verified}, observed {observed}", t["name"]);
    }
    assert!(out.join("studies/outer-0001/summary.json").is_file());
}

/// A parameter naming a key that does not exist, bounds outside a parameter's valid range, a
/// target naming an output or layer that does not exist: exit status 2 naming it, nothing run.
#[test]
fn issue20_bad_parameters_and_targets_are_refused_before_anything_runs() {
    let s = Scratch::new("calibrate-bad");
    let parameter = |key: &str, bounds: &str| format!("[[parameter]]\nkey = \"{key}\"\nbounds = {bounds}\n");
    let target = |output: &str| format!("[[target]]\noutput = \"{output}\"\nvalue = 1.0\n");
    for (i, (body, names)) in [
        (parameter("settlement.layers.subsoil.static_strenght", "[1e4, 1e5]") + &target("settlement_a_mm"), "static_strenght"),
        (parameter("settlement.layers.subsoil.b", "[-0.1, 0.3]") + &target("settlement_a_mm"), "settlement.layers.subsoil.b"),
        (parameter("settlement.layers.subsoil.b", "[0.3, 0.1]") + &target("settlement_a_mm"), "settlement.layers.subsoil.b"),
        (parameter("settlement.layers.subsoil.b", "[0.1, 0.3]") + &target("settlement_z_mm"), "settlement_z_mm"),
        (parameter("settlement.layers.subsoil.b", "[0.1, 0.3]") + &target("layer_shares_a.peat"), "peat"),
    ]
    .into_iter()
    .enumerate()
    {
        let file = s.write(&format!("bad-{i}.toml"), &format!("base = \"quick\"\n{body}"));
        let out = s.dir.join(format!("out-{i}"));
        let f = orchestrator(&["calibrate", file.to_str().unwrap(), "--out", out.to_str().unwrap()], Duration::from_secs(120));
        assert_eq!(f.code, Some(2), "{body}\n{}", f.stderr);
        assert!(f.stderr.contains(names), "{body}: the error should name `{names}`:\n{}", f.stderr);
        assert!(!out.exists(), "{body}: nothing is written before the check passes");
    }
}
