//! Issue 2: faults end the run quickly, with a message naming the node, a non-zero exit, no
//! processes and no shared-memory files left, and the results computed so far on disk.

use std::time::Duration;

use tttz_tests::*;

const BASE: &str = r#"
[run]
duration = DURATION
dt_r = 2.0e-4
n_tm = 2
node_timeout = 2.0
startup_timeout = 5.0

[interfaces]
contact_stiffness = 1.4e9
track_soil_stiffness = 2.0e9
track_soil_damping = 1.0e5

[vehicle]
model = "chain"
masses = [5000.0, 400.0, 900.0]
springs = [2.0e5, 1.0e6]
gravity = 9.81

[track]
model = "chain"
masses = [300.0, 2500.0, 3000.0]
springs = [3.0e8, 2.0e9]
gravity = 9.81

[soil]
SOIL_EXTRA
model = "chain"
masses = [2.0e4, 3.0e4]
springs = [3.0e9]
ground_stiffness = 3.0e9
gravity = 9.81
"#;

fn scenario(duration: f64, soil_extra: &str) -> String {
    BASE.replace("DURATION", &duration.to_string()).replace("SOIL_EXTRA", soil_extra)
}

fn rogue() -> String {
    binary("rogue-node").display().to_string()
}

/// Common checks of a failed run.
fn assert_failed_cleanly(f: &Finished, node: &str, words: &[&str]) {
    assert_ne!(f.code, Some(0), "the run should fail:\n{}", f.stderr);
    assert!(f.code.is_some(), "the orchestrator should exit, not be killed");
    assert!(f.stderr.contains(&format!("{node} node")), "message should name the {node} node:\n{}", f.stderr);
    for w in words {
        assert!(f.stderr.contains(w), "message should contain {w:?}:\n{}", f.stderr);
    }
    assert!(f.elapsed < Duration::from_secs(20), "took {:?}", f.elapsed);
    assert_clean(f);
}

#[test]
fn issue2_node_that_reports_an_error() {
    let s = Scratch::new("fault-error");
    let text = scenario(0.1, &format!("program = \"{}\"\nfault = \"error\"\nfault_at = 0.02", rogue()));
    let out = s.dir.join("out");
    let f = run(&s.write("s.toml", &text), &out);
    assert_failed_cleanly(&f, "soil", &["injected failure"]);
    // What was computed before the fault is on disk.
    let summary = read_summary(&out);
    assert_eq!(summary["status"], "failed");
    let done = summary["windows_completed"].as_u64().unwrap();
    assert!(done >= 40, "windows before the fault: {done}");
    let rows = std::fs::read_to_string(out.join("windows.csv")).unwrap().lines().count() as u64;
    assert_eq!(rows, done + 1);
    // Protocol version 6: every node, the failing one too, hands over its records up to the
    // last committed window, and they are written.
    let dt_z = summary["dt_z_s"].as_f64().unwrap();
    for role in ["vehicle", "track", "soil"] {
        let (t, _) = read_records(&out, role);
        let last = *t.last().unwrap();
        assert!((last - done as f64 * dt_z).abs() < 1e-9, "{role}: records end at {last} s, the last committed window at {} s", done as f64 * dt_z);
    }
}

/// A node whose solver fails in a commit (a command the orchestrator does not wait for: the
/// next trial is already on its way) still hands over its records up to the commit before.
#[test]
fn issue2_node_that_fails_in_a_commit_keeps_its_records() {
    let s = Scratch::new("fault-commit");
    let text = scenario(0.1, &format!("program = \"{}\"\nfault = \"commit_error\"\nfault_at = 0.02", rogue()));
    let out = s.dir.join("out");
    let f = run(&s.write("s.toml", &text), &out);
    assert_failed_cleanly(&f, "soil", &["injected failure at commit"]);
    let summary = read_summary(&out);
    let done = summary["windows_completed"].as_u64().unwrap();
    let dt_z = summary["dt_z_s"].as_f64().unwrap();
    for role in ["vehicle", "track", "soil"] {
        let (t, _) = read_records(&out, role);
        let last = *t.last().unwrap();
        assert!(last > 0.0 && last <= done as f64 * dt_z + 1e-9, "{role}: records end at {last} s, {done} windows of {dt_z} s completed");
    }
}

#[test]
fn issue2_node_that_exits_silently() {
    let s = Scratch::new("fault-exit");
    let text = scenario(0.1, &format!("program = \"{}\"\nfault = \"exit\"\nfault_at = 0.01", rogue()));
    let f = run(&s.write("s.toml", &text), &s.dir.join("out"));
    assert_failed_cleanly(&f, "soil", &["exited with status 3"]);
}

