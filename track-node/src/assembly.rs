//! Mass, damping and stiffness of the slab track (the paper's M_TT, C̃_TT, K̃_TT plus the
//! track side of the track-soil coupling K̂_TT), assembled from element kernels.

use tttz_numerics::beam;
use tttz_numerics::double_beam::{self, DoubleBeamSection};
use tttz_numerics::gauss::{GAUSS2, GAUSS3};
use tttz_numerics::mindlin_plate::{self, PlateSection};
use tttz_numerics::sparse::Triplets;

use crate::mesh::{Beam, Member, TrackMesh};
use crate::overlap::{overlap_points, rectangle_points};
use crate::section::SlabTrackSection;
use tttz_node::interfaces::SupportInterface;

/// Where the track meets the soil: one point per baseplate node and lateral strip.
#[derive(Debug, Clone)]
pub struct SupportPoint {
    pub x: f64,
    pub y: f64,
    /// Contact area, m²: the tributary area, 0 for a void.
    pub area: f64,
    /// Tributary area, m², void or not.
    pub support_area: f64,
    /// Deflection of the baseplate at the point: `Σ weight u[dof]`.
    pub weights: Vec<(usize, f64)>,
}

pub struct Assembled {
    pub m: Triplets,
    pub c: Triplets,
    pub k: Triplets,
    /// The stiffness of the members and their connections, without the support springs.
    pub k_members: Triplets,
    pub supports: Vec<SupportPoint>,
}

/// Section properties of a rectangular concrete member rolling about x.
struct Plate {
    ei: f64,
    mass: f64,
    gj: f64,
    rotary: f64,
}

fn plate(e: f64, nu: f64, rho: f64, b: f64, t: f64) -> Plate {
    let g = e / (2.0 * (1.0 + nu));
    // St-Venant torsion constant of a thin-ish rectangle (Roark, Table 10.7).
    let j = b * t.powi(3) / 3.0 * (1.0 - 0.63 * t / b);
    Plate { ei: e * b * t.powi(3) / 12.0, mass: rho * b * t, gj: g * j, rotary: rho * (b * t.powi(3) + b.powi(3) * t) / 12.0 }
}

fn add_beam(k: &mut Triplets, m: &mut Triplets, b: &Beam, ei: f64, mass: f64, roll: Option<(f64, f64)>) {
    for e in 0..b.xs.len() - 1 {
        let l = b.xs[e + 1] - b.xs[e];
        let dofs = [b.dof(e, 0), b.dof(e, 1), b.dof(e + 1, 0), b.dof(e + 1, 1)];
        k.add_element(&dofs, &beam::stiffness(ei, l), 1.0);
        m.add_element(&dofs, &beam::consistent_mass(mass, l), 1.0);
        if let Some((gj, rotary)) = roll {
            let r = [b.dof(e, 2), b.dof(e + 1, 2)];
            k.add_element(&r, &[[1.0, -1.0], [-1.0, 1.0]], gj / l);
            m.add_element(&r, &[[2.0, 1.0], [1.0, 2.0]], rotary * l / 6.0);
        }
    }
}

/// `K += k (a - b)(a - b)ᵀ`: a spring of stiffness `k` between two interpolated points.
pub fn add_link(t: &mut Triplets, a: &[(usize, f64)], b: &[(usize, f64)], k: f64) {
    let both: Vec<(usize, f64)> = a.iter().copied().chain(b.iter().map(|&(i, w)| (i, -w))).collect();
    for &(i, wi) in &both {
        for &(j, wj) in &both {
            t.add(i, j, k * wi * wj);
        }
    }
}

