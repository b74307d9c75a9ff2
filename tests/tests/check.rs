//! Issue 14: `check` refuses what a run would refuse, and a run refuses every nonsensical
//! scenario before it sets up anything: exit status 2 from both, the field named, no node set
//! up, nothing written, nothing left in /dev/shm.

use std::path::Path;
use std::time::Duration;

use tttz_tests::*;

const QUICK: &str = include_str!("../../orchestrator/scenarios/quick.toml");

/// One broken variant of the `quick` study: how to break it, and the field the message names.
struct Case {
    name: &'static str,
    text: String,
    field: &'static str,
}

fn replaced(from: &str, to: &str) -> String {
    assert!(QUICK.contains(from), "the quick scenario has no {from:?}");
    QUICK.replacen(from, to, 1)
}

fn appended(extra: &str) -> String {
    format!("{QUICK}\n{extra}\n")
}

/// `[soil.materials.body]` with one value changed (a zone's table needs all three).
fn body(e: &str, nu: &str, rho: &str) -> String {
    appended(&format!("[soil.materials.body]\nyoungs_modulus = {e}\npoisson = {nu}\ndensity = {rho}\n"))
}

fn cases(dir: &Path) -> Vec<Case> {
    let csv = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let irregularity = |path: &str| replaced("irregularity = { kind = \"spectrum\", seed = 1, min_wavelength = 1.0, max_wavelength = 100.0 }", &format!("irregularity = {{ kind = \"csv\", path = \"{path}\" }}"));
    let not_executable = csv("soil-node-not-executable", "#!/bin/sh\n");
    let c = |name: &'static str, text: String, field: &'static str| Case { name, text, field };
    vec![
        // Typos, unknown keys and wrong types.
        c("unknown run key", replaced("dt_r = 4.0e-4", "dt_r = 4.0e-4\ndurration = 1.0"), "durration"),
        c("unknown vehicle key", replaced("consist = [\"motor\"]", "consist = [\"motor\"]\nsped = 80.0"), "vehicle.sped"),
        c("element size of the wrong type", replaced("element_x = 2.0", "element_x = \"two\""), "soil.geometry.element_x"),
        c("track length of the wrong type", replaced("length = 88.0", "length = \"long\""), "track.length"),
        c("threshold of the wrong type", replaced("threshold = 0.2e-3", "threshold = true"), "settlement.threshold"),
        c("unknown soil zone", body("60e6", "0.35", "1700").replace("[soil.materials.body]", "[soil.materials.peat]"), "soil.materials.peat"),
        c("unknown soil model", replaced("model = \"continuum\"", "model = \"clay\""), "soil.model"),
        c("unknown settlement model", replaced("model = \"li_selig\"", "model = \"terzaghi\""), "settlement.model"),
        c("unknown car type", replaced("consist = [\"motor\"]", "consist = [\"motor\", \"locomotive\"]"), "vehicle.consist[1]"),
        c("unknown coupling scheme", replaced("scheme = \"iqn-ils\"", "scheme = \"newton\""), "coupling.track_soil.scheme"),
        c("interface key nobody reads", replaced("support_damping_per_area = 0.0", "support_dampnig_per_area = 0.0"), "interfaces.support_dampnig_per_area"),
        c("unknown track-soil exchange", replaced("support_damping_per_area = 0.0", "support_damping_per_area = 0.0\ntrack_soil_exchange = \"pressure\""), "interfaces.track_soil_exchange"),
        // Zero, negative, infinite and not-a-number values.
        c("train speed zero", replaced("speed = 83.333333", "speed = 0.0"), "vehicle.speed"),
        c("train speed negative", replaced("speed = 83.333333", "speed = -83.3"), "vehicle.speed"),
        c("train speed infinite", replaced("speed = 83.333333", "speed = inf"), "vehicle.speed"),
        c("time step zero", replaced("dt_r = 4.0e-4", "dt_r = 0.0"), "run.dt_r"),
        c("duration negative", replaced("duration = 0.72", "duration = -0.72"), "run.duration"),
        c("N_TM zero", replaced("n_tm = 3", "n_tm = 0"), "run.n_tm"),
        c("element size zero", replaced("element_x = 2.0", "element_x = 0.0"), "soil.geometry.element_x"),
        c("element size negative", replaced("element_x = 2.0", "element_x = -2.0"), "soil.geometry.element_x"),
        c("negative Young's modulus", body("-60e6", "0.35", "1700"), "soil.materials.body.youngs_modulus"),
        c("Poisson's ratio 0.5", body("60e6", "0.5", "1700"), "soil.materials.body.poisson"),
        c("zero density", body("60e6", "0.35", "0.0"), "soil.materials.body.density"),
        c("rail modulus not a number", appended("[track.rail]\nyoungs_modulus = nan\n"), "track.rail.youngs_modulus"),
        c("negative fastener stiffness", appended("[track.fastener]\nstiffness = -6.0e7\n"), "track.fastener.stiffness"),
        c("negative threshold", replaced("threshold = 0.2e-3", "threshold = -0.2e-3"), "settlement.threshold"),
        c("zero static strength", appended("[settlement.layers.body]\na_percent = 0.85\nb = 0.14\nm = 1.16\nstatic_strength = 0.0\n"), "settlement.layers.body.static_strength"),
        c("infinite contact stiffness", replaced("support_stiffness_per_area = 1.0e9", "support_stiffness_per_area = inf"), "interfaces.support_stiffness_per_area"),
        c("negative gravity", replaced("consist = [\"motor\"]", "consist = [\"motor\"]\ngravity = -9.81"), "vehicle.gravity"),
        c("zero shortest wavelength", replaced("min_wavelength = 1.0", "min_wavelength = 0.0"), "vehicle.irregularity.min_wavelength"),
        c("negative coupling tolerance", replaced("max_iterations = 300\n", "max_iterations = 300\ntolerance = -1e-7\n"), "coupling.track_soil.tolerance"),
        // Impossible geometry.
        c("x_max below x_min", replaced("x_max = 34.0", "x_max = -10.0"), "soil.geometry.x_max"),
        c("wedge ends beyond the model", replaced("wedge_end = 23.0", "wedge_end = 50.0"), "soil.geometry.wedge_end"),
        c("wedge ends before it starts", replaced("wedge_start = 3.0", "wedge_start = 20.0").replace("wedge_end = 23.0", "wedge_end = 10.0"), "soil.geometry.wedge_end"),
        c("wedge starts inside the abutment", replaced("abutment_end = 0.0", "abutment_end = 5.0"), "soil.geometry.wedge_start"),
        c("layers not increasing with depth", replaced("[soil.geometry]", "[soil.geometry]\nlayer_bottoms = [0.4, 0.3, 5.4]"), "soil.geometry.layer_bottoms"),
        c("ground narrower than the embankment", replaced("[soil.geometry]", "[soil.geometry]\nground_half_width = 5.0"), "soil.geometry.ground_half_width"),
        c("track monitor 900 m away", replaced("monitors = [14.2, 31.7]         # m: the paper's points A and B", "monitors = [900.0]"), "track.monitors[0]"),
        c("soil monitor 900 m away", replaced("[soil]\nmodel = \"continuum\"\nmonitors = [14.2, 31.7]", "[soil]\nmodel = \"continuum\"\nmonitors = [900.0]"), "soil.monitors[0]"),
        c("point A 900 m away", replaced("point_a = 14.2", "point_a = 900.0"), "study.point_a"),
        c("TQI range beyond the track", replaced("tqi_x = [3.0, 23.0]", "tqi_x = [3.0, 230.0]"), "study.tqi_x"),
        c("track shorter than the soil", replaced("x_start = -30.0", "x_start = 0.0").replace("length = 88.0", "length = 160.0"), "track.length"),
        c("train runs off the track", replaced("duration = 0.72", "duration = 1.2"), "track.length"),
        c("rails wider than the slab", replaced("rail_elements_per_fastener = 1", "rail_elements_per_fastener = 1\nrail_half_gauge = 2.0"), "track.rail_half_gauge"),
        c("void that does not exist", appended("[track.support]\nvoids = [99999]\n"), "track.support.voids"),
        // Issue 17: the plate track's own input.
        c("plate mesh of needle elements", appended("[track.slab.plate]\nelements_per_fastener = 1\nelements_between_rails = 64\n"), "track.slab.plate.elements_between_rails"),
        c("plate mesh without elements", appended("[track.slab.plate]\nelements_outside_rails = 0\n"), "track.slab.plate.elements_outside_rails"),
        c("slab of zero thickness", appended("[track.slab]\nthickness = 0.0\n"), "track.slab.thickness"),
        c("baseplate of negative thickness", appended("[track.baseplate]\nthickness = -0.3\n"), "track.baseplate.thickness"),
        c("rail seat wider than the slab allows", appended("[track.fastener]\nseat_width = 1.2\n"), "track.fastener.seat_width"),
        c("unknown track elements", replaced("elements = \"plate\"", "elements = \"shell\""), "track.elements"),
        c("empty plate region", replaced("plate_region = [-4.0, 34.0]", "plate_region = [10.0, 5.0]"), "track.plate_region"),
        // Names that must exist.
        c("Li-Selig layer the soil does not have", appended("[settlement.layers.peat]\na_percent = 2.0\nb = 0.2\nm = 2.0\nstatic_strength = 30.0e3\n"), "settlement.layers.peat"),
        c("wheelsets that are not bogies", replaced("total_cycles = 100000", "total_cycles = 100000\nwheelsets_per_bogie = 3"), "settlement.wheelsets_per_bogie"),
        // Files and programs.
        c("missing irregularity file", irregularity(&dir.join("missing.csv").display().to_string()), "vehicle.irregularity.path"),
        c("irregularity with the wrong columns", irregularity(&csv("columns.csv", "x,left,right\n0,0,0\n1,0,0\n")), "vehicle.irregularity.path"),
        c("irregularity with x not increasing", irregularity(&csv("order.csv", "x_m,left_m,right_m\n0,0,0\n2,0,0\n1,0,0\n")), "vehicle.irregularity.path"),
        c("irregularity with NaN", irregularity(&csv("nan.csv", "x_m,left_m,right_m\n0,0,0\n1,NaN,0\n")), "vehicle.irregularity.path"),
        c("soil program that does not exist", replaced("[soil]\n", "[soil]\nprogram = \"/nonexistent/soil-node\"\n"), "soil.program"),
        c("soil program that is not executable", replaced("[soil]\n", &format!("[soil]\nprogram = \"{not_executable}\"\n")), "soil.program"),
        // Sizes the machine cannot hold.
        c("100,000 elements across", replaced("elements_across = 5", "elements_across = 100000"), "soil.geometry"),
        c("a hundred thousand cars", replaced("consist = [\"motor\"]", &format!("consist = [{}]", vec!["\"trailer\""; 100_000].join(", "))), "vehicle.consist"),
    ]
}

