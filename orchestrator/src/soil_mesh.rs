//! The soil's mesh as the soil node describes it: the protocol's [`Cells`] of its
//! `soil_deviator_stress` port, with their corner nodes (protocol 10). The report's ParaView
//! files and depth lines and the mesh sweep's element size are drawn from it, so they show
//! whatever mesh the scenario's soil program has, not one the orchestrator rebuilds.

use tttz_protocol::ports::SOIL_DEVIATOR_STRESS;
use tttz_protocol::{Cells, Role};

use crate::error::RunError;
use crate::scenario::{Scenario, ScenarioError};

/// The soil's cells, from its node's `Check` of `scenario` (the nodes are started for it and
/// shut down; nothing large is built).
pub fn cells_of(scenario: &Scenario) -> Result<Cells, RunError> {
    let checked = crate::check::check_scenario(scenario)?;
    checked
        .nodes
        .iter()
        .filter(|n| n.role == Role::Soil)
        .flat_map(|n| n.report.outputs.iter())
        .find(|p| p.name == SOIL_DEVIATOR_STRESS)
        .and_then(|p| p.cells.clone())
        .ok_or_else(|| ScenarioError { field: "soil.model".into(), reason: "the soil node does not describe its elements (the continuum soil does)".into() }.into())
}

/// Whether the cells come with their corner nodes (a soil may send none).
pub fn has_mesh(cells: &Cells) -> bool {
    !cells.hexahedra.is_empty() && cells.hexahedra.len() == cells.heights.len()
}

/// The eight corners of cell `e`, m (z downward).
pub fn corners(cells: &Cells, e: usize) -> [[f64; 3]; 8] {
    cells.hexahedra[e].map(|n| cells.nodes[n as usize])
}

/// The cells under the track centre (y = 0) at `x`, top down.
pub fn column_under(cells: &Cells, x: f64) -> Vec<usize> {
    let range = |c: &[[f64; 3]; 8], k: usize| (c.iter().map(|p| p[k]).fold(f64::MAX, f64::min), c.iter().map(|p| p[k]).fold(f64::MIN, f64::max));
    let mut column: Vec<(usize, f64)> = (0..cells.hexahedra.len())
        .filter_map(|e| {
            let c = corners(cells, e);
            let ((x0, x1), (y0, y1)) = (range(&c, 0), range(&c, 1));
            (x >= x0 && x < x1 && 0.0 >= y0 && 0.0 < y1).then(|| (e, centre_depth(cells, e)))
        })
        .collect();
    column.sort_by(|a, b| a.1.total_cmp(&b.1));
    column.into_iter().map(|(e, _)| e).collect()
}

/// The depth of cell `e`'s centre, m (z downward, as the mesh's).
pub fn centre_depth(cells: &Cells, e: usize) -> f64 {
    corners(cells, e).iter().map(|p| p[2]).sum::<f64>() / 8.0
}

/// The cube root of the mean cell volume, m: a mesh's representative element size h.
pub fn representative_size(cells: &Cells) -> f64 {
    let n = cells.hexahedra.len();
    let volume: f64 = (0..n).map(|e| tttz_numerics::hex8::volume(&corners(cells, e))).sum();
    (volume / n as f64).cbrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit cubes stacked at x in [0, 1], y in [-0.5, 0.5], and one beside them at y in
    /// [0.5, 1.5].
    fn three_cubes() -> Cells {
        let mut nodes = Vec::new();
        let mut hexahedra = Vec::new();
        let mut cube = |x0: f64, y0: f64, z0: f64| {
            let i = nodes.len() as u32;
            for z in [z0, z0 + 1.0] {
                nodes.extend([[x0, y0, z], [x0 + 1.0, y0, z], [x0 + 1.0, y0 + 1.0, z], [x0, y0 + 1.0, z]]);
            }
            hexahedra.push(std::array::from_fn(|k| i + k as u32));
        };
        cube(0.0, -0.5, 1.0);
        cube(0.0, -0.5, 0.0);
        cube(0.0, 0.5, 0.0);
        Cells { heights: vec![1.0; 3], layer: vec![0; 3], layers: vec!["body".into()], column: vec![0, 0, 1], columns: vec![[0.5, 0.0], [0.5, 1.0]], nodes, hexahedra, ..Default::default() }
    }

    #[test]
    fn the_column_under_the_centre_line_is_top_down_and_the_size_is_the_cube_root_of_the_volume() {
        let c = three_cubes();
        assert!(has_mesh(&c));
        assert_eq!(column_under(&c, 0.5), vec![1, 0]);
        assert!(column_under(&c, 1.5).is_empty());
        assert_eq!(centre_depth(&c, 0), 1.5);
        assert!((representative_size(&c) - 1.0).abs() < 1e-14);
        assert!(!has_mesh(&Cells { heights: vec![1.0], ..Default::default() }));
    }
}
