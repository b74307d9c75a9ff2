//! Everything that ends a run, each naming the node, field or instant it concerns.

use std::path::PathBuf;
use std::time::Duration;

use tttz_protocol::Role;

use crate::scenario::ScenarioError;

/// What ends a run. [`RunError::exit_code`] tells the scenario's faults (status 2) from the
/// run's (status 1) by variant.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A field of the scenario file, or of how its nodes fit together (exit status 2).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A node refused a field of its section in `Check` or `Setup` (exit status 2).
    #[error("scenario field `{field}`: {reason} (the {role} node, `{program}`)")]
    NodeInvalid { role: Role, program: String, field: String, reason: String },
    #[error("{role} node: cannot start `{program}`: {reason}")]
    NodeStart { role: Role, program: String, reason: String },
    #[error("{role} node (`{program}`, pid {pid}) {status} while {during}{}", node_said(.message))]
    NodeExited { role: Role, program: String, pid: u32, status: String, during: String, message: Option<String> },
    #[error("{role} node (`{program}`, pid {pid}) did not answer within {timeout:?} while {during}; it was killed")]
    NodeHung { role: Role, program: String, pid: u32, timeout: Duration, during: String },
    #[error("{role} node (`{program}`) failed while {during}: {message}")]
    NodeFailed { role: Role, program: String, during: String, message: String },
    #[error("{role} node (`{program}`) speaks protocol version {theirs}; this orchestrator speaks version {ours}")]
    ProtocolMismatch { role: Role, program: String, theirs: u32, ours: u32 },
    #[error("{role} node (`{program}`) announced itself as the {announced} node")]
    WrongRole { role: Role, program: String, announced: Role },
    #[error("{role} node: {source}")]
    Protocol { role: Role, #[source] source: tttz_protocol::ProtocolError },
    #[error("the {interface} interface did not converge at t = {t:.6} s after {iterations} iterations: residual {residual:.3e} (relative {relative:.3e})")]
    NotConverged { interface: &'static str, t: f64, iterations: usize, residual: f64, relative: f64 },
    #[error("interrupted by a signal")]
    Interrupted,
    #[error("{}: {source}", .path.display())]
    Io { path: PathBuf, #[source] source: std::io::Error },
    /// A file the orchestrator reads back (a study's checkpoint, a CSV, summary.json) is not
    /// what it wrote.
    #[error("{}: {reason}", .path.display())]
    Malformed { path: PathBuf, reason: String },
    #[error("{}: {source}", .path.display())]
    Csv { path: PathBuf, #[source] source: csv::Error },
    #[error("the report: {0}")]
    Report(#[from] tttz_report::ReportError),
    #[error("{0}")]
    Table(#[from] tttz_table::TableError),
    /// A point of a sweep refused by its check: the axis value (or the point) it concerns.
    #[error("sweep {what}: {source}")]
    SweepPoint { what: String, #[source] source: Box<RunError> },
    /// A calibration's parameter or target refused: what it concerns (`parameter `key` = v`).
    #[error("calibration {what}: {source}")]
    Calibration { what: String, #[source] source: Box<RunError> },
    /// A node (in this process) failed.
    #[error("{role} node: {source}")]
    Solver { role: Role, #[source] source: tttz_node::SolverError },
}

fn node_said(message: &Option<String>) -> String {
    match message {
        Some(m) => format!("; it said: {m}"),
        None => String::new(),
    }
}

impl RunError {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        RunError::Io { path: path.into(), source }
    }

    pub fn malformed(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        RunError::Malformed { path: path.into(), reason: reason.into() }
    }

    /// The scenario is at fault (a field, a node's section, how the nodes fit together).
    pub fn is_scenario_error(&self) -> bool {
        match self {
            RunError::Scenario(_) | RunError::NodeInvalid { .. } => true,
            RunError::SweepPoint { source, .. } | RunError::Calibration { source, .. } => source.is_scenario_error(),
            RunError::Solver { source, .. } => source.is_scenario_error(),
            _ => false,
        }
    }

    /// Exit status of the orchestrator for this error: 2 for the scenario's faults, 130 for an
    /// interruption, 1 for the run's failures.
    pub fn exit_code(&self) -> u8 {
        match self {
            _ if self.is_scenario_error() => 2,
            RunError::Interrupted => 130,
            _ => 1,
        }
    }
}
