//! The output folder of a run. Rows are written and flushed as the run goes, so whatever was
//! computed before a fault stays on disk; `summary.json` is written atomically at the end, also
//! when the run failed. Every file and column is documented in README.md.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;
use tttz_protocol::{PortSpec, Records, Role};

use crate::coupling::IterationStats;
use crate::error::RunError;
use crate::multirate::{Observer, WindowReport};
use crate::scenario::RecordLevel;

pub struct ResultsWriter {
    dir: PathBuf,
    level: RecordLevel,
    windows: Option<csv::Writer<File>>,
    interface: Option<tttz_table::TableWriter>,
    interface_row: Vec<f64>,
    progress: Option<indicatif::ProgressBar>,
    pub completed_windows: usize,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |e| RunError::io(path, e)
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> RunError + '_ {
    move |source| RunError::Csv { path: path.to_path_buf(), source }
}

/// Write `bytes` to `path` through a temporary file next to it and a rename (atomic on one file
/// system): a reader, or a run killed halfway, sees the old file or the new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let mut f = File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

impl ResultsWriter {
    /// Create the folder and save the scenario text in it; `level` says which files follow.
    pub fn create(dir: &Path, scenario_text: &str, level: RecordLevel) -> Result<Self, RunError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let path = dir.join("scenario.toml");
        std::fs::write(&path, scenario_text).map_err(io(&path))?;
        Ok(ResultsWriter { dir: dir.to_path_buf(), level, windows: None, interface: None, interface_row: Vec::new(), progress: None, completed_windows: 0 })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Open the per-window files once the interface layouts are known.
    pub fn open_streams(&mut self, soil_ports: &[PortSpec], contact_ports: &[PortSpec], windows: usize, show_progress: bool, multi: Option<&indicatif::MultiProgress>) -> Result<(), RunError> {
        if self.level >= RecordLevel::Summary {
            self.open_windows()?;
        }
        if self.level >= RecordLevel::Full {
            let mut header = vec!["t_s".to_string()];
            for p in soil_ports.iter().chain(contact_ports) {
                header.extend((0..p.len).map(|i| format!("{}[{i}]", p.name)));
            }
            self.interface_row = vec![0.0; header.len()];
            self.interface = Some(tttz_table::TableWriter::create(&self.dir.join("interface.parquet"), &header)?);
        }
        if show_progress {
            let bar = indicatif::ProgressBar::new(windows as u64);
            let bar = match multi {
                Some(m) => m.add(bar),
                None => bar,
            };
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} windows  {msg}  [{elapsed_precise} < {eta}]")
                    .expect("valid template"),
            );
            self.progress = Some(bar);
        }
        Ok(())
    }

    fn open_windows(&mut self) -> Result<(), RunError> {
        let path = self.dir.join("windows.csv");
        let mut w = csv::Writer::from_path(&path).map_err(csv_err(&path))?;
        w.write_record([
            "window",
            "t_s",
            "track_soil_iterations",
            "track_soil_residual",
            "track_soil_relative_residual",
            "converged",
            "contact_iterations_mean",
            "contact_iterations_max",
        ])
        .map_err(csv_err(&path))?;
        self.windows = Some(w);
        Ok(())
    }

    /// `records/<role>.parquet`: time and every series a node recorded (`run.records = "full"`).
    pub fn write_records(&self, role: Role, records: &Records) -> Result<(), RunError> {
        if self.level < RecordLevel::Full {
            return Ok(());
        }
        let dir = self.dir.join("records");
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let mut names = vec!["t_s".to_string()];
        names.extend(records.series.iter().map(|s| format!("{}_{}", s.name, s.unit)));
        let mut columns: Vec<&[f64]> = vec![&records.time];
        columns.extend(records.series.iter().map(|s| s.values.as_slice()));
        tttz_table::write_columns(&dir.join(format!("{role}.parquet")), &names, &columns).map_err(RunError::from)
    }

    /// Close the streamed tables (`interface.parquet`'s footer): at the end of every run, also
    /// a failed one.
    pub fn finish_streams(&mut self) -> Result<(), RunError> {
        match self.interface.take() {
            Some(t) => t.finish().map_err(RunError::from),
            None => Ok(()),
        }
    }

    /// `summary.json`, atomically.
    pub fn write_summary(&self, summary: &Summary) -> Result<(), RunError> {
        let text = serde_json::to_string_pretty(summary).expect("summary serialises");
        write_atomic(&self.dir.join("summary.json"), text.as_bytes())
    }

    pub fn finish_progress(&self) {
        if let Some(bar) = &self.progress {
            bar.finish_and_clear();
        }
    }
}

