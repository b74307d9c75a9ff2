//! The soil's size estimate (what `orchestrator check` prints and the size guard refuses a
//! mesh by) against the peak resident memory a setup, a static start and a few steps really
//! take, on two meshes: the default's (f64 factors under minimum degree, with the interface
//! condensation) and a finer one with f32 factors ordered along the track (the paper-size
//! mesh's configuration), the latter also with its whole f32 factors, held one at a time (the
//! idle one on disk) and both at once. Each case runs in a child process of its own (this test binary
//! again), so that its peak (`VmHWM`) is its own.
//!
//! Run: `cargo test --release -p soil-node --test memory_estimate -- --nocapture`.

use soil_node::continuum::section::ContinuumSection;
use soil_node::continuum::size::SizeEstimate;
use soil_node::continuum::Continuum;
use tttz_node::Solver;
use tttz_protocol::ports::{TRACK_INTERFACE_DISPLACEMENT, TRACK_INTERFACE_VELOCITY};
use tttz_protocol::{PortSpec, Setup};

const CHILD: &str = "TTTZ_MEMORY_ESTIMATE_CASE";

/// The 0.4 m mesh with f32 factors along the track.
const FINE_F32: &str = "factor_precision = \"single\"\nordering = \"along-track\"\ninterface_condensation = false\n[geometry]\nx_min = -10.0\nx_max = 50.0\nelement_x = 0.4\nelements_across = 9\nlayer_elements = [2, 3, 3]\nground_depth = 8.0\nground_elements = 8\n";

/// The cases: a name and the soil section (`FINE_F32` after the keys in front of it).
const CASES: [(&str, &str); 4] = [
    ("default mesh, f64 factors", "[geometry]\nx_min = -10.0\nx_max = 50.0\nelement_x = 1.0\nelements_across = 9\nlayer_elements = [2, 3, 3]\nground_depth = 8.0\nground_elements = 8\n"),
    ("0.4 m mesh, f32 factors along the track", ""),
    ("0.4 m mesh, whole f32 factors, one at a time", "factor_drop_tolerance = 0.0\n"),
    ("0.4 m mesh, whole f32 factors, both held", "factor_drop_tolerance = 0.0\nidle_factor_on_disk = false\n"),
];

/// The soil section of case `i`.
fn section(i: usize) -> String {
    match i {
        0 => CASES[0].1.to_string(),
        _ => format!("{}{FINE_F32}", CASES[i].1),
    }
}

/// Two lines of support points every 0.63 m at y = ±0.6 m over the mesh, as a baseplate's.
fn setup(section: &str) -> Setup {
    let points: Vec<[f64; 3]> = (0..94).flat_map(|i| [-0.6, 0.6].map(|y| [-9.5 + 0.63 * i as f64, y, 0.0])).collect();
    let n = points.len();
    Setup {
        dt: 1.2e-3,
        dt_r: 2e-4,
        n_tm: 6,
        duration: 1.0,
        model: "continuum".into(),
        section: format!("monitors = []\n{section}"),
        interfaces: "support_stiffness_per_area = 1.0e9\ntrack_soil_exchange = \"displacement\"\n".into(),
        upstream: [TRACK_INTERFACE_DISPLACEMENT, TRACK_INTERFACE_VELOCITY]
            .map(|name| PortSpec { name: name.into(), len: n, points: points.clone(), areas: vec![0.3; n], cells: None, support_areas: vec![] })
            .into(),
    }
}

/// In the child: set the case's soil up, make a static start and three steps, print the peak.
#[test]
#[ignore = "a child process of `estimate_is_within_a_fifth_of_the_measured_peak`"]
fn memory_child() {
    let Ok(case) = std::env::var(CHILD) else { return };
    let setup = setup(&section(case.parse().unwrap()));
    let mut soil = Continuum::new(&setup).unwrap();
    let np = setup.upstream[0].len;
    let mut out = vec![0.0; soil.info().outputs.iter().map(|p| p.len).sum::<usize>()];
    for step in 0..4 {
        let input: Vec<f64> = (0..2 * np).map(|i| if i < np { 1e-4 * (1.0 + 0.01 * (i + step) as f64) } else { 0.0 }).collect();
        soil.trial(step as f64 * 1.2e-3, if step == 0 { 0.0 } else { 1.2e-3 }, &input, &mut out).unwrap();
        soil.accept().unwrap();
        soil.commit().unwrap();
    }
    // On a line of its own (the harness prints the test's name before it).
    println!("\nPEAK {}", tttz_numerics::memory::peak_resident().unwrap());
}

#[test]
fn estimate_is_within_a_fifth_of_the_measured_peak() {
    if tttz_numerics::memory::peak_resident().is_none() {
        println!("no /proc/self/status here: nothing to measure");
        return;
    }
    let mut peaks = Vec::new();
    for (i, (name, _)) in CASES.iter().enumerate() {
        let section = section(i);
        let section = section.as_str();
        let output = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "memory_child", "--ignored", "--nocapture", "--test-threads=1"])
            .env(CHILD, i.to_string())
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(output.status.success(), "{name}: the child failed: {stdout}\n{}", String::from_utf8_lossy(&output.stderr));
        let peak: f64 = stdout.lines().find_map(|l| l.split("PEAK ").nth(1)).expect("the child prints its peak").trim().parse().unwrap();
        let s = ContinuumSection::parse(section).unwrap();
        let on_mesh = setup(section).upstream[0].points.iter().filter(|p| p[0] >= s.geometry.x_min && p[0] <= s.geometry.x_max).count();
        let e = SizeEstimate::new(&s, on_mesh, 0);
        let ratio = e.memory_bytes / peak;
        println!("{name}: {:.0} DOFs, factor {:.3e} entries; estimated {:.2} GB, measured peak {:.2} GB (estimate / peak {ratio:.2})", e.dofs, e.factor_entries, e.memory_bytes / 1e9, peak / 1e9);
        assert!((0.8..=1.2).contains(&ratio), "{name}: estimated {:.2} GB against a peak of {:.2} GB", e.memory_bytes / 1e9, peak / 1e9);
        peaks.push((peak, e.factor_bytes));
    }
    // The idle factor on disk saves most of a whole factor (the static factor, of the step
    // one's size, is held only while the step one waits).
    let ((one, factor), (both, _)) = (peaks[2], peaks[3]);
    println!("whole f32 factors: one at a time {:.2} GB, both {:.2} GB, a factor {:.2} GB", one / 1e9, both / 1e9, factor / 1e9);
    assert!(both - one > 0.7 * factor, "one factor at a time peaks at {:.2} GB, both at {:.2} GB (a factor: {:.2} GB)", one / 1e9, both / 1e9, factor / 1e9);
}
