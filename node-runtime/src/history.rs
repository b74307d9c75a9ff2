//! The state bookkeeping every solver shares: a committed, a current and a trial state, and the
//! records of committed steps (the protocol's Trial / Accept / Commit / Rollback semantics).
//!
//! A solver writes its trial into [`History::trial_mut`], then calls [`History::set_trial`]
//! with the values to record for it; `accept` swaps trial and current (no allocation), `commit`
//! also makes the current state the one to roll back to and keeps its records. A static start
//! (a trial at t = 0) replaces the initial record instead of adding a second one.
//!
//! A trial may carry a fault ([`History::set_trial_fault`], e.g. an absurd contact force): an
//! intermediate iterate of a coupling iteration may be wild and still lead to a sound converged
//! state, so the fault ends the run only if that trial is accepted or committed.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use tttz_protocol::{Records, Series};

use crate::SolverError;

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Committed<S> {
    state: S,
    time: Vec<f64>,
    values: Vec<Vec<f64>>,
}

pub struct History<S> {
    committed: Committed<S>,
    current: S,
    trial: S,
    trial_sample: Option<(f64, Vec<f64>)>,
    /// What is wrong with the pending trial, raised if it is accepted.
    trial_fault: Option<SolverError>,
    /// Accepted sub-steps since the last commit.
    pending: Vec<(f64, Vec<f64>)>,
    /// Name and unit of each recorded value.
    names: Vec<(String, String)>,
}

impl<S: Clone + Serialize + DeserializeOwned> History<S> {
    /// Start at `initial` (the committed state at t = 0) with its record `sample`.
    pub fn new(initial: S, names: Vec<(String, String)>, sample: Vec<f64>) -> Self {
        History {
            committed: Committed { state: initial.clone(), time: vec![0.0], values: vec![sample] },
            current: initial.clone(),
            trial: initial,
            trial_sample: None,
            trial_fault: None,
            pending: Vec::new(),
            names,
        }
    }

    /// The state trials start from.
    pub fn current(&self) -> &S {
        &self.current
    }

    /// The current state (read) and the trial buffer (write) at once.
    pub fn current_and_trial(&mut self) -> (&S, &mut S) {
        (&self.current, &mut self.trial)
    }

    pub fn trial_mut(&mut self) -> &mut S {
        &mut self.trial
    }

    pub fn trial(&self) -> &S {
        &self.trial
    }

    /// The trial buffer now holds the state at `t`; `sample` is what to record for it.
    pub fn set_trial(&mut self, t: f64, sample: Vec<f64>) {
        self.trial_sample = Some((t, sample));
        self.trial_fault = None;
    }

    /// After [`History::set_trial`]: the pending trial is unsound; accepting it returns `fault`.
    pub fn set_trial_fault(&mut self, fault: SolverError) {
        self.trial_fault = Some(fault);
    }

    pub fn accept(&mut self) -> Result<(), SolverError> {
        if let Some(fault) = self.trial_fault.take() {
            return Err(fault);
        }
        let sample = self.trial_sample.take().ok_or_else(|| SolverError::Sequence("accept without a trial to accept".into()))?;
        std::mem::swap(&mut self.current, &mut self.trial);
        self.pending.push(sample);
        Ok(())
    }

    pub fn commit(&mut self) -> Result<(), SolverError> {
        if self.trial_sample.is_some() {
            self.accept()?;
        }
        let c = &mut self.committed;
        for (t, v) in self.pending.drain(..) {
            if t == 0.0 && c.time.len() == 1 {
                c.values[0] = v;
            } else {
                c.time.push(t);
                c.values.push(v);
            }
        }
        c.state.clone_from(&self.current);
        Ok(())
    }

    /// Make `state` the committed and current state (a prescribed start; the records stay).
    pub fn reset_to(&mut self, state: S) {
        self.committed.state = state.clone();
        self.current = state.clone();
        self.trial = state;
        self.trial_sample = None;
        self.trial_fault = None;
        self.pending.clear();
    }

    pub fn rollback(&mut self) {
        self.current.clone_from(&self.committed.state);
        self.trial_sample = None;
        self.trial_fault = None;
        self.pending.clear();
    }

    pub fn checkpoint(&self) -> Result<Vec<u8>, SolverError> {
        bincode::serde::encode_to_vec(&self.committed, bincode::config::standard())
            .map_err(|e| SolverError::Checkpoint { what: "state", reason: e.to_string() })
    }

    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), SolverError> {
        let (c, _): (Committed<S>, usize) = bincode::serde::decode_from_slice(bytes, bincode::config::standard())
            .map_err(|e| SolverError::Checkpoint { what: "state", reason: format!("cannot be read: {e}") })?;
        self.committed = c;
        self.rollback();
        Ok(())
    }

    pub fn records(&self) -> Records {
        let c = &self.committed;
        Records {
            time: c.time.clone(),
            series: self
                .names
                .iter()
                .enumerate()
                .map(|(j, (name, unit))| Series { name: name.clone(), unit: unit.clone(), values: c.values.iter().map(|v| v[j]).collect() })
                .collect(),
            peak_memory_bytes: 0,
        }
    }
}

/// Implement the state-transition methods of [`crate::Solver`] by delegating to a `History`
/// field.
#[macro_export]
macro_rules! delegate_history {
    ($field:ident) => {
        fn accept(&mut self) -> Result<(), $crate::SolverError> {
            self.$field.accept()
        }
        fn commit(&mut self) -> Result<(), $crate::SolverError> {
            self.$field.commit()
        }
        fn rollback(&mut self) {
            self.$field.rollback()
        }
        fn checkpoint(&mut self) -> Result<Vec<u8>, $crate::SolverError> {
            self.$field.checkpoint()
        }
        fn restore(&mut self, bytes: &[u8]) -> Result<(), $crate::SolverError> {
            self.$field.restore(bytes)
        }
        fn records(&mut self) -> tttz_protocol::Records {
            self.$field.records()
        }
    };
}
