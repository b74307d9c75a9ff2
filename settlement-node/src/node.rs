//! The settlement node's solver (`model = "li_selig"`): collects the soil's deviator stress per
//! element through a passage, and on the study's `Settle` request turns it into a jump step
//! (paper section 4.1, Steps 2-4): load cycles per bogie ([`cycles`]), one representative
//! stress per element, Li-Selig strain ([`li_selig`]) over the chosen ΔN_k ([`jump_step`]),
//! settlement by layerwise summation ([`layerwise`]).
//!
//! Its committed state, what a checkpoint carries from one passage to the next, is the
//! accumulated strain per element and the cycle count N_p; the stress history is per passage.
//!
//! The stress the soil publishes at a soil step may be that of the step before (a condensed
//! soil, PROTOCOL.md): one soil step (1.2 ms, 0.1 m of travel at 300 km/h) against bogie
//! windows of about 0.1 s, so the samples are taken at the times they arrive.
//!
//! [`cycles`]: crate::cycles
//! [`li_selig`]: crate::li_selig
//! [`jump_step`]: crate::jump_step
//! [`layerwise`]: crate::layerwise

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use tttz_node::{section, Solver, SolverError};
use tttz_protocol::ports::{SOIL_DEVIATOR_STRESS, WHEEL_RAIL_FORCE};
use tttz_protocol::{CheckReport, NodeInfo, PortSpec, Records, SettleReport, SettleRequest, Setup, StudyReply, StudyRequest};

use crate::cycles::{bogie_cycles, representative_stress};
use crate::jump_step::{Accumulation, JumpSettings};
use crate::layerwise::Columns;
use crate::li_selig::{Hardening, LiSelig};
use crate::parts::{CellLayers, Parts};

/// `[settlement]` of the scenario.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettlementSection {
    pub model: Option<String>,
    /// Li-Selig parameters per soil layer, by the layer names the soil node gives its cells.
    pub layers: BTreeMap<String, LiSelig>,
    /// Settlement increment threshold ΔS per jump step, m (paper section 4.1: 0.2 mm).
    pub threshold: f64,
    /// Largest ΔN_k, load cycles (paper: 15,625 trains of 32 axles = 500,000).
    pub max_cycles_per_step: u64,
    /// Total load cycles N_T of the study (paper: 6,408,441 after 30 jump steps).
    pub total_cycles: u64,
    /// `time` (Eq. 13a, the paper's) or `strain` hardening between jump steps.
    pub hardening: Hardening,
    /// Wheelsets per bogie (CRH2: 2); consecutive wheelsets, front first, form the bogies.
    pub wheelsets_per_bogie: usize,
    /// `graded` (default): an element the soil describes as shared by several layers settles
    /// as the sum of its layers' parts ([`crate::parts`]); `centroid`: as its centroid's layer.
    pub cell_layers: CellLayers,
    /// The layers the scenario names (the others keep their defaults): each must be one the
    /// soil has.
    #[serde(skip)]
    pub given: Vec<String>,
}

/// Li-Selig parameters per layer: a, b, m from the paper's Table A.5 for the four layers it
/// gives. The rest are assumptions (README "Assumed parameters"):
/// - subsoil: Li & Selig (1996) Table 2 for lean clay (CL), a = 1.1 %, b = 0.16, m = 2.0;
/// - abutment (concrete): no plastic strain (a = 0);
/// - static strengths σ_s (not in the paper, "from [26,43]"):
///   - gravel wedge 150 kPa: the triaxial strength of unbound graded crushed stone at the
///     confinement it has under point A (it has no unconfined strength): Mohr-Coulomb
///     `q_f = (2 σ3 sin φ + 2 c cos φ)/(1 - sin φ)` with φ = 45°, apparent cohesion c = 20 kPa,
///     σ3 = K0 σv, K0 = 1 - sin φ (Jaky 1944), σv from the track's dead load (4.3 t/m over
///     the 3.1 m baseplate) and the layers above: 149 kPa at the wedge's mid-depth under A;
///   - surface layer 400 kPa, well-compacted graded crushed stone under the slab: strong
///     enough that the thin layer settles little, as the paper finds (S1 < 0.1 mm, about 0.5%);
///   - compacted subgrade fill 300 kPa (bed bottom) and 200 kPa (body), medium clay 100 kPa
///     (subsoil; Terzaghi, Peck and Mesri 1996, Table 11.4: medium clay 50-100 kPa).
pub fn default_layers() -> BTreeMap<String, LiSelig> {
    let l = |a_percent: f64, b: f64, m: f64, static_strength: f64| LiSelig { a_percent, b, m, static_strength };
    BTreeMap::from([
        ("surface".to_string(), l(0.52, 0.15, 1.49, 400e3)),
        ("bed_bottom".to_string(), l(0.39, 0.11, 1.45, 300e3)),
        ("body".to_string(), l(0.85, 0.14, 1.16, 200e3)),
        ("gravel".to_string(), l(0.52, 0.15, 1.47, 150e3)),
        ("subsoil".to_string(), l(1.1, 0.16, 2.0, 100e3)),
        ("abutment".to_string(), l(0.0, 0.15, 1.0, 30e6)),
    ])
}

