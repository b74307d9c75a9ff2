//! The scenario file: parsed in two stages, raw (serde, TOML) then resolved (checked, units
//! and ratios validated). Every error names the field it concerns.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tttz_protocol::Role;

use crate::coupling::CouplingSettings;

/// The built-in default scenario (what `orchestrator run` runs without arguments).
pub const DEFAULT_SCENARIO: &str = include_str!("../scenarios/default.toml");
/// The coupling verification system (three linear chains, checked against a monolithic solve).
pub const CHAINS_SCENARIO: &str = include_str!("../scenarios/chains.toml");

/// Built-in scenarios by name: `orchestrator run NAME`, `orchestrator default-scenario NAME`.
pub const BUILT_IN: [(&str, &str, &str); 6] = [
    ("default", DEFAULT_SCENARIO, "the paper's study: jump steps of 3 CRH2 cars over the bridge-embankment transition zone (3D soil) until 6.4 million load cycles (about 25 min on 2 cores)"),
    ("quick", include_str!("../scenarios/quick.toml"), "a first look at the study: 1 car, coarse 3D soil, 100,000 load cycles (about 1 min)"),
    ("chains", CHAINS_SCENARIO, "coupling verification: three mass-spring-damper chains, checked against a monolithic solve"),
    ("track-winkler", include_str!("../scenarios/track-winkler.toml"), "3 CRH2 cars on CRTS III slab track on a Winkler soil, first 0.1 s"),
    ("track-continuum", include_str!("../scenarios/track-continuum.toml"), "3 CRH2 cars on CRTS III slab track on the 3D transition zone, first 0.01 s"),
    ("paper-resolution", include_str!("../scenarios/paper-resolution.toml"), "the default case at the paper's model size (about 730,000 DOFs), first soil steps"),
];

/// The text of a built-in scenario.
pub fn built_in(name: &str) -> Option<&'static str> {
    BUILT_IN.iter().find(|(n, _, _)| *n == name).map(|(_, text, _)| *text)
}

/// The base scenario a sweep or calibration file names: a file relative to `dir` if there is
/// one of that name, else a built-in scenario; its text and the folder its paths start from.
pub fn base_text(base: &str, dir: &Path) -> Result<(String, PathBuf), ScenarioError> {
    match built_in(base) {
        Some(t) if !dir.join(base).is_file() => Ok((t.to_string(), PathBuf::from("."))),
        _ => {
            let path = dir.join(base);
            let t = std::fs::read_to_string(&path).map_err(|e| ScenarioError { field: "base".into(), reason: format!("{base}: neither a built-in scenario nor a readable file: {e}") })?;
            Ok((t, path.parent().map(Path::to_path_buf).unwrap_or_default()))
        }
    }
}

/// A TOML file's parse error as the field it concerns (`file` where no field is found).
pub fn toml_error(text: &str, e: &toml::de::Error, file: &str) -> ScenarioError {
    let field = e.span().map(|s| tttz_node::section::field_at(text, s.start)).filter(|f| !f.is_empty()).unwrap_or_else(|| file.into());
    ScenarioError { field, reason: e.message().trim_end().to_string() }
}

/// A scenario field and why it is wrong.
#[derive(Debug, Clone, thiserror::Error)]
#[error("scenario field `{field}`: {reason}")]
pub struct ScenarioError {
    pub field: String,
    pub reason: String,
}

fn err(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError { field: field.into(), reason: reason.into() }
}

/// Which files a run writes besides `summary.json` (`run.records`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecordLevel {
    /// `summary.json` only.
    None,
    /// And `windows.csv`, one line per coupling window (iterations, residuals): a jump-step
    /// study's passages by default (the study's own results do not depend on it).
    Summary,
    /// And the heavy records as Parquet: `interface.parquet` (the committed interface state of
    /// every window) and `records/<role>.parquet` (every series each node recorded); a single
    /// run's default.
    Full,
}

/// How the orchestrator reaches its nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// Every node its own process, over iceoryx2 (the product).
    Ipc,
    /// Every node's solver inside the orchestrator's process (debugging, IPC-overhead benchmark).
    InProcess,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    run: RawRun,
    #[serde(default)]
    coupling: RawCoupling,
    #[serde(default)]
    interfaces: toml::Table,
    vehicle: Option<toml::Table>,
    track: Option<toml::Table>,
    soil: Option<toml::Table>,
    settlement: Option<toml::Table>,
    #[serde(default)]
    study: StudySettings,
}

