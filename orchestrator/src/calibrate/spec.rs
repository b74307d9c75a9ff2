//! The calibration file: a base scenario, the unknown parameters (scenario keys and bounds), the
//! targets (observed outputs) and the method.
//!
//! ```toml
//! base = "default"                  # built-in scenario or path
//! method = "fast"                   # or "full", or "nested"
//! [[parameter]]
//! key = "settlement.layers.subsoil.static_strength"
//! bounds = [10e3, 400e3]            # Pa
//! scale = "log"                     # or "linear" (default)
//! [[target]]
//! output = "settlement_a_mm"        # a jump-step quantity of summary.json
//! value = 5.47
//! uncertainty = 0.1                 # same unit; or `weight` (relative residual), default weight 1
//! cycles = 6408441                  # after N cycles (default: after the last jump step)
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::jump_record::JumpRecord;
use crate::scenario::{base_text, toml_error, ScenarioError};
use crate::sweep::spec::{assign, flatten};

fn err(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError { field: field.into(), reason: reason.into() }
}

/// How every evaluation of the objective is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Li-Selig on the stresses of an already simulated study ([`super::replay`]); each fit is
    /// then verified by one full study, whose stresses the next fit uses.
    Fast,
    /// Every evaluation is a full study.
    Full,
    /// Parameters that change the dynamics (stiffnesses, the train, the mesh) in an outer fit,
    /// each outer evaluation a study of `passages` jump steps; the Li-Selig and jump-step
    /// parameters in an inner fast fit on its stresses ([`super::nested`]); then one full
    /// study verifies.
    Nested,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    #[default]
    Linear,
    Log,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCalibration {
    base: String,
    description: Option<String>,
    #[serde(default)]
    set: toml::Table,
    method: Option<Method>,
    study: Option<PathBuf>,
    iterations: Option<usize>,
    verify: Option<bool>,
    max_evaluations: Option<usize>,
    inner_evaluations: Option<usize>,
    passages: Option<usize>,
    initial_step: Option<f64>,
    #[serde(default, rename = "parameter")]
    parameters: Vec<RawParameter>,
    #[serde(default, rename = "target")]
    targets: Vec<RawTarget>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParameter {
    key: String,
    bounds: Vec<f64>,
    #[serde(default)]
    scale: Scale,
    start: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    output: String,
    value: f64,
    uncertainty: Option<f64>,
    weight: Option<f64>,
    cycles: Option<u64>,
    step: Option<usize>,
    x: Option<f64>,
    name: Option<String>,
}

/// One unknown: a dotted scenario key, its bounds and the scale the optimiser moves it on.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Parameter {
    pub key: String,
    pub lower: f64,
    pub upper: f64,
    pub scale: Scale,
    /// Where the search starts (default: the middle of the bounds on the scale).
    pub start: f64,
}

impl Parameter {
    /// The value at `u` in [0, 1] of the bounds on the parameter's scale.
    pub fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        match self.scale {
            Scale::Linear => self.lower + u * (self.upper - self.lower),
            Scale::Log => (self.lower.ln() + u * (self.upper.ln() - self.lower.ln())).exp(),
        }
    }

    /// The inverse of [`Parameter::value`].
    pub fn unit(&self, value: f64) -> f64 {
        match self.scale {
            Scale::Linear => (value - self.lower) / (self.upper - self.lower),
            Scale::Log => (value.ln() - self.lower.ln()) / (self.upper.ln() - self.lower.ln()),
        }
    }
}

/// When a target is observed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum When {
    /// After the study's last jump step.
    End,
    /// After N load cycles (each study's outputs interpolated in log-log between jump steps).
    Cycles(u64),
    /// After jump step k.
    Step(usize),
}

/// One observation to fit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Target {
    /// A label for tables (default: the output).
    pub name: String,
    /// A jump-step quantity of summary.json (`settlement_a_mm`, `layer_shares_a.subsoil`,
    /// `car_body_max_acc_g.0`, ...) or `settlement_mm` at `x`.
    pub output: String,
    pub x: Option<f64>,
    pub value: f64,
    /// Residual (T - value) / uncertainty if given, else weight (T - value) / |value|.
    pub uncertainty: Option<f64>,
    pub weight: f64,
    pub when: When,
}

