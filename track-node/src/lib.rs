//! The track node: CRTS III slab track in the vertical plane (paper section 2), or bare rails
//! on supports for verification.
//!
//! - [`section`]: the scenario section and its literature defaults;
//! - [`mesh`]: rails, slabs, baseplates as beams, and the shape-function interpolation that
//!   couples meshes of different size;
//! - [`assembly`]: element kernels assembled into M, C, K, fasteners, filling layer, supports;
//! - [`rest_on_settlement`]: the track's own weight on the settled soil with unilateral
//!   contact (the jump-step study's settlement-to-irregularity step);
//! - [`receptance`]: the rails' response to the wheel forces within a step, which answers the
//!   contact's iterations without a solve;
//! - [`slab_track`]: the solver (moving wheel loads, soil coupling, Newmark, static trials).

pub mod assembly;
pub mod lateral_rails;
pub mod mesh;
pub mod overlap;
pub mod receptance;
pub mod rest_on_settlement;
pub mod section;
pub mod slab_track;

use tttz_node::{Factory, Solver, SolverError};
use tttz_protocol::{CheckReport, Role, Setup};

/// What the node's binary serves.
pub const FACTORY: Factory = Factory { build, check: Some(check) };

/// Check the section of the scenario's model (the protocol's `Check`).
pub fn check(role: Role, setup: &Setup) -> Result<CheckReport, SolverError> {
    match setup.model.as_str() {
        "slab_track" => slab_track::check(setup, false),
        "rail_beam" => slab_track::check(setup, true),
        _ => tttz_node::models::check_common_or_refuse(role, setup, &["slab_track", "rail_beam"]),
    }
}

/// Build the solver of the scenario's model.
pub fn build(role: Role, setup: &Setup) -> Result<Box<dyn Solver>, SolverError> {
    match setup.model.as_str() {
        "slab_track" => Ok(Box::new(slab_track::SlabTrack::new(setup, false)?)),
        "rail_beam" => Ok(Box::new(slab_track::SlabTrack::new(setup, true)?)),
        _ => tttz_node::models::build_common_or_refuse(role, setup, &["slab_track", "rail_beam"]),
    }
}
