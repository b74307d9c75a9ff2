//! The transition-zone mesh: an embankment of trapezoidal cross-section (top width, side slope)
//! on a ground block, extruded along the track, in 8-node hexahedra. Coordinates: x along the
//! track, y lateral (positive right), z downward from the embankment top.
//!
//! The cross-section is a mapped mesh: embankment nodes at `y = s (b0 + slope z)` for evenly
//! spaced `s ∈ [-1, 1]`, ground nodes continuing the embankment base outwards to `±W`. Zones
//! (paper section 2, Fig. 2; Table A.4) are assigned by element centroid: abutment for x below
//! `abutment_end`, the graded-gravel wedge (an inverted trapezoid: from `wedge_start` at the
//! embankment base to `wedge_end` under the surface layer), surface layer, bottom layer of the
//! subgrade bed, subgrade body, and the subsoil below the embankment. The wedge's sloped face
//! cuts through elements, so by centroid it is a staircase of elements; with
//! [`MaterialAssignment::GaussPoints`] the stiffness and mass take each Gauss point's material
//! (the element's zone stays its centroid's; the settlement node receives its zones' volume
//! fractions, [`Mesh::mixed`], and grades its Li-Selig layers, `[settlement] cell_layers`).

use serde::{Deserialize, Serialize};
use tttz_node::{section, SolverError};
use tttz_numerics::hex8;

/// Material zones, in the order of [`Zone::ALL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Zone {
    Surface,
    BedBottom,
    Body,
    Gravel,
    Subsoil,
    Abutment,
}

impl Zone {
    pub const ALL: [Zone; 6] = [Zone::Surface, Zone::BedBottom, Zone::Body, Zone::Gravel, Zone::Subsoil, Zone::Abutment];
    pub fn as_str(self) -> &'static str {
        match self {
            Zone::Surface => "surface",
            Zone::BedBottom => "bed_bottom",
            Zone::Body => "body",
            Zone::Gravel => "gravel",
            Zone::Subsoil => "subsoil",
            Zone::Abutment => "abutment",
        }
    }
}

/// Geometry and mesh density (`[soil.geometry]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    pub x_min: f64,
    pub x_max: f64,
    /// Element length along x, m.
    pub element_x: f64,
    /// Half the embankment top width, m (Table A.4: 8.6 m wide).
    pub top_half_width: f64,
    /// Horizontal run per unit height of the side slopes (Table A.4: 1:1.5).
    pub slope: f64,
    /// Bottom depths of the surface layer, the bed bottom layer and the body, m (Table A.4:
    /// 0.4, 0.4 + 2.3, 0.4 + 2.3 + 2.7; the embankment height is the last).
    pub layer_bottoms: [f64; 3],
    /// Elements over the depth of each of those layers.
    pub layer_elements: [usize; 3],
    /// Depth of the ground block under the embankment, m, and its elements.
    pub ground_depth: f64,
    pub ground_elements: usize,
    /// Half width of the ground block, m, and elements on each side beyond the embankment base.
    pub ground_half_width: f64,
    pub ground_side_elements: usize,
    /// Elements across the embankment.
    pub elements_across: usize,
    /// x where the bridge abutment ends (the transition zone starts), m.
    pub abutment_end: f64,
    /// The gravel wedge reaches `wedge_start` at the embankment base and `wedge_end` under the
    /// surface layer (paper: transition subgrade from x = 3 to 23 m).
    pub wedge_start: f64,
    pub wedge_end: f64,
    /// Where the materials are sampled (default: each element's centroid).
    pub material_assignment: MaterialAssignment,
}

/// How an element takes its material from the zones it overlaps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaterialAssignment {
    /// The zone of the element's centroid, for the whole element: a sloped zone boundary is a
    /// staircase of whole elements.
    #[default]
    Centroid,
    /// The zone of each of its 2x2x2 Gauss points for the stiffness and the mass, so an element
    /// the wedge's face cuts is partly gravel (graded in eighths); the stress operator takes the
    /// volume-weighted mean elasticity. The element's zone stays its centroid's; the settlement
    /// node gets its zones' fractions ([`Mesh::mixed`]) and grades the Li-Selig layers alike.
    GaussPoints,
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry {
            x_min: -20.0,
            x_max: 60.0,
            element_x: 1.0,
            top_half_width: 4.3,
            slope: 1.5,
            layer_bottoms: [0.4, 2.7, 5.4],
            layer_elements: [2, 3, 3],
            ground_depth: 10.0,
            ground_elements: 5,
            ground_half_width: 20.0,
            ground_side_elements: 3,
            elements_across: 8,
            abutment_end: 0.0,
            wedge_start: 3.0,
            wedge_end: 23.0,
            material_assignment: MaterialAssignment::Centroid,
        }
    }
}

