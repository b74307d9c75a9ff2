//! Geometry and DOF numbering of the slab track: two rails, a row of slabs with gaps, a row of
//! baseplate units with gaps. The rails are beams along x. With `elements = "beam"` slabs and
//! baseplates are beams that also roll about x (a point at lateral position y moves `w - y φ`);
//! with `elements = "plate"` (the paper's track, L61) the slabs are MITC4 Mindlin plates whose
//! nodes include the rail seats, and the baseplates are double beams.
//!
//! Components meet through point and distributed springs located by shape functions, never by
//! shared nodes, so meshes of different size couple (the paper's multi-scale coupling, Eq. 7).

use tttz_numerics::beam;

use crate::section::{SlabTrackSection, TrackElements};

/// One beam: nodes along x and where its DOFs start. Node DOFs are `[w, θ]` or `[w, θ, φ]`.
#[derive(Debug, Clone)]
pub struct Beam {
    pub xs: Vec<f64>,
    pub first_dof: usize,
    pub dofs_per_node: usize,
}

impl Beam {
    pub fn dof(&self, node: usize, k: usize) -> usize {
        self.first_dof + node * self.dofs_per_node + k
    }

    pub fn x_min(&self) -> f64 {
        self.xs[0]
    }

    pub fn x_max(&self) -> f64 {
        *self.xs.last().expect("a beam has nodes")
    }

    /// Element containing `x` and the local coordinate, if `x` is on the beam.
    pub fn locate(&self, x: f64) -> Option<(usize, f64)> {
        locate(&self.xs, x)
    }

    /// Weights `(dof, weight)` such that the deflection at `(x, y)` is `Σ weight u[dof]`.
    pub fn interpolation(&self, x: f64, y: f64) -> Option<Vec<(usize, f64)>> {
        let (e, xi) = self.locate(x)?;
        let l = self.xs[e + 1] - self.xs[e];
        let n = beam::shape(xi, l);
        let mut w = vec![
            (self.dof(e, 0), n[0]),
            (self.dof(e, 1), n[1]),
            (self.dof(e + 1, 0), n[2]),
            (self.dof(e + 1, 1), n[3]),
        ];
        if self.dofs_per_node == 3 && y != 0.0 {
            w.push((self.dof(e, 2), -y * (1.0 - xi)));
            w.push((self.dof(e + 1, 2), -y * xi));
        }
        Some(w)
    }
}

/// A Mindlin-plate member (`tttz_numerics::mindlin_plate`): a grid of `xs × ys` nodes, node
/// DOFs `[w, βx, βy]`, numbered across first (a narrow band along the track).
#[derive(Debug, Clone)]
pub struct PlateMesh {
    pub xs: Vec<f64>,
    /// Node positions across the track, m (absolute y).
    pub ys: Vec<f64>,
    pub first_dof: usize,
}

impl PlateMesh {
    pub fn dof(&self, ix: usize, iy: usize, k: usize) -> usize {
        self.first_dof + 3 * (ix * self.ys.len() + iy) + k
    }

    pub fn dofs(&self) -> usize {
        3 * self.xs.len() * self.ys.len()
    }

    /// The element's 12 global DOFs, corners counter-clockwise from (ix, iy).
    pub fn element_dofs(&self, ex: usize, ey: usize) -> [usize; 12] {
        let corners = [(ex, ey), (ex + 1, ey), (ex + 1, ey + 1), (ex, ey + 1)];
        std::array::from_fn(|i| self.dof(corners[i / 3].0, corners[i / 3].1, i % 3))
    }

    pub fn interpolation(&self, x: f64, y: f64) -> Option<Vec<(usize, f64)>> {
        let (ex, xi) = locate(&self.xs, x)?;
        let (ey, eta) = locate(&self.ys, y)?;
        let n = tttz_numerics::mindlin_plate::shape(2.0 * xi - 1.0, 2.0 * eta - 1.0);
        let corners = [(ex, ey), (ex + 1, ey), (ex + 1, ey + 1), (ex, ey + 1)];
        Some(corners.iter().zip(n).map(|(&(i, j), w)| (self.dof(i, j, 0), w)).collect())
    }
}

/// A double-beam member (`tttz_numerics::double_beam`): beams at `y = ∓half_width`, node DOFs
/// `[wL, θL, wR, θR]`.
#[derive(Debug, Clone)]
pub struct DoubleBeamMesh {
    pub xs: Vec<f64>,
    pub half_width: f64,
    pub first_dof: usize,
}

impl DoubleBeamMesh {
    /// DOF `k` (`w`, `θ`) of beam `side` (0 left, 1 right) at node `i`.
    pub fn dof(&self, i: usize, side: usize, k: usize) -> usize {
        self.first_dof + 4 * i + 2 * side + k
    }

