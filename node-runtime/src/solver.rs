//! The solver contract every dynamic node implements (see `PROTOCOL.md`, "State machine").

use tttz_protocol::{NodeInfo, Records, Role, Setup, StudyReply, StudyRequest};

/// A subsystem solver: given interface input for a time instant it computes a trial step and
/// returns interface output. The last trial can be accepted (a sub-step), committed (the new
/// state to roll back to) or discarded by a rollback.
pub trait Solver {
    /// Ports, DOF count and the outputs of the initial state.
    fn info(&self) -> NodeInfo;
    /// Compute the state at `t` (from the current state, a step of `dt`) and write the output
    /// ports into `output`. May be called repeatedly for the same `t`.
    fn trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError>;
    /// The last trial becomes the current state.
    fn accept(&mut self) -> Result<(), SolverError>;
    /// The last trial (if one is pending) becomes the current state, and the current state
    /// becomes the committed one.
    fn commit(&mut self) -> Result<(), SolverError>;
    /// Back to the committed state; records made since the last commit are dropped.
    fn rollback(&mut self);
    /// The committed state (and records) as bytes.
    fn checkpoint(&mut self) -> Result<Vec<u8>, SolverError>;
    /// Replace the committed and current state with a checkpoint.
    fn restore(&mut self, bytes: &[u8]) -> Result<(), SolverError>;
    /// The committed time histories.
    fn records(&mut self) -> Records;
    /// A step of the jump-step study between passages; models without one refuse.
    fn study(&mut self, request: StudyRequest) -> Result<StudyReply, SolverError> {
        let what = match request {
            StudyRequest::Settle(_) => "settle",
            StudyRequest::RestOn { .. } => "rest-on",
        };
        Err(SolverError::Model(format!("this model has no {what} step of the jump-step study")))
    }
}

/// Builds the solver of the scenario's model for a role.
pub type Factory = fn(Role, &Setup) -> Result<Box<dyn Solver>, SolverError>;

#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// A scenario field the model cannot use; `field` is its path in the scenario.
    #[error("scenario field `{field}`: {reason}")]
    Config { field: String, reason: String },
    #[error("{what} is not finite at t = {t} s (entry {index})")]
    NonFinite { what: String, index: usize, t: f64 },
    #[error("{0}")]
    Model(String),
}

impl SolverError {
    pub fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        SolverError::Config { field: field.into(), reason: reason.into() }
    }
}

/// Fail on the first non-finite entry: NaN must never cross a process boundary.
pub fn check_finite(what: &str, t: f64, values: &[f64]) -> Result<(), SolverError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(SolverError::NonFinite { what: what.to_string(), index, t }),
        None => Ok(()),
    }
}
