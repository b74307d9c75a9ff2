//! Node processes: start, handshake, supervision, shutdown, and cleanup after any failure.
//!
//! Every wait for a node is bounded: the orchestrator blocks on the node's event for at most
//! [`TICK`], then checks whether the child has exited, whether the deadline has passed and
//! whether a signal asked it to stop. Children get `PR_SET_PDEATHSIG = SIGTERM`, so they stop
//! (and sweep the run's files) even if the orchestrator is killed itself; whatever a killed
//! node leaves in `/dev/shm` is swept by the run's file prefix when the [`Supervisor`] is
//! dropped.

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::prelude::Node;
use tttz_protocol::link::{self, Ipc, OrchestratorEnd, Reply};
use tttz_protocol::{
    cleanup, CheckReport, Command, ControlBody, FieldError, NodeInfo, Records, ReplyBody, Role, RunId, Setup, StudyReply, StudyRequest, PROTOCOL_VERSION,
};

use crate::error::RunError;
use crate::scenario::{NodeSpec, Program, ScenarioError};
use crate::subsystem::Subsystem;

/// Longest a wait blocks before it checks the child and the deadline.
const TICK: Duration = Duration::from_millis(50);
/// How long a node gets to leave after `Shutdown` or after it reported an error.
const GRACE: Duration = Duration::from_secs(2);
/// How long a node gets to hand over its records after a fault.
const SALVAGE: Duration = Duration::from_secs(10);

/// Set by the signal handler; every wait checks it.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Install the SIGINT/SIGTERM handler once per process.
pub fn install_signal_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst));
    });
}

/// One node process and its link.
pub struct ProcessNode {
    role: Role,
    program: String,
    child: Option<Child>,
    pid: u32,
    end: Option<OrchestratorEnd>,
    info: Option<NodeInfo>,
    timeout: Duration,
    output: Vec<f64>,
}

impl ProcessNode {
    fn end(&mut self) -> &mut OrchestratorEnd {
        self.end.as_mut().expect("the link lives as long as the node")
    }

    fn protocol(&self, source: tttz_protocol::ProtocolError) -> RunError {
        RunError::Protocol { role: self.role, source }
    }

    /// Wait for the answer to `seq` (0: the hello).
    fn wait(&mut self, seq: u64, during: &str, timeout: Duration) -> Result<Reply, RunError> {
        let deadline = Instant::now() + timeout;
        loop {
            if INTERRUPTED.load(Ordering::SeqCst) {
                return Err(RunError::Interrupted);
            }
            let now = Instant::now();
            let polled = self.end().poll(TICK.min(deadline.saturating_duration_since(now)));
            match polled.map_err(|e| self.protocol(e))? {
                Some(Reply::Control(reply)) => {
                    if let ReplyBody::Error(message) = reply.body {
                        // The node now waits for Finish (its records up to the fault) and
                        // Shutdown (PROTOCOL.md, "Faults"); the run's end reaps it.
                        return Err(RunError::NodeFailed {
                            role: self.role,
                            program: self.program.clone(),
                            during: during.to_string(),
                            message,
                        });
                    }
                    if reply.seq == seq {
                        return Ok(Reply::Control(reply));
                    }
                    return Err(self.protocol(tttz_protocol::ProtocolError::Unexpected {
                        role: self.role,
                        detail: format!("answer to message {} while waiting for {seq}", reply.seq),
                    }));
                }
                Some(Reply::Trial(sample)) => {
                    if sample.user_header().seq == seq {
                        return Ok(Reply::Trial(sample));
                    }
                    return Err(self.protocol(tttz_protocol::ProtocolError::Unexpected {
                        role: self.role,
                        detail: format!("trial reply {} while waiting for {seq}", sample.user_header().seq),
                    }));
                }
                None => {
                    if let Some(status) = self.exit_status() {
                        return Err(RunError::NodeExited {
                            role: self.role,
                            program: self.program.clone(),
                            pid: self.pid,
                            status,
                            during: during.to_string(),
                            message: self.last_words(),
                        });
                    }
                    if Instant::now() >= deadline {
                        self.kill();
                        return Err(RunError::NodeHung {
                            role: self.role,
                            program: self.program.clone(),
                            pid: self.pid,
                            timeout,
                            during: during.to_string(),
                        });
                    }
                }
            }
        }
    }

