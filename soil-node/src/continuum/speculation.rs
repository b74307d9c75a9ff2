//! Speculative soil steps: the soil's step runs while the partners iterate on the same window.
//!
//! Without it the soil's step is on the critical path of every window: the full solve of the
//! step (about 28 ms on the default mesh) and the next step's `y⁰` can only start once the
//! window's support forces `g_k` have converged, and the track waits for `y⁰` before its second
//! pass. The step is linear, though: the state under `g_k` is the state under any prediction
//! `ĝ_k` plus `Z (g_k - ĝ_k)`, and the next step's `y⁰` is the predicted one plus
//! `G (g_k - ĝ_k)` ([`super::condensation`]). So:
//!
//! 1. at the commit of step k-1 the worker thread starts step k from the committed state
//!    under `ĝ_k` (linear extrapolation of the last two steps' forces) and computes `y⁰` of
//!    step k+1 from that speculative state;
//! 2. meanwhile the main thread answers the window's coupling iterations from `y⁰` of step k
//!    and `S`, as before;
//! 3. at the commit of step k the main thread takes the speculative `y⁰` of step k+1 and adds
//!    `G Δg` (an `m x m` product): the next window can start at once. The worker corrects the
//!    state by `Z Δg` (a pass over `Z_E`), recovers its stresses, commits it and speculates
//!    step k+1.
//!
//! The result is the same linear algebra as the direct step (tested to round-off:
//! `speculative_steps_equal_the_direct_step`); only the order of the work changes, so that the
//! soil's step and the partners' iterations share the two cores.

use tttz_node::SolverError;

use super::core::Core;
use super::worker::Job;

/// A step the worker computes ahead: from the current state to `t` under the forces `g`.
#[derive(Debug, Clone)]
pub struct Speculation {
    pub t: f64,
    pub dt: f64,
    pub g: Vec<f64>,
}

impl Speculation {
    /// The next step after one to `t` under `g` (the step before under `before`, if it was
    /// one step earlier): the forces extrapolated linearly.
    pub fn after(t: f64, dt: f64, g: &[f64], before: Option<&[f64]>) -> Self {
        let g = match before {
            Some(b) => g.iter().zip(b).map(|(x, y)| 2.0 * x - y).collect(),
            None => g.to_vec(),
        };
        Speculation { t: t + dt, dt, g }
    }

    /// Whether a trial at `t` with `dt` is the step this speculation computed.
    pub fn matches(&self, t: f64, dt: f64) -> bool {
        (t - self.t).abs() <= 1e-9 * self.dt && (dt - self.dt).abs() <= 1e-9 * self.dt
    }

    /// The job that computes it on the current state.
    pub fn job(&self) -> Job<Core, Vec<f64>> {
        let next = self.clone();
        Box::new(move |core: &mut Core, _: &dyn Fn(Vec<f64>)| core.speculate(next.dt, &next.g))
    }

    /// The job that corrects this speculation's step (to `t`) by `Δg`, commits it, posts its
    /// deviator stresses and starts `next`.
    pub fn commit_job(dg: Vec<f64>, t: f64, next: &Speculation) -> Job<Core, Vec<f64>> {
        let next = next.clone();
        Box::new(move |core: &mut Core, post: &dyn Fn(Vec<f64>)| -> Result<(), SolverError> {
            core.commit_corrected(t, &dg)?;
            post(core.trial_stress.clone());
            core.speculate(next.dt, &next.g)
        })
    }
}
