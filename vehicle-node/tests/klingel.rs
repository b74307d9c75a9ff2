//! Issue 16: Klingel's kinematic oscillation. A free wheelset (no suspension) on coned wheels of
//! conicity λ, started from a lateral offset, rolls along a sinusoid of wavelength
//! `2π sqrt(r0 b0 / λ)` (r0 the rolling radius, b0 half the distance between the contact points)
//! when it runs slowly enough for inertia not to matter: the creep forces of the spatial contact
//! (geometry from the profiles, Hertz normal force, Kalker creep) steer it.

use nalgebra::{DMatrix, DVector};
use tttz_numerics::newmark::{NewmarkCoefficients, NewmarkParameters};
use vehicle_node::hertz::Hertz;
use vehicle_node::wheel_rail::creep::{CreepLaw, KalkerTable, Saturation};
use vehicle_node::wheel_rail::geometry::{ContactTable, Placement};
use vehicle_node::wheel_rail::profile::Profile;
use vehicle_node::wheel_rail::{WheelRail, WheelsetMotion};

/// A cone of conicity `lambda` (a flange-less tread wide enough for the shifts here) on a rail
/// head of radius 300 mm with a steep gauge face, not canted.
fn coned_contact(lambda: f64) -> WheelRail {
    let (wheel, rail) = Profile::cone_on_round_head(lambda);
    let placement = Placement { r0: 0.46, gauge: 1.435, gauge_depth: 0.016, cant: 0.0, rail_height: 0.176, taping_line: 0.7465 };
    let table = ContactTable::new(&wheel, &rail, placement, 0.012, 5e-5).unwrap();
    let (e, nu) = (2.059e11, 0.28);
    let creep = CreepLaw { table: KalkerTable::standard(), shear_modulus: e / (2.0 * (1.0 + nu)), poisson: nu, friction: 0.3, saturation: Saturation::ShenHedrickElkins };
    WheelRail::new(table, Hertz::new("conical", None, 0.46).unwrap(), creep, e / (2.0 * (1.0 - nu * nu)))
}

/// A guess of the conicity (the start needs both wheels in contact).
fn lambda_guess(contact: &WheelRail) -> f64 {
    contact.table.equivalent_conicity(2e-3).abs() + 0.01
}

/// The lateral motion of a free wheelset (y, z, φ, ψ; mass 2400 kg, roll and yaw inertia 1200
/// kg m², axle load 140 kN from gravity) at `speed` from `y0`, every `dt` for `time`.
fn free_wheelset(contact: &WheelRail, speed: f64, y0: f64, dt: f64, time: f64) -> Vec<(f64, f64)> {
    let m = DMatrix::from_diagonal(&DVector::from_vec(vec![2400.0, 2400.0, 1200.0, 1200.0]));
    let gravity = DVector::from_vec(vec![0.0, 140.0e3, 0.0, 0.0]);
    let c = NewmarkCoefficients::new(NewmarkParameters::default(), dt);
    let rails = WheelsetMotion::default();
    let q = |u: &DVector<f64>, v: &DVector<f64>| {
        let motion = WheelsetMotion { u: [u[0], u[1], u[2], u[3]], v: [v[0], v[1], v[2], v[3]], ..rails };
        DVector::from_row_slice(&contact.wheelset(&motion, speed, true).q)
    };
    // Static start on the rails at the offset: the vertical equilibrium by Newton.
    let z0 = contact.hertz.compression(70.0e3) + lambda_guess(contact) * y0.abs();
    let (mut u, mut v, mut a) = (DVector::from_vec(vec![y0, z0, 0.0, 0.0]), DVector::zeros(4), DVector::zeros(4));
    for _ in 0..100 {
        let motion = WheelsetMotion { u: [u[0], u[1], u[2], u[3]], ..rails };
        let f = DVector::from_row_slice(&contact.wheelset(&motion, speed, false).q);
        let r = (&gravity + &f).rows(1, 2).clone_owned();
        let h = 1e-9;
        let mut jac = DMatrix::zeros(2, 2);
        for j in 0..2 {
            let mut up = u.clone();
            up[1 + j] += h;
            let motion = WheelsetMotion { u: [up[0], up[1], up[2], up[3]], ..rails };
            let fj = DVector::from_row_slice(&contact.wheelset(&motion, speed, false).q);
            for i in 0..2 {
                jac[(i, j)] = (fj[1 + i] - f[1 + i]) / h;
            }
        }
        let d = jac.lu().solve(&r).unwrap();
        u[1] -= d[0];
        u[2] -= d[1];
        if d.amax() < 1e-14 {
            break;
        }
    }
    let mut path = Vec::new();
    let steps = (time / dt) as usize;
    for step in 0..steps {
        // Newmark with the contact forces by Newton (finite-difference Jacobian).
        let (u0, v0, a0) = (u.clone(), v.clone(), a.clone());
        let rate = |u1: &DVector<f64>| DVector::from_fn(4, |i, _| c.update(u0[i], v0[i], a0[i], u1[i]).0);
        let accel = |u1: &DVector<f64>| DVector::from_fn(4, |i, _| c.update(u0[i], v0[i], a0[i], u1[i]).1);
        for _ in 0..50 {
            let r = &m * accel(&u) - &gravity - q(&u, &rate(&u));
            let mut jac = DMatrix::zeros(4, 4);
            let base = q(&u, &rate(&u));
            for j in 0..4 {
                let mut up = u.clone();
                up[j] += 1e-9;
                let fj = q(&up, &rate(&up));
                for i in 0..4 {
                    jac[(i, j)] = m[(i, j)] * c.c0 - (fj[i] - base[i]) / 1e-9;
                }
            }
            let d = jac.lu().solve(&r).unwrap();
            u -= &d;
            if d.amax() < 1e-13 {
                break;
            }
        }
        v = rate(&u);
        a = accel(&u);
        path.push(((step + 1) as f64 * dt * speed, u[0]));
    }
    path
}

/// Klingel's formula neglects the roll of the wheelset: rolling by `λ y / b0` as it shifts, it
/// moves its contact points, `r0` below the axle, by `(1 + λ r0 / b0)` times the shift, which
/// lengthens the wave by about half of `λ r0 / b0` (0.8% at λ = 1/40; 1.8% at 0.05).
#[test]
fn a_free_coned_wheelset_runs_with_klingels_wavelength() {
    let lambda = 1.0 / 40.0;
    let contact = coned_contact(lambda);
    let centre = contact.table.left(0.0);
    let (r0, b0) = (centre.radius, -centre.offset);
    let klingel = 2.0 * std::f64::consts::PI * (r0 * b0 / lambda).sqrt();
    let speed = 1.0;
    let path = free_wheelset(&contact, speed, 2e-3, 5e-3, 3.0 * klingel / speed);
    // Upward zero crossings of the lateral displacement: one per wavelength.
    let crossings: Vec<f64> = path.windows(2).filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0).map(|w| w[0].0 + (w[1].0 - w[0].0) * (-w[0].1) / (w[1].1 - w[0].1)).collect();
    assert!(crossings.len() >= 2, "no oscillation: {:?}", &path[path.len() - 5..]);
    let wavelength = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    println!("conicity {lambda}: wavelength {wavelength:.3} m, Klingel {klingel:.3} m (r0 {r0:.4} m, b0 {b0:.4} m)");
    assert!((wavelength / klingel - 1.0).abs() < 0.02, "wavelength {wavelength} m against Klingel's {klingel} m");
}
