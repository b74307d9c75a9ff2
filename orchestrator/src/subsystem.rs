//! What the master algorithm drives: one subsystem, in another process or in this one.

use tttz_protocol::{NodeInfo, Records, Role, Setup, StudyReply, StudyRequest};

use crate::error::RunError;

/// One node as the master algorithm sees it (the protocol's state machine, see `PROTOCOL.md`).
pub trait Subsystem {
    fn role(&self) -> Role;
    fn info(&self) -> &NodeInfo;
    /// Trial state at `t` from the current state; returns the output vector.
    fn trial(&mut self, step: u64, t: f64, dt: f64, input: &[f64]) -> Result<&[f64], RunError>;
    fn accept(&mut self, step: u64, t: f64) -> Result<(), RunError>;
    fn commit(&mut self, step: u64, t: f64) -> Result<(), RunError>;
    fn rollback(&mut self, step: u64, t: f64) -> Result<(), RunError>;
    fn checkpoint(&mut self) -> Result<Vec<u8>, RunError>;
    fn restore(&mut self, bytes: Vec<u8>) -> Result<(), RunError>;
    fn finish(&mut self) -> Result<Records, RunError>;
    /// After a fault (this node's or another's): the committed records, if the node can still
    /// hand them over, so that what was computed before the fault is kept.
    fn salvage(&mut self) -> Option<Records>;
    /// A step of the jump-step study (settle, rest on the settled surface).
    fn study(&mut self, request: StudyRequest) -> Result<StudyReply, RunError>;
}

/// A node's solver running inside the orchestrator's process.
pub struct LocalNode {
    role: Role,
    solver: Box<dyn tttz_node::Solver>,
    info: NodeInfo,
    output: Vec<f64>,
}

impl LocalNode {
    pub fn new(role: Role, factory: tttz_node::Factory, setup: &Setup) -> Result<Self, RunError> {
        let solver = (factory.build)(role, setup).map_err(|source| crate::check::in_process_error(role, source))?;
        let info = solver.info();
        Ok(LocalNode { role, output: vec![0.0; info.output_len()], solver, info })
    }

    fn wrap<T>(&self, r: Result<T, tttz_node::SolverError>) -> Result<T, RunError> {
        r.map_err(|source| RunError::Solver { role: self.role, source })
    }
}

impl Subsystem for LocalNode {
    fn role(&self) -> Role {
        self.role
    }
    fn info(&self) -> &NodeInfo {
        &self.info
    }
    fn trial(&mut self, _step: u64, t: f64, dt: f64, input: &[f64]) -> Result<&[f64], RunError> {
        let r = self.solver.trial(t, dt, input, &mut self.output);
        self.wrap(r)?;
        Ok(&self.output)
    }
    fn accept(&mut self, _step: u64, _t: f64) -> Result<(), RunError> {
        let r = self.solver.accept();
        self.wrap(r)
    }
    fn commit(&mut self, _step: u64, _t: f64) -> Result<(), RunError> {
        let r = self.solver.commit();
        self.wrap(r)
    }
    fn rollback(&mut self, _step: u64, _t: f64) -> Result<(), RunError> {
        self.solver.rollback();
        Ok(())
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, RunError> {
        let r = self.solver.checkpoint();
        self.wrap(r)
    }
    fn restore(&mut self, bytes: Vec<u8>) -> Result<(), RunError> {
        let r = self.solver.restore(&bytes);
        self.wrap(r)
    }
    fn finish(&mut self) -> Result<Records, RunError> {
        Ok(self.solver.records())
    }
    fn salvage(&mut self) -> Option<Records> {
        Some(self.solver.records())
    }
    fn study(&mut self, request: StudyRequest) -> Result<StudyReply, RunError> {
        let r = self.solver.study(request);
        self.wrap(r)
    }
}

/// The factory of each role's node library, for in-process runs (the `in-process` feature;
/// without it a scenario that asks for in-process nodes is refused at `run.transport`).
pub fn local_factory(role: Role) -> Result<tttz_node::Factory, RunError> {
    #[cfg(feature = "in-process")]
    {
        Ok(match role {
            Role::Vehicle => vehicle_node::FACTORY,
            Role::Track => track_node::FACTORY,
            Role::Soil => soil_node::FACTORY,
            Role::Settlement => settlement_node::FACTORY,
        })
    }
    #[cfg(not(feature = "in-process"))]
    {
        Err(crate::scenario::ScenarioError { field: "run.transport".into(), reason: format!("the {role:?} node's solver is not in this orchestrator (built without the `in-process` feature)") }.into())
    }
}
