//! Interface iteration: the fixed-point problem `x = H(x)` of one coupling instant.
//!
//! `x` is the interface state one side receives (soil interface displacement and velocity for
//! the track-soil interface, wheel-rail forces for the contact), `H` runs the partner solvers
//! once. Each scheme turns the pair `(x_k, H(x_k))` into the next iterate:
//! - [`gauss_seidel`]: `x_{k+1} = H(x_k)` (optionally under-relaxed), what the paper does;
//! - [`aitken`]: dynamic relaxation (Irons and Tuck 1969; Küttler and Wall 2008);
//! - [`block_broyden`]: quasi-Newton with one learned inverse-Jacobian block per contact
//!   (the i-th entries of all ports), carried across instants;
//! - [`iqn_ils`]: interface quasi-Newton with inverse Jacobian from a least-squares model
//!   (Degroote, Bathe and Vierendeels 2009), reusing previous instants' columns.
//!
//! Any scheme may iterate a preconditioned map instead of `H` ([`preconditioner`]: a probed
//! linear model of the interface Jacobian, the track-soil interface's `jacobian = "probed"`).
//!
//! All schemes work on a scaled vector (`crate::wiring::weights`: velocities times `dt/2`, the
//! displacement change a velocity change makes over one Newmark step) so that displacements
//! and velocities weigh alike in the least-squares problems, and on the iterated entries only:
//! positions, which the vehicle gives exactly, are passed through (`crate::wiring::iterated`).

pub mod aitken;
pub mod block_broyden;
pub mod convergence;
pub mod gauss_seidel;
pub mod iqn_ils;
pub mod preconditioner;
pub mod warm_start;

use serde::{Deserialize, Serialize};

pub use convergence::Convergence;

/// Which scheme iterates an interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    GaussSeidel,
    Aitken,
    BlockBroyden,
    IqnIls,
}

impl Scheme {
    pub fn as_str(self) -> &'static str {
        match self {
            Scheme::GaussSeidel => "gauss-seidel",
            Scheme::Aitken => "aitken",
            Scheme::BlockBroyden => "block-broyden",
            Scheme::IqnIls => "iqn-ils",
        }
    }
}

/// The scheme an instant starts again with when its own did not converge within
/// `max_iterations` (before `on_divergence` applies): a robust one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fallback {
    None,
    GaussSeidel,
    Aitken,
}

impl Fallback {
    fn scheme(self) -> Option<Scheme> {
        match self {
            Fallback::None => None,
            Fallback::GaussSeidel => Some(Scheme::GaussSeidel),
            Fallback::Aitken => Some(Scheme::Aitken),
        }
    }
}

/// A linear model of the interface Jacobian that preconditions the fixed point
/// ([`preconditioner`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Jacobian {
    /// The scheme iterates `H` itself.
    None,
    /// Track-soil only: `J0 = dH/dx` with the wheel-rail forces held, probed in a run's first
    /// window (one pass of the track's sub-steps and one soil trial per iterated entry; in a
    /// study once, then near the voids that change, `jacobian_void_radius`); the scheme
    /// iterates `x + (I - J0)⁻¹ (H(x) - x)`.
    Probed,
}

/// `jacobian_void_radius`'s default, m. Measured on the default study's 34th passage (100 voids
/// under the track, 3 more than the 33rd's, the model kept from the 33rd): track-soil passes
/// per soil step 3.113 with the model as kept, 2.981 with 1.5 m (54 entries probed again),
/// 2.947 with 3 m (114 entries, 0.84 s), 2.949 with 6 m (204), 2.948 probing all 2,136 again
/// (5.9 s); with the first passage's model, probed without voids, 3.921.
pub const JACOBIAN_VOID_RADIUS: f64 = 3.0;

/// `jacobian_drop_tolerance`'s default. Measured on the default passage's (README "Benchmarks"):
/// the default interface keeps 5.6% of its 2,136² entries at 1e-7, and an apply takes 68 µs
/// instead of 1.7 ms (`cargo bench -p orchestrator --bench preconditioner` on the default
/// study's model), with the passes per soil step unchanged.
pub const JACOBIAN_DROP_TOLERANCE: f64 = 1e-7;

/// What to do when an instant does not converge within `max_iterations`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnDivergence {
    /// Stop the run with an error naming the instant and the residual.
    Error,
    /// Log a warning, take the last iterate and go on.
    Warn,
}

