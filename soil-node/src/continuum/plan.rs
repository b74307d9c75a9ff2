//! The checked plan of a continuum soil, what `Check` and `Setup` both build and refuse, and
//! the node's ports.

use tttz_node::interfaces::{Exchange, SupportInterface};
use tttz_node::SolverError;
use tttz_numerics::sparse::SparseError;
use tttz_protocol::ports::*;
use tttz_protocol::{Cells, CheckReport, MixedCell, PortSpec, Setup};

use super::mesh::{Mesh, Zone};
use super::section::{ContinuumSection, InterfaceCondensation};
use super::size::SizeEstimate;

/// The checked plan of a continuum soil, what `Check` and `Setup` both build and refuse: the
/// section, the track's support points, the size estimate (checked against the machine before
/// the mesh is built), the mesh and where each support point lands on it.
pub(super) struct Plan {
    pub(super) section: ContinuumSection,
    pub(super) support: SupportInterface,
    pub(super) port: PortSpec,
    pub(super) estimate: SizeEstimate,
    pub(super) mesh: Mesh,
    /// Per support point of the track: its weights on the embankment top, or `None` beyond the
    /// mesh's ends (on the outside ground).
    pub(super) placement: Vec<Option<[(usize, f64); 4]>>,
}

const MESH_HINT: &str = "use larger elements (element_x, elements_across, layer_elements, ground_elements)";

/// The soil's errors of its linear algebra: a factor too large for the machine is the
/// scenario's fault (the mesh), the rest the run's.
pub(super) fn soil_error(e: SparseError) -> SolverError {
    match e {
        SparseError::TooLarge { what, needed, available } => SolverError::TooLarge {
            field: "soil.geometry".into(),
            what: format!("{what} factor"),
            needed: needed as u64,
            available: available as u64,
            hint: Some(MESH_HINT.into()),
        },
        source => SolverError::Numerics { model: "soil", source },
    }
}

