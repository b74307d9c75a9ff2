//! Sperling ride index (Wertungsziffer) `W` of a car-body acceleration record, vertical or
//! lateral, as in the paper's Fig. 36 (L696).
//!
//! Per harmonic `i` of amplitude `A_i` (cm/s²) at frequency `f_i` (Hz), Sperling's
//! `W_i = 0.896 (A_i³ F(f_i) / f_i)^(1/10)`; the harmonics combine as `W = (Σ W_i¹⁰)^(1/10)`,
//! that is `W = 0.896 (Σ A_i³ F(f_i) / f_i)^(1/10)` (Sperling and Betzhold 1956; the form and
//! weightings of the Chinese standard GB/T 5599). The frequency-correction factor `F(f)`
//! ([`weighting`]) is
//!
//! | direction | 0.5–5.9 Hz | 5.9–20 Hz | > 20 Hz |
//! |---|---|---|---|
//! | vertical | 0.325 f² | 400 / f² | 1 |
//!
//! | direction | 0.5–5.4 Hz | 5.4–26 Hz | > 26 Hz |
//! |---|---|---|---|
//! | lateral | 0.8 f² | 650 / f² | 1 |
//!
//! and zero below 0.5 Hz. The pieces are the standard's curve fits and are **not continuous**
//! except vertical at 20 Hz (400/20² = 1): vertical at 5.9 Hz 0.325·5.9² = 11.313 against
//! 400/5.9² = 11.491 (1.6 % jump), lateral at 5.4 Hz 23.328 against 22.291 (4.5 %), lateral at
//! 26 Hz 0.962 against 1 (3.9 %). Each interval includes its upper end.
//!
//! The harmonics are the bins of the one-sided FFT amplitude spectrum of the mean-free record
//! (rectangular window, resolution `1/T` for a record of length `T`). A harmonic that falls
//! between bins leaks into its neighbours, and since `W` sums `A³` the index of a leaky
//! spectrum is somewhat lower than that of the pure harmonic; a record of a few seconds or
//! more keeps this small. The sum is capped at [`SperlingSettings::max_frequency`], 40 Hz by
//! default: our choice, the usual upper limit for car-body ride evaluation, above which the
//! record is structure-borne vibration rather than ride.

use rustfft::{FftPlanner, num_complex::Complex};
use serde::{Deserialize, Serialize};

use crate::peaks::max_abs;

/// Harmonics smaller than this fraction of the record's largest magnitude are FFT round-off and
/// left out: the tenth root would turn a 1e-15 m/s² residue into `W` of order 1e-4 for a record
/// with nothing in the band. Real harmonics are unaffected (they add as `W_i¹⁰`).
const ROUND_OFF: f64 = 1e-12;

/// Which ride index: vertical (car-body bounce and pitch) or lateral (sway, yaw).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    Vertical,
    Lateral,
}

/// The frequency band of the sum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SperlingSettings {
    /// Harmonics below this frequency are left out, Hz. Default 0.5, where the standard's
    /// weighting starts (below 0.5 Hz [`weighting`] is zero whatever this is).
    pub min_frequency: f64,
    /// Harmonics above this frequency are left out, Hz. Default 40 (our choice, see the module
    /// header); `f64::INFINITY` sums up to the Nyquist frequency.
    pub max_frequency: f64,
}

impl Default for SperlingSettings {
    fn default() -> Self {
        SperlingSettings { min_frequency: 0.5, max_frequency: 40.0 }
    }
}

impl SperlingSettings {
    /// `0 <= min_frequency < max_frequency`, `min_frequency` finite, neither NaN.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.min_frequency >= 0.0 && self.min_frequency.is_finite()) {
            return Err(format!("min_frequency must be finite and >= 0 Hz, got {}", self.min_frequency));
        }
        if !(self.max_frequency > self.min_frequency) {
            return Err(format!(
                "max_frequency must exceed min_frequency ({} Hz), got {}",
                self.min_frequency, self.max_frequency
            ));
        }
        Ok(())
    }
}

