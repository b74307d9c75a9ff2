//! Message layouts.
//!
//! Hot path (every time step): a `#[repr(C)]` header plus an `[f64]` slice, written and read in
//! place in shared memory. Control (setup, metadata, checkpoints, records, errors): serde types
//! encoded with bincode 2 (standard configuration) into an `[u8]` slice.
//!
//! Every message from the orchestrator to a node carries a sequence number `seq`, counted per
//! link from 1 across both the command and the control channel. A node processes messages in
//! `seq` order, so an unacknowledged `Commit` on the command channel can never be overtaken by a
//! `Finish` on the control channel.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::{ProtocolError, Role};

/// Header of a command (orchestrator -> node, hot path). The payload is the node's input
/// vector for `Trial` (laid out as the node's declared input ports) and empty otherwise.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("tttz::CommandHeader::v1")]
pub struct CommandHeader {
    pub seq: u64,
    /// A [`Command`] as `u32`.
    pub command: u32,
    pub reserved: u32,
    /// Index of the node's own time step this command concerns (0 is the initial state).
    pub step: u64,
    /// Time of the trial state, s.
    pub t: f64,
    /// Time step from the node's last accepted state to `t`, s.
    pub dt: f64,
}

/// Header of a trial reply (node -> orchestrator, hot path). The payload is the node's output
/// vector, laid out as its declared output ports.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("tttz::ReplyHeader::v1")]
pub struct ReplyHeader {
    /// The `seq` of the `Trial` this answers.
    pub seq: u64,
    pub step: u64,
    pub t: f64,
}

/// State transitions and the trial step. Only `Trial` is answered; the others are applied in
/// order and acknowledged implicitly by the next answered message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Command {
    /// Compute the state at `t` from the current state with the given interface input and
    /// answer with the interface output. May be repeated for the same `t`.
    Trial = 1,
    /// The last trial becomes the current state (a sub-step inside a coupling window).
    Accept = 2,
    /// The last trial, if one is pending, becomes the current state; the current state becomes
    /// the state to roll back to.
    Commit = 3,
    /// The current state goes back to the last committed one.
    Rollback = 4,
}

impl TryFrom<u32> for Command {
    type Error = u32;
    fn try_from(v: u32) -> Result<Self, u32> {
        Ok(match v {
            1 => Command::Trial,
            2 => Command::Accept,
            3 => Command::Commit,
            4 => Command::Rollback,
            other => return Err(other),
        })
    }
}

/// A control message from the orchestrator.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControlRequest {
    pub seq: u64,
    pub body: ControlBody,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum ControlBody {
    /// Build the model. Answered by `ReplyBody::Ready`.
    Setup(Setup),
    /// Serialise the committed state. Answered by `ReplyBody::Checkpoint`.
    Checkpoint,
    /// Replace the committed and current state. Answered by `ReplyBody::Restored`.
    Restore(Vec<u8>),
    /// Hand over the recorded time histories. Answered by `ReplyBody::Records`.
    Finish,
    /// A step of the jump-step study between passages (paper section 4.1), for the nodes that
    /// take part: answered by `ReplyBody::Study`, or `ReplyBody::Error` from a node that has
    /// no such step. Protocol version 2.
    Study(StudyRequest),
    /// Release everything and exit with status 0. Answered by `ReplyBody::Bye`.
    Shutdown,
    /// Parse and validate the section as `Setup` would, and estimate what the model needs,
    /// without building anything large (the orchestrator's `check`, and the first step of every
    /// run). Answered by `ReplyBody::Checked`, or `ReplyBody::Invalid` naming the field. The
    /// node then waits for `Setup` or `Shutdown`. Protocol version 4.
    Check(Setup),
}

/// What a node needs to build its model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Setup {
    /// The node's own time step, s (dt_R for vehicle and track, dt_Z for soil).
    pub dt: f64,
    /// Vehicle-track time step dt_R, s.
    pub dt_r: f64,
    /// Multi-time-step ratio N_TM = dt_Z / dt_R.
    pub n_tm: u32,
    /// Simulated duration, s.
    pub duration: f64,
    /// Name of the model inside the node program (e.g. `chain`, `crh2`, `hex8`).
    pub model: String,
    /// The node's section of the scenario, as TOML text (the node parses it and names fields in
    /// its errors).
    pub section: String,
    /// The scenario's `[interfaces]` section as TOML text: parameters that both sides of an
    /// interface need (coupling springs).
    pub interfaces: String,
    /// Output ports of the nodes set up before this one (order: vehicle, track, soil,
    /// settlement), with their geometry: how the track learns the number of wheels and the
    /// soil the track's support points.
    pub upstream: Vec<PortSpec>,
}