impl Plan {
    pub(super) fn new(setup: &Setup) -> Result<Self, SolverError> {
        let section = ContinuumSection::parse(&setup.section)?;
        let support = SupportInterface::parse(&setup.interfaces)?;
        let port = setup
            .upstream
            .iter()
            .find(|p| p.name == TRACK_INTERFACE_DISPLACEMENT)
            .ok_or_else(|| SolverError::config("soil.model", "the continuum soil needs a track node with support points"))?
            .clone();
        if port.points.len() != port.len || port.areas.len() != port.len {
            return Err(SolverError::Upstream { port: TRACK_INTERFACE_DISPLACEMENT.into(), reason: "the track's support points carry no geometry".into() });
        }
        let g = &section.geometry;
        let on_mesh = |p: &[f64; 3]| p[0] >= g.x_min - 1e-9 && p[0] <= g.x_max + 1e-9;
        // Voids: support points without area whose base system has one (the study's).
        let base = super::base_areas(&port);
        let voids = (0..port.len).filter(|&i| on_mesh(&port.points[i]) && port.areas[i] == 0.0 && base[i] > 0.0).count();
        let estimate = SizeEstimate::new(&section, port.points.iter().filter(|p| on_mesh(p)).count(), voids);
        tttz_node::section::fits_in_memory(
            "soil.geometry",
            || format!("soil mesh of {:.3e} DOFs ({:.3e} hexahedra, a factor of {:.3e} entries; setup about {})", estimate.dofs, estimate.counts.elements, estimate.factor_entries, tttz_node::solver::duration_text(estimate.setup_seconds)),
            estimate.memory_bytes,
            Some(MESH_HINT),
        )?;
        if section.interface_condensation == InterfaceCondensation::Full && setup.dt > 0.0 && estimate.condensation_bytes > 8e9 {
            return Err(SolverError::config("soil.interface_condensation", format!("would take {:.1} GB for {:.0} DOFs and {:.0} support points; set it \"response\" (the interface response alone) or false", estimate.condensation_bytes / 1e9, estimate.dofs, estimate.support_points)));
        }
        let mesh = Mesh::new(g);
        let placement = port
            .points
            .iter()
            .map(|p| {
                if !on_mesh(p) {
                    return Ok(None);
                }
                mesh.surface_weights(p[0], p[1]).map(Some).ok_or_else(|| {
                    SolverError::config("soil.geometry.top_half_width", format!("the track's support point at x = {:.2} m, y = {:.2} m is off the embankment top (half width {} m)", p[0], p[1], g.top_half_width))
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(Plan { section, support, port, estimate, mesh, placement })
    }
}

/// `Check` of `model = "continuum"`: the section, the size estimate and the ports, without
/// assembling anything.
pub fn check(setup: &Setup) -> Result<CheckReport, SolverError> {
    let plan = Plan::new(setup)?;
    let e = &plan.estimate;
    let (inputs, outputs) = ports(&plan.mesh, &plan.port.points, &plan.port.areas, &plan.support);
    Ok(CheckReport {
        model: "continuum".into(),
        dofs: 3 * plan.mesh.nodes.len(),
        memory_bytes: e.memory_bytes as u64,
        setup_seconds: Some(e.setup_seconds),
        inputs,
        outputs,
        notes: vec![format!(
            "{} nodes, {} hexahedra; factor about {:.2e} entries; memory {:.2} GB (assembly {:.2}, factors {:.2}, condensation {:.2})",
            plan.mesh.nodes.len(),
            plan.mesh.elements.len(),
            e.factor_entries,
            e.memory_bytes / 1e9,
            e.assembly_bytes / 1e9,
            e.factor_bytes / 1e9,
            e.condensation_bytes / 1e9
        )],
        interface_keys: Some(SupportInterface::keys()),
    })
}

/// A zone's index in the cells' layer names ([`Zone::ALL`]).
fn zone_index(z: Zone) -> u16 {
    Zone::ALL.iter().position(|&a| a == z).unwrap_or(0) as u16
}

/// The soil's ports: the track's support points in, the soil side of the interface and the
/// elements' deviator stress (with the cells' geometry for the settlement node) out.
pub(super) fn ports(mesh: &Mesh, points: &[[f64; 3]], areas: &[f64], support: &SupportInterface) -> (Vec<PortSpec>, Vec<PortSpec>) {
    let n = points.len();
    let port = |name: &str| PortSpec { name: name.into(), len: n, points: points.to_vec(), areas: areas.to_vec(), cells: None, support_areas: vec![] };
    let ne = mesh.elements.len();
    let centroids = (0..ne)
        .map(|e| {
            let x = mesh.element_coordinates(e);
            std::array::from_fn(|k| x.iter().map(|p| p[k]).sum::<f64>() / 8.0)
        })
        .collect();
    let inputs = vec![port(TRACK_INTERFACE_DISPLACEMENT), port(TRACK_INTERFACE_VELOCITY)];
    let outputs = match support.track_soil_exchange {
        Exchange::Displacement => vec![port(SOIL_INTERFACE_DISPLACEMENT), port(SOIL_INTERFACE_VELOCITY)],
        Exchange::Robin => vec![port(SOIL_INTERFACE_LOAD)],
    }
    .into_iter()
    .chain([PortSpec { name: SOIL_DEVIATOR_STRESS.into(), len: ne, points: centroids, areas: vec![], cells: Some(cells(mesh)), support_areas: vec![] }])
    .collect();
    (inputs, outputs)
}

/// The mesh's elements as the protocol's cells: what the settlement node sums over depth and
/// the results' mesh files draw.
pub fn cells(mesh: &Mesh) -> Cells {
    let ne = mesh.elements.len();
    Cells {
        heights: (0..ne).map(|e| mesh.element_height(e)).collect(),
        layer: mesh.zones.iter().map(|&z| zone_index(z)).collect(),
        layers: Zone::ALL.iter().map(|z| z.as_str().to_string()).collect(),
        column: mesh.column.clone(),
        columns: mesh.column_xy.clone(),
        mixed: mesh
            .mixed
            .iter()
            .map(|(e, f)| MixedCell { cell: *e as u32, layers: f.iter().map(|(z, _)| zone_index(*z)).collect(), fractions: f.iter().map(|p| p.1).collect() })
            .collect(),
        nodes: mesh.nodes.clone(),
        hexahedra: mesh.elements.iter().map(|e| e.map(|n| n as u32)).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuum::mesh::Geometry;

    /// The cells' corners are the mesh's elements: their mean is each cell's centroid, corner
    /// i + 4 lies under corner i by the cell's height, and the layers are the elements' zones.
    #[test]
    fn the_cells_carry_the_mesh_the_report_draws() {
        let mesh = Mesh::new(&Geometry { x_min: 0.0, x_max: 6.0, element_x: 2.0, ..Default::default() });
        let c = cells(&mesh);
        assert_eq!(c.hexahedra.len(), mesh.elements.len());
        assert_eq!(c.nodes, mesh.nodes);
        for e in 0..mesh.elements.len() {
            let x: [[f64; 3]; 8] = c.hexahedra[e].map(|n| c.nodes[n as usize]);
            assert_eq!(x, mesh.element_coordinates(e));
            for i in 0..4 {
                let (top, bottom) = (x[i], x[i + 4]);
                assert!((top[0] - bottom[0]).abs() < 1e-12 && bottom[2] > top[2], "cell {e}, corner {i}");
            }
            let mean = |r: std::ops::Range<usize>| x[r].iter().map(|p| p[2]).sum::<f64>() / 4.0;
            assert!((mean(4..8) - mean(0..4) - c.heights[e]).abs() < 1e-12);
            assert_eq!(c.layers[c.layer[e] as usize], mesh.zones[e].as_str());
        }
    }
}