/// `[study]`: what the jump-step study reports after each jump step (the settlement model's own
/// parameters are in `[settlement]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudySettings {
    /// The paper's observation points A (transition subgrade) and B (normal subgrade), x in m
    /// under the track centre.
    pub point_a: f64,
    pub point_b: f64,
    /// x range of the TQI (Eq. 20), m: the paper takes the transition zone's length.
    pub tqi_x: [f64; 2],
    /// Chord of the bending angle, m (one CRTS III slab, 5.6 m; see tttz-analysis).
    pub bending_chord: f64,
    /// Where the secant bending angle starts, x in m (the transition's start at the bridge's
    /// end; JumpRecord `bending_angle_secant_permille`).
    pub bending_secant_from: f64,
    /// Jump steps after which the study stops even if N_T is not reached.
    pub max_jump_steps: usize,
    /// A void under the track (the track at rest lifts off the settled soil) whose gap is
    /// smaller than this, m, closes under every axle (the slab track deflects about 0.1-0.2 mm
    /// under a wheel load); only larger voids run the next passage without support. The track
    /// and soil stay linear, so a void is either open or closed for a whole passage.
    pub void_closure_gap: f64,
    /// The severe-settlement localisation of the report (paper section 5.2.2): wavelet, bands,
    /// window, peak threshold (`[study.localisation]`, see tttz-analysis).
    pub localisation: tttz_analysis::localisation::LocalisationSettings,
    /// Sampling step of the settlement lines the localisation works on, m: the surface columns
    /// (one per element) interpolated linearly.
    pub localisation_dx: f64,
    /// After a jump step whose ΔN_k ran at the cap (`settlement.max_cycles_per_step`), this many
    /// jump steps reuse its passage's load cycles instead of simulating their own, then a passage
    /// is simulated again; never the study's last step, nor the step `max_jump_steps` ends on
    /// (a group stops one short of it, so a stopped study ends on a simulated passage that
    /// estimates the group before it). 0 (default): every jump step simulates its passage
    /// (with 3, the default study's S, N_p and bending angle stay within 0.4% of it, its TQI
    /// within 4.2%: README "The default study (measured)"). Each simulated passage after
    /// predicted ones estimates their error (`prediction_error_a_mm`, `_b_mm` in the jump
    /// records; [`crate::passage_prediction`]).
    pub predicted_capped_steps: usize,
    /// No more steps are predicted once the estimated error of S at A or B, of the largest
    /// settlement, of a bending angle or of a TQI exceeds this fraction of it (default 0.01,
    /// issue 19's 1%).
    pub prediction_tolerance: f64,
    /// Each passage's static start begins at the last passage's converged one, with the
    /// secant pairs its iterations learned ([`crate::coupling::warm_start`]): the same
    /// equilibrium to the coupling tolerance in fewer iterations. False: every passage starts
    /// cold, as before.
    pub reuse_static_start: bool,
}

