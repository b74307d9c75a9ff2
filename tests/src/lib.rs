//! Test harness: runs the built `orchestrator` (which starts the node binaries) in a scratch
//! folder per test, with a deadline, and reads what it wrote.
//!
//! The binaries are found next to the test executable's `target/<profile>/` folder; build the
//! workspace first (`cargo build --release`, which the README's test command does).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// `target/<profile>/`, where cargo puts the workspace's binaries.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("deps folder");
    deps.parent().expect("profile folder").to_path_buf()
}

pub fn binary(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(p.is_file(), "{} is missing: build the workspace first (cargo build --release)", p.display());
    p
}

/// A scratch folder for one test, removed when the test passes.
pub struct Scratch {
    pub dir: PathBuf,
}

impl Scratch {
    pub fn new(name: &str) -> Self {
        let dir = bin_dir().join("test-scratch").join(format!("{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch folder");
        Scratch { dir }
    }

    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.join(name);
        std::fs::write(&p, text).expect("write scratch file");
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A running orchestrator whose stderr is collected line by line.
pub struct Running {
    pub child: Child,
    lines: mpsc::Receiver<String>,
    pub stderr: Vec<String>,
    pub started: Instant,
}

/// What a finished orchestrator left.
#[derive(Debug)]
pub struct Finished {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub elapsed: Duration,
    /// Run id and node pids, from the orchestrator's info log.
    pub run_id: Option<String>,
    pub pids: Vec<u32>,
}

/// Start `orchestrator run <scenario> --out <out>` with info logging (for pids and run id).
pub fn start(scenario: &Path, out: &Path, env: &[(&str, &str)]) -> Running {
    start_with(&["run".as_ref(), scenario.as_os_str(), "--out".as_ref(), out.as_os_str()], env)
}

/// Start the orchestrator with any arguments.
pub fn start_with(args: &[&std::ffi::OsStr], env: &[(&str, &str)]) -> Running {
    let mut cmd = Command::new(binary("orchestrator"));
    cmd.args(args);
    cmd.env("TTTZ_LOG", "orchestrator=info");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
    let mut child = cmd.spawn().expect("start orchestrator");
    let stderr = child.stderr.take().expect("piped stderr");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    Running { child, lines: rx, stderr: Vec::new(), started: Instant::now() }
}

impl Running {
    /// Wait until a stderr line contains `needle` (or the deadline passes).
    pub fn wait_for_line(&mut self, needle: &str, timeout: Duration) -> Option<String> {
        let deadline = Instant::now() + timeout;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.stderr.push(line.clone());
                    if line.contains(needle) {
                        return Some(line);
                    }
                }
                Err(_) => return None,
            }
        }
        None
    }

    /// Wait for the exit (killing the orchestrator after `timeout`).
    pub fn finish(mut self, timeout: Duration) -> Finished {
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                break Some(s);
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let elapsed = self.started.elapsed();
        // Drain what is left of stderr.
        while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(500)) {
            self.stderr.push(line);
        }
        let mut stdout = String::new();
        if let Some(mut out) = self.child.stdout.take() {
            use std::io::Read;
            let _ = out.read_to_string(&mut stdout);
        }
        let stderr = self.stderr.join("\n");
        assert!(status.is_some(), "orchestrator did not finish within {timeout:?}; stderr:\n{stderr}");
        Finished {
            code: status.and_then(|s| s.code()),
            stdout,
            run_id: field_after(&stderr, "run="),
            pids: stderr.lines().filter(|l| l.contains("node started")).filter_map(|l| field_after(l, "pid=")).filter_map(|p| p.parse().ok()).collect(),
            stderr,
            elapsed,
        }
    }
}

fn field_after(text: &str, key: &str) -> Option<String> {
    let i = text.find(key)? + key.len();
    Some(text[i..].chars().take_while(|c| c.is_ascii_alphanumeric()).collect())
}

/// Run a scenario to the end.
pub fn run(scenario: &Path, out: &Path) -> Finished {
    start(scenario, out, &[]).finish(Duration::from_secs(300))
}

/// A process that exists and is not a zombie.
pub fn is_alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).map(|s| !s.contains(") Z ")).unwrap_or(false)
}

/// No process and no iceoryx2 file of the run is left.
pub fn assert_clean(f: &Finished) {
    for pid in &f.pids {
        assert!(!is_alive(*pid), "node process {pid} is still alive; stderr:\n{}", f.stderr);
    }
    let run = f.run_id.as_ref().unwrap_or_else(|| panic!("no run id in the log:\n{}", f.stderr));
    let run = tttz_protocol::RunId::new(run.clone()).expect("run id");
    let left = tttz_protocol::cleanup::leftover_files(&run);
    assert!(left.is_empty(), "files of run {run} left behind: {left:?}");
}

/// Like [`assert_clean`] for a run of several process graphs (a study starts one per passage):
/// no node of any of them alive, no file of any run id in the log left.
pub fn assert_all_clean(f: &Finished) {
    for pid in &f.pids {
        assert!(!is_alive(*pid), "node process {pid} is still alive; stderr:\n{}", f.stderr);
    }
    let runs: Vec<String> = f.stderr.lines().filter(|l| l.contains("run started")).filter_map(|l| field_after(l, "run=")).collect();
    assert!(!runs.is_empty(), "no run id in the log:\n{}", f.stderr);
    for run in runs {
        let run = tttz_protocol::RunId::new(run).expect("run id");
        let left = tttz_protocol::cleanup::leftover_files(&run);
        assert!(left.is_empty(), "files of run {run} left behind: {left:?}");
    }
}

/// `records/<role>.parquet` as (time, columns).
pub fn read_records(dir: &Path, role: &str) -> (Vec<f64>, Vec<Vec<f64>>) {
    let Records { t, columns, .. } = Records::read(dir, role);
    (t, columns)
}

/// `records/<role>.parquet` with its column names (the time column left out).
pub struct Records {
    pub t: Vec<f64>,
    pub names: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Records {
    pub fn read(dir: &Path, role: &str) -> Self {
        let path = dir.join("records").join(format!("{role}.parquet"));
        let table = tttz_table::read(&path).unwrap_or_else(|e| panic!("{e}"));
        let mut names = table.names.into_iter();
        let mut columns = table.columns.into_iter();
        assert_eq!(names.next().as_deref(), Some("t_s"), "{}: the first column is the time", path.display());
        let t = columns.next().unwrap_or_default();
        Records { t, names: names.collect(), columns: columns.collect() }
    }

    /// The columns whose name passes `pick`, cloned.
    pub fn matching(&self, pick: impl Fn(&str) -> bool) -> Vec<Vec<f64>> {
        self.names.iter().zip(&self.columns).filter(|(n, _)| pick(n)).map(|(_, c)| c.clone()).collect()
    }

    /// The vertical wheel-rail forces, N, of any CRH2 model (`wheel<i>_<side>_force_N`).
    pub fn wheel_forces(&self) -> Vec<Vec<f64>> {
        let forces = self.matching(|n| n.starts_with("wheel") && (n.ends_with("_left_force_N") || n.ends_with("_right_force_N")));
        assert!(!forces.is_empty(), "no wheel force columns in {:?}", self.names);
        forces
    }
}

pub fn read_summary(dir: &Path) -> serde_json::Value {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("summary.json parses")
}
