//! Wheel-rail contact geometry, precomputed once over the wheelset's lateral shift on the rail
//! (the "track line" method of Zhai's vehicle-track dynamics, one contact point per wheel).
//!
//! The left wheel and rail in the track's cross-section (y to the right, toward the track
//! centre for the left rail; z downward from the axle): the rail profile canted by `cant`
//! toward the track centre about its foot and placed so that its gauge face, `gauge_depth`
//! below its top, lies at half the gauge; the wheel's taping line at `taping_line` from the
//! track centre. For a wheelset shifted by `e` (to the right, relative to the rail), the wheel
//! surface lies `R(y + taping_line - e)` below the axle, the rail surface `D(y)`; the contact is
//! where `R - D` is largest: there both surfaces have the slope `tan δ` (δ the contact angle).
//! The table holds, per `e`: the lift `Δz(e)` (how much further the wheel surface reaches down
//! than at e = 0: the vertical approach of wheel and rail grows by it), δ, the rolling radius,
//! the contact point's lateral offset from the wheelset centre and from the rail head's centre,
//! and both profiles' curvatures across the track there (positive convex). The right wheel is
//! the mirror image: its table entry at `e` is the left one's at `-e`.
//!
//! The wheelset's roll turns the contact normal by the roll angle (the solver adds it); the
//! yaw's shift of the contact point along the track is neglected.

use super::profile::{Profile, STEP};
use tttz_node::SolverError;

/// How the profiles are placed in the track (m, rad).
#[derive(Debug, Clone, Copy)]
pub struct Placement {
    /// Nominal rolling radius (at the taping line), m.
    pub r0: f64,
    /// Track gauge, measured `gauge_depth` below the rail tops, m (1.435, 0.016).
    pub gauge: f64,
    pub gauge_depth: f64,
    /// Rail cant toward the track centre, rad (atan(1/40)).
    pub cant: f64,
    /// Rail height (top of head above the foot), m: the cant turns the rail about its foot.
    pub rail_height: f64,
    /// Lateral distance of each wheel's taping line from the track centre, m (half the
    /// back-to-back distance plus the taping line's distance from the flange back).
    pub taping_line: f64,
}

/// The contact at one shift `e` of the left wheel.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactPoint {
    /// m, the vertical approach's growth over e = 0.
    pub lift: f64,
    /// Contact angle, rad: the normal on the wheel is `(sin δ, -cos δ)` in (y, z).
    pub angle: f64,
    /// Rolling radius, m.
    pub radius: f64,
    /// Lateral offset of the contact point from the wheelset centre (negative: the left
    /// wheel) and from the rail head's centre line, m.
    pub offset: f64,
    pub rail_offset: f64,
    /// Curvatures across the track of the wheel and the rail profile at the contact, 1/m
    /// (positive convex toward the other body).
    pub wheel_curvature: f64,
    pub rail_curvature: f64,
}

/// The table over the lateral shift of the left wheel on its rail.
#[derive(Debug, Clone)]
pub struct ContactTable {
    pub e0: f64,
    pub de: f64,
    pub points: Vec<ContactPoint>,
    pub placement: Placement,
}

