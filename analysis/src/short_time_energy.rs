//! Short-time energy of a signal along the track with a Hamming window, the paper's Eqs.
//! 16-19 (L602-616): the local, window-weighted mean square of a band component.
//!
//! At a position `x` of a record `[0, x₂]` sampled every `dx`,
//!
//! `E(x) = Σ_{x'} S(x')² h(x' - x) / Σ_{x'} h(x' - x)`,  the sums over the samples with
//! `|x' - x| <= L_w` that lie inside the record,
//!
//! with the Hamming window of half length `L_w` (full length `2 L_w`), written centred,
//! `h(u) = 0.54 + 0.46 cos(π u / L_w)` for `|u| <= L_w` (the paper's `0.54 - 0.46 cos(2π s / L)`
//! with `s = u + L_w`, `L = 2 L_w`: 1 at the centre, 0.08 at the ends).
//!
//! **The three cases of Eq. 17.** Inside (`L_w <= x <= x₂ - L_w`) the whole window is used;
//! within `L_w` of the left end the window is cut to `x' >= 0` (the paper's `h(L_w - x, 2L_w)`),
//! within `L_w` of the right end to `x' <= x₂` (`h(0, L_w + x₂ - x)`). The paper divides each case
//! by the *length* of the window inside the record, `L_S1 = L_w + x`, `L_S2 = 2 L_w`,
//! `L_S3 = L_w + x₂ - x` (Eq. 18). Taken literally that makes a constant signal's energy vary
//! by up to 18.5 % near the ends (the cut window's mean weight is not the whole window's 0.54),
//! so we read `L_S` as the *weighted* length of the window inside the record, `∫ h` over that
//! part (here its discrete sum): then `E` is a weighted mean of `S²`, a constant signal has
//! exactly constant energy up to the ends, and inside the record `E` is the paper's value
//! divided by the window's mean weight 0.54. `E` is in the units of the signal squared (the
//! paper's absolute value bars are moot: `E >= 0`).
//!
//! **Several lines (Eqs. 16, 19).** The paper assembles the lines `S_1 ... S_n` (Step 1: the
//! settlement along several longitudinal lines) as a matrix and takes "the average energy
//! density": [`mean_over_lines`] averages the lines' energies sample by sample,
//! `E(x, band) = (1/n) Σ_i E_i(x, band)`. Eq. 19's total over the bands,
//! `E*(x) = Σ_j E(x, Ω_j)`, is [`crate::localisation::total_energy`]: each band energy is
//! already the band's integral of the energy density over wavelength (the mean square of the
//! band component), so the `∫ dΩ` of Eq. 19 is the sum over the bands.

/// Hamming window of half length `half_length` at offset `u` from its centre (same unit):
/// `0.54 + 0.46 cos(π u / half_length)` for `|u| <= half_length` (to a relative 1e-12, so that
/// a window edge on a sample counts), zero outside.
pub fn hamming(u: f64, half_length: f64) -> f64 {
    if u.abs() <= half_length * (1.0 + 1e-12) && half_length > 0.0 {
        0.54 + 0.46 * (std::f64::consts::PI * u / half_length).cos()
    } else if u == 0.0 {
        1.0
    } else {
        0.0
    }
}

/// Short-time energy `E(x_m)` of `signal` (sampled every `dx` m) with a Hamming window of half
/// length `half_length` (m), at every sample; units of the signal squared.
///
/// The window covers the samples within `floor(half_length / dx)` steps of `x_m`; a half
/// length below `dx` (or not positive) leaves only the sample itself, `E = S²`. Empty input
/// gives an empty vector; a bad `dx` (not positive and finite) gives NaN everywhere; a NaN
/// sample makes the energies of the windows that contain it NaN.
pub fn short_time_energy(signal: &[f64], dx: f64, half_length: f64) -> Vec<f64> {
    let n = signal.len();
    if !(dx > 0.0 && dx.is_finite()) {
        return vec![f64::NAN; n];
    }
    // floor with a small tolerance, so that L_w = 1 m at dx = 0.1 m gives 10 samples.
    let reach = if half_length > 0.0 { (half_length / dx * (1.0 + 1e-12)).floor().min(n as f64) as usize } else { 0 };
    let weights: Vec<f64> = (0..=reach).map(|k| hamming(k as f64 * dx, half_length)).collect();
    (0..n)
        .map(|m| {
            let lo = m.saturating_sub(reach);
            let hi = (m + reach).min(n - 1);
            let (mut sum, mut weight) = (0.0, 0.0);
            for (j, &s) in signal.iter().enumerate().take(hi + 1).skip(lo) {
                let h = weights[j.abs_diff(m)];
                sum += h * s * s;
                weight += h;
            }
            sum / weight
        })
        .collect()
}

