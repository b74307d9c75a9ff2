//! `orchestrator sweep-collect DIR` (also the end of every local sweep): one row per point with
//! its axis values, how it ended and the chosen outputs, as `table.csv` and `table.json`, and a
//! plot of each numeric output against each axis (one line per combination of the other axes)
//! in `report/`.
//!
//! Outputs by name (a study's from its last jump step, `summary.json` `jump_steps`):
//! `total_cycles` (N_p), `jump_steps`, `settlement_a_mm`, `settlement_b_mm`,
//! `max_settlement_mm`, `bending_angle_permille`, `tqi_left_mm`, `tqi_right_mm`,
//! `sperling_vertical` and `car_body_max_acc_g` (the first car), `max_wheel_rail_force_kn`
//! (a run's from `records/vehicle.parquet`), `max_soil_acc_m_s2`, `windows_completed`,
//! `track_soil_iterations`, `contact_iterations` (means per instant), `static_start_seconds`,
//! `windows_seconds`, `peak_memory_mb` (all nodes), `verification_max_relative_error` (chains),
//! `node_seconds.<role>`; and `summary.<path>` for any value of `summary.json` (`.`-separated,
//! array indices from 0, negative from the end). Always: `status`, `exit_code`, `wall_seconds`.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::Value;

use super::{outcome, point_dir, read_state, Point, Sweep, SweepState};
use crate::error::RunError;
use crate::scenario::{Scenario, ScenarioError};

const STUDY_OUTPUTS: [&str; 10] = ["total_cycles", "jump_steps", "settlement_a_mm", "settlement_b_mm", "bending_angle_permille", "tqi_left_mm", "tqi_right_mm", "sperling_vertical", "car_body_max_acc_g", "max_wheel_rail_force_kn"];
const RUN_OUTPUTS: [&str; 6] = ["windows_completed", "windows_seconds", "track_soil_iterations", "contact_iterations", "max_wheel_rail_force_kn", "peak_memory_mb"];
const NAMED: [&str; 20] = [
    "total_cycles",
    "jump_steps",
    "settlement_a_mm",
    "settlement_b_mm",
    "max_settlement_mm",
    "bending_angle_permille",
    "tqi_left_mm",
    "tqi_right_mm",
    "sperling_vertical",
    "car_body_max_acc_g",
    "max_wheel_rail_force_kn",
    "max_soil_acc_m_s2",
    "windows_completed",
    "track_soil_iterations",
    "contact_iterations",
    "static_start_seconds",
    "windows_seconds",
    "peak_memory_mb",
    "verification_max_relative_error",
    "wall_seconds",
];

/// The outputs a sweep collects: its own list (each name checked), else the defaults of a study
/// or of a run.
pub fn outputs_of(sweep: &Sweep) -> Result<Vec<String>, ScenarioError> {
    match &sweep.outputs {
        Some(list) => {
            for (i, o) in list.iter().enumerate() {
                let known = NAMED.contains(&o.as_str()) || o.starts_with("summary.") && o.len() > 8 || o.strip_prefix("node_seconds.").is_some_and(|r| ["vehicle", "track", "soil", "settlement"].contains(&r));
                if !known || ["status", "exit_code"].contains(&o.as_str()) {
                    return Err(ScenarioError { field: format!("outputs[{i}]"), reason: format!("unknown output `{o}`; the outputs: {}, node_seconds.<role>, summary.<path>", NAMED.join(", ")) });
                }
            }
            // The table has these columns anyway.
            Ok(list.iter().filter(|o| o.as_str() != "wall_seconds").cloned().collect())
        }
        None => {
            let base = Scenario::parse(&sweep.base_text, sweep.base_dir.clone()).ok();
            let study = base.as_ref().is_some_and(|s| s.is_study() && !sweep.passage);
            let mut outputs: Vec<String> = if study { STUDY_OUTPUTS.iter() } else { RUN_OUTPUTS.iter() }.map(|s| s.to_string()).collect();
            // The chain verification system's difference to the monolithic solve.
            if base.is_some_and(|s| s.nodes.iter().all(|n| n.model == "chain")) {
                outputs.push("verification_max_relative_error".into());
            }
            Ok(outputs)
        }
    }
}

