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
//! and scatter about them as much as between those two when they do not). It covers S; the
//! TQI, which the unilateral contact's voids make jumpy, it does not (the default study with 3
//! predicted steps after each capped passage: S within 0.4%, TQI within 4.2%).

use serde::{Deserialize, Serialize};
use settlement_node::layerwise::{Cell, Columns};
use settlement_node::li_selig::{Hardening, LiSelig};
use tttz_protocol::Cells;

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

/// Per surface column, the estimated settlement error (m) of `steps` predicted on `held`
/// stresses (Pa, per cell) when the passage after them has `next` stresses: Σ_steps Σ_cells h
/// |Δε(next) - Δε(held)|, each cell's model from `models` (per cell) and strain `strain` (for
/// strain hardening).
pub fn settlement_error(cells: &Cells, models: &[LiSelig], hardening: Hardening, strain: &[f64], held: &[f64], next: &[f64], steps: &[PredictedStep]) -> Vec<f64> {
    let list: Vec<Cell> = (0..cells.heights.len()).map(|e| Cell { column: cells.column[e] as usize, height: cells.heights[e], layer: cells.layer[e] as usize }).collect();
    let columns = Columns::new(&list, cells.layers.len());
    let mut difference = vec![0.0; list.len()];
    for s in steps {
        let (n0, dn) = (s.cycles_before as f64, s.cycles as f64);
        for (e, d) in difference.iter_mut().enumerate() {
            let eps0 = strain.get(e).copied().unwrap_or(0.0);
            *d += (models[e].increment(hardening, next[e], n0, eps0, dn) - models[e].increment(hardening, held[e], n0, eps0, dn)).abs();
        }
    }
    columns.settlement(&difference)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let e = settlement_error(&cells, &[m], Hardening::Time, &[0.0], &[10e3], &[11e3], &steps);
        let growth = |s: f64| 0.0085 * (s / 200e3).powf(1.16) * (2_000f64.powf(0.14) - 1_000f64.powf(0.14));
        assert!((e[0] - 2.0 * (growth(11e3) - growth(10e3))).abs() < 1e-15, "{e:?}");
    }
}