impl Target {
    /// The weighted residual of an output value `t`.
    pub fn residual(&self, t: f64) -> f64 {
        match self.uncertainty {
            Some(s) => (t - self.value) / s,
            None => self.weight * (t - self.value) / self.value.abs().max(1e-30),
        }
    }
}

/// Jump-record outputs the fast path computes (the settlement's own; the rest needs the
/// dynamics of a passage).
pub const REPLAYED_OUTPUTS: [&str; 13] = [
    "cycles",
    "total_cycles",
    "max_increment_mm",
    "max_settlement_mm",
    "max_settlement_x_m",
    "settlement_a_mm",
    "settlement_b_mm",
    "layer_shares_a",
    "layer_shares_b",
    "bending_angle_permille",
    "bending_angle_x_m",
    "bending_angle_secant_permille",
    "settlement_mm",
];

/// A checked calibration file.
#[derive(Debug, Clone)]
pub struct Calibration {
    pub text: String,
    pub description: Option<String>,
    pub base: String,
    pub base_text: String,
    pub base_dir: PathBuf,
    pub set: Vec<(String, toml::Value)>,
    pub method: Method,
    /// A finished study of the base for the first fast fit (default: the base study is run).
    pub study: Option<PathBuf>,
    /// Fast path: fits, each verified by a full study, at most.
    pub iterations: usize,
    pub verify: bool,
    pub max_evaluations: usize,
    /// Nested: evaluations of each inner (fast) fit.
    pub inner_evaluations: usize,
    /// Nested: jump steps (simulated passages) of each outer evaluation's study.
    pub passages: usize,
    /// The first simplex' step along each parameter, a fraction of its bounds on its scale.
    pub initial_step: f64,
    pub parameters: Vec<Parameter>,
    pub targets: Vec<Target>,
}