impl Default for SettlementSection {
    fn default() -> Self {
        let j = JumpSettings::default();
        SettlementSection {
            model: None,
            layers: default_layers(),
            threshold: j.threshold,
            max_cycles_per_step: j.max_cycles_per_step,
            total_cycles: j.total_cycles,
            hardening: j.hardening,
            wheelsets_per_bogie: 2,
            cell_layers: CellLayers::default(),
            given: Vec::new(),
        }
    }
}

impl SettlementSection {
    /// Parse and check `[settlement]`; every error names its field.
    pub fn parse(text: &str) -> Result<Self, SolverError> {
        // A layer the scenario gives in part keeps the defaults of the rest of its parameters.
        let defaults: Vec<(String, toml::Table)> = default_layers().iter().map(|(n, l)| (n.clone(), section::as_table(l))).collect();
        let text = section::fill_named_tables("settlement", text, "layers", &defaults)?;
        let mut s: SettlementSection = section::parse("settlement", &text)?;
        // Layers the scenario names replace the defaults one by one; the others stay.
        s.given = s.layers.keys().cloned().collect();
        let mut layers = default_layers();
        layers.append(&mut s.layers);
        s.layers = layers;
        for (name, l) in &s.layers {
            l.validate().map_err(|(field, reason)| SolverError::config(format!("settlement.layers.{name}.{field}"), reason))?;
        }
        section::positive("settlement.threshold", s.threshold)?;
        if s.max_cycles_per_step == 0 {
            return Err(SolverError::config("settlement.max_cycles_per_step", "must be at least 1"));
        }
        if s.total_cycles == 0 {
            return Err(SolverError::config("settlement.total_cycles", "must be at least 1"));
        }
        section::count("settlement.wheelsets_per_bogie", s.wheelsets_per_bogie, 16)?;
        Ok(s)
    }

    pub fn jump_settings(&self) -> JumpSettings {
        JumpSettings { threshold: self.threshold, max_cycles_per_step: self.max_cycles_per_step, total_cycles: self.total_cycles, hardening: self.hardening }
    }
}

pub struct Settlement {
    section: SettlementSection,
    /// Per element: its centroid layer's Li-Selig model (for the reported stress), centroid x, m.
    element_models: Vec<LiSelig>,
    x: Vec<f64>,
    /// The elements' parts (one per element and layer it holds) and each part's Li-Selig
    /// model: the cells of the summation over depth.
    parts: Parts,
    models: Vec<LiSelig>,
    columns: Columns,
    column_xy: Vec<[f64; 2]>,
    layer_names: Vec<String>,
    /// The passage's committed stress samples: their times, and per time every element's
    /// stress (`samples[k * n + e]`, f32: the cycle extraction needs no more); the pending trial.
    times: Vec<f64>,
    samples: Vec<f32>,
    pending: Option<(f64, Vec<f64>)>,
    /// Strain per part and N_p: changed only by `settle`, which ends the passage, so it is also
    /// the committed state a checkpoint carries.
    state: Accumulation,
    /// The last settled passage's representative stresses (per part, per element), peaks and
    /// cycles per element, which `Resettle` steps on again.
    settled: Option<Settled>,
}

struct Settled {
    part_stress: Vec<f64>,
    stress: Vec<f64>,
    peak_stress: Vec<f64>,
    cycles_per_passage: usize,
}

/// The soil's elements as the settlement node sees them, checked against the section.
struct Plan {
    section: SettlementSection,
    port: PortSpec,
    parts: Parts,
    /// Per part, and per element (its centroid's layer).
    models: Vec<LiSelig>,
    element_models: Vec<LiSelig>,
    memory_bytes: u64,
}

