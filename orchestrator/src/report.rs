//! `orchestrator report DIR` (also run at the end of every study): what users look at, from a
//! study's folder alone.
//!
//! - `report/*.png`: settlement profiles after selected jump steps (paper Fig. 22), settlement
//!   at A and B versus cycles and each layer's share (Figs. 24-25), bending angle (Fig. 23),
//!   TQI per rail (Fig. 34), car-body acceleration and Sperling index per car (Figs. 35-36),
//!   wheel-rail force, soil acceleration, and the energy-density maps of the severe-settlement
//!   localisation per band (Figs. 30-31) with the plain scalogram for comparison;
//! - `localisation/step-KKK-<band>.csv` and `summary.json` `localisation`: the wavelet +
//!   short-time-energy method (paper section 5.2.2, `tttz_analysis::localisation`) on the
//!   settlement lines along the track at every lateral position of the embankment top;
//! - `vtk/step-KKK.vtu` and `vtk/settlement.pvd`: the soil mesh with settlement, plastic strain
//!   and cycle deviator stress per element and the plastic settlement per node, for ParaView;
//! - `report/index.html`: the figures and the per-jump-step table.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use tttz_analysis::localisation::{localise, BandResult};
use tttz_protocol::Cells;
use tttz_report::{HeatMap, LinePlot, Series, Table, UnstructuredGrid};

use crate::error::RunError;
use crate::scenario::Scenario;
use crate::jump_record::JumpRecord;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |e| RunError::io(path, e)
}

fn report_err(e: tttz_report::ReportError) -> RunError {
    RunError::Report(e)
}

/// A CSV file as its header and rows of numbers.
pub(crate) fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), RunError> {
    let bad = |why: String| RunError::malformed(path, why);
    let mut r = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let header = r.headers().map_err(|e| bad(e.to_string()))?.iter().map(str::to_string).collect();
    let mut rows = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        rows.push(rec.iter().map(|v| v.trim().parse().map_err(|_| bad(format!("row {}: {v:?} is not a number", i + 2)))).collect::<Result<_, _>>()?);
    }
    Ok((header, rows))
}

/// One band's localisation after one jump step, as `summary.json` lists it.
#[derive(Debug, Clone, Serialize)]
struct BandPeaks {
    band_m: [f64; 2],
    /// Severe-settlement positions: x, m, and energy density, m² (settlement in m).
    peaks: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, Serialize)]
struct StepLocalisation {
    step: usize,
    total_cycles: u64,
    bands: Vec<BandPeaks>,
}

/// The settlement lines along the track at each lateral position of the embankment top, on an
/// even grid: (x0, dx, lines).
fn settlement_lines(columns: &[Vec<f64>], half_width: f64, dx: f64) -> Option<(f64, f64, Vec<Vec<f64>>)> {
    let mut by_y: BTreeMap<i64, Vec<(f64, f64)>> = BTreeMap::new();
    for c in columns {
        if c[1].abs() <= half_width + 1e-9 {
            by_y.entry((c[1] * 1e6).round() as i64).or_default().push((c[0], c[2]));
        }
    }
    let mut lines = Vec::new();
    let (mut x0, mut x1) = (f64::NEG_INFINITY, f64::INFINITY);
    for pts in by_y.values_mut() {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        x0 = x0.max(pts[0].0);
        x1 = x1.min(pts[pts.len() - 1].0);
    }
    if !(x1 > x0) {
        return None;
    }
    let n = ((x1 - x0) / dx).floor() as usize + 1;
    for pts in by_y.values() {
        let (xs, ss): (Vec<f64>, Vec<f64>) = pts.iter().cloned().unzip();
        lines.push((0..n).map(|i| tttz_analysis::interpolate(&xs, &ss, x0 + i as f64 * dx)).collect());
    }
    Some((x0, dx, lines))
}