/// A control message from a node.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControlReply {
    /// The `seq` of the request this answers; 0 for the unsolicited `Hello`, and for an `Error`
    /// that is not tied to one request.
    pub seq: u64,
    pub body: ReplyBody,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum ReplyBody {
    /// First message of every node, sent as soon as its ports exist.
    Hello(NodeHello),
    Ready(NodeInfo),
    Checkpoint(Vec<u8>),
    Restored,
    Records(Records),
    Study(StudyReply),
    Bye,
    /// The node failed; it exits with a non-zero status right after sending this.
    Error(String),
    /// The answer to `Check`: the section is valid. Protocol version 4.
    Checked(CheckReport),
    /// The answer to `Check` or `Setup` when the scenario is at fault (a field the model cannot
    /// use, a model too large for the machine): the node stays in its loop and waits for
    /// `Shutdown`. Protocol version 4.
    Invalid(FieldError),
}

/// A scenario field a node refuses, and why (the orchestrator exits with status 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldError {
    /// Dotted path of the field in the scenario, starting with the node's section
    /// (`soil.geometry.x_max`, `vehicle.irregularity.path`).
    pub field: String,
    pub reason: String,
}

/// What a node found when it checked its section: the model's size and its ports, with the
/// geometry the downstream nodes need to check theirs (support points, cells).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckReport {
    pub model: String,
    /// Degrees of freedom the model will have.
    pub dofs: usize,
    /// Estimated peak resident memory of the node over its setup and run, bytes.
    pub memory_bytes: u64,
    /// Estimated setup time, s, where the model can tell (its largest cost: a factorisation).
    pub setup_seconds: Option<f64>,
    /// The ports `Ready` will declare, with the same geometry.
    pub inputs: Vec<PortSpec>,
    pub outputs: Vec<PortSpec>,
    /// Free-form facts for `orchestrator check` (mesh size, factor entries, ...).
    pub notes: Vec<String>,
    /// The keys of the scenario's `[interfaces]` section the model reads, or `None` if it
    /// cannot tell: a key no node reads is a typo the orchestrator refuses.
    pub interface_keys: Option<Vec<String>>,
}

impl CheckReport {
    /// The report with the `[interfaces]` keys the model reads.
    pub fn with_interface_keys(mut self, keys: Vec<String>) -> Self {
        self.interface_keys = Some(keys);
        self
    }

    /// The report of a model that is cheap to build: what its `Ready` says, with a memory
    /// estimate of the caller's.
    pub fn of_info(info: &NodeInfo, memory_bytes: u64) -> Self {
        CheckReport {
            model: info.model.clone(),
            dofs: info.dofs,
            memory_bytes,
            setup_seconds: None,
            inputs: info.inputs.clone(),
            outputs: info.outputs.clone(),
            notes: info.notes.clone(),
            interface_keys: None,
        }
    }
}

/// The version handshake.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NodeHello {
    pub protocol_version: u32,
    pub role: Role,
    /// Program name and version, for messages.
    pub program: String,
    pub pid: u32,
}

/// The jump-step study's requests between two passages.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum StudyRequest {
    /// To the settlement node after a passage: extract the load cycles of the passage from the
    /// deviator stresses it received, choose the jump step's number of cycles (Steps 3-4, Eq. 13)
    /// and add its plastic strain to the state (Checkpoint then saves it).
    Settle(SettleRequest),
    /// To the settlement node, after a `Settle` in the same run: the next jump step on the load
    /// cycles of that passage, no new passage (the study predicts the passages of jump steps
    /// that run at the cap, `[study] predicted_capped_steps`). Version 8.
    Resettle,
    /// To the track node: the soil surface settles by `settlement` (m, downward positive, one
    /// value per surface column at `columns`, (x, y) in m: the settlement node's
    /// [`SettleReport`]'s); the track samples it at its support points and finds its static
    /// equilibrium under its own weight on the settled surface with unilateral contact (Step 5).
    /// Version 9 (before: one value per support point, sampled by the orchestrator).
    RestOn { columns: Vec<[f64; 2]>, settlement: Vec<f64> },
}