impl Plan {
    fn new(setup: &Setup) -> Result<Self, SolverError> {
        let section = SettlementSection::parse(&setup.section)?;
        let port = setup
            .upstream
            .iter()
            .find(|p| p.name == SOIL_DEVIATOR_STRESS)
            .ok_or_else(|| SolverError::config("settlement.model", "the settlement node needs a soil node that publishes soil_deviator_stress (the continuum soil)"))?
            .clone();
        let cells = port
            .cells
            .as_ref()
            .ok_or_else(|| SolverError::config("soil.model", "the soil node does not describe its elements (cells) on soil_deviator_stress"))?;
        let n = port.len;
        if cells.heights.len() != n || cells.layer.len() != n || cells.column.len() != n || port.points.len() != n {
            return Err(SolverError::Upstream { port: SOIL_DEVIATOR_STRESS.into(), reason: format!("cell geometry for {} of {n} elements", cells.heights.len()) });
        }
        if let Some(name) = section.given.iter().find(|g| !cells.layers.contains(g)) {
            return Err(SolverError::config(format!("settlement.layers.{name}"), format!("the soil has no layer `{name}`; its layers: {}", cells.layers.join(", "))));
        }
        let model_of = |l: usize| -> Result<LiSelig, SolverError> {
            let name = cells.layers.get(l).ok_or_else(|| SolverError::Upstream { port: SOIL_DEVIATOR_STRESS.into(), reason: format!("cell layer {l} has no name") })?;
            section.layers.get(name).copied().ok_or_else(|| SolverError::config(format!("settlement.layers.{name}"), "no Li-Selig parameters for this soil layer"))
        };
        let element_models = cells.layer.iter().map(|&l| model_of(l as usize)).collect::<Result<Vec<_>, _>>()?;
        let parts = Parts::new(cells, section.cell_layers).map_err(|reason| SolverError::Upstream { port: SOIL_DEVIATOR_STRESS.into(), reason })?;
        let models = parts.cells.iter().map(|c| model_of(c.layer)).collect::<Result<Vec<_>, _>>()?;
        // The passage's bogies from the vehicle's wheels (left and right per wheelset).
        if let Some(wheels) = setup.upstream.iter().find(|p| p.name == WHEEL_RAIL_FORCE) {
            let wheelsets = wheels.len / 2;
            if wheelsets % section.wheelsets_per_bogie != 0 {
                return Err(SolverError::config("settlement.wheelsets_per_bogie", format!("{} does not divide the train's {wheelsets} wheelsets into bogies", section.wheelsets_per_bogie)));
            }
        }
        // The passage's stress samples (f32 per element and soil step) and the per-element state.
        let steps = if setup.dt > 0.0 { (setup.duration / setup.dt).ceil() + 2.0 } else { 2.0 };
        let memory_bytes = (4.0 * steps * n as f64 + 200.0 * parts.len() as f64) as u64 + section::PROCESS_BYTES;
        section::fits_in_memory("settlement", || format!("stress record of {n} elements over {steps:.0} soil steps"), memory_bytes as f64, Some("a shorter run.duration or a coarser soil mesh"))?;
        Ok(Plan { section, port, parts, models, element_models, memory_bytes })
    }
}

/// `Check` of `model = "li_selig"`.
pub fn check(setup: &Setup) -> Result<CheckReport, SolverError> {
    let plan = Plan::new(setup)?;
    let n = plan.port.len;
    let graded = plan.parts.len() - n;
    Ok(CheckReport {
        model: "li_selig".into(),
        dofs: 0,
        memory_bytes: plan.memory_bytes,
        setup_seconds: None,
        inputs: vec![PortSpec::new(SOIL_DEVIATOR_STRESS, n)],
        outputs: vec![],
        interface_keys: Some(vec![]),
        notes: vec![format!(
            "{n} soil elements ({} parts: {graded} more for elements shared by layers); threshold {} mm, up to {} cycles per jump step, {} in all",
            plan.parts.len(),
            plan.section.threshold * 1e3,
            plan.section.max_cycles_per_step,
            plan.section.total_cycles
        )],
    })
}

impl Settlement {
    pub fn new(setup: &Setup) -> Result<Self, SolverError> {
        let Plan { section, port, parts, models, element_models, .. } = Plan::new(setup)?;
        let cells = port.cells.as_ref().expect("checked by the plan");
        let columns = Columns::new(&parts.cells, cells.layers.len());
        Ok(Settlement {
            element_models,
            x: port.points.iter().map(|p| p[0]).collect(),
            state: Accumulation::new(parts.len()),
            parts,
            models,
            columns,
            column_xy: cells.columns.clone(),
            layer_names: cells.layers.clone(),
            times: Vec::new(),
            samples: Vec::new(),
            pending: None,
            settled: None,
            section,
        })
    }

