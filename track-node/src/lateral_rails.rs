//! The rails' lateral bending and torsion, for the spatial train (issue 16): each rail an
//! Euler-Bernoulli beam bending laterally (`E I_z`, Table A.3) and twisting (`G J`, polar inertia
//! `ρ I_p` per length; Table A.3's torsion), on the fasteners' lateral springs and dampers at the
//! rail foot and their resistance to the rail's roll (the pad's vertical stiffness across the
//! foot), to the slab, held laterally fixed: the paper models the rails' lateral vibration only
//! (L61). The vertical and lateral systems share no stiffness (the twist is restrained by the
//! fasteners alone), so they are two linear systems, stepped together; the lateral one is
//! small and banded.
//!
//! Node DOFs `[v, θ, τ]`: lateral displacement (positive to the right) and its slope (Hermite),
//! twist about x (linear). A point at height `h` above the shear centre moves `v + h τ` laterally
//! (`x` forward, `z` down: `δy = v - τ c`, `c = -h`). Loads per wheel: its lateral force at the
//! head, whose lever about the shear centre the track adds, and the moment of the contact forces
//! about the head's top centre line (the vehicle's `wheel_rail_roll_moment`).

use serde::{Deserialize, Serialize};
use tttz_node::{section, SolverError};
use tttz_numerics::beam;
use tttz_numerics::sparse::{SparseNewmark, State, Triplets};

use crate::mesh::TrackMesh;
use crate::section::SlabTrackSection;

/// `[track.lateral]`: what the rails' lateral model needs beyond Table A.3's rail.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LateralSection {
    /// Second moment of area for lateral bending, m⁴ (Table A.3: 5.24e-6).
    pub second_moment: f64,
    /// Torsional stiffness G J, N m² (Table A.3: 1.958e5, given as "N m/rad").
    pub torsional_stiffness: f64,
    /// Polar second moment of area I_y + I_z, m⁴ (Table A.3's "torsional inertia" 3.741e-5), and
    /// the rail steel's density, kg/m³: the rotary inertia per length `ρ I_p`.
    pub polar_moment: f64,
    pub density: f64,
    /// Fastener lateral stiffness and damping per rail seat, N/m and N s/m (15 kN/mm and
    /// 50 kN s/m: the Chinese slab-track fastener data of Huo and Dai 2019, Table 2, and of the
    /// track-stiffness study in Adv. Civ. Eng. 2021, art. 8847633, Table 2; README).
    pub fastener_stiffness: f64,
    pub fastener_damping: f64,
    /// Half width of the rail foot, m (CHN60: 150 mm): the pad's vertical stiffness across it
    /// resists the rail's roll with `k_v b²/3` per rail seat.
    pub foot_half_width: f64,
    /// Heights of the rail's shear centre: below the top of the head (the lever of the lateral
    /// wheel forces) and above the foot (the lever of the fasteners' lateral forces), m (CHN60,
    /// 176 mm high: about 45 mm above the foot, estimated; README "Assumed parameters").
    pub shear_centre_below_top: f64,
    pub shear_centre_above_foot: f64,
}

impl Default for LateralSection {
    fn default() -> Self {
        LateralSection {
            second_moment: 5.24e-6,
            torsional_stiffness: 1.958e5,
            polar_moment: 3.741e-5,
            density: 7850.0,
            fastener_stiffness: 1.5e7,
            fastener_damping: 5.0e4,
            foot_half_width: 0.075,
            shear_centre_below_top: 0.131,
            shear_centre_above_foot: 0.045,
        }
    }
}

impl LateralSection {
    pub fn validate(&self) -> Result<(), SolverError> {
        for (name, v) in [
            ("second_moment", self.second_moment),
            ("torsional_stiffness", self.torsional_stiffness),
            ("polar_moment", self.polar_moment),
            ("density", self.density),
            ("fastener_stiffness", self.fastener_stiffness),
            ("foot_half_width", self.foot_half_width),
        ] {
            section::positive(format!("track.lateral.{name}"), v)?;
        }
        section::non_negative("track.lateral.fastener_damping", self.fastener_damping)?;
        section::non_negative("track.lateral.shear_centre_below_top", self.shear_centre_below_top)?;
        section::non_negative("track.lateral.shear_centre_above_foot", self.shear_centre_above_foot)
    }
}

/// The two rails' lateral system and what reads it.
pub struct LateralRails {
    pub newmark: SparseNewmark,
    /// Node x of each rail (the vertical rails' nodes), and the DOF offset of each rail.
    xs: Vec<f64>,
    first: [usize; 2],
    pub dofs: usize,
    /// Depth of the shear centre below the head's top, m.
    head_lever: f64,
}