/// Sizes of a mesh, from its geometry alone (f64: a typo can ask for more than usize holds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshCounts {
    /// Cross-sections of nodes along x (elements along x + 1) and nodes in each.
    pub slices: f64,
    pub nodes_per_slice: f64,
    pub nodes: f64,
    pub elements: f64,
}

impl Geometry {
    /// What a mesh of this geometry must satisfy; errors name `prefix.<field>`.
    pub fn validate(&self, prefix: &str) -> Result<(), SolverError> {
        let f = |name: &str| format!("{prefix}.{name}");
        section::finite(f("x_min"), self.x_min)?;
        section::finite(f("x_max"), self.x_max)?;
        if !(self.x_max > self.x_min) {
            return Err(SolverError::config(f("x_max"), format!("{} m must exceed x_min ({} m)", self.x_max, self.x_min)));
        }
        section::positive(f("element_x"), self.element_x)?;
        if self.element_x > self.x_max - self.x_min {
            return Err(SolverError::config(f("element_x"), format!("{} m is longer than the model ({} m)", self.element_x, self.x_max - self.x_min)));
        }
        section::positive(f("top_half_width"), self.top_half_width)?;
        section::non_negative(f("slope"), self.slope)?;
        let [a, b, c] = self.layer_bottoms;
        section::positive(f("layer_bottoms[0]"), a)?;
        if !(b > a && c > b && c.is_finite()) {
            return Err(SolverError::config(f("layer_bottoms"), format!("{:?} m must increase with depth (surface layer, bed bottom, body)", self.layer_bottoms)));
        }
        for (i, n) in self.layer_elements.iter().enumerate() {
            section::count(f(&format!("layer_elements[{i}]")), *n, 1000)?;
        }
        section::positive(f("ground_depth"), self.ground_depth)?;
        section::count(f("ground_elements"), self.ground_elements, 1000)?;
        section::count(f("ground_side_elements"), self.ground_side_elements, 1000)?;
        section::count(f("elements_across"), self.elements_across, 1_000_000)?;
        if self.elements_across < 2 {
            return Err(SolverError::config(f("elements_across"), "needs 2 or more elements across the embankment"));
        }
        let base = self.top_half_width + self.slope * c;
        if !(self.ground_half_width > base && self.ground_half_width.is_finite()) {
            return Err(SolverError::config(f("ground_half_width"), format!("{} m must exceed the embankment's half base width ({base} m)", self.ground_half_width)));
        }
        // The zones nest: abutment, then the wedge, inside the model.
        for name in ["abutment_end", "wedge_start", "wedge_end"] {
            let x = match name {
                "abutment_end" => self.abutment_end,
                "wedge_start" => self.wedge_start,
                _ => self.wedge_end,
            };
            section::inside(f(name), x, self.x_min, self.x_max, "soil model")?;
        }
        if self.wedge_start < self.abutment_end {
            return Err(SolverError::config(f("wedge_start"), format!("{} m: the wedge starts before the abutment ends ({} m)", self.wedge_start, self.abutment_end)));
        }
        if self.wedge_end < self.wedge_start {
            return Err(SolverError::config(f("wedge_end"), format!("{} m: the wedge ends before it starts ({} m); it widens from wedge_start at the embankment base to wedge_end under the surface layer (equal: a vertical face; both at abutment_end: no wedge)", self.wedge_end, self.wedge_start)));
        }
        Ok(())
    }

    /// Nodes and elements of the mesh [`Mesh::new`] builds (the same counts, without building).
    pub fn counts(&self) -> MeshCounts {
        let nx = ((self.x_max - self.x_min) / self.element_x).ceil().max(1.0);
        let (ne, ns) = (self.elements_across as f64, self.ground_side_elements as f64);
        let layers = self.layer_elements.iter().sum::<usize>() as f64;
        let ground = self.ground_elements as f64;
        let nodes_per_slice = layers * (ne + 1.0) + (ground + 1.0) * (ne + 2.0 * ns + 1.0);
        let elements_per_slice = layers * ne + ground * (ne + 2.0 * ns);
        MeshCounts { slices: nx + 1.0, nodes_per_slice, nodes: (nx + 1.0) * nodes_per_slice, elements: nx * elements_per_slice }
    }
}