/// Sample-by-sample mean of several lines' energies (Eq. 19's average over the lines). Lines
/// of different lengths are averaged over the shortest; no lines give an empty vector.
pub fn mean_over_lines(energies: &[Vec<f64>]) -> Vec<f64> {
    let Some(len) = energies.iter().map(Vec::len).min() else {
        return Vec::new();
    };
    let count = energies.len() as f64;
    (0..len).map(|m| energies.iter().map(|e| e[m]).sum::<f64>() / count).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_the_papers_hamming_window() {
        // 0.54 - 0.46 cos(2π s / L), s = u + L_w, L = 2 L_w
        let lw = 1.3;
        for u in [-1.3, -0.7, 0.0, 0.2, 1.0, 1.3] {
            let s = u + lw;
            let paper = 0.54 - 0.46 * (2.0 * std::f64::consts::PI * s / (2.0 * lw)).cos();
            assert!((hamming(u, lw) - paper).abs() < 1e-15, "u = {u}");
        }
        assert_eq!(hamming(1.31, lw), 0.0);
        assert!((hamming(0.0, lw) - 1.0).abs() < 1e-15);
        assert!((hamming(lw, lw) - 0.08).abs() < 1e-15);
    }

    #[test]
    fn constant_signal_has_constant_energy_up_to_the_ends() {
        for (dx, lw) in [(0.1, 1.0), (0.25, 1.0), (0.1, 0.35), (0.2, 3.0)] {
            let e = short_time_energy(&[2.5; 57], dx, lw);
            for (m, v) in e.iter().enumerate() {
                assert!((v - 6.25).abs() < 1e-13, "dx {dx}, L_w {lw}, sample {m}: {v}");
            }
        }
    }

    #[test]
    fn energy_of_an_impulse_is_the_normalised_window_in_all_three_cases() {
        let (dx, lw, n) = (0.1, 1.0, 61);
        let reach = 10;
        let full: f64 = (-10..=10).map(|k| hamming(k as f64 * dx, lw)).sum();
        // Interior impulse at sample 30: E(x_m) = h(x_30 - x_m) / Σ h.
        let mut s = vec![0.0; n];
        s[30] = 2.0;
        let e = short_time_energy(&s, dx, lw);
        for m in 20..=40 {
            let expected = 4.0 * hamming((30.0 - m as f64) * dx, lw) / full;
            assert!((e[m] - expected).abs() < 1e-14, "m = {m}");
        }
        assert_eq!(e[19], 0.0);
        assert_eq!(e[41], 0.0);
        // Case 1 (left end): the impulse at sample 0 seen from sample m < L_w / dx is weighted by
        // h(m dx) over the window part inside the record, samples 0..=m + 10.
        let mut s = vec![0.0; n];
        s[0] = 1.0;
        let e = short_time_energy(&s, dx, lw);
        for m in 0..reach {
            let inside: f64 = (0..=m + reach).map(|j| hamming((j as f64 - m as f64) * dx, lw)).sum();
            assert!((e[m] - hamming(m as f64 * dx, lw) / inside).abs() < 1e-14, "m = {m}");
        }
        // Case 3 (right end) mirrors case 1.
        let mut r = vec![0.0; n];
        r[n - 1] = 1.0;
        let er = short_time_energy(&r, dx, lw);
        for m in 0..n {
            assert!((er[n - 1 - m] - e[m]).abs() < 1e-15);
        }
    }

    #[test]
    fn sine_energy_is_half_the_squared_amplitude_inside() {
        // 0.8 m wavelength, window of 2 x 2 m: E ≈ A²/2 with small ripple.
        let dx = 0.05;
        let s: Vec<f64> = (0..800).map(|i| 3.0 * (2.0 * std::f64::consts::PI * i as f64 * dx / 0.8).sin()).collect();
        let e = short_time_energy(&s, dx, 2.0);
        for v in &e[40..760] {
            assert!((v - 4.5).abs() < 0.02 * 4.5, "{v}");
        }
    }

    #[test]
    fn short_window_and_degenerate_input() {
        let s = [1.0, -2.0, 3.0];
        assert_eq!(short_time_energy(&s, 0.1, 0.05), vec![1.0, 4.0, 9.0]);
        assert_eq!(short_time_energy(&s, 0.1, 0.0), vec![1.0, 4.0, 9.0]);
        assert!(short_time_energy(&[], 0.1, 1.0).is_empty());
        assert!(short_time_energy(&s, 0.0, 1.0).iter().all(|v| v.is_nan()));
        let e = short_time_energy(&[1.0, f64::NAN, 1.0, 1.0, 1.0, 1.0], 1.0, 1.0);
        assert!(e[0].is_nan() && e[2].is_nan() && e[3] == 1.0);
    }

    #[test]
    fn lines_are_averaged_sample_by_sample() {
        let e = mean_over_lines(&[vec![1.0, 2.0, 3.0], vec![3.0, 4.0, 5.0, 6.0]]);
        assert_eq!(e, vec![2.0, 3.0, 4.0]);
        assert!(mean_over_lines(&[]).is_empty());
    }
}
