//! Calibration (`orchestrator calibrate FILE`): fit the parameters a study does not know (scenario
//! keys within bounds) to observed outputs (settlement at given x after N cycles, layer shares,
//! any jump-step quantity of summary.json), then predict the rest.
//!
//! - [`spec`]: the calibration file (parameters, targets, method), checked before anything runs;
//! - [`replay`]: the fast path, Li-Selig over the stresses of a simulated study;
//! - [`outcome`]: a study's (or a replay's) outputs as the targets read them;
//! - [`fit`]: Nelder-Mead on the weighted residuals.
//!
//! Methods. `fast` (the default): fit on the replay of a simulated study of the base (run first
//! unless `study` names one), then run one full study at the fitted values to verify it and
//! report how far each target moved against the fast path's estimate; with `iterations` > 1 the
//! next fit replays the verifying study's stresses, until the fitted values change by less than
//! 0.1% of their bounds. `full`: every evaluation is a full study (any parameter, any output).
//! `nested` ([`nested`]): the parameters that change the dynamics in an outer fit whose every
//! evaluation simulates `passages` jump steps, the Li-Selig ones in an inner fast fit on those,
//! then one full study verifies.
//!
//! The calibration's folder:
//!
//! | file | content |
//! |---|---|
//! | `calibration.toml` | the file as given |
//! | `studies/base/` | the base study whose stresses the first fast fit replays (unless `study` is given) |
//! | `studies/verify-N/` | the full study at the N-th fit's values |
//! | `studies/eval-NNNN/` | method `full`: one study per evaluation |
//! | `studies/outer-NNNN/` | method `nested`: the `passages` jump steps of each outer evaluation |
//! | `calibration.json` | every fit: values, objective, per target the observation, the prediction, the residual and (fast) the estimate; the verification: the study's value and how far it moved |
//! | `calibration.md` | the same as tables |
//! | `calibrated.toml` | the base scenario with the calibrated values, labelled as calibrated |

pub mod fit;
pub mod nested;
pub mod outcome;
pub mod replay;
pub mod spec;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::RunError;
use crate::results::write_atomic;
use crate::scenario::{Scenario, ScenarioError};
use outcome::Outcome;
use replay::{Mapping, StoredStudy};
pub use spec::{Calibration, Method, Parameter, Target, When};

/// Residual of a target the study does not reach (a jump step beyond its end, say).
const UNREACHED_RESIDUAL: f64 = 1e3;
/// Fits stop when the values move less than this fraction of their bounds (on the scale).
const VALUES_SETTLED: f64 = 1e-3;
/// The replay at a study's own parameters differs from the study by the stored stresses'
/// rounding (7 digits) at most; more means the stresses are not those its steps used.
const REPLAY_TOLERANCE: f64 = 1e-4;

/// One target after a fit.
#[derive(Debug, Clone, Serialize)]
pub struct TargetResult {
    pub name: String,
    pub observed: f64,
    /// The fit's value (fast path: the replay's).
    pub predicted: Option<f64>,
    pub residual: f64,
    /// Fast path: the estimated error of `predicted` (see [`replay`]).
    pub estimate: Option<f64>,
    /// The verifying study's value and its distance from `predicted`.
    pub verified: Option<f64>,
    pub moved: Option<f64>,
}

/// One fit and its verification.
#[derive(Debug, Clone, Serialize)]
pub struct FitRecord {
    pub iteration: usize,
    /// The study whose stresses the fast path replayed (none for `full`).
    pub stresses_from: Option<PathBuf>,
    /// The replay of that study at its own parameters against the study: the largest relative
    /// difference of S at A, S at B and N_p over its jump steps.
    pub replay_check: Option<f64>,
    pub values: Vec<f64>,
    pub objective: f64,
    pub evaluations: usize,
    pub targets: Vec<TargetResult>,
    pub verification: Option<PathBuf>,
    /// The verifying study's objective at the fitted values.
    pub verified_objective: Option<f64>,
}

