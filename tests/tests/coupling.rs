//! Issue 2: the co-simulated chain system against its monolithic Newmark solve.

use tttz_node::models::chain::MonolithicChains;
use tttz_tests::*;

/// A strongly coupled version of the verification system: light baseplate and subgrade lumps
/// on a stiff track-soil interface, so plain Gauss-Seidel needs many iterations.
const STRONG: &str = r#"
[run]
duration = 0.1
dt_r = 5.0e-4
n_tm = N_TM

[coupling.track_soil]
scheme = "SCHEME"
tolerance = 1e-9
absolute_tolerance = 1e-14
max_iterations = 300

[coupling.contact]
scheme = "SCHEME"
tolerance = 1e-9
absolute_tolerance = 1e-8
max_iterations = 300

[interfaces]
contact_stiffness = 1.4e9
contact_damping = 0.0
track_soil_stiffness = 2.0e10
track_soil_damping = 1.0e5

[vehicle]
model = "chain"
masses = [5000.0, 400.0, 900.0]
springs = [2.0e5, 1.0e6]
dampers = [1.0e4, 1.0e4]
gravity = 9.81
harmonic_force = { mass = 2, amplitude = 2.0e4, frequency = 40.0 }

[track]
model = "chain"
masses = [300.0, 1500.0, 300.0]
springs = [3.0e8, 2.0e9]
dampers = [2.0e5, 2.0e5]
gravity = 9.81

[soil]
model = "chain"
masses = [1000.0, 3.0e4, 4.0e4]
springs = [3.0e9, 3.0e9]
dampers = [2.0e6, 2.0e6]
ground_stiffness = 3.0e9
ground_damping = 2.0e6
gravity = 9.81
"#;

fn scenario(n_tm: u32, scheme: &str) -> String {
    STRONG.replace("N_TM", &n_tm.to_string()).replace("SCHEME", scheme)
}

/// The monolithic reference of `STRONG` at its dt_R.
fn monolithic(text: &str) -> (MonolithicChains, Vec<Vec<f64>>, f64) {
    let table: toml::Table = toml::from_str(text).unwrap();
    let section = |name: &str| toml::to_string(table[name].as_table().unwrap()).unwrap();
    let interfaces = section("interfaces");
    let run = table["run"].as_table().unwrap();
    let (dt, duration) = (run["dt_r"].as_float().unwrap(), run["duration"].as_float().unwrap());
    let mono = MonolithicChains::from_sections(&section("vehicle"), &section("track"), &section("soil"), &interfaces, dt).unwrap();
    let history = mono.simulate((duration / dt).round() as usize);
    (mono, history, dt)
}

/// max |u - u_mono| / max |u_mono| of one chain's records, computed here from the CSV.
fn max_relative_difference(dir: &std::path::Path, role: &str, which: usize, mono: &MonolithicChains, history: &[Vec<f64>], dt: f64) -> f64 {
    let (t, cols) = read_records(dir, role);
    let offset = mono.offsets()[which];
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for (k, tk) in t.iter().enumerate() {
        let reference = &history[(tk / dt).round() as usize];
        for (i, col) in cols.iter().enumerate() {
            err = err.max((col[k] - reference[offset + i]).abs());
            scale = scale.max(reference[offset + i].abs());
        }
    }
    assert!(scale > 1e-6, "the reference moves (scale {scale} m)");
    err / scale
}

/// The built-in chains scenario (moderately coupled), with N_TM and scheme replaced.
fn default_scenario(n_tm: u32, scheme: &str) -> String {
    include_str!("../../orchestrator/scenarios/chains.toml")
        .replace("n_tm = 2 ", &format!("n_tm = {n_tm} "))
        .replace("scheme = \"iqn-ils\"", &format!("scheme = \"{scheme}\""))
}

