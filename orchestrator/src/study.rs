//! The jump-step study (paper section 4.1): passage after passage of the train over the
//! transition zone, each followed by a jump step of the settlement and the update of the track.
//!
//! Per jump step k (Steps 2-6):
//! 1. one passage through the whole process graph ([`run::run_passage`]), on the track as the
//!    jump steps before left it: rail irregularity plus the settlement-induced rail deformation
//!    (`vehicle.settlement_irregularity`), voids without support (`track.support.voids`); the
//!    settlement node receives every soil step's deviator stress and gets its state back first;
//! 2. `Settle` to the settlement node: load cycles, the largest ΔN_k within the threshold,
//!    plastic strain and settlement (Steps 3-4, 6);
//! 3. `RestOn` to the track node with the settled surface per soil column, which the track samples
//!    at its support points: the track's own weight on the settled surface, unilateral contact,
//!    Newton-Raphson: the new rail deformation and voids (Step 5);
//! 4. the jump step's results ([`JumpRecord`], CSV profiles) and an atomic checkpoint of the
//!    study (`study-state.json` naming the files of the state), so `orchestrator resume DIR`
//!    continues from the last finished jump step.
//!
//! The nodes are started afresh for every passage: a passage's inputs are all in its scenario
//! and the restored settlement state, so a resumed study computes what an uninterrupted one does.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tttz_protocol::ports::{TRACK_INTERFACE_DISPLACEMENT, WHEEL_POSITION};
use tttz_analysis::Surface;
use tttz_protocol::{Records, RestReport, Role, SettleReport, SettleRequest, StudyReply, StudyRequest};

use crate::error::RunError;
use crate::jump_record::{settlement_fields, JumpRecord};
use crate::results::write_atomic;
use crate::multirate::{Graph, Master, WindowReport};
use crate::passage_prediction::{group_difference, may_predict, perturbed_settlement, predictable_after, quantity_errors, within_tolerance as estimate_within, PendingPrediction, PredictedStep};
use crate::subsystem::Subsystem;
use crate::run::{run_passage, PassageHook, RunOptions};
use crate::scenario::Scenario;
use crate::supervisor::INTERRUPTED;
use vehicle_node::irregularity::Irregularity;

/// Version of `study-state.json`.
const STATE_VERSION: u32 = 1;
const STATE_FILE: &str = "study-state.json";

/// The study's checkpoint: what the next jump step needs (file names relative to the study
/// folder) and the records so far.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct StudyState {
    version: u32,
    next_step: usize,
    total_cycles: u64,
    done: bool,
    settlement_checkpoint: Option<String>,
    irregularity: Option<String>,
    voids: Vec<usize>,
    records: Vec<JumpRecord>,
    /// The predicted steps the next simulated passage estimates the error of, and the estimated
    /// error of S at A and B so far, m (`[study] predicted_capped_steps`).
    #[serde(default)]
    prediction: Option<PendingPrediction>,
    #[serde(default)]
    prediction_error: [f64; 2],
    /// The settlement's signed shift per surface column on the simulated passages' stresses,
    /// summed over the predicted steps so far, m (`passage_prediction::GroupDifference::shift`), and
    /// the estimated error of the profile's other quantities (`JumpRecord::prediction_errors`).
    #[serde(default)]
    prediction_shift: Vec<f64>,
    #[serde(default)]
    prediction_errors: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct StudySummary {
    /// "completed", "stopped" (study.max_jump_steps reached first) or "failed".
    pub status: String,
    pub error: Option<String>,
    pub jump_steps: Vec<JumpRecord>,
    pub total_cycles: u64,
    pub wall_seconds: f64,
    /// Wall time in each node's calls over all passages, s, and its share of the total.
    pub node_seconds: BTreeMap<String, f64>,
    pub node_shares: BTreeMap<String, f64>,
    /// Jump steps whose passage was predicted (`[study] predicted_capped_steps`), and the
    /// estimated error of S at A and B from them, mm (the last record's).
    pub predicted_steps: usize,
    pub prediction_error_a_mm: f64,
    pub prediction_error_b_mm: f64,
    pub prediction_errors: BTreeMap<String, f64>,
}

/// May the next steps be predicted: is the estimated error so far within `tolerance` of S at
/// A and B and of the profile's other quantities after the last step?
fn within_tolerance(state: &StudyState, tolerance: f64) -> bool {
    state.records.last().is_none_or(|last| estimate_within(last, state.prediction_error, &state.prediction_errors, tolerance))
}

pub struct StudyOutcome {
    pub dir: PathBuf,
    pub summary: StudySummary,
}

fn scenario_error(field: &str, reason: &str) -> RunError {
    RunError::Scenario(crate::scenario::ScenarioError { field: field.into(), reason: reason.into() })
}

/// A node that answered a study request with something else.
fn unexpected_reply(role: Role, wanted: &str) -> RunError {
    RunError::Protocol { role, source: tttz_protocol::ProtocolError::Unexpected { role, detail: format!("expected {wanted}") } }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |e| RunError::io(path, e)
}

