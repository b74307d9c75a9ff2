//! The wire contract between the tttz orchestrator and its nodes.
//!
//! Every subsystem of the co-simulation (vehicle, track, soil, settlement) runs as its own
//! process and talks to the orchestrator over iceoryx2 shared memory. This crate is the single
//! place where that contract lives: the protocol version, the service names, the payload
//! layouts and the two ends of a link. `PROTOCOL.md` at the repository root is the prose
//! version of the same contract, for people writing a node in another language.
//!
//! The module tree follows the contract:
//! - [`role`]: which nodes exist.
//! - [`messages`]: hot-path headers (`#[repr(C)]`, zero-copy) and control messages (bincode).
//! - [`ports`]: the interface port names each role publishes and consumes.
//! - [`services`]: the per-run service names and iceoryx2 configuration.
//! - [`link`]: the orchestrator end and the node end of one orchestrator-node link.
//! - [`cleanup`]: removal of a run's shared-memory files, also after a crash.

pub mod cleanup;
pub mod link;
pub mod messages;
pub mod ports;
pub mod role;
pub mod services;

mod error;

pub use error::ProtocolError;
pub use messages::{
    CheckReport, Command, CommandHeader, ControlBody, ControlReply, ControlRequest, FieldError, NodeHello, NodeInfo,
    Cells, MixedCell, PortSpec, Records, ReplyBody, ReplyHeader, RestReport, Series, SettleReport, SettleRequest, Setup,
    StudyReply, StudyRequest,
};
pub use role::Role;
pub use services::RunId;

/// Version of the wire protocol. A node whose hello carries another version is refused.
///
/// Bump it whenever a header layout, a control message or the message order changes.
pub const PROTOCOL_VERSION: u32 = 10;
