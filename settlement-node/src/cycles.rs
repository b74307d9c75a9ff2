//! Load cycles of one passage (paper section 3.3, the counting behind Eq. 10) and the
//! representative stress used in Eq. 13a.
//!
//! Each bogie passing over an element gives two load cycles. With P(t1), P(t2) the stress peaks
//! due to the bogie's two wheelsets and [P(τ)]_min the lowest stress between them:
//! P1* = min{P(t1), P(t2)} and P2* = max{P(t1), P(t2)} − [P(τ)]_min, t1 <= τ <= t2.
//! Stresses are measured from the element's baseline, the minimum of its history over the record.
//! Deep in the soil the two peaks merge into one; the same rule then gives P1* ≈ the peak and a
//! small P2*.
//!
//! The cycles of a passage have different amplitudes s_i. Under time hardening, accumulating
//! them one by one makes the strain grow, passage after passage, as under the single stress
//! s_eq = ((1/c) Σ s_i^m)^(1/m) (m the Li-Selig stress exponent; relative difference of the
//! growth O(c/N) after N cycles), see [`representative_stress`]. (The totals differ by a bounded
//! offset fixed by the order of the very first cycles, which the jump-step method does not
//! resolve anyway.)

/// Load-cycle amplitudes of one element for one passage, two per bogie, (P1*, P2*) in bogie time
/// order (units of `history`, normally Pa).
///
/// - `history`: the element's deviator stress, sample i at time `t_first + i·dt` (s).
/// - `bogies`: the times (s) at which the bogie's two wheelsets pass over the element, one pair
///   per bogie, `(t1, t2)`, bogies in time order (they are sorted by t1 here if not).
///
/// The record is segmented between bogies at the midpoints between one bogie's second wheelset
/// time and the next one's first; each bogie's segment is split at (t1+t2)/2, and the maximum of
/// each half is that wheelset's peak. The trough is the minimum between the two peak samples.
/// A bogie whose wheelset times do not both lie within the record gives no cycles. An empty
/// record, a non-positive or non-finite `dt` give no cycles. Non-finite samples are ignored for
/// the baseline and the peaks.
pub fn bogie_cycles(history: &[f64], t_first: f64, dt: f64, bogies: &[(f64, f64)]) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * bogies.len());
    if history.is_empty() || !(dt > 0.0 && dt.is_finite()) || !t_first.is_finite() {
        return out;
    }
    let Some(baseline) = history.iter().copied().filter(|v| v.is_finite()).reduce(f64::min) else {
        return out;
    };
    let n = history.len();
    let t_last = t_first + (n - 1) as f64 * dt;
    // Tolerance so that a time that falls on a sample by arithmetic also does by comparison.
    let tol = 1e-9 * dt;

    let mut pairs: Vec<(f64, f64)> =
        bogies.iter().map(|&(a, b)| if a <= b { (a, b) } else { (b, a) }).collect();
    pairs.sort_by(|p, q| p.0.total_cmp(&q.0));

    // Index range [first, last] of samples with time in [lo, hi] (empty if first > last).
    let range = |lo: f64, hi: f64| -> (usize, usize) {
        let first = ((lo - t_first - tol) / dt).ceil().max(0.0);
        let last = ((hi - t_first + tol) / dt).floor().min((n - 1) as f64);
        if !(first <= last) {
            return (1, 0);
        }
        (first as usize, last as usize)
    };
    // The largest finite sample and its index within [first, last].
    let peak = |(first, last): (usize, usize)| -> Option<(usize, f64)> {
        (first..=last.min(n - 1))
            .filter(|&i| history[i].is_finite())
            .map(|i| (i, history[i] - baseline))
            .reduce(|best, cur| if cur.1 > best.1 { cur } else { best })
    };

    for (k, &(t1, t2)) in pairs.iter().enumerate() {
        if !(t1.is_finite() && t2.is_finite()) || t1 < t_first - tol || t2 > t_last + tol {
            continue;
        }
        let lo = if k > 0 { 0.5 * (pairs[k - 1].1 + t1) } else { t_first };
        let hi = if k + 1 < pairs.len() { 0.5 * (t2 + pairs[k + 1].0) } else { t_last };
        let mid = 0.5 * (t1 + t2);
        let (Some((i1, p1)), Some((i2, p2))) = (peak(range(lo, mid)), peak(range(mid, hi))) else {
            continue;
        };
        let (a, b) = if i1 <= i2 { (i1, i2) } else { (i2, i1) };
        let trough = history[a..=b]
            .iter()
            .filter(|v| v.is_finite())
            .map(|v| v - baseline)
            .fold(f64::INFINITY, f64::min);
        out.push(p1.min(p2));
        out.push(p1.max(p2) - trough);
    }
    out
}

