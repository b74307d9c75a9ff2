//! One jump step's results as `summary.json` lists them: the record both the study (which
//! writes it) and the report (which plots it) work on.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use tttz_analysis::Surface;

use crate::scenario::StudySettings;

/// One jump step as `summary.json` lists it (units in the names; README documents each field).
/// The dynamic quantities are those of the step's passage, which ran on the track as the
/// previous jump steps left it.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct JumpRecord {
    pub step: usize,
    /// ΔN_k and N_p(k), load cycles.
    pub cycles: u64,
    pub total_cycles: u64,
    pub threshold_exceeded: bool,
    pub max_increment_mm: f64,
    pub max_settlement_mm: f64,
    pub max_settlement_x_m: f64,
    pub settlement_a_mm: f64,
    pub settlement_b_mm: f64,
    /// Share of each layer in the settlement at A and B (fractions summing to 1).
    pub layer_shares_a: BTreeMap<String, f64>,
    pub layer_shares_b: BTreeMap<String, f64>,
    pub bending_angle_permille: f64,
    pub bending_angle_x_m: f64,
    /// The bending angle as the secant from `study.bending_secant_from` (the bridge's end,
    /// where the settlement starts) to the centre line's largest settlement, per mille: the
    /// paper's 0.267 per mille is its S at A over 20.5 m, a secant, not a slab-length chord.
    pub bending_angle_secant_permille: f64,
    /// TQI (Eq. 20) of each rail's irregularity (initial plus settlement-induced) after the
    /// step, over `study.tqi_x`, mm.
    pub tqi_left_mm: f64,
    pub tqi_right_mm: f64,
    /// TQI of the settlement-induced rail deformation alone (the paper's I_a, L654-656), mm.
    pub tqi_settlement_left_mm: f64,
    pub tqi_settlement_right_mm: f64,
    /// Support points without contact after the step, the largest gap, mm, and how many of them
    /// the next passage runs without support (gap above `study.void_closure_gap`); the Newton
    /// iterations of the static contact.
    pub voids: usize,
    pub max_gap_mm: f64,
    pub open_voids: usize,
    pub newton_iterations: usize,
    pub car_body_max_acc_m_s2: Vec<f64>,
    pub car_body_max_acc_g: Vec<f64>,
    pub sperling_vertical: Vec<f64>,
    /// The spatial train's (empty with the vertical one): lateral car-body acceleration and
    /// Sperling index per car, and over all wheels the largest derailment coefficient Q/P, wheel
    /// unloading ratio dP/P and wheelset lateral force.
    pub car_body_max_lateral_acc_g: Vec<f64>,
    pub sperling_lateral: Vec<f64>,
    pub max_derailment_coefficient: f64,
    pub max_unloading_ratio: f64,
    pub max_wheelset_lateral_force_kn: f64,
    pub max_wheel_rail_force_kn: f64,
    pub max_soil_acc_m_s2: f64,
    pub track_soil_iterations_mean: f64,
    pub track_soil_iterations_max: usize,
    /// Track-soil iterations of the passage's static start (`[study] reuse_static_start`: fewer
    /// from the second passage on).
    #[serde(default)]
    pub static_start_iterations: usize,
    pub contact_iterations_mean: f64,
    pub contact_iterations_max: usize,
    /// Wall time of the jump step, s, and of each node's calls in its passage, s.
    pub wall_seconds: f64,
    pub node_seconds: BTreeMap<String, f64>,
    /// The passage's wall time by phase, s: `setup` (nodes started, checked and set up),
    /// `static_start`, `windows`, `settle_and_rest` (the jump step and the track's rest on the
    /// settled soil) and `records` (collecting and writing them).
    #[serde(default)]
    pub phase_seconds: BTreeMap<String, f64>,
    /// True if the step reused the last simulated passage's load cycles (`[study]
    /// predicted_capped_steps`): its dynamic fields are that passage's.
    pub predicted: bool,
    /// The estimated error of S at A and B, mm, from all predicted steps up to the last
    /// simulated passage (0 if none was predicted; see `orchestrator::passage_prediction`).
    pub prediction_error_a_mm: f64,
    pub prediction_error_b_mm: f64,
    /// The estimated error of the profile's other quantities (the bending angles, the TQIs,
    /// the largest settlement), in their fields' units, by field name: how far each moves when
    /// the surface settles by the per-column error estimate more or less
    /// ([`crate::passage_prediction::quantity_errors`]). Empty if none was predicted.
    #[serde(default)]
    pub prediction_errors: BTreeMap<String, f64>,
}

/// The settlement quantities of a jump record from the surface columns' settlement (m) and its
/// layers' parts: the centre line's largest settlement and where, S at A and B, the layers'
/// shares there, the bending angle. The study and the calibration's replay
/// ([`crate::calibrate::replay`]) both fill them here, so neither imports the other.
pub(crate) fn settlement_fields(st: &StudySettings, columns: &[[f64; 2]], settlement: &[f64], layers: &[String], layer_settlement: &[Vec<f64>], record: &mut JumpRecord) {
    let surface = Surface::new(columns);
    let total = |c: usize| settlement[c];
    let xs = surface.xs();
    let centre: Vec<f64> = xs.iter().map(|&x| surface.at(x, 0.0, &total)).collect();
    let (imax, smax) = centre.iter().enumerate().fold((0, f64::MIN), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
    let shares = |x: f64| -> BTreeMap<String, f64> {
        let s = surface.at(x, 0.0, &total);
        layers
            .iter()
            .enumerate()
            .map(|(l, name)| {
                let v = surface.at(x, 0.0, &|c: usize| layer_settlement[c][l]);
                (name.clone(), if s > 0.0 { v / s } else { 0.0 })
            })
            .collect()
    };
    let bending = tttz_analysis::bending_angle(&xs, &centre, st.bending_chord);
    record.max_settlement_mm = smax.max(0.0) * 1e3;
    record.max_settlement_x_m = xs.get(imax).copied().unwrap_or(0.0);
    record.settlement_a_mm = surface.at(st.point_a, 0.0, &total) * 1e3;
    record.settlement_b_mm = surface.at(st.point_b, 0.0, &total) * 1e3;
    record.layer_shares_a = shares(st.point_a);
    record.layer_shares_b = shares(st.point_b);
    record.bending_angle_permille = bending.as_ref().map_or(0.0, |b| b.angle * 1e3);
    record.bending_angle_x_m = bending.as_ref().map_or(0.0, |b| b.x);
    record.bending_angle_secant_permille = secant_bending_angle(&xs, &centre, st.bending_secant_from) * 1e3;
}

/// The secant from `x0` to the largest settlement beyond it: (S_max - S(x0)) / (x_max - x0),
/// rad; 0 if the settlement does not grow beyond `x0`.
pub(crate) fn secant_bending_angle(xs: &[f64], centre: &[f64], x0: f64) -> f64 {
    let s0 = tttz_analysis::interpolate(xs, centre, x0);
    let (x, s) = xs.iter().zip(centre).filter(|(x, _)| **x > x0).fold((x0, f64::MIN), |a, (&x, &s)| if s > a.1 { (x, s) } else { a });
    if x > x0 && s > s0 {
        (s - s0) / (x - x0)
    } else {
        0.0
    }
}

/// The centre line's settlement (m) at the cross-sections of the surface columns: (x, S).
pub(crate) fn centre_line(columns: &[[f64; 2]], settlement: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let surface = Surface::new(columns);
    let xs = surface.xs();
    let centre = xs.iter().map(|&x| surface.at(x, 0.0, &|c: usize| settlement[c])).collect();
    (xs, centre)
}