/// The study's part in one passage.
struct StudyHook<'a> {
    restore: Option<Vec<u8>>,
    times: Vec<f64>,
    wheelset_x: Vec<f64>,
    position_offset: Option<usize>,
    wheelsets: usize,
    settled: Option<SettleReport>,
    checkpoint: Option<Vec<u8>>,
    rested: Option<RestReport>,
    /// The jump steps to predict after the passage's own, at most (`[study]
    /// predicted_capped_steps`), with the cap of ΔN_k and N_T; and what they gave: settled,
    /// rested, the settlement's checkpoint and their wall time, s.
    predict: Option<(usize, u64, u64)>,
    predicted: Vec<(SettleReport, RestReport, Vec<u8>, f64)>,
    /// After predicted steps: what this passage estimates their error with, and the estimate.
    check: Option<PredictionCheck<'a>>,
    estimate: Option<PredictionEstimate>,
}

/// What the simulated passage after predicted steps needs to estimate their error: the steps,
/// the stresses they were predicted on (Pa, per cell), the cells' Li-Selig models, and the
/// per-column shift of the earlier groups (m).
struct PredictionCheck<'a> {
    pending: PendingPrediction,
    held: Vec<f64>,
    cells: &'a tttz_protocol::Cells,
    models: Vec<settlement_node::li_selig::LiSelig>,
    hardening: settlement_node::li_selig::Hardening,
    /// The earlier groups' estimate at A and B and shift per column, m.
    earlier_ab: [f64; 2],
    earlier: Vec<f64>,
    /// The study's settings (with the tolerance that stops predictions) and the initial rail
    /// irregularity (for the TQIs).
    study: &'a crate::scenario::StudySettings,
    initial: Option<&'a Irregularity>,
}

/// The estimate of all predicted steps so far, as of this passage: at A and B (m), the shift
/// per column (m), and the profile's other quantities (`JumpRecord::prediction_errors`).
struct PredictionEstimate {
    ab: [f64; 2],
    shift: Vec<f64>,
    errors: BTreeMap<String, f64>,
}

/// Step 5 for one jump step: the track at rest on the settled surface (the track samples it at
/// its support points).
fn rest_on(track: &mut dyn Subsystem, report: &SettleReport) -> Result<RestReport, RunError> {
    let request = StudyRequest::RestOn { columns: report.columns.clone(), settlement: report.settlement.clone() };
    let StudyReply::Rested(rest) = track.study(request)? else {
        return Err(unexpected_reply(Role::Track, "Rested"));
    };
    Ok(rest)
}

impl PassageHook for StudyHook<'_> {
    fn before(&mut self, graph: &mut Graph, master: &Master) -> Result<(), RunError> {
        let mut offset = 0;
        for p in master.contact_ports() {
            if p.name == WHEEL_POSITION {
                self.position_offset = Some(offset);
                self.wheelsets = p.len / 2;
            }
            offset += p.len;
        }
        if self.position_offset.is_none() {
            return Err(scenario_error("vehicle.model", "a jump-step study needs a vehicle node that publishes wheel_position"));
        }
        let settlement = graph.settlement.as_deref_mut().ok_or_else(|| scenario_error("settlement", "a jump-step study needs a settlement node"))?;
        if let Some(bytes) = self.restore.take() {
            settlement.restore(bytes)?;
        }
        if !graph.track.info().outputs.iter().any(|p| p.name == TRACK_INTERFACE_DISPLACEMENT && !p.points.is_empty()) {
            return Err(scenario_error("track.model", "a jump-step study needs a track node with support points"));
        }
        Ok(())
    }

    fn window(&mut self, r: &WindowReport, _master: &Master) {
        let Some(off) = self.position_offset else { return };
        self.times.push(r.t);
        // Left and right wheels interleaved: wheelset j's x is that of its left wheel.
        self.wheelset_x.extend((0..self.wheelsets).map(|j| r.contact_force[off + 2 * j]));
    }

    fn after(&mut self, graph: &mut Graph, _master: &Master) -> Result<(), RunError> {
        let settlement = graph.settlement.as_deref_mut().expect("checked in before");
        let request = SettleRequest { times: self.times.clone(), wheelset_x: self.wheelset_x.clone(), wheelsets: self.wheelsets };
        let StudyReply::Settled(report) = settlement.study(StudyRequest::Settle(request))? else {
            return Err(unexpected_reply(Role::Settlement, "Settled"));
        };
        self.checkpoint = Some(settlement.checkpoint()?);
        let rest = rest_on(graph.track, &report)?;
        // After predicted steps: their error on this passage's stresses, and no more predicted
        // steps once it passes the tolerance.
        if let Some(c) = self.check.take() {
            if report.columns.len() != c.cells.columns.len() || report.stress.len() != c.cells.heights.len() {
                return Err(unexpected_reply(Role::Settlement, "the soil's surface columns and cells"));
            }
            let group = group_difference(c.cells, &c.models, c.hardening, &report.strain, &c.held, &report.stress, &c.pending.steps);
            let surface = Surface::new(&report.columns);
            let ab = [0, 1].map(|i| c.earlier_ab[i] + surface.at([c.study.point_a, c.study.point_b][i], 0.0, &|col| group.error[col]));
            let shift: Vec<f64> = group.shift.iter().enumerate().map(|(i, s)| s + c.earlier.get(i).copied().unwrap_or(0.0)).collect();
            let record = profile_record(c.study, &report, &rest, c.initial);
            let mut perturbed = Vec::with_capacity(2);
            for sign in [1.0, -1.0] {
                let surface = perturbed_settlement(&report, &shift, sign);
                let rest = rest_on(graph.track, &surface)?;
                perturbed.push((profile_record(c.study, &surface, &rest, c.initial), rest));
            }
            let errors = quantity_errors(c.study, &record, &rest, &report.columns, &shift, &perturbed);
            if !estimate_within(&record, ab, &errors, c.study.prediction_tolerance) {
                self.predict = None;
            }
            self.estimate = Some(PredictionEstimate { ab, shift, errors });
        }
        let mut last = (report.cycles, report.threshold_exceeded, report.total_cycles);
        self.settled = Some(report);
        self.rested = Some(rest);
        // Jump steps at the cap reuse this passage's load cycles (`passage_prediction`).
        let Some((steps, cap, total)) = self.predict else { return Ok(()) };
        for _ in 0..steps {
            if !may_predict(last.0, last.1, last.2, cap, total) {
                break;
            }
            let started = Instant::now();
            let settlement = graph.settlement.as_deref_mut().expect("checked in before");
            let StudyReply::Settled(report) = settlement.study(StudyRequest::Resettle)? else {
                return Err(unexpected_reply(Role::Settlement, "Settled"));
            };
            let checkpoint = settlement.checkpoint()?;
            let rest = rest_on(graph.track, &report)?;
            last = (report.cycles, report.threshold_exceeded, report.total_cycles);
            self.predicted.push((report, rest, checkpoint, started.elapsed().as_secs_f64()));
        }
        Ok(())
    }
}