impl StudyRequest {
    /// The step's name, for messages.
    pub fn name(&self) -> &'static str {
        match self {
            StudyRequest::Settle(_) => "settle",
            StudyRequest::Resettle => "resettle",
            StudyRequest::RestOn { .. } => "rest-on",
        }
    }
}

/// What the settlement node needs besides the stresses: where the wheels were when.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SettleRequest {
    /// Times of the committed soil steps, s.
    pub times: Vec<f64>,
    /// x of every wheelset at each of `times`, m: `times.len()` rows of `wheelsets` values.
    pub wheelset_x: Vec<f64>,
    pub wheelsets: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum StudyReply {
    Settled(SettleReport),
    Rested(RestReport),
}

/// One jump step of the settlement node.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct SettleReport {
    /// Load cycles of this jump step (ΔN_k) and in total after it (N_p(k)).
    pub cycles: u64,
    pub total_cycles: u64,
    /// The study has reached its total number of cycles.
    pub done: bool,
    /// Largest settlement increment of the step over the surface, m, and whether even one
    /// cycle exceeded the threshold.
    pub max_increment: f64,
    pub threshold_exceeded: bool,
    /// Load cycles the passage gave each element.
    pub cycles_per_passage: usize,
    /// Surface columns: (x, y), m; settlement per column, m; and per column and layer, m.
    pub columns: Vec<[f64; 2]>,
    pub settlement: Vec<f64>,
    pub layers: Vec<String>,
    pub layer_settlement: Vec<Vec<f64>>,
    /// Per element: accumulated plastic strain (-), the passage's representative cycle
    /// deviator stress (Pa) and its peak deviator stress over the passage (Pa).
    pub strain: Vec<f64>,
    pub stress: Vec<f64>,
    #[serde(default)]
    pub peak_stress: Vec<f64>,
    /// Per element, the passage's load-cycle amplitudes (Pa) that `stress` weighs with the
    /// element's Li-Selig m: `cycles_per_passage` per element, element after element, NaN where
    /// an element had fewer cycles; empty if the node does not tell (version 7). They let a
    /// calibration vary m without new dynamics.
    #[serde(default)]
    pub cycle_amplitudes: Vec<f64>,
}

/// The track at rest on the settled soil.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RestReport {
    /// x of the rail nodes, m, and each rail's deflection there relative to the track on the
    /// unsettled surface, m, downward positive: the settlement-induced irregularity.
    pub rail_x: Vec<f64>,
    pub rails: [Vec<f64>; 2],
    /// Per support point: the gap between baseplate and settled soil, m (0 where in contact).
    pub gaps: Vec<f64>,
    pub newton_iterations: usize,
}

/// Geometry of the volume cells (soil elements) behind a per-cell port: what the settlement
/// node needs for the layerwise summation over depth (Eq. 10a).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Cells {
    /// Height of each cell, m.
    pub heights: Vec<f64>,
    /// Each cell's material layer, an index into `layers` (names such as `surface`, `subsoil`).
    pub layer: Vec<u16>,
    pub layers: Vec<String>,
    /// Each cell's surface column, an index into `columns`: the column's (x, y) at the
    /// surface, m.
    pub column: Vec<u32>,
    pub columns: Vec<[f64; 2]>,
    /// The cells that lie in more than one layer, each with its layers' volume fractions (the
    /// soil's graded material assignment); a cell not listed lies wholly in its `layer`. Empty
    /// when the soil takes each cell's material at its centroid. Version 8.
    #[serde(default)]
    pub mixed: Vec<MixedCell>,
    /// The cells' corner nodes (x, y, z; m, z downward) and each cell's eight corners, indices
    /// into `nodes`: the top face (0-3) and the bottom face (4-7, corner i + 4 under corner i),
    /// for the results' mesh (ParaView files, depth lines). Both empty when
    /// the soil has no such mesh. Version 10.
    #[serde(default)]
    pub nodes: Vec<[f64; 3]>,
    #[serde(default)]
    pub hexahedra: Vec<[u32; 8]>,
}

/// A cell that several layers share: `layers[i]` (indices into `Cells.layers`) holds the
/// volume fraction `fractions[i]` of it; the fractions are positive and sum to 1.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MixedCell {
    pub cell: u32,
    pub layers: Vec<u16>,
    pub fractions: Vec<f64>,
}

