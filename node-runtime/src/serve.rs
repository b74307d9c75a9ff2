//! The node side of the protocol: hello, setup, then commands in `seq` order until shutdown.

use std::process::ExitCode;
use std::time::Duration;

use tttz_protocol::link::{self, Inbound, NodeEnd};
use tttz_protocol::{
    Command, ControlBody, ControlReply, NodeHello, ReplyBody, ReplyHeader, Role, RunId, PROTOCOL_VERSION,
};

use crate::solver::{check_finite, Factory, Solver};

/// How long a node blocks on its event at a time.
const TICK: Duration = Duration::from_millis(500);
/// How often the watchdog looks for a dead orchestrator.
const WATCH: Duration = Duration::from_millis(100);

static TERMINATE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_sigterm(_: libc::c_int) {
    TERMINATE.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// The orchestrator starts nodes with `PR_SET_PDEATHSIG = SIGTERM`. If it dies (even by
/// SIGKILL) nobody is left to remove the run's shared-memory files, so the node does: a
/// watchdog thread sees the signal (or the parent change), sweeps the run's files and exits,
/// whatever the main thread is busy with. Unlinking files other nodes still map is harmless.
fn watch_orchestrator(run: RunId, program: String) -> i32 {
    // SAFETY: the handler only stores an atomic flag.
    unsafe { libc::signal(libc::SIGTERM, on_sigterm as *const () as libc::sighandler_t) };
    let parent = unsafe { libc::getppid() };
    std::thread::spawn(move || loop {
        std::thread::sleep(WATCH);
        if orchestrator_gone(parent) {
            eprintln!("{program}: the orchestrator is gone or asked to stop; removing the run's shared-memory files");
            tttz_protocol::cleanup::remove_run_files(&run);
            std::process::exit(1);
        }
    });
    parent
}

fn orchestrator_gone(parent: i32) -> bool {
    let ppid = unsafe { libc::getppid() };
    ppid != parent || TERMINATE.load(std::sync::atomic::Ordering::SeqCst)
}

/// Command line of every node program (the orchestrator passes these).
#[derive(Debug, Clone, clap::Parser)]
#[command(about = "A tttz co-simulation node; started by the orchestrator, not by hand.")]
pub struct NodeArgs {
    /// Run identifier: selects the run's iceoryx2 services.
    #[arg(long)]
    pub run_id: String,
    /// Role to serve (defaults to the program's own role).
    #[arg(long)]
    pub role: Option<Role>,
}

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Protocol(#[from] tttz_protocol::ProtocolError),
    #[error(transparent)]
    Solver(#[from] crate::SolverError),
    #[error("{0}")]
    Sequence(String),
    /// The solver failed and the node has already sent the message (`ReplyBody::Error`), then
    /// handed over its records; it ends when told to.
    #[error("{0}")]
    Reported(String),
}

/// `main` of a node program: parse the arguments, serve, and turn failures into a message on
/// stderr and exit status 1.
pub fn run_node(default_role: Role, program: &str, factory: Factory) -> ExitCode {
    use clap::Parser;
    let args = NodeArgs::parse();
    init_tracing();
    let role = args.role.unwrap_or(default_role);
    match RunId::new(args.run_id.clone())
        .map_err(NodeError::from)
        .and_then(|run| serve(&run, role, program, factory, PROTOCOL_VERSION))
    {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{program} ({role} node): error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("TTTZ_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr())).try_init();
}

/// Serve one link until `Shutdown`. `protocol_version` is what the hello announces (only test
/// programs pass anything but [`PROTOCOL_VERSION`]).
pub fn serve(
    run: &RunId,
    role: Role,
    program: &str,
    factory: Factory,
    protocol_version: u32,
) -> Result<(), NodeError> {
    let node = link::create_node(run, Some(role))?;
    let mut end = NodeEnd::open(&node, run, role)?;
    // The orchestrator's `run.spin_wait` (protocol/src/link.rs: why).
    end.set_spin_wait(link::spin_wait_from_env());
    end.send_control(&ControlReply {
        seq: 0,
        body: ReplyBody::Hello(NodeHello {
            protocol_version,
            role,
            program: format!("{program} {}", env!("CARGO_PKG_VERSION")),
            pid: std::process::id(),
        }),
    })?;
    let parent = watch_orchestrator(run.clone(), program.to_string());
    let mut session = Session { end: &mut end, solver: None, output_len: 0, role, factory, trial_pending: false, failure: None };
    let result = session.run();
    if let Err(e) = &result {
        // Best effort: the orchestrator shows this message, naming the node.
        if !matches!(e, NodeError::Reported(_)) {
            let _ = session.end.send_control(&ControlReply { seq: 0, body: ReplyBody::Error(e.to_string()) });
        }
    }
    // The main thread may notice a dead orchestrator (a failing send) before the watchdog
    // does; whoever is first sweeps.
    drop(session);
    drop(end);
    drop(node);
    if orchestrator_gone(parent) {
        tttz_protocol::cleanup::remove_run_files(run);
    }
    result
}

struct Session<'a> {
    end: &'a mut NodeEnd,
    solver: Option<Box<dyn Solver>>,
    /// Length of the solver's output vector, fixed at setup.
    output_len: usize,
    role: Role,
    factory: Factory,
    trial_pending: bool,
    /// The solver failed in a command (reported with `ReplyBody::Error`): the node now answers
    /// only `Finish` (its committed records, so that what was computed before the fault is
    /// kept) and `Shutdown`.
    failure: Option<String>,
}

impl Session<'_> {
    fn run(&mut self) -> Result<(), NodeError> {
        loop {
            let Some(message) = self.end.next(TICK)? else { continue };
            match message {
                Inbound::Control(request) => {
                    let seq = request.seq;
                    if self.failure.is_some() && !matches!(request.body, ControlBody::Finish | ControlBody::Shutdown) {
                        return Err(NodeError::Sequence("a request other than Finish or Shutdown after the solver failed".into()));
                    }
                    let body = match request.body {
                        // A scenario error in Check or Setup is answered, not fatal: the
                        // orchestrator names the field and sends Shutdown.
                        ControlBody::Check(setup) => match self.factory.check(self.role, &setup) {
                            Ok(report) => ReplyBody::Checked(report),
                            Err(e) => invalid_or_fail(e)?,
                        },
                        ControlBody::Setup(setup) => match (self.factory.build)(self.role, &setup) {
                            Ok(solver) => {
                                let info = solver.info();
                                self.output_len = info.output_len();
                                self.solver = Some(solver);
                                ReplyBody::Ready(info)
                            }
                            Err(e) => invalid_or_fail(e)?,
                        },
                        ControlBody::Checkpoint => ReplyBody::Checkpoint(self.solver()?.checkpoint()?),
                        ControlBody::Restore(bytes) => {
                            self.solver()?.restore(&bytes)?;
                            ReplyBody::Restored
                        }
                        ControlBody::Finish => {
                            let mut records = self.solver()?.records();
                            records.peak_memory_bytes = tttz_numerics::memory::peak_resident().unwrap_or(0);
                            ReplyBody::Records(records)
                        }
                        ControlBody::Study(request) => ReplyBody::Study(self.solver()?.study(request)?),
                        ControlBody::Shutdown => {
                            self.end.send_control(&ControlReply { seq, body: ReplyBody::Bye })?;
                            return match self.failure.take() {
                                Some(message) => Err(NodeError::Reported(message)),
                                None => Ok(()),
                            };
                        }
                    };
                    self.end.send_control(&ControlReply { seq, body })?;
                }
                Inbound::Command(sample) => {
                    if self.failure.is_some() {
                        // Sent before the orchestrator saw the Error (the next trial after a
                        // failed Accept): dropped.
                        continue;
                    }
                    let mut handle = || -> Result<(), NodeError> {
                        let header = *sample.user_header();
                        match link::command_of(&header, self.role)? {
                            Command::Trial => {
                                let input = sample.payload();
                                check_finite("interface input", header.t, input)?;
                                let solver = self.solver.as_mut().ok_or_else(not_set_up)?;
                                let reply = ReplyHeader { seq: header.seq, step: header.step, t: header.t };
                                self.end
                                    .send_reply(reply, self.output_len, |out| {
                                        solver.trial(header.t, header.dt, input, out)?;
                                        check_finite("interface output", header.t, out)
                                    })?
                                    .map_err(NodeError::from)?;
                                self.trial_pending = true;
                            }
                            Command::Accept => {
                                if !self.trial_pending {
                                    return Err(NodeError::Sequence(format!(
                                        "accept at t = {} s without a trial to accept",
                                        header.t
                                    )));
                                }
                                self.solver()?.accept()?;
                                self.trial_pending = false;
                            }
                            Command::Commit => {
                                self.solver()?.commit()?;
                                self.trial_pending = false;
                            }
                            Command::Rollback => {
                                self.solver()?.rollback();
                                self.trial_pending = false;
                            }
                        }
                        Ok(())
                    };
                    match handle() {
                        // The solver's own failure: report it at once and keep the records for
                        // the orchestrator (PROTOCOL.md, "Faults").
                        Err(NodeError::Solver(e)) => {
                            let message = e.to_string();
                            self.end.send_control(&ControlReply { seq: 0, body: ReplyBody::Error(message.clone()) })?;
                            self.failure = Some(message);
                        }
                        other => other?,
                    }
                }
            }
        }
    }

    fn solver(&mut self) -> Result<&mut Box<dyn Solver>, NodeError> {
        self.solver.as_mut().ok_or_else(not_set_up)
    }
}

/// The `Invalid` answer to a scenario error; any other error ends the node.
fn invalid_or_fail(e: crate::SolverError) -> Result<ReplyBody, NodeError> {
    match e.field_error() {
        Some(invalid) => Ok(ReplyBody::Invalid(invalid)),
        None => Err(e.into()),
    }
}

fn not_set_up() -> NodeError {
    NodeError::Sequence("a command arrived before setup".into())
}