/// The soil node's mesh in VTK's frame (z up) and node order.
fn soil_grid(cells: &Cells) -> UnstructuredGrid {
    let points: Vec<[f64; 3]> = cells.nodes.iter().map(|p| [p[0], p[1], -p[2]]).collect();
    let hexahedra = cells
        .hexahedra
        .iter()
        .map(|h| {
            let e = h.map(|n| n as usize);
            // Ours: top face 0-3, bottom face 4-7 (z down). VTK: bottom face first, counter-
            // clockwise seen from above, with a positive volume; mirror the order if needed.
            let a = [e[4], e[5], e[6], e[7], e[0], e[1], e[2], e[3]];
            let p = |i: usize| points[a[i]];
            let d = |i: usize| [p(i)[0] - p(0)[0], p(i)[1] - p(0)[1], p(i)[2] - p(0)[2]];
            let (u, v, w) = (d(1), d(3), d(4));
            let det = u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) + u[2] * (v[0] * w[1] - v[1] * w[0]);
            if det > 0.0 { a } else { [e[4], e[7], e[6], e[5], e[0], e[3], e[2], e[1]] }
        })
        .collect();
    UnstructuredGrid { points, hexahedra, point_vectors: vec![], point_scalars: vec![], cell_scalars: vec![] }
}

/// Half the width of the embankment top, m: the largest |y| of the columns whose cells reach
/// the mesh's top (the settlement lines' lateral positions; the ground beside the embankment
/// lies lower).
fn top_half_width(cells: &Cells) -> f64 {
    let top = cells.nodes.iter().map(|p| p[2]).fold(f64::MAX, f64::min);
    (0..cells.hexahedra.len())
        .filter(|&e| crate::soil_mesh::corners(cells, e).iter().any(|p| (p[2] - top).abs() < 1e-9))
        .map(|e| cells.columns[cells.column[e] as usize][1].abs())
        .fold(0.0, f64::max)
}

/// Plastic settlement of every node: strain x height summed from the bottom of its column up
/// (nodes shared by columns take the mean).
fn nodal_settlement(cells: &Cells, strain: &[f64]) -> Vec<f64> {
    let mut columns: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (e, &c) in cells.column.iter().enumerate() {
        columns.entry(c).or_default().push(e);
    }
    let depth = |e: usize| crate::soil_mesh::centre_depth(cells, e);
    let (mut sum, mut count) = (vec![0.0; cells.nodes.len()], vec![0usize; cells.nodes.len()]);
    for els in columns.values_mut() {
        els.sort_by(|a, b| depth(*b).total_cmp(&depth(*a)));
        let mut below = 0.0;
        if let Some(&deepest) = els.first() {
            for &n in &cells.hexahedra[deepest][4..8] {
                count[n as usize] += 1;
            }
        }
        for &e in els.iter() {
            below += strain[e] * cells.heights[e];
            for &n in &cells.hexahedra[e][0..4] {
                sum[n as usize] += below;
                count[n as usize] += 1;
            }
        }
    }
    sum.iter().zip(&count).map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 }).collect()
}

