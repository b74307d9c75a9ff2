//! Predicted passages (issue 19, `[study] predicted_capped_steps`, off by default): once a jump
//! step runs at the cap (ΔN_k = `settlement.max_cycles_per_step`), the number of cycles of the
//! next steps no longer depends on the stresses, and the stresses change little from passage to passage (the
//! settlement grows by a few per cent per step there). Such a step can reuse the last simulated
//! passage's load cycles (the settlement node's `Resettle`) instead of simulating its own.
//!
//! Measured first on a finished default study by replaying Li-Selig over its stored stresses
//! (docs/measurements/passage-prediction-emulation.patch): before the cap, skipping every second
//! passage moves N_p by 6% (ΔN_k follows the threshold, and N ~ σ^(-m/b) amplifies a stress error
//! tenfold); after it, simulating one passage in three moves S at A by 0.5% and N_p not at all.
//!
//! The error estimate: when the next passage is simulated, each predicted step's strain
//! increment is computed again on that passage's stresses; the difference, summed over depth
//! per column and over the predicted steps, is the estimated error of those steps' settlement
//! (the stresses of the skipped passages lie between the two simulated ones' when they drift,
//! and scatter about them as much as between those two when they do not): the error of S at A
//! and B.
//!
//! The profile's other quantities (the largest settlement, the bending angles, the TQIs) follow
//! the settlement through the track's rest on it, voids and all: their estimate is the larger of
//! how far each moves when the track rests on the surface shifted by the signed per-column
//! difference of the two stresses' settlement, and by its negative (two more `RestOn` of the
//! track per simulated passage after predicted steps), and the bound the shift's size gives
//! ([`group_difference`], [`perturbed_settlement`], [`quantity_errors`]). On the default study
//! with 3 predicted steps per group they hold for S, the largest settlement, the bending angles
//! and nearly for the TQIs of I_a (1.34% against 1.29% at the last step); the TQI of the total
//! irregularity, which the voids make jumpy, moves by up to 4.2% against estimates of about 1%
//! (README "The default study (measured)").

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use settlement_node::layerwise::{Cell, Columns};
use settlement_node::li_selig::{Hardening, LiSelig};
use tttz_analysis::Surface;
use tttz_protocol::{Cells, RestReport, SettleReport};

use crate::jump_record::JumpRecord;
use crate::scenario::StudySettings;

/// The jump record's fields whose prediction error [`quantity_errors`] estimates, by their
/// names in the record (S at A and B have their own, `prediction_error_a_mm` and `_b_mm`).
pub const ESTIMATED: [(&str, fn(&JumpRecord) -> f64); 7] = [
    ("max_settlement_mm", |r| r.max_settlement_mm),
    ("bending_angle_permille", |r| r.bending_angle_permille),
    ("bending_angle_secant_permille", |r| r.bending_angle_secant_permille),
    ("tqi_left_mm", |r| r.tqi_left_mm),
    ("tqi_right_mm", |r| r.tqi_right_mm),
    ("tqi_settlement_left_mm", |r| r.tqi_settlement_left_mm),
    ("tqi_settlement_right_mm", |r| r.tqi_settlement_right_mm),
];

/// A record's value of the [`ESTIMATED`] field `name` (NaN for another name).
fn quantity(record: &JumpRecord, name: &str) -> f64 {
    ESTIMATED.iter().find(|(n, _)| *n == name).map_or(f64::NAN, |(_, field)| field(record))
}

/// The surface of `report` settled by `sign` times the per-column shift `error` (m, signed,
/// [`GroupDifference::shift`]) more: what the track rests on to estimate the other quantities' error.
/// Only the profile is filled (its record reads the columns, their settlement and its layers).
pub fn perturbed_settlement(report: &SettleReport, error: &[f64], sign: f64) -> SettleReport {
    SettleReport {
        columns: report.columns.clone(),
        settlement: report.settlement.iter().enumerate().map(|(c, s)| s + sign * error.get(c).copied().unwrap_or(0.0)).collect(),
        layers: report.layers.clone(),
        layer_settlement: report.layer_settlement.clone(),
        ..Default::default()
    }
}