impl Calibration {
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| err("(calibration file)", format!("cannot read {}: {e}", path.display())))?;
        Calibration::parse(&text, path.parent().map(Path::to_path_buf).unwrap_or_default())
    }

    /// Parse a calibration file; `dir` is its folder (relative paths start there). Checks what
    /// can be checked without the nodes: the keys' form, the bounds, the targets' outputs and
    /// whether the method can compute them; [`super::check`] then checks the scenarios.
    pub fn parse(text: &str, dir: PathBuf) -> Result<Self, ScenarioError> {
        let raw: RawCalibration = toml::from_str(text).map_err(|e| toml_error(text, &e, "(calibration file)"))?;
        let (base_text, base_dir) = base_text(&raw.base, &dir)?;
        let mut set = Vec::new();
        flatten("", &raw.set, &mut set);
        let method = raw.method.unwrap_or(Method::Fast);
        if raw.parameters.is_empty() {
            return Err(err("parameter", "a calibration needs at least one [[parameter]]"));
        }
        if raw.targets.is_empty() {
            return Err(err("target", "a calibration needs at least one [[target]]"));
        }
        let mut parameters: Vec<Parameter> = Vec::new();
        for (i, p) in raw.parameters.into_iter().enumerate() {
            let field = format!("parameter[{i}] (`{}`)", p.key);
            if p.key.split('.').any(str::is_empty) || !p.key.contains('.') {
                return Err(err(field, "key must be a dotted scenario key such as settlement.layers.subsoil.static_strength"));
            }
            if parameters.iter().any(|q| q.key == p.key) || set.iter().any(|(k, _)| *k == p.key) {
                return Err(err(field, "the key is set twice (another parameter or [set])"));
            }
            let [lower, upper] = p.bounds[..] else {
                return Err(err(field, "bounds must be [lower, upper]"));
            };
            if !(lower.is_finite() && upper.is_finite() && lower < upper) {
                return Err(err(field, format!("bounds [{lower}, {upper}] are empty: need finite lower < upper")));
            }
            if p.scale == Scale::Log && lower <= 0.0 {
                return Err(err(field, "a log scale needs bounds > 0"));
            }
            let mut q = Parameter { key: p.key, lower, upper, scale: p.scale, start: 0.0 };
            q.start = match p.start {
                Some(s) if (lower..=upper).contains(&s) => s,
                Some(s) => return Err(err(field, format!("start {s} lies outside the bounds"))),
                None => q.value(0.5),
            };
            if method == Method::Fast {
                fast_path_parameter(&q.key).map_err(|reason| err(format!("parameter[{i}] (`{}`)", q.key), reason))?;
            }
            if method == Method::Nested {
                if let (Err(reason), ["settlement", "layers", _, _]) = (fast_path_parameter(&q.key), q.key.split('.').collect::<Vec<_>>().as_slice()) {
                    return Err(err(format!("parameter[{i}] (`{}`)", q.key), reason));
                }
            }
            parameters.push(q);
        }
        if method == Method::Nested && parameters.iter().all(|p| fast_path_parameter(&p.key).is_ok()) {
            return Err(err("method", "nested fits parameters that change the dynamics in its outer loop, and these are all Li-Selig or jump-step parameters: use method = \"fast\""));
        }
        let mut targets = Vec::new();
        for (i, t) in raw.targets.into_iter().enumerate() {
            let field = format!("target[{i}] (`{}`)", t.output);
            output_exists(&t.output, t.x).map_err(|reason| err(&field, reason))?;
            if method != Method::Full {
                let head = t.output.split('.').next().unwrap_or("");
                if !REPLAYED_OUTPUTS.contains(&head) {
                    return Err(err(field, "needs the dynamics of every passage, which the fast path does not simulate again: use method = \"full\"".to_string()));
                }
            }
            if !t.value.is_finite() {
                return Err(err(field, "value must be finite"));
            }
            if let Some(s) = t.uncertainty {
                if !(s.is_finite() && s > 0.0) {
                    return Err(err(field, "uncertainty must be > 0"));
                }
            }
            let weight = t.weight.unwrap_or(1.0);
            if !(weight.is_finite() && weight > 0.0) {
                return Err(err(field, "weight must be > 0"));
            }
            if t.uncertainty.is_none() && t.value == 0.0 {
                return Err(err(field, "a target of value 0 needs an uncertainty (its residual cannot be relative)"));
            }
            let when = match (t.cycles, t.step) {
                (None, None) => When::End,
                (Some(n), None) if n >= 1 => When::Cycles(n),
                (None, Some(k)) if k >= 1 => When::Step(k),
                (Some(_), Some(_)) => return Err(err(field, "give cycles or step, not both")),
                _ => return Err(err(field, "cycles and step count from 1")),
            };
            targets.push(Target { name: t.name.unwrap_or_else(|| t.output.clone()), output: t.output, x: t.x, value: t.value, uncertainty: t.uncertainty, weight, when });
        }
        let iterations = raw.iterations.unwrap_or(1);
        if iterations == 0 {
            return Err(err("iterations", "must be at least 1"));
        }
        let max_evaluations = raw.max_evaluations.unwrap_or(match method {
            Method::Fast => 600,
            Method::Full => 40,
            Method::Nested => 20,
        });
        // Nested: the outer fit varies the dynamic parameters, the inner one the rest.
        let inner = parameters.iter().filter(|p| fast_path_parameter(&p.key).is_ok()).count();
        let outer = if method == Method::Nested { parameters.len() - inner } else { parameters.len() };
        if max_evaluations < outer + 2 {
            return Err(err("max_evaluations", format!("must be at least {} (the first simplex and one step)", outer + 2)));
        }
        let inner_evaluations = raw.inner_evaluations.unwrap_or(600);
        if method == Method::Nested && inner > 0 && inner_evaluations < inner + 2 {
            return Err(err("inner_evaluations", format!("must be at least {} (the first simplex and one step)", inner + 2)));
        }
        let passages = raw.passages.unwrap_or(1);
        if passages == 0 {
            return Err(err("passages", "must be at least 1"));
        }
        for (field, given) in [("inner_evaluations", raw.inner_evaluations.is_some()), ("passages", raw.passages.is_some())] {
            if given && method != Method::Nested {
                return Err(err(field, "only method = \"nested\" reads it"));
            }
        }
        if iterations > 1 && method != Method::Fast {
            return Err(err("iterations", "only the fast path refits on its verifying study"));
        }
        let initial_step = raw.initial_step.unwrap_or(0.15);
        if !(initial_step > 0.0 && initial_step <= 0.5) {
            return Err(err("initial_step", "must lie in (0, 0.5] (a fraction of the bounds)"));
        }
        let study = raw.study.map(|s| dir.join(s));
        if let Some(s) = &study {
            if !s.join("summary.json").is_file() {
                return Err(err("study", format!("{} holds no study (no summary.json)", s.display())));
            }
        }
        if method != Method::Fast && study.is_some() {
            return Err(err("study", "only the fast path reads a given study's stresses"));
        }
        Ok(Calibration {
            text: text.to_string(),
            description: raw.description,
            base: raw.base,
            base_text,
            base_dir,
            set,
            method,
            study,
            iterations,
            verify: raw.verify.unwrap_or(true),
            max_evaluations,
            inner_evaluations,
            passages,
            initial_step,
            parameters,
            targets,
        })
    }

    /// The scenario text with `[set]` and the parameters at `values` (the first ones, if fewer).
    pub fn scenario_text(&self, values: &[f64]) -> Result<String, ScenarioError> {
        let mut doc: toml::Table = toml::from_str(&self.base_text).map_err(|e| err("base", e.message().to_string()))?;
        for (key, value) in &self.set {
            assign(&mut doc, key, value.clone()).map_err(|reason| err(format!("set `{key}`"), reason))?;
        }
        for (p, &v) in self.parameters.iter().zip(values) {
            assign(&mut doc, &p.key, toml::Value::Float(v)).map_err(|reason| err(format!("parameter `{}`", p.key), reason))?;
        }
        Ok(toml::to_string(&doc).expect("a TOML table serialises"))
    }

    /// The base scenario with `[set]` only (the study whose stresses the first fast fit uses).
    pub fn base_scenario_text(&self) -> Result<String, ScenarioError> {
        self.scenario_text(&[])
    }
}

