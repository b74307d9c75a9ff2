//! Post-processing of one train passage, run by the orchestrator after each passage (and the
//! settled surface's sampling, which the track node shares): pure functions of time series and
//! profiles, no state, no I/O.
//!
//! - [`sperling`]: Sperling ride index (vertical and lateral) of a car-body acceleration record.
//! - [`tqi`]: track quality index, the paper's Eq. 20, of an irregularity signal along the track.
//! - [`bending_angle`]: the largest chord slope of a settlement profile (the paper's θ_s, Fig. 1).
//! - [`peaks`]: small helpers (largest magnitude, clamped linear interpolation) used by the others.
//! - [`surface`]: a field given per soil surface column (the settlement), sampled anywhere on
//!   the surface (the centre line, the track's support points).
//! - [`wavelet`]: wavelet families (db6, db5, sym6, sym8, bior4.4), the continuous wavelet
//!   transform and its inverse over a band of wavelengths (the paper's Eqs. 12-15).
//! - [`short_time_energy`](mod@short_time_energy): Hamming-window short-time energy with cut windows at the record
//!   ends (Eqs. 16-18) and the mean over several lines (Eq. 19).
//! - [`localisation`]: the severe-settlement localisation of section 5.2.2 (Steps 1-6): band
//!   energies along the track and their peaks, with the plain scalogram energy for comparison.
//!
//! Inputs are SI (m, s, m/s²) unless a function says otherwise. Empty or too-short input gives
//! `0.0` or `None`, never a panic.

pub mod bending_angle;
pub mod localisation;
pub mod peaks;
pub mod short_time_energy;
pub mod sperling;
pub mod surface;
pub mod tqi;
pub mod wavelet;

pub use bending_angle::{BendingAngle, bending_angle};
pub use localisation::{BandResult, LocalisationSettings, Peak, find_peaks, localise, total_energy};
pub use peaks::{interpolate, max_abs};
pub use sperling::{Direction, SperlingSettings, sperling_index, sperling_index_with, weighting};
pub use surface::Surface;
pub use short_time_energy::{hamming, mean_over_lines, short_time_energy};
pub use tqi::{tqi, tqi_over};
pub use wavelet::{Extension, ScaleGrid, Wavelet};