/// The track's matrices. Each slab and baseplate is assembled with its own element (a beam
/// unit, or a plate unit: `mesh::Member`), so one track may mix them (`track.plate_region`).
pub fn assemble(s: &SlabTrackSection, support: &SupportInterface, mesh: &TrackMesh) -> Assembled {
    let n = mesh.dofs;
    let (mut m, mut k) = (Triplets::new(n), Triplets::new(n));
    for rail in &mesh.rails {
        add_beam(&mut k, &mut m, rail, s.rail.youngs_modulus * s.rail.second_moment, s.rail.mass_per_length, None);
    }
    let sl = plate(s.slab.youngs_modulus, s.slab.poisson, s.slab.density, s.slab.width, s.slab.thickness);
    let slab_plate = PlateSection { youngs_modulus: s.slab.youngs_modulus, poisson: s.slab.poisson, thickness: s.slab.thickness, density: s.slab.density };
    for member in &mesh.slabs {
        match member {
            Member::Beam(b) => add_beam(&mut k, &mut m, b, sl.ei, sl.mass, Some((sl.gj, sl.rotary))),
            Member::Plate(p) => {
                for ex in 0..p.xs.len() - 1 {
                    for ey in 0..p.ys.len() - 1 {
                        let (lx, ly) = (p.xs[ex + 1] - p.xs[ex], p.ys[ey + 1] - p.ys[ey]);
                        let dofs = p.element_dofs(ex, ey);
                        k.add_element(&dofs, &mindlin_plate::stiffness(&slab_plate, lx, ly), 1.0);
                        m.add_element(&dofs, &mindlin_plate::consistent_mass(&slab_plate, lx, ly), 1.0);
                    }
                }
            }
            Member::DoubleBeam(_) => unreachable!("slabs are beams or plates"),
        }
    }
    let bp = s.baseplate.clone();
    let pl = plate(bp.youngs_modulus, bp.poisson, bp.density, bp.width, bp.thickness);
    let base_section = DoubleBeamSection { youngs_modulus: bp.youngs_modulus, poisson: bp.poisson, width: bp.width, thickness: bp.thickness, density: bp.density };
    for member in &mesh.baseplates {
        match member {
            Member::Beam(b) => add_beam(&mut k, &mut m, b, pl.ei, pl.mass, Some((pl.gj, pl.rotary))),
            Member::DoubleBeam(d) => {
                for e in 0..d.xs.len() - 1 {
                    let l = d.xs[e + 1] - d.xs[e];
                    let dofs = d.element_dofs(e);
                    k.add_element(&dofs, &double_beam::stiffness(&base_section, l), 1.0);
                    m.add_element(&dofs, &double_beam::consistent_mass(&base_section, l), 1.0);
                }
            }
            Member::Plate(_) => unreachable!("baseplates are beams or double beams"),
        }
    }
    // Rayleigh damping of the members; the connections have their own dashpots.
    let mut c = Triplets::new(n);
    c.extend_scaled(&m, s.rayleigh_alpha);
    c.extend_scaled(&k, s.rayleigh_beta);

    add_fasteners(s, mesh, &mut k, &mut c);
    // Filling layer: springs per area k_sb = E/t between slab and baseplate (Eq. 7b).
    let k_sb = s.filling.youngs_modulus / s.filling.thickness;
    for slab in &mesh.slabs {
        match slab {
            // Integrated over each slab element: 3 Gauss points along x, 2 across the width
            // (exact for the roll term).
            Member::Beam(slab) => {
                for e in 0..slab.xs.len() - 1 {
                    let l = slab.xs[e + 1] - slab.xs[e];
                    for (gx, wx) in GAUSS3 {
                        let x = slab.xs[e] + gx * l;
                        let Some(base) = mesh.baseplate_at(x) else { continue };
                        for (gy, wy) in GAUSS2 {
                            let y = (gy - 0.5) * s.slab.width;
                            let area = wx * l * wy * s.slab.width;
                            let (a, b) = (slab.interpolation(x, y).expect("on the slab"), base.interpolation(x, y).expect("on the baseplate"));
                            add_link(&mut k, &a, &b, k_sb * area);
                            add_link(&mut c, &a, &b, s.filling.damping_per_area * area);
                        }
                    }
                }
            }
            // Over the overlap with each baseplate unit's elements (`overlap`).
            plate => {
                for base in mesh.baseplates.iter().filter(|b| b.x_max() > plate.x_min() && b.x_min() < plate.x_max()) {
                    for g in overlap_points(plate, base, 4, 2) {
                        add_link(&mut k, &g.a, &g.b, k_sb * g.area);
                        add_link(&mut c, &g.a, &g.b, s.filling.damping_per_area * g.area);
                    }
                }
                // Thousands of points per slab add to the same few entries.
                k.compress().expect("entries inside the matrix");
                c.compress().expect("entries inside the matrix");
            }
        }
    }
    let k_members = k.clone();
    // Support points on the soil: the track holds the contact springs on its own side. A void
    // (`support.voids`) keeps its place in the port but stands for no area.
    let np = s.support.points_across;
    let voids = &s.support.voids;
    let mut supports = Vec::new();
    // The springs the track holds: the support springs, or the Robin springs (interfaces.rs).
    let (ks, cs) = support.track_side();
    let mut add_support = |k: &mut Triplets, c: &mut Triplets, x: f64, y: f64, area: f64, weights: Vec<(usize, f64)>| {
        let support_area = area;
        let area = if voids.contains(&supports.len()) { 0.0 } else { area };
        add_link(k, &weights, &[], ks * area);
        add_link(c, &weights, &[], cs * area);
        supports.push(SupportPoint { x, y, area, support_area, weights });
    };
    if mesh.slabs.is_empty() {
        // rail_beam: every rail node stands for its tributary length x 1 m.
        for (rail, &y) in mesh.rails.iter().zip(&mesh.rail_y) {
            for (i, &x) in rail.xs.iter().enumerate() {
                let trib = tributary(&rail.xs, i);
                add_support(&mut k, &mut c, x, y, trib, vec![(rail.dof(i, 0), 1.0)]);
            }
        }
    }
    for member in &mesh.baseplates {
        match member {
            // One point per node and strip across, standing for its tributary area.
            Member::Beam(base) => {
                for (i, &x) in base.xs.iter().enumerate() {
                    for p in 0..np {
                        let y = (-0.5 + (p as f64 + 0.5) / np as f64) * bp.width;
                        let area = tributary(&base.xs, i) * bp.width / np as f64;
                        let weights = base.interpolation(x, y).expect("node of the baseplate");
                        add_support(&mut k, &mut c, x, y, area, weights);
                    }
                }
            }
            // Eq. 7's distributed springs over the footprint, integrated by Gauss points along
            // each element and across the width; each point is a support point of the
            // interface, so the soil receives the consistent forces of the distributed
            // springs (its side of Eq. 7 at the same points).
            Member::DoubleBeam(d) => {
                for (x, y, area) in rectangle_points(&d.xs, &[-d.half_width, d.half_width], s.support.gauss_along, np) {
                    let weights = d.interpolation(x, y).expect("on the baseplate");
                    add_support(&mut k, &mut c, x, y, area, weights);
                }
            }
            Member::Plate(_) => unreachable!("baseplates are beams or double beams"),
        }
    }
    Assembled { m, c, k, k_members, supports }
}

