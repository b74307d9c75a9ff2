//! Interface ports: the named segments of a node's input and output vectors.
//!
//! This is the one place where the process graph's data flow is declared. A node announces in
//! its [`NodeInfo`](crate::NodeInfo) which of these ports it has and how long each is; the
//! orchestrator wires an output port of one node to the input port of the same name of another
//! (`FLOWS`) and refuses the run if the lengths disagree.
//!
//! Units are SI. Vertical quantities are positive downward (railway convention, as in Zhai's
//! vehicle-track dynamics), so a wheel load on the rail is a positive force.

use crate::Role;

/// Contact force of each wheel on its rail, N, left and right wheels interleaved per wheelset.
pub const WHEEL_RAIL_FORCE: &str = "wheel_rail_force";
/// Lateral contact force of each wheel on its rail head, N, positive toward +y (the right),
/// same order as [`WHEEL_RAIL_FORCE`]: the spatial train's normal and creep forces resolved
/// laterally.
pub const WHEEL_RAIL_LATERAL_FORCE: &str = "wheel_rail_lateral_force";
/// Moment of each wheel's contact forces on its rail about the top of the rail head's centre line
/// (the vertical force's lateral offset), N m, positive about +x (right-handed with x forward, z
/// down); the track adds the lateral force's lever down to the rail's shear centre.
pub const WHEEL_RAIL_ROLL_MOMENT: &str = "wheel_rail_roll_moment";
/// Lateral displacement of the rail head under each wheel, m, positive toward +y.
pub const RAIL_LATERAL_DISPLACEMENT: &str = "rail_lateral_displacement";
/// Lateral velocity of the rail head under each wheel, m/s.
pub const RAIL_LATERAL_VELOCITY: &str = "rail_lateral_velocity";
/// x of each wheel's contact point, m (same order as [`WHEEL_RAIL_FORCE`]).
pub const WHEEL_POSITION: &str = "wheel_position";
/// Rail displacement under each wheel, m (same order as [`WHEEL_RAIL_FORCE`]).
pub const RAIL_DISPLACEMENT: &str = "rail_displacement";
/// Rail velocity under each wheel, m/s.
pub const RAIL_VELOCITY: &str = "rail_velocity";
/// Track side of the track-soil interface: displacement of the track's interface points, m.
pub const TRACK_INTERFACE_DISPLACEMENT: &str = "track_interface_displacement";
/// Track side of the track-soil interface: velocity, m/s.
pub const TRACK_INTERFACE_VELOCITY: &str = "track_interface_velocity";
/// Soil side of the track-soil interface: displacement of the soil's interface points, m.
pub const SOIL_INTERFACE_DISPLACEMENT: &str = "soil_interface_displacement";
/// Soil side of the track-soil interface: velocity, m/s.
pub const SOIL_INTERFACE_VELOCITY: &str = "soil_interface_velocity";
/// Soil side of the track-soil interface in the Robin exchange: the load on the track's
/// interface points, `g = f + k_R A x + c_R A ẋ`, N (f: the support springs' force on the track,
/// positive downward; x, ẋ: the track displacement and velocity the soil was given; k_R, c_R:
/// `[interfaces] robin_*`, held by the track).
pub const SOIL_INTERFACE_LOAD: &str = "soil_interface_load";
/// Dynamic deviator stress per soil element, Pa (paper Eq. 9), one sample per soil step.
pub const SOIL_DEVIATOR_STRESS: &str = "soil_deviator_stress";

/// What kind of quantity a port carries: the coupling schemes scale and test by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Displacement,
    Velocity,
    Force,
    Stress,
    Position,
}

/// One directed data flow of the process graph.
#[derive(Debug, Clone, Copy)]
pub struct Flow {
    pub port: &'static str,
    pub from: Role,
    pub to: Role,
    pub quantity: Quantity,
}

/// Every flow of the process graph, in the order of one coupled step. The settlement node
/// publishes nothing per step; its results come back with `Finish`.
pub const FLOWS: [Flow; 14] = [
    Flow { port: WHEEL_RAIL_FORCE, from: Role::Vehicle, to: Role::Track, quantity: Quantity::Force },
    Flow { port: WHEEL_RAIL_LATERAL_FORCE, from: Role::Vehicle, to: Role::Track, quantity: Quantity::Force },
    Flow { port: WHEEL_RAIL_ROLL_MOMENT, from: Role::Vehicle, to: Role::Track, quantity: Quantity::Force },
    Flow { port: WHEEL_POSITION, from: Role::Vehicle, to: Role::Track, quantity: Quantity::Position },
    Flow { port: RAIL_DISPLACEMENT, from: Role::Track, to: Role::Vehicle, quantity: Quantity::Displacement },
    Flow { port: RAIL_VELOCITY, from: Role::Track, to: Role::Vehicle, quantity: Quantity::Velocity },
    Flow { port: RAIL_LATERAL_DISPLACEMENT, from: Role::Track, to: Role::Vehicle, quantity: Quantity::Displacement },
    Flow { port: RAIL_LATERAL_VELOCITY, from: Role::Track, to: Role::Vehicle, quantity: Quantity::Velocity },
    Flow { port: TRACK_INTERFACE_DISPLACEMENT, from: Role::Track, to: Role::Soil, quantity: Quantity::Displacement },
    Flow { port: TRACK_INTERFACE_VELOCITY, from: Role::Track, to: Role::Soil, quantity: Quantity::Velocity },
    Flow { port: SOIL_INTERFACE_DISPLACEMENT, from: Role::Soil, to: Role::Track, quantity: Quantity::Displacement },
    Flow { port: SOIL_INTERFACE_VELOCITY, from: Role::Soil, to: Role::Track, quantity: Quantity::Velocity },
    Flow { port: SOIL_INTERFACE_LOAD, from: Role::Soil, to: Role::Track, quantity: Quantity::Force },
    Flow { port: SOIL_DEVIATOR_STRESS, from: Role::Soil, to: Role::Settlement, quantity: Quantity::Stress },
];

/// The flow that carries `port`, if the graph has one.
pub fn flow_of(port: &str) -> Option<&'static Flow> {
    FLOWS.iter().find(|f| f.port == port)
}