/// The estimated error of each [`ESTIMATED`] field of `record` (on `rest`, the surface's
/// `columns`) from the predicted steps' settlement `shift` (m per column, signed,
/// [`GroupDifference::shift`]) and the records and rests of the surface shifted by it and by its
/// negative (`perturbed`): the larger of the field's change on those and the bound the shift's
/// size gives a change of its pattern's signs, which the shifted surfaces do not try (the TQI
/// of the total irregularity, whose gradient is the initial irregularity's own pattern, moves
/// by twice the shifted surfaces' change on the `quick` study; on the default study it still
/// moves by more than the bound where voids open or close that the shifted surfaces keep):
/// - the largest settlement: `max |shift|` along the centre line;
/// - the chord bending angle (the steepest chord of the profile): the steepest chord of the shift;
/// - the secant bending angle: `(max |shift| + |shift(x0)|) / (x_max - x0)`;
/// - the TQIs of a rail (standard deviations, Eq. 20): the standard deviation of the rail's change
///   at rest on the shifted surfaces (`|std(a + b) - std(a)| <= std(b)`), the same for the total
///   irregularity and for I_a alone.
pub fn quantity_errors(st: &StudySettings, record: &JumpRecord, rest: &RestReport, columns: &[[f64; 2]], shift: &[f64], perturbed: &[(JumpRecord, RestReport)]) -> BTreeMap<String, f64> {
    let surface = Surface::new(columns);
    let xs = surface.xs();
    let centre: Vec<f64> = xs.iter().map(|&x| surface.at(x, 0.0, &|c| shift.get(c).copied().unwrap_or(0.0))).collect();
    let largest = centre.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let chord = tttz_analysis::bending_angle(&xs, &centre, st.bending_chord).map_or(0.0, |b| b.angle);
    let run = record.max_settlement_x_m - st.bending_secant_from;
    let secant = if run > 0.0 { (largest + tttz_analysis::interpolate(&xs, &centre, st.bending_secant_from).abs()) / run } else { 0.0 };
    let rail = |r: usize| -> f64 {
        perturbed
            .iter()
            .map(|(_, p)| {
                let change: Vec<f64> = p.rails[r].iter().zip(&rest.rails[r]).map(|(a, b)| a - b).collect();
                tttz_analysis::tqi_over(&rest.rail_x, &change, st.tqi_x[0], st.tqi_x[1])
            })
            .fold(0.0, f64::max)
    };
    let (left, right) = (rail(0), rail(1));
    let bound = |name: &str| -> f64 {
        1e3 * match name {
            "max_settlement_mm" => largest,
            "bending_angle_permille" => chord,
            "bending_angle_secant_permille" => secant,
            "tqi_left_mm" | "tqi_settlement_left_mm" => left,
            "tqi_right_mm" | "tqi_settlement_right_mm" => right,
            _ => 0.0,
        }
    };
    ESTIMATED
        .iter()
        .map(|&(name, field)| {
            let v = field(record);
            let moved = perturbed.iter().map(|(p, _)| (field(p) - v).abs()).fold(0.0, f64::max);
            (name.to_string(), moved.max(bound(name)))
        })
        .collect()
}

/// Every estimate within `tolerance` of its quantity's value in `record`: `at_ab`, S at A and B
/// (m), and `errors`, the other quantities' ([`quantity_errors`]).
pub fn within_tolerance(record: &JumpRecord, at_ab: [f64; 2], errors: &BTreeMap<String, f64>, tolerance: f64) -> bool {
    at_ab[0] * 1e3 <= tolerance * record.settlement_a_mm && at_ab[1] * 1e3 <= tolerance * record.settlement_b_mm && errors.iter().all(|(name, e)| *e <= tolerance * quantity(record, name).abs())
}

/// A jump step whose passage was predicted: N_p before it and its ΔN_k.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PredictedStep {
    pub cycles_before: u64,
    pub cycles: u64,
}

/// The predicted steps since the last simulated passage, whose error the next simulated passage
/// estimates: the jump step whose stresses they reused (its `settlement/step-KKK-elements.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PendingPrediction {
    pub from_step: usize,
    pub steps: Vec<PredictedStep>,
}

