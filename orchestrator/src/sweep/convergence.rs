//! Mesh convergence of a sweep over the soil mesh (the built-in `mesh` sweep): for every point
//! that finished, the settlement at A and B and the bending angle after jump step 1 and after
//! the last jump step all points reached, the passages' peak deviator stress in each layer under
//! A and B, and the strongest localisation peak of each band; for each quantity the observed
//! order of convergence and the extrapolated value from the three finest meshes.
//! `sweep-collect` writes `convergence.csv` and `convergence.md` when the sweep has an axis
//! `soil.geometry.element_x` (one table per combination of the other groups' values).
//!
//! The meshes are ranked by their representative size `h = (V / N_elements)^(1/3)` and the
//! order and extrapolation follow Celik et al. (2008), "Procedure for estimation and reporting
//! of uncertainty due to discretization in CFD applications", J. Fluids Eng. 130(7), 078001:
//! the fixed-point iteration for the order p with unequal refinement ratios, the Richardson
//! extrapolation and the fine-grid convergence index GCI = 1.25 e_a / (r^p - 1).
//!
//! A jump step's cycles follow from the settlement threshold, so the meshes' N_p differ after
//! the same jump step (they agree only after the first: one passage); the later comparison is
//! at the smallest N_p any mesh reached at that step, each mesh's S(N) interpolated between its
//! jump steps in log-log (Li-Selig at constant stress is a power law in N).

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::Value;

use super::{outcome, point_dir, read_state, Point};
use crate::error::RunError;
use crate::report::read_csv;
use crate::scenario::Scenario;

/// The axis that marks a mesh sweep.
pub const MESH_AXIS: &str = "soil.geometry.element_x";

/// Observed order, extrapolated value and fine-grid convergence index of three solutions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Richardson {
    pub order: f64,
    pub extrapolated: f64,
    /// GCI of the finest solution, a fraction of it.
    pub gci_fine: f64,
    /// The differences change sign between the refinements.
    pub oscillating: bool,
}

/// Celik et al. (2008), Eqs. 3-6: `h` and `phi` finest first. None when two solutions agree
/// exactly (no order to observe) or the iteration finds no positive order.
pub fn richardson(h: [f64; 3], phi: [f64; 3]) -> Option<Richardson> {
    let (r21, r32) = (h[1] / h[0], h[2] / h[1]);
    let (e21, e32) = (phi[1] - phi[0], phi[2] - phi[1]);
    if e21 == 0.0 || e32 == 0.0 || !(r21 > 1.0 && r32 > 1.0) {
        return None;
    }
    let s = (e32 / e21).signum();
    let mut p = (e32 / e21).abs().ln() / r21.ln();
    for _ in 0..200 {
        let q = ((r21.powf(p) - s) / (r32.powf(p) - s)).ln();
        let next = ((e32 / e21).abs().ln() + q).abs() / r21.ln();
        if !next.is_finite() {
            return None;
        }
        let done = (next - p).abs() < 1e-12 * p.abs().max(1.0);
        p = next;
        if done {
            break;
        }
    }
    if !(p > 0.0) {
        return None;
    }
    let rp = r21.powf(p);
    let extrapolated = (rp * phi[0] - phi[1]) / (rp - 1.0);
    let gci_fine = 1.25 * (e21 / phi[0]).abs() / (rp - 1.0);
    Some(Richardson { order: p, extrapolated, gci_fine, oscillating: s < 0.0 })
}

/// `y(x)` on the polyline through `points` (ascending x) in log-log where every value is
/// positive, else linearly in log x; None outside.
pub(crate) fn interpolate_log(points: &[(f64, f64)], x: f64) -> Option<f64> {
    let i = points.windows(2).position(|w| w[0].0 <= x && x <= w[1].0)?;
    let ((x0, y0), (x1, y1)) = (points[i], points[i + 1]);
    if x1 == x0 {
        return Some(y1);
    }
    let t = (x.ln() - x0.ln()) / (x1.ln() - x0.ln());
    Some(if y0 > 0.0 && y1 > 0.0 { (y0.ln() + t * (y1.ln() - y0.ln())).exp() } else { y0 + t * (y1 - y0) })
}