#[test]
fn issue2_node_killed_with_sigkill_mid_run() {
    let s = Scratch::new("fault-sigkill");
    // Long enough that the kill lands mid-run.
    let text = scenario(20.0, "");
    let mut running = start(&s.write("s.toml", &text), &s.dir.join("out"), &[]);
    let mut soil_pid = None;
    for _ in 0..4 {
        let line = running.wait_for_line("node started", Duration::from_secs(10)).expect("node start lines");
        if line.contains("role=soil") {
            let i = line.find("pid=").unwrap() + 4;
            soil_pid = line[i..].split_whitespace().next().and_then(|p| p.parse::<i32>().ok());
            break;
        }
    }
    running.wait_for_line("all nodes set up", Duration::from_secs(10)).expect("setup line");
    std::thread::sleep(Duration::from_millis(500));
    let pid = soil_pid.expect("soil pid in the log");
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let f = running.finish(Duration::from_secs(30));
    assert_failed_cleanly(&f, "soil", &["SIGKILL"]);
}

#[test]
fn issue2_node_that_hangs() {
    let s = Scratch::new("fault-hang");
    let text = scenario(0.1, &format!("program = \"{}\"\nfault = \"hang\"\nfault_at = 0.01", rogue()));
    let f = run(&s.write("s.toml", &text), &s.dir.join("out"));
    assert_failed_cleanly(&f, "soil", &["did not answer within 2s"]);
}

#[test]
fn issue2_node_binary_that_does_not_exist() {
    let s = Scratch::new("fault-missing");
    let text = scenario(0.1, "program = \"/nonexistent/soil-node-x\"");
    let out = s.dir.join("out");
    let f = run(&s.write("s.toml", &text), &out);
    // A scenario error: refused before any node starts, nothing written.
    assert_eq!(f.code, Some(2), "{}", f.stderr);
    for w in ["soil.program", "/nonexistent/soil-node-x", "does not exist"] {
        assert!(f.stderr.contains(w), "message should contain {w:?}:\n{}", f.stderr);
    }
    assert!(f.pids.is_empty(), "no node should start:\n{}", f.stderr);
    assert!(!out.exists(), "nothing should be written");
}

#[test]
fn issue2_protocol_version_mismatch_is_refused() {
    let s = Scratch::new("fault-version");
    let text = scenario(0.1, &format!("program = \"{}\"", rogue()));
    let f = start(&s.write("s.toml", &text), &s.dir.join("out"), &[("ROGUE_PROTOCOL_VERSION", "99")])
        .finish(Duration::from_secs(60));
    assert_failed_cleanly(&f, "soil", &["protocol version 99", &format!("speaks version {}", tttz_protocol::PROTOCOL_VERSION)]);
}

#[test]
fn issue2_broken_scenario_names_the_field() {
    let s = Scratch::new("bad-scenario");
    let text = scenario(0.1, "").replace("n_tm = 2", "n_tm = 2.5");
    let f = run(&s.write("s.toml", &text), &s.dir.join("out"));
    assert_eq!(f.code, Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("run.n_tm") && f.stderr.contains("positive integer"), "{}", f.stderr);
    let text = scenario(0.1, "").replace("masses = [2.0e4, 3.0e4]", "masses = [2.0e4, 3.0e4]\nmasss = 1");
    let f = run(&s.write("s2.toml", &text), &s.dir.join("out2"));
    assert_ne!(f.code, Some(0));
    assert!(f.stderr.contains("soil") && f.stderr.contains("masss"), "{}", f.stderr);
    assert_clean(&f);
}

#[test]
fn issue2_two_runs_at_once_both_finish_correctly() {
    let s = Scratch::new("concurrent");
    let file = s.write("s.toml", &scenario(0.2, ""));
    let (a, b) = (s.dir.join("a"), s.dir.join("b"));
    let ra = start(&file, &a, &[]);
    let rb = start(&file, &b, &[]);
    let (fa, fb) = (ra.finish(Duration::from_secs(120)), rb.finish(Duration::from_secs(120)));
    for f in [&fa, &fb] {
        assert_eq!(f.code, Some(0), "{}", f.stderr);
        assert_clean(f);
    }
    assert_ne!(fa.run_id, fb.run_id);
    for role in ["vehicle", "track", "soil"] {
        assert_eq!(read_records(&a, role), read_records(&b, role), "{role}: concurrent runs disagree");
    }
}

