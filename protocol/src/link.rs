//! The two ends of one orchestrator-node link.
//!
//! Six iceoryx2 services per link (see [`Channel`]). The orchestrator creates them before it
//! starts the node; the node opens them, creates its ports and announces itself with `Hello`.
//! A sender publishes and then notifies the peer's event; a receiver drains its subscribers,
//! looks again for up to its spin-wait budget (yielding the core between looks), and only then
//! blocks on its event listener with a timeout. Why the spin: a blocked receiver wakes through
//! the kernel (a datagram and a context switch): a round trip of 1,000 f64 each way took
//! 75 µs blocking against 6.6 µs spinning first on the 2-core machine (the `coupling_ipc`
//! bench), and a passage makes some 10⁵ round trips; the quick study's first two passages
//! took 7.8-9.2 s of windows blocking at once and 3.5-4.1 s with 0.5-1 ms of spinning on both
//! sides (and the same results), 3.0 s with every node in-process. The yield keeps a spinning
//! process from taking the core of a node that computes (spinning without it was slower than
//! blocking).

use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

use crate::messages::{self, Command, CommandHeader, ControlBody, ControlReply, ControlRequest, ReplyHeader};
use crate::services::{service_name, Channel};
use crate::{ProtocolError, Role, RunId};

pub type Ipc = ipc::Service;
pub type CommandSample = Sample<Ipc, [f64], CommandHeader>;
pub type ReplySample = Sample<Ipc, [f64], ReplyHeader>;

/// At most this many messages are in flight per channel: every `Trial` and control request is
/// answered before the next one is sent, and between two of them the orchestrator sends at most
/// one `Accept`/`Commit` and one `Rollback`.
const BUFFER: usize = 16;
/// First slice allocation; publishers grow by powers of two when a payload is larger.
const INITIAL_F64: usize = 1024;
const INITIAL_BYTES: usize = 64 * 1024;

/// The environment variable by which the orchestrator tells a node program its spin-wait
/// budget, in microseconds (scenario `run.spin_wait`); absent: 0, block at once. A node that
/// ignores it still speaks the protocol.
pub const SPIN_WAIT_ENV: &str = "TTTZ_SPIN_WAIT_US";

/// The spin-wait budget [`SPIN_WAIT_ENV`] gives this process (0 when absent or unreadable).
pub fn spin_wait_from_env() -> Duration {
    std::env::var(SPIN_WAIT_ENV).ok().and_then(|v| v.trim().parse::<u64>().ok()).map_or(Duration::ZERO, Duration::from_micros)
}

/// The builder of one pub-sub service of a link; both ends use it, so the quality of service
/// the orchestrator creates is exactly what the node asks for when it opens.
macro_rules! pubsub {
    ($node:expr, $run:expr, $role:expr, $channel:expr, $payload:ty) => {
        $node
            .service_builder(&service_name($run, $role, $channel))
            .publish_subscribe::<$payload>()
            .max_publishers(1)
            .max_subscribers(1)
            .max_nodes(2)
            .history_size(0)
            .subscriber_max_buffer_size(BUFFER)
            .subscriber_max_borrowed_samples(4)
            .enable_safe_overflow(false)
    };
}

macro_rules! ipc_try {
    ($role:expr, $what:literal, $e:expr) => {
        $e.map_err(|e| ProtocolError::ipc($role, $what, e))?
    };
}

/// Something the orchestrator received from a node.
pub enum Reply {
    Trial(ReplySample),
    Control(ControlReply),
}

/// The orchestrator's end of the link to one node.
pub struct OrchestratorEnd {
    role: Role,
    seq: u64,
    command: Publisher<Ipc, [f64], CommandHeader>,
    control: Publisher<Ipc, [u8], ()>,
    reply: Subscriber<Ipc, [f64], ReplyHeader>,
    control_reply: Subscriber<Ipc, [u8], ()>,
    wake_node: Notifier<Ipc>,
    woken: Listener<Ipc>,
    spin_wait: Duration,
}