/// `calibration.json`.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationReport {
    pub status: String,
    pub method: Method,
    pub parameters: Vec<Parameter>,
    pub targets: Vec<Target>,
    pub fits: Vec<FitRecord>,
    /// The calibrated values (the last fit's), by key.
    pub calibrated: Vec<(String, f64)>,
}

/// How `orchestrator calibrate` runs.
#[derive(Debug, Clone, Default)]
pub struct CalibrationOptions {
    /// The calibration's folder (default `results/calibration-<id>`); the same folder again
    /// reuses its finished studies.
    pub out: Option<PathBuf>,
    pub progress: bool,
}

/// Check every scenario the calibration can make: at the start and with each parameter at
/// either bound (the others at their start), naming the parameter that a refusal concerns;
/// layers and cars the targets name must exist. Returns the soil's cells.
pub fn check(c: &Calibration) -> Result<tttz_protocol::Cells, RunError> {
    let start: Vec<f64> = c.parameters.iter().map(|p| p.start).collect();
    let scenario = |values: &[f64]| -> Result<Scenario, RunError> { Ok(Scenario::parse(&c.scenario_text(values)?, c.base_dir.clone())?) };
    let base = scenario(&start).map_err(|e| RunError::Calibration { what: "start".into(), source: Box::new(e) })?;
    if !base.is_study() {
        return Err(ScenarioError { field: "base".into(), reason: "the base is not a jump-step study (it has no [settlement] node)".into() }.into());
    }
    let cells = crate::soil_mesh::cells_of(&base).map_err(|e| RunError::Calibration { what: "start".into(), source: Box::new(e) })?;
    for (i, p) in c.parameters.iter().enumerate() {
        for bound in [p.lower, p.upper] {
            let mut v = start.clone();
            v[i] = bound;
            let named = |e: RunError| RunError::Calibration { what: format!("parameter `{}` = {bound}", p.key), source: Box::new(e) };
            let sc = scenario(&v).map_err(named)?;
            crate::check::check_scenario(&sc).map_err(named)?;
        }
    }
    for (i, t) in c.targets.iter().enumerate() {
        let field = format!("target[{i}] (`{}`)", t.output);
        if let Some(layer) = t.output.strip_prefix("layer_shares_a.").or_else(|| t.output.strip_prefix("layer_shares_b.")) {
            if !cells.layers.iter().any(|l| l == layer) {
                return Err(ScenarioError { field, reason: format!("the soil has no layer `{layer}`; its layers: {}", cells.layers.join(", ")) }.into());
            }
        }
    }
    Ok(cells)
}

/// Residuals of every target on `outcome`.
fn residuals(targets: &[Target], outcome: &Outcome) -> Vec<f64> {
    targets.iter().map(|t| outcome.value(t).map_or(UNREACHED_RESIDUAL, |v| t.residual(v))).collect()
}

/// Run (or reuse) the study of `text` in `dir`.
fn study(text: &str, base_dir: &Path, dir: &Path, progress: bool) -> Result<Outcome, RunError> {
    let scenario = Scenario::parse(text, base_dir.to_path_buf())?;
    let finished = |d: &Path| std::fs::read_to_string(d.join("summary.json")).ok().and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok()).and_then(|v| v.get("status").and_then(|s| s.as_str()).map(String::from));
    if let Ok(old) = std::fs::read_to_string(dir.join("scenario.toml")) {
        if old != scenario.text {
            return Err(ScenarioError { field: "--out".into(), reason: format!("{} holds another study; give a new folder", dir.display()) }.into());
        }
        if matches!(finished(dir).as_deref(), Some("completed") | Some("stopped")) {
            return Outcome::read(dir);
        }
    }
    let resume = dir.join("study-state.json").is_file();
    crate::study::run_study(&scenario, dir, resume, progress).map_err(|(e, _)| e)?;
    Outcome::read(dir)
}

