//! The settlement node: the long-term plastic settlement of the soil under repeated train
//! passages (paper sections 3 and 4).
//!
//! - [`li_selig`]: the Li-Selig cumulative plastic strain, Eq. 8, time and strain hardening;
//! - [`cycles`]: load cycles per bogie from a deviator-stress history (section 3.3);
//! - [`layerwise`]: settlement by summation over depth per surface column (Eqs. 10a, 11b);
//! - [`jump_step`]: the adaptive jump step, Eq. 13 and section 4.1 Steps 3-4;
//! - [`parts`]: elements shared by several layers split into their layers' parts;
//! - [`node`]: the solver the node serves (`model = "li_selig"`).

pub mod cycles;
pub mod jump_step;
pub mod layerwise;
pub mod li_selig;
pub mod node;
pub mod parts;

use tttz_node::{Factory, Solver, SolverError};
use tttz_protocol::{CheckReport, Role, Setup};

/// What the node's binary serves.
pub const FACTORY: Factory = Factory { build, check: Some(check) };

/// Check the section of the scenario's model (the protocol's `Check`).
pub fn check(role: Role, setup: &Setup) -> Result<CheckReport, SolverError> {
    match setup.model.as_str() {
        "li_selig" => node::check(setup),
        _ => tttz_node::models::check_common_or_refuse(role, setup, &["li_selig"]),
    }
}

/// Build the solver of the scenario's model.
pub fn build(role: Role, setup: &Setup) -> Result<Box<dyn Solver>, SolverError> {
    match setup.model.as_str() {
        "li_selig" => Ok(Box::new(node::Settlement::new(setup)?)),
        _ => tttz_node::models::build_common_or_refuse(role, setup, &["li_selig"]),
    }
}