    /// An error message the node may have sent just before it died.
    fn last_words(&mut self) -> Option<String> {
        match self.end().poll(Duration::ZERO) {
            Ok(Some(Reply::Control(reply))) => match reply.body {
                ReplyBody::Error(m) => Some(m),
                _ => None,
            },
            _ => None,
        }
    }

    fn exit_status(&mut self) -> Option<String> {
        let child = self.child.as_mut()?;
        match child.try_wait() {
            Ok(Some(status)) => {
                self.child = None;
                Some(describe(status))
            }
            _ => None,
        }
    }

    fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// Give the child `grace` to exit by itself, then kill it.
    fn reap(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        while let Some(child) = self.child.as_mut() {
            match child.try_wait() {
                Ok(Some(_)) | Err(_) => self.child = None,
                Ok(None) if Instant::now() >= deadline => self.kill(),
                Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    }

    fn control(&mut self, body: ControlBody, during: &str, timeout: Duration) -> Result<ReplyBody, RunError> {
        let seq = self.end().send_control(body).map_err(|e| self.protocol(e))?;
        match self.wait(seq, during, timeout)? {
            Reply::Control(reply) => match reply.body {
                // The scenario is at fault: the node waits for Shutdown.
                ReplyBody::Invalid(FieldError { field, reason }) => {
                    self.shutdown();
                    Err(RunError::NodeInvalid { role: self.role, program: self.program.clone(), field, reason })
                }
                body => Ok(body),
            },
            Reply::Trial(_) => unreachable!("wait only returns a trial reply for a trial's seq"),
        }
    }

    fn send(&mut self, command: Command, step: u64, t: f64) -> Result<(), RunError> {
        self.end().send_command(command, step, t, 0.0, &[]).map(|_| ()).map_err(|e| self.protocol(e))
    }

    /// Ask the node to leave, then make sure it has.
    fn shutdown(&mut self) {
        if self.child.is_some() && self.end.is_some() {
            let _ = self.control(ControlBody::Shutdown, "shutting down", GRACE);
        }
        self.reap(GRACE);
    }
}

impl Subsystem for ProcessNode {
    fn role(&self) -> Role {
        self.role
    }

    fn info(&self) -> &NodeInfo {
        self.info.as_ref().expect("set up before use")
    }

    fn trial(&mut self, step: u64, t: f64, dt: f64, input: &[f64]) -> Result<&[f64], RunError> {
        let seq = self.end().send_command(Command::Trial, step, t, dt, input).map_err(|e| self.protocol(e))?;
        let timeout = self.timeout;
        match self.wait(seq, &format!("computing the trial step at t = {t:.6} s"), timeout)? {
            Reply::Trial(sample) => {
                self.output.clear();
                self.output.extend_from_slice(sample.payload());
            }
            Reply::Control(_) => unreachable!("a trial's seq is answered by a trial reply"),
        }
        Ok(&self.output)
    }

    fn accept(&mut self, step: u64, t: f64) -> Result<(), RunError> {
        self.send(Command::Accept, step, t)
    }

    fn commit(&mut self, step: u64, t: f64) -> Result<(), RunError> {
        self.send(Command::Commit, step, t)
    }

    fn rollback(&mut self, step: u64, t: f64) -> Result<(), RunError> {
        self.send(Command::Rollback, step, t)
    }

    fn checkpoint(&mut self) -> Result<Vec<u8>, RunError> {
        match self.control(ControlBody::Checkpoint, "writing a checkpoint", self.timeout)? {
            ReplyBody::Checkpoint(bytes) => Ok(bytes),
            other => Err(unexpected(self.role, "Checkpoint", &other)),
        }
    }

    fn restore(&mut self, bytes: Vec<u8>) -> Result<(), RunError> {
        match self.control(ControlBody::Restore(bytes), "restoring a checkpoint", self.timeout)? {
            ReplyBody::Restored => Ok(()),
            other => Err(unexpected(self.role, "Restored", &other)),
        }
    }

    fn finish(&mut self) -> Result<Records, RunError> {
        match self.control(ControlBody::Finish, "handing over its records", self.timeout)? {
            ReplyBody::Records(records) => Ok(records),
            other => Err(unexpected(self.role, "Records", &other)),
        }
    }

    fn salvage(&mut self) -> Option<Records> {
        if self.child.is_none() || self.end.is_none() || self.exit_status().is_some() {
            return None;
        }
        match self.control(ControlBody::Finish, "handing over its records after the fault", SALVAGE) {
            Ok(ReplyBody::Records(records)) => Some(records),
            _ => None,
        }
    }

    fn study(&mut self, request: StudyRequest) -> Result<StudyReply, RunError> {
        match self.control(ControlBody::Study(request), "a jump-step study request", self.timeout)? {
            ReplyBody::Study(reply) => Ok(reply),
            other => Err(unexpected(self.role, "Study", &other)),
        }
    }
}

impl Drop for ProcessNode {
    fn drop(&mut self) {
        self.kill();
    }
}

fn unexpected(role: Role, wanted: &str, got: &ReplyBody) -> RunError {
    RunError::Protocol {
        role,
        source: tttz_protocol::ProtocolError::Unexpected {
            role,
            detail: format!("expected {wanted}, got {}", reply_name(got)),
        },
    }
}

fn unexpected_trial(role: Role, wanted: &str) -> RunError {
    RunError::Protocol { role, source: tttz_protocol::ProtocolError::Unexpected { role, detail: format!("expected {wanted}, got a trial reply") } }
}

fn reply_name(body: &ReplyBody) -> &'static str {
    match body {
        ReplyBody::Hello(_) => "Hello",
        ReplyBody::Ready(_) => "Ready",
        ReplyBody::Checkpoint(_) => "Checkpoint",
        ReplyBody::Restored => "Restored",
        ReplyBody::Records(_) => "Records",
        ReplyBody::Study(_) => "Study",
        ReplyBody::Bye => "Bye",
        ReplyBody::Error(_) => "Error",
        ReplyBody::Checked(_) => "Checked",
        ReplyBody::Invalid(_) => "Invalid",
    }
}

fn describe(status: std::process::ExitStatus) -> String {
    if let Some(signal) = status.signal() {
        let name = match signal {
            libc::SIGKILL => " (SIGKILL)",
            libc::SIGTERM => " (SIGTERM)",
            libc::SIGSEGV => " (SIGSEGV)",
            libc::SIGABRT => " (SIGABRT)",
            libc::SIGINT => " (SIGINT)",
            _ => "",
        };
        format!("was killed by signal {signal}{name}")
    } else {
        format!("exited with status {}", status.code().unwrap_or(-1))
    }
}

/// All node processes of one run and the run's iceoryx2 resources.
pub struct Supervisor {
    run: RunId,
    nodes: Vec<ProcessNode>,
    iox: Option<Node<Ipc>>,
    /// `orchestrator reap <run>`: removes the run's files once this process is gone, however it
    /// goes. The nodes do that too when the orchestrator dies, but a SIGKILL between creating
    /// the run's services and starting its nodes (between two passages of a study) leaves no
    /// node to do it. It reads its stdin (our pipe) to the end, which comes when we exit.
    reaper: Option<Child>,
}

/// Start the reaper of `run` (None, with a warning, if the orchestrator binary is not found).
fn spawn_reaper(run: &RunId) -> Option<Child> {
    let exe = resolve_program(&Program::Sibling("orchestrator"), Path::new("."))
        .map_err(|e| tracing::warn!(%e, "no reaper for the run's files"))
        .ok()?;
    let mut command = std::process::Command::new(exe);
    command.arg("reap").arg(run.as_str()).stdin(Stdio::piped()).stdout(Stdio::null()).stderr(Stdio::null());
    // SAFETY: setpgid is async-signal-safe. Its own process group: a terminal's Ctrl-C must not
    // take it down before the orchestrator has stopped.
    unsafe {
        command.pre_exec(|| {
            libc::setpgid(0, 0);
            Ok(())
        });
    }
    command.spawn().map_err(|e| tracing::warn!(%e, "no reaper for the run's files")).ok()
}

/// What `orchestrator reap RUN` does: wait for the end of stdin, then remove the run's files.
pub fn reap(run: &RunId) {
    let _ = std::io::copy(&mut std::io::stdin().lock(), &mut std::io::sink());
    cleanup::remove_run_files(run);
    // It makes no iceoryx2 node, so it holds nothing and has no exit hook of its own.
    cleanup::release_and_remove_shared_dirs();
}

impl Supervisor {
    pub fn new(run: RunId) -> Result<Self, RunError> {
        install_signal_handler();
        for orphan in tttz_protocol::cleanup::remove_orphaned_runs(Duration::from_secs(30)) {
            tracing::warn!(run = %orphan, "removed the iceoryx2 files of an earlier run that no process owns");
        }
        tracing::info!(run = %run, "run started");
        let reaper = spawn_reaper(&run);
        let iox = link::create_node(&run, None).map_err(|source| RunError::Protocol { role: Role::Track, source })?;
        Ok(Supervisor { run, nodes: Vec::new(), iox: Some(iox), reaper })
    }