/// A boundary face of the truncated domain: its four nodes, area and outward axis.
#[derive(Debug, Clone)]
pub struct BoundaryFace {
    pub nodes: [usize; 4],
    pub area: f64,
    /// 0 (x), 1 (y) or 2 (z): the normal direction.
    pub axis: usize,
    pub element: usize,
}

#[derive(Debug, Clone)]
pub struct Mesh {
    pub nodes: Vec<[f64; 3]>,
    pub elements: Vec<[usize; 8]>,
    pub zones: Vec<Zone>,
    pub boundary: Vec<BoundaryFace>,
    /// Each element's surface column (the settlement node sums strain times height over a
    /// column, Eq. 10a): the columns under the embankment top follow the element rows down
    /// through the embankment into the ground; the ground beside the embankment has its own.
    pub column: Vec<u32>,
    /// (x, y) of each column at its surface, m.
    pub column_xy: Vec<[f64; 2]>,
    /// With [`MaterialAssignment::GaussPoints`]: the elements whose Gauss points lie in more
    /// than one zone, each with its zones' volume fractions (by the points' Jacobian
    /// determinants, the weights the stiffness and mass integrate with), for the settlement's
    /// graded layers; empty by centroid.
    pub mixed: Vec<(usize, Vec<(Zone, f64)>)>,
    /// Top-surface node rows: for each x plane, the node ids across the embankment top.
    top_rows: Vec<Vec<usize>>,
    xs: Vec<f64>,
    top_ys: Vec<f64>,
}

fn levels(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..=n).map(|i| a + (b - a) * i as f64 / n as f64).collect()
}