    /// Elements.
    fn n(&self) -> usize {
        self.element_models.len()
    }

    /// When each wheelset passes `x`, by linear interpolation of its recorded positions (the
    /// train moves forward, +x); None if it does not get there within the record.
    fn passage_time(r: &SettleRequest, wheelset: usize, x: f64) -> Option<f64> {
        let w = r.wheelsets;
        let at = |i: usize| r.wheelset_x[i * w + wheelset];
        (1..r.times.len()).find_map(|i| {
            let (a, b) = (at(i - 1), at(i));
            (a <= x && x < b).then(|| r.times[i - 1] + (x - a) / (b - a) * (r.times[i] - r.times[i - 1]))
        })
    }

    /// Steps 2-4 of the jump-step loop on the passage just run.
    pub fn settle(&mut self, r: &SettleRequest) -> Result<SettleReport, SolverError> {
        let n = self.n();
        let steps = self.times.len();
        if steps < 2 {
            return Err(SolverError::Upstream { port: SOIL_DEVIATOR_STRESS.into(), reason: format!("the passage recorded {steps} soil steps; settle needs two or more") });
        }
        if r.wheelsets == 0 || r.wheelset_x.len() != r.times.len() * r.wheelsets {
            return Err(SolverError::Upstream { port: "settle request".into(), reason: format!("{} wheelset positions for {} times of {} wheelsets", r.wheelset_x.len(), r.times.len(), r.wheelsets) });
        }
        let dt = (self.times[steps - 1] - self.times[0]) / (steps - 1) as f64;
        let per_bogie = self.section.wheelsets_per_bogie;
        let mut stress = vec![0.0; n];
        let mut part_stress = vec![0.0; self.parts.len()];
        let mut peak_stress = vec![0.0; n];
        let mut cycles_per_passage = 0;
        let mut amplitudes_of = Vec::with_capacity(n);
        let mut history = vec![0.0; steps];
        for e in 0..n {
            let bogies: Vec<(f64, f64)> = (0..r.wheelsets / per_bogie)
                .filter_map(|b| {
                    let first = Self::passage_time(r, b * per_bogie, self.x[e])?;
                    let last = Self::passage_time(r, b * per_bogie + per_bogie - 1, self.x[e])?;
                    Some((first.min(last), first.max(last)))
                })
                .collect();
            for (k, h) in history.iter_mut().enumerate() {
                *h = self.samples[k * n + e] as f64;
            }
            peak_stress[e] = history.iter().cloned().fold(0.0, f64::max);
            let amplitudes = bogie_cycles(&history, self.times[0], dt, &bogies);
            cycles_per_passage = cycles_per_passage.max(amplitudes.len());
            stress[e] = representative_stress(&amplitudes, self.element_models[e].m);
            // Each part weighs the element's cycles with its own layer's m (Eq. 13a).
            for p in self.parts.of(e) {
                part_stress[p] = if self.models[p].m == self.element_models[e].m { stress[e] } else { representative_stress(&amplitudes, self.models[p].m) };
            }
            amplitudes_of.push(amplitudes);
        }
        // Every element's cycles, padded to the passage's most with NaN (protocol 7).
        let mut cycle_amplitudes = vec![f64::NAN; n * cycles_per_passage];
        for (row, a) in cycle_amplitudes.chunks_mut(cycles_per_passage.max(1)).zip(&amplitudes_of) {
            row[..a.len()].copy_from_slice(a);
        }
        self.settled = Some(Settled { part_stress, stress, peak_stress, cycles_per_passage });
        Ok(self.jump(cycle_amplitudes))
    }

    /// The next jump step on the last settled passage's stresses (`Resettle`).
    pub fn resettle(&mut self) -> Result<SettleReport, SolverError> {
        if self.settled.is_none() {
            return Err(SolverError::Upstream { port: "resettle request".into(), reason: "no passage settled in this run to step on again".into() });
        }
        Ok(self.jump(Vec::new()))
    }