/// The passage scenario of a jump step: the base with the track as the study left it.
/// The study's folder for the 3D soil's kept setup (`[soil] setup_cache`).
const SOIL_SETUP: &str = "state/soil-setup";
/// The study's file for the probed track-soil Jacobian (`jacobian = "probed"`): probed in the
/// first passage, read by the others (the interface is the same; its voids are not, which the
/// passes' secants learn).
const JACOBIAN_CACHE: &str = "state/track-soil-jacobian.bin";

/// The static start jump step `k`'s passage kept (`[study] reuse_static_start`).
fn static_start_file(k: usize) -> String {
    format!("state/static-start-{k:03}.bin")
}

/// What the passage of jump step `k` reads (the last static start kept before it: a resumed
/// study reads what the uninterrupted one did) and where it keeps its own.
fn static_start_files(dir: &Path, k: usize) -> crate::coupling::warm_start::StaticStartFiles {
    let from = (1..k).rev().map(|j| dir.join(static_start_file(j))).find(|p| p.exists());
    crate::coupling::warm_start::StaticStartFiles { from, to: dir.join(static_start_file(k)) }
}

/// One passage of the study: the base scenario with the rail irregularity and voids the last
/// jump step left, and the 3D soil's setup kept in `soil_setup` (computed once per set of
/// voids, not once per passage), unless the scenario names a folder itself.
fn passage_scenario(base: &Scenario, irregularity: Option<&Path>, voids: &[usize], soil_setup: &Path) -> Result<Scenario, RunError> {
    let mut sc = base.clone();
    // A passage's heavy records are few users' business; `run.records` asks for them.
    sc.records = Some(base.records.unwrap_or(crate::scenario::RecordLevel::Summary));
    let edit = |section: &str, f: &mut dyn FnMut(&mut toml::Table)| -> String {
        let mut t: toml::Table = toml::from_str(section).unwrap_or_default();
        f(&mut t);
        toml::to_string(&t).expect("a TOML table serialises")
    };
    if let Some(v) = sc.node_mut(Role::Vehicle) {
        if let Some(path) = irregularity {
            let p = path.display().to_string();
            v.section = edit(&v.section, &mut |t| {
                t.insert("settlement_irregularity".into(), toml::Value::String(p.clone()));
            });
        }
    }
    if let Some(soil) = sc.node_mut(Role::Soil).filter(|n| n.model == "continuum") {
        let dir = soil_setup.display().to_string();
        soil.section = edit(&soil.section, &mut |t| {
            t.entry("setup_cache").or_insert_with(|| toml::Value::String(dir.clone()));
        });
    }
    let track = sc.node_mut(Role::Track).ok_or_else(|| scenario_error("track", "the study needs a track node"))?;
    if !voids.is_empty() {
        let list = toml::Value::Array(voids.iter().map(|&i| toml::Value::Integer(i as i64)).collect());
        track.section = edit(&track.section, &mut |t| {
            let support = t.entry("support").or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let toml::Value::Table(s) = support {
                s.insert("voids".into(), list.clone());
            }
        });
    }
    Ok(sc)
}

/// The initial rail irregularity the vehicle node generates (for the TQI), if it is the CRH2
/// model; zero otherwise.
fn initial_irregularity(scenario: &Scenario, x0: f64, x1: f64) -> Option<Irregularity> {
    let v = scenario.node(Role::Vehicle)?;
    let section = vehicle_node::crh2::Crh2Section::parse(&v.section).ok()?;
    vehicle_node::irregularity::Irregularity::new(&section.irregularity, x0, x1).ok()
}