#[test]
fn issue2_unconverged_interface_names_the_instant_and_residual() {
    let s = Scratch::new("not-converged");
    let strict = "[coupling.track_soil]\nscheme = \"gauss-seidel\"\ntolerance = 1e-14\nabsolute_tolerance = 0.0\nmax_iterations = 1\n";
    let text = scenario(0.1, "").replace("[interfaces]", &format!("{strict}\n[interfaces]"));
    let out = s.dir.join("out");
    let f = run(&s.write("s.toml", &text), &out);
    assert_eq!(f.code, Some(1), "{}", f.stderr);
    assert!(f.stderr.contains("track-soil interface did not converge at t = 0.000400 s after 1 iterations"), "{}", f.stderr);
    assert!(f.stderr.contains("residual"), "{}", f.stderr);
    assert_clean(&f);
    // With on_divergence = "warn" the run goes on and counts the unconverged instants.
    let text = text.replace("max_iterations = 1\n", "max_iterations = 1\non_divergence = \"warn\"\n");
    let out = s.dir.join("warn");
    let f = run(&s.write("w.toml", &text), &out);
    assert_eq!(f.code, Some(0), "{}", f.stderr);
    let summary = read_summary(&out);
    assert!(summary["track_soil"]["unconverged_instants"].as_u64().unwrap() > 100, "{summary}");
}

/// Start a long run and wait until its nodes are set up; returns the run and the node pids.
fn start_long(s: &Scratch) -> (Running, Vec<u32>, String) {
    let mut running = start(&s.write("s.toml", &scenario(20.0, "")), &s.dir.join("out"), &[]);
    let mut pids = Vec::new();
    let mut run_id = String::new();
    while let Some(line) = running.wait_for_line("", Duration::from_secs(10)) {
        if line.contains("node started") {
            let i = line.find("pid=").unwrap() + 4;
            pids.push(line[i..].split_whitespace().next().unwrap().parse().unwrap());
        }
        if line.contains("all nodes set up") {
            let i = line.find("run=").unwrap() + 4;
            run_id = line[i..].chars().take_while(|c| c.is_ascii_alphanumeric()).collect();
            break;
        }
    }
    assert_eq!(pids.len(), 3, "node pids: {:?}", running.stderr);
    std::thread::sleep(Duration::from_millis(300));
    (running, pids, run_id)
}

#[test]
fn issue2_orchestrator_stopped_by_sigterm_cleans_up() {
    let s = Scratch::new("sigterm");
    let (running, _, _) = start_long(&s);
    unsafe { libc::kill(running.child.id() as i32, libc::SIGTERM) };
    let f = running.finish(Duration::from_secs(20));
    assert_eq!(f.code, Some(130), "{}", f.stderr);
    assert!(f.stderr.contains("interrupted"), "{}", f.stderr);
    assert_clean(&f);
    assert_eq!(read_summary(&s.dir.join("out"))["status"], "failed");
}

#[test]
fn issue2_orchestrator_killed_with_sigkill_leaves_no_nodes_and_no_files() {
    let s = Scratch::new("orchestrator-sigkill");
    let (running, pids, run_id) = start_long(&s);
    unsafe { libc::kill(running.child.id() as i32, libc::SIGKILL) };
    let f = running.finish(Duration::from_secs(20));
    assert_eq!(f.code, None, "killed by a signal");
    // The nodes notice, sweep the run's files and exit.
    let run = tttz_protocol::RunId::new(run_id).unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    loop {
        let alive: Vec<u32> = pids.iter().copied().filter(|p| is_alive(*p)).collect();
        let files = tttz_protocol::cleanup::leftover_files(&run);
        if alive.is_empty() && files.is_empty() {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "still alive: {alive:?}, files: {files:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The issue-3 settings refuse bad values with the field's name, a non-zero exit and nothing
/// left behind: an unknown track-soil exchange, a negative ground beyond the soil model.
#[test]
fn issue3_bad_interface_and_ground_settings_name_the_field() {
    let s = Scratch::new("bad-issue3");
    let cases = [
        (
            include_str!("../../orchestrator/scenarios/track-winkler.toml").replace("[interfaces]\n", "[interfaces]\ntrack_soil_exchange = \"pressure\"\n"),
            "interfaces.track_soil_exchange",
        ),
        (
            include_str!("../../orchestrator/scenarios/track-continuum.toml").replace("[soil.geometry]", "[soil.outside]\nstiffness_per_area = -1.0\n\n[soil.geometry]"),
            "soil.outside",
        ),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let f = run(&s.write(&format!("s{i}.toml"), text), &s.dir.join(format!("out{i}")));
        assert_ne!(f.code, Some(0), "{field}: {}", f.stderr);
        assert!(f.stderr.contains(field), "{field} not named: {}", f.stderr);
        assert_clean(&f);
    }
}