impl Mesh {
    pub fn new(g: &Geometry) -> Self {
        let h = g.layer_bottoms[2];
        // Depth levels of the embankment (to h) and of the ground (from h).
        let mut ze = vec![0.0];
        let mut top = 0.0;
        for (bottom, n) in g.layer_bottoms.iter().zip(g.layer_elements) {
            ze.extend(levels(top, *bottom, n).into_iter().skip(1));
            top = *bottom;
        }
        let zg = levels(h, h + g.ground_depth, g.ground_elements);
        let ne = g.elements_across;
        let ns = g.ground_side_elements;
        let base = g.top_half_width + g.slope * h;
        let s: Vec<f64> = levels(-1.0, 1.0, ne);
        // Cross-section nodes: embankment rows above the base, then ground rows.
        let mut cs: Vec<[f64; 2]> = Vec::new();
        let mut emb_rows: Vec<Vec<usize>> = Vec::new();
        for &z in &ze[..ze.len() - 1] {
            let half = g.top_half_width + g.slope * z;
            emb_rows.push(s.iter().map(|si| {
                cs.push([si * half, z]);
                cs.len() - 1
            }).collect());
        }
        let mut ground_y: Vec<f64> = levels(-g.ground_half_width, -base, ns);
        ground_y.extend(s.iter().skip(1).map(|si| si * base));
        ground_y.extend(levels(base, g.ground_half_width, ns).into_iter().skip(1));
        let mut ground_rows: Vec<Vec<usize>> = Vec::new();
        for &z in &zg {
            ground_rows.push(ground_y.iter().map(|&y| {
                cs.push([y, z]);
                cs.len() - 1
            }).collect());
        }
        // The embankment's base row is the middle of the ground's top row.
        emb_rows.push(ground_rows[0][ns..=ns + ne].to_vec());
        // Cross-section quads: (corner a, b, c, d) = (j,k), (j+1,k), (j+1,k+1), (j,k+1).
        let mut quads: Vec<[usize; 4]> = Vec::new();
        for rows in [&emb_rows, &ground_rows] {
            for k in 0..rows.len() - 1 {
                for j in 0..rows[k].len() - 1 {
                    quads.push([rows[k][j], rows[k][j + 1], rows[k + 1][j + 1], rows[k + 1][j]]);
                }
            }
        }
        let nx = ((g.x_max - g.x_min) / g.element_x).ceil().max(1.0) as usize;
        let xs = levels(g.x_min, g.x_max, nx);
        let ncs = cs.len();
        let nodes: Vec<[f64; 3]> = xs.iter().flat_map(|&x| cs.iter().map(move |p| [x, p[0], p[1]])).collect();
        let id = |ix: usize, c: usize| ix * ncs + c;
        let mut elements = Vec::new();
        let mut zones = Vec::new();
        let mut boundary = Vec::new();
        let ground_quads_start = (emb_rows.len() - 1) * ne;
        let ground_cols = ground_y.len() - 1;
        let columns_per_slice = ne + 2 * ns;
        let mut column = Vec::new();
        let mut column_xy = Vec::new();
        for ix in 0..nx {
            let xc = 0.5 * (xs[ix] + xs[ix + 1]);
            for j in 0..ne {
                column_xy.push([xc, 0.5 * (s[j] + s[j + 1]) * g.top_half_width]);
            }
            for jg in (0..ns).chain(ns + ne..ground_cols) {
                column_xy.push([xc, 0.5 * (ground_y[jg] + ground_y[jg + 1])]);
            }
        }
        for ix in 0..nx {
            for (q, [a, b, c, d]) in quads.iter().copied().enumerate() {
                let e = [id(ix, a), id(ix + 1, a), id(ix + 1, b), id(ix, b), id(ix, d), id(ix + 1, d), id(ix + 1, c), id(ix, c)];
                let centroid: [f64; 3] = std::array::from_fn(|k| e.iter().map(|&n| nodes[n][k]).sum::<f64>() / 8.0);
                let zone = zone_at(g, centroid[0], centroid[2]);
                let el = elements.len();
                elements.push(e);
                zones.push(zone);
                let col = if q < ground_quads_start {
                    q % ne
                } else {
                    let jg = (q - ground_quads_start) % ground_cols;
                    if jg < ns { ne + jg } else if jg < ns + ne { jg - ns } else { jg }
                };
                column.push((ix * columns_per_slice + col) as u32);
                let face_area = |p: [usize; 4]| quad_area(&nodes, p);
                if ix == 0 {
                    let f = [e[0], e[3], e[7], e[4]];
                    boundary.push(BoundaryFace { nodes: f, area: face_area(f), axis: 0, element: el });
                }
                if ix + 1 == nx {
                    let f = [e[1], e[2], e[6], e[5]];
                    boundary.push(BoundaryFace { nodes: f, area: face_area(f), axis: 0, element: el });
                }
                if q >= ground_quads_start {
                    let gq = q - ground_quads_start;
                    let (k, j) = (gq / ground_cols, gq % ground_cols);
                    if k + 1 == g.ground_elements {
                        let f = [e[4], e[5], e[6], e[7]];
                        boundary.push(BoundaryFace { nodes: f, area: face_area(f), axis: 2, element: el });
                    }
                    if j == 0 {
                        let f = [e[0], e[1], e[5], e[4]];
                        boundary.push(BoundaryFace { nodes: f, area: face_area(f), axis: 1, element: el });
                    }
                    if j + 1 == ground_cols {
                        let f = [e[3], e[2], e[6], e[7]];
                        boundary.push(BoundaryFace { nodes: f, area: face_area(f), axis: 1, element: el });
                    }
                }
            }
        }
        let top_rows = (0..=nx).map(|ix| emb_rows[0].iter().map(|&c| id(ix, c)).collect()).collect();
        let top_ys = s.iter().map(|si| si * g.top_half_width).collect();
        let mut mesh = Mesh { nodes, elements, zones, boundary, column, column_xy, mixed: Vec::new(), top_rows, xs, top_ys };
        if g.material_assignment == MaterialAssignment::GaussPoints {
            mesh.mixed = (0..mesh.elements.len()).filter_map(|e| mixed_zones(&gauss_point_zones(g, &mesh.element_coordinates(e))).map(|f| (e, f))).collect();
        }
        mesh
    }

    /// Height of element `e` (mean depth of its bottom face minus that of its top face), m.
    pub fn element_height(&self, e: usize) -> f64 {
        let x = self.element_coordinates(e);
        let mean = |r: std::ops::Range<usize>| x[r].iter().map(|p| p[2]).sum::<f64>() / 4.0;
        (mean(4..8) - mean(0..4)).abs()
    }

    /// The DOFs ordered along the track (`order[new] = old`): by the x of their node, then
    /// by node and axis. Each DOF then couples only to DOFs within about one cross-section of
    /// it, a band one section wide ([`super::section::ContinuumSection::ordering`]).
    pub fn along_track_order(&self) -> Vec<usize> {
        let mut nodes: Vec<usize> = (0..self.nodes.len()).collect();
        nodes.sort_by(|&a, &b| self.nodes[a][0].total_cmp(&self.nodes[b][0]).then(a.cmp(&b)));
        nodes.iter().flat_map(|&n| (0..3).map(move |axis| 3 * n + axis)).collect()
    }