/// Weights of `v` (Hermite) and `τ` (linear) at `x` on a rail whose DOFs start at `first`.
fn weights(xs: &[f64], first: usize, x: f64) -> Option<(Vec<(usize, f64)>, Vec<(usize, f64)>)> {
    let (e, xi) = crate::mesh::locate(xs, x)?;
    let n = beam::shape(xi, xs[e + 1] - xs[e]);
    let d = |node: usize, k: usize| first + 3 * node + k;
    Some((vec![(d(e, 0), n[0]), (d(e, 1), n[1]), (d(e + 1, 0), n[2]), (d(e + 1, 1), n[3])], vec![(d(e, 2), 1.0 - xi), (d(e + 1, 2), xi)]))
}

impl LateralRails {
    /// DOFs of both rails on `mesh`: lateral deflection, its slope and the twist per rail node.
    pub fn dofs_of(mesh: &TrackMesh) -> usize {
        2 * 3 * mesh.rails[0].xs.len()
    }

    pub fn new(s: &SlabTrackSection, mesh: &TrackMesh, dt: f64) -> Result<Self, SolverError> {
        let l = &s.lateral;
        let xs = mesh.rails[0].xs.clone();
        let per_rail = 3 * xs.len();
        let n = Self::dofs_of(mesh);
        let (mut m, mut c, mut k) = (Triplets::new(n), Triplets::new(n), Triplets::new(n));
        let ei = s.rail.youngs_modulus * l.second_moment;
        let rotary = l.density * l.polar_moment;
        let roll = s.fastener.stiffness * l.foot_half_width * l.foot_half_width / 3.0;
        let first = [0, per_rail];
        for &f in &first {
            for e in 0..xs.len() - 1 {
                let len = xs[e + 1] - xs[e];
                let d = |node: usize, j: usize| f + 3 * node + j;
                let bend = [d(e, 0), d(e, 1), d(e + 1, 0), d(e + 1, 1)];
                k.add_element(&bend, &beam::stiffness(ei, len), 1.0);
                m.add_element(&bend, &beam::consistent_mass(s.rail.mass_per_length, len), 1.0);
                let twist = [d(e, 2), d(e + 1, 2)];
                k.add_element(&twist, &[[1.0, -1.0], [-1.0, 1.0]], l.torsional_stiffness / len);
                m.add_element(&twist, &[[2.0, 1.0], [1.0, 2.0]], rotary * len / 6.0);
            }
            // Fasteners: lateral spring and damper at the foot (below the shear centre: moves
            // v - h τ), and the pad's resistance to roll.
            for &x in &mesh.fasteners {
                let (wv, wt) = weights(&xs, f, x).expect("fasteners lie on the rails");
                let foot: Vec<(usize, f64)> = wv.iter().copied().chain(wt.iter().map(|&(i, w)| (i, -l.shear_centre_above_foot * w))).collect();
                for &(i, wi) in &foot {
                    for &(j, wj) in &foot {
                        k.add(i, j, l.fastener_stiffness * wi * wj);
                        c.add(i, j, l.fastener_damping * wi * wj);
                    }
                }
                for &(i, wi) in &wt {
                    for &(j, wj) in &wt {
                        k.add(i, j, roll * wi * wj);
                    }
                }
            }
        }
        c.extend_scaled(&m, s.rayleigh_alpha);
        c.extend_scaled(&k, s.rayleigh_beta);
        let newmark = SparseNewmark::new(&m, &c, &k, s.newmark, dt).map_err(|source| SolverError::Numerics { model: "track (lateral rails)", source })?;
        Ok(LateralRails { newmark, xs, first, dofs: n, head_lever: l.shear_centre_below_top })
    }

    /// Add the loads of a wheel on `rail` at `x`: its lateral force at the head, N, and the
    /// moment of its contact forces about the head's top centre line, N m.
    pub fn add_wheel_load(&self, rail: usize, x: f64, lateral: f64, moment: f64, load: &mut [f64]) {
        let Some((wv, wt)) = weights(&self.xs, self.first[rail], x) else { return };
        for (i, w) in wv {
            load[i] += lateral * w;
        }
        // The lateral force acts `head_lever` above the shear centre: its moment there.
        for (i, w) in wt {
            load[i] += (moment + self.head_lever * lateral) * w;
        }
    }

    /// The loads of a wheel on `rail` at `x` ([`LateralRails::add_wheel_load`]) as
    /// `(DOF, load)` (none off the rails).
    pub fn wheel_load(&self, rail: usize, x: f64, lateral: f64, moment: f64) -> Vec<(usize, f64)> {
        let Some((wv, wt)) = weights(&self.xs, self.first[rail], x) else { return Vec::new() };
        wv.into_iter().map(|(i, w)| (i, lateral * w)).chain(wt.into_iter().map(|(i, w)| (i, (moment + self.head_lever * lateral) * w))).collect()
    }