/// The settings of one interface's iteration (scenario `[coupling.track_soil]` or
/// `[coupling.contact]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingSettings {
    pub scheme: Scheme,
    /// Relative tolerance on the residual of the iterated quantity (the paper's alpha = 1e-7).
    pub tolerance: f64,
    /// Absolute tolerance, in the iterated quantity's unit (m or N): the test that still works
    /// while the interface is at rest.
    pub absolute_tolerance: f64,
    pub max_iterations: usize,
    /// Contact only: the scheme a non-converged instant starts again with, from the same
    /// prediction, with another `max_iterations` ([`Fallback`]).
    pub fallback: Fallback,
    pub on_divergence: OnDivergence,
    /// Relaxation factor of Gauss-Seidel, and of the first iteration of Aitken and IQN-ILS.
    pub relaxation: f64,
    /// IQN-ILS: how many previous instants' secant pairs are kept in the least-squares model.
    pub reuse: usize,
    /// IQN-ILS: a column whose part orthogonal to the newer columns is below this fraction of
    /// its norm is dropped as (nearly) linearly dependent (the least squares are solved through
    /// the Gram matrix, so fractions below ~1e-7 are lost in rounding).
    pub filter: f64,
    /// Track-soil only: while its residual is large, the wheel-rail contact of a pass iterates
    /// only to this fraction of the residual the pass is expected to leave (a forcing term of
    /// an inexact inner solve, Eisenstat and Walker 1996), never below its own tolerance. The
    /// pass that converges the track-soil interface always has the contact converged to its
    /// own tolerance (a loose pass that converges is run again tightly). 0: every pass tight.
    pub contact_forcing: f64,
    /// Aitken: one relaxation factor per interface port (e.g. vertical force, lateral force,
    /// roll moment) instead of one for the whole vector (`false`, the classical scheme). Default
    /// on for the contact, off for the track-soil interface, whose velocities are iterated but
    /// not tested: a factor of their own would let them lag behind the tested displacements.
    pub aitken_per_port: bool,
    /// Aitken: start each instant from the previous instant's factors instead of `relaxation`.
    pub aitken_carry: bool,
    /// Track-soil only: precondition the fixed point with a probed Jacobian ([`Jacobian`]).
    pub jacobian: Jacobian,
    /// Track-soil only, with `jacobian = "probed"` in a study: a passage whose voids under the
    /// track differ from those the kept model was probed with probes again the model's columns
    /// of the interface entries within this distance along the track of a void that opened or
    /// closed, m; 0 keeps the first passage's model for all ([`preconditioner::JacobianModel`]).
    pub jacobian_void_radius: f64,
    /// Track-soil only, with `jacobian = "probed"`: a pass applies `(I - J0)⁻¹ - I` without the
    /// entries below this fraction of their column's largest ([`preconditioner::Preconditioner`]);
    /// 0 applies all of it. It changes the iterates by far less than the model's own error,
    /// not the fixed point.
    pub jacobian_drop_tolerance: f64,
}

impl Default for CouplingSettings {
    fn default() -> Self {
        CouplingSettings {
            scheme: Scheme::IqnIls,
            tolerance: 1e-7,
            absolute_tolerance: 1e-12,
            max_iterations: 100,
            fallback: Fallback::None,
            on_divergence: OnDivergence::Error,
            relaxation: 1.0,
            reuse: 8,
            filter: 1e-6,
            contact_forcing: 1e-2,
            aitken_per_port: false,
            aitken_carry: true,
            jacobian: Jacobian::None,
            jacobian_void_radius: JACOBIAN_VOID_RADIUS,
            jacobian_drop_tolerance: JACOBIAN_DROP_TOLERANCE,
        }
    }
}

impl CouplingSettings {
    /// Defaults of the contact interface: forces in N, block Broyden. On the first 0.1 s of the
    /// default passage (track solves per vehicle-track step, all track-soil passes counted):
    /// spatial train 2.21 (Aitken with one factor reset every step 3.98, Aitken per port and
    /// carried 2.58, IQN-ILS 3.8-4.0: the nonlinear contact makes its reused secants stale);
    /// vertical train 1.65 (Aitken reset 2.02, per port and carried 1.65). Block Broyden's
    /// learned blocks can mislead it for good at a contact kink (the spatial default study's
    /// 14th passage: relative residual 0.2 after 300 iterations at t = 1.4788 s, many voids
    /// under the last car), so an instant it does not converge starts again with Aitken.
    pub fn contact_default() -> Self {
        CouplingSettings { scheme: Scheme::BlockBroyden, absolute_tolerance: 1e-6, contact_forcing: 0.0, aitken_per_port: true, fallback: Fallback::Aitken, ..Default::default() }
    }

