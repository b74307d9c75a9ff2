//! The fast path: the Li-Selig accumulation (Eq. 13a-c) run again over the deviator stresses a
//! simulated study stored, with other Li-Selig parameters, and no new dynamics.
//!
//! The soil is linear, so a passage's stresses do not depend on the Li-Selig parameters; they
//! depend on them only through the settlement they feed back into the track (rail
//! irregularity, voids). The replay takes for each of its jump steps the stored stresses of the
//! passage whose track had settled as much ([`Mapping::Level`]: interpolated in the largest
//! centre-line settlement before the passage). Its error estimate per output is the larger of
//! two differences: to the replay by jump-step index ([`Mapping::Index`], the other natural
//! reading of "the stored stresses") and to the replay on the first passage's stresses alone
//! ([`Mapping::First`], no feedback at all): the fast path keeps at least the part of the
//! feedback that follows the settlement's level, so it errs by no more than the whole feedback.

use std::path::{Path, PathBuf};

use settlement_node::jump_step::Accumulation;
use settlement_node::layerwise::{Cell, Columns};
use settlement_node::li_selig::LiSelig;
use settlement_node::node::SettlementSection;
use tttz_protocol::ports::SOIL_DEVIATOR_STRESS;
use tttz_protocol::{Cells, Role};

use super::outcome::Outcome;
use crate::error::RunError;
use crate::jump_record::JumpRecord;
use crate::scenario::{Scenario, ScenarioError};

/// Which stored passage's stresses a replayed jump step takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mapping {
    /// The passage whose track had settled as much (largest centre-line settlement before it),
    /// interpolated linearly between passages, the last one's beyond.
    Level,
    /// Jump step k takes passage k's (the last one's beyond).
    Index,
    /// Every step takes the first passage's: no feedback of the settlement.
    First,
}

/// A finished study's cells and stored stresses.
pub struct StoredStudy {
    pub dir: PathBuf,
    pub scenario: Scenario,
    pub cells: Cells,
    /// Per jump step: every element's representative cycle deviator stress, Pa.
    pub stresses: Vec<Vec<f64>>,
    /// Per jump step: the largest centre-line settlement before its passage, m.
    pub levels: Vec<f64>,
}

/// The cells the soil node of `scenario` describes on `soil_deviator_stress` (its `Check`).
pub fn cells_of(scenario: &Scenario) -> Result<Cells, RunError> {
    let checked = crate::check::check_scenario(scenario)?;
    checked
        .nodes
        .iter()
        .filter(|n| n.role == Role::Soil)
        .flat_map(|n| n.report.outputs.iter())
        .find(|p| p.name == SOIL_DEVIATOR_STRESS)
        .and_then(|p| p.cells.clone())
        .ok_or_else(|| ScenarioError { field: "soil.model".into(), reason: "the calibration needs a soil node that describes its elements (the continuum soil)".into() }.into())
}

impl StoredStudy {
    /// Read the study in `dir` (its scenario, `summary.json` and every
    /// `settlement/step-KKK-elements.csv`); `cells` as [`cells_of`] its scenario gives them.
    pub fn read(dir: &Path, cells: Cells) -> Result<Self, RunError> {
        let scenario = Scenario::from_file(&dir.join("scenario.toml"))?;
        let outcome = Outcome::read(dir)?;
        if outcome.records.is_empty() {
            return Err(RunError::malformed(dir.join("summary.json"), "the study has no jump steps"));
        }
        let n = cells.layer.len();
        let mut stresses = Vec::new();
        let mut levels = Vec::new();
        for (i, r) in outcome.records.iter().enumerate() {
            let path = dir.join("settlement").join(format!("step-{:03}-elements.csv", r.step));
            let (header, rows) = crate::report::read_csv(&path)?;
            let col = header.iter().position(|h| h == "deviator_stress_pa").ok_or_else(|| RunError::malformed(&path, "no deviator_stress_pa column"))?;
            if rows.len() != n {
                return Err(RunError::malformed(&path, format!("{} elements; the soil of the study's scenario has {n}", rows.len())));
            }
            stresses.push(rows.iter().map(|row| row[col]).collect());
            levels.push(if i == 0 { 0.0 } else { outcome.records[i - 1].max_settlement_mm * 1e-3 });
        }
        Ok(StoredStudy { dir: dir.to_path_buf(), scenario, cells, stresses, levels })
    }

