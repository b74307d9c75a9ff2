//! Issue 15: parameter sweeps. Every point is the run of its own scenario; an interrupted sweep
//! resumes to the same table; the Slurm tasks collect the table the local pool does; bad axes
//! are refused before anything runs; a failing point is recorded and the others go on.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tttz_tests::*;

/// Two axes over the chains: N_TM (1, 2) and the soil chain's ground spring (2, 3 GN/m).
fn chains_sweep(duration: f64) -> String {
    format!(
        "base = \"chains\"\n[set]\n\"run.duration\" = {duration:?}\n\
         [[axis]]\nkey = \"run.n_tm\"\nvalues = [1, 2]\n\
         [[axis]]\nkey = \"soil.ground_stiffness\"\nvalues = [2.0e9, 3.0e9]\n"
    )
}

fn orchestrator(args: &[&std::ffi::OsStr], env: &[(&str, &str)]) -> Finished {
    start_with(args, env).finish(Duration::from_secs(600))
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Finished {
    let mut args: Vec<&std::ffi::OsStr> = vec!["sweep".as_ref(), file.as_os_str(), "--out".as_ref(), out.as_os_str()];
    args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
    orchestrator(&args, &[])
}

/// The table's rows without the columns that measure time (they differ between runs).
fn table(dir: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(dir.join("table.csv")).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&i| !header[i].contains("seconds") && !header[i].contains("memory")).collect();
    let mut rows = vec![keep.iter().map(|&i| header[i].clone()).collect()];
    rows.extend(r.records().map(|row| {
        let row = row.unwrap();
        keep.iter().map(|&i| row[i].to_string()).collect()
    }));
    rows
}

fn points(dir: &Path) -> Vec<PathBuf> {
    let mut p: Vec<PathBuf> = std::fs::read_dir(dir.join("points")).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_dir()).collect();
    p.sort();
    p
}

/// No process and no file of any run the points' logs name is left.
fn assert_points_clean(dir: &Path) {
    for p in points(dir) {
        let log = std::fs::read_to_string(p.join("log.txt")).unwrap_or_default();
        for pid in log.lines().filter(|l| l.contains("node started")).filter_map(|l| l.split("pid=").nth(1)?.split_whitespace().next()?.parse::<u32>().ok()) {
            assert!(!is_alive(pid), "node {pid} of {} is alive", p.display());
        }
        for run in log.lines().filter(|l| l.contains("run started")).filter_map(|l| l.split("run=").nth(1)) {
            let run = tttz_protocol::RunId::new(run.trim().chars().take_while(|c| c.is_ascii_alphanumeric()).collect::<String>()).unwrap();
            let left = tttz_protocol::cleanup::leftover_files(&run);
            assert!(left.is_empty(), "files of run {run} left: {left:?}");
        }
    }
}

#[test]
fn issue15_every_point_gives_what_its_scenario_gives_alone() {
    let s = Scratch::new("sweep-alone");
    let file = s.write("chains.toml", &chains_sweep(0.24));
    let out = s.dir.join("sweep");
    let f = sweep(&file, &out, &["-j", "2"]);
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    assert!(f.stdout.contains("4 points (4 run now, 0 finished before), 0 failed"), "{}", f.stdout);
    let rows = table(&out);
    assert_eq!(rows.len(), 5, "{rows:?}");
    for (k, point) in points(&out).iter().enumerate() {
        let alone = s.dir.join(format!("alone-{k}"));
        let r = orchestrator(&["run".as_ref(), point.join("scenario.toml").as_os_str(), "--out".as_ref(), alone.as_os_str()], &[]);
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        assert!(std::fs::read_to_string(point.join("windows.csv")).unwrap() == std::fs::read_to_string(alone.join("windows.csv")).unwrap(), "point {k}: windows.csv differs from the scenario run alone");
        for file in ["records/vehicle.parquet", "records/track.parquet", "records/soil.parquet", "interface.parquet"] {
            let (a, b) = (tttz_table::read(&point.join(file)).unwrap(), tttz_table::read(&alone.join(file)).unwrap());
            assert!(a == b, "point {k}: {file} differs from the scenario run alone");
        }
        let (a, b) = (read_summary(point), read_summary(&alone));
        assert_eq!(a["verification"], b["verification"], "point {k}");
        assert_eq!(a["n_tm"], b["n_tm"]);
    }
    // The axes reach the scenarios: N_TM of each point, and the coupled result changes with the
    // ground spring.
    let (n_tm, ground) = (rows[0].iter().position(|c| c == "run.n_tm").unwrap(), rows[0].iter().position(|c| c == "soil.ground_stiffness").unwrap());
    assert_eq!([&rows[1][n_tm], &rows[3][n_tm]], ["1", "2"]);
    assert_eq!([&rows[1][ground], &rows[2][ground]], ["2000000000.0", "3000000000.0"]);
    assert!(out.join("report/index.html").is_file() && out.join("table.json").is_file());
    let pngs = std::fs::read_dir(out.join("report")).unwrap().filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "png")).count();
    assert!(pngs >= 8, "{pngs} plots");
    assert_points_clean(&out);
}

