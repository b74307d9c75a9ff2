//! CRH2 cars in space (paper section 2.2, Fig. 5): car body and two bogie frames with 5 DOFs
//! each (lateral y, bounce z, roll φ, pitch β, yaw ψ), four wheelsets with 4 each (y, z, φ, ψ;
//! the spin is the rolling, at constant speed): 31 DOFs per car. Primary suspension per axle
//! box and secondary per bogie side as springs and dampers along X, Y and Z (Tables A.1, A.2),
//! the secondary lateral dampers, the anti-yaw dampers, and the wheelsets' gyroscopic coupling
//! of roll and yaw. The wheel-rail forces are added by the solver ([`crate::spatial_train`]).
//!
//! Axes: x forward (the direction of travel), y to the right, z downward; rotations φ, β, ψ about
//! x, y, z (right-handed). A point at offset `(a, b, c)` from a body's centre of gravity moves
//! `δ = u + θ × r`: `δx = β c - ψ b`, `δy = y + ψ a - φ c`, `δz = z + φ b - β a` (small angles).

use nalgebra::{DMatrix, DVector};

use crate::crh2::{CarParameters, Crh2Section};

/// DOFs of one car.
pub const CAR_DOFS: usize = 31;

/// The DOFs of one rigid body (global indices); `pitch` is `None` for a wheelset.
#[derive(Debug, Clone, Copy)]
pub struct BodyDofs {
    pub y: usize,
    pub z: usize,
    pub roll: usize,
    pub pitch: Option<usize>,
    pub yaw: usize,
}

impl BodyDofs {
    /// A car body or bogie frame whose 5 DOFs start at `first`.
    fn frame(first: usize) -> Self {
        BodyDofs { y: first, z: first + 1, roll: first + 2, pitch: Some(first + 3), yaw: first + 4 }
    }

    /// A wheelset whose 4 DOFs start at `first`.
    fn wheelset(first: usize) -> Self {
        BodyDofs { y: first, z: first + 1, roll: first + 2, pitch: None, yaw: first + 3 }
    }

    /// Weights of the displacement of the body-fixed point `(a, b, c)` along x, y and z.
    pub fn point(&self, a: f64, b: f64, c: f64) -> [Vec<(usize, f64)>; 3] {
        let mut dx = vec![(self.yaw, -b)];
        let mut dz = vec![(self.z, 1.0), (self.roll, b)];
        if let Some(p) = self.pitch {
            dx.push((p, c));
            dz.push((p, -a));
        }
        [dx, vec![(self.y, 1.0), (self.yaw, a), (self.roll, -c)], dz]
    }
}

/// One wheelset of the train: its DOFs, its car, and its x at t = 0.
#[derive(Debug, Clone)]
pub struct Wheelset {
    pub dofs: BodyDofs,
    pub car: usize,
    pub x0: f64,
}

/// The linear part of the spatial train: matrices, gravity load, wheelsets.
pub struct SpatialTrainModel {
    pub m: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub k: DMatrix<f64>,
    pub gravity: DVector<f64>,
    pub wheelsets: Vec<Wheelset>,
    /// The car bodies' and bogies' DOFs, per car: body, front bogie, rear bogie.
    pub frames: Vec<[BodyDofs; 3]>,
}

/// `value (p - q)(p - q)ᵀ` into `a`: a spring or damper between two points' displacements.
fn link(a: &mut DMatrix<f64>, p: &[(usize, f64)], q: &[(usize, f64)], value: f64) {
    let both: Vec<(usize, f64)> = p.iter().copied().chain(q.iter().map(|&(i, w)| (i, -w))).collect();
    for &(i, wi) in &both {
        for &(j, wj) in &both {
            a[(i, j)] += value * wi * wj;
        }
    }
}

/// Springs and dampers along x, y, z between a point of one body and a point of another.
struct Connection<'a> {
    k: &'a mut DMatrix<f64>,
    c: &'a mut DMatrix<f64>,
}