/// One finished mesh of the sweep.
struct MeshResult {
    point: usize,
    element_x: f64,
    h: f64,
    dofs: usize,
    wall_seconds: f64,
    /// (N_p, S_A mm, S_B mm, bending angle per mille) after each jump step.
    steps: Vec<(f64, f64, f64, f64)>,
    /// Per jump step: the largest peak deviator stress of the passage in each layer under A
    /// and under B, kPa.
    stresses: Vec<BTreeMap<String, f64>>,
    /// Per jump step: per band, the position of its strongest peak, m.
    peaks: Vec<Vec<(String, f64)>>,
}

fn mesh_result(dir: &Path, point: &Point) -> Result<Option<MeshResult>, RunError> {
    let pdir = point_dir(dir, point);
    let Some(done) = outcome(dir, point) else { return Ok(None) };
    if !["completed", "stopped"].contains(&done.status.as_str()) {
        return Ok(None);
    }
    let summary_path = pdir.join("summary.json");
    let text = std::fs::read_to_string(&summary_path).map_err(|e| RunError::io(&summary_path, e))?;
    let summary: Value = serde_json::from_str(&text).map_err(|e| RunError::malformed(&summary_path, e.to_string()))?;
    let scenario = Scenario::from_file(&pdir.join("scenario.toml"))?;
    // The point's mesh as its soil node describes it (its `Check`).
    let mesh = match crate::soil_mesh::cells_of(&scenario) {
        Ok(cells) if crate::soil_mesh::has_mesh(&cells) => cells,
        Ok(_) => return Ok(None),
        Err(e) => {
            tracing::warn!(point = point.index, error = %e, "no soil mesh from the point's soil node: left out of the convergence table");
            return Ok(None);
        }
    };
    let h = crate::soil_mesh::representative_size(&mesh);
    let jump = summary["jump_steps"].as_array().cloned().unwrap_or_default();
    let num = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let steps = jump.iter().map(|j| (num(j, "total_cycles"), num(j, "settlement_a_mm"), num(j, "settlement_b_mm"), num(j, "bending_angle_permille"))).collect();
    let (under_a, under_b) = (crate::soil_mesh::column_under(&mesh, scenario.study.point_a), crate::soil_mesh::column_under(&mesh, scenario.study.point_b));
    let mut stresses = Vec::new();
    for k in 1..=jump.len() {
        let (_, rows) = read_csv(&pdir.join("settlement").join(format!("step-{k:03}-elements.csv")))?;
        let mut by_layer = BTreeMap::new();
        for (at, column) in [("A", &under_a), ("B", &under_b)] {
            for &e in column.iter() {
                let Some(peak) = rows.get(e).and_then(|r| r.get(3)) else { continue };
                let v = by_layer.entry(format!("{} under {at}", mesh.layers[mesh.layer[e] as usize])).or_insert(0.0_f64);
                *v = v.max(peak / 1e3);
            }
        }
        stresses.push(by_layer);
    }
    let peaks = summary["localisation"]
        .as_array()
        .map(|steps| {
            steps
                .iter()
                .map(|s| {
                    s["bands"]
                        .as_array()
                        .into_iter()
                        .flatten()
                        .map(|b| {
                            let band = b["band_m"].as_array().map(|v| v.iter().filter_map(Value::as_f64).map(|x| x.to_string()).collect::<Vec<_>>().join("-")).unwrap_or_default();
                            let strongest = b["peaks"].as_array().into_iter().flatten().filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?))).max_by(|a, b| a.1.total_cmp(&b.1));
                            (band, strongest.map_or(f64::NAN, |p| p.0))
                        })
                        .collect()
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(Some(MeshResult { point: point.index, element_x: point.values.iter().find(|(k, _)| k == MESH_AXIS).and_then(|(_, v)| v.as_float().or_else(|| v.as_integer().map(|i| i as f64))).unwrap_or(f64::NAN), h, dofs: 3 * mesh.nodes.len(), wall_seconds: done.wall_seconds, steps, stresses, peaks }))
}

/// One row of the table: a quantity after a step, its value on each mesh (finest first).
pub struct Row {
    pub quantity: String,
    pub after: String,
    pub values: Vec<f64>,
    pub richardson: Option<Richardson>,
}

/// The convergence table of one group of meshes (finest first).
pub struct Table {
    pub label: String,
    pub meshes: Vec<(usize, f64, f64, usize, f64)>,
    pub rows: Vec<Row>,
}

fn table_of(label: String, mut meshes: Vec<MeshResult>) -> Table {
    meshes.sort_by(|a, b| a.h.total_cmp(&b.h));
    let mut rows = Vec::new();
    let mut push = |quantity: String, after: String, values: Vec<f64>, converging: bool| {
        let richardson = (converging && values.len() >= 3 && values[..3].iter().all(|v| v.is_finite())).then(|| richardson([meshes[0].h, meshes[1].h, meshes[2].h], [values[0], values[1], values[2]])).flatten();
        rows.push(Row { quantity, after, values, richardson });
    };
    let last = meshes.iter().map(|m| m.steps.len()).min().unwrap_or(0);
    let names = ["S at A (mm)", "S at B (mm)", "bending angle (per mille)"];
    if last >= 1 {
        for (q, name) in names.iter().enumerate() {
            push(name.to_string(), "jump step 1 (N = 1)".into(), meshes.iter().map(|m| [m.steps[0].1, m.steps[0].2, m.steps[0].3][q]).collect(), true);
        }
    }
    if last >= 2 {
        let n_star = meshes.iter().map(|m| m.steps[last - 1].0).fold(f64::INFINITY, f64::min);
        for (q, name) in names.iter().enumerate() {
            let values = meshes
                .iter()
                .map(|m| {
                    let curve: Vec<(f64, f64)> = m.steps.iter().map(|s| (s.0, [s.1, s.2, s.3][q])).collect();
                    interpolate_log(&curve, n_star).unwrap_or(f64::NAN)
                })
                .collect();
            push(name.to_string(), format!("jump step {last} (N = {n_star})"), values, true);
        }
        // The cycles are the threshold's choice, not a converging quantity: no order.
        push("N_p".into(), format!("jump step {last}"), meshes.iter().map(|m| m.steps[last - 1].0).collect(), false);
    }
    for k in [1, last].into_iter().filter(|&k| k >= 1).collect::<std::collections::BTreeSet<_>>() {
        let layers: std::collections::BTreeSet<String> = meshes.iter().flat_map(|m| m.stresses[k - 1].keys().cloned()).collect();
        for layer in layers {
            push(format!("peak deviator stress, {layer} (kPa)"), format!("passage {k}"), meshes.iter().map(|m| m.stresses[k - 1].get(&layer).copied().unwrap_or(f64::NAN)).collect(), true);
        }
        let bands: std::collections::BTreeSet<String> = meshes.iter().filter_map(|m| m.peaks.get(k - 1)).flat_map(|b| b.iter().map(|p| p.0.clone())).collect();
        for band in bands {
            push(format!("strongest localisation peak, {band} m band (x, m)"), format!("jump step {k}"), meshes.iter().map(|m| m.peaks.get(k - 1).and_then(|b| b.iter().find(|p| p.0 == band)).map_or(f64::NAN, |p| p.1)).collect(), true);
        }
    }
    Table { label, meshes: meshes.iter().map(|m| (m.point, m.element_x, m.h, m.dofs, m.wall_seconds)).collect(), rows }
}

/// The tables of the sweep in `dir` (empty if it is no mesh sweep).
pub fn tables(dir: &Path) -> Result<Vec<Table>, RunError> {
    let state = read_state(dir)?;
    let Some(mesh_axis) = state.axes.iter().find(|a| a.key == MESH_AXIS) else { return Ok(Vec::new()) };
    let mut groups: BTreeMap<String, Vec<MeshResult>> = BTreeMap::new();
    for p in &state.points {
        let others: Vec<String> = p.values.iter().filter(|(k, _)| state.axes.iter().any(|a| a.key == *k && a.group != mesh_axis.group)).map(|(k, v)| format!("{k} = {v}")).collect();
        if let Some(m) = mesh_result(dir, p)? {
            groups.entry(others.join(", ")).or_default().push(m);
        }
    }
    Ok(groups.into_iter().map(|(label, meshes)| table_of(label, meshes)).collect())
}

fn fmt(v: f64) -> String {
    if !v.is_finite() {
        "-".into()
    } else if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{v:.0}")
    } else if v.abs() >= 100.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.4}")
    }
}