/// Sperling's frequency-correction factor `F(f)` for frequency `f` in Hz (dimensionless; the
/// table in the module header). Zero below 0.5 Hz and for NaN.
pub fn weighting(direction: Direction, f: f64) -> f64 {
    // (end of the rising piece and its coefficient, end of the falling piece and its numerator)
    let (f1, rising, f2, falling) = match direction {
        Direction::Vertical => (5.9, 0.325, 20.0, 400.0),
        Direction::Lateral => (5.4, 0.8, 26.0, 650.0),
    };
    if !(f >= 0.5) {
        0.0
    } else if f <= f1 {
        rising * f * f
    } else if f <= f2 {
        falling / (f * f)
    } else {
        1.0
    }
}

/// Sperling index of the acceleration record `acc` (m/s², uniformly sampled every `dt` s) in
/// `direction`, summed over 0.5–40 Hz ([`SperlingSettings::default`]). Dimensionless.
pub fn sperling_index(acc: &[f64], dt: f64, direction: Direction) -> f64 {
    sperling_index_with(acc, dt, direction, &SperlingSettings::default())
}

/// Sperling index of `acc` (m/s², every `dt` s) over the band of `settings`. Dimensionless.
///
/// The mean is removed, then the amplitude of harmonic `k` (frequency `k / (n dt)`) is
/// `2 |X_k| / n` from the FFT `X` of the `n` samples, and `|X_{n/2}| / n` for the Nyquist bin of
/// an even `n` (which has no mirror image); the DC bin is left out, and so are harmonics below
/// 1e-12 of the largest `|acc|` (round-off). Fewer than two samples give `0.0`; a `dt` that is
/// not positive and finite, or a NaN in `acc`, gives NaN.
pub fn sperling_index_with(acc: &[f64], dt: f64, direction: Direction, settings: &SperlingSettings) -> f64 {
    let n = acc.len();
    if n < 2 {
        return 0.0;
    }
    if !(dt > 0.0 && dt.is_finite()) {
        return f64::NAN;
    }
    let mean = acc.iter().sum::<f64>() / n as f64;
    let mut spectrum: Vec<Complex<f64>> = acc.iter().map(|&a| Complex::new(a - mean, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut spectrum);

    let resolution = 1.0 / (n as f64 * dt); // Hz
    let floor = ROUND_OFF * max_abs(acc); // m/s²
    let mut sum = 0.0;
    for (k, x) in spectrum.iter().enumerate().take(n / 2 + 1).skip(1) {
        let f = k as f64 * resolution;
        if f < settings.min_frequency || f > settings.max_frequency {
            continue;
        }
        let weight = weighting(direction, f);
        if weight == 0.0 {
            continue;
        }
        let one_sided = if 2 * k == n { 1.0 } else { 2.0 };
        let amplitude = one_sided * x.norm() / n as f64; // m/s²
        if amplitude <= floor {
            continue;
        }
        sum += (100.0 * amplitude).powi(3) * weight / f; // (cm/s²)³ / Hz
    }
    0.896 * sum.powf(0.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const DT: f64 = 1.0e-3; // s, 1 kHz
    const N: usize = 4000; // 4 s, bins every 0.25 Hz

    /// `amplitude sin(2π k j / n)`: a sine at bin `k`, frequency `k / (n dt)`.
    fn sine(amplitude: f64, k: usize, n: usize) -> Vec<f64> {
        (0..n).map(|j| amplitude * (2.0 * PI * (k * j) as f64 / n as f64).sin()).collect()
    }

    /// One harmonic's closed form: `0.896 ((100 A)³ F(f) / f)^(1/10)`.
    fn closed_form(direction: Direction, amplitude: f64, f: f64) -> f64 {
        0.896 * ((100.0 * amplitude).powi(3) * weighting(direction, f) / f).powf(0.1)
    }

    fn assert_relative(got: f64, expected: f64, tolerance: f64) {
        assert!((got - expected).abs() <= tolerance * expected.abs(), "{got} vs {expected}");
    }

    #[test]
    fn bin_centred_sine_matches_the_closed_form() {
        // One frequency in each piece of each weighting.
        for (direction, k) in [
            (Direction::Vertical, 12),  // 3 Hz
            (Direction::Vertical, 40),  // 10 Hz
            (Direction::Vertical, 120), // 30 Hz
            (Direction::Lateral, 20),   // 5 Hz
            (Direction::Lateral, 60),   // 15 Hz
            (Direction::Lateral, 120),  // 30 Hz
        ] {
            let (amplitude, f) = (0.35, k as f64 / (N as f64 * DT));
            let got = sperling_index(&sine(amplitude, k, N), DT, direction);
            assert_relative(got, closed_form(direction, amplitude, f), 1e-9);
        }
    }

    #[test]
    fn two_sines_add_as_tenth_powers() {
        // 0.3 m/s² at 2 Hz and 0.1 m/s² at 8 Hz, on a constant offset that must be removed.
        let (a1, k1, a2, k2) = (0.3, 8, 0.1, 32);
        let acc: Vec<f64> = sine(a1, k1, N).iter().zip(sine(a2, k2, N)).map(|(u, v)| 9.81 + u + v).collect();
        let (f1, f2) = (k1 as f64 / (N as f64 * DT), k2 as f64 / (N as f64 * DT));
        let sum = (100.0 * a1).powi(3) * 0.325 * f1 * f1 / f1 + (100.0 * a2).powi(3) * 400.0 / (f2 * f2) / f2;
        let got = sperling_index(&acc, DT, Direction::Vertical);
        assert_relative(got, 0.896 * sum.powf(0.1), 1e-9);
        let (w1, w2) = (closed_form(Direction::Vertical, a1, f1), closed_form(Direction::Vertical, a2, f2));
        assert_relative(got, (w1.powi(10) + w2.powi(10)).powf(0.1), 1e-9);
    }

    #[test]
    fn nyquist_bin_has_no_factor_two() {
        // a (-1)^j at 50 Hz sampling is a 25 Hz cosine of amplitude a, all in the Nyquist bin.
        let (a, dt, n) = (0.2, 0.02, 100);
        let acc: Vec<f64> = (0..n).map(|j| if j % 2 == 0 { a } else { -a }).collect();
        let got = sperling_index(&acc, dt, Direction::Vertical);
        assert_relative(got, closed_form(Direction::Vertical, a, 25.0), 1e-9);
    }

    #[test]
    fn odd_length_record_matches_the_closed_form() {
        let (n, k, a) = (4001, 12, 0.5);
        let got = sperling_index(&sine(a, k, n), DT, Direction::Lateral);
        assert_relative(got, closed_form(Direction::Lateral, a, k as f64 / (n as f64 * DT)), 1e-9);
    }

    #[test]
    fn band_limits_leave_out_harmonics() {
        // 45 Hz is above the default 40 Hz cap, 0.25 Hz below the 0.5 Hz start.
        let high = sine(0.4, 180, N);
        assert_eq!(sperling_index(&high, DT, Direction::Vertical), 0.0);
        let wide = SperlingSettings { max_frequency: 50.0, ..SperlingSettings::default() };
        let got = sperling_index_with(&high, DT, Direction::Vertical, &wide);
        assert_relative(got, closed_form(Direction::Vertical, 0.4, 45.0), 1e-9);
        let low = sine(0.4, 1, N);
        let from_zero = SperlingSettings { min_frequency: 0.0, ..SperlingSettings::default() };
        assert_eq!(sperling_index_with(&low, DT, Direction::Vertical, &from_zero), 0.0);
        // Raising the lower limit above 3 Hz drops a 3 Hz sine.
        let narrow = SperlingSettings { min_frequency: 4.0, ..SperlingSettings::default() };
        assert_eq!(sperling_index_with(&sine(0.4, 12, N), DT, Direction::Vertical, &narrow), 0.0);
    }

    #[test]
    fn zero_constant_and_short_records_give_zero() {
        assert_eq!(sperling_index(&[0.0; N], DT, Direction::Vertical), 0.0);
        assert_eq!(sperling_index(&[9.81; N], DT, Direction::Lateral), 0.0);
        assert_eq!(sperling_index(&[], DT, Direction::Vertical), 0.0);
        assert_eq!(sperling_index(&[1.0], DT, Direction::Vertical), 0.0);
    }

    #[test]
    fn invalid_time_step_or_nan_sample_gives_nan() {
        let mut acc = sine(0.3, 12, N);
        for dt in [0.0, -1.0e-3, f64::NAN, f64::INFINITY] {
            assert!(sperling_index(&acc, dt, Direction::Vertical).is_nan(), "dt = {dt}");
        }
        acc[100] = f64::NAN;
        assert!(sperling_index(&acc, DT, Direction::Vertical).is_nan());
    }

    #[test]
    fn vertical_weighting_is_continuous_only_at_20_hz() {
        let v = |f| weighting(Direction::Vertical, f);
        // 20 Hz: 400 / 20² = 1 on both sides.
        assert_eq!(v(20.0), 1.0);
        assert_eq!(v(20.0 + 1e-9), 1.0);
        assert!((v(20.0 - 1e-9) - 1.0).abs() < 1e-9);
        // 5.9 Hz: the rising piece ends at 11.313, the falling one starts at 11.491.
        assert_relative(v(5.9), 0.325 * 5.9 * 5.9, 1e-15);
        assert_relative(v(5.9 + 1e-12), 400.0 / (5.9 * 5.9), 1e-9);
        let jump: f64 = 400.0 / (5.9 * 5.9) / (0.325 * 5.9 * 5.9) - 1.0;
        assert!((jump - 0.01573).abs() < 1e-4, "{jump}");
        // 0.5 Hz: the weighting switches on at 0.325 · 0.25.
        assert_eq!(v(0.5 - 1e-12), 0.0);
        assert_relative(v(0.5), 0.08125, 1e-15);
    }

    #[test]
    fn lateral_weighting_jumps_at_both_breakpoints() {
        let l = |f| weighting(Direction::Lateral, f);
        // 5.4 Hz: 0.8 · 5.4² = 23.328 against 650 / 5.4² = 22.291.
        assert_relative(l(5.4), 23.328, 1e-12);
        assert_relative(l(5.4 + 1e-12), 650.0 / (5.4 * 5.4), 1e-9);
        assert!(l(5.4) / l(5.4 + 1e-12) - 1.0 > 0.04);
        // 26 Hz: 650 / 26² = 0.9615 against 1.
        assert_relative(l(26.0), 650.0 / 676.0, 1e-15);
        assert_eq!(l(26.0 + 1e-12), 1.0);
        // Nothing below 0.5 Hz, nor for NaN.
        assert_eq!(l(0.49), 0.0);
        assert_eq!(l(f64::NAN), 0.0);
        assert_relative(l(0.5), 0.2, 1e-15);
    }

    #[test]
    fn settings_default_and_validation() {
        let s = SperlingSettings::default();
        assert_eq!((s.min_frequency, s.max_frequency), (0.5, 40.0));
        assert!(s.validate().is_ok());
        assert!(SperlingSettings { max_frequency: f64::INFINITY, ..s }.validate().is_ok());
        assert!(SperlingSettings { min_frequency: -1.0, ..s }.validate().is_err());
        assert!(SperlingSettings { max_frequency: 0.4, ..s }.validate().is_err());
        assert!(SperlingSettings { max_frequency: f64::NAN, ..s }.validate().is_err());
    }
}