fn series<'r>(records: &'r [(Role, Records)], role: Role) -> impl Iterator<Item = &'r tttz_protocol::Series> {
    records.iter().filter(move |(r, _)| *r == role).flat_map(|(_, r)| r.series.iter())
}

fn record_dt(records: &[(Role, Records)], role: Role) -> f64 {
    records
        .iter()
        .find(|(r, _)| *r == role)
        .and_then(|(_, r)| (r.time.len() >= 2).then(|| (r.time[r.time.len() - 1] - r.time[0]) / (r.time.len() - 1) as f64))
        .unwrap_or(0.0)
}

/// Run (or, with `resume`, continue) the study of `scenario` in `dir`.
pub fn run_study(scenario: &Scenario, dir: &Path, resume: bool, progress: bool) -> Result<StudyOutcome, (RunError, Option<PathBuf>)> {
    // The whole scenario is checked before anything is written (every passage checks its own
    // again: the study adds voids and the settled irregularity).
    crate::check::check_scenario(scenario).map_err(|e| (e, None))?;
    let fail = |e: RunError| (e, Some(dir.to_path_buf()));
    std::fs::create_dir_all(dir.join("state")).map_err(|e| fail(RunError::io(dir, e)))?;
    let dir = dir.canonicalize().map_err(|e| fail(RunError::io(dir, e)))?;
    let fail = |e: RunError| (e, Some(dir.clone()));
    let state_path = dir.join(STATE_FILE);
    let mut state = if resume {
        let text = std::fs::read_to_string(&state_path).map_err(|e| fail(RunError::io(&state_path, e)))?;
        let s: StudyState = serde_json::from_str(&text).map_err(|e| fail(RunError::malformed(&state_path, format!("not a study checkpoint: {e}"))))?;
        if s.version != STATE_VERSION {
            return Err(fail(RunError::malformed(&state_path, format!("checkpoint version {} (this orchestrator reads {STATE_VERSION})", s.version))));
        }
        s
    } else {
        let path = dir.join("scenario.toml");
        std::fs::write(&path, &scenario.text).map_err(|e| fail(RunError::io(&path, e)))?;
        StudyState { version: STATE_VERSION, next_step: 1, total_cycles: 0, done: false, settlement_checkpoint: None, irregularity: None, voids: vec![], records: vec![], prediction: None, prediction_error: [0.0; 2], prediction_shift: vec![], prediction_errors: BTreeMap::new() }
    };
    // N_T for the progress bar (the Li-Selig node's; another settlement model's study shows
    // the paper's).
    let settlement = scenario.node(Role::Settlement).ok_or_else(|| fail(scenario_error("settlement", "a study needs a [settlement] node")))?;
    let section = settlement_node::node::SettlementSection::parse(&settlement.section).ok();
    let total_target = section.as_ref().map_or(6_408_441, |s| s.total_cycles);
    // Predicted passages need the Li-Selig node's cap; the error estimate the soil's cells.
    let predict = section.as_ref().filter(|_| scenario.study.predicted_capped_steps > 0).map(|s| (s.max_cycles_per_step.max(1), s.total_cycles));
    let mut cells: Option<tttz_protocol::Cells> = None;

    let multi = progress.then(indicatif::MultiProgress::new);
    let bar = multi.as_ref().map(|m| {
        // Cycles grow by orders of magnitude over the study: the bar runs on log10(N_p).
        let b = m.add(indicatif::ProgressBar::new(1000));
        b.set_style(indicatif::ProgressStyle::with_template("{bar:40} log N_p  {msg}  [{elapsed_precise}]").expect("valid template"));
        b
    });
    let log_progress = |n: u64| ((1.0 + n as f64).log10() / (1.0 + total_target as f64).log10() * 1000.0) as u64;
    let mut node_totals: BTreeMap<String, f64> = BTreeMap::new();
    for r in &state.records {
        for (k, v) in &r.node_seconds {
            *node_totals.entry(k.clone()).or_default() += v;
        }
    }
    let write_summary = |state: &StudyState, status: &str, error: Option<String>, node_totals: &BTreeMap<String, f64>| -> Result<StudySummary, RunError> {
        let total: f64 = node_totals.values().sum();
        let summary = StudySummary {
            status: status.into(),
            error,
            jump_steps: state.records.clone(),
            total_cycles: state.total_cycles,
            wall_seconds: state.records.iter().map(|r| r.wall_seconds).sum(),
            node_seconds: node_totals.clone(),
            node_shares: node_totals.iter().map(|(k, v)| (k.clone(), if total > 0.0 { v / total } else { 0.0 })).collect(),
            predicted_steps: state.records.iter().filter(|r| r.predicted).count(),
            prediction_error_a_mm: state.records.last().map_or(0.0, |r| r.prediction_error_a_mm),
            prediction_error_b_mm: state.records.last().map_or(0.0, |r| r.prediction_error_b_mm),
            prediction_errors: state.records.last().map_or_else(BTreeMap::new, |r| r.prediction_errors.clone()),
        };
        write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(&summary).expect("serialises").as_bytes())?;
        Ok(summary)
    };

    // The rail irregularity the vehicle generates, for the TQI (the same in every passage).
    let mut initial: Option<Option<Irregularity>> = None;
    let result: Result<&str, RunError> = (|| {
        while !state.done {
            if state.next_step > scenario.study.max_jump_steps {
                return Ok("stopped");
            }
            if INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst) {
                return Err(RunError::Interrupted);
            }
            let k = state.next_step;
            let step_started = Instant::now();
            if let Some(b) = &bar {
                b.set_position(log_progress(state.total_cycles));
                b.set_message(format!("jump step {k}: passage, N_p = {}", state.total_cycles));
            }
            let irregularity = state.irregularity.as_ref().map(|p| dir.join(p));
            let mut sc = passage_scenario(scenario, irregularity.as_deref(), &state.voids, &dir.join(SOIL_SETUP))?;
            sc.jacobian_cache = Some(dir.join(JACOBIAN_CACHE));
            if scenario.study.reuse_static_start {
                sc.static_start_files = Some(static_start_files(&dir, k));
            }
            // The passage after predicted steps estimates their error on its stresses.
            let check = match &state.prediction {
                Some(pending) => {
                    if cells.is_none() {
                        cells = Some(crate::soil_mesh::cells_of(scenario)?);
                    }
                    let cells = cells.as_ref().expect("just set");
                    let models = crate::calibrate::replay::models_of(scenario, cells)?;
                    let path = dir.join("settlement").join(format!("step-{:03}-elements.csv", pending.from_step));
                    let (header, rows) = crate::report::read_csv(&path)?;
                    let col = header.iter().position(|h| h == "deviator_stress_pa").ok_or_else(|| RunError::malformed(&path, "no deviator_stress_pa column"))?;
                    let held: Vec<f64> = rows.iter().map(|r| r[col]).collect();
                    if held.len() != cells.heights.len() {
                        return Err(RunError::malformed(&path, format!("{} elements; the soil has {}", held.len(), cells.heights.len())));
                    }
                    Some(PredictionCheck {
                        pending: pending.clone(),
                        held,
                        cells,
                        models: models.per_element,
                        hardening: models.section.hardening,
                        earlier_ab: state.prediction_error,
                        earlier: state.prediction_shift.clone(),
                        study: &scenario.study,
                        initial: initial.as_ref().and_then(|i| i.as_ref()),
                    })
                }
                None => None,
            };
            let mut hook = StudyHook {
                restore: match &state.settlement_checkpoint {
                    Some(p) => Some(std::fs::read(dir.join(p)).map_err(|e| RunError::io(dir.join(p), e))?),
                    None => None,
                },
                times: vec![],
                wheelset_x: vec![],
                position_offset: None,
                wheelsets: 0,
                settled: None,
                checkpoint: None,
                rested: None,
                predict: predict.filter(|_| within_tolerance(&state, scenario.study.prediction_tolerance)).map(|(cap, total)| (predictable_after(k, scenario.study.predicted_capped_steps, scenario.study.max_jump_steps), cap, total)),
                predicted: vec![],
                check,
                estimate: None,
            };
            let options = RunOptions { out_dir: Some(dir.join("passages").join(format!("step-{k:03}"))), progress, multi: multi.clone() };
            let outcome = run_passage(&sc, &options, Some(&mut hook)).map_err(|(e, _)| e)?;
            // Only this passage's static start is read again (by the next simulated passage).
            for j in 1..k {
                let _ = std::fs::remove_file(dir.join(static_start_file(j)));
            }
            let (estimate, predicted) = (hook.estimate.take(), std::mem::take(&mut hook.predicted));
            let (Some(report), Some(rest), Some(checkpoint)) = (hook.settled.take(), hook.rested.take(), hook.checkpoint.take()) else {
                return Err(unexpected_reply(Role::Settlement, "the passage's Settled and Rested"));
            };
            if initial.is_none() {
                let (x0, x1) = (rest.rail_x.first().copied().unwrap_or(0.0), rest.rail_x.last().copied().unwrap_or(0.0));
                initial = Some(initial_irregularity(scenario, x0, x1));
            }
            let initial = initial.as_ref().and_then(|i| i.as_ref());
            // The simulated step estimated the error of the steps predicted before it.
            if state.prediction.take().is_some() {
                let estimate = estimate.ok_or_else(|| unexpected_reply(Role::Track, "the rests of the prediction's estimate"))?;
                state.prediction_error = estimate.ab;
                state.prediction_shift = estimate.shift;
                state.prediction_errors = estimate.errors;
            }
            let predicted_seconds: f64 = predicted.iter().map(|p| p.3).sum();
            let mut record = jump_record(scenario, k, &report, &rest, initial, &outcome, step_started)?;
            record.wall_seconds -= predicted_seconds;
            for (key, v) in &record.node_seconds {
                *node_totals.entry(key.clone()).or_default() += v;
            }
            let mut group = vec![(record, report, rest, checkpoint)];
            for (j, (mut report, rest, checkpoint, seconds)) in predicted.into_iter().enumerate() {
                // Its load cycles are the simulated passage's (a calibration weighs them again).
                report.cycle_amplitudes = group[0].1.cycle_amplitudes.clone();
                let mut record = jump_record(scenario, k + 1 + j, &report, &rest, initial, &outcome, step_started)?;
                record.predicted = true;
                record.wall_seconds = seconds;
                record.node_seconds.clear();
                record.phase_seconds = [("settle_and_rest".to_string(), seconds)].into_iter().collect();
                group.push((record, report, rest, checkpoint));
            }
            if group.len() > 1 {
                let steps = group[1..].iter().map(|(_, r, _, _)| PredictedStep { cycles_before: r.total_cycles - r.cycles, cycles: r.cycles }).collect();
                state.prediction = Some(PendingPrediction { from_step: k, steps });
            }
            // Each jump step's files, then (once for the passage and the steps predicted on it,
            // so that a resumed study simulates that passage again) the checkpoint naming them.
            for (mut record, report, rest, checkpoint) in group {
                let k = record.step;
                record.prediction_error_a_mm = state.prediction_error[0] * 1e3;
                record.prediction_error_b_mm = state.prediction_error[1] * 1e3;
                record.prediction_errors = state.prediction_errors.clone();
                write_profiles(&dir, k, &report, &rest, initial)?;
                let ckpt = format!("state/settlement-{k:03}.bin");
                write_atomic(&dir.join(&ckpt), &checkpoint)?;
                let irr = format!("state/settlement-irregularity-{k:03}.csv");
                write_atomic(&dir.join(&irr), irregularity_csv(&rest).as_bytes())?;
                crate::say!(
                    "jump step {k}{}: dN = {}, N_p = {}, max S = {:.3} mm (A {:.3} mm, B {:.3} mm), bending angle {:.3} per mille, TQI {:.3}/{:.3} mm, {} voids ({} open), {:.1} s",
                    if record.predicted { " (passage predicted)" } else { "" },
                    record.cycles,
                    record.total_cycles,
                    record.max_settlement_mm,
                    record.settlement_a_mm,
                    record.settlement_b_mm,
                    record.bending_angle_permille,
                    record.tqi_left_mm,
                    record.tqi_right_mm,
                    record.voids,
                    record.open_voids,
                    record.wall_seconds
                );
                state.records.push(record);
                state.next_step = k + 1;
                state.total_cycles = report.total_cycles;
                state.done = report.done;
                state.settlement_checkpoint = Some(ckpt);
                state.irregularity = Some(irr);
                state.voids = (0..rest.gaps.len()).filter(|&i| rest.gaps[i] > scenario.study.void_closure_gap).collect();
            }
            write_atomic(&state_path, serde_json::to_string_pretty(&state).expect("serialises").as_bytes())?;
            write_summary(&state, "running", None, &node_totals)?;
        }
        Ok("completed")
    })();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(status) => {
            if status == "completed" {
                // Only a resumed study would read the kept soil setup again (0.5 GB).
                let _ = std::fs::remove_dir_all(dir.join(SOIL_SETUP));
            }
            let summary = write_summary(&state, status, None, &node_totals).map_err(fail)?;
            crate::report::report(&dir).map_err(fail)?;
            Ok(StudyOutcome { dir: dir.clone(), summary })
        }
        Err(e) => {
            let _ = write_summary(&state, "failed", Some(e.to_string()), &node_totals);
            Err(fail(e))
        }
    }
}