/// `orchestrator <args>` to the end.
fn orchestrator(args: &[&std::ffi::OsStr]) -> Finished {
    start_with(args, &[]).finish(Duration::from_secs(60))
}

/// Nothing of the run is left: no node alive, no file of any run id the log names.
fn assert_nothing_left(f: &Finished) {
    if f.stderr.contains("run started") {
        assert_all_clean(f);
    }
}

#[test]
fn issue14_broken_scenarios_are_refused_by_check_and_run_alike() {
    let s = Scratch::new("broken-scenarios");
    let cases = cases(&s.dir);
    assert!(cases.len() >= 40, "{} cases", cases.len());
    let mut failures = Vec::new();
    for (i, case) in cases.iter().enumerate() {
        let file = s.write(&format!("case{i}.toml"), &case.text);
        let out = s.dir.join(format!("out{i}"));
        let check = orchestrator(&["check".as_ref(), file.as_os_str()]);
        let run = orchestrator(&["run".as_ref(), file.as_os_str(), "--out".as_ref(), out.as_os_str()]);
        for (what, f) in [("check", &check), ("run", &run)] {
            let last = f.stderr.lines().filter(|l| l.starts_with("orchestrator:")).collect::<Vec<_>>().join(" | ");
            if f.code != Some(2) || !f.stderr.contains(case.field) {
                failures.push(format!("{}: `{what}` exited {:?}, expected 2 naming `{}`: {last}", case.name, f.code, case.field));
            }
            assert!(!f.stderr.contains("node set up"), "{}: a node was set up by `{what}`:\n{}", case.name, f.stderr);
            assert!(!f.stderr.contains("panicked"), "{}: `{what}` panicked:\n{}", case.name, f.stderr);
            assert_nothing_left(f);
        }
        assert!(!out.exists(), "{}: `run` wrote {}", case.name, out.display());
    }
    assert!(failures.is_empty(), "{} of {} cases:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

/// The size guard answers at once, with the memory needed and available, instead of hanging
/// for the node timeout.
#[test]
fn issue14_a_mesh_too_large_is_refused_at_once_with_its_estimate() {
    let s = Scratch::new("too-large");
    let file = s.write("wide.toml", &replaced("elements_across = 5", "elements_across = 100000"));
    let f = orchestrator(&["check".as_ref(), file.as_os_str()]);
    assert_eq!(f.code, Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("would need") && f.stderr.contains("available") && f.stderr.contains("setup about"), "{}", f.stderr);
    assert!(f.elapsed < Duration::from_secs(10), "took {:?}", f.elapsed);
}

/// A valid scenario: `check` prints every node's size and the study's steps.
#[test]
fn issue14_check_prints_the_estimates_of_a_valid_scenario() {
    let f = orchestrator(&["check".as_ref(), "quick".as_ref()]);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    for w in ["quick: ok", "vehicle", "track", "soil", "settlement", "DOFs", "memory", "600 soil steps", "jump-step study"] {
        assert!(f.stdout.contains(w), "{w:?} missing:\n{}", f.stdout);
    }
    assert!(!f.stderr.contains("node set up"), "check set a node up:\n{}", f.stderr);
    assert_nothing_left(&f);
}

/// `check NAME | head -1`: a stdout closed early ends nothing badly (no panic, exit status 0).
#[test]
fn check_into_a_closed_pipe_does_not_panic() {
    let mut child = std::process::Command::new(binary("orchestrator"))
        .args(["check", "quick"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before `check` has printed anything (it starts every node first).
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// `run NAME` with a name that is neither a file nor a built-in scenario lists the built-ins.
#[test]
fn issue14_unknown_scenario_name_lists_the_built_in_ones() {
    let f = orchestrator(&["run".as_ref(), "quikc".as_ref()]);
    assert_eq!(f.code, Some(2), "{}", f.stderr);
    for w in ["quikc", "default", "quick", "chains"] {
        assert!(f.stderr.contains(w), "{w:?} missing:\n{}", f.stderr);
    }
}

/// A folder of a built-in scenario's name (a results folder) does not hide the built-in.
#[test]
fn issue14_a_folder_named_like_a_built_in_scenario_does_not_hide_it() {
    let scratch = Scratch::new("builtin-folder");
    std::fs::create_dir_all(scratch.dir.join("chains")).unwrap();
    let out = std::process::Command::new(binary("orchestrator")).args(["check", "chains"]).current_dir(&scratch.dir).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Every numeric leaf of a TOML value: its path (table keys and array indices).
fn numeric_paths(v: &toml::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path.clone()),
        toml::Value::Table(t) => {
            for (k, v) in t {
                path.push(k.clone());
                numeric_paths(v, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                path.push(i.to_string());
                numeric_paths(v, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn set(v: &mut toml::Value, path: &[String], new: toml::Value) {
    let slot = path.iter().fold(v, |v, k| match v {
        toml::Value::Table(t) => t.get_mut(k).expect("path from numeric_paths"),
        toml::Value::Array(a) => &mut a[k.parse::<usize>().expect("an index")],
        _ => unreachable!("leaves hold no children"),
    });
    *slot = new;
}

/// Random finite and non-finite values in numeric fields of the `quick` scenario: `check`
/// never panics and answers 0 (valid) or 2 (refused, naming a field), never anything else.
mod perturbed {
    use super::*;
    use proptest::prelude::*;

    fn value() -> impl Strategy<Value = toml::Value> {
        prop_oneof![
            Just(toml::Value::Float(0.0)),
            Just(toml::Value::Float(f64::INFINITY)),
            Just(toml::Value::Float(f64::NEG_INFINITY)),
            Just(toml::Value::Float(f64::NAN)),
            Just(toml::Value::Integer(0)),
            (-1.0e6f64..1.0e6).prop_map(toml::Value::Float),
            (-1.0f64..1.0).prop_map(toml::Value::Float),
            proptest::num::f64::NORMAL.prop_map(toml::Value::Float),
            (-1_000_000i64..1_000_000).prop_map(toml::Value::Integer),
        ]
    }

    proptest! {
        // 96 cases in CI (about 8 s); PROPTEST_CASES for more.
        #![proptest_config(ProptestConfig { cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(96), failure_persistence: None, ..ProptestConfig::default() })]
        #[test]
        fn issue14_check_of_a_perturbed_scenario_exits_0_or_2(picks in proptest::collection::vec((any::<proptest::sample::Index>(), value()), 1..4)) {
            let mut doc: toml::Value = toml::from_str(QUICK).unwrap();
            let mut paths = Vec::new();
            numeric_paths(&doc, &mut Vec::new(), &mut paths);
            let mut changed = Vec::new();
            for (index, v) in picks {
                let path = &paths[index.index(paths.len())];
                changed.push(format!("{} = {v}", path.join(".")));
                set(&mut doc, path, v);
            }
            let s = Scratch::new("perturbed");
            let file = s.write("p.toml", &toml::to_string(&doc).unwrap());
            let f = orchestrator(&["check".as_ref(), file.as_os_str()]);
            prop_assert!(matches!(f.code, Some(0) | Some(2)), "{changed:?}: exit {:?}\n{}", f.code, f.stderr);
            prop_assert!(!f.stderr.contains("panicked"), "{changed:?}:\n{}", f.stderr);
            if f.code == Some(2) {
                prop_assert!(f.stderr.contains("scenario field `") || f.stderr.contains("scenario file"), "{changed:?}: no field named:\n{}", f.stderr);
            }
            assert_nothing_left(&f);
        }
    }
}