/// A value of `summary.json` by a `.`-separated path (array indices, negative from the end).
fn at_path<'a>(v: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.').try_fold(v, |v, k| match v {
        Value::Object(m) => m.get(k),
        Value::Array(a) => {
            let i: i64 = k.parse().ok()?;
            let i = if i < 0 { a.len() as i64 + i } else { i };
            a.get(usize::try_from(i).ok()?)
        }
        _ => None,
    })
}

/// The largest wheel-rail force of a run, kN, from its vehicle records (`run.records = "full"`).
fn max_wheel_force(dir: &Path) -> Option<f64> {
    let table = tttz_table::read(&dir.join("records").join("vehicle.parquet")).ok()?;
    let max = table
        .names
        .iter()
        .zip(&table.columns)
        .filter(|(h, _)| h.starts_with("wheel") && h.ends_with("_force_N"))
        .flat_map(|(_, c)| c.iter().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    (max.is_finite()).then_some(max / 1e3)
}

/// One output of one point.
fn output(name: &str, dir: &Path, summary: &Value) -> Option<Value> {
    if let Some(path) = name.strip_prefix("summary.") {
        return at_path(summary, path).cloned();
    }
    let last = summary["jump_steps"].as_array().and_then(|a| a.last());
    let study = last.is_some();
    let f = |x: f64| Some(Value::from(x));
    match name {
        "total_cycles" => summary.get("total_cycles").cloned(),
        "jump_steps" => summary["jump_steps"].as_array().map(|a| Value::from(a.len())),
        "sperling_vertical" | "car_body_max_acc_g" => last.and_then(|l| l[name].get(0)).cloned(),
        "max_wheel_rail_force_kn" if !study => max_wheel_force(dir).and_then(f),
        "settlement_a_mm" | "settlement_b_mm" | "max_settlement_mm" | "bending_angle_permille" | "tqi_left_mm" | "tqi_right_mm" | "max_wheel_rail_force_kn" | "max_soil_acc_m_s2" => last.and_then(|l| l.get(name)).cloned(),
        "track_soil_iterations" => summary["track_soil"].get("mean_iterations").cloned(),
        "contact_iterations" => summary["contact"].get("mean_iterations").cloned(),
        "windows_completed" | "static_start_seconds" | "windows_seconds" => summary.get(name).cloned(),
        "peak_memory_mb" => summary["nodes"].as_array().map(|n| Value::from(n.iter().filter_map(|n| n["peak_memory_bytes"].as_f64()).sum::<f64>() / 1e6)),
        "verification_max_relative_error" => summary["verification"]["max_relative_error"].as_object().map(|m| Value::from(m.values().filter_map(Value::as_f64).fold(0.0, f64::max))),
        _ => {
            let role = name.strip_prefix("node_seconds.")?;
            // A study sums its passages per node; a run lists its nodes.
            summary["node_seconds"].get(role).cloned().or_else(|| summary["nodes"].as_array()?.iter().find(|n| n["role"] == role).and_then(|n| n.get("seconds")).cloned())
        }
    }
}

/// The table: one row per point, columns `index`, each axis, `status`, `exit_code`,
/// `wall_seconds`, each output.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTable {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<Value>>,
}

