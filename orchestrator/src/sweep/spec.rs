//! The sweep file: a base scenario, values to set in every point, and axes of dotted scenario
//! keys with their values. Axes of the same `group` are zipped (their i-th values go together);
//! the groups form a full grid.
//!
//! ```toml
//! base = "quick"                       # a built-in scenario, or a path relative to this file
//! passage = false                      # a study base: one passage per point, no jump steps
//! outputs = ["settlement_a_mm"]        # what the table collects (default: see `collect`)
//! [set]                                # the same in every point
//! "study.max_jump_steps" = 3
//! [[axis]]
//! key = "settlement.layers.subsoil.static_strength"
//! values = [50e3, 100e3]
//! [[axis]]
//! key = "soil.geometry.element_x"
//! range = { from = 2.0, to = 0.5, steps = 3, scale = "log" }
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::scenario::{base_text, toml_error, ScenarioError};

fn err(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError { field: field.into(), reason: reason.into() }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    base: String,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    passage: bool,
    #[serde(default)]
    set: toml::Table,
    #[serde(default, rename = "axis")]
    axes: Vec<RawAxis>,
    #[serde(default)]
    outputs: Option<Vec<String>>,
    #[serde(default)]
    slurm: SlurmSettings,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    key: String,
    #[serde(default)]
    values: Option<Vec<toml::Value>>,
    #[serde(default)]
    range: Option<Range>,
    /// Axes of one group are zipped; default: the axis alone.
    #[serde(default)]
    group: Option<String>,
}

/// `range = { from, to, steps, scale = "linear" | "log", integer = false }`: `steps` values
/// from `from` to `to`, both included.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Range {
    from: f64,
    to: f64,
    steps: usize,
    #[serde(default)]
    scale: Scale,
    #[serde(default)]
    integer: bool,
}

#[derive(Debug, Default, Deserialize, PartialEq)]
#[serde(rename_all = "lowercase")]
enum Scale {
    #[default]
    Linear,
    Log,
}

/// `[slurm]`: what the job-array script asks for besides the memory estimate.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlurmSettings {
    /// Wall-time limit of one task, `HH:MM:SS` (default 24:00:00).
    pub time: Option<String>,
    /// Memory of one task, GB (default: the largest point's estimate, 25% more, whole GB); the
    /// points are checked against it instead of this machine's memory.
    pub memory_gb: Option<f64>,
    pub cpus_per_task: Option<u32>,
    pub partition: Option<String>,
    pub account: Option<String>,
    /// Tasks that run at once (`#SBATCH --array=...%N`).
    pub max_parallel: Option<usize>,
    /// More lines for the script's header, each a whole `#SBATCH ...` line.
    pub extra: Vec<String>,
}

/// One axis: a dotted scenario key and its values.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<toml::Value>,
    pub group: String,
}

/// A checked sweep file.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep file as given.
    pub text: String,
    pub description: Option<String>,
    /// The base scenario's text and the folder its relative paths start from.
    pub base: String,
    pub base_text: String,
    pub base_dir: PathBuf,
    pub passage: bool,
    pub set: Vec<(String, toml::Value)>,
    pub axes: Vec<Axis>,
    pub outputs: Option<Vec<String>>,
    pub slurm: SlurmSettings,
}

/// One point of the sweep: its index and each axis' value.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Point {
    pub index: usize,
    /// `(axis key, value)` in the order of the axes.
    pub values: Vec<(String, toml::Value)>,
}

impl Point {
    /// The point's folder name under `points/`: its index.
    pub fn folder(&self) -> String {
        format!("{:04}", self.index)
    }

    /// `key = value, ...` for messages.
    pub fn label(&self) -> String {
        self.values.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
    }
}

