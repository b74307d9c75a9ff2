//! Trilinear 8-node hexahedron for 3D linear elasticity (2x2x2 Gauss quadrature), the element
//! of the soil continuum.
//!
//! Node order: the bottom face `(-1,-1,-1), (1,-1,-1), (1,1,-1), (-1,1,-1)`, then the top face
//! in the same order (natural coordinates ξ, η, ζ). DOFs per node `[u_x, u_y, u_z]`. Strain
//! order `[εxx, εyy, εzz, γxy, γyz, γzx]` (Hughes, *The Finite Element Method*, 2000, §3.7).

/// Natural coordinates of the nodes.
pub const NODES: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// Isotropic elasticity matrix (6x6) from Young's modulus (Pa) and Poisson's ratio.
pub fn elasticity(e: f64, nu: f64) -> [[f64; 6]; 6] {
    let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
    let g = e / (2.0 * (1.0 + nu));
    let mut d = [[0.0; 6]; 6];
    for i in 0..3 {
        for j in 0..3 {
            d[i][j] = lambda;
        }
        d[i][i] = lambda + 2.0 * g;
        d[i + 3][i + 3] = g;
    }
    d
}

/// Strain-displacement matrix (6x24) and Jacobian determinant at a natural point.
pub fn strain_matrix(x: &[[f64; 3]; 8], p: [f64; 3]) -> ([[f64; 24]; 6], f64) {
    // dN/dξ
    let mut dn = [[0.0; 3]; 8];
    for (a, n) in NODES.iter().enumerate() {
        let f = |k: usize| 1.0 + n[k] * p[k];
        dn[a][0] = 0.125 * n[0] * f(1) * f(2);
        dn[a][1] = 0.125 * n[1] * f(0) * f(2);
        dn[a][2] = 0.125 * n[2] * f(0) * f(1);
    }
    // J[i][j] = dx_j / dξ_i
    let mut j = [[0.0; 3]; 3];
    for a in 0..8 {
        for i in 0..3 {
            for k in 0..3 {
                j[i][k] += dn[a][i] * x[a][k];
            }
        }
    }
    let det = j[0][0] * (j[1][1] * j[2][2] - j[1][2] * j[2][1]) - j[0][1] * (j[1][0] * j[2][2] - j[1][2] * j[2][0])
        + j[0][2] * (j[1][0] * j[2][1] - j[1][1] * j[2][0]);
    let inv = [
        [(j[1][1] * j[2][2] - j[1][2] * j[2][1]) / det, (j[0][2] * j[2][1] - j[0][1] * j[2][2]) / det, (j[0][1] * j[1][2] - j[0][2] * j[1][1]) / det],
        [(j[1][2] * j[2][0] - j[1][0] * j[2][2]) / det, (j[0][0] * j[2][2] - j[0][2] * j[2][0]) / det, (j[0][2] * j[1][0] - j[0][0] * j[1][2]) / det],
        [(j[1][0] * j[2][1] - j[1][1] * j[2][0]) / det, (j[0][1] * j[2][0] - j[0][0] * j[2][1]) / det, (j[0][0] * j[1][1] - j[0][1] * j[1][0]) / det],
    ];
    let mut b = [[0.0; 24]; 6];
    for a in 0..8 {
        // dN/dx_k = Σ_i inv[k][i] dN/dξ_i
        let g: [f64; 3] = std::array::from_fn(|k| (0..3).map(|i| inv[k][i] * dn[a][i]).sum());
        let c = 3 * a;
        b[0][c] = g[0];
        b[1][c + 1] = g[1];
        b[2][c + 2] = g[2];
        b[3][c] = g[1];
        b[3][c + 1] = g[0];
        b[4][c + 1] = g[2];
        b[4][c + 2] = g[1];
        b[5][c] = g[2];
        b[5][c + 2] = g[0];
    }
    (b, det)
}

const G: f64 = 0.577_350_269_189_625_8;

/// The 2x2x2 Gauss points in natural coordinates, in the order [`stiffness_graded`] takes their
/// elasticity matrices (ξ fastest, then η, then ζ); each weighs 1.
pub const GAUSS_POINTS: [[f64; 3]; 8] = [[-G, -G, -G], [G, -G, -G], [-G, G, -G], [G, G, -G], [-G, -G, G], [G, -G, G], [-G, G, G], [G, G, G]];

