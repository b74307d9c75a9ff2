//! The soil's mass, stiffness and damping: 8-node hexahedra of the zones' materials (lumped
//! mass, Rayleigh damping), the element stress operators `D B` at the centroids (Eq. 9's
//! stresses), and the absorbing boundaries ([`super::absorbing_boundary`]). An element's
//! material is its centroid's zone's, or, with `material_assignment = "gauss-points"`, each
//! Gauss point's own ([`super::mesh::MaterialAssignment`]).

use tttz_node::SolverError;
use tttz_numerics::hex8;
use tttz_numerics::sparse::{linear_combination, Csc, Triplets};

use super::absorbing_boundary::add_viscous_spring_boundaries;
use super::mesh::{gauss_point_zones, MaterialAssignment, Mesh};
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
    let g = &s.geometry;
    for (e, nodes) in mesh.elements.iter().enumerate() {
        let x = mesh.element_coordinates(e);
        // Each Gauss point's material: the element's zone, or (graded) the zone at the point.
        let mats = match g.material_assignment {
            MaterialAssignment::Centroid => [s.materials.of(mesh.zones[e]); 8],
            MaterialAssignment::GaussPoints => gauss_point_zones(g, &x).map(|(z, _)| s.materials.of(z)),
        };
        let ds = mats.map(|m| hex8::elasticity(m.youngs_modulus, m.poisson));
        let (ke, dets) = hex8::stiffness_graded(&x, &ds);
        let volume: f64 = dets.iter().sum();
        if volume <= 0.0 || dets.iter().any(|&d| d <= 0.0) {
            return Err(SolverError::config("soil.geometry", format!("soil element {e} is inverted (volume {volume} m³)")));
        }
        let dofs: [usize; 24] = std::array::from_fn(|i| 3 * nodes[i / 3] + i % 3);
        k.add_element(&dofs, &ke, 1.0);
        // The stress at the centroid, of the volume-weighted mean elasticity where the element
        // is graded.
        let (mass, d) = match g.material_assignment {
            MaterialAssignment::Centroid => (mats[0].density * volume, ds[0]),
            MaterialAssignment::GaussPoints => {
                let mut d = [[0.0; 6]; 6];
                for (dp, det) in ds.iter().zip(dets) {
                    for i in 0..6 {
                        for j in 0..6 {
                            d[i][j] += dp[i][j] * det / volume;
                        }
                    }
                }
                ((0..8).map(|p| mats[p].density * dets[p]).sum(), d)
            }
        };
        for &dof in &dofs {
            m.add(dof, dof, mass / 8.0); // lumped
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuum::mesh::{zone_at, Geometry};

    fn section(geometry: &str) -> ContinuumSection {
        toml::from_str(&format!("monitors = []\n[geometry]\nx_min = 0.0\nx_max = 8.0\nelement_x = 1.0\n{geometry}")).unwrap()
    }

    fn total_mass(a: &Assembled) -> f64 {
        // Lumped: each node's mass on each of its three DOFs.
        a.m.build().unwrap().val().iter().sum::<f64>() / 3.0
    }

    /// The zones' mass, integrated on a fine grid over the embankment's trapezoidal section
    /// plus the ground block (kg).
    fn exact_mass(s: &ContinuumSection) -> f64 {
        let g: &Geometry = &s.geometry;
        let h = g.layer_bottoms[2];
        let (nx, nz) = (4000, 2000);
        let (dx, dz) = ((g.x_max - g.x_min) / nx as f64, h / nz as f64);
        let mut mass = 0.0;
        for i in 0..nx {
            let x = g.x_min + (i as f64 + 0.5) * dx;
            for j in 0..nz {
                let z = (j as f64 + 0.5) * dz;
                let width = 2.0 * (g.top_half_width + g.slope * z);
                mass += s.materials.of(zone_at(g, x, z)).density * width * dx * dz;
            }
        }
        mass + s.materials.subsoil.density * 2.0 * g.ground_half_width * g.ground_depth * (g.x_max - g.x_min)
    }

    /// Where no zone boundary cuts an element (a vertical wedge face on an element face), the
    /// Gauss points' materials are the centroid's: the same matrices.
    #[test]
    fn graded_materials_equal_centroid_materials_without_cut_elements() {
        let vertical = "wedge_start = 4.0\nwedge_end = 4.0\n";
        let a = assemble(&section(vertical), &Mesh::new(&section(vertical).geometry)).unwrap();
        let graded = format!("{vertical}material_assignment = \"gauss-points\"\n");
        let b = assemble(&section(&graded), &Mesh::new(&section(&graded).geometry)).unwrap();
        let (ka, kb) = (a.k.build().unwrap(), b.k.build().unwrap());
        assert_eq!(ka.val(), kb.val());
        let (ma, mb) = (a.m.build().unwrap(), b.m.build().unwrap());
        assert!(ma.val().iter().zip(mb.val()).all(|(x, y)| (x - y).abs() <= 1e-12 * x.abs()));
    }

    /// With the wedge's sloped face through the elements, the graded model's mass is the zones'
    /// own to within the Gauss points' eighths, and its stiffness lies between the centroid
    /// staircase's and the all-gravel block's in the cut elements.
    #[test]
    fn graded_materials_follow_the_sloped_wedge() {
        let sloped = "wedge_start = 1.0\nwedge_end = 5.0\n";
        let graded = format!("{sloped}material_assignment = \"gauss-points\"\n");
        let (sc, sg) = (section(sloped), section(&graded));
        let mesh = Mesh::new(&sc.geometry);
        let exact = exact_mass(&sc);
        let (mc, mg) = (total_mass(&assemble(&sc, &mesh).unwrap()), total_mass(&assemble(&sg, &mesh).unwrap()));
        println!("mass: exact {exact:.6e}, centroid {mc:.6e} ({:+.3}%), Gauss points {mg:.6e} ({:+.3}%)", 100.0 * (mc / exact - 1.0), 100.0 * (mg / exact - 1.0));
        assert!((mg / exact - 1.0).abs() < 5e-4, "graded mass {mg} vs {exact}");
        // A cut element: part gravel, part body, so its mean elasticity lies strictly between.
        let a = assemble(&sg, &mesh).unwrap();
        let d_gravel = hex8::elasticity(sc.materials.gravel.youngs_modulus, sc.materials.gravel.poisson);
        let d_body = hex8::elasticity(sc.materials.body.youngs_modulus, sc.materials.body.poisson);
        let cut = (0..mesh.elements.len())
            .find(|&e| {
                let x = mesh.element_coordinates(e);
                let zones: Vec<_> = hex8::GAUSS_POINTS.iter().map(|&p| { let q = hex8::point(&x, p); zone_at(&sc.geometry, q[0], q[2]) }).collect();
                zones.contains(&crate::continuum::mesh::Zone::Gravel) && zones.contains(&crate::continuum::mesh::Zone::Body)
            })
            .expect("the sloped face cuts an element of the body");
        let (b, _) = hex8::strain_matrix(&mesh.element_coordinates(cut), [0.0; 3]);
        // D B's zz row against the pure materials' on the same B.
        let zz = |d: &[[f64; 6]; 6]| (0..24).map(|c| (0..6).map(|j| d[2][j] * b[j][c]).sum::<f64>().abs()).sum::<f64>();
        let graded_zz: f64 = a.stress_operators[cut][2].iter().map(|v| v.abs()).sum();
        assert!(zz(&d_body) < graded_zz && graded_zz < zz(&d_gravel), "{} < {graded_zz} < {}", zz(&d_body), zz(&d_gravel));
    }
}