    /// Bilinear weights of the top-surface nodes at `(x, y)`, for the z DOF: `[(node, w); 4]`.
    pub fn surface_weights(&self, x: f64, y: f64) -> Option<[(usize, f64); 4]> {
        let find = |v: &[f64], p: f64| -> Option<(usize, f64)> {
            if p < v[0] - 1e-9 || p > v[v.len() - 1] + 1e-9 {
                return None;
            }
            let i = v.partition_point(|&a| a <= p).saturating_sub(1).min(v.len() - 2);
            Some((i, ((p - v[i]) / (v[i + 1] - v[i])).clamp(0.0, 1.0)))
        };
        let (ix, sx) = find(&self.xs, x)?;
        let (jy, sy) = find(&self.top_ys, y)?;
        let row = |i: usize| &self.top_rows[i];
        Some([
            (row(ix)[jy], (1.0 - sx) * (1.0 - sy)),
            (row(ix + 1)[jy], sx * (1.0 - sy)),
            (row(ix + 1)[jy + 1], sx * sy),
            (row(ix)[jy + 1], (1.0 - sx) * sy),
        ])
    }

    pub fn element_coordinates(&self, e: usize) -> [[f64; 3]; 8] {
        self.elements[e].map(|n| self.nodes[n])
    }
}

fn quad_area(nodes: &[[f64; 3]], p: [usize; 4]) -> f64 {
    let v = |a: usize, b: usize| -> [f64; 3] { std::array::from_fn(|k| nodes[p[b]][k] - nodes[p[a]][k]) };
    let cross = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let norm = |c: [f64; 3]| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    0.5 * (norm(cross(v(0, 1), v(0, 2))) + norm(cross(v(0, 2), v(0, 3))))
}

/// The zone of each Gauss point of an element with corners `x` and the point's volume (its
/// Jacobian determinant), m³: what the graded assignment samples.
pub fn gauss_point_zones(g: &Geometry, x: &[[f64; 3]; 8]) -> [(Zone, f64); 8] {
    hex8::GAUSS_POINTS.map(|p| {
        let at = hex8::point(x, p);
        (zone_at(g, at[0], at[2]), hex8::strain_matrix(x, p).1)
    })
}

/// The zones' volume fractions of an element from its Gauss points, in the order of
/// [`Zone::ALL`]; None if all its points lie in one zone.
fn mixed_zones(points: &[(Zone, f64); 8]) -> Option<Vec<(Zone, f64)>> {
    if points.iter().all(|p| p.0 == points[0].0) {
        return None;
    }
    let volume: f64 = points.iter().map(|p| p.1).sum();
    Some(Zone::ALL.iter().filter_map(|&z| {
        let v: f64 = points.iter().filter(|p| p.0 == z).map(|p| p.1).sum();
        (v > 0.0).then(|| (z, v / volume))
    }).collect())
}