/// May the step after one that settled `report_cycles` (ΔN_k), ending at N_p = `total_after`,
/// reuse its passage? Only at the cap, within the threshold, and never as the study's last step
/// (the one reaching N_T), so that a simulated passage follows every predicted step and
/// estimates its error.
pub fn may_predict(cycles: u64, threshold_exceeded: bool, total_after: u64, cap: u64, total: u64) -> bool {
    cycles == cap && !threshold_exceeded && total_after.saturating_add(cap) < total
}

/// How many steps after simulated step `k` may be predicted: at most `predicted_capped_steps`,
/// and none that would be the study's last allowed one (`max_jump_steps`): a study stopped there
/// still ends on a simulated passage, which estimates the group before it.
pub fn predictable_after(k: usize, predicted_capped_steps: usize, max_jump_steps: usize) -> usize {
    predicted_capped_steps.min(max_jump_steps.saturating_sub(k + 1))
}

/// What the predicted steps' settlement would be on the next passage's stresses, per surface
/// column, m: [`group_difference`].
#[derive(Debug, Clone, PartialEq)]
pub struct GroupDifference {
    /// The estimated error: Σ_steps Σ_cells h |Δε(next) - Δε(held)|.
    pub error: Vec<f64>,
    /// The same sum with its signs, Σ_steps Σ_cells h (Δε(next) - Δε(held)): how the settlement
    /// would differ, column by column. The profile's quantities (the TQI above all, a standard
    /// deviation along the track) depend on the pattern of the signs, which `error` loses.
    pub shift: Vec<f64>,
}