/// `orchestrator calibrate FILE`: check, fit, verify, write the folder.
pub fn run_calibration(c: &Calibration, options: &CalibrationOptions) -> Result<CalibrationReport, RunError> {
    let cells = check(c)?;
    let dir = options.out.clone().unwrap_or_else(|| PathBuf::from("results").join(format!("calibration-{}", tttz_protocol::RunId::fresh().as_str())));
    std::fs::create_dir_all(dir.join("studies")).map_err(|e| RunError::io(&dir, e))?;
    let dir = dir.canonicalize().map_err(|e| RunError::io(&dir, e))?;
    write_atomic(&dir.join("calibration.toml"), c.text.as_bytes())?;
    let mut report = CalibrationReport { status: "running".into(), method: c.method, parameters: c.parameters.clone(), targets: c.targets.clone(), fits: vec![], calibrated: vec![] };
    let result = match c.method {
        Method::Fast => fast(c, &dir, cells, options, &mut report),
        Method::Full => full(c, &dir, options, &mut report),
        Method::Nested => nested::nested(c, &dir, cells, options, &mut report),
    };
    report.status = match &result {
        Ok(()) => "completed".into(),
        Err(e) => format!("failed: {e}"),
    };
    if let Some(last) = report.fits.last() {
        report.calibrated = c.parameters.iter().map(|p| p.key.clone()).zip(last.values.iter().copied()).collect();
    }
    write_report(c, &dir, &report)?;
    result.map(|()| report)
}

fn fast(c: &Calibration, dir: &Path, cells: tttz_protocol::Cells, options: &CalibrationOptions, report: &mut CalibrationReport) -> Result<(), RunError> {
    let base_text = c.base_scenario_text()?;
    let mut stored_dir = match &c.study {
        Some(s) => {
            let theirs = Scenario::from_file(&s.join("scenario.toml"))?;
            same_but_settlement(&base_text, &theirs.text).map_err(|reason| ScenarioError { field: "study".into(), reason })?;
            s.clone()
        }
        None => {
            crate::say!("calibration: the base study, whose stresses the fast path replays");
            let d = dir.join("studies").join("base");
            study(&base_text, &c.base_dir, &d, options.progress)?;
            d
        }
    };
    let mut start: Vec<f64> = c.parameters.iter().map(|p| p.start).collect();
    for iteration in 1..=c.iterations {
        let stored = StoredStudy::read(&stored_dir, cells.clone())?;
        // The replay at the study's own parameters must give the study's settlement: else its
        // stored stresses are not what its jump steps used.
        let replay_check = replay_check(&stored)?;
        let replay_at = |values: &[f64], mapping: Mapping| -> Result<Outcome, RunError> {
            let sc = Scenario::parse(&c.scenario_text(values)?, c.base_dir.clone())?;
            replay::replay(&stored, &sc, mapping)
        };
        let mut objective = |values: &[f64]| -> Result<Vec<f64>, RunError> { Ok(residuals(&c.targets, &replay_at(values, Mapping::Level)?)) };
        let found = fit::fit(&c.parameters, &start, c.initial_step, c.max_evaluations, 1e-14, &mut objective)?;
        let values = found.best.values.clone();
        let targets = fast_targets(c, &stored, &values)?;
        crate::say!("calibration fit {iteration} ({} evaluations on the stresses of {}): {}; objective {:.3e}", found.evaluations, stored_dir.display(), values_line(&c.parameters, &values), found.best.objective);
        report.fits.push(FitRecord { iteration, stresses_from: Some(stored_dir.clone()), replay_check: Some(replay_check), values: values.clone(), objective: found.best.objective, evaluations: found.evaluations, targets, verification: None, verified_objective: None });
        write_report(c, dir, report)?;
        if !c.verify {
            break;
        }
        let vdir = verify(c, dir, &values, options, report)?;
        let settled = c.parameters.iter().zip(&start).zip(&values).all(|((p, &a), &b)| (p.unit(a) - p.unit(b)).abs() < VALUES_SETTLED);
        if settled && iteration > 1 {
            break;
        }
        start = values;
        stored_dir = vdir;
    }
    Ok(())
}

