//! What the soil benches share: a soil setup under a track's support points.

use tttz_protocol::ports::TRACK_INTERFACE_DISPLACEMENT;
use tttz_protocol::{PortSpec, Setup};

/// The continuum soil `section` under three lines of support points (y = -1.2, 0, 1.2 m) every
/// 0.63 m (a fastener bay) from `x_min + 0.2` to `x_max - 0.2` m, 0.63 m² each, stepping with
/// `dt` (`n_tm` partner steps of `dt / n_tm`).
pub fn soil_under_track(section: String, x_min: f64, x_max: f64, dt: f64, n_tm: u32, interfaces: &str) -> Setup {
    let mut points = Vec::new();
    let mut x = x_min + 0.2;
    while x < x_max - 0.2 {
        for y in [-1.2, 0.0, 1.2] {
            points.push([x, y, 0.0]);
        }
        x += 0.63;
    }
    let n = points.len();
    let areas = vec![0.63 * 1.0; n];
    Setup {
        dt,
        dt_r: dt / n_tm as f64,
        n_tm,
        duration: 1.0,
        model: "continuum".into(),
        section,
        interfaces: interfaces.into(),
        upstream: vec![PortSpec { name: TRACK_INTERFACE_DISPLACEMENT.into(), len: n, points, areas, cells: None, support_areas: vec![] }],
    }
}
