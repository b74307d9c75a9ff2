//! The track at rest on a settled soil surface (paper section 4.1, Step 5): the settlement-induced
//! rail irregularity of the next passage, and the voids under the track.
//!
//! Under its own weight `f_g = g M r` (r: unit vertical translation of every member) the track
//! stands on the support springs `k_s A_i` of `[interfaces]` (the physical contact the dynamics
//! use), which push only while compressed: with `w_iᵀu` the baseplate deflection at point i and
//! `s_i` the soil surface settlement there (both downward),
//!
//! `K u + Σ_i k_s A_i w_i max(0, w_iᵀu - s_i) = f_g`.
//!
//! The contact term is piecewise linear, so Newton-Raphson on it is the active-set iteration:
//! solve with the springs of the points in contact, update the set from the new deflection,
//! repeat until the set no longer changes (finite for this monotone problem; Hintermüller, Ito
//! and Kunisch 2002). The rails' deflection relative to the same track on the unsettled surface
//! is the additional irregularity; the points out of contact are the voids.
//!
//! The settlement node reports the settled surface per soil surface column; the track samples it
//! at its support points ([`tttz_analysis::Surface`]) and keeps across the track only what its
//! cross-section can follow ([`rigid_across`]).

use tttz_analysis::Surface;
use tttz_node::SolverError;
use tttz_numerics::sparse::{Cholesky, Csc, Triplets};
use tttz_protocol::RestReport;

use crate::assembly::{add_link, SupportPoint};
use crate::mesh::TrackMesh;

/// Newton iterations before giving up (the active set settles in a few).
const MAX_ITERATIONS: usize = 100;
/// A point is in contact when the spring is compressed by more than this, m (round-off).
const CONTACT_TOLERANCE: f64 = 1e-12;

/// What the static contact problem needs, built once per track.
pub struct RestingTrack {
    k_members: Triplets,
    gravity_load: Vec<f64>,
    /// Contact stiffness of each support point, N/m (k_s A_i; 0 for a void).
    stiffness: Vec<f64>,
    weights: Vec<Vec<(usize, f64)>>,
    /// Each support point's (x, y), m, in the order of `weights`.
    points: Vec<[f64; 2]>,
    rail_dofs: [Vec<usize>; 2],
    rail_x: Vec<f64>,
    /// The factor's ordering, the time stepping's (`TrackMesh::along_track_order`).
    order: Vec<usize>,
}

fn dot(w: &[(usize, f64)], u: &[f64]) -> f64 {
    w.iter().map(|(i, c)| c * u[*i]).sum()
}

impl RestingTrack {
    pub fn new(mesh: &TrackMesh, m: &Triplets, k_members: &Triplets, supports: &[SupportPoint], stiffness_per_area: f64, gravity: f64) -> Result<Self, SolverError> {
        let n = mesh.dofs;
        // r: every node of every member moves down by 1 (w = 1, rotations 0).
        let mut r = vec![0.0; n];
        for b in &mesh.rails {
            for i in 0..b.xs.len() {
                r[b.dof(i, 0)] = 1.0;
            }
        }
        for dof in mesh.slabs.iter().chain(&mesh.baseplates).flat_map(|m| m.deflection_dofs()) {
            r[dof] = 1.0;
        }
        let m_csc = m.build().map_err(|source| SolverError::Numerics { model: "track", source })?;
        let mut gravity_load = vec![0.0; n];
        tttz_numerics::sparse::mul(&m_csc, &r, &mut gravity_load, false);
        gravity_load.iter_mut().for_each(|f| *f *= gravity);
        let rail = &mesh.rails[0];
        Ok(RestingTrack {
            k_members: k_members.clone(),
            gravity_load,
            stiffness: supports.iter().map(|p| stiffness_per_area * p.area).collect(),
            weights: supports.iter().map(|p| p.weights.clone()).collect(),
            points: supports.iter().map(|p| [p.x, p.y]).collect(),
            rail_dofs: [0, 1].map(|r| (0..mesh.rails[r].xs.len()).map(|i| mesh.rails[r].dof(i, 0)).collect()),
            rail_x: rail.xs.clone(),
            order: mesh.along_track_order(),
        })
    }

    /// Total weight of the track, N.
    pub fn weight(&self) -> f64 {
        self.gravity_load.iter().sum()
    }