/// The replay of `stored` at its own parameters against the study: it must give the study's
/// settlement, else its stored stresses are not what its jump steps used.
fn replay_check(stored: &StoredStudy) -> Result<f64, RunError> {
    let own = replay::replay(stored, &stored.scenario, Mapping::Level)?;
    let check = replay::difference(&own, &Outcome::read(&stored.dir)?);
    if !(check <= REPLAY_TOLERANCE) {
        return Err(RunError::malformed(&stored.dir, format!("the replay of this study at its own parameters differs from it by {check:.2e} (relative, S at A and B, N_p): its stored stresses are not those of its jump steps")));
    }
    Ok(check)
}

/// Per target: the replay's value at `values` on `stored` and its estimate (the larger
/// distance to the replays by index and on the first passage alone, see [`replay`]).
fn fast_targets(c: &Calibration, stored: &StoredStudy, values: &[f64]) -> Result<Vec<TargetResult>, RunError> {
    let replay_at = |mapping: Mapping| -> Result<Outcome, RunError> { replay::replay(stored, &Scenario::parse(&c.scenario_text(values)?, c.base_dir.clone())?, mapping) };
    let (level, index, first) = (replay_at(Mapping::Level)?, replay_at(Mapping::Index)?, replay_at(Mapping::First)?);
    Ok(c.targets
        .iter()
        .map(|t| {
            let predicted = level.value(t);
            let estimate = predicted.map(|p| [index.value(t), first.value(t)].iter().flatten().map(|v| (v - p).abs()).fold(0.0, f64::max));
            TargetResult { name: t.name.clone(), observed: t.value, predicted, residual: predicted.map_or(UNREACHED_RESIDUAL, |p| t.residual(p)), estimate, verified: None, moved: None }
        })
        .collect())
}

/// One full study at the last fit's `values` (`studies/verify-N`): per target its value and
/// how far it moved from the fit's. Returns the study's folder.
fn verify(c: &Calibration, dir: &Path, values: &[f64], options: &CalibrationOptions, report: &mut CalibrationReport) -> Result<PathBuf, RunError> {
    let iteration = report.fits.len();
    let vdir = dir.join("studies").join(format!("verify-{iteration}"));
    crate::say!("calibration: verifying fit {iteration} by a full study in {}", vdir.display());
    let verified = study(&c.scenario_text(values)?, &c.base_dir, &vdir, options.progress)?;
    let fit = report.fits.last_mut().expect("a fit to verify");
    for (r, t) in fit.targets.iter_mut().zip(&c.targets) {
        r.verified = verified.value(t);
        r.moved = r.verified.zip(r.predicted).map(|(v, p)| v - p);
    }
    fit.verification = Some(vdir.clone());
    fit.verified_objective = Some(fit::objective(&residuals(&c.targets, &verified)));
    for r in &fit.targets {
        crate::say!("  {}: observed {:.4}, fit {:.4} (estimate {:.2e}), verified {:.4}", r.name, r.observed, r.predicted.unwrap_or(f64::NAN), r.estimate.unwrap_or(f64::NAN), r.verified.unwrap_or(f64::NAN));
    }
    write_report(c, dir, report)?;
    Ok(vdir)
}

fn full(c: &Calibration, dir: &Path, options: &CalibrationOptions, report: &mut CalibrationReport) -> Result<(), RunError> {
    let start: Vec<f64> = c.parameters.iter().map(|p| p.start).collect();
    let mut count = 0usize;
    let mut objective = |values: &[f64]| -> Result<Vec<f64>, RunError> {
        count += 1;
        let d = dir.join("studies").join(format!("eval-{count:04}"));
        let outcome = study(&c.scenario_text(values)?, &c.base_dir, &d, options.progress)?;
        let r = residuals(&c.targets, &outcome);
        crate::say!("calibration evaluation {count}: {}; objective {:.3e}", values_line(&c.parameters, values), fit::objective(&r));
        Ok(r)
    };
    let found = fit::fit(&c.parameters, &start, c.initial_step, c.max_evaluations, 1e-14, &mut objective)?;
    let values = found.best.values.clone();
    let targets = c
        .targets
        .iter()
        .zip(&found.best.residuals)
        .map(|(t, &r)| {
            let predicted = if r == UNREACHED_RESIDUAL { None } else { Some(match t.uncertainty { Some(s) => t.value + r * s, None => t.value + r * t.value.abs() / t.weight }) };
            TargetResult { name: t.name.clone(), observed: t.value, predicted, residual: r, estimate: None, verified: None, moved: None }
        })
        .collect();
    report.fits.push(FitRecord { iteration: 1, stresses_from: None, replay_check: None, values, objective: found.best.objective, evaluations: found.evaluations, targets, verification: None, verified_objective: None });
    Ok(())
}