    /// The accelerator of the fallback scheme, if any.
    pub fn build_fallback(&self, ports: &[std::ops::Range<usize>]) -> Option<Box<dyn Accelerator>> {
        let scheme = self.fallback.scheme()?;
        Some(CouplingSettings { scheme, ..*self }.build(ports))
    }

    pub fn validate(&self, field: &str) -> Result<(), (String, String)> {
        let bad = |name: &str, reason: &str| Err((format!("{field}.{name}"), reason.to_string()));
        if !(self.tolerance >= 0.0 && self.tolerance.is_finite()) {
            return bad("tolerance", "must be a finite number >= 0");
        }
        if !(self.absolute_tolerance >= 0.0 && self.absolute_tolerance.is_finite()) {
            return bad("absolute_tolerance", "must be a finite number >= 0");
        }
        if self.tolerance == 0.0 && self.absolute_tolerance == 0.0 {
            return bad("tolerance", "tolerance and absolute_tolerance cannot both be 0");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1");
        }
        if !(self.relaxation > 0.0 && self.relaxation <= 1.0) {
            return bad("relaxation", "must be in (0, 1]");
        }
        if !(self.filter >= 0.0 && self.filter < 1.0) {
            return bad("filter", "must be in [0, 1)");
        }
        if !(self.contact_forcing >= 0.0 && self.contact_forcing < 1.0) {
            return bad("contact_forcing", "must be in [0, 1)");
        }
        if !(self.jacobian_drop_tolerance >= 0.0 && self.jacobian_drop_tolerance <= 1e-3) {
            return bad("jacobian_drop_tolerance", "must be in [0, 1e-3] (a fraction of a column's largest entry)");
        }
        if !(self.jacobian_void_radius >= 0.0 && self.jacobian_void_radius.is_finite()) {
            return bad("jacobian_void_radius", "must be a finite distance >= 0, m");
        }
        Ok(())
    }

    /// The scheme's accelerator for an interface whose ports take the entry ranges `ports`.
    pub fn build(&self, ports: &[std::ops::Range<usize>]) -> Box<dyn Accelerator> {
        match self.scheme {
            Scheme::GaussSeidel => Box::new(gauss_seidel::GaussSeidel::new(self.relaxation)),
            Scheme::Aitken => {
                let groups = if self.aitken_per_port { ports.to_vec() } else { Vec::new() };
                Box::new(aitken::Aitken::grouped(self.relaxation, groups, self.aitken_carry))
            }
            Scheme::BlockBroyden => {
                // Block b: entry b of every port that has one (one block per contact).
                let longest = ports.iter().map(|r| r.len()).max().unwrap_or(0);
                let blocks = (0..longest).map(|b| ports.iter().filter(|r| b < r.len()).map(|r| r.start + b).collect()).collect();
                Box::new(block_broyden::BlockBroyden::new(self.relaxation, blocks))
            }
            Scheme::IqnIls => Box::new(iqn_ils::IqnIls::new(self.relaxation, self.reuse, self.filter)),
        }
    }
}

/// One scheme's state across the iterations of an instant (and, for IQN-ILS, across instants).
pub trait Accelerator {
    /// A new instant starts.
    fn begin(&mut self);
    /// From the iterate `x` and its image `x_tilde = H(x)` (both scaled), write the next iterate.
    fn next(&mut self, x: &[f64], x_tilde: &[f64], next: &mut [f64]);
    /// The instant converged; its information may be kept for the next instants.
    fn end(&mut self);
    /// The secant pairs `(V, W)` the scheme would carry into the next instant, oldest first
    /// (IQN-ILS's reused instants; empty for the schemes that learn nothing across instants):
    /// what another run's same instant can start from ([`warm_start`]).
    fn carried(&self) -> Vec<(Vec<f64>, Vec<f64>)> {
        Vec::new()
    }
    /// Start the next instant with `pairs` (oldest first) as if an instant before it had
    /// learned them (IQN-ILS with `reuse` > 0; ignored by the others).
    fn seed(&mut self, _pairs: Vec<(Vec<f64>, Vec<f64>)>) {}
}

/// Iteration counts of one interface over a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct IterationStats {
    pub instants: usize,
    pub iterations: usize,
    pub max_iterations: usize,
    pub unconverged: usize,
    /// Instants that started again with the fallback scheme.
    pub fallbacks: usize,
}

impl IterationStats {
    pub fn record(&mut self, iterations: usize, converged: bool) {
        self.instants += 1;
        self.iterations += iterations;
        self.max_iterations = self.max_iterations.max(iterations);
        if !converged {
            self.unconverged += 1;
        }
    }
    pub fn mean(&self) -> f64 {
        if self.instants == 0 { 0.0 } else { self.iterations as f64 / self.instants as f64 }
    }
}