/// The profile's part of a jump record: the settlement's quantities, the TQIs and the voids of
/// the track at rest on it.
fn profile_record(st: &crate::scenario::StudySettings, report: &SettleReport, rest: &RestReport, initial: Option<&Irregularity>) -> JumpRecord {
    // TQI of the total irregularity after this step.
    let tqi = |r: usize| {
        let total: Vec<f64> = rest.rail_x.iter().zip(&rest.rails[r]).map(|(&x, &w)| 1e3 * (w + initial.map_or(0.0, |i| i.at(r, x)))).collect();
        tttz_analysis::tqi_over(&rest.rail_x, &total, st.tqi_x[0], st.tqi_x[1])
    };
    let tqi_settlement = |r: usize| {
        let w: Vec<f64> = rest.rails[r].iter().map(|w| 1e3 * w).collect();
        tttz_analysis::tqi_over(&rest.rail_x, &w, st.tqi_x[0], st.tqi_x[1])
    };
    let mut record = JumpRecord {
        tqi_left_mm: tqi(0),
        tqi_right_mm: tqi(1),
        tqi_settlement_left_mm: tqi_settlement(0),
        tqi_settlement_right_mm: tqi_settlement(1),
        voids: rest.gaps.iter().filter(|&&g| g > 0.0).count(),
        max_gap_mm: rest.gaps.iter().cloned().fold(0.0, f64::max) * 1e3,
        open_voids: rest.gaps.iter().filter(|&&g| g > st.void_closure_gap).count(),
        newton_iterations: rest.newton_iterations,
        ..Default::default()
    };
    settlement_fields(st, &report.columns, &report.settlement, &report.layers, &report.layer_settlement, &mut record);
    record
}