impl SweepTable {
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

fn row(dir: &Path, state: &SweepState, p: &Point) -> Vec<Value> {
    let pdir = point_dir(dir, p);
    let summary: Value = std::fs::read_to_string(pdir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or(Value::Null);
    let done = outcome(dir, p);
    let mut r = vec![Value::from(p.index)];
    r.extend(p.values.iter().map(|(_, v)| toml_to_json(v)));
    r.push(Value::from(done.as_ref().map_or("unfinished", |o| o.status.as_str())));
    r.push(done.as_ref().map_or(Value::Null, |o| Value::from(o.exit_code)));
    r.push(done.as_ref().map_or(Value::Null, |o| Value::from(o.wall_seconds)));
    r.extend(state.outputs.iter().map(|o| if summary.is_null() { Value::Null } else { output(o, &pdir, &summary).unwrap_or(Value::Null) }));
    r
}

pub fn toml_to_json(v: &toml::Value) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

/// The table of the sweep in `dir`, from its points' folders.
pub fn table(dir: &Path) -> Result<SweepTable, RunError> {
    let state = read_state(dir)?;
    let mut columns = vec!["index".to_string()];
    columns.extend(state.axes.iter().map(|a| a.key.clone()));
    columns.extend(["status", "exit_code", "wall_seconds"].map(String::from));
    columns.extend(state.outputs.iter().cloned());
    let rows = state.points.iter().map(|p| row(dir, &state, p)).collect();
    Ok(SweepTable { columns, rows })
}

fn cell(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Write `table.csv`, `table.json` and the report; returns the table.
pub fn collect(dir: &Path) -> Result<SweepTable, RunError> {
    let t = table(dir)?;
    let path = dir.join("table.csv");
    let mut w = csv::Writer::from_path(&path).map_err(|source| RunError::Csv { path: path.clone(), source })?;
    w.write_record(&t.columns).map_err(|source| RunError::Csv { path: path.clone(), source })?;
    for r in &t.rows {
        w.write_record(r.iter().map(cell)).map_err(|source| RunError::Csv { path: path.clone(), source })?;
    }
    w.flush().map_err(|e| RunError::io(&path, e))?;
    let json: Vec<BTreeMap<&str, &Value>> = t.rows.iter().map(|r| t.columns.iter().map(String::as_str).zip(r).collect()).collect();
    crate::results::write_atomic(&dir.join("table.json"), serde_json::to_string_pretty(&json).expect("serialises").as_bytes())?;
    report(dir, &t)?;
    if let Some(path) = super::convergence::write(dir)? {
        tracing::info!(path = %path.display(), "mesh convergence table written");
    }
    Ok(t)
}

/// File-name-safe form of a key.
fn slug(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '-' }).collect()
}

/// Each numeric output against each axis: x the axis value (its index among the axis' values
/// where they are not numbers), one line per combination of the other axes.
fn report(dir: &Path, t: &SweepTable) -> Result<(), RunError> {
    let state = read_state(dir)?;
    let rdir = dir.join("report");
    std::fs::create_dir_all(&rdir).map_err(|e| RunError::io(&rdir, e))?;
    let mut images = Vec::new();
    let first_output = t.columns.len() - state.outputs.len();
    for (a, axis) in state.axes.iter().enumerate() {
        let numeric = axis.values.iter().all(|v| v.as_float().is_some() || v.as_integer().is_some());
        let x_of = |v: &Value| -> Option<f64> {
            if numeric { v.as_f64() } else { axis.values.iter().position(|w| toml_to_json(w) == *v).map(|i| i as f64) }
        };
        for o in first_output..t.columns.len() {
            let output = &t.columns[o];
            let mut lines: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
            for r in &t.rows {
                let (Some(x), Some(y)) = (x_of(&r[1 + a]), r[o].as_f64()) else { continue };
                let others: Vec<String> = state.axes.iter().enumerate().filter(|(b, _)| *b != a).map(|(b, ax)| format!("{} = {}", ax.key, cell(&r[1 + b]))).collect();
                lines.entry(others.join(", ")).or_default().push((x, y));
            }
            if lines.is_empty() {
                continue;
            }
            let x_label = if numeric { axis.key.clone() } else { format!("{} (index of {})", axis.key, axis.values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", ")) };
            let mut plot = tttz_report::LinePlot::new(format!("{output} against {}", axis.key), x_label, output.clone());
            plot.markers = true;
            for (label, mut pts) in lines {
                pts.sort_by(|p, q| p.0.total_cmp(&q.0));
                plot.series.push(tttz_report::Series::new(label, pts.iter().map(|p| p.0).collect(), pts.iter().map(|p| p.1).collect()));
            }
            let file = format!("{}-vs-{}.png", slug(output), slug(&axis.key));
            tttz_report::write_line_plot(&rdir.join(&file), &plot)?;
            images.push((file, format!("{output} against {}", axis.key)));
        }
    }
    let table = tttz_report::Table { header: t.columns.clone(), rows: t.rows.iter().map(|r| r.iter().map(cell).collect()).collect() };
    let intro = format!("Sweep of `{}`: {} points over {}.", state.base, state.points.len(), state.axes.iter().map(|a| a.key.as_str()).collect::<Vec<_>>().join(", "));
    tttz_report::write_index_html(&rdir.join("index.html"), "tttz sweep", &intro, &images, &table)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_paths_index_objects_and_arrays() {
        let v: Value = serde_json::from_str(r#"{"a": {"b": [1, 2, {"c": 3}]}}"#).unwrap();
        assert_eq!(at_path(&v, "a.b.0"), Some(&Value::from(1)));
        assert_eq!(at_path(&v, "a.b.-1.c"), Some(&Value::from(3)));
        assert_eq!(at_path(&v, "a.x"), None);
    }
}