/// Whether the fast path can vary `key`: Li-Selig's a, b, m and sigma_s and the jump-step
/// settings change only the accumulation, not the passage's stresses (m also weighs a
/// passage's load cycles into its representative stress, which the replay does again from the
/// stored cycle amplitudes); everything else changes the dynamics.
pub fn fast_path_parameter(key: &str) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let ok = match parts.as_slice() {
        ["settlement", "layers", _, p] => ["a_percent", "b", "m", "static_strength"].contains(p),
        ["settlement", p] => ["threshold", "max_cycles_per_step", "total_cycles"].contains(p),
        _ => false,
    };
    if ok {
        Ok(())
    } else if let ["settlement", "layers", _, p] = parts.as_slice() {
        Err(format!("`{p}` is not a Li-Selig parameter (a_percent, b, m, static_strength)"))
    } else {
        Err("changes the passages' stresses, which the fast path replays as stored (it varies settlement.layers.<layer>.a_percent, b, m, static_strength, settlement.threshold, max_cycles_per_step, total_cycles): use method = \"full\"".into())
    }
}

/// Whether `output` names a jump-step quantity (a number, a map's entry, a list's element) or
/// `settlement_mm` with an `x`.
fn output_exists(output: &str, x: Option<f64>) -> Result<(), String> {
    let mut parts = output.splitn(2, '.');
    let head = parts.next().unwrap_or("");
    let rest = parts.next();
    if head == "settlement_mm" {
        return match (rest, x) {
            (None, Some(x)) if x.is_finite() => Ok(()),
            (None, _) => Err("settlement_mm (the centre line's settlement) needs x = <m>".into()),
            (Some(_), _) => Err("settlement_mm takes no sub-key; give x".into()),
        };
    }
    if x.is_some() {
        return Err("only settlement_mm takes x".into());
    }
    let record = serde_json::to_value(JumpRecord::default()).expect("serialises");
    let known: Vec<String> = record.as_object().expect("an object").keys().cloned().chain(std::iter::once("settlement_mm".to_string())).collect();
    match (record.get(head), rest) {
        (None, _) => Err(format!("no such output; the jump-step outputs are: {}", known.join(", "))),
        (Some(serde_json::Value::Number(_)), None) => Ok(()),
        (Some(serde_json::Value::Number(_)), Some(_)) => Err(format!("`{head}` is a number, it takes no sub-key")),
        (Some(serde_json::Value::Object(_)), None) => Err(format!("`{head}` is per layer: name one, e.g. {head}.subsoil")),
        (Some(serde_json::Value::Array(_)), None) => Err(format!("`{head}` is per car: give its index, e.g. {head}.0")),
        (Some(serde_json::Value::Array(_)), Some(i)) if i.parse::<usize>().is_err() => Err(format!("`{head}` is per car: `{i}` is not an index")),
        (Some(serde_json::Value::Object(_) | serde_json::Value::Array(_)), Some(_)) => Ok(()),
        (Some(_), _) => Err(format!("`{head}` is not a number")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Calibration, ScenarioError> {
        Calibration::parse(text, PathBuf::from("."))
    }

    const PARAMETER: &str = "[[parameter]]\nkey = \"settlement.layers.subsoil.static_strength\"\nbounds = [20e3, 200e3]\nscale = \"log\"\n";
    const TARGET: &str = "[[target]]\noutput = \"settlement_a_mm\"\nvalue = 2.0\n";
    const STIFFNESS: &str = "[[parameter]]\nkey = \"soil.materials.subsoil.youngs_modulus\"\nbounds = [5e6, 1e8]\nscale = \"log\"\n";

    #[test]
    fn parameters_map_onto_the_unit_interval_on_their_scale() {
        let c = parse(&format!("base = \"quick\"\n{PARAMETER}{TARGET}")).unwrap();
        let p = &c.parameters[0];
        assert!((p.start - (20e3f64 * 200e3).sqrt()).abs() < 1e-6, "log midpoint");
        assert!((p.value(p.unit(55e3)) - 55e3).abs() < 1e-6);
        assert!((p.value(2.0) - 200e3).abs() < 1e-6, "clamped to the upper bound");
        let text = c.scenario_text(&[50e3]).unwrap();
        let doc: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(doc["settlement"]["layers"]["subsoil"]["static_strength"].as_float(), Some(50e3));
    }

    /// Bad parameters and targets are refused before anything runs, naming them.
    #[test]
    fn bad_parameters_and_targets_are_refused_naming_them() {
        for (text, field, says) in [
            (format!("base = \"quick\"\n{TARGET}"), "parameter", "at least one"),
            (format!("base = \"quick\"\n{PARAMETER}"), "target", "at least one"),
            (format!("base = \"quick\"\n[[parameter]]\nkey = \"settlement.layers.subsoil.static_strength\"\nbounds = [2e5, 2e4]\n{TARGET}"), "parameter[0] (`settlement.layers.subsoil.static_strength`)", "empty"),
            (format!("base = \"quick\"\n[[parameter]]\nkey = \"settlement.layers.subsoil.b\"\nbounds = [-0.1, 0.3]\nscale = \"log\"\n{TARGET}"), "parameter[0] (`settlement.layers.subsoil.b`)", "log"),
            (format!("base = \"quick\"\n[[parameter]]\nkey = \"soil.materials.subsoil.e\"\nbounds = [1e7, 1e8]\n{TARGET}"), "parameter[0] (`soil.materials.subsoil.e`)", "method = \"full\""),
            (format!("base = \"quick\"\n{PARAMETER}[[target]]\noutput = \"settlement_c_mm\"\nvalue = 1.0\n"), "target[0] (`settlement_c_mm`)", "no such output"),
            (format!("base = \"quick\"\n{PARAMETER}[[target]]\noutput = \"tqi_left_mm\"\nvalue = 1.0\n"), "target[0] (`tqi_left_mm`)", "dynamics"),
            (format!("base = \"quick\"\n{PARAMETER}[[target]]\noutput = \"layer_shares_a\"\nvalue = 0.5\n"), "target[0] (`layer_shares_a`)", "per layer"),
            (format!("base = \"quick\"\n{PARAMETER}[[target]]\noutput = \"settlement_mm\"\nvalue = 0.5\n"), "target[0] (`settlement_mm`)", "needs x"),
            (format!("base = \"quick\"\n{PARAMETER}[[target]]\noutput = \"settlement_a_mm\"\nvalue = 0.5\nuncertainty = 0.0\n"), "target[0] (`settlement_a_mm`)", "uncertainty"),
            (format!("base = \"nowhere.toml\"\n{PARAMETER}{TARGET}"), "base", "neither"),
            (format!("base = \"quick\"\nmethod = \"nested\"\n{PARAMETER}{TARGET}"), "method", "use method = \"fast\""),
            (format!("base = \"quick\"\npassages = 2\n{PARAMETER}{TARGET}"), "passages", "nested"),
            (format!("base = \"quick\"\nmethod = \"nested\"\n{STIFFNESS}{PARAMETER}[[target]]\noutput = \"tqi_left_mm\"\nvalue = 1.0\n"), "target[0] (`tqi_left_mm`)", "dynamics"),
            (format!("base = \"quick\"\nmethod = \"nested\"\niterations = 2\n{STIFFNESS}{TARGET}"), "iterations", "fast path"),
            (format!("base = \"quick\"\nmethod = \"nested\"\ninner_evaluations = 2\n{STIFFNESS}{PARAMETER}{TARGET}"), "inner_evaluations", "at least 3"),
        ] {
            let e = parse(&text).unwrap_err();
            assert_eq!(e.field, field, "{text}: {e}");
            assert!(e.reason.contains(says), "{text}: {e}");
        }
        // Nested: the stiffness outside, the Li-Selig parameter inside.
        let c = parse(&format!("base = \"quick\"\nmethod = \"nested\"\npassages = 2\n{STIFFNESS}{PARAMETER}{TARGET}")).unwrap();
        assert_eq!((c.method, c.passages, c.max_evaluations, c.inner_evaluations), (Method::Nested, 2, 20, 600));
        // The fast path varies m (from the stored cycle amplitudes).
        assert!(parse(&format!("base = \"quick\"\n[[parameter]]\nkey = \"settlement.layers.subsoil.m\"\nbounds = [1, 2]\n{TARGET}")).is_ok());
        // The full method computes every output.
        let c = parse(&format!("base = \"quick\"\nmethod = \"full\"\n[[parameter]]\nkey = \"soil.materials.subsoil.e\"\nbounds = [1e7, 1e8]\n[[target]]\noutput = \"car_body_max_acc_g.0\"\nvalue = 0.01\n")).unwrap();
        assert_eq!(c.method, Method::Full);
    }

    #[test]
    fn residuals_are_relative_or_per_uncertainty() {
        let c = parse(&format!("base = \"quick\"\n{PARAMETER}{TARGET}[[target]]\noutput = \"layer_shares_a.subsoil\"\nvalue = 0.7\nuncertainty = 0.05\ncycles = 1000\n")).unwrap();
        assert!((c.targets[0].residual(2.2) - 0.1).abs() < 1e-12);
        assert!((c.targets[1].residual(0.6) + 2.0).abs() < 1e-12);
        assert_eq!(c.targets[1].when, When::Cycles(1000));
    }
}
