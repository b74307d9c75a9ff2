//! The track node: CRTS III slab track in the vertical plane (paper section 2), or bare rails
//! on supports for verification.
//!
//! - [`section`]: the scenario section and its literature defaults;
//! - [`mesh`]: rails, slabs, baseplates as beams, and the shape-function interpolation that
//!   couples meshes of different size;
//! - [`assembly`]: element kernels assembled into M, C, K, fasteners, filling layer, supports;
//! - [`rest_on_settlement`]: the track's own weight on the settled soil with unilateral
//!   contact (the jump-step study's settlement-to-irregularity step);
//! - [`slab_track`]: the solver (moving wheel loads, soil coupling, Newmark, static trials).

pub mod assembly;
pub mod mesh;
pub mod rest_on_settlement;
pub mod section;
pub mod slab_track;

use tttz_node::{Solver, SolverError};
use tttz_protocol::{Role, Setup};

/// The node's model factory (the `Factory` its binary serves).
pub fn build(role: Role, setup: &Setup) -> Result<Box<dyn Solver>, SolverError> {
    match setup.model.as_str() {
        "slab_track" => Ok(Box::new(slab_track::SlabTrack::new(setup, false)?)),
        "rail_beam" => Ok(Box::new(slab_track::SlabTrack::new(setup, true)?)),
        _ => tttz_node::models::build_common_or_refuse(role, setup, &["slab_track", "rail_beam"]),
    }
}