/// The fasteners: from each rail seat to the slab under it; on a plate slab, to the slab's
/// mean deflection over the seat (2×2 Gauss points over `seat_length × seat_width`).
fn add_fasteners(s: &SlabTrackSection, mesh: &TrackMesh, k: &mut Triplets, c: &mut Triplets) {
    let seat = |slab: &Member, x: f64, y: f64| -> Option<Vec<(usize, f64)>> {
        if !matches!(slab, Member::Plate(_)) {
            return slab.interpolation(x, y);
        }
        let (a, b) = (s.fastener.seat_length, s.fastener.seat_width);
        let mut w = Vec::new();
        for (gx, wx) in GAUSS2 {
            for (gy, wy) in GAUSS2 {
                let p = slab.interpolation(x + (gx - 0.5) * a, y + (gy - 0.5) * b)?;
                w.extend(p.into_iter().map(|(d, c)| (d, c * wx * wy)));
            }
        }
        Some(w)
    };
    for &x in &mesh.fasteners {
        for (rail, &y) in mesh.rails.iter().zip(&mesh.rail_y) {
            let (Some(a), Some(b)) = (rail.interpolation(x, 0.0), mesh.slab_at(x).and_then(|sb| seat(sb, x, y))) else {
                continue;
            };
            add_link(k, &a, &b, s.fastener.stiffness);
            add_link(c, &a, &b, s.fastener.damping);
        }
    }
}

/// Half the lengths of the elements next to node `i`.
fn tributary(xs: &[f64], i: usize) -> f64 {
    let left = if i > 0 { (xs[i] - xs[i - 1]) / 2.0 } else { 0.0 };
    let right = if i + 1 < xs.len() { (xs[i + 1] - xs[i]) / 2.0 } else { 0.0 };
    left + right
}