/// Write `convergence.csv` and `convergence.md` if the sweep is a mesh sweep; returns the
/// Markdown file.
pub fn write(dir: &Path) -> Result<Option<std::path::PathBuf>, RunError> {
    let tables = tables(dir)?;
    if tables.is_empty() {
        return Ok(None);
    }
    let mut csv = String::from("group,quantity,after,point,element_x_m,h_m,dofs,value,observed_order,extrapolated,gci_fine,oscillating\n");
    let mut md = String::from("# Mesh convergence\n\nMeshes ranked by h = (V/N_elements)^(1/3); order p, extrapolated value and the finest mesh's GCI from the three finest (Celik et al. 2008); in parentheses each value's difference from the finest mesh's.\n");
    for t in &tables {
        if !t.label.is_empty() {
            md.push_str(&format!("\n## {}\n", t.label));
        }
        md.push_str("\n| quantity | after |");
        for m in &t.meshes {
            md.push_str(&format!(" {} m (h {:.3} m, {} DOFs, {:.0} s) |", m.1, m.2, m.3, m.4));
        }
        md.push_str(" order p | extrapolated | GCI fine |\n|---|---|");
        md.push_str(&"---|".repeat(t.meshes.len() + 3));
        md.push('\n');
        for r in &t.rows {
            md.push_str(&format!("| {} | {} |", r.quantity, r.after));
            let finest = r.values[0];
            for (i, v) in r.values.iter().enumerate() {
                let rel = if i > 0 && finest.is_finite() && finest != 0.0 && v.is_finite() && !r.quantity.contains("(x, m)") { format!(" ({:+.1}%)", 100.0 * (v / finest - 1.0)) } else { String::new() };
                md.push_str(&format!(" {}{rel} |", fmt(*v)));
            }
            // A position's GCI in metres: its value may be near zero.
            let gci = |c: &Richardson| if r.quantity.contains("(x, m)") { format!("±{:.2} m", c.gci_fine * finest.abs()) } else { format!("{:.1}%", 100.0 * c.gci_fine) };
            match r.richardson {
                Some(c) => md.push_str(&format!(" {:.2}{} | {} | {} |\n", c.order, if c.oscillating { " (oscillating)" } else { "" }, fmt(c.extrapolated), gci(&c))),
                None => md.push_str(" - | - | - |\n"),
            }
            for (i, v) in r.values.iter().enumerate() {
                let m = t.meshes[i];
                let (p, e, g, o) = r.richardson.map_or((String::new(), String::new(), String::new(), String::new()), |c| (c.order.to_string(), c.extrapolated.to_string(), c.gci_fine.to_string(), c.oscillating.to_string()));
                csv.push_str(&format!("\"{}\",\"{}\",\"{}\",{},{},{},{},{},{p},{e},{g},{o}\n", t.label, r.quantity, r.after, m.0, m.1, m.2, m.3, v));
            }
        }
    }
    crate::results::write_atomic(&dir.join("convergence.csv"), csv.as_bytes())?;
    let path = dir.join("convergence.md");
    crate::results::write_atomic(&path, md.as_bytes())?;
    Ok(Some(path))
}