impl Sweep {
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| err("(sweep file)", format!("cannot read {}: {e}", path.display())))?;
        Sweep::parse(&text, path.parent().map(Path::to_path_buf).unwrap_or_default())
    }

    /// Parse a sweep file; `dir` is its folder (a base given as a path is relative to it).
    pub fn parse(text: &str, dir: PathBuf) -> Result<Self, ScenarioError> {
        let raw: RawSweep = toml::from_str(text).map_err(|e| toml_error(text, &e, "(sweep file)"))?;
        let (base_text, base_dir) = base_text(&raw.base, &dir)?;
        let mut set = Vec::new();
        flatten("", &raw.set, &mut set);
        if raw.axes.is_empty() {
            return Err(err("axis", "a sweep needs at least one [[axis]]"));
        }
        let mut axes = Vec::new();
        for (i, a) in raw.axes.into_iter().enumerate() {
            let field = format!("axis[{i}] (`{}`)", a.key);
            if a.key.split('.').any(str::is_empty) {
                return Err(err(field, "key must be a dotted scenario key such as soil.geometry.element_x"));
            }
            let values = match (a.values, a.range) {
                (Some(v), None) => v,
                (None, Some(r)) => range(&r).map_err(|reason| err(&field, reason))?,
                _ => return Err(err(field, "give either values = [...] or range = { from, to, steps }")),
            };
            if values.is_empty() {
                return Err(err(field, "has no values"));
            }
            if axes.iter().any(|b: &Axis| b.key == a.key) || set.iter().any(|(k, _)| *k == a.key) {
                return Err(err(field, "the key is set twice (another axis or [set])"));
            }
            axes.push(Axis { key: a.key, values, group: a.group.unwrap_or_else(|| format!("#{i}")) });
        }
        for g in group_names(&axes) {
            let lengths: Vec<(&str, usize)> = axes.iter().filter(|a| a.group == g).map(|a| (a.key.as_str(), a.values.len())).collect();
            if lengths.iter().any(|l| l.1 != lengths[0].1) {
                let (key, n) = lengths.iter().find(|l| l.1 != lengths[0].1).expect("one differs");
                return Err(err(format!("axis `{key}`"), format!("has {n} values, the other axes of group `{g}` {}: zipped axes need as many", lengths[0].1)));
            }
        }
        Ok(Sweep { text: text.to_string(), description: raw.description, base: raw.base, base_text, base_dir, passage: raw.passage, set, axes, outputs: raw.outputs, slurm: raw.slurm })
    }

    /// Every point: the grid over the groups (the first group varies slowest), zipped within
    /// each group.
    pub fn points(&self) -> Vec<Point> {
        let groups = group_names(&self.axes);
        let sizes: Vec<usize> = groups.iter().map(|g| self.axes.iter().find(|a| &a.group == g).expect("a group has axes").values.len()).collect();
        let total: usize = sizes.iter().product();
        (0..total)
            .map(|index| {
                let mut rest = index;
                let mut at = vec![0; groups.len()];
                for (g, &n) in sizes.iter().enumerate().rev() {
                    at[g] = rest % n;
                    rest /= n;
                }
                let values = self
                    .axes
                    .iter()
                    .map(|a| {
                        let g = groups.iter().position(|g| *g == a.group).expect("listed");
                        (a.key.clone(), a.values[at[g]].clone())
                    })
                    .collect();
                Point { index, values }
            })
            .collect()
    }

    /// The scenario of `point`: the base with `[set]` and the point's values, as TOML text.
    /// A node's `program` given as a relative path is made absolute, so that the point's
    /// scenario runs alone from its own folder.
    pub fn scenario_text(&self, point: &Point) -> Result<String, ScenarioError> {
        let mut doc: toml::Table = toml::from_str(&self.base_text).map_err(|e| err("base", e.message().to_string()))?;
        for (key, value) in self.set.iter().chain(&point.values) {
            assign(&mut doc, key, value.clone()).map_err(|reason| err(format!("axis `{key}`"), reason))?;
        }
        for role in ["vehicle", "track", "soil", "settlement"] {
            if let Some(toml::Value::String(p)) = doc.get_mut(role).and_then(|s| s.as_table_mut()).and_then(|s| s.get_mut("program")) {
                if p.contains('/') && Path::new(p.as_str()).is_relative() {
                    *p = self.base_dir.join(&*p).canonicalize().unwrap_or_else(|_| self.base_dir.join(&*p)).display().to_string();
                }
            }
        }
        Ok(toml::to_string(&doc).expect("a TOML table serialises"))
    }
}

fn group_names(axes: &[Axis]) -> Vec<String> {
    let mut groups: Vec<String> = Vec::new();
    for a in axes {
        if !groups.contains(&a.group) {
            groups.push(a.group.clone());
        }
    }
    groups
}