    pub fn run_id(&self) -> &RunId {
        &self.run
    }

    /// Create the node's services, start its program and check its hello.
    /// `spin_wait`: how long both ends of the link look for a message before they block
    /// (scenario `run.spin_wait`; the node learns it from [`link::SPIN_WAIT_ENV`]).
    pub fn spawn(&mut self, spec: &NodeSpec, base_dir: &Path, startup_timeout: Duration, node_timeout: Duration, spin_wait: Duration) -> Result<(), RunError> {
        let role = spec.role;
        let path = resolve_program(&spec.program, base_dir).map_err(|reason| ScenarioError { field: format!("{role}.program"), reason })?;
        let program = path.display().to_string();
        let iox = self.iox.as_ref().expect("alive until drop");
        let mut end = OrchestratorEnd::create(iox, &self.run, role).map_err(|source| RunError::Protocol { role, source })?;
        end.set_spin_wait(spin_wait);
        let mut command = std::process::Command::new(&path);
        command
            .arg("--run-id")
            .arg(self.run.as_str())
            .arg("--role")
            .arg(role.as_str())
            .env(link::SPIN_WAIT_ENV, spin_wait.as_micros().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::inherit())
            .stderr(Stdio::inherit());
        // SAFETY: prctl and setpgid are async-signal-safe; the closure allocates nothing.
        // The node dies with the orchestrator (and sweeps the run's files, see tttz-node), and
        // has its own process group so a terminal's Ctrl-C reaches only the orchestrator,
        // which then stops the nodes in order.
        unsafe {
            command.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                libc::setpgid(0, 0);
                Ok(())
            });
        }
        let child = command
            .spawn()
            .map_err(|e| RunError::NodeStart { role, program: program.clone(), reason: e.to_string() })?;
        tracing::info!(%role, pid = child.id(), %program, "node started");
        self.nodes.push(ProcessNode {
            role,
            program: program.clone(),
            pid: child.id(),
            child: Some(child),
            end: Some(end),
            info: None,
            timeout: node_timeout,
            output: Vec::new(),
        });
        let node = self.nodes.last_mut().expect("just pushed");
        let hello = match node.wait(0, "starting up", startup_timeout)? {
            Reply::Control(tttz_protocol::ControlReply { body: ReplyBody::Hello(h), .. }) => h,
            Reply::Control(other) => return Err(unexpected(role, "Hello", &other.body)),
            Reply::Trial(_) => return Err(unexpected_trial(role, "Hello")),
        };
        if hello.protocol_version != PROTOCOL_VERSION {
            node.shutdown();
            return Err(RunError::ProtocolMismatch {
                role,
                program,
                theirs: hello.protocol_version,
                ours: PROTOCOL_VERSION,
            });
        }
        if hello.role != role {
            node.shutdown();
            return Err(RunError::WrongRole { role, program, announced: hello.role });
        }
        Ok(())
    }

    fn node(&mut self, role: Role) -> &mut ProcessNode {
        self.nodes.iter_mut().find(|n| n.role == role).expect("spawned before it is checked or set up")
    }

    /// The node checks its section (`Check`): its size and ports, or the field it refuses.
    pub fn check(&mut self, role: Role, setup: &Setup) -> Result<CheckReport, RunError> {
        let node = self.node(role);
        let timeout = node.timeout;
        match node.control(ControlBody::Check(setup.clone()), "checking its section", timeout)? {
            ReplyBody::Checked(report) => Ok(report),
            other => Err(unexpected(role, "Checked", &other)),
        }
    }

    /// Set the node up (`Setup`); it answers with its ports.
    pub fn setup(&mut self, role: Role, setup: &Setup) -> Result<NodeInfo, RunError> {
        let node = self.node(role);
        let timeout = node.timeout;
        match node.control(ControlBody::Setup(setup.clone()), "setting up its model", timeout)? {
            ReplyBody::Ready(info) => {
                tracing::info!(%role, dofs = info.dofs, "node set up");
                node.output = vec![0.0; info.output_len()];
                node.info = Some(info.clone());
                Ok(info)
            }
            other => Err(unexpected(role, "Ready", &other)),
        }
    }

    pub fn nodes_mut(&mut self) -> impl Iterator<Item = &mut ProcessNode> {
        self.nodes.iter_mut()
    }

    /// Pids of the running children (for logs and tests).
    pub fn pids(&self) -> Vec<(Role, u32)> {
        self.nodes.iter().filter(|n| n.child.is_some()).map(|n| (n.role, n.pid)).collect()
    }

    /// Orderly end: every node gets `Shutdown` and time to leave.
    pub fn shutdown(mut self) {
        for node in &mut self.nodes {
            node.shutdown();
        }
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        // Children first (killed if still alive), then our own ports, then whatever is left.
        for node in &mut self.nodes {
            node.kill();
        }
        self.nodes.clear();
        self.iox = None;
        let removed = cleanup::remove_run_files(&self.run);
        if removed > 0 {
            tracing::debug!(removed, run = %self.run, "swept leftover iceoryx2 files");
        }
        if let Some(mut reaper) = self.reaper.take() {
            drop(reaper.stdin.take());
            let _ = reaper.wait();
        }
    }
}

