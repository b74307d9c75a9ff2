//! Viscous-spring absorbing boundaries on the truncated sides and bottom (Liu Jingbo et al.
//! 2006): per area a spring `alpha G / R` and a dashpot `rho c_p` (normal) or `rho c_s`
//! (tangential), `R` the depth of the model, `alpha` from `boundary_alpha_normal` and
//! `boundary_alpha_tangential`.

use tttz_numerics::sparse::Triplets;

use super::mesh::Mesh;
use super::section::ContinuumSection;

/// Springs into `k`, and into `c_rest` the dashpots less the Rayleigh form `beta K` of the
/// springs (the damping is `alpha M + beta K + c_rest`).
pub fn add_viscous_spring_boundaries(s: &ContinuumSection, mesh: &Mesh, k: &mut Triplets, c_rest: &mut Triplets) {
    let g = &s.geometry;
    let r = g.layer_bottoms[2] + g.ground_depth;
    for f in &mesh.boundary {
        let mat = s.materials.of(mesh.zones[f.element]);
        let shear = mat.youngs_modulus / (2.0 * (1.0 + mat.poisson));
        let lambda = mat.youngs_modulus * mat.poisson / ((1.0 + mat.poisson) * (1.0 - 2.0 * mat.poisson));
        let (cp, cs) = (((lambda + 2.0 * shear) / mat.density).sqrt(), (shear / mat.density).sqrt());
        let a = f.area / 4.0;
        for &node in &f.nodes {
            for axis in 0..3 {
                let normal = axis == f.axis;
                let kb = if normal { s.boundary_alpha_normal } else { s.boundary_alpha_tangential } * shear / r;
                let cb = mat.density * if normal { cp } else { cs };
                k.add(3 * node + axis, 3 * node + axis, kb * a);
                c_rest.add(3 * node + axis, 3 * node + axis, cb * a - s.rayleigh_beta * kb * a);
            }
        }
    }
}
