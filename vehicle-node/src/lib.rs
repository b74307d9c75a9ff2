//! The vehicle node: the train and the wheel-rail contact.
//!
//! - [`crh2`]: CRH2 car parameters (Tables A.1, A.2) and the `[vehicle]` section; the cars in
//!   the vertical plane (17 DOFs, `model = "crh2_vertical"`);
//! - [`spatial_car`]: the cars in space (31 DOFs, `model = "crh2"`, the default);
//! - [`wheel_rail`]: the spatial contact: profiles, contact geometry, Hertz ellipse, Kalker creep;
//! - [`hertz`]: nonlinear Hertzian normal contact;
//! - [`irregularity`]: rail irregularity from the four TB/T 3352 spectra or a file;
//! - [`train`]: the solver of the vertical consist; [`spatial_train`]: of the spatial one;
//! - [`moving_load`]: constant wheel loads at constant speed (verification, quick studies).

pub mod crh2;
pub mod hertz;
pub mod irregularity;
pub mod moving_load;
pub mod spatial_car;
pub mod spatial_train;
pub mod wheel_rail;
pub mod train;

use tttz_node::{Factory, Solver, SolverError};
use tttz_protocol::{CheckReport, Role, Setup};

/// The node's own models.
const MODELS: &[&str] = &["crh2", "crh2_vertical", "moving_load"];

/// What the node's binary serves.
pub const FACTORY: Factory = Factory { build, check: Some(check) };

/// Build the solver of the scenario's model.
pub fn build(role: Role, setup: &Setup) -> Result<Box<dyn Solver>, SolverError> {
    match setup.model.as_str() {
        "crh2" => Ok(Box::new(spatial_train::SpatialTrain::new(setup)?)),
        "crh2_vertical" => Ok(Box::new(train::Train::new(setup)?)),
        "moving_load" => Ok(Box::new(moving_load::MovingLoad::new(setup)?)),
        _ => tttz_node::models::build_common_or_refuse(role, setup, MODELS),
    }
}

/// Check the section of the scenario's model (the protocol's `Check`).
pub fn check(role: Role, setup: &Setup) -> Result<CheckReport, SolverError> {
    match setup.model.as_str() {
        "crh2" => spatial_train::check(setup),
        "crh2_vertical" => train::check(setup),
        "moving_load" => tttz_node::check_by_building(build, role, setup).map(|r| r.with_interface_keys(vec![])),
        _ => tttz_node::models::check_common_or_refuse(role, setup, MODELS),
    }
}
