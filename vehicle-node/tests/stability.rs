//! Issue 16: the spatial CRH2 motor car's hunting stability. On rigid, smooth, straight rails at
//! 300 km/h, kicked laterally, its lateral motion decays, at the rate the quasi-linearised
//! system's least damped mode predicts; the linear critical speed (where that mode's growth rate
//! crosses zero) is printed and documented.
//!
//! The LMA wheel on CHN60 at 1:40 is far from a cone about the centre: the local conicity there
//! is about 0.02, the equivalent conicity 0.033 at 3 mm and 0.051 at 6 mm. Hunting analyses
//! linearise with the equivalent conicity of an amplitude (EN 15302: 3 mm); the tangent at the
//! centre (the lowest conicity) gives the low-frequency car-body hunting of new profiles, which
//! the nonlinear motion does not show (its amplitude brings the higher conicity).

use tttz_node::Solver;
use tttz_protocol::Setup;
use vehicle_node::spatial_train::SpatialTrain;

fn motor_car(speed: f64, dt: f64) -> SpatialTrain {
    let setup = Setup {
        dt,
        dt_r: dt,
        n_tm: 1,
        duration: 10.0,
        model: "crh2".into(),
        section: format!("consist = [\"motor\"]\nspeed = {speed}\nirregularity = {{ kind = \"none\" }}\n"),
        interfaces: String::new(),
        upstream: vec![],
    };
    SpatialTrain::new(&setup).expect("the motor car")
}

/// The amplitude of the quasi-linearisation, m (EN 15302's 3 mm).
const AMPLITUDE: f64 = 3e-3;

/// The least damped mode's growth rate, 1/s, at `speed`, m/s, linearised for a lateral motion of
/// `amplitude` (None: the tangent at the centre).
fn growth_rate(speed: f64, amplitude: Option<f64>) -> f64 {
    let mut train = motor_car(speed, 2e-4);
    let at = train.rest_on_rigid_rails().unwrap();
    train.linearised_at(&at, amplitude).largest_growth_rate()
}

#[test]
fn the_motor_car_is_stable_at_300_kmh_and_its_critical_speed_is_found() {
    let v = 300.0 / 3.6;
    let rate = growth_rate(v, Some(AMPLITUDE));
    println!("least damped mode at 300 km/h, linearised at 3 mm: growth rate {rate:.4} 1/s; the tangent at the centre: {:.4} 1/s", growth_rate(v, None));
    assert!(rate < 0.0, "unstable at 300 km/h: {rate}");
    // The linear critical speed: bisection on the growth rate between 300 and 1,500 km/h.
    let (mut lo, mut hi) = (v, 1500.0 / 3.6);
    if growth_rate(hi, Some(AMPLITUDE)) < 0.0 {
        println!("linear critical speed: above 1,500 km/h");
        return;
    }
    for _ in 0..20 {
        let mid = 0.5 * (lo + hi);
        if growth_rate(mid, Some(AMPLITUDE)) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 0.5 / 3.6 {
            break;
        }
    }
    println!("linear critical speed (equivalent conicity at 3 mm): {:.0} km/h", 1.8 * (lo + hi));
}

/// Kicked laterally (every wheelset and frame 3 mm off centre), the car's lateral motion dies
/// out, at the decay rate of the least damped mode linearised at 3 mm within a factor of 2 (the
/// kick excites several modes, and the amplitude falls through the range of the linearisation).
#[test]
fn a_lateral_kick_at_300_kmh_decays() {
    let (v, dt) = (300.0 / 3.6, 2e-4);
    let mut train = motor_car(v, dt);
    let at = train.rest_on_rigid_rails().unwrap();
    let rate = train.linearised_at(&at, Some(AMPLITUDE)).largest_growth_rate();
    let model = train.model();
    let mut kicked = at.clone();
    for frame in model.frames[0] {
        kicked.u[frame.y] += 3e-3;
    }
    for w in &model.wheelsets {
        kicked.u[w.dofs.y] += 3e-3;
    }
    let y_front = model.wheelsets[0].dofs.y;
    train.set_state(kicked);
    let nw = 8;
    let input = vec![0.0; 4 * nw];
    let mut out = vec![0.0; 4 * nw];
    let steps = (2.0 / dt) as usize;
    let mut y = Vec::with_capacity(steps);
    for k in 1..=steps {
        train.trial(k as f64 * dt, dt, &input, &mut out).unwrap();
        train.commit().unwrap();
        y.push(train.state().u[y_front]);
    }
    let amplitude = |s: &[f64]| s.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let (first, last) = (amplitude(&y[..steps / 4]), amplitude(&y[3 * steps / 4..]));
    let measured = (last / first).ln() / 1.5;
    println!("kicked at 300 km/h: lateral amplitude {:.3} mm -> {:.3} mm, decay rate {measured:.3} 1/s (least damped mode {rate:.3} 1/s)", first * 1e3, last * 1e3);
    assert!(last < 0.6 * first, "the kick does not die out: {first} -> {last}");
    assert!(rate < 0.0 && measured < 0.5 * rate && measured > 2.0 * rate, "decays at {measured} 1/s, the least damped mode at {rate} 1/s");
}