    /// The lateral displacement of the top of the head of `rail` at `x` in `u` (0 off the rails).
    pub fn head(&self, rail: usize, x: f64, u: &[f64]) -> f64 {
        let Some((wv, wt)) = weights(&self.xs, self.first[rail], x) else { return 0.0 };
        wv.iter().map(|(i, w)| w * u[*i]).sum::<f64>() + self.head_lever * wt.iter().map(|(i, w)| w * u[*i]).sum::<f64>()
    }

    /// The weights of [`LateralRails::head`] over the DOFs.
    pub fn head_weights(&self, rail: usize, x: f64) -> Vec<(usize, f64)> {
        let Some((wv, wt)) = weights(&self.xs, self.first[rail], x) else { return Vec::new() };
        wv.into_iter().chain(wt.into_iter().map(|(i, w)| (i, self.head_lever * w))).collect()
    }

    /// One step (or, `dt = 0`, the static equilibrium) under `load`, with the history load of
    /// `current` if the caller keeps it ([`LateralRails::add_history_load`]).
    pub fn advance(&mut self, dt: f64, current: &State, history: Option<&[f64]>, load: &[f64], trial: &mut State) -> Result<(), SolverError> {
        self.newmark.advance_with_history(dt, current, history, load, trial).map_err(|source| SolverError::Numerics { model: "track (lateral rails)", source })
    }

    /// The inertia and damping load of `current` for the next step, added to `out`.
    pub fn add_history_load(&mut self, current: &State, out: &mut [f64]) {
        self.newmark.add_history_load(current, out);
    }

    pub fn zeros(&self) -> State {
        State::zeros(self.dofs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 16: a lateral point load on the rail, on the fasteners' lateral springs, against
    /// Hetenyi's beam on an elastic foundation with the lateral EI and the fasteners smeared
    /// (`k = k_f / spacing`): `w_max = P β / (2k)`, `β = (k / 4EI)^(1/4)`. The rail is fine between
    /// the fasteners and the load acts midway between two of them and on one; the mean of the two
    /// stands for the smeared foundation. The load acts at the shear centre, and the fasteners
    /// act there too, so bending and twist stay apart.
    #[test]
    fn lateral_rail_on_fasteners_matches_hetenyi() {
        let section = SlabTrackSection { x_start: -40.0, length: 80.0, rail_elements_per_fastener: 8, lateral: LateralSection { shear_centre_above_foot: 0.0, ..Default::default() }, ..Default::default() };
        let mesh = TrackMesh::rails_only(&section);
        // Fasteners of the rails-only mesh: every spacing.
        let mesh = TrackMesh { fasteners: (0..=(80.0 / 0.63) as usize).map(|i| -40.0 + 0.315 + i as f64 * 0.63).collect(), ..mesh };
        let mut rails = LateralRails::new(&section, &mesh, 1e-4).unwrap();
        let l = &section.lateral;
        let k = l.fastener_stiffness / section.fastener.spacing;
        let ei = section.rail.youngs_modulus * l.second_moment;
        let beta = (k / (4.0 * ei)).powf(0.25);
        let p = 3.0e4;
        let hetenyi = p * beta / (2.0 * k);
        let mut deflections = Vec::new();
        for x in [mesh.fasteners[63], 0.5 * (mesh.fasteners[63] + mesh.fasteners[64])] {
            let mut load = vec![0.0; rails.dofs];
            // At the shear centre: the moment cancels the head's lever.
            rails.add_wheel_load(0, x, p, -l.shear_centre_below_top * p, &mut load);
            let mut s = rails.zeros();
            let current = rails.zeros();
            rails.advance(0.0, &current, None, &load, &mut s).unwrap();
            let (wv, _) = weights(&rails.xs, 0, x).unwrap();
            deflections.push(wv.iter().map(|(i, w)| w * s.u[*i]).sum::<f64>());
            // The other rail does not move; the twist stays zero.
            assert!(s.u[rails.first[1]..].iter().all(|v| v.abs() < 1e-15));
        }
        let mean = 0.5 * (deflections[0] + deflections[1]);
        println!("lateral rail: {:.4} mm on a fastener, {:.4} mm between, Hetenyi {:.4} mm (beta s = {:.2})", deflections[0] * 1e3, deflections[1] * 1e3, hetenyi * 1e3, beta * 0.63);
        assert!((mean / hetenyi - 1.0).abs() < 0.01, "mean {mean} against {hetenyi}");
    }
}