impl Default for StudySettings {
    fn default() -> Self {
        StudySettings { point_a: 14.2, point_b: 31.7, tqi_x: [3.0, 23.0], bending_chord: tttz_analysis::bending_angle::DEFAULT_CHORD, bending_secant_from: 3.0, max_jump_steps: 200, void_closure_gap: 1e-4, localisation: Default::default(), localisation_dx: 0.1, predicted_capped_steps: 0, prediction_tolerance: 0.01, reuse_static_start: true }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    /// Simulated time, s.
    duration: f64,
    /// Vehicle-track time step dt_R, s.
    dt_r: f64,
    /// Multi-time-step ratio N_TM = dt_Z / dt_R (kept as a raw value to report non-integers).
    #[serde(default = "one")]
    n_tm: toml::Value,
    /// Output folder; relative paths are relative to the working directory.
    #[serde(default)]
    output: Option<PathBuf>,
    /// Seconds a node may take to answer one request before it counts as hung.
    #[serde(default = "default_node_timeout")]
    node_timeout: f64,
    /// Seconds a node may take from start to its hello.
    #[serde(default = "default_startup_timeout")]
    startup_timeout: f64,
    #[serde(default = "default_transport")]
    transport: Transport,
    /// Seconds the orchestrator and each node look for a message before blocking
    /// ([`DEFAULT_SPIN_WAIT`]).
    #[serde(default = "default_spin_wait")]
    spin_wait: f64,
    /// Start from the static equilibrium of the coupled system at t = 0.
    #[serde(default)]
    static_start: bool,
    /// What the run writes ([`RecordLevel`]); absent: `full` for a run, `summary` for each
    /// passage of a study.
    #[serde(default)]
    records: Option<RecordLevel>,
}

fn one() -> toml::Value {
    toml::Value::Integer(1)
}
fn default_node_timeout() -> f64 {
    60.0
}
fn default_startup_timeout() -> f64 {
    10.0
}
/// `run.spin_wait`'s default, s: both ends of a link look for the next message this long,
/// yielding the core, before they block (`tttz_protocol::link`). Measured on the quick study's
/// first two passages, the time stepping of the second: blocking at once 7.8 / 9.2 s, 0.2 ms
/// 4.3 / 4.5 s, 0.5 ms 3.5-4.1 s (1 ms on the orchestrator's side), 2-5 ms 3.9 / 4.3 s, with
/// identical results (README "Benchmarks": the back-to-back ratios). 0 blocks at once (before).
pub const DEFAULT_SPIN_WAIT: f64 = 5e-4;

fn default_spin_wait() -> f64 {
    DEFAULT_SPIN_WAIT
}

fn default_transport() -> Transport {
    Transport::Ipc
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCoupling {
    #[serde(default)]
    track_soil: CouplingSettings,
    #[serde(default = "CouplingSettings::contact_default")]
    contact: CouplingSettings,
}

impl Default for RawCoupling {
    fn default() -> Self {
        RawCoupling { track_soil: CouplingSettings::default(), contact: CouplingSettings::contact_default() }
    }
}

/// Which program serves a node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Program {
    /// The role's own binary, next to the orchestrator's executable.
    Sibling(&'static str),
    /// A program the scenario names: a path (relative to the scenario file) or a name on PATH.
    Named(String),
}

/// One node of the process graph.
#[derive(Debug, Clone)]
pub struct NodeSpec {
    pub role: Role,
    pub program: Program,
    pub model: String,
    /// The node's section (without `program`) as TOML text.
    pub section: String,
}

/// A checked scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub duration: f64,
    pub dt_r: f64,
    pub n_tm: u32,
    /// Number of coupling windows (soil steps) in the run.
    pub windows: usize,
    pub output: Option<PathBuf>,
    pub node_timeout: Duration,
    pub startup_timeout: Duration,
    pub transport: Transport,
    /// `run.spin_wait`.
    pub spin_wait: Duration,
    pub static_start: bool,
    /// `run.records` as given (None: the run's or study's default, [`Scenario::record_level`]).
    pub records: Option<RecordLevel>,
    pub track_soil: CouplingSettings,
    pub contact: CouplingSettings,
    /// The `[interfaces]` section as TOML text.
    pub interfaces: String,
    /// Nodes in role order (vehicle, track, soil, settlement); track is always there.
    pub nodes: Vec<NodeSpec>,
    /// Directory of the scenario file (relative program paths start here).
    pub base_dir: PathBuf,
    /// The scenario text as given, saved with the results.
    pub text: String,
    pub study: StudySettings,
    /// Where the probed track-soil Jacobian (`[coupling.track_soil] jacobian = "probed"`) is
    /// kept between runs on the same interface: a study's passages share one (it sets this);
    /// None: every run probes its own.
    pub jacobian_cache: Option<PathBuf>,
    /// Where the static start is read from and kept between a study's passages (`[study]
    /// reuse_static_start`, which sets it; None: every run starts cold).
    pub static_start_files: Option<crate::coupling::warm_start::StaticStartFiles>,
}

impl Scenario {
    pub fn dt_z(&self) -> f64 {
        self.dt_r * self.n_tm as f64
    }

    /// What a run of this scenario writes: `run.records`, else everything.
    pub fn record_level(&self) -> RecordLevel {
        self.records.unwrap_or(RecordLevel::Full)
    }

    /// Shorten (or lengthen) the run to `duration` seconds, rounded to whole soil steps.
    pub fn set_duration(&mut self, duration: f64) -> Result<(), String> {
        let windows = (duration / self.dt_z()).round();
        if !(windows >= 1.0) {
            return Err(format!("{duration} s is less than one soil step ({} s)", self.dt_z()));
        }
        self.windows = windows as usize;
        self.duration = self.windows as f64 * self.dt_z();
        Ok(())
    }

