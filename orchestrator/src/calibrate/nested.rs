//! `method = "nested"`: parameters that change the dynamics (the subsoil's stiffness, say) at
//! the cost of a few simulated passages per evaluation instead of a whole study.
//!
//! The parameters split in two. Those the fast path can vary (Li-Selig's a, b, m, sigma_s, the
//! jump-step settings) are fitted by an inner fast fit; the others (everything that changes a
//! passage's stresses) by an outer Nelder-Mead. Each outer evaluation runs a study of
//! `passages` jump steps (`studies/outer-NNNN/`, the inner parameters at their start, so that
//! its scenario depends on the outer values alone and a rerun reuses it), then fits the inner
//! parameters on its stored stresses (starting from the last inner fit's values); the outer
//! objective is that inner fit's best. The replay carries those passages' stresses over the
//! whole study: with `passages = 1` it has no settlement feedback at all (the fast path's
//! [`Mapping::First`](super::replay::Mapping::First)), and no estimate of what that misses; the
//! verifying full study at the end says how far it moved.

use std::path::Path;

use super::fit::{self, Evaluation};
use super::replay::{self, Mapping, StoredStudy};
use super::spec::{fast_path_parameter, Calibration, Parameter};
use super::{fast_targets, replay_check, residuals, study, values_line, verify, write_report, CalibrationOptions, CalibrationReport, FitRecord};
use crate::error::RunError;
use crate::scenario::{Scenario, ScenarioError};

/// One outer evaluation: every parameter's value (the inner ones fitted) and its study.
struct OuterEvaluation {
    values: Vec<f64>,
    inner: Evaluation,
    study: std::path::PathBuf,
    replay_check: f64,
}

pub fn nested(c: &Calibration, dir: &Path, cells: tttz_protocol::Cells, options: &CalibrationOptions, report: &mut CalibrationReport) -> Result<(), RunError> {
    let (inner_index, outer_index): (Vec<usize>, Vec<usize>) = (0..c.parameters.len()).partition(|&i| fast_path_parameter(&c.parameters[i].key).is_ok());
    let pick = |index: &[usize]| -> Vec<Parameter> { index.iter().map(|&i| c.parameters[i].clone()).collect() };
    let (inner_parameters, outer_parameters) = (pick(&inner_index), pick(&outer_index));
    let start: Vec<f64> = c.parameters.iter().map(|p| p.start).collect();
    let merge = |outer: &[f64], inner: &[f64]| -> Vec<f64> {
        let mut v = start.clone();
        for (&i, &x) in outer_index.iter().zip(outer) {
            v[i] = x;
        }
        for (&i, &x) in inner_index.iter().zip(inner) {
            v[i] = x;
        }
        v
    };
    let mut inner_start: Vec<f64> = inner_parameters.iter().map(|p| p.start).collect();
    let mut log: Vec<OuterEvaluation> = Vec::new();
    let mut objective = |outer: &[f64]| -> Result<Vec<f64>, RunError> {
        let k = log.len() + 1;
        let sdir = dir.join("studies").join(format!("outer-{k:04}"));
        study(&passages_text(c, &merge(outer, &[]))?, &c.base_dir, &sdir, options.progress)?;
        let stored = StoredStudy::read(&sdir, cells.clone())?;
        let replay_check = replay_check(&stored)?;
        let mut replayed = |inner: &[f64]| -> Result<Vec<f64>, RunError> {
            let sc = Scenario::parse(&c.scenario_text(&merge(outer, inner))?, c.base_dir.clone())?;
            Ok(residuals(&c.targets, &replay::replay(&stored, &sc, Mapping::Level)?))
        };
        let inner = if inner_parameters.is_empty() {
            let r = replayed(&[])?;
            Evaluation { values: vec![], objective: fit::objective(&r), residuals: r }
        } else {
            fit::fit(&inner_parameters, &inner_start, c.initial_step, c.inner_evaluations, 1e-14, &mut replayed)?.best
        };
        inner_start = inner.values.clone();
        let values = merge(outer, &inner.values);
        crate::say!("calibration outer evaluation {k} ({} passages): {}; objective {:.3e}", c.passages, values_line(&c.parameters, &values), inner.objective);
        let residuals = inner.residuals.clone();
        log.push(OuterEvaluation { values, inner, study: sdir, replay_check });
        Ok(residuals)
    };
    let outer_start: Vec<f64> = outer_parameters.iter().map(|p| p.start).collect();
    let found = fit::fit(&outer_parameters, &outer_start, c.initial_step, c.max_evaluations, 1e-14, &mut objective)?;
    let best = log.iter().min_by(|a, b| a.inner.objective.total_cmp(&b.inner.objective)).expect("one outer evaluation at least");
    let stored = StoredStudy::read(&best.study, cells)?;
    let mut targets = fast_targets(c, &stored, &best.values)?;
    if c.passages == 1 {
        // One passage: the replays by level, by index and on the first passage are the same.
        for t in &mut targets {
            t.estimate = None;
        }
    }
    report.fits.push(FitRecord {
        iteration: 1,
        stresses_from: Some(best.study.clone()),
        replay_check: Some(best.replay_check),
        values: best.values.clone(),
        objective: best.inner.objective,
        evaluations: found.evaluations,
        targets,
        verification: None,
        verified_objective: None,
    });
    write_report(c, dir, report)?;
    if c.verify {
        let values = best.values.clone();
        verify(c, dir, &values, options, report)?;
    }
    Ok(())
}

/// The scenario at `values` cut to `passages` jump steps.
fn passages_text(c: &Calibration, values: &[f64]) -> Result<String, RunError> {
    let mut doc: toml::Table = toml::from_str(&c.scenario_text(values)?).map_err(|e| ScenarioError { field: "base".into(), reason: e.message().to_string() })?;
    crate::sweep::spec::assign(&mut doc, "study.max_jump_steps", toml::Value::Integer(c.passages as i64)).map_err(|reason| ScenarioError { field: "passages".into(), reason })?;
    Ok(toml::to_string(&doc).expect("a TOML table serialises"))
}