fn jump_record(scenario: &Scenario, k: usize, report: &SettleReport, rest: &RestReport, initial: Option<&Irregularity>, outcome: &crate::run::RunOutcome, started: Instant) -> Result<JumpRecord, RunError> {
    let st = &scenario.study;
    let profile = profile_record(st, report, rest, initial);
    let records = &outcome.records;
    let body: Vec<&tttz_protocol::Series> = series(records, Role::Vehicle).filter(|s| s.name.ends_with("_body_acc")).collect();
    let lateral: Vec<&tttz_protocol::Series> = series(records, Role::Vehicle).filter(|s| s.name.ends_with("_body_lateral_acc")).collect();
    let dt_v = record_dt(records, Role::Vehicle);
    let g = 9.81;
    let car_max: Vec<f64> = body.iter().map(|s| tttz_analysis::max_abs(&s.values)).collect();
    let sperling = |s: &[&tttz_protocol::Series], d: tttz_analysis::Direction| -> Vec<f64> { s.iter().map(|s| if dt_v > 0.0 { tttz_analysis::sperling_index(&s.values, dt_v, d) } else { 0.0 }).collect() };
    let max_of = |suffix: &str| series(records, Role::Vehicle).filter(|s| s.name.ends_with(suffix)).map(|s| tttz_analysis::max_abs(&s.values)).fold(0.0, f64::max);
    let summary = &outcome.summary;
    let record = JumpRecord {
        step: k,
        cycles: report.cycles,
        total_cycles: report.total_cycles,
        threshold_exceeded: report.threshold_exceeded,
        max_increment_mm: report.max_increment * 1e3,
        car_body_max_acc_g: car_max.iter().map(|a| a / g).collect(),
        car_body_max_acc_m_s2: car_max,
        sperling_vertical: sperling(&body, tttz_analysis::Direction::Vertical),
        car_body_max_lateral_acc_g: lateral.iter().map(|s| tttz_analysis::max_abs(&s.values) / g).collect(),
        sperling_lateral: sperling(&lateral, tttz_analysis::Direction::Lateral),
        max_derailment_coefficient: max_of("_derailment_coefficient"),
        max_unloading_ratio: series(records, Role::Vehicle).filter(|s| s.name.ends_with("_unloading_ratio")).map(|s| s.values.iter().cloned().fold(0.0, f64::max)).fold(0.0, f64::max),
        max_wheelset_lateral_force_kn: series(records, Role::Vehicle).filter(|s| s.name.starts_with("wheelset") && s.name.ends_with("_lateral_force")).map(|s| tttz_analysis::max_abs(&s.values)).fold(0.0, f64::max) / 1e3,
        // The vertical wheel loads (`wheel<i>_<side>_force`).
        max_wheel_rail_force_kn: series(records, Role::Vehicle)
            .filter(|s| s.name.starts_with("wheel") && (s.name.ends_with("_left_force") || s.name.ends_with("_right_force")))
            .map(|s| s.values.iter().cloned().fold(0.0, f64::max))
            .fold(0.0, f64::max)
            / 1e3,
        max_soil_acc_m_s2: series(records, Role::Soil).filter(|s| s.name.starts_with("surface_a_")).map(|s| tttz_analysis::max_abs(&s.values)).fold(0.0, f64::max),
        track_soil_iterations_mean: summary.track_soil.as_ref().map_or(0.0, |t| t.mean_iterations),
        track_soil_iterations_max: summary.track_soil.as_ref().map_or(0, |t| t.max_iterations),
        static_start_iterations: summary.track_soil.as_ref().map_or(0, |t| t.static_start_iterations),
        contact_iterations_mean: summary.contact.as_ref().map_or(0.0, |t| t.mean_iterations),
        contact_iterations_max: summary.contact.as_ref().map_or(0, |t| t.max_iterations),
        wall_seconds: started.elapsed().as_secs_f64(),
        node_seconds: summary.nodes.iter().map(|n| (n.role.to_string(), n.seconds)).collect(),
        phase_seconds: [
            ("setup", summary.setup_seconds),
            ("static_start", summary.static_start_seconds),
            ("windows", summary.windows_seconds),
            ("settle_and_rest", summary.settle_and_rest_seconds),
            ("records", summary.records_seconds),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
        ..profile
    };
    Ok(record)
}

/// The settlement-induced rail deformation in the vehicle's irregularity format, on an even
/// grid (the rail nodes' spacing).
fn irregularity_csv(rest: &RestReport) -> String {
    let x = &rest.rail_x;
    let mut out = String::from("x_m,left_m,right_m\n");
    if x.len() < 2 {
        return out;
    }
    let dx = x.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min).max(1e-3);
    let n = ((x[x.len() - 1] - x[0]) / dx).round() as usize;
    for i in 0..=n {
        let xi = x[0] + i as f64 * dx;
        let l = tttz_analysis::interpolate(x, &rest.rails[0], xi);
        let r = tttz_analysis::interpolate(x, &rest.rails[1], xi);
        out.push_str(&format!("{xi:.12},{l:.9e},{r:.9e}\n"));
    }
    out
}

