//! The Hertz contact ellipse of two curved bodies (Johnson, *Contact Mechanics*, 1985, §4.2):
//! with the relative curvatures `A` and `B` (half the sums of the principal curvatures of both
//! surfaces in two perpendicular planes, `A <= B`), the ellipse's eccentricity `e` solves
//!
//! `B / A = ((1 / (1 - e²)) E(e) - K(e)) / (K(e) - E(e))`,
//!
//! and its semi-axis along the direction of A is `a³ = 3 N (K - E) / (2 π E* A e²)`, the other
//! `b = a sqrt(1 - e²)` (K, E the complete elliptic integrals of modulus e; E* the contact
//! modulus, `1/E* = (1 - ν1²)/E1 + (1 - ν2²)/E2`).

use std::f64::consts::PI;

/// Complete elliptic integrals K(k) and E(k) of modulus k (arithmetic-geometric mean).
pub fn elliptic_ke(k: f64) -> (f64, f64) {
    let (mut a, mut b) = (1.0, (1.0 - k * k).sqrt());
    let mut c2_sum = 0.5 * k * k;
    let mut power = 0.5;
    for _ in 0..40 {
        let (a1, b1) = (0.5 * (a + b), (a * b).sqrt());
        let c = 0.5 * (a - b);
        power *= 2.0;
        c2_sum += power * c * c;
        a = a1;
        b = b1;
        if c.abs() < 1e-16 * a {
            break;
        }
    }
    let kk = PI / (2.0 * a);
    (kk, kk * (1.0 - c2_sum))
}

/// `(K - E) / e²` without the cancellation at small e (→ π/4).
fn k_minus_e_over_e2(e: f64) -> f64 {
    if e < 1e-4 {
        return PI / 4.0 * (1.0 + 0.375 * e * e);
    }
    let (k, ee) = elliptic_ke(e);
    (k - ee) / (e * e)
}

/// `B / A` of the eccentricity e.
fn curvature_ratio(e: f64) -> f64 {
    if e < 1e-4 {
        return 1.0 + 1.5 * e * e;
    }
    let (k, ee) = elliptic_ke(e);
    (ee / (1.0 - e * e) - k) / (k - ee)
}

/// The semi-axes `(a, b)`, m, along the rolling direction and across, of the contact of normal
/// force `n`, N, for relative curvatures `k_rolling` and `k_across` (1/m: the sums of both
/// bodies' curvatures in those planes) and contact modulus `e_star`, Pa.
pub fn semi_axes(k_rolling: f64, k_across: f64, n: f64, e_star: f64) -> (f64, f64) {
    let (a_curv, b_curv) = (0.5 * k_rolling, 0.5 * k_across);
    let (small, large) = (a_curv.min(b_curv), a_curv.max(b_curv));
    let ratio = large / small;
    // Bisection for the eccentricity: the ratio grows from 1 with e.
    let (mut lo, mut hi) = (0.0, 1.0 - 1e-15);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if curvature_ratio(mid) < ratio {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-15 {
            break;
        }
    }
    let e = 0.5 * (lo + hi);
    let major = (3.0 * n * k_minus_e_over_e2(e) / (2.0 * PI * e_star * small)).cbrt();
    let minor = major * (1.0 - e * e).sqrt();
    // The major axis lies along the direction of the smaller curvature.
    if a_curv <= b_curv { (major, minor) } else { (minor, major) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elliptic_integrals() {
        let (k, e) = elliptic_ke(0.0);
        assert!((k - PI / 2.0).abs() < 1e-14 && (e - PI / 2.0).abs() < 1e-14);
        // Tabulated: K(sin 60°) = 2.156515648, E(sin 60°) = 1.211056028.
        let (k, e) = elliptic_ke((60f64).to_radians().sin());
        assert!((k - 2.156515648).abs() < 1e-9 && (e - 1.211056028).abs() < 1e-9, "{k} {e}");
    }

    /// Two spheres (A = B): Hertz's circle, `a³ = 3 N R / (4 E*)`; a wheel of radius 0.46 m on a
    /// rail head of 0.3 m under 70 kN: the ellipse of the textbooks, longer across the track.
    #[test]
    fn circle_and_wheel_on_rail() {
        let (r, n, es) = (0.02, 1000.0, 1.0e11);
        let (a, b) = semi_axes(2.0 / r, 2.0 / r, n, es);
        let hertz = (3.0 * n * (r / 2.0) / (4.0 * es)).cbrt();
        assert!((a / hertz - 1.0).abs() < 1e-6 && (b / hertz - 1.0).abs() < 1e-6, "{a} {b} {hertz}");
        let e_star = 2.059e11 / (2.0 * (1.0 - 0.28 * 0.28));
        let (a, b) = semi_axes(1.0 / 0.46, 1.0 / 0.3, 7.0e4, e_star);
        println!("wheel 0.46 m on rail head 0.3 m, 70 kN: a = {:.2} mm, b = {:.2} mm", a * 1e3, b * 1e3);
        // Rolling direction: the larger radius (0.46 m) -> the longer axis along x.
        assert!(a > b && a > 5e-3 && a < 9e-3 && b > 3e-3, "{a} {b}");
        // The ellipse's area times the mean pressure is the load: p0 = 3 N / (2 π a b) of a few GPa.
        let p0 = 3.0 * 7.0e4 / (2.0 * PI * a * b);
        assert!(p0 > 0.8e9 && p0 < 1.6e9, "{p0}");
    }
}
