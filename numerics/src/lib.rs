pub mod beam;
pub mod double_beam;
pub mod gauss;
pub mod hex8;
pub mod memory;
pub mod mindlin_plate;
pub mod newmark;
pub mod sparse;