    pub fn dofs(&self) -> usize {
        4 * self.xs.len()
    }

    /// The element's 8 global DOFs in the kernel's order `[wL1, θL1, wL2, θL2, wR1, …]`.
    pub fn element_dofs(&self, e: usize) -> [usize; 8] {
        std::array::from_fn(|i| self.dof(e + (i % 4) / 2, i / 4, i % 2))
    }

    pub fn interpolation(&self, x: f64, y: f64) -> Option<Vec<(usize, f64)>> {
        let (e, xi) = locate(&self.xs, x)?;
        if y.abs() > self.half_width + 1e-9 {
            return None;
        }
        let l = self.xs[e + 1] - self.xs[e];
        let s = ((y + self.half_width) / (2.0 * self.half_width)).clamp(0.0, 1.0);
        let w = tttz_numerics::double_beam::shape(xi, s, l);
        Some(self.element_dofs(e).into_iter().zip(w).filter(|&(_, c)| c != 0.0).collect())
    }
}

/// The interval of sorted node positions `xs` containing `x` (a node belongs to the element
/// it starts, the last to the last element), and the local coordinate in [0, 1]; None off the
/// ends.
pub fn locate(xs: &[f64], x: f64) -> Option<(usize, f64)> {
    if x < xs[0] - 1e-12 || x > xs[xs.len() - 1] + 1e-12 {
        return None;
    }
    let e = xs.partition_point(|&p| p <= x).saturating_sub(1).min(xs.len() - 2);
    Some((e, ((x - xs[e]) / (xs[e + 1] - xs[e])).clamp(0.0, 1.0)))
}

/// A slab or baseplate unit.
#[derive(Debug, Clone)]
pub enum Member {
    Beam(Beam),
    Plate(PlateMesh),
    DoubleBeam(DoubleBeamMesh),
}

impl Member {
    pub fn xs(&self) -> &[f64] {
        match self {
            Member::Beam(b) => &b.xs,
            Member::Plate(p) => &p.xs,
            Member::DoubleBeam(d) => &d.xs,
        }
    }

    pub fn x_min(&self) -> f64 {
        self.xs()[0]
    }

    pub fn x_max(&self) -> f64 {
        *self.xs().last().expect("a member has nodes")
    }

    pub fn contains(&self, x: f64) -> bool {
        x >= self.x_min() - 1e-12 && x <= self.x_max() + 1e-12
    }

    /// Weights `(dof, weight)` such that the deflection at `(x, y)` is `Σ weight u[dof]`.
    pub fn interpolation(&self, x: f64, y: f64) -> Option<Vec<(usize, f64)>> {
        match self {
            Member::Beam(b) => b.interpolation(x, y),
            Member::Plate(p) => p.interpolation(x, y),
            Member::DoubleBeam(d) => d.interpolation(x, y),
        }
    }

    /// The element edges across the track (for the overlap integration of Eq. 7); a beam has
    /// none of its own.
    pub fn ys(&self) -> Vec<f64> {
        match self {
            Member::Beam(_) => vec![],
            Member::Plate(p) => p.ys.clone(),
            Member::DoubleBeam(d) => vec![-d.half_width, d.half_width],
        }
    }

    /// The DOFs that a unit vertical translation of the member sets to 1.
    pub fn deflection_dofs(&self) -> Vec<usize> {
        match self {
            Member::Beam(b) => (0..b.xs.len()).map(|i| b.dof(i, 0)).collect(),
            Member::Plate(p) => (0..p.xs.len()).flat_map(|i| (0..p.ys.len()).map(move |j| p.dof(i, j, 0))).collect(),
            Member::DoubleBeam(d) => (0..d.xs.len()).flat_map(|i| [d.dof(i, 0, 0), d.dof(i, 1, 0)]).collect(),
        }
    }
}

/// Nodes spaced evenly from `a` to `b`, with elements no longer than `h`.
fn nodes(a: f64, b: f64, h: f64) -> Vec<f64> {
    let n = ((b - a) / h - 1e-9).ceil().max(1.0) as usize;
    (0..=n).map(|i| a + (b - a) * i as f64 / n as f64).collect()
}

/// Nodes at every breakpoint, with the intervals between them subdivided into elements no
/// longer than `h`.
fn nodes_through(breakpoints: &[f64], h: f64) -> Vec<f64> {
    let mut xs = vec![breakpoints[0]];
    for w in breakpoints.windows(2) {
        if w[1] - w[0] < 1e-9 {
            continue;
        }
        xs.extend(nodes(w[0], w[1], h).into_iter().skip(1));
    }
    xs
}

