pub mod beam;
pub mod hex8;
pub mod newmark;
pub mod ordering;
pub mod sparse;