/// Run one scenario and return (track-soil iterations per instant, contact iterations per
/// step, max relative difference to the monolithic solve over the three chains).
fn run_and_compare(scratch: &Scratch, name: &str, text: &str) -> (f64, f64, f64) {
    let (mono, history, dt) = monolithic(text);
    let file = scratch.write(&format!("{name}.toml"), text);
    let out = scratch.dir.join(name);
    let f = run(&file, &out);
    assert_eq!(f.code, Some(0), "{name} failed:\n{}", f.stderr);
    assert_clean(&f);
    let worst = [("vehicle", 0), ("track", 1), ("soil", 2)]
        .iter()
        .map(|(role, i)| max_relative_difference(&out, role, *i, &mono, &history, dt))
        .fold(0.0, f64::max);
    let summary = read_summary(&out);
    let ts = summary["track_soil"]["mean_iterations"].as_f64().unwrap();
    let contact = summary["contact"]["mean_iterations"].as_f64().unwrap();
    (ts, contact, worst)
}

#[test]
fn issue2_single_rate_cosimulation_equals_monolithic_newmark_and_quasi_newton_iterates_least() {
    let scratch = Scratch::new("issue2-monolithic");
    println!("strongly coupled system, N_TM = 1");
    println!("scheme        track-soil it/instant  contact it/step  max rel. diff");
    let mut means = Vec::new();
    for scheme in ["gauss-seidel", "aitken", "iqn-ils", "block-broyden"] {
        let (ts, contact, worst) = run_and_compare(&scratch, scheme, &scenario(1, scheme));
        println!("{scheme:<13} {ts:>21.2}  {contact:>15.2}  {worst:.2e}");
        // One common step: the partitioned solution is the monolithic one.
        assert!(worst < 1e-6, "{scheme}: differs from monolithic by {worst:e}");
        means.push(ts);
    }
    assert!(means[0] > 5.0, "the test system should be strongly coupled (Gauss-Seidel {:.2} iterations)", means[0]);
    assert!(means[2] < means[1] && means[1] < means[0], "iterations per instant GS/Aitken/IQN-ILS/block Broyden: {means:?}");
}

#[test]
fn issue2_multi_rate_difference_to_monolithic_is_small_and_grows_with_n_tm() {
    let scratch = Scratch::new("issue2-multirate");
    println!("default system: scheme, N_TM, track-soil it/instant, contact it/step, max rel. diff");
    for scheme in ["gauss-seidel", "aitken", "iqn-ils", "block-broyden"] {
        let mut previous = 0.0;
        for n_tm in [1u32, 2, 4, 6] {
            let (ts, contact, worst) = run_and_compare(&scratch, &format!("{scheme}-{n_tm}"), &default_scenario(n_tm, scheme));
            println!("{scheme:<13} {n_tm:>2} {ts:>6.2} {contact:>6.2} {worst:.2e}");
            if n_tm == 1 {
                assert!(worst < 1e-6, "{scheme}: N_TM = 1 differs from monolithic by {worst:e}");
            } else {
                // The soil interface is interpolated inside a window: a small error, growing with
                // the window length.
                assert!(worst < 1e-2, "{scheme}: N_TM = {n_tm} differs by {worst:e}");
                assert!(worst > previous, "{scheme}: difference should grow with N_TM");
            }
            previous = worst;
        }
    }
}

/// Issue 19: the track-soil fixed point preconditioned by its probed Jacobian (wheel-rail forces
/// held) has the same solution, the monolithic one at N_TM = 1, in no more passes; Gauss-Seidel
/// on the preconditioned map (the chord method) in a few instead of tens.
#[test]
fn issue19_a_probed_track_soil_jacobian_gives_the_same_solution_in_fewer_passes() {
    let scratch = Scratch::new("issue19-jacobian");
    println!("strongly coupled system: scheme, N_TM, track-soil it/instant plain / probed, max rel. diff plain / probed");
    for n_tm in [1u32, 4] {
        for scheme in ["gauss-seidel", "iqn-ils"] {
            let text = scenario(n_tm, scheme);
            let probed_text = text.replacen("[coupling.track_soil]\n", "[coupling.track_soil]\njacobian = \"probed\"\n", 1);
            assert_ne!(text, probed_text);
            let (ts, _, worst) = run_and_compare(&scratch, &format!("{scheme}-{n_tm}"), &text);
            let name = format!("{scheme}-{n_tm}-probed");
            let (ts_p, _, worst_p) = run_and_compare(&scratch, &name, &probed_text);
            println!("{scheme:<13} {n_tm:>2} {ts:>6.2} {ts_p:>6.2} {worst:.2e} {worst_p:.2e}");
            let summary = read_summary(&scratch.dir.join(&name));
            assert!(summary["track_soil"]["jacobian_entries"].as_u64().unwrap() > 0, "the Jacobian was probed");
            if n_tm == 1 {
                assert!(worst_p < 1e-6, "{scheme}: N_TM = 1 with the probed Jacobian differs from monolithic by {worst_p:e}");
            }
            // Both converge to the same fixed point (to the 1e-9 tolerance, times the scale).
            assert!((worst_p - worst).abs() < 1e-6, "{scheme}, N_TM = {n_tm}: {worst_p:e} against {worst:e}");
            // Gauss-Seidel becomes the chord method: a few passes instead of tens. IQN-ILS on
            // this one-point interface learns the exact secant itself; the model keeps it there.
            if scheme == "gauss-seidel" {
                assert!(ts_p < 0.3 * ts, "N_TM = {n_tm}: {ts_p} passes per instant with the probed Jacobian against {ts}");
            } else {
                assert!(ts_p <= ts + 1e-9, "N_TM = {n_tm}: {ts_p} passes per instant with the probed Jacobian against {ts}");
            }
        }
    }
}