    /// The stresses of a jump step `step` (from 1) whose track has settled `level` (m).
    fn stress_into(&self, mapping: Mapping, step: usize, level: f64, out: &mut [f64]) {
        let last = self.stresses.len() - 1;
        let (a, b, w) = match mapping {
            Mapping::First => (0, 0, 0.0),
            Mapping::Index => (last.min(step - 1), last.min(step - 1), 0.0),
            Mapping::Level => match (0..last).rev().find(|&k| self.levels[k] <= level) {
                Some(k) if self.levels[k + 1] > self.levels[k] => (k, k + 1, ((level - self.levels[k]) / (self.levels[k + 1] - self.levels[k])).min(1.0)),
                Some(k) => (k, k, 0.0),
                None if level >= self.levels[last] => (last, last, 0.0),
                None => (0, 0, 0.0),
            },
        };
        for (e, o) in out.iter_mut().enumerate() {
            *o = (1.0 - w) * self.stresses[a][e] + w * self.stresses[b][e];
        }
    }
}

/// The study's settlement with the `[settlement]` of `scenario` on the stored stresses: one
/// jump record per step (the settlement's fields; the dynamic ones stay 0) and the centre line.
pub fn replay(stored: &StoredStudy, scenario: &Scenario, mapping: Mapping) -> Result<Outcome, RunError> {
    let node = scenario.node(Role::Settlement).ok_or_else(|| ScenarioError { field: "settlement".into(), reason: "a calibration needs a study".into() })?;
    let section = SettlementSection::parse(&node.section).map_err(|e| crate::check::in_process_error(Role::Settlement, e))?;
    let cells = &stored.cells;
    let n = cells.layer.len();
    let models: Vec<LiSelig> = cells
        .layer
        .iter()
        .map(|&l| {
            let name = &cells.layers[l as usize];
            section.layers.get(name).copied().ok_or_else(|| ScenarioError { field: format!("settlement.layers.{name}"), reason: "no Li-Selig parameters for this soil layer".into() })
        })
        .collect::<Result<_, _>>()?;
    let list: Vec<Cell> = (0..n).map(|e| Cell { column: cells.column[e] as usize, height: cells.heights[e], layer: cells.layer[e] as usize }).collect();
    let columns = Columns::new(&list, cells.layers.len());
    let settings = section.jump_settings();
    let mut acc = Accumulation::new(n);
    let mut stress = vec![0.0; n];
    let mut outcome = Outcome::default();
    let mut level = 0.0;
    for step in 1..=scenario.study.max_jump_steps {
        stored.stress_into(mapping, step, level, &mut stress);
        let jump = acc.jump(&models, &stress, &columns, &settings);
        if jump.cycles == 0 {
            break;
        }
        let settlement = acc.settlement(&columns);
        let layer_settlement = columns.layer_settlement(&acc.strain);
        let mut record = JumpRecord { step, cycles: jump.cycles, total_cycles: acc.cycles, threshold_exceeded: jump.threshold_exceeded, max_increment_mm: jump.max_increment * 1e3, ..Default::default() };
        crate::study::settlement_fields(&scenario.study, &cells.columns, &settlement, &cells.layers, &layer_settlement, &mut record);
        level = record.max_settlement_mm * 1e-3;
        outcome.records.push(record);
        outcome.centre.push(crate::study::centre_line(&cells.columns, &settlement));
        if acc.done(&settings) {
            break;
        }
    }
    Ok(outcome)
}

/// The largest relative difference of S at A, S at B and N_p between a replay `a` and a study
/// `b` over the study's jump steps (1 if the replay has fewer; a study stopped early has fewer).
pub fn difference(a: &Outcome, b: &Outcome) -> f64 {
    if a.records.len() < b.records.len() {
        return 1.0;
    }
    let rel = |x: f64, y: f64| if x == y { 0.0 } else { (x - y).abs() / x.abs().max(y.abs()) };
    a.records
        .iter()
        .zip(&b.records)
        .map(|(r, s)| rel(r.settlement_a_mm, s.settlement_a_mm).max(rel(r.settlement_b_mm, s.settlement_b_mm)).max(rel(r.total_cycles as f64, s.total_cycles as f64)))
        .fold(0.0, f64::max)
}
