//! Sparse linear systems for the FE nodes, one concept a file, each using only those above it:
//!
//! - [`error`]: what can go wrong;
//! - [`csc`]: triplet assembly, compressed-column matrices, products;
//! - [`ordering`]: fill-reducing orderings (nested dissection, reverse Cuthill-McKee);
//! - [`envelope`], [`panel_factor`]: two storage forms of a factor for fast step solves;
//! - [`spill`]: a factor's values on disk while another needs the memory;
//! - [`cholesky`]: the factor (faer sparse Cholesky, symbolic analysis and numeric
//!   factorisation separated);
//! - [`refinement`]: f64-accurate solves with a factor held in f32;
//! - [`spring_removal`]: solves of a factorised system with springs taken out (low rank);
//! - [`newmark`]: the Newmark integrator whose effective stiffness is factorised once per
//!   study (the time loop allocates nothing).
//!
//! The items the nodes use are re-exported here.

pub mod cholesky;
pub mod csc;
pub mod dropped_columns;
pub mod envelope;
pub mod error;
pub mod newmark;
pub mod ordering;
pub mod panel_factor;
pub mod refinement;
pub mod spill;
pub mod spring_removal;
#[cfg(test)]
mod test_matrices;

pub use cholesky::{Cholesky, FactorValues, FactorValuesRef, Precision};
pub use dropped_columns::DroppedColumns;
pub use csc::{linear_combination, mul, mul_symmetric, Csc, Symmetric32, Triplets};
pub use error::SparseError;
pub use newmark::{FactorSetup, KeptFactorRefs, KeptFactors, RemovedSpring, SparseNewmark, State};