    /// Equilibrium with the points of `active` in contact on the surface lowered by `s`.
    fn solve(&self, active: &[bool], s: &[f64]) -> Result<Vec<f64>, SolverError> {
        let mut k = self.k_members.clone();
        let mut f = self.gravity_load.clone();
        for (i, w) in self.weights.iter().enumerate() {
            if active[i] && self.stiffness[i] > 0.0 {
                add_link(&mut k, w, &[], self.stiffness[i]);
                for &(dof, c) in w {
                    f[dof] += self.stiffness[i] * s[i] * c;
                }
            }
        }
        let csc: Csc = k.build().map_err(|source| SolverError::Numerics { model: "track", source })?;
        let mut chol = Cholesky::with_ordering(&csc, "the resting track's stiffness", Some(&self.order))
            .map_err(|e| SolverError::Rest { reason: format!("the track is not held by the soil (too many voids?): {e}") })?;
        chol.solve_in_place(&mut f);
        Ok(f)
    }

    /// Newton-Raphson (active set) from full contact; returns the deflection, the gap per point
    /// and the iterations.
    pub fn equilibrium(&self, s: &[f64]) -> Result<(Vec<f64>, Vec<f64>, usize), SolverError> {
        if s.len() != self.weights.len() {
            return Err(SolverError::Upstream { port: "rest-on settlement".into(), reason: format!("{} values for {} support points", s.len(), self.weights.len()) });
        }
        if let Some(i) = s.iter().position(|v| !v.is_finite()) {
            return Err(SolverError::Upstream { port: "rest-on settlement".into(), reason: format!("the value at support point {i} is not finite") });
        }
        let mut active: Vec<bool> = self.stiffness.iter().map(|&k| k > 0.0).collect();
        for iteration in 1..=MAX_ITERATIONS {
            if !active.iter().any(|&a| a) {
                return Err(SolverError::Rest { reason: "the track has lost contact with the soil everywhere".into() });
            }
            let u = self.solve(&active, s)?;
            let compression: Vec<f64> = self.weights.iter().zip(s).map(|(w, si)| dot(w, &u) - si).collect();
            let next: Vec<bool> = compression.iter().zip(&self.stiffness).map(|(&c, &k)| k > 0.0 && c > CONTACT_TOLERANCE).collect();
            if next == active {
                let gaps = compression.iter().zip(&active).map(|(&c, &a)| if a { 0.0 } else { (-c).max(0.0) }).collect();
                return Ok((u, gaps, iteration));
            }
            active = next;
        }
        Err(SolverError::Rest { reason: format!("the track-soil contact did not settle in {MAX_ITERATIONS} Newton iterations") })
    }

    /// [`RestingTrack::rest_on`] the surface settled by `settlement` (m, downward) at the soil
    /// surface columns `columns` (x, y; m), sampled at the support points and made
    /// [`rigid_across`].
    pub fn rest_on_surface(&self, columns: &[[f64; 2]], settlement: &[f64]) -> Result<RestReport, SolverError> {
        if columns.len() != settlement.len() || columns.is_empty() {
            return Err(SolverError::Upstream { port: "rest-on settlement".into(), reason: format!("{} values for {} surface columns", settlement.len(), columns.len()) });
        }
        let surface = Surface::new(columns);
        let mut at_supports: Vec<f64> = self.points.iter().map(|p| surface.at(p[0], p[1], &|c| settlement[c])).collect();
        rigid_across(&self.points, &mut at_supports);
        self.rest_on(&at_supports)
    }

    /// The rails' deflection on the settled surface minus that on the unsettled one, and the
    /// voids, from the settlement at each support point (m, downward).
    pub fn rest_on(&self, settlement: &[f64]) -> Result<RestReport, SolverError> {
        let (flat, _, _) = self.equilibrium(&vec![0.0; settlement.len()])?;
        let (u, gaps, newton_iterations) = self.equilibrium(settlement)?;
        let rails = [0, 1].map(|r| self.rail_dofs[r].iter().map(|&d| u[d] - flat[d]).collect());
        Ok(RestReport { rail_x: self.rail_x.clone(), rails, gaps, newton_iterations })
    }
}