/// The program as the scenario names it, for messages.
pub fn program_label(program: &Program) -> String {
    match program {
        Program::Sibling(name) => (*name).to_string(),
        Program::Named(name) => name.clone(),
    }
}

/// Where a node's program is: the sibling of this executable, a path relative to the scenario
/// file, or a name looked up on PATH.
pub fn resolve_program(program: &Program, base_dir: &Path) -> Result<PathBuf, String> {
    let check = |p: PathBuf| -> Result<PathBuf, String> {
        if !p.is_file() {
            return Err(format!("{} does not exist", p.display()));
        }
        if !is_executable(&p) {
            return Err(format!("{} is not executable (chmod +x)", p.display()));
        }
        Ok(p)
    };
    match program {
        Program::Sibling(name) => {
            let exe = std::env::current_exe().map_err(|e| format!("cannot locate the orchestrator: {e}"))?;
            let dir = exe.parent().ok_or("the orchestrator has no directory")?;
            // Test and bench binaries live one level down, in target/<profile>/deps.
            let candidates = [dir.join(name), dir.parent().map(|d| d.join(name)).unwrap_or_default()];
            candidates
                .iter()
                .find(|p| p.is_file())
                .cloned()
                .ok_or_else(|| format!("{} does not exist (build the workspace: cargo build --release)", candidates[0].display()))
        }
        Program::Named(name) if name.contains('/') => {
            let p = Path::new(name);
            check(if p.is_absolute() { p.to_path_buf() } else { base_dir.join(p) })
        }
        Program::Named(name) => std::env::var_os("PATH")
            .and_then(|paths| std::env::split_paths(&paths).map(|d| d.join(name)).find(|p| p.is_file() && is_executable(p)))
            .ok_or_else(|| format!("no executable program `{name}` on PATH")),
    }
}

/// Someone may execute the file.
fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.permissions().mode() & 0o111 != 0)
}