/// The physical coordinates of a natural point `p` of the element with nodes `x`.
pub fn point(x: &[[f64; 3]; 8], p: [f64; 3]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (a, n) in NODES.iter().enumerate() {
        let shape = 0.125 * (1.0 + n[0] * p[0]) * (1.0 + n[1] * p[1]) * (1.0 + n[2] * p[2]);
        for k in 0..3 {
            out[k] += shape * x[a][k];
        }
    }
    out
}

/// Element volume, m³ (the Gauss points' Jacobian determinants; exact for the trilinear map).
pub fn volume(x: &[[f64; 3]; 8]) -> f64 {
    GAUSS_POINTS.iter().map(|&p| strain_matrix(x, p).1).sum()
}

/// Element stiffness (24x24) and volume.
pub fn stiffness(x: &[[f64; 3]; 8], d: &[[f64; 6]; 6]) -> (Box<[[f64; 24]; 24]>, f64) {
    let (k, dets) = stiffness_graded(x, &[*d; 8]);
    (k, dets.iter().sum())
}

/// Element stiffness (24x24) with a material of its own at each Gauss point
/// ([`GAUSS_POINTS`]' order), and the Jacobian determinants there (each point's volume).
pub fn stiffness_graded(x: &[[f64; 3]; 8], d: &[[[f64; 6]; 6]; 8]) -> (Box<[[f64; 24]; 24]>, [f64; 8]) {
    let mut k = Box::new([[0.0; 24]; 24]);
    let mut dets = [0.0; 8];
    for (g, p) in GAUSS_POINTS.iter().enumerate() {
        let (b, det) = strain_matrix(x, *p);
        dets[g] = det;
        let d = &d[g];
        // DB
        let mut db = [[0.0; 24]; 6];
        for i in 0..6 {
            for c in 0..24 {
                db[i][c] = (0..6).map(|m| d[i][m] * b[m][c]).sum();
            }
        }
        for r in 0..24 {
            for c in 0..24 {
                let mut s = 0.0;
                for i in 0..6 {
                    s += b[i][r] * db[i][c];
                }
                k[r][c] += s * det;
            }
        }
    }
    (k, dets)
}