impl Connection<'_> {
    fn add(&mut self, (a, pa): (&BodyDofs, [f64; 3]), (b, pb): (&BodyDofs, [f64; 3]), stiffness: [f64; 3], damping: [f64; 3]) {
        let (p, q) = (a.point(pa[0], pa[1], pa[2]), b.point(pb[0], pb[1], pb[2]));
        for axis in 0..3 {
            if stiffness[axis] != 0.0 {
                link(self.k, &p[axis], &q[axis], stiffness[axis]);
            }
            if damping[axis] != 0.0 {
                link(self.c, &p[axis], &q[axis], damping[axis]);
            }
        }
    }
}

impl SpatialTrainModel {
    pub fn new(s: &Crh2Section) -> Self {
        let n = CAR_DOFS * s.consist.len();
        let (mut m, mut c, mut k) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n), DMatrix::zeros(n, n));
        let mut gravity = DVector::zeros(n);
        let mut wheelsets = Vec::new();
        let mut frames = Vec::new();
        for ci in 0..s.consist.len() {
            let p: &CarParameters = s.car(ci);
            let o = ci * CAR_DOFS;
            let body = BodyDofs::frame(o);
            let bogies = [BodyDofs::frame(o + 5), BodyDofs::frame(o + 10)];
            frames.push([body, bogies[0], bogies[1]]);
            let mut mass = |b: &BodyDofs, mass: f64, roll: f64, pitch: f64, yaw: f64| {
                m[(b.y, b.y)] = mass;
                m[(b.z, b.z)] = mass;
                m[(b.roll, b.roll)] = roll;
                if let Some(pi) = b.pitch {
                    m[(pi, pi)] = pitch;
                }
                m[(b.yaw, b.yaw)] = yaw;
                gravity[b.z] = mass * s.gravity;
            };
            mass(&body, p.body_mass, p.body_roll_inertia, p.body_pitch_inertia, p.body_yaw_inertia);
            for bogie in &bogies {
                mass(bogie, p.bogie_mass, p.bogie_roll_inertia, p.bogie_pitch_inertia, p.bogie_yaw_inertia);
            }
            let (hc, ht, hw) = (p.body_cg_above_secondary, p.secondary_above_bogie_cg, p.bogie_cg_above_axle);
            let mut conn = Connection { k: &mut k, c: &mut c };
            for (b, bogie) in bogies.iter().enumerate() {
                let sb = if b == 0 { p.half_bogie_spacing } else { -p.half_bogie_spacing };
                for side in [-1.0, 1.0] {
                    // Secondary suspension (air springs, lateral dampers), below the body's and
                    // above the bogie's centre of gravity (z downward).
                    let y = side * s.secondary_half_spacing;
                    conn.add((&body, [sb, y, hc]), (bogie, [0.0, y, -ht]), [p.secondary_stiffness_x, p.secondary_stiffness_y, p.secondary_stiffness], [0.0, p.secondary_damping_y, p.secondary_damping]);
                    // Anti-yaw dampers, longitudinal, at their own lateral spacing.
                    let y = side * p.anti_yaw_half_spacing;
                    conn.add((&body, [sb, y, hc]), (bogie, [0.0, y, -ht]), [0.0; 3], [p.anti_yaw_damping, 0.0, 0.0]);
                }
                for j in 0..2 {
                    let w = 2 * b + j;
                    let sw = if j == 0 { p.half_wheelbase } else { -p.half_wheelbase };
                    let ws = BodyDofs::wheelset(o + 15 + 4 * w);
                    m[(ws.y, ws.y)] = p.wheelset_mass;
                    m[(ws.z, ws.z)] = p.wheelset_mass;
                    m[(ws.roll, ws.roll)] = p.wheelset_roll_inertia;
                    m[(ws.yaw, ws.yaw)] = p.wheelset_yaw_inertia;
                    gravity[ws.z] = p.wheelset_mass * s.gravity;
                    // The spin's gyroscopic coupling, Ω = V / r0 about -y: M_x = I_x φ'' + I_s Ω ψ',
                    // M_z = I_z ψ'' - I_s Ω φ'.
                    let gyro = p.wheelset_spin_inertia * s.speed / p.wheel_radius;
                    conn.c[(ws.roll, ws.yaw)] += gyro;
                    conn.c[(ws.yaw, ws.roll)] -= gyro;
                    for side in [-1.0, 1.0] {
                        let y = side * s.primary_half_spacing;
                        conn.add((bogie, [sw, y, hw]), (&ws, [0.0, y, 0.0]), [p.primary_stiffness_x, p.primary_stiffness_y, p.primary_stiffness], [p.primary_damping_x, p.primary_damping_y, p.primary_damping]);
                    }
                    let x0 = s.first_wheelset_x - ci as f64 * s.car_length - p.half_bogie_spacing + sb - p.half_wheelbase + sw;
                    wheelsets.push(Wheelset { dofs: ws, car: ci, x0 });
                }
            }
        }
        SpatialTrainModel { m, c, k, gravity, wheelsets, frames }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section() -> Crh2Section {
        Crh2Section { consist: vec!["motor".into()], ..Crh2Section::default() }
    }

    /// Rigid motions of the whole car stretch no spring: a lateral shift, a bounce, and a yaw or
    /// roll of all bodies about one axis (the bodies at their offsets).
    #[test]
    fn rigid_motions_of_the_car_load_no_spring() {
        let s = section();
        let model = SpatialTrainModel::new(&s);
        let p = s.car(0);
        let [body, front, rear] = model.frames[0];
        let mut lateral = DVector::zeros(CAR_DOFS);
        let mut bounce = DVector::zeros(CAR_DOFS);
        let mut yaw = DVector::zeros(CAR_DOFS);
        for b in [&body, &front, &rear] {
            lateral[b.y] = 1.0;
            bounce[b.z] = 1.0;
        }
        for w in &model.wheelsets {
            lateral[w.dofs.y] = 1.0;
            bounce[w.dofs.z] = 1.0;
        }
        // Yaw ψ of the whole car about the body's centre: every body yaws ψ and moves laterally
        // by ψ a at its x offset a.
        for (b, a) in [(&body, 0.0), (&front, p.half_bogie_spacing), (&rear, -p.half_bogie_spacing)] {
            yaw[b.yaw] = 1.0;
            yaw[b.y] = a;
        }
        for (w, wheelset) in model.wheelsets.iter().enumerate() {
            let a = if w < 2 { p.half_bogie_spacing } else { -p.half_bogie_spacing } + if w % 2 == 0 { p.half_wheelbase } else { -p.half_wheelbase };
            yaw[wheelset.dofs.yaw] = 1.0;
            yaw[wheelset.dofs.y] = a;
        }
        for (name, u) in [("lateral", &lateral), ("bounce", &bounce), ("yaw", &yaw)] {
            let f = &model.k * u;
            assert!(f.amax() < 1e-6 * model.k.amax(), "{name}: spring forces {}", f.amax());
        }
        // Stiffness and the non-gyroscopic damping are symmetric; the gyroscopic part is skew.
        assert!((&model.k - model.k.transpose()).amax() < 1e-9 * model.k.amax());
        let skew = &model.c + model.c.transpose();
        let w = &model.wheelsets[0].dofs;
        assert!(skew[(w.roll, w.yaw)].abs() < 1e-9, "gyroscopic terms are skew");
        assert!(model.c[(w.roll, w.yaw)] > 0.0);
        // Gravity: the car's weight.
        let weight: f64 = model.gravity.iter().sum();
        assert!((weight - p.mass() * s.gravity).abs() < 1e-6 * weight);
    }
}