    /// Steps 3-4 and 6 on the settled stresses: ΔN_k, the strain, the report.
    fn jump(&mut self, cycle_amplitudes: Vec<f64>) -> SettleReport {
        let s = self.settled.as_ref().expect("settled before the jump");
        let settings = self.section.jump_settings();
        let step = self.state.jump(&self.models, &s.part_stress, &self.columns, &settings);
        SettleReport {
            cycles: step.cycles,
            total_cycles: self.state.cycles,
            done: self.state.done(&settings),
            max_increment: step.max_increment,
            threshold_exceeded: step.threshold_exceeded,
            cycles_per_passage: s.cycles_per_passage,
            columns: self.column_xy.clone(),
            settlement: self.state.settlement(&self.columns),
            layers: self.layer_names.clone(),
            layer_settlement: self.columns.layer_settlement(&self.state.strain),
            strain: self.parts.element_strain(&self.state.strain),
            stress: s.stress.clone(),
            peak_stress: s.peak_stress.clone(),
            cycle_amplitudes,
        }
    }
}

impl Solver for Settlement {
    fn info(&self) -> NodeInfo {
        NodeInfo {
            model: "li_selig".into(),
            dofs: 0,
            inputs: vec![PortSpec::new(SOIL_DEVIATOR_STRESS, self.n())],
            outputs: vec![],
            initial_output: vec![],
            notes: vec![format!("{} soil elements ({} parts) in {} surface columns", self.n(), self.parts.len(), self.columns.n_columns())],
        }
    }