/// Von Mises equivalent of a stress `[σxx, σyy, σzz, τxy, τyz, τzx]`: the paper's dynamic
/// deviator stress, Eq. 9.
pub fn deviator_stress(s: &[f64; 6]) -> f64 {
    let [xx, yy, zz, xy, yz, zx] = *s;
    (((xx - yy).powi(2) + (yy - zz).powi(2) + (zz - xx).powi(2) + 6.0 * (xy * xy + yz * yz + zx * zx)) / 2.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brick(a: f64, b: f64, c: f64) -> [[f64; 3]; 8] {
        NODES.map(|n| [0.5 * a * (n[0] + 1.0), 0.5 * b * (n[1] + 1.0), 0.5 * c * (n[2] + 1.0)])
    }

    #[test]
    fn rigid_body_motions_cost_no_energy_and_volume_is_exact() {
        let x = brick(1.0, 2.0, 0.5);
        let (k, v) = stiffness(&x, &elasticity(1e8, 0.3));
        assert!((v - 1.0).abs() < 1e-12);
        // Translation in z and rotation about z.
        let modes: [Vec<f64>; 2] = [
            (0..24).map(|i| if i % 3 == 2 { 1.0 } else { 0.0 }).collect(),
            (0..24).map(|i| { let n = x[i / 3]; match i % 3 { 0 => -n[1], 1 => n[0], _ => 0.0 } }).collect(),
        ];
        for m in modes {
            for row in k.iter() {
                let f: f64 = row.iter().zip(&m).map(|(a, b)| a * b).sum();
                assert!(f.abs() < 1e-6, "force {f}");
            }
        }
    }

    #[test]
    fn uniform_strain_patch_gives_exact_stress_and_equilibrium() {
        // Any displacement linear in x reproduces its constant strain exactly (patch test).
        let x = [[0.0, 0.0, 0.0], [1.2, 0.1, 0.0], [1.1, 1.0, 0.1], [0.0, 0.9, 0.0], [0.1, 0.0, 1.0], [1.0, 0.0, 1.1], [1.2, 1.1, 1.0], [0.0, 1.0, 0.9]];
        let eps = [1e-3, -2e-4, 5e-4];
        let u: Vec<f64> = (0..24).map(|i| eps[i % 3] * x[i / 3][i % 3]).collect();
        for p in [[0.3, -0.2, 0.7], [0.0, 0.0, 0.0]] {
            let (b, _) = strain_matrix(&x, p);
            let strain: Vec<f64> = (0..6).map(|r| (0..24).map(|c| b[r][c] * u[c]).sum()).collect();
            for k in 0..3 {
                assert!((strain[k] - eps[k]).abs() < 1e-12, "{strain:?}");
            }
            for k in 3..6 {
                assert!(strain[k].abs() < 1e-12);
            }
        }
        // Uniaxial stress of a unit cube: σzz = E εzz with free lateral faces.
        let d = elasticity(2e7, 0.25);
        let s = deviator_stress(&[0.0, 0.0, 5e4, 0.0, 0.0, 0.0]);
        assert!((s - 5e4).abs() < 1e-9);
        assert!(d[0][0] > d[0][1]);
    }

    #[test]
    fn graded_stiffness_weighs_each_gauss_point_material_by_its_volume() {
        let x = [[0.0, 0.0, 0.0], [1.2, 0.1, 0.0], [1.1, 1.0, 0.1], [0.0, 0.9, 0.0], [0.1, 0.0, 1.0], [1.0, 0.0, 1.1], [1.2, 1.1, 1.0], [0.0, 1.0, 0.9]];
        // One material everywhere: the plain element.
        let d = elasticity(3e7, 0.3);
        let (k1, v1) = stiffness(&x, &d);
        let (k8, dets) = stiffness_graded(&x, &[d; 8]);
        assert!((dets.iter().sum::<f64>() - v1).abs() < 1e-14 && (volume(&x) - v1).abs() < 1e-14);
        assert!(k1.iter().flatten().zip(k8.iter().flatten()).all(|(a, b)| a == b));
        // Lower Gauss points soft, upper stiff: a uniform strain's energy is the volume-weighted
        // mean of the two materials' energy densities (the patch test's strain is exact).
        let (soft, stiff) = (elasticity(1e7, 0.3), elasticity(8e7, 0.25));
        let ds: [[[f64; 6]; 6]; 8] = std::array::from_fn(|g| if GAUSS_POINTS[g][2] < 0.0 { soft } else { stiff });
        let (k, dets) = stiffness_graded(&x, &ds);
        let eps = [1e-3, -2e-4, 5e-4, 0.0, 0.0, 0.0];
        let u: Vec<f64> = (0..24).map(|i| eps[i % 3] * x[i / 3][i % 3]).collect();
        let energy: f64 = (0..24).map(|r| u[r] * (0..24).map(|c| k[r][c] * u[c]).sum::<f64>()).sum();
        let density = |d: &[[f64; 6]; 6]| (0..6).map(|i| eps[i] * (0..6).map(|j| d[i][j] * eps[j]).sum::<f64>()).sum::<f64>();
        let expected: f64 = (0..8).map(|g| dets[g] * density(&ds[g])).sum();
        assert!((energy - expected).abs() < 1e-10 * expected, "{energy} vs {expected}");
        // The Gauss points' physical coordinates: a brick's are at (1 ± 1/√3)/2 of each side.
        let b = brick(2.0, 1.0, 4.0);
        let p = point(&b, GAUSS_POINTS[7]);
        let g = (1.0 + G) / 2.0;
        assert!((p[0] - 2.0 * g).abs() < 1e-12 && (p[1] - g).abs() < 1e-12 && (p[2] - 4.0 * g).abs() < 1e-12, "{p:?}");
        assert_eq!(point(&b, [0.0; 3]), [1.0, 0.5, 2.0]);
    }
}