/// A beam of `dpn` DOFs per node, numbered from `*dofs` on.
fn beam(dofs: &mut usize, xs: Vec<f64>, dpn: usize) -> Beam {
    let b = Beam { first_dof: *dofs, dofs_per_node: dpn, xs };
    *dofs += b.xs.len() * dpn;
    b
}

/// The whole track mesh.
#[derive(Debug, Clone)]
pub struct TrackMesh {
    /// Left (y = -half gauge) and right rail.
    pub rails: [Beam; 2],
    pub rail_y: [f64; 2],
    pub slabs: Vec<Member>,
    pub baseplates: Vec<Member>,
    /// Fastener positions along x.
    pub fasteners: Vec<f64>,
    pub dofs: usize,
}

impl TrackMesh {
    pub fn new(s: &SlabTrackSection) -> Self {
        let x0 = s.x_start;
        let x1 = s.x_start + s.length;
        let h_rail = s.fastener.spacing / s.rail_elements_per_fastener as f64;
        let plate = s.elements == TrackElements::Plate;
        let mut dofs = 0;
        let rails = [beam(&mut dofs, nodes(x0, x1, h_rail), 2), beam(&mut dofs, nodes(x0, x1, h_rail), 2)];
        // Slabs one pitch (length + gap) apart from x0; the last one that fits.
        let pitch = s.slab.length + s.slab.gap;
        let n_slabs = ((s.length + s.slab.gap) / pitch + 1e-9).floor().max(1.0) as usize;
        let slab_ends: Vec<(f64, f64)> = (0..n_slabs).map(|k| (x0 + k as f64 * pitch, x0 + k as f64 * pitch + s.slab.length)).collect();
        // Fasteners evenly spaced, half a spacing from each slab end when the pitch is a whole
        // number of spacings (CRTS III: 9 x 0.63 m = 5.67 m), else centred on each slab.
        let per_slab = ((s.slab.length - 0.5 * s.fastener.spacing) / s.fastener.spacing).floor() as usize + 1;
        let span = (per_slab - 1) as f64 * s.fastener.spacing;
        let seats = |a: f64| (0..per_slab).map(move |j| a + (s.slab.length - span) / 2.0 + j as f64 * s.fastener.spacing);
        let fasteners: Vec<f64> = slab_ends.iter().flat_map(|&(a, _)| seats(a)).collect();
        let h_plate = s.fastener.spacing / 2.0;
        // Baseplate units under groups of slabs; a unit joint sits in a slab gap. A unit and
        // its slabs are plates when the unit reaches into `plate_region` (default: all).
        let spu = s.baseplate.slabs_per_unit;
        let units = n_slabs.div_ceil(spu);
        let unit_slabs = |u: usize| (u * spu, ((u + 1) * spu).min(n_slabs) - 1);
        let plate_unit: Vec<bool> = (0..units)
            .map(|u| {
                let (first, last) = unit_slabs(u);
                plate && s.plate_region.is_none_or(|[r0, r1]| slab_ends[last].1 > r0 && slab_ends[first].0 < r1)
            })
            .collect();
        let mut slabs = Vec::with_capacity(n_slabs);
        for (i, &(a, b)) in slab_ends.iter().enumerate() {
            if plate_unit[i / spu] {
                // Nodes at the slab's ends and every rail seat, across at the edges and the rails.
                let p = &s.slab.plate;
                let along: Vec<f64> = std::iter::once(a).chain(seats(a)).chain(std::iter::once(b)).collect();
                let xs = nodes_through(&along, s.fastener.spacing / p.elements_per_fastener as f64);
                let (w, g) = (s.slab.width / 2.0, s.rail_half_gauge);
                let mut ys = nodes(-w, -g, (w - g) / p.elements_outside_rails as f64);
                ys.extend(nodes(-g, g, 2.0 * g / p.elements_between_rails as f64).into_iter().skip(1));
                ys.extend(nodes(g, w, (w - g) / p.elements_outside_rails as f64).into_iter().skip(1));
                let m = PlateMesh { xs, ys, first_dof: dofs };
                dofs += m.dofs();
                slabs.push(Member::Plate(m));
            } else {
                slabs.push(Member::Beam(beam(&mut dofs, nodes(a, b, h_plate), 3)));
            }
        }
        let joint = (s.slab.gap - s.baseplate.gap) / 2.0;
        let mut baseplates = Vec::new();
        for u in 0..units {
            let (first, last) = unit_slabs(u);
            let a = slab_ends[first].0 - if first > 0 { joint } else { 0.0 };
            let b = slab_ends[last].1 + if last + 1 < n_slabs { joint } else { 0.0 };
            if plate_unit[u] {
                let xs = nodes(a, b, s.fastener.spacing / s.baseplate.elements_per_fastener as f64);
                let m = DoubleBeamMesh { xs, half_width: s.baseplate.width / 2.0, first_dof: dofs };
                dofs += m.dofs();
                baseplates.push(Member::DoubleBeam(m));
            } else {
                baseplates.push(Member::Beam(beam(&mut dofs, nodes(a, b, h_plate), 3)));
            }
        }
        TrackMesh { rails, rail_y: [-s.rail_half_gauge, s.rail_half_gauge], slabs, baseplates, fasteners, dofs }
    }