/// Write the report of the study in `dir`; returns the files written.
pub fn report(dir: &Path) -> Result<Vec<PathBuf>, RunError> {
    let scenario = Scenario::from_file(&dir.join("scenario.toml"))?;
    // The soil node's mesh (from its `Check`) for the settlement lines' width, the depth lines
    // and ParaView; without one (a soil that sends none, or a node that cannot be checked
    // here) the rest of the report is written.
    let mesh = match crate::soil_mesh::cells_of(&scenario) {
        Ok(cells) if crate::soil_mesh::has_mesh(&cells) => Some(cells),
        Ok(_) => None,
        Err(e) => {
            tracing::warn!(error = %e, "no soil mesh from the soil node: no depth lines or ParaView files");
            None
        }
    };
    let summary_path = dir.join("summary.json");
    let text = std::fs::read_to_string(&summary_path).map_err(io(&summary_path))?;
    let mut summary: serde_json::Value = serde_json::from_str(&text).map_err(|e| RunError::malformed(&summary_path, format!("not a study summary: {e}")))?;
    let steps: Vec<JumpRecord> = serde_json::from_value(summary["jump_steps"].clone()).map_err(|e| RunError::malformed(&summary_path, format!("jump_steps: {e}")))?;
    let out = dir.join("report");
    std::fs::create_dir_all(&out).map_err(io(&out))?;
    let mut files = Vec::new();
    let mut images: Vec<(String, String)> = Vec::new();
    let n_p: Vec<f64> = steps.iter().map(|r| r.total_cycles as f64).collect();
    let cycles = "load cycles N_p";
    let mut plot = |name: &str, caption: &str, p: LinePlot| -> Result<(), RunError> {
        let path = out.join(name);
        tttz_report::write_line_plot(&path, &p).map_err(report_err)?;
        files.push(path);
        images.push((name.to_string(), caption.to_string()));
        Ok(())
    };
    let by_cycles = |title: &str, y_label: &str, series: Vec<Series>, limit: Option<(f64, String)>| LinePlot {
        title: title.into(),
        x_label: cycles.into(),
        y_label: y_label.into(),
        series,
        log_x: true,
        markers: true,
        y_limit: limit,
    };

    // Settlement profiles after selected jump steps (Fig. 22).
    let pick: Vec<usize> = if steps.len() <= 8 { (1..=steps.len()).collect() } else { (0..8).map(|i| 1 + i * (steps.len() - 1) / 7).collect() };
    let mut profiles = Vec::new();
    for &k in &pick {
        let (_, rows) = read_csv(&dir.join("settlement").join(format!("step-{k:03}.csv")))?;
        profiles.push(Series::new(format!("step {k}, N_p = {}", steps[k - 1].total_cycles), rows.iter().map(|r| r[0]).collect(), rows.iter().map(|r| r[1] * 1e3).collect()));
    }
    plot("settlement_profiles.png", "Settlement along the track centre line after selected jump steps (paper Fig. 22)", LinePlot {
        title: "Settlement profile".into(),
        x_label: "x along the track (m)".into(),
        y_label: "settlement (mm)".into(),
        series: profiles,
        log_x: false,
        markers: false,
        y_limit: None,
    })?;
    let (a, b) = (scenario.study.point_a, scenario.study.point_b);
    plot("settlement_a_b.png", "Settlement at A (transition subgrade) and B (normal subgrade) versus load cycles (Figs. 24-25)", by_cycles(
        "Settlement at A and B",
        "settlement (mm)",
        vec![
            Series::new(format!("A (x = {a} m)"), n_p.clone(), steps.iter().map(|r| r.settlement_a_mm).collect()),
            Series::new(format!("B (x = {b} m)"), n_p.clone(), steps.iter().map(|r| r.settlement_b_mm).collect()),
        ],
        None,
    ))?;
    for (point, get) in [("A", (|r: &JumpRecord| r.layer_shares_a.clone()) as fn(&JumpRecord) -> BTreeMap<String, f64>), ("B", |r: &JumpRecord| r.layer_shares_b.clone())] {
        let layers: Vec<String> = steps.first().map(|r| get(r).keys().cloned().collect()).unwrap_or_default();
        let series = layers
            .iter()
            .filter(|l| steps.iter().any(|r| get(r).get(*l).copied().unwrap_or(0.0) > 0.0))
            .map(|l| Series::new(l.clone(), n_p.clone(), steps.iter().map(|r| 100.0 * get(r).get(l).copied().unwrap_or(0.0)).collect()))
            .collect();
        plot(&format!("layer_shares_{}.png", point.to_lowercase()), &format!("Each layer's share of the settlement at {point} (Figs. 24-25)"), by_cycles(&format!("Layer shares at {point}"), "share of the settlement (%)", series, None))?;
    }
    plot("bending_angle.png", "Bending angle of the track centre line (Fig. 23); TB 10001 limit 1 per mille", by_cycles(
        "Bending angle",
        "bending angle (per mille)",
        vec![Series::new("bending angle", n_p.clone(), steps.iter().map(|r| r.bending_angle_permille).collect())],
        Some((1.0, "limit 1 per mille".into())),
    ))?;
    plot("tqi.png", "TQI of each rail over the transition zone (Eq. 20, Fig. 34)", by_cycles(
        "Track quality index",
        "TQI (mm)",
        vec![
            Series::new("left rail", n_p.clone(), steps.iter().map(|r| r.tqi_left_mm).collect()),
            Series::new("right rail", n_p.clone(), steps.iter().map(|r| r.tqi_right_mm).collect()),
        ],
        None,
    ))?;
    let cars = steps.first().map_or(0, |r| r.car_body_max_acc_g.len());
    let per_car = |get: fn(&JumpRecord) -> &Vec<f64>| -> Vec<Series> {
        (0..cars).map(|c| Series::new(if c == 0 { "car 1 (motor)".to_string() } else { format!("car {}", c + 1) }, n_p.clone(), steps.iter().map(|r| get(r).get(c).copied().unwrap_or(f64::NAN)).collect())).collect()
    };
    plot("car_body_acceleration.png", "Largest vertical car-body acceleration per car in each jump step's passage (Fig. 35)", by_cycles("Car-body vertical acceleration", "max acceleration (g)", per_car(|r| &r.car_body_max_acc_g), None))?;
    plot("sperling.png", "Vertical Sperling index per car (Fig. 36); below 2.5 is graded excellent", by_cycles("Sperling index (vertical)", "W", per_car(|r| &r.sperling_vertical), Some((2.5, "excellent below 2.5".into()))))?;
    // The spatial train's lateral ride and running safety (issue 16); a vertical model leaves
    // these empty.
    if steps.iter().any(|r| !r.car_body_max_lateral_acc_g.is_empty()) {
        plot("car_body_lateral_acceleration.png", "Largest lateral car-body acceleration per car in each jump step's passage (paper L684: low throughout)", by_cycles("Car-body lateral acceleration", "max acceleration (g)", per_car(|r| &r.car_body_max_lateral_acc_g), None))?;
        plot("sperling_lateral.png", "Lateral Sperling index per car (Fig. 36); below 2.5 is graded excellent", by_cycles("Sperling index (lateral)", "W", per_car(|r| &r.sperling_lateral), Some((2.5, "excellent below 2.5".into()))))?;
        plot("derailment_coefficient.png", "Largest derailment coefficient Q/P of any wheel in each jump step's passage; GB/T 5599 limit 0.8", by_cycles(
            "Derailment coefficient",
            "Q/P",
            vec![Series::new("max over all wheels", n_p.clone(), steps.iter().map(|r| r.max_derailment_coefficient).collect())],
            Some((0.8, "limit 0.8".into())),
        ))?;
        plot("unloading_ratio.png", "Largest wheel unloading ratio dP/P in each jump step's passage; GB 5599 limit 0.65", by_cycles(
            "Wheel unloading ratio",
            "dP/P",
            vec![Series::new("max over all wheels", n_p.clone(), steps.iter().map(|r| r.max_unloading_ratio).collect())],
            Some((0.65, "limit 0.65".into())),
        ))?;
        plot("wheelset_lateral_force.png", "Largest wheelset lateral force in each jump step's passage", by_cycles(
            "Wheelset lateral force",
            "max |H| (kN)",
            vec![Series::new("max over all wheelsets", n_p.clone(), steps.iter().map(|r| r.max_wheelset_lateral_force_kn).collect())],
            None,
        ))?;
    }
    plot("wheel_rail_force.png", "Largest wheel-rail force in each jump step's passage", by_cycles(
        "Wheel-rail force",
        "max wheel-rail force (kN)",
        vec![Series::new("max over all wheels", n_p.clone(), steps.iter().map(|r| r.max_wheel_rail_force_kn).collect())],
        None,
    ))?;
    plot("soil_acceleration.png", "Largest vertical soil-surface acceleration under the track at the monitors", by_cycles(
        "Soil acceleration",
        "max acceleration (m/s²)",
        vec![Series::new("soil surface", n_p.clone(), steps.iter().map(|r| r.max_soil_acc_m_s2).collect())],
        None,
    ))?;

    // Localisation (section 5.2.2) on every jump step's settlement lines.
    let settings = &scenario.study.localisation;
    let half_width = mesh.as_ref().map_or(f64::INFINITY, top_half_width);
    let loc_dir = dir.join("localisation");
    std::fs::create_dir_all(&loc_dir).map_err(io(&loc_dir))?;
    let mut localisation = Vec::new();
    let mut maps: Vec<(Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>)> = Vec::new();
    for k in 1..=steps.len() {
        let (_, columns) = read_csv(&dir.join("settlement").join(format!("step-{k:03}-columns.csv")))?;
        let Some((x0, dx, lines)) = settlement_lines(&columns, half_width, scenario.study.localisation_dx) else { continue };
        let results: Vec<BandResult> = localise(&lines, dx, x0, settings);
        let mut bands = Vec::new();
        for (bi, r) in results.iter().enumerate() {
            let mut text = String::from("x_m,energy_density_m2,scalogram_energy_m2\n");
            for i in 0..r.x.len() {
                text.push_str(&format!("{:.6},{:.9e},{:.9e}\n", r.x[i], r.energy[i], r.scalogram_energy[i]));
            }
            let path = loc_dir.join(format!("step-{k:03}-band-{}-{}m.csv", r.band[0], r.band[1]));
            std::fs::write(&path, text).map_err(io(&path))?;
            files.push(path);
            bands.push(BandPeaks { band_m: r.band, peaks: r.peaks.iter().map(|p| (p.x, p.energy)).collect() });
            if maps.len() <= bi {
                maps.push((r.x.clone(), Vec::new(), Vec::new()));
            }
            maps[bi].1.push(r.energy.clone());
            maps[bi].2.push(r.scalogram_energy.clone());
        }
        localisation.push(StepLocalisation { step: k, total_cycles: steps[k - 1].total_cycles, bands });
    }
    let step_axis: Vec<f64> = (1..=maps.first().map_or(0, |m| m.1.len())).map(|k| k as f64).collect();
    for (bi, (x, energy, scalogram)) in maps.iter().enumerate() {
        let band = settings.bands.get(bi).copied().unwrap_or([0.0, 0.0]);
        for (kind, values, what) in [("energy", energy, "short-time energy density (Eq. 19)"), ("scalogram", scalogram, "plain CWT scalogram energy (comparison)")] {
            let name = format!("{kind}_{}-{}m.png", band[0], band[1]);
            let path = out.join(&name);
            tttz_report::write_heat_map(&path, &HeatMap {
                title: format!("{} - {} m band: {what}", band[0], band[1]),
                x_label: "x along the track (m)".into(),
                y_label: "jump step".into(),
                colour_label: "energy density (m²)".into(),
                x: x.clone(),
                y: step_axis.clone(),
                values: values.clone(),
                colour_range: None,
            })
            .map_err(report_err)?;
            files.push(path);
            images.push((name, format!("Severe-settlement localisation, {} - {} m wavelengths: {what} along the track after every jump step (Figs. 30-31)", band[0], band[1])));
        }
    }
    summary["localisation"] = serde_json::to_value(&localisation).expect("serialises");
    crate::results::write_atomic(&summary_path, serde_json::to_string_pretty(&summary).expect("serialises").as_bytes())?;

    // ParaView: the soil mesh per jump step; the depth lines of Fig. 26.
    if let Some(mesh) = &mesh {
        let base = soil_grid(mesh);
        let elements = |k: usize| read_csv(&dir.join("settlement").join(format!("step-{k:03}-elements.csv"))).map(|(_, rows)| rows);
        let mut picked = vec![1, steps.len()];
        picked.dedup();
        let mut xs = crate::depth_profiles::PAPER_X.to_vec();
        xs.extend([scenario.study.point_a, scenario.study.point_b]);
        if !steps.is_empty() {
            let rows = crate::depth_profiles::rows(mesh, &elements, &picked, &xs)?;
            let (f, i) = crate::depth_profiles::write(&out, &rows, &crate::depth_profiles::PAPER_X)?;
            files.extend(f);
            images.extend(i);
        }
        let vtk = dir.join("vtk");
        std::fs::create_dir_all(&vtk).map_err(io(&vtk))?;
        let mut entries = Vec::new();
        for k in 1..=steps.len() {
            let (_, el) = read_csv(&dir.join("settlement").join(format!("step-{k:03}-elements.csv")))?;
            if el.len() != mesh.hexahedra.len() {
                tracing::warn!(step = k, elements = el.len(), mesh = mesh.hexahedra.len(), "the elements file does not fit the soil node's mesh; no VTK");
                break;
            }
            let (_, cols) = read_csv(&dir.join("settlement").join(format!("step-{k:03}-columns.csv")))?;
            let strain: Vec<f64> = el.iter().map(|r| r[1]).collect();
            let nodal = nodal_settlement(mesh, &strain);
            let mut grid = base.clone();
            grid.point_vectors = vec![("plastic_displacement_m".into(), nodal.iter().map(|u| [0.0, 0.0, -u]).collect())];
            grid.point_scalars = vec![("settlement_m".into(), nodal)];
            grid.cell_scalars = vec![
                ("column_settlement_m".into(), mesh.column.iter().map(|&c| cols.get(c as usize).map_or(0.0, |r| r[2])).collect()),
                ("plastic_strain".into(), strain),
                ("deviator_stress_cycle_pa".into(), el.iter().map(|r| r[2]).collect()),
                ("layer".into(), mesh.layer.iter().map(|&l| l as f64).collect()),
            ];
            // Studies written before the peak stress was kept have three columns.
            if el.iter().all(|r| r.len() > 3) {
                grid.cell_scalars.push(("peak_deviator_stress_pa".into(), el.iter().map(|r| r[3]).collect()));
            }
            let name = format!("step-{k:03}.vtu");
            let path = vtk.join(&name);
            tttz_report::write_vtu(&path, &grid).map_err(report_err)?;
            files.push(path);
            entries.push((steps[k - 1].total_cycles as f64, name));
        }
        let path = vtk.join("settlement.pvd");
        tttz_report::write_pvd(&path, &entries).map_err(report_err)?;
        files.push(path);
    }

    // The page.
    let mut header: Vec<String> = ["step", "ΔN_k", "N_p", "max S (mm)", "S at A (mm)", "S at B (mm)", "bending (‰)", "TQI L/R (mm)", "car-body max (g)", "Sperling", "lateral max (g)", "Sperling lateral", "Q/P", "dP/P", "max force (kN)", "voids"].iter().map(|s| s.to_string()).collect();
    header.push("severe settlement, x (m) per band".into());
    let rows = steps
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let join = |v: &[f64], p: usize| v.iter().map(|a| format!("{a:.p$}")).collect::<Vec<_>>().join(" / ");
            let peaks = localisation
                .iter()
                .find(|l| l.step == i + 1)
                .map(|l| l.bands.iter().map(|b| format!("{}-{} m: {}", b.band_m[0], b.band_m[1], b.peaks.iter().map(|p| format!("{:.1}", p.0)).collect::<Vec<_>>().join(", "))).collect::<Vec<_>>().join("; "))
                .unwrap_or_default();
            vec![
                r.step.to_string(),
                r.cycles.to_string(),
                r.total_cycles.to_string(),
                format!("{:.3}", r.max_settlement_mm),
                format!("{:.3}", r.settlement_a_mm),
                format!("{:.3}", r.settlement_b_mm),
                format!("{:.3}", r.bending_angle_permille),
                format!("{:.3} / {:.3}", r.tqi_left_mm, r.tqi_right_mm),
                join(&r.car_body_max_acc_g, 4),
                join(&r.sperling_vertical, 2),
                join(&r.car_body_max_lateral_acc_g, 4),
                join(&r.sperling_lateral, 2),
                format!("{:.3}", r.max_derailment_coefficient),
                format!("{:.3}", r.max_unloading_ratio),
                format!("{:.1}", r.max_wheel_rail_force_kn),
                r.open_voids.to_string(),
            ]
            .into_iter()
            .chain([peaks])
            .collect()
        })
        .collect();
    let path = out.join("index.html");
    let intro = format!(
        "Jump-step study of {}: {} jump steps, {} load cycles.\n\nEach row is one jump step: ΔN_k and N_p are load cycles; settlement under the track centre; the dynamic values are those of the step's passage. Voids: support points the next passage runs without. Files: summary.json, settlement/, irregularity/, localisation/, vtk/settlement.pvd (ParaView).",
        dir.display(),
        steps.len(),
        steps.last().map_or(0, |r| r.total_cycles)
    );
    tttz_report::write_index_html(&path, "tttz study report", &intro, &images, &Table { header, rows }).map_err(report_err)?;
    files.push(path);
    Ok(files)
}