    /// A scenario with a settlement node is a jump-step study (many passages); without, one
    /// passage.
    pub fn is_study(&self) -> bool {
        self.node(Role::Settlement).is_some()
    }

    pub fn node_mut(&mut self, role: Role) -> Option<&mut NodeSpec> {
        self.nodes.iter_mut().find(|n| n.role == role)
    }

    pub fn node(&self, role: Role) -> Option<&NodeSpec> {
        self.nodes.iter().find(|n| n.role == role)
    }

    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| err("(file)", format!("cannot read {}: {e}", path.display())))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Scenario::parse(&text, base)
    }

    pub fn default_scenario() -> Self {
        Scenario::parse(DEFAULT_SCENARIO, PathBuf::from(".")).expect("the built-in scenario is valid")
    }

    pub fn parse(text: &str, base_dir: PathBuf) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let field = e.span().map(|s| tttz_node::section::field_at(text, s.start)).filter(|f| !f.is_empty()).unwrap_or_else(|| "(file)".into());
            err(field, e.message().to_string())
        })?;
        let run = &raw.run;
        positive("run.duration", run.duration)?;
        positive("run.dt_r", run.dt_r)?;
        // A node answers a request within milliseconds to minutes; below a second a loaded
        // machine would make a healthy node look hung.
        for (field, v) in [("run.node_timeout", run.node_timeout), ("run.startup_timeout", run.startup_timeout)] {
            if !(1.0..=1e7).contains(&v) {
                return Err(err(field, format!("must be 1 to 1e7 s, got {v}")));
            }
        }
        // Past a few milliseconds spinning only burns a core another node may need.
        if !(0.0..=0.1).contains(&run.spin_wait) {
            return Err(err("run.spin_wait", format!("must be 0 to 0.1 s, got {}", run.spin_wait)));
        }
        let n_tm = match &run.n_tm {
            toml::Value::Integer(n) if *n >= 1 && *n <= u32::MAX as i64 => *n as u32,
            other => {
                return Err(err(
                    "run.n_tm",
                    format!("must be a positive integer (dt_Z = n_tm * dt_R), got {other}"),
                ));
            }
        };
        let dt_z = run.dt_r * n_tm as f64;
        let windows_f = run.duration / dt_z;
        let windows = windows_f.round() as usize;
        if windows == 0 || (windows_f - windows as f64).abs() > 1e-6 {
            return Err(err(
                "run.duration",
                format!("must be a whole number of soil steps dt_Z = {dt_z:.9} s (is {windows_f:.6} of them)"),
            ));
        }
        if run.transport == Transport::InProcess && !cfg!(feature = "in-process") {
            return Err(err("run.transport", "this orchestrator was built without the `in-process` feature (its node solvers); use \"ipc\" or build it with `--features in-process`"));
        }
        let contact = contact_defaults(text, raw.coupling.contact);
        raw.coupling.track_soil.validate("coupling.track_soil").map_err(|(f, r)| err(f, r))?;
        if raw.coupling.track_soil.fallback != crate::coupling::Fallback::None {
            return Err(err("coupling.track_soil.fallback", "a fallback scheme is for the wheel-rail contact only (`[coupling.contact] fallback`)"));
        }
        contact.validate("coupling.contact").map_err(|(f, r)| err(f, r))?;
        if contact.jacobian != crate::coupling::Jacobian::None {
            return Err(err("coupling.contact.jacobian", "a probed Jacobian is for the track-soil interface only (`[coupling.track_soil] jacobian`)"));
        }

        let mut nodes = Vec::new();
        for (role, table) in [
            (Role::Vehicle, &raw.vehicle),
            (Role::Track, &raw.track),
            (Role::Soil, &raw.soil),
            (Role::Settlement, &raw.settlement),
        ] {
            let Some(table) = table else { continue };
            nodes.push(node_spec(role, table.clone())?);
        }
        if !nodes.iter().any(|n| n.role == Role::Track) {
            return Err(err("track", "the track node is required: it is the hub of the process graph"));
        }
        Ok(Scenario {
            duration: run.duration,
            dt_r: run.dt_r,
            n_tm,
            windows,
            output: run.output.clone(),
            node_timeout: Duration::from_secs_f64(run.node_timeout),
            startup_timeout: Duration::from_secs_f64(run.startup_timeout),
            transport: run.transport,
            spin_wait: Duration::from_secs_f64(run.spin_wait),
            static_start: run.static_start,
            records: run.records,
            track_soil: raw.coupling.track_soil,
            contact,
            interfaces: toml::to_string(&raw.interfaces).expect("a TOML table serialises"),
            nodes,
            base_dir,
            text: text.to_string(),
            study: {
                let st = raw.study;
                if !(st.tqi_x[1] > st.tqi_x[0]) {
                    return Err(err("study.tqi_x", "must be [x_min, x_max] with x_max > x_min"));
                }
                positive("study.bending_chord", st.bending_chord)?;
                if !st.bending_secant_from.is_finite() {
                    return Err(err("study.bending_secant_from", "must be a finite x, m"));
                }
                st.localisation.validate().map_err(|r| err("study.localisation", r))?;
                positive("study.localisation_dx", st.localisation_dx)?;
                if !(st.void_closure_gap >= 0.0) {
                    return Err(err("study.void_closure_gap", "must be a gap >= 0, m"));
                }
                if !(st.prediction_tolerance >= 0.0 && st.prediction_tolerance.is_finite()) {
                    return Err(err("study.prediction_tolerance", "must be a fraction >= 0 of the estimated quantities (S at A and B, the bending angles, the TQIs)"));
                }
                if st.max_jump_steps == 0 {
                    return Err(err("study.max_jump_steps", "must be at least 1"));
                }
                st
            },
            jacobian_cache: None,
            static_start_files: None,
        })
    }
}