impl Observer for ResultsWriter {
    fn window(&mut self, r: &WindowReport) -> Result<(), RunError> {
        let dir = self.dir.clone();
        if let Some(w) = self.windows.as_mut() {
            let path = dir.join("windows.csv");
            let mean = if r.contact_solves > 0 { r.contact_iterations as f64 / r.contact_solves as f64 } else { 0.0 };
            w.write_record(&[
                r.window.to_string(),
                format!("{:.9e}", r.t),
                r.iterations.to_string(),
                format!("{:.6e}", r.residual.norm),
                format!("{:.6e}", r.residual.relative()),
                r.converged.to_string(),
                format!("{mean:.4}"),
                r.contact_max.to_string(),
            ])
            .map_err(csv_err(&path))?;
            w.flush().map_err(io(&path))?;
        }
        if let Some(w) = self.interface.as_mut() {
            let row = &mut self.interface_row;
            row[0] = r.t;
            for (o, v) in row[1..].iter_mut().zip(r.soil_interface.iter().chain(r.contact_force)) {
                *o = *v;
            }
            w.push_row(row)?;
        }
        self.completed_windows = r.window;
        if let Some(bar) = &self.progress {
            bar.set_position(r.window as u64);
            bar.set_message(format!("t = {:.4} s, {} iterations", r.t, r.iterations));
        }
        Ok(())
    }
}

/// Iteration counts of one interface, as written to `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct IterationSummary {
    pub scheme: String,
    pub instants: usize,
    pub mean_iterations: f64,
    pub max_iterations: usize,
    pub unconverged_instants: usize,
    /// Instants that started again with the fallback scheme (`fallback`).
    pub fallback_instants: usize,
    /// Track-soil with `jacobian = "probed"`: the model's iterated entries (0: none) and the
    /// wall time of its probes, or of reading it from the study's cache, s; the entries
    /// probed in this run (all, those near the voids that changed since the kept model, or 0).
    pub jacobian_entries: usize,
    pub jacobian_seconds: f64,
    pub jacobian_probed_entries: usize,
    /// The fraction of the preconditioner `(I - J0)⁻¹ - I` a pass applies
    /// (`jacobian_drop_tolerance`).
    pub jacobian_kept_fraction: f64,
    /// Track-soil: the static start's iterations, and whether it began at the last passage's
    /// (`[study] reuse_static_start`).
    pub static_start_iterations: usize,
    pub static_start_warm: bool,
}

impl IterationSummary {
    pub fn new(scheme: &str, s: &IterationStats) -> Self {
        IterationSummary {
            scheme: scheme.to_string(),
            instants: s.instants,
            mean_iterations: s.mean(),
            max_iterations: s.max_iterations,
            unconverged_instants: s.unconverged,
            fallback_instants: s.fallbacks,
            jacobian_entries: 0,
            jacobian_seconds: 0.0,
            jacobian_probed_entries: 0,
            jacobian_kept_fraction: 0.0,
            static_start_iterations: 0,
            static_start_warm: false,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct NodeSummary {
    pub role: Role,
    pub program: String,
    pub model: String,
    pub dofs: usize,
    /// Wall time spent in this node's calls, s (round trips included).
    pub seconds: f64,
    /// The node's memory: its `Check` estimate, and its process's peak resident memory as it
    /// measured it at the end (0: not measured, as in-process), bytes.
    pub estimated_memory_bytes: u64,
    pub peak_memory_bytes: u64,
}

/// The comparison of a chain co-simulation with the monolithic solve.
#[derive(Debug, Clone, Serialize)]
pub struct Verification {
    /// max |u_cosim - u_mono| / max |u_mono| over all masses and recorded times, per chain.
    pub max_relative_error: Vec<(Role, f64)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// "completed" or "failed".
    pub status: String,
    pub error: Option<String>,
    pub run_id: String,
    pub transport: String,
    pub dt_r_s: f64,
    pub n_tm: u32,
    pub dt_z_s: f64,
    pub windows_planned: usize,
    pub windows_completed: usize,
    pub track_soil: Option<IterationSummary>,
    pub contact: Option<IterationSummary>,
    pub wall_seconds: f64,
    /// Of `wall_seconds`: starting, checking and setting up the nodes (factorisations,
    /// condensation; the soil's from the study's cache after its first passage), the static
    /// start, the time-stepping windows after it, a study's settlement and rest on the settled
    /// soil after the passage, and collecting and writing the records.
    pub setup_seconds: f64,
    pub static_start_seconds: f64,
    pub windows_seconds: f64,
    pub settle_and_rest_seconds: f64,
    pub records_seconds: f64,
    pub nodes: Vec<NodeSummary>,
    pub verification: Option<Verification>,
}