/// The zone of a point of the embankment or ground.
pub fn zone_at(g: &Geometry, x: f64, z: f64) -> Zone {
    let [surface, bed, h] = g.layer_bottoms;
    if z > h {
        return Zone::Subsoil;
    }
    if x < g.abutment_end {
        return Zone::Abutment;
    }
    if z < surface {
        return Zone::Surface;
    }
    // The wedge boundary runs from (wedge_end, surface) down to (wedge_start, h).
    let reach = g.wedge_end - (g.wedge_end - g.wedge_start) * (z - surface) / (h - surface);
    if x < reach {
        return Zone::Gravel;
    }
    if z < bed { Zone::BedBottom } else { Zone::Body }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_volume_zones_and_surface_interpolation() {
        let g = Geometry { x_min: 0.0, x_max: 10.0, element_x: 2.0, ..Default::default() };
        let m = Mesh::new(&g);
        // Volume: trapezoidal embankment plus ground block, times length.
        let h = 5.4;
        let emb = (2.0 * 4.3 + 2.0 * (4.3 + 1.5 * h)) / 2.0 * h;
        let ground = 2.0 * 20.0 * 10.0;
        let volume: f64 = (0..m.elements.len())
            .map(|e| tttz_numerics::hex8::stiffness(&m.element_coordinates(e), &tttz_numerics::hex8::elasticity(1e7, 0.3)).1)
            .sum();
        assert!((volume - (emb + ground) * 10.0).abs() < 1e-6 * volume, "volume {volume}");
        // Columns for the settlement's summation over depth: every element has one; a column
        // under the embankment top runs through embankment and ground (5.4 + 10 m), one beside
        // the embankment through the ground only; the columns' (x, y) lie on the elements'.
        let mut depth = vec![0.0; m.column_xy.len()];
        for e in 0..m.elements.len() {
            depth[m.column[e] as usize] += m.element_height(e);
        }
        for (c, d) in depth.iter().enumerate() {
            let full = if m.column_xy[c][1].abs() < 4.3 { h + 10.0 } else { 10.0 };
            assert!((d - full).abs() < 1e-9, "column {c} at {:?} is {d} m deep", m.column_xy[c]);
        }
        assert_eq!(zone_at(&g, -1.0, 1.0), Zone::Abutment);
        assert_eq!(zone_at(&g, 1.0, 0.2), Zone::Surface);
        assert_eq!(zone_at(&g, 2.0, 5.0), Zone::Gravel);
        assert_eq!(zone_at(&g, 20.0, 1.0), Zone::Gravel);
        assert_eq!(zone_at(&g, 20.0, 3.0), Zone::Body);
        assert_eq!(zone_at(&g, 30.0, 1.0), Zone::BedBottom);
        assert_eq!(zone_at(&g, 30.0, 8.0), Zone::Subsoil);
        // Surface weights sum to one and reproduce the node at a node.
        let w = m.surface_weights(3.3, 0.7).unwrap();
        assert!((w.iter().map(|p| p.1).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(m.surface_weights(3.0, 9.0).is_none());
        // Boundary faces cover the two ends, the bottom and the sides of the ground.
        let bottom: f64 = m.boundary.iter().filter(|f| f.axis == 2).map(|f| f.area).sum();
        assert!((bottom - 40.0 * 10.0).abs() < 1e-6);
        // The counts from the geometry alone are the mesh's.
        let c = g.counts();
        assert_eq!((c.nodes as usize, c.elements as usize), (m.nodes.len(), m.elements.len()));
        assert!(m.mixed.is_empty(), "by centroid no element is mixed");
    }

    /// The graded assignment's zone fractions: positive, summing to 1, only where the wedge's
    /// face (or another zone boundary) cuts an element, and the wedge's gravel volume they give
    /// is closer to the exact one than the centroids' staircase.
    #[test]
    fn graded_fractions_measure_the_wedge() {
        let g = Geometry { x_min: -5.0, x_max: 30.0, element_x: 1.0, material_assignment: MaterialAssignment::GaussPoints, ..Default::default() };
        let m = Mesh::new(&g);
        assert!(!m.mixed.is_empty());
        let volume = |e: usize| -> f64 { gauss_point_zones(&g, &m.element_coordinates(e)).iter().map(|p| p.1).sum() };
        let mut fraction = vec![None; m.elements.len()];
        for (e, f) in &m.mixed {
            assert!(f.len() >= 2 && f.iter().all(|p| p.1 > 0.0), "element {e}: {f:?}");
            assert!((f.iter().map(|p| p.1).sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(f.iter().any(|p| p.0 == m.zones[*e]) || f.len() > 1);
            fraction[*e] = Some(f.iter().find(|p| p.0 == Zone::Gravel).map_or(0.0, |p| p.1));
        }
        let (mut graded, mut centroid) = (0.0, 0.0);
        for e in 0..m.elements.len() {
            let whole = if m.zones[e] == Zone::Gravel { 1.0 } else { 0.0 };
            centroid += whole * volume(e);
            graded += fraction[e].unwrap_or(whole) * volume(e);
        }
        // Exact: ∫ reach(z) · 2 (b0 + slope z) dz from the surface layer's bottom to the base.
        let ([s0, _, h], (x0, x1)) = (g.layer_bottoms, (g.wedge_start, g.wedge_end));
        let n = 100_000;
        let exact: f64 = (0..n)
            .map(|i| {
                let z = s0 + (h - s0) * (i as f64 + 0.5) / n as f64;
                let reach = x1 - (x1 - x0) * (z - s0) / (h - s0);
                (reach - g.abutment_end) * 2.0 * (g.top_half_width + g.slope * z) * (h - s0) / n as f64
            })
            .sum();
        let (eg, ec) = ((graded - exact).abs() / exact, (centroid - exact).abs() / exact);
        assert!(eg < 0.01 && eg < ec, "gravel volume graded {graded:.2} ({eg:.2e}), by centroid {centroid:.2} ({ec:.2e}), exact {exact:.2} m³");
    }
}