/// The difference of `steps` predicted on `held` stresses (Pa, per cell) when the passage after
/// them has `next` stresses, each cell's model from `models` (per cell) and strain `strain`
/// (for strain hardening); each cell's increments computed once for both sums.
pub fn group_difference(cells: &Cells, models: &[LiSelig], hardening: Hardening, strain: &[f64], held: &[f64], next: &[f64], steps: &[PredictedStep]) -> GroupDifference {
    let list: Vec<Cell> = (0..cells.heights.len()).map(|e| Cell { column: cells.column[e] as usize, height: cells.heights[e], layer: cells.layer[e] as usize }).collect();
    let columns = Columns::new(&list, cells.layers.len());
    let (mut magnitude, mut signed) = (vec![0.0; list.len()], vec![0.0; list.len()]);
    for s in steps {
        let (n0, dn) = (s.cycles_before as f64, s.cycles as f64);
        for e in 0..list.len() {
            let eps0 = strain.get(e).copied().unwrap_or(0.0);
            let d = models[e].increment(hardening, next[e], n0, eps0, dn) - models[e].increment(hardening, held[e], n0, eps0, dn);
            magnitude[e] += d.abs();
            signed[e] += d;
        }
    }
    GroupDifference { error: columns.settlement(&magnitude), shift: columns.settlement(&signed) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimate is the larger of the fields' moves on the shifted surfaces and the shift's
    /// bounds: a shift rising by 0.1 mm over 10 m of a straight track.
    #[test]
    fn the_other_quantities_error_is_the_larger_of_their_move_and_the_shifts_bound() {
        let st = StudySettings::default();
        let columns: Vec<[f64; 2]> = (0..=30).map(|i| [i as f64, 0.0]).collect();
        let shift: Vec<f64> = columns.iter().map(|c| 1e-4 * (c[0] / 10.0).min(1.0)).collect();
        let rail_x: Vec<f64> = (0..=300).map(|i| 0.1 * i as f64).collect();
        let flat = RestReport { rail_x: rail_x.clone(), rails: [vec![0.0; 301], vec![0.0; 301]], ..Default::default() };
        let on = |sign: f64| {
            let w: Vec<f64> = rail_x.iter().map(|x| sign * 1e-4 * (x / 10.0).min(1.0)).collect();
            RestReport { rail_x: rail_x.clone(), rails: [w.clone(), w], ..Default::default() }
        };
        let record = JumpRecord { tqi_left_mm: 0.50, tqi_right_mm: 0.4, tqi_settlement_left_mm: 0.5, tqi_settlement_right_mm: 0.4, bending_angle_permille: 0.20, bending_angle_secant_permille: 0.1, max_settlement_mm: 3.0, max_settlement_x_m: 13.0, ..Default::default() };
        let up = JumpRecord { tqi_left_mm: 0.60, bending_angle_permille: 0.2001, ..record.clone() };
        let down = JumpRecord { tqi_left_mm: 0.47, ..record.clone() };
        let e = quantity_errors(&st, &record, &flat, &columns, &shift, &[(up, on(1.0)), (down, on(-1.0))]);
        assert_eq!(e.len(), ESTIMATED.len());
        assert!((e["tqi_left_mm"] - 0.1).abs() < 1e-12, "the move, larger than the bound: {e:?}");
        // The rail's change over x = 3-23 m: 0.01 mm a metre to 10 m, then flat.
        let w: Vec<f64> = rail_x.iter().filter(|&&x| (3.0..=23.0).contains(&x)).map(|x| 1e-1 * (x / 10.0).min(1.0)).collect();
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        let std = (w.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / w.len() as f64).sqrt();
        assert!((e["tqi_right_mm"] - std).abs() < 1e-9 && (e["tqi_settlement_right_mm"] - std).abs() < 1e-9, "{e:?} against {std}");
        assert!((e["max_settlement_mm"] - 0.1).abs() < 1e-12);
        assert!((e["bending_angle_permille"] - 0.1 * 5.6 / 10.0 / 5.6).abs() < 1e-12, "the shift's steepest 5.6 m chord: 0.056 mm");
        assert!((e["bending_angle_secant_permille"] - (0.1 + 0.03) / 10.0).abs() < 1e-12);
        assert!(!within_tolerance(&record, [0.0; 2], &e, 0.05), "the TQI's 0.1 of 0.50 mm is 20%");
        assert!(within_tolerance(&record, [0.0; 2], &e, 0.21));
        let at = JumpRecord { settlement_a_mm: 2.0, settlement_b_mm: 1.0, ..record };
        assert!(within_tolerance(&at, [0.4e-3, 0.2e-3], &e, 0.21) && !within_tolerance(&at, [0.4e-3, 0.3e-3], &e, 0.21), "S at B: 0.3 of 1.0 mm");
    }

    #[test]
    fn only_capped_steps_that_are_not_the_last_are_predicted() {
        assert!(may_predict(500, false, 2_000, 500, 3_000));
        assert!(!may_predict(499, false, 2_000, 500, 3_000), "below the cap the threshold sets dN");
        assert!(!may_predict(500, true, 2_000, 500, 3_000));
        assert!(!may_predict(500, false, 2_500, 500, 3_000), "it would be the last step");
        assert_eq!(predictable_after(5, 3, 100), 3);
        assert_eq!(predictable_after(5, 3, 9), 3, "steps 6-8, then 9 simulated");
        assert_eq!(predictable_after(5, 3, 8), 2, "steps 6-7, then 8 (the last allowed) simulated");
        assert_eq!(predictable_after(5, 3, 6), 0, "step 6 is the last allowed: simulated");
        assert_eq!(predictable_after(5, 3, 5), 0);
    }

    /// Time hardening: the estimate of one cell is h a ((σ1/σs)^m - (σ0/σs)^m) ((N+dN)^b - N^b).
    #[test]
    fn the_error_is_the_increment_on_the_next_stresses_less_the_held() {
        let cells = Cells { heights: vec![2.0], layer: vec![0], layers: vec!["body".into()], column: vec![0], columns: vec![[0.0, 0.0]], ..Default::default() };
        let m = LiSelig { a_percent: 0.85, b: 0.14, m: 1.16, static_strength: 200e3 };
        let steps = [PredictedStep { cycles_before: 1_000, cycles: 500 }, PredictedStep { cycles_before: 1_500, cycles: 500 }];
        let growth = |s: f64| 0.0085 * (s / 200e3).powf(1.16) * (2_000f64.powf(0.14) - 1_000f64.powf(0.14));
        let up = group_difference(&cells, &[m], Hardening::Time, &[0.0], &[10e3], &[11e3], &steps);
        assert!((up.error[0] - 2.0 * (growth(11e3) - growth(10e3))).abs() < 1e-15, "{up:?}");
        assert_eq!(up.shift, up.error, "one cell whose stress rose: the same sum");
        let down = group_difference(&cells, &[m], Hardening::Time, &[0.0], &[11e3], &[10e3], &steps);
        assert_eq!(down.error, up.error);
        assert_eq!(down.shift[0], -up.shift[0], "the shift keeps the sign");
    }
}