#[test]
fn in_process_transport_gives_the_same_numbers_as_processes() {
    let scratch = Scratch::new("transport");
    let text = scenario(2, "iqn-ils");
    let ipc = scratch.dir.join("ipc");
    let local = scratch.dir.join("local");
    let f = run(&scratch.write("ipc.toml", &text), &ipc);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    let text_local = text.replace("n_tm = 2", "n_tm = 2\ntransport = \"in-process\"");
    let f = run(&scratch.write("local.toml", &text_local), &local);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    // Blocking at once instead of spinning first (`run.spin_wait`, protocol/src/link.rs) changes
    // when the processes look at their channels, never what they compute.
    let blocking = scratch.dir.join("blocking");
    let text_blocking = text.replace("n_tm = 2", "n_tm = 2\nspin_wait = 0.0");
    let f = run(&scratch.write("blocking.toml", &text_blocking), &blocking);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    for role in ["vehicle", "track", "soil"] {
        assert_eq!(read_records(&ipc, role), read_records(&local, role), "{role} records differ");
        assert_eq!(read_records(&ipc, role), read_records(&blocking, role), "{role} records differ without spinning");
    }
}

#[test]
fn default_scenario_starts_the_paper_case_through_the_process_graph() {
    // The first 4 soil steps of the default passage (a whole passage is the benchmark's job).
    let scratch = Scratch::new("default");
    let out = scratch.dir.join("out");
    let f = start_with(&["run".as_ref(), "--duration".as_ref(), "0.0048".as_ref(), "--out".as_ref(), out.as_os_str()], &[])
        .finish(std::time::Duration::from_secs(300));
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    assert_clean(&f);
    let summary = read_summary(&out);
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["windows_completed"], summary["windows_planned"]);
    for name in ["windows.csv", "interface.parquet", "scenario.toml", "records/track.parquet"] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    // The interface state of the static start and of every window, in SI units.
    let interface = tttz_table::read(&out.join("interface.parquet")).unwrap();
    assert_eq!(interface.rows() as u64, summary["windows_planned"].as_u64().unwrap() + 1);
    assert_eq!(interface.names[0], "t_s");
    let wheel = interface.column("wheel_rail_force[0]").expect("wheel-rail forces in interface.parquet");
    assert!(wheel.iter().all(|f| (40e3..120e3).contains(f)), "wheel 0 at {:?} N", &wheel[..3]);
    // The vehicle records car-body, bogie and wheelset accelerations and wheel-rail forces.
    let vehicle = Records::read(&out, "vehicle");
    for column in ["car0_body_acc_m/s2", "car2_rear_bogie_acc_m/s2", "wheel23_right_force_N", "wheelset11_acc_m/s2"] {
        assert!(vehicle.names.iter().any(|c| c == column), "{column} not recorded: {:?}", vehicle.names);
    }
    // The issue's adequacy floor for the default model: at least 40,000 soil DOFs.
    let soil = summary["nodes"].as_array().unwrap().iter().find(|n| n["role"] == "soil").unwrap();
    assert!(soil["dofs"].as_u64().unwrap() >= 40_000, "soil DOFs {}", soil["dofs"]);
}