fn range(r: &Range) -> Result<Vec<toml::Value>, String> {
    if !(r.from.is_finite() && r.to.is_finite()) || r.steps == 0 || r.steps > 100_000 {
        return Err("range needs finite from and to and 1 to 100,000 steps".into());
    }
    if r.scale == Scale::Log && !(r.from > 0.0 && r.to > 0.0) {
        return Err("a log range needs from > 0 and to > 0".into());
    }
    let at = |i: usize| {
        let s = if r.steps == 1 { 0.0 } else { i as f64 / (r.steps - 1) as f64 };
        match r.scale {
            Scale::Linear => r.from + s * (r.to - r.from),
            Scale::Log => (r.from.ln() + s * (r.to.ln() - r.from.ln())).exp(),
        }
    };
    Ok((0..r.steps)
        .map(|i| if r.integer { toml::Value::Integer(at(i).round() as i64) } else { toml::Value::Float(at(i)) })
        .collect())
}

/// `[set]`'s entries as dotted keys: `"run.n_tm" = 2` and `[set.run] n_tm = 2` alike. A quoted
/// dotted key sets its value whole, a table among them too (`"vehicle.irregularity" = {...}`).
pub(crate) fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(inner) if !k.contains('.') => flatten(&key, inner, out),
            _ => out.push((key, v.clone())),
        }
    }
}

/// Set the dotted `key` in `doc`, creating the tables on the way.
pub fn assign(doc: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = doc;
    for (i, part) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = entry.as_table_mut().ok_or_else(|| format!("`{}` is a value, not a table", parts[..=i].join(".")))?;
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Result<Sweep, ScenarioError> {
        Sweep::parse(text, PathBuf::from("."))
    }

    #[test]
    fn grid_of_groups_zipped_within_a_group() {
        let s = sweep(
            "base = \"chains\"\n[[axis]]\nkey = \"run.n_tm\"\nvalues = [1, 2]\n\
             [[axis]]\nkey = \"soil.masses\"\nvalues = [[1.0], [2.0], [3.0]]\ngroup = \"m\"\n\
             [[axis]]\nkey = \"soil.ground_stiffness\"\nrange = { from = 1e6, to = 1e8, steps = 3, scale = \"log\" }\ngroup = \"m\"\n",
        )
        .unwrap();
        let p = s.points();
        assert_eq!(p.len(), 6);
        assert_eq!(p[4].values[0].1, toml::Value::Integer(2));
        assert_eq!(p[4].values[1].1, toml::Value::Array(vec![toml::Value::Float(2.0)]));
        assert!((p[4].values[2].1.as_float().unwrap() - 1e7).abs() < 1e-6);
        let text = s.scenario_text(&p[4]).unwrap();
        let doc: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(doc["run"]["n_tm"].as_integer(), Some(2));
        assert_eq!(doc["soil"]["masses"].as_array().unwrap().len(), 1);
    }

    #[test]
    fn bad_axes_are_refused_naming_them() {
        for (text, field) in [
            ("base = \"chains\"\n", "axis"),
            ("base = \"chains\"\n[[axis]]\nkey = \"run.n_tm\"\nvalues = []\n", "axis[0] (`run.n_tm`)"),
            ("base = \"chains\"\n[[axis]]\nkey = \"run.n_tm\"\n", "axis[0] (`run.n_tm`)"),
            ("base = \"nowhere.toml\"\n[[axis]]\nkey = \"run.n_tm\"\nvalues = [1]\n", "base"),
            ("base = \"chains\"\n[[axis]]\nkey = \"run.n_tm\"\nvalues = [1, 2]\ngroup = \"g\"\n[[axis]]\nkey = \"run.dt_r\"\nvalues = [1e-4]\ngroup = \"g\"\n", "axis `run.dt_r`"),
            ("base = \"chains\"\n[[axis]]\nkey = \"run..n_tm\"\nvalues = [1]\n", "axis[0] (`run..n_tm`)"),
        ] {
            let e = sweep(text).unwrap_err();
            assert_eq!(e.field, field, "{text}: {e}");
        }
    }

    #[test]
    fn set_takes_dotted_keys_and_tables() {
        let s = sweep("base = \"chains\"\n[set]\n\"run.duration\" = 0.1\n[set.study]\nmax_jump_steps = 3\n[[axis]]\nkey = \"run.n_tm\"\nvalues = [1]\n").unwrap();
        let keys: Vec<&str> = s.set.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["run.duration", "study.max_jump_steps"]);
    }
}