/// The representative stress of a set of cycle amplitudes for Li-Selig stress exponent `m`:
/// s_eq = ((1/c) Σ s_i^m)^(1/m), c the number of cycles (units of the amplitudes).
///
/// Negative amplitudes count as 0. Returns 0 for no cycles or for a non-positive or non-finite `m`.
pub fn representative_stress(amplitudes: &[f64], m: f64) -> f64 {
    if amplitudes.is_empty() || !(m > 0.0 && m.is_finite()) {
        return 0.0;
    }
    // Scale by the largest amplitude so that s^m neither overflows nor underflows.
    let top = amplitudes.iter().copied().fold(0.0, f64::max);
    if top.is_nan() || top == 0.0 {
        return top;
    }
    let mean = amplitudes.iter().map(|&s| (s.max(0.0) / top).powf(m)).sum::<f64>()
        / amplitudes.len() as f64;
    top * mean.powf(1.0 / m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::li_selig::{Hardening, LiSelig};

    /// Piecewise-linear history through the knots (t, value), sampled at t_first + i·dt.
    fn polyline(knots: &[(f64, f64)], t_first: f64, dt: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = t_first + i as f64 * dt;
                if t <= knots[0].0 {
                    return knots[0].1;
                }
                for w in knots.windows(2) {
                    let ((ta, va), (tb, vb)) = (w[0], w[1]);
                    if t <= tb {
                        return va + (vb - va) * (t - ta) / (tb - ta);
                    }
                }
                knots[knots.len() - 1].1
            })
            .collect()
    }

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn two_peaks_with_trough_give_min_peak_and_max_peak_minus_trough() {
        // Baseline 1, peaks 10 at t = 0.2 s and 8 at t = 0.3 s, trough 3 at 0.25 s.
        let dt = 0.001;
        let h = polyline(&[(0.0, 1.0), (0.1, 1.0), (0.2, 10.0), (0.25, 3.0), (0.3, 8.0), (0.4, 1.0)], 0.0, dt, 501);
        let c = bogie_cycles(&h, 0.0, dt, &[(0.2, 0.3)]);
        // From the baseline: peaks 9 and 7, trough 2: P1* = min(9, 7) = 7, P2* = 9 − 2 = 7.
        assert!(close(&c, &[7.0, 7.0], 1e-12), "{c:?}");

        // The larger peak second: peaks 4 and 10, trough 2, i.e. 3, 9 and 1 from the baseline:
        // P1* = min(3, 9) = 3, P2* = 9 − 1 = 8.
        let h = polyline(&[(0.0, 1.0), (0.2, 4.0), (0.25, 2.0), (0.3, 10.0), (0.5, 1.0)], 0.0, dt, 501);
        let c = bogie_cycles(&h, 0.0, dt, &[(0.2, 0.3)]);
        assert!(close(&c, &[3.0, 8.0], 1e-12), "{c:?}");
    }

    #[test]
    fn amplitudes_are_measured_from_the_record_minimum() {
        // The record dips to 0.5 after the train: the baseline is 0.5, not the 1 before it.
        let dt = 0.001;
        let h = polyline(
            &[(0.0, 1.0), (0.1, 1.0), (0.2, 10.0), (0.25, 3.0), (0.3, 8.0), (0.4, 1.0), (0.45, 0.5)],
            0.0,
            dt,
            501,
        );
        let c = bogie_cycles(&h, 0.0, dt, &[(0.2, 0.3)]);
        assert!(close(&c, &[7.5, 7.0], 1e-12), "{c:?}");
    }

    #[test]
    fn merged_single_peak_gives_full_first_cycle_and_small_second() {
        // Deep element: one broad Gaussian for the bogie, centred a little after (t1+t2)/2.
        let dt = 0.0005;
        let (t1, t2) = (0.40, 0.45);
        let (tc, width, height, base) = (0.428, 0.08, 20e3, 2e3);
        let h: Vec<f64> = (0..2001)
            .map(|i| {
                let t = i as f64 * dt;
                base + height * (-0.5 * ((t - tc) / width).powi(2)).exp()
            })
            .collect();
        let c = bogie_cycles(&h, 0.0, dt, &[(t1, t2)]);
        assert_eq!(c.len(), 2);
        let min = h.iter().copied().fold(f64::INFINITY, f64::min);
        let top = h.iter().copied().fold(f64::NEG_INFINITY, f64::max) - min;
        assert!((top - height).abs() < 1e-6 * height);
        // P1* + P2* is the full peak; P2* is small (the two halves' maxima are both near the top).
        assert!(((c[0] + c[1]) - top).abs() < 1e-9 * top, "{c:?}");
        assert!(c[0] > 0.98 * top && c[1] < 0.02 * top, "{c:?}");
    }

    #[test]
    fn several_bogies_give_two_cycles_each_and_outside_bogies_none() {
        let dt = 0.001;
        // Three bogies at 2.5 s spacing-ish; wheelset peaks (above baseline 0):
        // bogie A 0.3/0.4: 5, trough 1, 6 -> (5, 5); bogie B 1.0/1.1: 8, trough 4, 7 -> (7, 4);
        // bogie C 1.7/1.8: 3, trough 3 (flat top), 3 -> (3, 0).
        let knots = [
            (0.0, 0.0),
            (0.2, 0.0),
            (0.3, 5.0),
            (0.35, 1.0),
            (0.4, 6.0),
            (0.5, 0.0),
            (0.9, 0.0),
            (1.0, 8.0),
            (1.05, 4.0),
            (1.1, 7.0),
            (1.2, 0.0),
            (1.6, 0.0),
            (1.7, 3.0),
            (1.8, 3.0),
            (1.9, 0.0),
        ];
        let h = polyline(&knots, 0.0, dt, 2001);
        let bogies = [(0.3, 0.4), (1.0, 1.1), (1.7, 1.8), (2.3, 2.4), (-0.5, -0.4)];
        let c = bogie_cycles(&h, 0.0, dt, &bogies);
        assert!(close(&c, &[5.0, 5.0, 7.0, 4.0, 3.0, 0.0], 1e-12), "{c:?}");
        // Half-covered bogie (second wheelset after the record end) gives none either.
        assert!(bogie_cycles(&h, 0.0, dt, &[(1.95, 2.05)]).is_empty());
        // Degenerate inputs give none, without panicking.
        assert!(bogie_cycles(&[], 0.0, dt, &bogies).is_empty());
        assert!(bogie_cycles(&h, 0.0, 0.0, &bogies).is_empty());
        assert!(bogie_cycles(&h, 0.0, f64::NAN, &bogies).is_empty());
    }

    #[test]
    fn representative_stress_of_equal_amplitudes_is_that_amplitude() {
        for m in [1.0, 1.16, 1.49] {
            let s = representative_stress(&[37e3; 12], m);
            assert!((s - 37e3).abs() < 1e-9 * 37e3);
        }
        assert_eq!(representative_stress(&[], 1.4), 0.0);
        assert_eq!(representative_stress(&[1.0, 2.0], 0.0), 0.0);
        // m = 1 is the mean, and the power mean lies between mean and max for m > 1.
        assert!((representative_stress(&[1.0, 3.0], 1.0) - 2.0).abs() < 1e-15);
        let s = representative_stress(&[1.0, 3.0], 1.49);
        assert!(s > 2.0 && s < 3.0);
        // Huge values do not overflow.
        assert!((representative_stress(&[1e300, 1e300], 3.0) - 1e300).abs() < 1e285);
    }

    /// Cycle-by-cycle time hardening under a repeating passage of amplitudes grows the strain,
    /// per passage, as Eq. 8 at the single stress s_eq does; the relative difference of the
    /// growth over a passage falls like (cycles per passage)/N.
    #[test]
    fn cycle_by_cycle_time_hardening_grows_like_representative_stress() {
        let model = LiSelig { a_percent: 0.85, b: 0.14, m: 1.16, static_strength: 120e3 };
        let passage = [30e3, 12e3, 28e3, 9e3, 25e3, 25e3];
        let s_eq = representative_stress(&passage, model.m);
        let c = passage.len() as f64;
        let mut errors = Vec::new();
        for passages_before in [100.0, 1_000.0, 10_000.0] {
            let n0 = passages_before * c;
            let passages = 50.0;
            let (mut n, mut eps) = (n0, 0.0);
            for _ in 0..passages as usize {
                for &s in &passage {
                    eps += model.increment(Hardening::Time, s, n, 0.0, 1.0);
                    n += 1.0;
                }
            }
            let single = model.increment(Hardening::Time, s_eq, n0, 0.0, passages * c);
            errors.push((eps - single).abs() / single);
        }
        assert!(errors[2] < 1e-4, "{errors:?}");
        assert!(errors[0] / errors[1] > 5.0 && errors[1] / errors[2] > 5.0, "{errors:?}");
    }
}
