pub mod beam;
pub mod envelope;
pub mod hex8;
pub mod newmark;
pub mod ordering;
pub mod panel_factor;
pub mod sparse;
pub mod spring_removal;
