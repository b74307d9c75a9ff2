//! Track quality index (TQI): the standard deviation of a track irregularity signal sampled
//! along the track, the paper's Eq. 20 (L656):
//! `TQI = sqrt((1/n) Σ (I(i) - Ī)²)` with `Ī = (1/n) Σ I(i)`.
//!
//! The paper applies it to the settlement-induced rail deformation `I_a` over the length of the
//! transition zone and compares it with a limit of 0.8 (L658, L680; units unstated, taken as mm).
//! The TQI has the units of its input; the orchestrator passes mm. Note the population form
//! (divide by `n`, not `n - 1`), as in Eq. 20.

/// TQI of `values` (Eq. 20), in the units of the input; `0.0` for an empty slice.
///
/// Two passes (mean, then squared deviations) so a large common offset costs no accuracy.
pub fn tqi(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// TQI (Eq. 20) of only the samples whose position `x[i]` lies in `[x_min, x_max]` (both ends
/// included), e.g. the transition-zone length out of a whole-track profile. `x` in m, need not
/// be sorted; if the slices differ in length, the extra samples are ignored. No sample in the
/// window gives `0.0`.
pub fn tqi_over(x: &[f64], values: &[f64], x_min: f64, x_max: f64) -> f64 {
    let window: Vec<f64> =
        x.iter().zip(values).filter(|&(&xi, _)| xi >= x_min && xi <= x_max).map(|(_, &v)| v).collect();
    tqi(&window)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// `A sin(2π i / m)` for `i` in `0..periods * m`: whole periods, uniformly sampled.
    fn sine(amplitude: f64, per_period: usize, periods: usize) -> Vec<f64> {
        (0..per_period * periods).map(|i| amplitude * (2.0 * PI * i as f64 / per_period as f64).sin()).collect()
    }

    #[test]
    fn sine_over_whole_periods_gives_amplitude_over_root_two() {
        for (amplitude, per_period, periods) in [(1.3, 40, 3), (0.25, 7, 11), (5.0, 1000, 1)] {
            let got = tqi(&sine(amplitude, per_period, periods));
            let expected = amplitude / 2.0_f64.sqrt();
            assert!((got - expected).abs() <= 1e-12 * expected, "A = {amplitude}: {got} vs {expected}");
        }
    }

    #[test]
    fn offset_does_not_change_the_tqi() {
        let shifted: Vec<f64> = sine(1.3, 40, 3).iter().map(|v| v + 1.0e3).collect();
        let expected = 1.3 / 2.0_f64.sqrt();
        assert!((tqi(&shifted) - expected).abs() <= 1e-10 * expected);
    }

    #[test]
    fn constant_and_empty_give_zero() {
        assert_eq!(tqi(&[2.5; 17]), 0.0);
        assert_eq!(tqi(&[]), 0.0);
        assert_eq!(tqi(&[4.0]), 0.0);
    }

    #[test]
    fn window_selects_only_samples_inside_inclusive_bounds() {
        // Outside [10, 20] the signal is wild; inside it is ±1, whose TQI is 1.
        let x: Vec<f64> = (0..31).map(|i| i as f64).collect();
        let values: Vec<f64> = x
            .iter()
            .map(
                |&xi| {
                    if (10.0..=20.0).contains(&xi) { if xi as i64 % 2 == 0 { 1.0 } else { -1.0 } } else { 1.0e3 * xi }
                },
            )
            .collect();
        // 11 samples, 6 of +1 and 5 of -1: mean 1/11, variance 1 - 1/121.
        let expected = (1.0 - 1.0 / 121.0_f64).sqrt();
        assert!((tqi_over(&x, &values, 10.0, 20.0) - expected).abs() <= 1e-14);
        // Just inside the ends excludes x = 10 and x = 20: 9 samples, 4 of +1, 5 of -1.
        let expected = (1.0 - 1.0 / 81.0_f64).sqrt();
        assert!((tqi_over(&x, &values, 10.5, 19.5) - expected).abs() <= 1e-14);
        assert_eq!(tqi_over(&x, &values, 40.0, 50.0), 0.0);
        assert_eq!(tqi_over(&[], &[], 0.0, 1.0), 0.0);
    }
}