/// `settlement/step-KKK.csv` (centre line, total and per layer) and
/// `irregularity/step-KKK.csv` (per rail: settlement-induced and total).
/// The passage's load-cycle amplitudes per element (rows) and cycle (columns `cycle_1`, ...,
/// Pa, NaN where an element had fewer), which a calibration needs to vary Li-Selig's m; not
/// written when the settlement node does not send them. Written beside and renamed, so that a
/// study stopped while writing leaves no half file.
fn write_cycles(path: &Path, report: &SettleReport) -> Result<(), RunError> {
    let (n, c) = (report.stress.len(), report.cycles_per_passage);
    if c == 0 || report.cycle_amplitudes.len() != n * c {
        return Ok(());
    }
    let names: Vec<String> = (1..=c).map(|i| format!("cycle_{i}")).collect();
    let columns: Vec<Vec<f64>> = (0..c).map(|i| (0..n).map(|e| report.cycle_amplitudes[e * c + i]).collect()).collect();
    let refs: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    let tmp = path.with_extension("parquet.tmp");
    tttz_table::write_columns(&tmp, &names, &refs)?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

fn write_profiles(dir: &Path, k: usize, report: &SettleReport, rest: &RestReport, initial: Option<&Irregularity>) -> Result<(), RunError> {
    let surface = Surface::new(&report.columns);
    let mut text = String::from("x_m,settlement_m");
    for l in &report.layers {
        text.push_str(&format!(",{l}_m"));
    }
    text.push('\n');
    for x in surface.xs() {
        text.push_str(&format!("{x:.6},{:.9e}", surface.at(x, 0.0, &|c| report.settlement[c])));
        for l in 0..report.layers.len() {
            text.push_str(&format!(",{:.9e}", surface.at(x, 0.0, &|c| report.layer_settlement[c][l])));
        }
        text.push('\n');
    }
    for sub in ["settlement", "irregularity"] {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).map_err(io(&d))?;
    }
    write_atomic(&dir.join("settlement").join(format!("step-{k:03}.csv")), text.as_bytes())?;
    // Every surface column (the lines along the track at every lateral position), and every
    // element's accumulated plastic strain and representative deviator stress.
    let mut text = String::from("x_m,y_m,settlement_m");
    for l in &report.layers {
        text.push_str(&format!(",{l}_m"));
    }
    text.push('\n');
    for (c, xy) in report.columns.iter().enumerate() {
        text.push_str(&format!("{:.6},{:.6},{:.9e}", xy[0], xy[1], report.settlement[c]));
        for l in 0..report.layers.len() {
            text.push_str(&format!(",{:.9e}", report.layer_settlement[c][l]));
        }
        text.push('\n');
    }
    write_atomic(&dir.join("settlement").join(format!("step-{k:03}-columns.csv")), text.as_bytes())?;
    let mut text = String::from("element,plastic_strain,deviator_stress_pa,peak_deviator_stress_pa\n");
    for (e, (eps, sd)) in report.strain.iter().zip(&report.stress).enumerate() {
        text.push_str(&format!("{e},{eps:.9e},{sd:.9e},{:.6e}\n", report.peak_stress.get(e).copied().unwrap_or(0.0)));
    }
    write_atomic(&dir.join("settlement").join(format!("step-{k:03}-elements.csv")), text.as_bytes())?;
    write_cycles(&dir.join("settlement").join(format!("step-{k:03}-cycles.parquet")), report)?;
    let mut text = String::from("x_m,settlement_left_m,settlement_right_m,total_left_m,total_right_m\n");
    for (i, &x) in rest.rail_x.iter().enumerate() {
        let (l, r) = (rest.rails[0][i], rest.rails[1][i]);
        let (il, ir) = initial.map_or((0.0, 0.0), |irr| (irr.at(0, x), irr.at(1, x)));
        text.push_str(&format!("{x:.6},{l:.9e},{r:.9e},{:.9e},{:.9e}\n", l + il, r + ir));
    }
    write_atomic(&dir.join("irregularity").join(format!("step-{k:03}.csv")), text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predictions_stop_once_their_estimated_error_passes_the_tolerance() {
        let record = JumpRecord { settlement_a_mm: 2.0, settlement_b_mm: 1.0, ..Default::default() };
        let mut state = StudyState { version: STATE_VERSION, next_step: 2, total_cycles: 0, done: false, settlement_checkpoint: None, irregularity: None, voids: vec![], records: vec![], prediction: None, prediction_error: [0.0; 2], prediction_shift: vec![], prediction_errors: BTreeMap::new() };
        assert!(within_tolerance(&state, 0.0), "nothing predicted yet");
        state.records.push(record);
        state.prediction_error = [0.015e-3, 0.009e-3];
        assert!(within_tolerance(&state, 0.01));
        state.prediction_error[1] = 0.011e-3;
        assert!(!within_tolerance(&state, 0.01), "B's error is 1.1% of its 1 mm");
        assert!(within_tolerance(&state, 0.02));
    }

    #[test]
    fn passage_scenario_carries_voids_and_irregularity() {
        let base = Scenario::parse(crate::scenario::built_in("quick").expect("quick scenario"), PathBuf::from(".")).unwrap();
        let sc = passage_scenario(&base, Some(Path::new("/tmp/x.csv")), &[3, 7], Path::new("/tmp/soil-setup")).unwrap();
        let track: toml::Table = toml::from_str(&sc.node(Role::Track).unwrap().section).unwrap();
        assert_eq!(track["support"]["voids"].as_array().unwrap().len(), 2);
        let v: toml::Table = toml::from_str(&sc.node(Role::Vehicle).unwrap().section).unwrap();
        assert_eq!(v["settlement_irregularity"].as_str(), Some("/tmp/x.csv"));
        let soil: toml::Table = toml::from_str(&sc.node(Role::Soil).unwrap().section).unwrap();
        assert_eq!(soil["setup_cache"].as_str(), Some("/tmp/soil-setup"));
    }
}