/// One named segment of a node's input or output vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PortSpec {
    pub name: String,
    pub len: usize,
    /// Where each entry acts, m (x along the track, y lateral, z downward), for ports that live
    /// on a surface or line (interface nodes, wheels); empty otherwise. Used to build the
    /// coupling between meshes of different size.
    pub points: Vec<[f64; 3]>,
    /// Area each entry stands for, m² (support points), or empty.
    pub areas: Vec<f64>,
    /// For per-cell ports (`soil_deviator_stress`): the cells' geometry. Protocol version 2.
    #[serde(default)]
    pub cells: Option<Cells>,
    /// For support points: the area each stands for when in contact, m², voids included
    /// (a void's `areas` entry is 0); empty if not given. A soil can then keep one setup for
    /// every set of voids. Protocol version 3.
    #[serde(default)]
    pub support_areas: Vec<f64>,
}

impl PortSpec {
    /// A port without geometry.
    pub fn new(name: impl Into<String>, len: usize) -> Self {
        PortSpec { name: name.into(), len, points: Vec::new(), areas: Vec::new(), cells: None, support_areas: Vec::new() }
    }
}

/// Model metadata, sent once after setup.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NodeInfo {
    pub model: String,
    /// Degrees of freedom of the node's model.
    pub dofs: usize,
    /// Input ports in the order they are laid out in a `Trial` payload.
    pub inputs: Vec<PortSpec>,
    /// Output ports in the order they are laid out in a trial reply.
    pub outputs: Vec<PortSpec>,
    /// The output vector of the initial (committed) state, laid out as `outputs`: what the
    /// orchestrator feeds the partners before the first step.
    pub initial_output: Vec<f64>,
    /// Free-form facts for the run log (mesh size, element count, ...).
    pub notes: Vec<String>,
}

impl NodeInfo {
    pub fn input_len(&self) -> usize {
        self.inputs.iter().map(|p| p.len).sum()
    }
    pub fn output_len(&self) -> usize {
        self.outputs.iter().map(|p| p.len).sum()
    }
}

/// Time histories recorded by a node at its committed steps.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Records {
    /// Times of the recorded samples, s.
    pub time: Vec<f64>,
    pub series: Vec<Series>,
    /// The node process's peak resident memory when it hands over its records, bytes (0 if
    /// it cannot tell): what its `Check` estimated, measured. Protocol version 4.
    #[serde(default)]
    pub peak_memory_bytes: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Series {
    pub name: String,
    pub unit: String,
    /// One value per entry of `Records::time`.
    pub values: Vec<f64>,
}

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// Encode a control message.
pub fn encode<T: Serialize>(role: Role, value: &T) -> Result<Vec<u8>, ProtocolError> {
    bincode::serde::encode_to_vec(value, config()).map_err(|e| ProtocolError::Codec {
        role,
        detail: e.to_string(),
    })
}

/// Decode a control message.
pub fn decode<T: for<'de> Deserialize<'de>>(role: Role, bytes: &[u8]) -> Result<T, ProtocolError> {
    bincode::serde::decode_from_slice(bytes, config())
        .map(|(v, _)| v)
        .map_err(|e| ProtocolError::Codec {
            role,
            detail: e.to_string(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_messages_round_trip() {
        let req = ControlRequest {
            seq: 7,
            body: ControlBody::Setup(Setup {
                dt: 1e-4,
                dt_r: 1e-4,
                n_tm: 2,
                duration: 0.1,
                model: "chain".into(),
                section: "masses = [1.0]".into(),
                interfaces: String::new(),
                upstream: vec![],
            }),
        };
        let bytes = encode(Role::Soil, &req).unwrap();
        let back: ControlRequest = decode(Role::Soil, &bytes).unwrap();
        assert_eq!(back.seq, 7);
        match back.body {
            ControlBody::Setup(s) => {
                assert_eq!(s.n_tm, 2);
                assert_eq!(s.model, "chain");
            }
            other => panic!("wrong body {other:?}"),
        }
    }

    #[test]
    fn headers_have_fixed_layout() {
        // The layout is part of the contract (PROTOCOL.md): 40 and 24 bytes, 8-byte aligned.
        assert_eq!(std::mem::size_of::<CommandHeader>(), 40);
        assert_eq!(std::mem::size_of::<ReplyHeader>(), 24);
        assert_eq!(std::mem::align_of::<CommandHeader>(), 8);
    }

    #[test]
    fn unknown_command_is_rejected() {
        assert_eq!(Command::try_from(3), Ok(Command::Commit));
        assert_eq!(Command::try_from(9), Err(9));
    }
}
