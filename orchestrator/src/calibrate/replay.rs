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

use settlement_node::cycles::representative_stress;
use settlement_node::jump_step::Accumulation;
use settlement_node::layerwise::Columns;
use settlement_node::li_selig::LiSelig;
use settlement_node::node::SettlementSection;
use settlement_node::parts::Parts;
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
    /// Per jump step: every element's load-cycle amplitudes (`step-KKK-cycles.parquet`), from
    /// which a replay with another Li-Selig m weighs its stresses again; `None` if a step lacks
    /// them (a study of protocol 6 or older, or a settlement node that does not send them).
    pub cycles: Option<Vec<CycleAmplitudes>>,
    /// Per element: the m its stored stresses were weighed with (its layer's in the study).
    pub m: Vec<f64>,
}

/// One passage's load-cycle amplitudes, Pa: `per_element` per element, element after element,
/// NaN where an element had fewer.
pub struct CycleAmplitudes {
    pub per_element: usize,
    pub values: Vec<f64>,
}

impl CycleAmplitudes {
    /// Read `settlement/step-KKK-cycles.parquet` (columns `cycle_1`, ..., a row per element).
    fn read(path: &Path, n: usize) -> Result<Self, RunError> {
        let table = tttz_table::read(path)?;
        if table.rows() != n {
            return Err(RunError::malformed(path, format!("{} elements; the soil of the study's scenario has {n}", table.rows())));
        }
        let per_element = table.columns.len();
        let mut values = vec![0.0; n * per_element];
        for (i, column) in table.columns.iter().enumerate() {
            for (e, &v) in column.iter().enumerate() {
                values[e * per_element + i] = v;
            }
        }
        Ok(CycleAmplitudes { per_element, values })
    }

    /// The representative stress (`cycles::representative_stress`, as the settlement node
    /// weighs them) of each (element, Li-Selig m) of `of`: per element, or per part of the
    /// graded layers.
    fn representative(&self, of: impl Iterator<Item = (usize, f64)>) -> Vec<f64> {
        let mut row = Vec::with_capacity(self.per_element);
        of.map(|(e, m)| {
            row.clear();
            row.extend(self.values[e * self.per_element..(e + 1) * self.per_element].iter().copied().filter(|v| !v.is_nan()));
            representative_stress(&row, m)
        })
        .collect()
    }
}

/// The Li-Selig models of `scenario`'s `[settlement]`: every cell's by its (centroid's) layer,
/// and the parts of the graded layers ([`Parts`]) with each part's.
pub(crate) struct Models {
    pub section: SettlementSection,
    pub per_element: Vec<LiSelig>,
    pub parts: Parts,
    pub per_part: Vec<LiSelig>,
}

pub(crate) fn models_of(scenario: &Scenario, cells: &Cells) -> Result<Models, RunError> {
    let node = scenario.node(Role::Settlement).ok_or_else(|| ScenarioError { field: "settlement".into(), reason: "a calibration needs a study".into() })?;
    let section = SettlementSection::parse(&node.section).map_err(|e| crate::check::in_process_error(Role::Settlement, e))?;
    let model = |l: usize| {
        let name = &cells.layers[l];
        section.layers.get(name).copied().ok_or_else(|| ScenarioError { field: format!("settlement.layers.{name}"), reason: "no Li-Selig parameters for this soil layer".into() })
    };
    let per_element = cells.layer.iter().map(|&l| model(l as usize)).collect::<Result<_, _>>()?;
    let parts = Parts::new(cells, section.cell_layers).map_err(|reason| ScenarioError { field: "soil.model".into(), reason: format!("the soil's cells: {reason}") })?;
    let per_part = parts.cells.iter().map(|c| model(c.layer)).collect::<Result<_, _>>()?;
    Ok(Models { section, per_element, parts, per_part })
}