/// The rail surface `D(y)` in the track frame: the canted, placed profile as depth below the
/// wheels' axle height at e = 0 minus a constant, single-valued in y (the upper envelope up to
/// where the gauge face turns vertical).
fn rail_surface(rail: &Profile, p: &Placement) -> Result<(Profile, f64), SolverError> {
    let (c, s) = (p.cant.cos(), p.cant.sin());
    let h = p.rail_height;
    // Points of the upright profile (u toward the gauge side, w depth below the crown) turned
    // about the foot centre (0, h): the top leans toward +y.
    let n = rail.z.len();
    let turned: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let (u, w) = (rail.y0 + k as f64 * STEP, rail.z[k]);
            let up = h - w;
            (u * c + up * s, h - (-u * s + up * c))
        })
        .collect();
    let top = turned.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    // Single-valued in y: keep the points while y increases.
    let mut curve: Vec<(f64, f64)> = Vec::with_capacity(n);
    for &(y, w) in &turned {
        if curve.last().is_none_or(|l: &(f64, f64)| y > l.0 + 1e-9) {
            curve.push((y, w - top));
        } else {
            break;
        }
    }
    // The gauge point: the gauge side of the head at gauge_depth below the top.
    let gauge_y = curve
        .windows(2)
        .rev()
        .find(|w| (w[0].1 - p.gauge_depth) * (w[1].1 - p.gauge_depth) <= 0.0)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (p.gauge_depth - w[0].1) / (w[1].1 - w[0].1 + 1e-300))
        .ok_or_else(|| SolverError::config("vehicle.contact.rail_profile", format!("the rail profile does not reach {} mm below its top on the gauge side", p.gauge_depth * 1e3)))?;
    let shift = -0.5 * p.gauge - gauge_y;
    let head_centre = (h * s) + shift;
    let placed: Vec<(f64, f64)> = curve.iter().map(|&(y, w)| (y + shift, w)).collect();
    Ok((Profile::from_points(&placed, "vehicle.contact.rail_profile")?, head_centre))
}

impl ContactTable {
    /// The table over `e` in `[-e_max, e_max]` every `de`, for the left wheel (`wheel`: y from
    /// the taping line toward the flange, z the radius' increase over r0) on the left rail
    /// (`rail`: y from the head's centre toward the gauge side, z depth below the crown).
    pub fn new(wheel: &Profile, rail: &Profile, placement: Placement, e_max: f64, de: f64) -> Result<Self, SolverError> {
        let (surface, head_centre) = rail_surface(rail, &placement)?;
        let y_t = placement.taping_line;
        // R(y) - D(y) over the rail surface, for a shift e; the wheel's y for a track y.
        let wheel_at = |y: f64, e: f64| wheel.at(y + y_t - e).map(|(z, s, c)| (placement.r0 + z, s, c));
        let best = |e: f64| -> Option<(f64, f64)> {
            let mut best: Option<(f64, f64)> = None;
            for k in 0..surface.z.len() {
                let y = surface.y0 + k as f64 * STEP;
                let Some((r, _, _)) = wheel_at(y, e) else { continue };
                let f = r - surface.z[k];
                if best.is_none_or(|b| f > b.1) {
                    best = Some((y, f));
                }
            }
            best
        };
        let (_, f0) = best(0.0).ok_or_else(|| SolverError::config("vehicle.contact", "the wheel and rail profiles do not overlap across the track at the centred wheelset"))?;
        let steps = (e_max / de).round() as usize;
        let mut points = Vec::with_capacity(2 * steps + 1);
        for k in 0..=2 * steps {
            let e = -(steps as f64) * de + k as f64 * de;
            let (y, f) = best(e).ok_or_else(|| SolverError::config("vehicle.contact", format!("no contact of wheel and rail at a lateral shift of {:.1} mm: the profiles do not overlap (give wider profiles or a smaller shift)", e * 1e3)))?;
            let (r, ws, wc) = wheel_at(y, e).expect("found above");
            let (_, rs, rc) = surface.at(y).expect("on the surface");
            // Both slopes agree at a smooth contact; the rail's is the sharper one at a corner.
            let slope = rs;
            let _ = ws;
            points.push(ContactPoint {
                lift: f - f0,
                angle: slope.atan(),
                radius: r,
                offset: y - e,
                rail_offset: y - head_centre,
                // The wheel surface lies R(y) below the axle: convex toward the rail where R
                // has a maximum (R'' < 0); the rail convex where D has a minimum (D'' > 0).
                wheel_curvature: -wc / (1.0 + ws * ws).powf(1.5),
                rail_curvature: rc / (1.0 + rs * rs).powf(1.5),
            });
        }
        Ok(ContactTable { e0: -(steps as f64) * de, de, points, placement })
    }

