//! The soil's mass, stiffness and damping: 8-node hexahedra of the zones' materials (lumped
//! mass, Rayleigh damping), the element stress operators `D B` at the centroids (Eq. 9's
//! stresses), and the absorbing boundaries ([`super::absorbing_boundary`]).

use tttz_node::SolverError;
use tttz_numerics::hex8;
use tttz_numerics::sparse::{linear_combination, Csc, Triplets};

use super::absorbing_boundary::add_viscous_spring_boundaries;
use super::mesh::Mesh;
use super::section::ContinuumSection;

/// The assembled system, before the track's support springs. The damping is
/// `C = alpha M + beta K + c_rest` ([`Assembled::damping`]), so it is never assembled apart
/// (on the paper-size mesh its triplets alone would take 3.2 GB).
pub struct Assembled {
    pub m: Triplets,
    pub k: Triplets,
    /// What the boundaries (and later the supports) add to `C` beyond `alpha M + beta K`
    /// (their springs are in `K` too): the increment load's fast path
    /// (`SparseNewmark::set_rayleigh_damping`).
    pub c_rest: Triplets,
    /// Per element, `D B` at its centroid (6 x 24): the stress of its nodal displacements.
    pub stress_operators: Vec<Box<[[f64; 24]; 6]>>,
}

pub fn assemble(s: &ContinuumSection, mesh: &Mesh) -> Result<Assembled, SolverError> {
    let n = 3 * mesh.nodes.len();
    let (mut m, mut k) = (Triplets::new(n), Triplets::new(n));
    let mut stress_operators = Vec::with_capacity(mesh.elements.len());
    for (e, nodes) in mesh.elements.iter().enumerate() {
        let mat = s.materials.of(mesh.zones[e]);
        let d = hex8::elasticity(mat.youngs_modulus, mat.poisson);
        let x = mesh.element_coordinates(e);
        let (ke, volume) = hex8::stiffness(&x, &d);
        if volume <= 0.0 {
            return Err(SolverError::config("soil.geometry", format!("soil element {e} is inverted (volume {volume} m³)")));
        }
        let dofs: [usize; 24] = std::array::from_fn(|i| 3 * nodes[i / 3] + i % 3);
        k.add_element(&dofs, &ke, 1.0);
        for &dof in &dofs {
            m.add(dof, dof, mat.density * volume / 8.0); // lumped
        }
        let (b, _) = hex8::strain_matrix(&x, [0.0; 3]);
        let mut db = Box::new([[0.0; 24]; 6]);
        for i in 0..6 {
            for col in 0..24 {
                db[i][col] = (0..6).map(|j| d[i][j] * b[j][col]).sum();
            }
        }
        stress_operators.push(db);
    }
    let mut c_rest = Triplets::new(n);
    add_viscous_spring_boundaries(s, mesh, &mut k, &mut c_rest);
    Ok(Assembled { m, k, c_rest, stress_operators })
}

/// `C = alpha M + beta K + c_rest`.
pub fn damping(s: &ContinuumSection, m: &Csc, k: &Csc, c_rest: &Csc) -> Csc {
    linear_combination(&[(m, s.rayleigh_alpha), (k, s.rayleigh_beta), (c_rest, 1.0)])
}
