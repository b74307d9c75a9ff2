//! The track's support points on the soil: the soil's side of the support springs on the
//! embankment top, the points beyond the mesh on the Kelvin-Voigt ground of `[soil.outside]`,
//! and the voids, springs of the base system that the system has not.

use tttz_node::interfaces::SupportInterface;
use tttz_numerics::sparse::{RemovedSpring, Triplets};
use tttz_protocol::PortSpec;

use super::section::ContinuumSection;
use crate::winkler::KelvinVoigtPoint;

/// The support areas of the base system, whose factors and condensation a study keeps: the
/// track's areas with its voids in contact (`PortSpec::support_areas`, protocol version 3), so
/// the voids of every passage are springs removed from one base. A track node that does not
/// give them: a void (area 0) counts with the area of the nearest supported point on its line
/// along the track (same `y`), a base that is the same for all voids only where the areas
/// along a line are uniform.
pub fn base_areas(port: &PortSpec) -> Vec<f64> {
    let (points, areas) = (&port.points, &port.areas);
    if port.support_areas.len() == areas.len() {
        return areas.iter().zip(&port.support_areas).map(|(&a, &s)| a.max(s)).collect();
    }
    (0..areas.len())
        .map(|i| {
            if areas[i] != 0.0 {
                return areas[i];
            }
            let same_line = |j: &usize| areas[*j] != 0.0 && (points[*j][1] - points[i][1]).abs() < 1e-9;
            (0..areas.len()).filter(same_line).min_by(|&a, &b| (points[a][0] - points[i][0]).abs().total_cmp(&(points[b][0] - points[i][0]).abs())).map_or(0.0, |j| areas[j])
        })
        .collect()
}

pub struct SupportCoupling {
    pub weights: [(usize, f64); 4],
    pub k: f64,
    pub c: f64,
}

/// Where each support point of the track acts on the soil.
pub struct TrackSupports {
    /// The points on the mesh, in port order of `mesh_points`.
    pub supports: Vec<SupportCoupling>,
    /// The voids: springs of the base system the system has not, and the index in
    /// `supports` of each one's point.
    pub removed: Vec<RemovedSpring>,
    pub removed_at: Vec<usize>,
    /// `mesh_points[i]` is the port index of `supports[i]`.
    pub mesh_points: Vec<usize>,
    /// The points beyond the mesh's ends, by port index.
    pub outside: Vec<(usize, KelvinVoigtPoint)>,
}

impl TrackSupports {
    /// The support springs `k A N Nᵀ` (and dashpots) on the vertical DOFs of the top face
    /// under each point (`placement`: its weights, `None` off the mesh), added to `k` and, less
    /// their Rayleigh form `beta K`, to `c_rest`.
    pub fn couple(s: &ContinuumSection, support: &SupportInterface, port: &PortSpec, placement: &[Option<[(usize, f64); 4]>], k: &mut Triplets, c_rest: &mut Triplets) -> Self {
        let (ks, cs) = (support.support_stiffness_per_area, support.support_damping_per_area);
        let base_areas = base_areas(port);
        let (mut removed, mut removed_at) = (Vec::new(), Vec::new());
        let mut supports = Vec::with_capacity(port.len);
        let (mut mesh_points, mut outside) = (Vec::new(), Vec::new());
        for (i, weights) in placement.iter().enumerate() {
            let Some(weights) = *weights else {
                let a = port.areas[i];
                let o = &s.outside;
                outside.push((i, KelvinVoigtPoint { k_ground: o.stiffness_per_area * a, c_ground: o.damping_per_area * a, k_support: ks * a, c_support: cs * a }));
                continue;
            };
            mesh_points.push(i);
            let (kp, cp) = (ks * port.areas[i], cs * port.areas[i]);
            for &(a, wa) in &weights {
                for &(b, wb) in &weights {
                    k.add(3 * a + 2, 3 * b + 2, kp * wa * wb);
                    c_rest.add(3 * a + 2, 3 * b + 2, (cp - s.rayleigh_beta * kp) * wa * wb);
                }
            }
            if base_areas[i] > port.areas[i] && ks > 0.0 {
                // A void (or a partial one): the base system has its spring, the system not.
                let weights = weights.iter().filter(|w| w.1 != 0.0).map(|&(a, wa)| (3 * a + 2, wa)).collect();
                let lost = base_areas[i] - port.areas[i];
                removed.push(RemovedSpring { weights, stiffness: ks * lost, damping: cs * lost });
                removed_at.push(supports.len());
            }
            supports.push(SupportCoupling { weights, k: kp, c: cp });
        }
        TrackSupports { supports, removed, removed_at, mesh_points, outside }
    }
}
