//! The paper's Fig. 26: dynamic deviator stress and plastic strain along the depth under the
//! track centre at chosen x (the paper's lines at x = 5.5, 13, 18 and 28 m), after the first
//! and the last jump step, from the settlement node's per-element files and the soil node's mesh.

use std::path::{Path, PathBuf};

use tttz_protocol::Cells;
use tttz_report::{LinePlot, Series};

use crate::error::RunError;
use crate::soil_mesh::{centre_depth, column_under};

/// The paper's four depth lines (Fig. 26), m.
pub const PAPER_X: [f64; 4] = [5.5, 13.0, 18.0, 28.0];

/// One element of a depth line.
pub struct DepthRow {
    pub step: usize,
    pub x: f64,
    pub element: usize,
    /// Depth of the element's centre below the embankment top, m.
    pub depth: f64,
    pub layer: String,
    pub deviator_stress: f64,
    pub peak_deviator_stress: f64,
    pub plastic_strain: f64,
}

/// The depth lines at `xs` of the steps `steps`, from `settlement/step-KKK-elements.csv`
/// (element, plastic strain, deviator stress, peak deviator stress).
pub fn rows(cells: &Cells, elements: &dyn Fn(usize) -> Result<Vec<Vec<f64>>, RunError>, steps: &[usize], xs: &[f64]) -> Result<Vec<DepthRow>, RunError> {
    let top = cells.nodes.iter().map(|p| p[2]).fold(f64::MAX, f64::min);
    let mut out = Vec::new();
    for &k in steps {
        let el = elements(k)?;
        for &x in xs {
            for e in column_under(cells, x) {
                let Some(r) = el.get(e) else { continue };
                let depth = centre_depth(cells, e) - top;
                out.push(DepthRow { step: k, x, element: e, depth, layer: cells.layers[cells.layer[e] as usize].clone(), deviator_stress: r[2], peak_deviator_stress: r.get(3).copied().unwrap_or(f64::NAN), plastic_strain: r[1] });
            }
        }
    }
    Ok(out)
}

/// Write `depth_profiles.csv` and the two plots into `out`; returns the files and the images
/// with their captions.
pub fn write(out: &Path, rows: &[DepthRow], xs: &[f64]) -> Result<(Vec<PathBuf>, Vec<(String, String)>), RunError> {
    let csv_path = out.join("depth_profiles.csv");
    let mut text = String::from("step,x_m,element,depth_m,layer,deviator_stress_pa,peak_deviator_stress_pa,plastic_strain\n");
    for r in rows {
        text.push_str(&format!("{},{},{},{:.4},{},{:.6e},{:.6e},{:.6e}\n", r.step, r.x, r.element, r.depth, r.layer, r.deviator_stress, r.peak_deviator_stress, r.plastic_strain));
    }
    std::fs::write(&csv_path, text).map_err(|e| RunError::io(&csv_path, e))?;
    let mut files = vec![csv_path];
    let mut images = Vec::new();
    let mut steps: Vec<usize> = rows.iter().map(|r| r.step).collect();
    steps.dedup();
    for (name, what, unit, get) in [
        ("depth_deviator_stress.png", "peak dynamic deviator stress", "kPa", (|r: &DepthRow| r.peak_deviator_stress / 1e3) as fn(&DepthRow) -> f64),
        ("depth_plastic_strain.png", "plastic strain", "%", |r: &DepthRow| r.plastic_strain * 100.0),
    ] {
        let mut series = Vec::new();
        for &k in &steps {
            for &x in xs {
                let line: Vec<&DepthRow> = rows.iter().filter(|r| r.step == k && r.x == x).collect();
                if line.is_empty() {
                    continue;
                }
                series.push(Series::new(format!("x = {x} m, step {k}"), line.iter().map(|r| get(r)).collect(), line.iter().map(|r| -r.depth).collect()));
            }
        }
        let path = out.join(name);
        let plot = LinePlot { title: format!("{what} under the track centre"), x_label: format!("{what} ({unit})"), y_label: "elevation below the embankment top (m)".into(), series, log_x: false, markers: true, y_limit: None };
        tttz_report::write_line_plot(&path, &plot)?;
        files.push(path);
        images.push((name.to_string(), format!("The {what} along the depth under the track centre at x = {} m after the first and the last jump step (paper Fig. 26)", xs.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", "))));
    }
    Ok((files, images))
}