#[cfg(test)]
mod tests {
    use super::super::Sweep;
    use super::*;

    /// phi = phi0 + C h^p exactly: the procedure returns p and phi0, with equal and with
    /// unequal refinement ratios, and from above and below.
    #[test]
    fn richardson_recovers_order_and_limit_of_a_power_law() {
        for (h, p, c) in [([0.5, 1.0, 2.0], 1.7, 0.3), ([0.2, 0.5, 1.0], 2.0, -1.1), ([0.25, 0.5, 1.5], 0.8, 2.0)] {
            let phi = h.map(|h: f64| 5.0 + c * h.powf(p));
            let r = richardson(h, phi).unwrap();
            assert!((r.order - p).abs() < 1e-8, "p {} vs {p}", r.order);
            assert!((r.extrapolated - 5.0).abs() < 1e-8, "{}", r.extrapolated);
            assert!(!r.oscillating);
            // The GCI bounds the finest mesh's true error (by the safety factor 1.25).
            assert!((1.25 * (phi[0] - 5.0) / phi[0]).abs() - r.gci_fine < 1e-9);
        }
        // Converged solutions: nothing to observe.
        assert!(richardson([0.5, 1.0, 2.0], [1.0, 1.0, 1.2]).is_none());
        // Oscillating convergence is flagged.
        assert!(richardson([0.5, 1.0, 2.0], [1.0, 1.1, 0.7]).unwrap().oscillating);
    }

