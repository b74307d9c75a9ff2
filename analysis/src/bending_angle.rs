//! Bending angle θ_s of a settlement profile (the paper's Fig. 1, L15, L494): the angle
//! between the track on the unsettled bridge and on the settled embankment.
//!
//! Measured here as the largest chord slope of the settlement profile `S(x)`,
//! `θ = max_x |S(x + L/2) - S(x - L/2)| / L`, with `S` linearly interpolated between its
//! samples and the chord length `L` the length of track that has to follow the kink. With a
//! sharp kink, a shorter chord gives a larger angle, so `L` must be stated with the result.
//! Default [`DEFAULT_CHORD`] = 5.6 m, one CRTS III slab (the track's stiff unit). The Chinese
//! railway design code TB 10001 limits the settlement-induced angle at bridge-embankment
//! transitions to 1‰; the paper reports 0.267‰ after 30 jump steps (L494).
//!
//! Because `S` is piecewise linear, the chord difference is piecewise linear in the chord's
//! position with kinks only where a chord end meets a sample, so the chords with one end on a
//! sample give the exact maximum, with no sampling resolution to choose.

use serde::{Deserialize, Serialize};

use crate::peaks::interpolate;

/// Default chord length, m: one CRTS III slab (P5600 slab, 5.6 m long).
pub const DEFAULT_CHORD: f64 = 5.6;

/// Relative difference below which two chord slopes count as equal (rounding, not geometry).
const TIE: f64 = 1e-12;

/// The largest chord slope of a profile and where it occurs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BendingAngle {
    /// Bending angle, rad (the dimensionless chord slope; 1‰ = 1e-3).
    pub angle: f64,
    /// Centre of the chord where it occurs, m, in the profile's coordinate. If the largest slope
    /// holds over a stretch (a uniform ramp), the first such centre.
    pub x: f64,
}

/// Bending angle of the settlement profile `s` (m) sampled at the ascending positions `x` (m)
/// along the track, over a chord of length `chord` (m; [`DEFAULT_CHORD`] unless there is a reason).
///
/// Only chords lying wholly inside `[x[0], x[last]]` count. `None` if the profile is shorter than
/// the chord, has fewer than two samples, or `chord` is not positive and finite. If the slices
/// differ in length, the extra samples are ignored. A NaN in the profile gives a NaN angle.
pub fn bending_angle(x: &[f64], s: &[f64], chord: f64) -> Option<BendingAngle> {
    let n = x.len().min(s.len());
    if n < 2 || !(chord > 0.0 && chord.is_finite()) {
        return None;
    }
    let (x, s) = (&x[..n], &s[..n]);
    if !(x[n - 1] - x[0] >= chord) {
        return None;
    }
    // Every chord with one end on a sample, the other end interpolated: `(centre, ΔS)`.
    let mut chords: Vec<(f64, f64)> = Vec::with_capacity(2 * n);
    for (i, (&xi, &si)) in x.iter().zip(s).enumerate() {
        if xi - chord >= x[0] {
            chords.push((xi - 0.5 * chord, si - interpolate(x, s, xi - chord)));
        }
        // The first sample always starts a chord (interpolation clamps), against rounding.
        if i == 0 || xi + chord <= x[n - 1] {
            chords.push((xi + 0.5 * chord, interpolate(x, s, xi + chord) - si));
        }
    }
    chords.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Ties within rounding keep the first centre.
    let mut best: Option<BendingAngle> = None;
    for (centre, rise) in chords {
        let angle = rise.abs() / chord;
        if angle.is_nan() {
            return Some(BendingAngle { angle, x: centre });
        }
        if best.is_none_or(|b| angle > b.angle * (1.0 + TIE)) {
            best = Some(BendingAngle { angle, x: centre });
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(x0: f64, dx: f64, n: usize) -> Vec<f64> {
        (0..n).map(|i| x0 + dx * i as f64).collect()
    }

    #[test]
    fn linear_ramp_gives_its_slope_at_the_first_chord() {
        let x = grid(-10.0, 0.5, 101);
        for slope in [1.0e-3, -2.5e-4] {
            let s: Vec<f64> = x.iter().map(|xi| 0.002 + slope * xi).collect();
            let got = bending_angle(&x, &s, DEFAULT_CHORD).unwrap();
            assert!((got.angle - slope.abs()).abs() <= 1e-12 * slope.abs(), "{got:?}");
            assert!((got.x - (-10.0 + 0.5 * DEFAULT_CHORD)).abs() <= 1e-12, "{got:?}");
        }
    }

    #[test]
    fn smoothed_step_shorter_than_chord_gives_height_over_chord() {
        // S = 0 before x1, rises linearly by d over l < L, then stays at d.
        let (d, l, x1, chord) = (3.0e-3, 2.0, 20.0, DEFAULT_CHORD);
        let x = grid(0.0, 0.25, 201);
        let s: Vec<f64> = x.iter().map(|&xi| d * ((xi - x1) / l).clamp(0.0, 1.0)).collect();
        let got = bending_angle(&x, &s, chord).unwrap();
        assert!((got.angle - d / chord).abs() <= 1e-12 * d / chord, "{got:?}");
        // Every chord spanning the whole rise gives d/L; the first such centre is x1 + l - L/2.
        assert!((got.x - (x1 + l - 0.5 * chord)).abs() <= 1e-12, "{got:?}");
    }

    #[test]
    fn parabola_gives_the_largest_chord_averaged_slope() {
        // The chord slope of c x² over [x - L/2, x + L/2] is exactly 2 c x (the slope averaged
        // over the chord), largest at the last whole chord, centred at x_max - L/2.
        let c = 1.0e-4;
        let x = grid(0.0, 0.1, 201);
        let s: Vec<f64> = x.iter().map(|xi| c * xi * xi).collect();
        let got = bending_angle(&x, &s, DEFAULT_CHORD).unwrap();
        let centre = 20.0 - 0.5 * DEFAULT_CHORD;
        assert!((got.angle - 2.0 * c * centre).abs() <= 1e-9 * 2.0 * c * centre, "{got:?}");
        assert!((got.x - centre).abs() <= 1e-9, "{got:?}");
    }

    #[test]
    fn kink_between_samples_is_found_exactly() {
        // Coarse samples: S = 0 up to x = 10, then slope 1e-3. A chord of 3 m ending at 13 sees
        // the full 3e-3 / 3 = 1e-3 only once both ends are past the kink.
        let x = [0.0, 10.0, 20.0];
        let s = [0.0, 0.0, 0.01];
        let got = bending_angle(&x, &s, 3.0).unwrap();
        assert!((got.angle - 1.0e-3).abs() <= 1e-15, "{got:?}");
        assert!((got.x - 11.5).abs() <= 1e-12, "{got:?}");
    }

    #[test]
    fn profile_shorter_than_chord_or_degenerate_gives_none() {
        let x = grid(0.0, 1.0, 5); // 4 m long
        let s = [0.0; 5];
        assert!(bending_angle(&x, &s, DEFAULT_CHORD).is_none());
        assert!(bending_angle(&[], &[], 1.0).is_none());
        assert!(bending_angle(&[0.0], &[0.0], 1.0).is_none());
        assert!(bending_angle(&x, &s, 0.0).is_none());
        assert!(bending_angle(&x, &s, f64::NAN).is_none());
        // A chord exactly as long as the profile has one position, the middle.
        let got = bending_angle(&x, &[0.0, 0.0, 0.0, 0.0, 4.0e-3], 4.0).unwrap();
        assert_eq!(got, BendingAngle { angle: 1.0e-3, x: 2.0 });
    }
}