    fn trial(&mut self, t: f64, _dt: f64, input: &[f64], _output: &mut [f64]) -> Result<(), SolverError> {
        self.pending = Some((t, input.to_vec()));
        Ok(())
    }
    fn accept(&mut self) -> Result<(), SolverError> {
        self.commit()
    }
    fn commit(&mut self) -> Result<(), SolverError> {
        if let Some((t, s)) = self.pending.take() {
            // A static start arrives at t = 0 before the first step: it is the baseline, and
            // the cycle extraction measures from the record's minimum anyway.
            self.times.push(t);
            self.samples.extend(s.iter().map(|&v| v as f32));
        }
        Ok(())
    }
    fn rollback(&mut self) {
        self.pending = None;
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SolverError> {
        bincode::serde::encode_to_vec(&self.state, bincode::config::standard()).map_err(|e| SolverError::Checkpoint { what: "settlement", reason: e.to_string() })
    }
    fn restore(&mut self, bytes: &[u8]) -> Result<(), SolverError> {
        let (state, _): (Accumulation, usize) =
            bincode::serde::decode_from_slice(bytes, bincode::config::standard()).map_err(|e| SolverError::Checkpoint { what: "settlement", reason: format!("cannot be read: {e}") })?;
        if state.strain.len() != self.parts.len() {
            return Err(SolverError::Checkpoint { what: "settlement", reason: format!("holds {} cells, the soil's {} elements have {} parts", state.strain.len(), self.n(), self.parts.len()) });
        }
        self.state = state;
        Ok(())
    }
    /// Nothing per time step: the jump step's results come back with `Settle`.
    fn records(&mut self) -> Records {
        Records::default()
    }
    fn study(&mut self, request: StudyRequest) -> Result<StudyReply, SolverError> {
        match request {
            StudyRequest::Settle(r) => Ok(StudyReply::Settled(self.settle(&r)?)),
            StudyRequest::Resettle => Ok(StudyReply::Settled(self.resettle()?)),
            StudyRequest::RestOn { .. } => Err(SolverError::NoStudyStep { model: "li_selig".into(), step: "rest-on" }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tttz_protocol::{Cells, MixedCell};

    /// A settlement node over three elements of one column at x = 0 (the middle one 3/8 gravel
    /// and 5/8 body; the soil's six layers), one bogie passing at 1 m/s, and a stress history with two load cycles of
    /// different amplitudes; N_T = 1000 cycles in one jump step.
    fn graded_node(cell_layers: &str) -> (Settlement, SettleReport) {
        let cells = Cells {
            heights: vec![0.5, 2.0, 1.5],
            layer: vec![3, 2, 2],
            layers: ["surface", "bed_bottom", "body", "gravel", "subsoil", "abutment"].map(String::from).to_vec(),
            column: vec![0, 0, 0],
            columns: vec![[0.0, 0.0]],
            mixed: vec![MixedCell { cell: 1, layers: vec![2, 3], fractions: vec![0.625, 0.375] }],
            ..Default::default()
        };
        let mut port = PortSpec::new(SOIL_DEVIATOR_STRESS, 3);
        port.points = vec![[0.0, 0.0, 0.25], [0.0, 0.0, 1.5], [0.0, 0.0, 3.25]];
        port.cells = Some(cells);
        let setup = Setup {
            dt: 0.01,
            dt_r: 0.01,
            n_tm: 1,
            duration: 4.0,
            model: "li_selig".into(),
            section: format!("threshold = 1.0\ntotal_cycles = 1000\nmax_cycles_per_step = 1000\ncell_layers = \"{cell_layers}\"\n"),
            interfaces: String::new(),
            upstream: vec![port],
        };
        let mut node = Settlement::new(&setup).unwrap();
        // Wheelsets at -1 and -3.5 m at t = 0 (front first), 1 m/s: over x = 0 at 1 and 3.5 s.
        let times: Vec<f64> = (0..=400).map(|i| i as f64 * 0.01).collect();
        let wheelset_x: Vec<f64> = times.iter().flat_map(|&t| [t - 1.0, t - 3.5]).collect();
        let pulse = |t: f64, at: f64, top: f64| top * (-((t - at) / 0.2).powi(2)).exp();
        for &t in &times {
            let sd = pulse(t, 1.0, 40e3) + pulse(t, 3.5, 25e3);
            node.trial(t, 0.01, &[sd, 0.8 * sd, 0.5 * sd], &mut []).unwrap();
            node.commit().unwrap();
        }
        let report = node.settle(&SettleRequest { times, wheelset_x, wheelsets: 2 }).unwrap();
        (node, report)
    }

    /// Graded: the mixed element settles as its layers' parts, each at the element's cycles
    /// weighed with its own m (Eq. 13a) and Eq. 8's closed form; by centroid as its layer.
    #[test]
    fn a_mixed_element_settles_as_the_sum_of_its_layers_parts() {
        let (node, graded) = graded_node("graded");
        let (_, centroid) = graded_node("centroid");
        assert_eq!(graded.cycles, 1000);
        assert_eq!(graded.cycles_per_passage, 2);
        let layers = default_layers();
        let (gravel, body) = (layers["gravel"], layers["body"]);
        let amplitudes = |e: usize| &graded.cycle_amplitudes[2 * e..2 * e + 2];
        assert!((amplitudes(1)[0] - amplitudes(1)[1]).abs() > 1e3, "two different cycles: {:?}", amplitudes(1));
        let eps = |l: &LiSelig, e: usize| l.strain(representative_stress(amplitudes(e), l.m), 1000.0);
        let (top, bottom) = (0.5 * eps(&gravel, 0), 1.5 * eps(&body, 2));
        let mixed = 2.0 * (0.375 * eps(&gravel, 1) + 0.625 * eps(&body, 1));
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(rel(graded.settlement[0], top + mixed + bottom) < 1e-12, "{} against {}", graded.settlement[0], top + mixed + bottom);
        assert!(rel(centroid.settlement[0], top + 2.0 * eps(&body, 1) + bottom) < 1e-12);
        // The layers' shares hold the parts; the element's strain is its parts' mean.
        assert!(rel(graded.layer_settlement[0][3], top + 2.0 * 0.375 * eps(&gravel, 1)) < 1e-12);
        assert!(rel(graded.strain[1], mixed / 2.0) < 1e-12);
        // The reported stress is the element's centroid layer's (body): the same either way.
        assert_eq!(graded.stress, centroid.stress);
        // The checkpoint carries the parts.
        assert_eq!(node.state.strain.len(), 4);
    }

    /// One parameter of a layer given alone keeps the layer's defaults for the rest (so a
    /// sweep can vary it); a layer without defaults must be given whole.
    #[test]
    fn a_layer_given_in_part_keeps_its_other_defaults() {
        let s = SettlementSection::parse("[layers.subsoil]\nstatic_strength = 30.0e3\n").unwrap();
        let (given, default) = (s.layers["subsoil"], default_layers()["subsoil"]);
        assert_eq!(given.static_strength, 30.0e3);
        assert_eq!((given.a_percent, given.b, given.m), (default.a_percent, default.b, default.m));
        assert_eq!(s.layers["body"], default_layers()["body"]);
        assert_eq!(s.given, vec!["subsoil".to_string()]);
        let e = SettlementSection::parse("[layers.peat]\nstatic_strength = 30.0e3\n").unwrap_err();
        assert!(e.field().unwrap().starts_with("settlement.layers.peat"), "{e}");
        let e = SettlementSection::parse("[layers.subsoil]\nb = -1.0\n").unwrap_err();
        assert_eq!(e.field(), Some("settlement.layers.subsoil.b"), "{e}");
    }
}