    /// A sweep folder of three `quick` meshes whose settlement, bending angle and stresses are
    /// made to follow `phi0 + C h^p` in the meshes' own h: the table finds the order and the
    /// limit, compares the last jump step at the smallest N_p in log-log, and leaves out the
    /// unfinished point.
    #[test]
    fn convergence_table_of_a_made_up_mesh_sweep() {
        let dir = std::env::temp_dir().join(format!("tttz-convergence-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let sweep = Sweep::parse(
            "base = \"quick\"\n[set]\n\"run.transport\" = \"in-process\"\n[[axis]]\nkey = \"soil.geometry.element_x\"\nvalues = [2.0, 1.0, 0.5, 0.25]\ngroup = \"mesh\"\n[[axis]]\nkey = \"soil.geometry.elements_across\"\nvalues = [4, 8, 16, 32]\ngroup = \"mesh\"\n[[axis]]\nkey = \"soil.geometry.layer_elements\"\nvalues = [[1, 1, 1], [2, 2, 2], [4, 4, 4], [8, 8, 8]]\ngroup = \"mesh\"\n[[axis]]\nkey = \"soil.geometry.ground_elements\"\nvalues = [2, 4, 8, 16]\ngroup = \"mesh\"\n",
            std::env::current_dir().unwrap(),
        )
        .unwrap();
        let points = sweep.points();
        let state = super::super::SweepState { version: super::super::SWEEP_VERSION, base: "quick".into(), passage: false, axes: sweep.axes.clone(), outputs: vec![], points: points.clone() };
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("sweep.json"), serde_json::to_string(&state).unwrap()).unwrap();
        let law = |h: f64, k: f64| 0.8 * k + 0.3 * h.powi(2);
        let mut hs = Vec::new();
        for p in &points {
            let pdir = point_dir(&dir, p);
            std::fs::create_dir_all(pdir.join("settlement")).unwrap();
            let text = sweep.scenario_text(p).unwrap();
            std::fs::write(pdir.join("scenario.toml"), &text).unwrap();
            if p.index == 3 {
                continue; // unfinished: no point.json
            }
            let scenario = Scenario::parse(&text, pdir.clone()).unwrap();
            let mesh = crate::soil_mesh::cells_of(&scenario).unwrap();
            let h = crate::soil_mesh::representative_size(&mesh);
            hs.push(h);
            // Three jump steps with mesh-dependent cycles; S grows as N^0.25 from the law.
            let cycles = [1.0, 10.0 + p.index as f64, 100.0 + 10.0 * p.index as f64];
            let steps: Vec<Value> = cycles.iter().map(|&n| serde_json::json!({"total_cycles": n, "settlement_a_mm": law(h, 1.0) * n.powf(0.25), "settlement_b_mm": law(h, 0.5) * n.powf(0.25), "bending_angle_permille": law(h, 0.1) * n.powf(0.25)})).collect();
            let summary = serde_json::json!({"jump_steps": steps, "localisation": [{"step": 1, "bands": [{"band_m": [2.0, 30.0], "peaks": [[5.0, 1e-9], [14.0 + h, 3e-9]]}]}]});
            std::fs::write(pdir.join("summary.json"), summary.to_string()).unwrap();
            std::fs::write(pdir.join("point.json"), serde_json::to_string(&super::super::PointOutcome { index: p.index, status: "stopped".into(), exit_code: 0, wall_seconds: 1.0, error: None }).unwrap()).unwrap();
            for k in 1..=3 {
                let mut csv = String::from("element,plastic_strain,deviator_stress_pa,peak_deviator_stress_pa\n");
                for e in 0..mesh.hexahedra.len() {
                    csv.push_str(&format!("{e},0,0,{}\n", 1e3 * law(h, 20.0)));
                }
                std::fs::write(pdir.join("settlement").join(format!("step-{k:03}-elements.csv")), csv).unwrap();
            }
        }
        let tables = tables(&dir).unwrap();
        assert_eq!(tables.len(), 1);
        let t = &tables[0];
        assert_eq!(t.meshes.len(), 3, "the unfinished point is left out");
        assert!(t.meshes.windows(2).all(|m| m[0].2 < m[1].2), "finest first");
        let row = |q: &str, after: &str| t.rows.iter().find(|r| r.quantity == q && r.after.starts_with(after)).unwrap_or_else(|| panic!("no row {q} after {after}"));
        for (q, k) in [("S at A (mm)", 1.0), ("S at B (mm)", 0.5), ("bending angle (per mille)", 0.1)] {
            let r = row(q, "jump step 1").richardson.unwrap();
            assert!((r.order - 2.0).abs() < 1e-6 && (r.extrapolated - 0.8 * k).abs() < 1e-9, "{q}: {r:?}");
            // After jump step 3 at the smallest N_p of the three (100 cycles, the finest's).
            let last = row(q, "jump step 3");
            assert!(last.after.contains("N = 100"), "{}", last.after);
            let r = last.richardson.unwrap();
            assert!((r.order - 2.0).abs() < 1e-6 && (r.extrapolated - 0.8 * k * 100f64.powf(0.25)).abs() < 1e-9, "{q} at N = 100: {r:?}");
        }
        let stress = t.rows.iter().find(|r| r.quantity.starts_with("peak deviator stress") && r.quantity.contains("under A")).unwrap();
        assert!((stress.richardson.unwrap().extrapolated - 16.0).abs() < 1e-9);
        let peak = row("strongest localisation peak, 2-30 m band (x, m)", "jump step 1");
        hs.sort_by(f64::total_cmp);
        assert!(peak.values.iter().zip(&hs).all(|(x, h)| (x - 14.0 - h).abs() < 1e-12));
        write(&dir).unwrap();
        assert!(std::fs::read_to_string(dir.join("convergence.md")).unwrap().contains("| S at A (mm) | jump step 1 (N = 1) |"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn log_interpolation_follows_a_power_law_between_jump_steps() {
        let curve: Vec<(f64, f64)> = [1.0, 13.0, 86.0].iter().map(|&n: &f64| (n, 0.4 * n.powf(0.3))).collect();
        let y = interpolate_log(&curve, 25.0).unwrap();
        assert!((y - 0.4 * 25f64.powf(0.3)).abs() < 1e-12);
        assert!(interpolate_log(&curve, 100.0).is_none());
    }
}