/// Keep of the settlement across the track only what the track's cross-section can follow: at
/// each x, the least-squares fit `a + b y` over the support points across (the baseplate moves
/// `w - y φ` across, a vertical-plane model). The rest, the dish of the settled surface under
/// the 3.1 m baseplate (a fraction of a millimetre), is taken up by the plate's lateral bending,
/// which that model lacks: kept, it would lift the plate off its centre or edges everywhere.
/// `points` (x, y) come in cross-sections of equal x, one after the other.
pub fn rigid_across(points: &[[f64; 2]], s: &mut [f64]) {
    let mut i = 0;
    while i < points.len() {
        let mut j = i;
        while j < points.len() && (points[j][0] - points[i][0]).abs() < 1e-9 {
            j += 1;
        }
        let n = (j - i) as f64;
        let my = points[i..j].iter().map(|p| p[1]).sum::<f64>() / n;
        let ms = s[i..j].iter().sum::<f64>() / n;
        let syy: f64 = points[i..j].iter().map(|p| (p[1] - my).powi(2)).sum();
        let sys: f64 = points[i..j].iter().zip(&s[i..j]).map(|(p, v)| (p[1] - my) * (v - ms)).sum();
        let b = if syy > 0.0 { sys / syy } else { 0.0 };
        for k in i..j {
            s[k] = ms + b * (points[k][1] - my);
        }
        i = j;
    }
}

#[cfg(test)]
mod tests {
    use crate::slab_track::SlabTrack;
    use tttz_node::Solver;
    use tttz_protocol::ports::*;
    use tttz_protocol::{PortSpec, Setup};

    fn track(section: &str) -> SlabTrack {
        let setup = Setup {
            dt: 2e-4,
            dt_r: 2e-4,
            n_tm: 1,
            duration: 1.0,
            model: "slab_track".into(),
            section: section.into(),
            interfaces: "support_stiffness_per_area = 1.0e9\n".into(),
            upstream: vec![PortSpec::new(WHEEL_RAIL_FORCE, 4)],
        };
        SlabTrack::new(&setup, false).unwrap()
    }

    fn support_x(t: &SlabTrack) -> Vec<f64> {
        let info = t.info();
        let port = info.outputs.iter().find(|p| p.name == TRACK_INTERFACE_DISPLACEMENT).unwrap();
        port.points.iter().map(|p| p[0]).collect()
    }

    /// A uniform settlement moves the whole track down rigidly: the rails follow exactly and
    /// nothing lifts off.
    #[test]
    fn uniform_settlement_lowers_the_track_rigidly() {
        let t = track("x_start = 0.0\nlength = 40.0\n");
        let n = support_x(&t).len();
        let r = t.resting().rest_on(&vec![2e-3; n]).unwrap();
        let worst = r.rails.iter().flatten().map(|w| (w - 2e-3).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "rail deviates {worst} m from the 2 mm rigid drop");
        assert!(r.gaps.iter().all(|&g| g == 0.0));
        assert_eq!(r.newton_iterations, 1);
    }

    /// A long, smooth trough (2 mm over 20 m, far longer than the track's characteristic length
    /// of about 1 m) is followed by the track; a 0.6 m wide pit of the same depth is bridged:
    /// the track lifts off over it (voids) and the rails dip far less.
    #[test]
    fn track_follows_long_troughs_and_bridges_short_pits() {
        let t = track("x_start = 0.0\nlength = 60.0\n");
        let xs = support_x(&t);
        let depth = 2e-3;
        let trough: Vec<f64> = xs
            .iter()
            .map(|&x| if (20.0..40.0).contains(&x) { depth * 0.5 * (1.0 - (std::f64::consts::TAU * (x - 20.0) / 20.0).cos()) } else { 0.0 })
            .collect();
        let r = t.resting().rest_on(&trough).unwrap();
        let mid = r.rail_x.iter().position(|&x| x >= 30.0).unwrap();
        let follow = r.rails[0][mid] / depth;
        println!("trough: rail dip at the centre {:.4} mm of {} mm, {} voids, {} Newton iterations", r.rails[0][mid] * 1e3, depth * 1e3, r.gaps.iter().filter(|&&g| g > 0.0).count(), r.newton_iterations);
        assert!((follow - 1.0).abs() < 0.02, "rail follows {follow:.4} of the trough");
        assert!(r.gaps.iter().all(|&g| g < 1e-5), "no voids of note under a smooth trough");

        let pit: Vec<f64> = xs.iter().map(|&x| if (29.7..30.3).contains(&x) { depth } else { 0.0 }).collect();
        let r = t.resting().rest_on(&pit).unwrap();
        let voids: Vec<usize> = (0..xs.len()).filter(|&i| r.gaps[i] > 0.0).collect();
        let dip = r.rails[0][mid];
        println!("pit: rail dip {:.4} mm, {} voids between x = {:.2} and {:.2} m, {} Newton iterations", dip * 1e3, voids.len(), xs[voids[0]], xs[*voids.last().unwrap()], r.newton_iterations);
        assert!(!voids.is_empty() && voids.iter().all(|&i| (29.6..30.4).contains(&xs[i])), "voids over the pit only");
        assert!(dip < 0.1 * depth, "the track bridges the pit: dip {dip}");
        assert!(r.newton_iterations > 1);
        // Where the track lifts off, the gap plus the baseplate's own deflection is the pit.
        assert!(voids.iter().all(|&i| r.gaps[i] <= depth + 1e-12));
    }