impl StoredStudy {
    /// Read the study in `dir` (its scenario, `summary.json` and every
    /// `settlement/step-KKK-elements.csv`); `cells` as [`crate::soil_mesh::cells_of`] its scenario gives them.
    pub fn read(dir: &Path, cells: Cells) -> Result<Self, RunError> {
        let scenario = Scenario::from_file(&dir.join("scenario.toml"))?;
        let outcome = Outcome::read(dir)?;
        if outcome.records.is_empty() {
            return Err(RunError::malformed(dir.join("summary.json"), "the study has no jump steps"));
        }
        let n = cells.layer.len();
        let mut stresses = Vec::new();
        let mut levels = Vec::new();
        let mut cycles = Some(Vec::new());
        for (i, r) in outcome.records.iter().enumerate() {
            let path = dir.join("settlement").join(format!("step-{:03}-cycles.parquet", r.step));
            if path.is_file() {
                let c = CycleAmplitudes::read(&path, n)?;
                cycles.as_mut().map(|all| all.push(c));
            } else {
                cycles = None;
            }
            let path = dir.join("settlement").join(format!("step-{:03}-elements.csv", r.step));
            let (header, rows) = crate::report::read_csv(&path)?;
            let col = header.iter().position(|h| h == "deviator_stress_pa").ok_or_else(|| RunError::malformed(&path, "no deviator_stress_pa column"))?;
            if rows.len() != n {
                return Err(RunError::malformed(&path, format!("{} elements; the soil of the study's scenario has {n}", rows.len())));
            }
            stresses.push(rows.iter().map(|row| row[col]).collect());
            levels.push(if i == 0 { 0.0 } else { outcome.records[i - 1].max_settlement_mm * 1e-3 });
        }
        let models = models_of(&scenario, &cells)?.per_element;
        // The cycles weighed with the study's own m must give its stored stresses (9 digits).
        for (c, (r, stored)) in cycles.iter().flatten().zip(outcome.records.iter().zip(&stresses)) {
            let worst = c.representative(models.iter().enumerate().map(|(e, l)| (e, l.m))).iter().zip(stored).map(|(a, b): (&f64, &f64)| (a - b).abs() / b.abs().max(1.0)).fold(0.0, f64::max);
            if !(worst < 1e-6) {
                return Err(RunError::malformed(dir.join("settlement").join(format!("step-{:03}-cycles.parquet", r.step)), format!("its cycles weighed with the study's m differ from the stored stresses by {worst:.1e} (relative)")));
            }
        }
        let m = models.iter().map(|l| l.m).collect();
        Ok(StoredStudy { dir: dir.to_path_buf(), scenario, cells, stresses, levels, cycles, m })
    }

    /// The stresses of a jump step `step` (from 1) whose track has settled `level` (m), from
    /// `stresses` (the stored ones or those weighed again for another m).
    fn stress_into(&self, stresses: &[Vec<f64>], mapping: Mapping, step: usize, level: f64, out: &mut [f64]) {
        let last = stresses.len() - 1;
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
            *o = (1.0 - w) * stresses[a][e] + w * stresses[b][e];
        }
    }
}

/// The study's settlement with the `[settlement]` of `scenario` on the stored stresses: one
/// jump record per step (the settlement's fields; the dynamic ones stay 0) and the centre line.
pub fn replay(stored: &StoredStudy, scenario: &Scenario, mapping: Mapping) -> Result<Outcome, RunError> {
    let cells = &stored.cells;
    let Models { section, parts, per_part: models, .. } = models_of(scenario, cells)?;
    let n = parts.len();
    // Another m (or a graded part of another layer) weighs the passages' cycles differently
    // (Eq. 13a's representative stress).
    let reweighed: Option<Vec<Vec<f64>>> = match models.iter().zip(&parts.element).position(|(l, &e)| l.m != stored.m[e]) {
        None if parts.one_per_element() => None,
        None => Some(stored.stresses.iter().map(|s| parts.element.iter().map(|&e| s[e]).collect()).collect()),
        Some(p) => {
            let cycles = stored.cycles.as_ref().ok_or_else(|| ScenarioError {
                field: format!("settlement.layers.{}.m", cells.layers[parts.cells[p].layer]),
                reason: format!("{} stored no load-cycle amplitudes (settlement/step-KKK-cycles.parquet, written since protocol 7), which the fast path needs to vary m: run the study again or use method = \"full\"", stored.dir.display()),
            })?;
            Some(cycles.iter().map(|c| c.representative(parts.element.iter().zip(&models).map(|(&e, l)| (e, l.m)))).collect())
        }
    };
    let stresses = reweighed.as_deref().unwrap_or(&stored.stresses);
    let columns = Columns::new(&parts.cells, cells.layers.len());
    let settings = section.jump_settings();
    let mut acc = Accumulation::new(n);
    let mut stress = vec![0.0; n];
    let mut outcome = Outcome::default();
    let mut level = 0.0;
    for step in 1..=scenario.study.max_jump_steps {
        stored.stress_into(stresses, mapping, step, level, &mut stress);
        let jump = acc.jump(&models, &stress, &columns, &settings);
        if jump.cycles == 0 {
            break;
        }
        let settlement = acc.settlement(&columns);
        let layer_settlement = columns.layer_settlement(&acc.strain);
        let mut record = JumpRecord { step, cycles: jump.cycles, total_cycles: acc.cycles, threshold_exceeded: jump.threshold_exceeded, max_increment_mm: jump.max_increment * 1e3, ..Default::default() };
        crate::jump_record::settlement_fields(&scenario.study, &cells.columns, &settlement, &cells.layers, &layer_settlement, &mut record);
        level = record.max_settlement_mm * 1e-3;
        outcome.records.push(record);
        outcome.centre.push(crate::jump_record::centre_line(&cells.columns, &settlement));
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