    /// Rails only, for `model = "rail_beam"` (rails straight on the support points).
    pub fn rails_only(s: &SlabTrackSection) -> Self {
        let h = s.fastener.spacing / s.rail_elements_per_fastener as f64;
        let xs = nodes(s.x_start, s.x_start + s.length, h);
        let n = xs.len() * 2;
        let rails = [Beam { xs: xs.clone(), first_dof: 0, dofs_per_node: 2 }, Beam { xs, first_dof: n, dofs_per_node: 2 }];
        TrackMesh { rails, rail_y: [-s.rail_half_gauge, s.rail_half_gauge], slabs: vec![], baseplates: vec![], fasteners: vec![], dofs: 2 * n }
    }

    /// The position along the track of every DOF's node, m.
    pub fn dof_positions(&self) -> Vec<f64> {
        let mut x = vec![0.0; self.dofs];
        for r in &self.rails {
            for (i, &xi) in r.xs.iter().enumerate() {
                (0..r.dofs_per_node).for_each(|k| x[r.dof(i, k)] = xi);
            }
        }
        for m in self.slabs.iter().chain(&self.baseplates) {
            match m {
                Member::Beam(b) => {
                    for (i, &xi) in b.xs.iter().enumerate() {
                        (0..b.dofs_per_node).for_each(|k| x[b.dof(i, k)] = xi);
                    }
                }
                Member::Plate(p) => {
                    for (i, &xi) in p.xs.iter().enumerate() {
                        (0..p.ys.len()).for_each(|j| (0..3).for_each(|k| x[p.dof(i, j, k)] = xi));
                    }
                }
                Member::DoubleBeam(d) => {
                    for (i, &xi) in d.xs.iter().enumerate() {
                        (0..2).for_each(|side| (0..2).for_each(|k| x[d.dof(i, side, k)] = xi));
                    }
                }
            }
        }
        x
    }

    /// The DOFs sorted by their position along the track (`order[new] = old`; ties in DOF
    /// order): the factor's band follows the track. On the default track with plates over the
    /// soil model its envelope is 8% smaller than reverse Cuthill-McKee's (279,000 against
    /// 304,000 entries; `cargo bench -p track-node --bench track_step`), whose levels run
    /// ahead along the baseplate's longer elements.
    pub fn along_track_order(&self) -> Vec<usize> {
        let x = self.dof_positions();
        let mut order: Vec<usize> = (0..self.dofs).collect();
        order.sort_by(|&p, &q| x[p].total_cmp(&x[q]).then(p.cmp(&q)));
        order
    }

    /// The slab under `x`, if any (none in a gap).
    pub fn slab_at(&self, x: f64) -> Option<&Member> {
        self.slabs.iter().find(|b| b.contains(x))
    }

    pub fn baseplate_at(&self, x: f64) -> Option<&Member> {
        self.baseplates.iter().find(|b| b.contains(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crts3_layout_has_evenly_spaced_fasteners_over_slab_gaps() {
        let s = SlabTrackSection { elements: TrackElements::Beam, ..Default::default() };
        let m = TrackMesh::new(&s);
        assert_eq!(m.slabs.len(), 21); // 120 m / 5.67 m
        let d: Vec<f64> = m.fasteners.windows(2).map(|w| w[1] - w[0]).collect();
        for gap in d {
            assert!((gap - 0.63).abs() < 1e-9, "fastener spacing {gap}");
        }
        // Every fastener sits on a slab and above a baseplate.
        for &x in &m.fasteners {
            assert!(m.slab_at(x).is_some() && m.baseplate_at(x).is_some(), "x = {x}");
        }
        // Interpolation reproduces nodal values and roll.
        let Member::Beam(b) = &m.slabs[0] else { panic!("the beam track's slabs are beams") };
        let w = b.interpolation(b.xs[3], 0.5).unwrap();
        let mut u = vec![0.0; m.dofs];
        u[b.dof(3, 0)] = 2.0;
        u[b.dof(3, 2)] = 0.1;
        let val: f64 = w.iter().map(|(i, c)| c * u[*i]).sum();
        assert!((val - (2.0 - 0.5 * 0.1)).abs() < 1e-12);
    }
}