    /// The settled surface given per soil column is sampled at the support points and kept
    /// rigid across: a surface that tilts across and varies along the track (piecewise linearly
    /// between the columns, which the sampling reproduces exactly) gives the same rest as its
    /// values at the support points, and a dish across (the centre lower than the edges)
    /// lowers the track by its mean across without a void.
    #[test]
    fn a_surface_given_per_column_is_sampled_at_the_support_points() {
        let t = track("x_start = 0.0\nlength = 40.0\n");
        let info = t.info();
        let points = info.outputs.iter().find(|p| p.name == TRACK_INTERFACE_DISPLACEMENT).unwrap().points.clone();
        // Columns every 0.5 m along, at y = -4.3 .. 4.3 m across (wider than the track).
        let mut columns = Vec::new();
        for i in 0..=80 {
            for j in 0..=4 {
                columns.push([i as f64 * 0.5, -4.3 + 2.15 * j as f64]);
            }
        }
        let tilted = |x: f64, y: f64| 1e-3 + 5e-5 * (x - 20.0).abs() + 1e-4 * y;
        let s: Vec<f64> = columns.iter().map(|c| tilted(c[0], c[1])).collect();
        let from_surface = t.resting().rest_on_surface(&columns, &s).unwrap();
        let at_points: Vec<f64> = points.iter().map(|p| tilted(p[0], p[1])).collect();
        let direct = t.resting().rest_on(&at_points).unwrap();
        let worst = from_surface.rails.iter().flatten().zip(direct.rails.iter().flatten()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-12, "rails differ by {worst} m");

        // The dish is linear between the columns across (its kink at y = 0 is a column), so the
        // sampling is exact; the same at every x, so the track drops rigidly by its mean over
        // a cross-section's support points (their tilt, symmetric across, is zero).
        let dish_at = |y: f64| 1e-3 + 1e-4 * (1.0 - y.abs() / 4.3);
        let dish: Vec<f64> = columns.iter().map(|c| dish_at(c[1])).collect();
        let section: Vec<f64> = points.iter().filter(|p| (p[0] - points[0][0]).abs() < 1e-9).map(|p| dish_at(p[1])).collect();
        let mean = section.iter().sum::<f64>() / section.len() as f64;
        assert!(section.len() > 1 && section.iter().any(|&v| (v - mean).abs() > 1e-6), "a real dish under the track");
        let r = t.resting().rest_on_surface(&columns, &dish).unwrap();
        assert!(r.gaps.iter().all(|&g| g == 0.0), "a dish across opens no void");
        let worst = r.rails.iter().flatten().map(|w| (w - mean).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "rails deviate {worst} m from the dish's mean drop {mean} m");
        assert!(t.resting().rest_on_surface(&columns, &dish[1..]).is_err(), "one value per column");
    }

    #[test]
    fn settlement_across_keeps_level_and_tilt() {
        // Three points across at two x: a dish (centre lower) plus a tilt.
        let p = [[0.0, -1.0], [0.0, 0.0], [0.0, 1.0], [1.0, -1.0], [1.0, 0.0], [1.0, 1.0]];
        let mut s = [1.0, 2.0, 1.0, 0.0, 0.5, 1.0];
        super::rigid_across(&p, &mut s);
        for v in &s[..3] {
            assert!((v - 4.0 / 3.0).abs() < 1e-12);
        }
        assert!((s[3] - 0.0).abs() < 1e-12 && (s[5] - 1.0).abs() < 1e-12);
    }
}