impl OrchestratorEnd {
    /// Create the link's services and the orchestrator's ports. Fails if a service of the same
    /// run already exists.
    pub fn create(node: &Node<Ipc>, run: &RunId, role: Role) -> Result<Self, ProtocolError> {
        let command = ipc_try!(role, "creating the command service",
            pubsub!(node, run, role, Channel::Command, [f64]).user_header::<CommandHeader>().create());
        let control = ipc_try!(role, "creating the control service",
            pubsub!(node, run, role, Channel::Control, [u8]).create());
        let reply = ipc_try!(role, "creating the reply service",
            pubsub!(node, run, role, Channel::Reply, [f64]).user_header::<ReplyHeader>().create());
        let control_reply = ipc_try!(role, "creating the control reply service",
            pubsub!(node, run, role, Channel::ControlReply, [u8]).create());
        let wake_node = ipc_try!(role, "creating the wake-node event",
            node.service_builder(&service_name(run, role, Channel::WakeNode)).event().create());
        let woken = ipc_try!(role, "creating the wake-orchestrator event",
            node.service_builder(&service_name(run, role, Channel::WakeOrchestrator)).event().create());
        Ok(OrchestratorEnd {
            role,
            seq: 0,
            command: ipc_try!(role, "creating the command publisher",
                command.publisher_builder().initial_max_slice_len(INITIAL_F64)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo).create()),
            control: ipc_try!(role, "creating the control publisher",
                control.publisher_builder().initial_max_slice_len(INITIAL_BYTES)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo).create()),
            reply: ipc_try!(role, "creating the reply subscriber", reply.subscriber_builder().create()),
            control_reply: ipc_try!(role, "creating the control reply subscriber",
                control_reply.subscriber_builder().create()),
            wake_node: ipc_try!(role, "creating the wake-node notifier", wake_node.notifier_builder().create()),
            woken: ipc_try!(role, "creating the wake-orchestrator listener", woken.listener_builder().create()),
            spin_wait: Duration::ZERO,
        })
    }

    /// How long [`OrchestratorEnd::poll`] looks for a reply before it blocks.
    pub fn set_spin_wait(&mut self, spin_wait: Duration) {
        self.spin_wait = spin_wait;
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// Send a command; `input` is the payload (empty except for `Trial`). Returns its `seq`.
    pub fn send_command(
        &mut self,
        command: Command,
        step: u64,
        t: f64,
        dt: f64,
        input: &[f64],
    ) -> Result<u64, ProtocolError> {
        let role = self.role;
        self.seq += 1;
        let mut sample = ipc_try!(role, "loaning a command sample", self.command.loan_slice_uninit(input.len()));
        *sample.user_header_mut() = CommandHeader {
            seq: self.seq,
            command: command as u32,
            reserved: 0,
            step,
            t,
            dt,
        };
        let sample = sample.write_from_slice(input);
        ipc_try!(role, "sending a command", sample.send());
        ipc_try!(role, "waking the node", self.wake_node.notify());
        Ok(self.seq)
    }

    /// Send a control request. Returns its `seq`.
    pub fn send_control(&mut self, body: ControlBody) -> Result<u64, ProtocolError> {
        let role = self.role;
        self.seq += 1;
        let bytes = messages::encode(role, &ControlRequest { seq: self.seq, body })?;
        let sample = ipc_try!(role, "loaning a control sample", self.control.loan_slice_uninit(bytes.len()));
        let sample = sample.write_from_slice(&bytes);
        ipc_try!(role, "sending a control request", sample.send());
        ipc_try!(role, "waking the node", self.wake_node.notify());
        Ok(self.seq)
    }

    /// Wait up to `timeout` for the next message from the node. Control replies come first, so
    /// a node's `Error` is seen before anything else it may have left behind.
    pub fn poll(&self, timeout: Duration) -> Result<Option<Reply>, ProtocolError> {
        let role = self.role;
        let waiter = Waiter::new(timeout, self.spin_wait);
        loop {
            if let Some(sample) = ipc_try!(role, "receiving a control reply", self.control_reply.receive()) {
                return Ok(Some(Reply::Control(messages::decode(role, sample.payload())?)));
            }
            if let Some(sample) = ipc_try!(role, "receiving a reply", self.reply.receive()) {
                return Ok(Some(Reply::Trial(sample)));
            }
            if !waiter.wait(role, &self.woken, "waiting for the node")? {
                return Ok(None);
            }
        }
    }
}