fn values_line(parameters: &[Parameter], values: &[f64]) -> String {
    parameters.iter().zip(values).map(|(p, v)| format!("{} = {v:.6e}", p.key)).collect::<Vec<_>>().join(", ")
}

/// The study's scenario and the base agree outside `[settlement]` (its stresses are then the
/// base's); otherwise the first key where they differ.
fn same_but_settlement(base: &str, theirs: &str) -> Result<(), String> {
    let strip = |t: &str| -> Result<toml::Table, String> {
        let mut doc: toml::Table = toml::from_str(t).map_err(|e| e.message().to_string())?;
        doc.remove("settlement");
        if let Some(run) = doc.get_mut("run").and_then(|r| r.as_table_mut()) {
            run.remove("output");
        }
        Ok(doc)
    };
    let (a, b) = (strip(base)?, strip(theirs)?);
    match a.keys().chain(b.keys()).find(|k| a.get(*k) != b.get(*k)) {
        None => Ok(()),
        Some(k) => Err(format!("the study's scenario differs from the base in `[{k}]`: its stresses are not the base's")),
    }
}

/// `calibration.json`, `calibration.md` and (after a fit) `calibrated.toml`.
fn write_report(c: &Calibration, dir: &Path, report: &CalibrationReport) -> Result<(), RunError> {
    write_atomic(&dir.join("calibration.json"), serde_json::to_string_pretty(report).expect("serialises").as_bytes())?;
    let mut md = format!("# Calibration ({:?})\n\n{}\n\n", report.method, c.description.as_deref().unwrap_or(""));
    for f in &report.fits {
        md.push_str(&format!("## Fit {} ({} evaluations, objective {:.3e}", f.iteration, f.evaluations, f.objective));
        if let Some(v) = f.verified_objective {
            md.push_str(&format!(", verified {v:.3e}"));
        }
        md.push_str(")\n\n| parameter | calibrated value | bounds |\n|---|---|---|\n");
        for (p, v) in c.parameters.iter().zip(&f.values) {
            md.push_str(&format!("| `{}` | {v:.6e} | [{:e}, {:e}] {:?} |\n", p.key, p.lower, p.upper, p.scale));
        }
        md.push_str("\n| target | observed | fit | estimate | verified | moved |\n|---|---|---|---|---|---|\n");
        let num = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        for t in &f.targets {
            md.push_str(&format!("| {} | {:.4} | {} | {} | {} | {} |\n", t.name, t.observed, num(t.predicted), t.estimate.map_or("-".into(), |e| format!("{e:.2e}")), num(t.verified), num(t.moved)));
        }
        md.push('\n');
    }
    write_atomic(&dir.join("calibration.md"), md.as_bytes())?;
    if let Some(last) = report.fits.last() {
        let text = c.scenario_text(&last.values)?;
        let mut header = String::from("# CALIBRATED by `orchestrator calibrate` (calibration.json in this folder): these values are fitted, not measured:\n");
        for (p, v) in c.parameters.iter().zip(&last.values) {
            header.push_str(&format!("#   {} = {v:.6e}\n", p.key));
        }
        write_atomic(&dir.join("calibrated.toml"), format!("{header}\n{text}").as_bytes())?;
    }
    Ok(())
}