/// `[coupling.contact]` with the contact's own defaults ([`CouplingSettings::contact_default`])
/// for the keys the scenario leaves out: serde fills a partly given section from
/// `CouplingSettings::default()`, the track-soil interface's.
fn contact_defaults(text: &str, given: CouplingSettings) -> CouplingSettings {
    let present: toml::Table = toml::from_str::<toml::Table>(text)
        .ok()
        .and_then(|t| t.get("coupling")?.get("contact")?.as_table().cloned())
        .unwrap_or_default();
    let (Ok(toml::Value::Table(mut merged)), Ok(toml::Value::Table(given_table))) = (toml::Value::try_from(CouplingSettings::contact_default()), toml::Value::try_from(given)) else {
        return given;
    };
    for key in present.keys() {
        if let Some(v) = given_table.get(key) {
            merged.insert(key.clone(), v.clone());
        }
    }
    toml::Value::Table(merged).try_into().unwrap_or(given)
}

fn positive(field: &str, v: f64) -> Result<(), ScenarioError> {
    if v > 0.0 && v.is_finite() { Ok(()) } else { Err(err(field, format!("must be a positive number, got {v}"))) }
}

fn node_spec(role: Role, mut table: toml::Table) -> Result<NodeSpec, ScenarioError> {
    let field = |name: &str| format!("{role}.{name}");
    let program = match table.remove("program") {
        None => Program::Sibling(role.default_program()),
        Some(toml::Value::String(s)) if !s.trim().is_empty() => Program::Named(s),
        Some(other) => return Err(err(field("program"), format!("must be a program name or path, got {other}"))),
    };
    let model = match table.get("model") {
        Some(toml::Value::String(s)) => s.clone(),
        Some(other) => return Err(err(field("model"), format!("must be a string, got {other}"))),
        None => return Err(err(field("model"), "missing: name the model this node runs")),
    };
    Ok(NodeSpec { role, program, model, section: toml::to_string(&table).expect("a TOML table serialises") })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::parse(text, PathBuf::from("."))
    }

    const MINIMAL: &str = "[run]\nduration = 0.01\ndt_r = 0.001\nn_tm = 2\n[track]\nmodel = \"chain\"\nmasses = [1.0]\n";

    #[test]
    fn built_in_scenarios_are_valid() {
        let s = Scenario::default_scenario();
        assert!(s.node(Role::Track).is_some());
        assert!(s.windows > 0);
        for (name, text, _) in BUILT_IN {
            Scenario::parse(text, PathBuf::from(".")).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn a_partial_contact_section_keeps_the_contact_defaults() {
        let s = parse(&format!("{MINIMAL}[coupling.contact]\nscheme = \"block-broyden\"\nmax_iterations = 300\n")).unwrap();
        let d = CouplingSettings::contact_default();
        assert_eq!(s.contact.max_iterations, 300);
        assert_eq!((s.contact.absolute_tolerance, s.contact.fallback, s.contact.aitken_per_port), (d.absolute_tolerance, d.fallback, d.aitken_per_port));
        let s = parse(&format!("{MINIMAL}[coupling.contact]\nfallback = \"none\"\nabsolute_tolerance = 1e-3\n")).unwrap();
        assert_eq!((s.contact.fallback, s.contact.absolute_tolerance, s.contact.scheme), (crate::coupling::Fallback::None, 1e-3, d.scheme));
        assert_eq!(parse(MINIMAL).unwrap().contact, d);
        let e = parse(&format!("{MINIMAL}[coupling.track_soil]\nfallback = \"aitken\"\n")).unwrap_err();
        assert_eq!(e.field, "coupling.track_soil.fallback", "{e}");
        let s = parse(&format!("{MINIMAL}[coupling.track_soil]\njacobian = \"probed\"\n")).unwrap();
        assert_eq!(s.track_soil.jacobian, crate::coupling::Jacobian::Probed);
        let e = parse(&format!("{MINIMAL}[coupling.contact]\njacobian = \"probed\"\n")).unwrap_err();
        assert_eq!(e.field, "coupling.contact.jacobian", "{e}");
        let e = parse(&format!("{MINIMAL}[coupling.track_soil]\njacobian = \"probed\"\njacobian_void_radius = -1.0\n")).unwrap_err();
        assert_eq!(e.field, "coupling.track_soil.jacobian_void_radius", "{e}");
        let e = parse(&format!("{MINIMAL}[coupling.track_soil]\njacobian = \"probed\"\njacobian_drop_tolerance = 0.5\n")).unwrap_err();
        assert_eq!(e.field, "coupling.track_soil.jacobian_drop_tolerance", "{e}");
    }

    #[test]
    fn records_default_to_full_for_a_run_and_take_the_three_levels() {
        assert_eq!(parse(MINIMAL).unwrap().record_level(), RecordLevel::Full);
        for (v, level) in [("none", RecordLevel::None), ("summary", RecordLevel::Summary), ("full", RecordLevel::Full)] {
            let s = parse(&MINIMAL.replace("n_tm = 2", &format!("n_tm = 2\nrecords = \"{v}\""))).unwrap();
            assert_eq!(s.record_level(), level);
        }
        let e = parse(&MINIMAL.replace("n_tm = 2", "n_tm = 2\nrecords = \"all\"")).unwrap_err();
        assert_eq!(e.field, "run.records", "{e}");
    }

    #[test]
    fn n_tm_must_be_a_positive_integer() {
        for bad in ["2.5", "0", "-1", "\"two\""] {
            let text = MINIMAL.replace("n_tm = 2", &format!("n_tm = {bad}"));
            let e = parse(&text).unwrap_err();
            assert_eq!(e.field, "run.n_tm", "{bad}: {e}");
        }
        assert_eq!(parse(MINIMAL).unwrap().n_tm, 2);
    }

    #[test]
    fn duration_must_be_whole_soil_steps() {
        let e = parse(&MINIMAL.replace("duration = 0.01", "duration = 0.0105")).unwrap_err();
        assert_eq!(e.field, "run.duration");
    }

    #[test]
    fn errors_name_the_field() {
        let e = parse(&MINIMAL.replace("dt_r = 0.001", "dt_r = 0.001\nspeed = 3")).unwrap_err();
        assert!(e.reason.contains("speed"), "{e}");
        let e = parse(&format!("{MINIMAL}[coupling.track_soil]\nscheme = \"newton\"\n")).unwrap_err();
        assert_eq!(e.field, "coupling.track_soil.scheme", "{e}");
        let e = parse(&format!("{MINIMAL}[coupling.contact]\nmax_iterations = 0\n")).unwrap_err();
        assert_eq!(e.field, "coupling.contact.max_iterations");
        let e = parse(&MINIMAL.replace("model = \"chain\"\n", "")).unwrap_err();
        assert_eq!(e.field, "track.model");
        let e = parse("[run]\nduration = 1.0\ndt_r = 0.1\n").unwrap_err();
        assert_eq!(e.field, "track");
    }

    #[test]
    fn program_is_taken_out_of_the_node_section() {
        let s = parse(&MINIMAL.replace("[track]\n", "[track]\nprogram = \"my-track\"\n")).unwrap();
        let t = s.node(Role::Track).unwrap();
        assert_eq!(t.program, Program::Named("my-track".into()));
        assert!(!t.section.contains("program"));
    }
}