/// Something a node received from the orchestrator, in `seq` order.
pub enum Inbound {
    Command(CommandSample),
    Control(ControlRequest),
}

/// A node's end of its link to the orchestrator.
pub struct NodeEnd {
    role: Role,
    next_seq: u64,
    command: Subscriber<Ipc, [f64], CommandHeader>,
    control: Subscriber<Ipc, [u8], ()>,
    reply: Publisher<Ipc, [f64], ReplyHeader>,
    control_reply: Publisher<Ipc, [u8], ()>,
    wake_orchestrator: Notifier<Ipc>,
    woken: Listener<Ipc>,
    pending_command: Option<CommandSample>,
    pending_control: Option<ControlRequest>,
    spin_wait: Duration,
}

impl NodeEnd {
    /// Open the services the orchestrator created for `role` and create the node's ports.
    pub fn open(node: &Node<Ipc>, run: &RunId, role: Role) -> Result<Self, ProtocolError> {
        let command = ipc_try!(role, "opening the command service",
            pubsub!(node, run, role, Channel::Command, [f64]).user_header::<CommandHeader>().open());
        let control = ipc_try!(role, "opening the control service",
            pubsub!(node, run, role, Channel::Control, [u8]).open());
        let reply = ipc_try!(role, "opening the reply service",
            pubsub!(node, run, role, Channel::Reply, [f64]).user_header::<ReplyHeader>().open());
        let control_reply = ipc_try!(role, "opening the control reply service",
            pubsub!(node, run, role, Channel::ControlReply, [u8]).open());
        let wake_node = ipc_try!(role, "opening the wake-node event",
            node.service_builder(&service_name(run, role, Channel::WakeNode)).event().open());
        let wake_orchestrator = ipc_try!(role, "opening the wake-orchestrator event",
            node.service_builder(&service_name(run, role, Channel::WakeOrchestrator)).event().open());
        Ok(NodeEnd {
            role,
            next_seq: 1,
            command: ipc_try!(role, "creating the command subscriber", command.subscriber_builder().create()),
            control: ipc_try!(role, "creating the control subscriber", control.subscriber_builder().create()),
            reply: ipc_try!(role, "creating the reply publisher",
                reply.publisher_builder().initial_max_slice_len(INITIAL_F64)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo).create()),
            control_reply: ipc_try!(role, "creating the control reply publisher",
                control_reply.publisher_builder().initial_max_slice_len(INITIAL_BYTES)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo).create()),
            wake_orchestrator: ipc_try!(role, "creating the wake-orchestrator notifier",
                wake_orchestrator.notifier_builder().create()),
            woken: ipc_try!(role, "creating the wake-node listener", wake_node.listener_builder().create()),
            pending_command: None,
            pending_control: None,
            spin_wait: Duration::ZERO,
        })
    }

    /// How long [`NodeEnd::next`] looks for a message before it blocks.
    pub fn set_spin_wait(&mut self, spin_wait: Duration) {
        self.spin_wait = spin_wait;
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// Send a control reply and wake the orchestrator.
    pub fn send_control(&self, reply: &ControlReply) -> Result<(), ProtocolError> {
        let role = self.role;
        let bytes = messages::encode(role, reply)?;
        let sample = ipc_try!(role, "loaning a control reply", self.control_reply.loan_slice_uninit(bytes.len()));
        let sample = sample.write_from_slice(&bytes);
        ipc_try!(role, "sending a control reply", sample.send());
        ipc_try!(role, "waking the orchestrator", self.wake_orchestrator.notify());
        Ok(())
    }

    /// Answer a trial: `fill` writes the output vector straight into shared memory. The reply
    /// is sent only if `fill` succeeds.
    pub fn send_reply<E>(
        &self,
        header: ReplyHeader,
        len: usize,
        fill: impl FnOnce(&mut [f64]) -> Result<(), E>,
    ) -> Result<Result<(), E>, ProtocolError> {
        let role = self.role;
        let sample = ipc_try!(role, "loaning a reply", self.reply.loan_slice_uninit(len));
        let mut sample = sample.write_from_fn(|_| 0.0);
        *sample.user_header_mut() = header;
        if let Err(e) = fill(sample.payload_mut()) {
            return Ok(Err(e));
        }
        ipc_try!(role, "sending a reply", sample.send());
        ipc_try!(role, "waking the orchestrator", self.wake_orchestrator.notify());
        Ok(Ok(()))
    }

    /// The next message in `seq` order, waiting up to `timeout`; `None` if nothing came.
    pub fn next(&mut self, timeout: Duration) -> Result<Option<Inbound>, ProtocolError> {
        let role = self.role;
        let waiter = Waiter::new(timeout, self.spin_wait);
        loop {
            if self.pending_command.is_none() {
                self.pending_command = ipc_try!(role, "receiving a command", self.command.receive());
            }
            if self.pending_control.is_none()
                && let Some(sample) = ipc_try!(role, "receiving a control request", self.control.receive())
            {
                self.pending_control = Some(messages::decode(role, sample.payload())?);
            }
            let want = self.next_seq;
            if self.pending_command.as_ref().is_some_and(|s| s.user_header().seq == want) {
                self.next_seq += 1;
                return Ok(self.pending_command.take().map(Inbound::Command));
            }
            if self.pending_control.as_ref().is_some_and(|c| c.seq == want) {
                self.next_seq += 1;
                return Ok(self.pending_control.take().map(Inbound::Control));
            }
            if self.pending_command.is_some() && self.pending_control.is_some() {
                return Err(ProtocolError::Unexpected {
                    role,
                    detail: format!("message {want} is missing from both channels"),
                });
            }
            if !waiter.wait(role, &self.woken, "waiting for the orchestrator")? {
                return Ok(None);
            }
        }
    }
}

