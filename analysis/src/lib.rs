//! Post-processing of one train passage, run by the orchestrator after each passage: pure
//! functions of time series and profiles, no state, no I/O.
//!
//! - [`sperling`]: Sperling ride index (vertical and lateral) of a car-body acceleration record.
//! - [`tqi`]: track quality index, the paper's Eq. 20, of an irregularity signal along the track.
//! - [`bending_angle`]: the largest chord slope of a settlement profile (the paper's θ_s, Fig. 1).
//! - [`peaks`]: small helpers (largest magnitude, clamped linear interpolation) used by the others.
//!
//! Inputs are SI (m, s, m/s²) unless a function says otherwise. Empty or too-short input gives
//! `0.0` or `None`, never a panic.

pub mod bending_angle;
pub mod peaks;
pub mod sperling;
pub mod tqi;

pub use bending_angle::{BendingAngle, bending_angle};
pub use peaks::{interpolate, max_abs};
pub use sperling::{Direction, SperlingSettings, sperling_index, sperling_index_with, weighting};
pub use tqi::{tqi, tqi_over};