    /// The left wheel's contact at shift `e` (linear interpolation; clamped at the ends).
    pub fn left(&self, e: f64) -> ContactPoint {
        let n = self.points.len();
        let s = ((e - self.e0) / self.de).clamp(0.0, (n - 1) as f64);
        let i = (s.floor() as usize).min(n - 2);
        let w = s - i as f64;
        let (a, b) = (&self.points[i], &self.points[i + 1]);
        let l = |x: f64, y: f64| x + (y - x) * w;
        ContactPoint {
            lift: l(a.lift, b.lift),
            angle: l(a.angle, b.angle),
            radius: l(a.radius, b.radius),
            offset: l(a.offset, b.offset),
            rail_offset: l(a.rail_offset, b.rail_offset),
            wheel_curvature: l(a.wheel_curvature, b.wheel_curvature),
            rail_curvature: l(a.rail_curvature, b.rail_curvature),
        }
    }

    /// The right wheel's contact at its shift `e` on the right rail: the mirror of the left
    /// one at `-e` (offsets positive to the right).
    pub fn right(&self, e: f64) -> ContactPoint {
        let p = self.left(-e);
        ContactPoint { offset: -p.offset, rail_offset: -p.rail_offset, ..p }
    }

    /// The rolling radius difference `r_R - r_L` at a lateral shift `y` of the wheelset to
    /// the right (positive for coned wheels: the right wheel rolls nearer its flange).
    pub fn radius_difference(&self, y: f64) -> f64 {
        self.right(y).radius - self.left(y).radius
    }

    /// Equivalent conicity at amplitude `a` (harmonic linearisation, UIC 519 / EN 15302's
    /// principle): `λ = (1 / (π a)) ∫₀^{2π} Δr(a sin θ) sin θ dθ / 2`, the cone whose rolling
    /// radius difference `2 λ y` has the same first harmonic.
    pub fn equivalent_conicity(&self, a: f64) -> f64 {
        let n = 720;
        let integral: f64 = (0..n)
            .map(|k| {
                let th = (k as f64 + 0.5) * std::f64::consts::TAU / n as f64;
                self.radius_difference(a * th.sin()) * th.sin()
            })
            .sum::<f64>()
            * std::f64::consts::TAU
            / n as f64;
        integral / (2.0 * std::f64::consts::PI * a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cone of conicity λ on a rail head of radius 300 mm: the contact stays where the rail's
    /// slope is λ, so the rolling radius changes by λ e (down for the left wheel when the
    /// wheelset moves right, away from its flange), the contact angle is atan λ, and the
    /// equivalent conicity is λ.
    #[test]
    fn a_cone_on_a_round_rail_head() {
        let lambda = 1.0 / 40.0;
        let (wheel, rail) = Profile::cone_on_round_head(lambda);
        let placement = Placement { r0: 0.46, gauge: 1.435, gauge_depth: 0.016, cant: 0.0, rail_height: 0.176, taping_line: 0.7465 };
        let t = ContactTable::new(&wheel, &rail, placement, 0.008, 1e-4).unwrap();
        for e in [-0.006, -0.002, 0.0, 0.003, 0.006] {
            let p = t.left(e);
            assert!((p.angle - lambda.atan()).abs() < 2e-3, "e = {e}: angle {}", p.angle);
            let r0 = t.left(0.0).radius;
            assert!((p.radius - r0 + lambda * e).abs() < 2e-6, "e = {e}: radius {} vs {}", p.radius, r0 - lambda * e);
            assert!((t.right(e).radius - r0 - lambda * e).abs() < 2e-6);
        }
        assert!((t.equivalent_conicity(0.003) / lambda - 1.0).abs() < 0.01, "{}", t.equivalent_conicity(0.003));
        // The contact offset: about the taping line's distance from the centre; the lift grows
        // as the wheelset moves toward the left flange (the left wheel's radius grows: it
        // reaches lower).
        let p = t.left(-0.002);
        assert!((p.offset + 0.7465).abs() < 0.02, "{}", p.offset);
        assert!(p.lift > 0.0 && (p.rail_curvature - 1.0 / 0.3).abs() < 0.2, "{p:?}");
    }
}