/// The waits of one receive: spin (yielding) until the spin budget is spent, then block on
/// the event listener until the deadline.
struct Waiter {
    deadline: Instant,
    spin_until: Instant,
}

impl Waiter {
    fn new(timeout: Duration, spin_wait: Duration) -> Self {
        let now = Instant::now();
        Waiter { deadline: now + timeout, spin_until: now + spin_wait.min(timeout) }
    }

    /// Wait before the caller looks at its subscribers again; false once the deadline passed.
    fn wait(&self, role: Role, listener: &Listener<Ipc>, what: &'static str) -> Result<bool, ProtocolError> {
        let now = Instant::now();
        if now >= self.deadline {
            return Ok(false);
        }
        if now < self.spin_until {
            std::thread::yield_now();
        } else {
            wait(role, listener, self.deadline - now, what)?;
        }
        Ok(true)
    }
}

/// Block on an event listener; a signal that interrupts the wait counts as a wake-up (the
/// caller checks its own stop flags and deadlines).
fn wait(role: Role, listener: &Listener<Ipc>, timeout: Duration, what: &'static str) -> Result<(), ProtocolError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(ProtocolError::ipc(role, what, e)),
    }
}

/// A node process's iceoryx2 node, configured for the run (file prefix) and without iceoryx2's
/// own signal handlers: the orchestrator owns termination.
pub fn create_node(run: &RunId, role: Option<Role>) -> Result<Node<Ipc>, ProtocolError> {
    let name = format!("tttz-{}", role.map(Role::as_str).unwrap_or("orchestrator"));
    // The shared directories stay while this process may use them (crate::cleanup).
    crate::cleanup::hold_shared_dirs();
    NodeBuilder::new()
        .name(&NodeName::new(&name).expect("valid node name"))
        .config(&run.iceoryx2_config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| ProtocolError::ipc(role.unwrap_or(Role::Vehicle), "creating the iceoryx2 node", e))
}

/// Decode a command header's command field.
pub fn command_of(header: &CommandHeader, role: Role) -> Result<Command, ProtocolError> {
    Command::try_from(header.command).map_err(|c| ProtocolError::Unexpected {
        role,
        detail: format!("unknown command code {c}"),
    })
}
