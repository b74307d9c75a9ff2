//! A node for fault tests: serves the chain model of any role and misbehaves on request.
//!
//! Extra keys in its scenario section: `fault` = "error" (report an error in a trial, hand over the records, exit 1), "commit_error"
//! (the same in the commit of the window that reaches `fault_at`),
//! "exit" (exit 3 without a word), "hang" (stop answering) or "none"; `fault_at` = time in s
//! of the first trial that misbehaves. The environment variable `ROGUE_PROTOCOL_VERSION`
//! makes its hello announce another protocol version.

use std::process::ExitCode;

use tttz_node::models::chain::ChainSolver;
use tttz_node::{NodeArgs, Solver, SolverError};
use tttz_protocol::{NodeInfo, Records, Role, RunId, Setup};

struct Rogue {
    inner: ChainSolver,
    fault: String,
    at: f64,
    /// The last trial's time.
    last_t: f64,
}

impl Solver for Rogue {
    fn info(&self) -> NodeInfo {
        self.inner.info()
    }
    fn trial(&mut self, t: f64, dt: f64, input: &[f64], output: &mut [f64]) -> Result<(), SolverError> {
        self.last_t = t;
        if t >= self.at {
            match self.fault.as_str() {
                "error" => return Err(SolverError::Diverged { t, reason: "injected failure".into() }),
                "exit" => std::process::exit(3),
                "hang" => loop {
                    std::thread::sleep(std::time::Duration::from_secs(1));
                },
                _ => {}
            }
        }
        self.inner.trial(t, dt, input, output)
    }
    fn accept(&mut self) -> Result<(), SolverError> {
        self.inner.accept()
    }
    fn commit(&mut self) -> Result<(), SolverError> {
        if self.fault == "commit_error" && self.last_t >= self.at {
            return Err(SolverError::Diverged { t: self.last_t, reason: "injected failure at commit".into() });
        }
        self.inner.commit()
    }
    fn rollback(&mut self) {
        self.inner.rollback()
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SolverError> {
        self.inner.checkpoint()
    }
    fn restore(&mut self, bytes: &[u8]) -> Result<(), SolverError> {
        self.inner.restore(bytes)
    }
    fn records(&mut self) -> Records {
        self.inner.records()
    }
}

fn build(role: Role, setup: &Setup) -> Result<Box<dyn Solver>, SolverError> {
    let mut table: toml::Table =
        toml::from_str(&setup.section).map_err(|e| SolverError::config(role.as_str(), e.to_string()))?;
    let fault = table.remove("fault").and_then(|v| v.as_str().map(String::from)).unwrap_or_else(|| "none".into());
    let at = table.remove("fault_at").and_then(|v| v.as_float()).unwrap_or(0.0);
    let setup = Setup { section: toml::to_string(&table).expect("table"), ..setup.clone() };
    Ok(Box::new(Rogue { inner: ChainSolver::new(role, &setup)?, fault, at, last_t: 0.0 }))
}

fn main() -> ExitCode {
    use clap::Parser;
    let args = NodeArgs::parse();
    let role = args.role.unwrap_or(Role::Soil);
    let version = std::env::var("ROGUE_PROTOCOL_VERSION")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(tttz_protocol::PROTOCOL_VERSION);
    let run = RunId::new(args.run_id).expect("valid run id");
    // Its Check builds the chain (cheap): `check: None`.
    match tttz_node::serve(&run, role, "rogue-node", tttz_node::Factory { build, check: None }, version) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rogue-node ({role}): error: {e}");
            ExitCode::FAILURE
        }
    }
}
