//! A study's outputs as the targets read them: its jump records and centre lines, from a
//! study's folder or from the fast path's replay.

use std::path::Path;

use super::spec::{Target, When};
use crate::error::RunError;
use crate::jump_record::JumpRecord;

#[derive(Debug, Clone, Default)]
pub struct Outcome {
    pub records: Vec<JumpRecord>,
    /// Per jump step: the centre line's settlement, (x, S) in m.
    pub centre: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Outcome {
    /// `summary.json`'s jump steps and `settlement/step-KKK.csv` of a study's folder.
    pub fn read(dir: &Path) -> Result<Self, RunError> {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path).map_err(|e| RunError::io(&path, e))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| RunError::malformed(&path, e.to_string()))?;
        let records: Vec<JumpRecord> = serde_json::from_value(v.get("jump_steps").cloned().unwrap_or_default()).map_err(|e| RunError::malformed(&path, format!("jump_steps: {e}")))?;
        let mut centre = Vec::new();
        for r in &records {
            let (_, rows) = crate::report::read_csv(&dir.join("settlement").join(format!("step-{:03}.csv", r.step)))?;
            centre.push((rows.iter().map(|row| row[0]).collect(), rows.iter().map(|row| row[1]).collect()));
        }
        Ok(Outcome { records, centre })
    }

    /// `target`'s output, or None where the study does not reach it (a jump step or a cycle
    /// count beyond its end, a layer or car it does not have).
    pub fn value(&self, target: &Target) -> Option<f64> {
        let at = |i: usize| -> Option<f64> {
            if target.output == "settlement_mm" {
                let (x, s) = &self.centre[i];
                return Some(tttz_analysis::interpolate(x, s, target.x?) * 1e3);
            }
            let v = serde_json::to_value(&self.records[i]).ok()?;
            let mut parts = target.output.splitn(2, '.');
            let field = v.get(parts.next()?)?;
            match parts.next() {
                None => field.as_f64(),
                Some(k) => match field {
                    serde_json::Value::Array(a) => a.get(k.parse::<usize>().ok()?)?.as_f64(),
                    other => other.get(k)?.as_f64(),
                },
            }
        };
        let last = self.records.len().checked_sub(1)?;
        match target.when {
            When::End => at(last),
            When::Step(k) => at(self.records.iter().position(|r| r.step == k)?),
            When::Cycles(n) => {
                let n = n as f64;
                let points: Vec<(f64, f64)> = (0..=last).map(|i| Some((self.records[i].total_cycles as f64, at(i)?))).collect::<Option<_>>()?;
                if n <= points[0].0 {
                    return Some(points[0].1);
                }
                crate::sweep::convergence::interpolate_log(&points, n)
            }
        }
    }
}