#[test]
fn issue15_a_killed_sweep_resumes_to_the_same_table() {
    let s = Scratch::new("sweep-resume");
    // About 1.5 s a point (0.7 s at 2.4 s simulated since the links spin-wait): long enough to
    // be killed in the middle of one.
    let file = s.write("chains.toml", &chains_sweep(4.8));
    let reference = s.dir.join("reference");
    let f = sweep(&file, &reference, &["-j", "1"]);
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    let out = s.dir.join("killed");
    let mut running = start_with(&["sweep".as_ref(), file.as_os_str(), "--out".as_ref(), out.as_os_str(), "-j".as_ref(), "1".as_ref()], &[]);
    let deadline = Instant::now() + Duration::from_secs(120);
    while !out.join("points/0001/log.txt").is_file() {
        assert!(Instant::now() < deadline, "the second point did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(400));
    running.child.kill().unwrap();
    let killed = running.finish(Duration::from_secs(10));
    let tasks: Vec<u32> = killed.stderr.lines().filter(|l| l.contains("sweep point started")).filter_map(|l| l.split("pid=").nth(1)?.split_whitespace().next()?.parse().ok()).collect();
    assert_eq!(tasks.len(), 2, "{}", killed.stderr);
    // The point that ran is stopped (its orchestrator got SIGTERM) and leaves nothing behind.
    let deadline = Instant::now() + Duration::from_secs(20);
    let stopped = || std::fs::read_to_string(out.join("points/0001/log.txt")).unwrap_or_default().contains("interrupted by a signal");
    while !stopped() {
        assert!(Instant::now() < deadline, "the running point did not stop");
        std::thread::sleep(Duration::from_millis(50));
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while tasks.iter().any(|&p| is_alive(p)) {
        assert!(Instant::now() < deadline, "a point's orchestrator outlived the sweep");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(out.join("points/0000/point.json").is_file(), "the first point finished");
    assert!(!out.join("points/0001/point.json").is_file(), "the killed point is unfinished");
    assert_points_clean(&out);
    let f = sweep(&file, &out, &["-j", "1"]);
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    assert!(f.stdout.contains("(3 run now, 1 finished before)"), "{}", f.stdout);
    assert_eq!(table(&out), table(&reference));
    assert_points_clean(&out);
}

#[test]
fn issue15_slurm_tasks_collect_the_table_of_the_local_pool() {
    let s = Scratch::new("sweep-slurm");
    let file = s.write("chains.toml", &(chains_sweep(0.24) + "[slurm]\ntime = \"00:10:00\"\npartition = \"short\"\n"));
    let local = s.dir.join("local");
    assert_eq!(sweep(&file, &local, &[]).code, Some(0));
    let cluster = s.dir.join("cluster");
    let f = sweep(&file, &cluster, &["--slurm"]);
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    let script = cluster.join("slurm.sh");
    let text = std::fs::read_to_string(&script).unwrap();
    for line in ["#SBATCH --array=0-3", "#SBATCH --time=00:10:00", "#SBATCH --partition=short", "#SBATCH --mem=1G", "sweep-task"] {
        assert!(text.contains(line), "{line:?} missing:\n{text}");
    }
    let syntax = std::process::Command::new("bash").arg("-n").arg(&script).status().unwrap();
    assert!(syntax.success(), "bash -n {}", script.display());
    assert!(!cluster.join("points/0000/summary.json").exists(), "--slurm runs nothing");
    // Every task through the entry point the array runs, its index from SLURM_ARRAY_TASK_ID.
    for i in 0..4 {
        let task = orchestrator(&["sweep-task".as_ref(), cluster.as_os_str()], &[("SLURM_ARRAY_TASK_ID", &i.to_string())]);
        assert_eq!(task.code, Some(0), "task {i}: {}\n{}", task.stdout, task.stderr);
    }
    let c = orchestrator(&["sweep-collect".as_ref(), cluster.as_os_str()], &[]);
    assert_eq!(c.code, Some(0), "{}", c.stderr);
    assert_eq!(table(&cluster), table(&local));
    // Written again for a half-finished sweep, the array lists only what is left.
    std::fs::remove_file(cluster.join("points/0002/point.json")).unwrap();
    assert_eq!(sweep(&file, &cluster, &["--slurm"]).code, Some(0));
    assert!(std::fs::read_to_string(&script).unwrap().contains("#SBATCH --array=2\n"));
}

#[test]
fn issue15_bad_axes_are_refused_before_anything_runs() {
    let s = Scratch::new("sweep-bad");
    let cases = [
        ("[[axis]]\nkey = \"soil.ground_stifness\"\nvalues = [1.0e9]\n", "soil.ground_stifness"),
        ("[[axis]]\nkey = \"run.n_tm\"\nvalues = [\"two\"]\n", "axis `run.n_tm` = \"two\""),
        ("[[axis]]\nkey = \"run.n_tm\"\nvalues = []\n", "axis[0] (`run.n_tm`)"),
        ("[[axis]]\nkey = \"soil.masses\"\nvalues = [[-1.0, 2.0]]\n", "axis `soil.masses`"),
        ("[[axis]]\nkey = \"run.n_tm\"\nvalues = [1]\n[[axis]]\nkey = \"run.n_tm\"\nvalues = [2]\n", "axis[1] (`run.n_tm`)"),
        ("outputs = [\"settlment_a_mm\"]\n[[axis]]\nkey = \"run.n_tm\"\nvalues = [1]\n", "outputs[0]"),
    ];
    for (i, (axes, field)) in cases.iter().enumerate() {
        let file = s.write(&format!("bad{i}.toml"), &format!("base = \"chains\"\n{axes}"));
        let out = s.dir.join(format!("out{i}"));
        let f = sweep(&file, &out, &[]);
        assert_eq!(f.code, Some(2), "{field}: {}", f.stderr);
        assert!(f.stderr.contains(field), "{field} not named:\n{}", f.stderr);
        assert!(!out.exists(), "{field}: the sweep wrote {}", out.display());
        assert!(!f.stderr.contains("node set up"), "{field}: a node was set up:\n{}", f.stderr);
    }
}

#[test]
fn issue15_a_failing_point_is_recorded_and_the_others_run() {
    let s = Scratch::new("sweep-fail");
    // One iteration is too few for the track-soil interface: that point stops with an error.
    let file = s.write("fail.toml", "base = \"chains\"\n[[axis]]\nkey = \"coupling.track_soil.max_iterations\"\nvalues = [1, 100]\n");
    let out = s.dir.join("out");
    let f = sweep(&file, &out, &["-j", "1"]);
    assert_eq!(f.code, Some(1), "a failed point: exit 1\n{}\n{}", f.stdout, f.stderr);
    assert!(f.stdout.contains("1 failed"), "{}", f.stdout);
    let rows = table(&out);
    let status = rows[0].iter().position(|c| c == "status").unwrap();
    assert_eq!([&rows[1][status], &rows[2][status]], ["failed", "completed"]);
    let failed: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("points/0000/point.json")).unwrap()).unwrap();
    assert!(failed["error"].as_str().unwrap().contains("did not converge"), "{failed}");
    // What the failed point computed stays in its folder.
    assert_eq!(read_summary(&out.join("points/0000"))["status"], "failed");
}

/// A study's points: the jump-step outputs of their last jump step, as the study alone gives.
#[test]
fn issue15_study_points_collect_their_jump_step_outputs() {
    let s = Scratch::new("sweep-study");
    let file = s.write(
        "study.toml",
        "base = \"quick\"\n[set]\n\"study.max_jump_steps\" = 1\n[[axis]]\nkey = \"settlement.layers.subsoil.static_strength\"\nvalues = [50.0e3, 100.0e3]\n",
    );
    let out = s.dir.join("out");
    let f = sweep(&file, &out, &["-j", "1"]);
    assert_eq!(f.code, Some(0), "{}\n{}", f.stdout, f.stderr);
    let rows = table(&out);
    let col = |name: &str| rows[0].iter().position(|c| c == name).unwrap_or_else(|| panic!("{name} missing: {:?}", rows[0]));
    let a: Vec<f64> = rows[1..].iter().map(|r| r[col("settlement_a_mm")].parse().unwrap()).collect();
    let b: Vec<f64> = rows[1..].iter().map(|r| r[col("settlement_b_mm")].parse().unwrap()).collect();
    for (k, point) in points(&out).iter().enumerate() {
        let last = read_summary(point)["jump_steps"][0].clone();
        assert_eq!(last["settlement_a_mm"].as_f64().unwrap(), a[k]);
        assert_eq!(rows[k + 1][col("status")], "stopped", "one jump step of the study's many");
    }
    // A weaker subsoil settles more at B, where the subsoil is under the normal subgrade.
    assert!(b[0] > b[1] && a[0] >= a[1], "B {b:?}, A {a:?}");
}
