//! Localisation of severe settlement, the paper's section 5.2.2 (Steps 1-6, L565-640): the
//! settlement along several lines is split by wavelength band with the continuous wavelet
//! transform, each band component's short-time energy is averaged over the lines, and the
//! local maxima of that energy density are the places of severe settlement.
//!
//! Per line `S_i` (Step 1) and band `[λ_low, λ_high]` (default the paper's 0-2 m and 2-30 m):
//!
//! 1. CWT (Eq. 12) and inverse over the band's scales (Eqs. 13-15): the band component
//!    `S_i(x, band)` ([`mod@crate::wavelet::cwt`]; `v_low = F_c / max Ω`, `v_high = F_c / min Ω`,
//!    Eq. 14, with `F_c` MATLAB's centre frequency; a lower limit of 0 m means the Nyquist
//!    wavelength `2 dx`). The record is extended antisymmetrically beyond its ends by default,
//!    see below.
//! 2. Short-time energy with a Hamming window of half length `L_w` (Eqs. 16-18,
//!    [`mod@crate::short_time_energy`]), normalised by the window weight inside the record.
//! 3. Mean over the lines (Eq. 19): `E(x, band) = (1/n) Σ_i E_i(x, band)`, units of the
//!    settlement squared (m² for settlement in m). [`total_energy`] sums the bands (`E*`).
//! 4. Peaks: local maxima of `E(x, band)` of at least `peak_fraction` of its largest value,
//!    at least `min_separation` apart ([`find_peaks`]).
//!
//! For comparison each band also carries the plain wavelet-transform energy (the paper's
//! "Wavelet transform" panels, Figs. 28b and 29b): the scalogram energy density
//! `(1/C_ψ) Σ_v Δ ln v |W(v, x)|² / v` over the band's scales, averaged over the lines, without
//! short-time energy, computed by default with MATLAB's zero extension.
//!
//! **Boundary effects.** The paper credits the short-time energy's cut windows (Eq. 17) with
//! handling the record ends. Those only keep the energy unbiased where the window is cut: the
//! band component itself inherits whatever the transform does at the ends. With MATLAB's zero
//! extension a settlement record that does not end at zero has a step at each end, and the
//! step's short-wave content (of the order of the settlement itself, 20 mm against
//! sub-millimetre bumps) would dominate the 0-2 m energy there. So the band components are
//! computed with the antisymmetric extension (value and slope continued; a smooth trend then
//! leaves only a curvature jump), and the window normalisation does the rest. Setting
//! `extension = "zero"` reproduces the literal procedure and its end artefact; the tests
//! measure both.

use serde::{Deserialize, Serialize};

use crate::short_time_energy::{mean_over_lines, short_time_energy};
use crate::wavelet::{Extension, ScaleGrid, Transform, Wavelet};

/// What [`localise`] does; every field has a default (the paper's choices where it makes
/// them). Read with `#[serde(deny_unknown_fields, default)]`; check with [`Self::validate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalisationSettings {
    /// Wavelet family, by MATLAB's name. Default `db6`, the paper's.
    pub wavelet: Wavelet,
    /// Bands as `[λ_low, λ_high]` wavelength limits, m. Default the paper's `[[0, 2], [2, 30]]`.
    /// A lower limit below the Nyquist wavelength `2 dx` means `2 dx`.
    pub bands: Vec<[f64; 2]>,
    /// Log-spaced scales per octave of scale (a band of 2-30 m spans 3.9 octaves, so 63 scales
    /// at the default 16).
    pub scales_per_octave: usize,
    /// Half length `L_w` of the Hamming window of the short-time energy, m. Default 1 m (our
    /// choice, the paper does not give it: the window then spans 2 m, the longest wave of the
    /// 0-2 m band).
    pub window_half_length: f64,
    /// Peaks below this fraction of the band's largest energy are not reported. Default 0.3.
    pub peak_fraction: f64,
    /// Reported peaks are at least this far apart, m (the higher one is kept). Default 1 m.
    pub min_separation: f64,
    /// Extension of the record for the band components. Default `antisymmetric`.
    pub extension: Extension,
    /// Extension of the record for the comparison scalogram energy. Default `zero`, MATLAB's
    /// `cwt`, so the comparison shows the traditional transform's boundary effect.
    pub scalogram_extension: Extension,
}

impl Default for LocalisationSettings {
    fn default() -> Self {
        LocalisationSettings {
            wavelet: Wavelet::Db6,
            bands: vec![[0.0, 2.0], [2.0, 30.0]],
            scales_per_octave: 16,
            window_half_length: 1.0,
            peak_fraction: 0.3,
            min_separation: 1.0,
            extension: Extension::Antisymmetric,
            scalogram_extension: Extension::Zero,
        }
    }
}

impl LocalisationSettings {
    /// At least one band, each `0 <= λ_low < λ_high < ∞`; `1 <= scales_per_octave <= 256`;
    /// `window_half_length` and `min_separation` finite and `>= 0`; `0 <= peak_fraction <= 1`.
    /// The message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.bands.is_empty() {
            return Err("bands: at least one band is needed".into());
        }
        for (i, &[low, high]) in self.bands.iter().enumerate() {
            if !(low >= 0.0 && high > low && high.is_finite()) {
                return Err(format!("bands[{i}]: need 0 <= low < high < inf (m), got [{low}, {high}]"));
            }
        }
        if !(1..=256).contains(&self.scales_per_octave) {
            return Err(format!("scales_per_octave: must be 1 to 256, got {}", self.scales_per_octave));
        }
        if !(self.window_half_length >= 0.0 && self.window_half_length.is_finite()) {
            return Err(format!("window_half_length: must be finite and >= 0 m, got {}", self.window_half_length));
        }
        if !(0.0..=1.0).contains(&self.peak_fraction) {
            return Err(format!("peak_fraction: must be in [0, 1], got {}", self.peak_fraction));
        }
        if !(self.min_separation >= 0.0 && self.min_separation.is_finite()) {
            return Err(format!("min_separation: must be finite and >= 0 m, got {}", self.min_separation));
        }
        Ok(())
    }
}

/// A local maximum of an energy density.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Position along the track, m (refined between samples, see [`find_peaks`]).
    pub x: f64,
    /// Energy density there, units of the signal squared.
    pub energy: f64,
}

/// The result for one wavelength band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BandResult {
    /// The band as given, `[λ_low, λ_high]`, m.
    pub band: [f64; 2],
    /// Sample positions `x0 + m dx`, m.
    pub x: Vec<f64>,
    /// Short-time energy density of the band component, mean over the lines (Eq. 19), units of
    /// the settlement squared.
    pub energy: Vec<f64>,
    /// Plain scalogram energy density over the band's scales, mean over the lines, same units
    /// (for comparison; no short-time energy).
    pub scalogram_energy: Vec<f64>,
    /// Peaks of `energy`, ascending in `x`.
    pub peaks: Vec<Peak>,
}

/// Localises severe settlement in `lines` (each a profile sampled every `dx` m, the first
/// sample at `x0` m; any unit, m in the project), one [`BandResult`] per band of `settings`.
///
/// Lines of different lengths are all cut to the shortest. No lines, or empty ones, give
/// empty vectors; a `dx` that is not positive and finite, or a non-finite sample, gives NaN
/// energies (the FFT spreads a NaN over its whole line) and no peaks. A band below the
/// Nyquist wavelength has no scales and gives zero energy. `settings` is used as given (call
/// [`LocalisationSettings::validate`] when reading it); out-of-range values are clamped where
/// that is meaningful (`scales_per_octave` at least 1, window half length at least 0).
pub fn localise(lines: &[Vec<f64>], dx: f64, x0: f64, settings: &LocalisationSettings) -> Vec<BandResult> {
    let len = lines.iter().map(Vec::len).min().unwrap_or(0);
    let wavelet = settings.wavelet;
    let grids: Vec<ScaleGrid> =
        settings.bands.iter().map(|&band| ScaleGrid::for_band(wavelet, dx, band, settings.scales_per_octave)).collect();
    let largest = grids.iter().map(ScaleGrid::largest).fold(0.0, f64::max);

    let mut energies = vec![Vec::with_capacity(lines.len()); grids.len()];
    let mut scalograms = vec![Vec::with_capacity(lines.len()); grids.len()];
    for line in lines {
        let line = &line[..len];
        let transform = Transform::new(line, dx, wavelet, settings.extension, largest);
        let comparison = (settings.scalogram_extension != settings.extension)
            .then(|| Transform::new(line, dx, wavelet, settings.scalogram_extension, largest));
        for (b, grid) in grids.iter().enumerate() {
            let component = transform.band_component(grid);
            energies[b].push(short_time_energy(&component, dx, settings.window_half_length.max(0.0)));
            scalograms[b].push(comparison.as_ref().unwrap_or(&transform).scalogram_energy(grid));
        }
    }

    let x: Vec<f64> = (0..len).map(|m| x0 + m as f64 * dx).collect();
    settings
        .bands
        .iter()
        .zip(energies.iter().zip(&scalograms))
        .map(|(&band, (e, s))| {
            let (energy, scalogram_energy) = if len == 0 { (Vec::new(), Vec::new()) } else { (mean_over_lines(e), mean_over_lines(s)) };
            let peaks = find_peaks(&x, &energy, settings.peak_fraction, settings.min_separation);
            BandResult { band, x: x.clone(), energy, scalogram_energy, peaks }
        })
        .collect()
}

/// Eq. 19's total energy density `E*(x) = Σ_j E(x, Ω_j)` over the bands (sample by sample,
/// over the shortest band result).
pub fn total_energy(results: &[BandResult]) -> Vec<f64> {
    let len = results.iter().map(|r| r.energy.len()).min().unwrap_or(0);
    (0..len).map(|m| results.iter().map(|r| r.energy[m]).sum()).collect()
}

/// Local maxima of `energy` (sampled at ascending `x`) of at least `fraction` times its
/// largest value, at least `min_separation` apart, ascending in `x`.
///
/// A local maximum is a sample larger than its left neighbour and not smaller than its right
/// one (the first sample of a plateau); an end sample counts if it exceeds its only
/// neighbour, so energy that peaks at a record end is reported there. Zero energy is never a
/// peak. Of two candidates closer than `min_separation` the higher is kept (greedily, from the
/// highest down). An interior peak's position and value are refined by the parabola through
/// it and its neighbours. NaN samples are never peaks; an all-NaN or empty input gives none.
pub fn find_peaks(x: &[f64], energy: &[f64], fraction: f64, min_separation: f64) -> Vec<Peak> {
    let n = x.len().min(energy.len());
    let largest = energy[..n].iter().copied().filter(|e| e.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    if !(largest > 0.0) {
        return Vec::new();
    }
    let threshold = fraction * largest;
    let e = &energy[..n];
    let mut candidates: Vec<usize> = (0..n)
        .filter(|&i| {
            let left = i == 0 || e[i] > e[i - 1];
            let right = i + 1 == n || e[i] >= e[i + 1];
            e[i] > 0.0 && e[i] >= threshold && left && right && (n > 1)
        })
        .collect();
    candidates.sort_by(|&a, &b| e[b].total_cmp(&e[a]));
    let mut kept: Vec<usize> = Vec::new();
    for i in candidates {
        if kept.iter().all(|&k| (x[k] - x[i]).abs() >= min_separation) {
            kept.push(i);
        }
    }
    kept.sort_unstable();
    kept.into_iter()
        .map(|i| {
            if i == 0 || i + 1 == n {
                return Peak { x: x[i], energy: e[i] };
            }
            let (l, c, r) = (e[i - 1], e[i], e[i + 1]);
            let curvature = l - 2.0 * c + r;
            if !(curvature < 0.0) {
                return Peak { x: x[i], energy: c };
            }
            let shift = (0.5 * (l - r) / curvature).clamp(-0.5, 0.5);
            let spacing = if shift >= 0.0 { x[i + 1] - x[i] } else { x[i] - x[i - 1] };
            Peak { x: x[i] + shift * spacing, energy: c - 0.25 * (l - r) * shift }
        })
        .collect()
}


#[cfg(test)]
mod tests {
    use super::*;
    use serde::de::value::{Error as ValueError, MapDeserializer};

    const LENGTH: f64 = 60.0; // m
    const BUMPS: [f64; 4] = [1.5, 17.0, 33.3, 48.0]; // m; the first within 2 m of the left end
    const BUMP_HEIGHT: f64 = 0.5e-3; // m
    const BUMP_SIGMA: f64 = 0.2; // m: full width at half maximum 0.47 m

    fn positions(dx: f64) -> Vec<f64> {
        (0..=(LENGTH / dx).round() as usize).map(|m| m as f64 * dx).collect()
    }

    /// A smooth long-wave trend, 20 mm over 60 m with slope and curvature at both ends.
    fn trend(x: f64) -> f64 {
        0.02 * (x / LENGTH).powi(2)
    }

    fn bumps(x: f64, height: f64) -> f64 {
        BUMPS.iter().map(|&b| height * (-(x - b).powi(2) / (2.0 * BUMP_SIGMA * BUMP_SIGMA)).exp()).sum()
    }

    /// Trend, a 2 mm wave of 25 m (in the 2-30 m band, not in 0-2 m) and the bumps.
    fn profile(dx: f64, height: f64) -> Vec<f64> {
        positions(dx).iter().map(|&x| trend(x) + 0.002 * (2.0 * std::f64::consts::PI * x / 25.0).sin() + bumps(x, height)).collect()
    }

    /// Largest value of `values` over the samples with `x` in `[from, to]`.
    fn max_over(x: &[f64], values: &[f64], from: f64, to: f64) -> f64 {
        x.iter().zip(values).filter(|&(&xi, _)| xi >= from && xi <= to).map(|(_, &v)| v).fold(f64::NEG_INFINITY, f64::max)
    }

    fn near(peaks: &[Peak], x: f64, tolerance: f64) -> bool {
        peaks.iter().any(|p| (p.x - x).abs() <= tolerance)
    }

    #[test]
    fn short_wave_bumps_are_found_and_the_ends_stay_quiet() {
        for dx in [0.1, 0.25] {
            let results = localise(&[profile(dx, BUMP_HEIGHT)], dx, 0.0, &LocalisationSettings::default());
            assert_eq!(results.len(), 2);
            let short = &results[0];
            assert_eq!(short.band, [0.0, 2.0]);
            assert_eq!(short.x.len(), positions(dx).len());
            assert_eq!(short.peaks.len(), BUMPS.len(), "dx {dx}: {:?}", short.peaks);
            for (peak, &bump) in short.peaks.iter().zip(&BUMPS) {
                assert!((peak.x - bump).abs() <= 0.5, "dx {dx}: peak at {} for the bump at {bump}", peak.x);
            }
            for peak in &short.peaks {
                assert!(peak.x > 1.0 && peak.x < LENGTH - 1.0, "dx {dx}: peak at an end: {peak:?}");
            }
            // The bumps are alike, and so are their energies (within 10 %), the one near the end
            // included.
            let top = short.peaks.iter().map(|p| p.energy).fold(0.0, f64::max);
            assert!(short.peaks.iter().all(|p| p.energy > 0.9 * top), "dx {dx}: {:?}", short.peaks);
        }
    }

    #[test]
    fn plain_scalogram_has_a_far_larger_boundary_artefact_than_the_short_time_energy() {
        // At the right end (no bump within 11 m) the short-time energy of the 0-2 m band stays
        // below 1 % of its interior maximum; MATLAB's zero-padded scalogram there exceeds its
        // interior maximum more than a hundredfold (the 20 mm step at the end).
        for dx in [0.1, 0.25] {
            let result = &localise(&[profile(dx, BUMP_HEIGHT)], dx, 0.0, &LocalisationSettings::default())[0];
            let x = &result.x;
            let ste_end = max_over(x, &result.energy, LENGTH - 1.0, LENGTH) / max_over(x, &result.energy, 3.0, LENGTH - 3.0);
            let scalogram_end =
                max_over(x, &result.scalogram_energy, LENGTH - 1.0, LENGTH) / max_over(x, &result.scalogram_energy, 3.0, LENGTH - 3.0);
            assert!(ste_end < 0.01, "dx {dx}: short-time energy end ratio {ste_end}");
            assert!(scalogram_end > 100.0, "dx {dx}: scalogram end ratio {scalogram_end}");
        }
    }

    #[test]
    fn literal_zero_extension_puts_the_largest_energy_at_the_end() {
        // The paper's procedure with MATLAB's zero padding: the short-time energy's cut windows do
        // not remove the step at the end, whose short-wave energy exceeds the bumps'.
        let dx = 0.1;
        let settings = LocalisationSettings { extension: Extension::Zero, ..Default::default() };
        let result = &localise(&[profile(dx, BUMP_HEIGHT)], dx, 0.0, &settings)[0];
        let end = max_over(&result.x, &result.energy, LENGTH - 1.0, LENGTH);
        let interior = max_over(&result.x, &result.energy, 3.0, LENGTH - 3.0);
        assert!(end > 100.0 * interior, "{end} vs {interior}");
        assert!(near(&result.peaks, LENGTH, 1.0), "{:?}", result.peaks);
    }

    #[test]
    fn lines_are_averaged_and_positions_start_at_x0() {
        let dx = 0.1;
        let settings = LocalisationSettings { bands: vec![[0.0, 2.0]], ..Default::default() };
        let with = profile(dx, BUMP_HEIGHT);
        let without: Vec<f64> = positions(dx).iter().map(|&x| trend(x)).collect();
        let one = &localise(std::slice::from_ref(&with), dx, 0.0, &settings)[0];
        let two = &localise(&[with.clone(), without], dx, 100.0, &settings)[0];
        assert_eq!(two.x[0], 100.0);
        assert!((two.x[10] - 101.0).abs() < 1e-12);
        // The trend alone has (almost) no 0-2 m energy: the mean of the two is half of one.
        let top = one.energy.iter().copied().fold(0.0, f64::max);
        for (a, b) in one.energy.iter().zip(&two.energy).skip(30).take(500) {
            assert!((b - 0.5 * a).abs() <= 1e-6 * top, "{a} {b}");
        }
        assert_eq!(one.peaks.len(), two.peaks.len());
        for (p, q) in one.peaks.iter().zip(&two.peaks) {
            assert!((q.x - p.x - 100.0).abs() < 1e-6, "{p:?} {q:?}");
        }
        // Lines of different lengths are cut to the shortest.
        let cut = &localise(&[with.clone(), with[..300].to_vec()], dx, 0.0, &settings)[0];
        assert_eq!(cut.energy.len(), 300);
    }

    #[test]
    fn long_wave_band_localises_a_long_wave_dip() {
        // A 3 mm dip of σ = 1.5 m at 25 m on the trend: one peak in the 2-30 m band, at the dip.
        let dx = 0.2;
        let line: Vec<f64> = positions(dx).iter().map(|&x| trend(x) - 3e-3 * (-(x - 25.0f64).powi(2) / 4.5).exp()).collect();
        let results = localise(&[line], dx, 0.0, &LocalisationSettings::default());
        let long = &results[1];
        assert_eq!(long.peaks.len(), 1, "{:?}", long.peaks);
        assert!((long.peaks[0].x - 25.0).abs() < 0.5, "{:?}", long.peaks);
        // Eq. 19's total is the sum of the bands.
        let total = total_energy(&results);
        assert_eq!(total.len(), long.energy.len());
        assert!((total[100] - results[0].energy[100] - long.energy[100]).abs() <= 1e-15 * total[100].abs());
    }

    #[test]
    fn degenerate_input_gives_empty_or_nan_results() {
        let settings = LocalisationSettings::default();
        let none = localise(&[], 0.1, 0.0, &settings);
        assert_eq!(none.len(), 2);
        assert!(none.iter().all(|r| r.x.is_empty() && r.energy.is_empty() && r.peaks.is_empty()));
        let empty = localise(&[vec![]], 0.1, 0.0, &settings);
        assert!(empty.iter().all(|r| r.energy.is_empty()));
        let bad_dx = localise(&[vec![1.0; 50]], 0.0, 0.0, &settings);
        assert!(bad_dx.iter().all(|r| r.energy.iter().all(|e| e.is_nan()) && r.peaks.is_empty()));
        let mut nan = vec![0.0; 200];
        nan[7] = f64::NAN;
        let nan = localise(&[nan], 0.1, 0.0, &settings);
        assert!(nan.iter().all(|r| r.energy.iter().all(|e| e.is_nan()) && r.peaks.is_empty()));
        // A band below the Nyquist wavelength has no scales: zero energy, no peaks.
        let fine = LocalisationSettings { bands: vec![[0.0, 0.3]], ..Default::default() };
        let r = &localise(&[profile(0.25, BUMP_HEIGHT)], 0.25, 0.0, &fine)[0];
        assert!(r.energy.iter().all(|&e| e == 0.0) && r.peaks.is_empty());
    }

    #[test]
    fn peaks_are_local_maxima_above_the_fraction() {
        let x: Vec<f64> = (0..12).map(|i| i as f64).collect();
        let e = [0.0, 1.0, 3.0, 1.0, 0.5, 0.8, 0.6, 2.0, 9.0, 2.0, 1.0, 4.0];
        let peaks = find_peaks(&x, &e, 0.3, 0.0);
        // 3 at x = 2 (>= 2.7), 9 at x = 8, and the end sample 4 at x = 11; 0.8 is below 0.3 · 9.
        let xs: Vec<f64> = peaks.iter().map(|p| p.x.round()).collect();
        assert_eq!(xs, vec![2.0, 8.0, 11.0]);
        assert_eq!(peaks[2], Peak { x: 11.0, energy: 4.0 });
        // A lower fraction admits 0.8; a separation of 4 drops the end peak (3 from the highest).
        assert_eq!(find_peaks(&x, &e, 0.05, 0.0).len(), 4);
        let xs: Vec<f64> = find_peaks(&x, &e, 0.3, 4.0).iter().map(|p| p.x.round()).collect();
        assert_eq!(xs, vec![2.0, 8.0]);
        // Plateaus count once; zero and NaN never count.
        assert_eq!(find_peaks(&x[..5], &[0.0, 2.0, 2.0, 2.0, 0.0], 0.5, 0.0).len(), 1);
        assert!(find_peaks(&x[..3], &[0.0; 3], 0.5, 0.0).is_empty());
        assert!(find_peaks(&x[..3], &[f64::NAN; 3], 0.5, 0.0).is_empty());
        assert!(find_peaks(&[], &[], 0.5, 0.0).is_empty());
    }

    #[test]
    fn peak_position_is_refined_by_a_parabola() {
        let x: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let e: Vec<f64> = x.iter().map(|&xi| 2.0 - 5.0 * (xi - 0.937).powi(2)).collect();
        let peaks = find_peaks(&x, &e, 0.5, 0.0);
        assert_eq!(peaks.len(), 1);
        assert!((peaks[0].x - 0.937).abs() < 1e-12 && (peaks[0].energy - 2.0).abs() < 1e-12, "{:?}", peaks[0]);
    }

    #[test]
    fn settings_defaults_validation_and_reading() {
        let d = LocalisationSettings::default();
        assert_eq!(d.wavelet, Wavelet::Db6);
        assert_eq!(d.bands, vec![[0.0, 2.0], [2.0, 30.0]]);
        assert!(d.validate().is_ok());
        for (bad, field) in [
            (LocalisationSettings { bands: vec![], ..d.clone() }, "bands"),
            (LocalisationSettings { bands: vec![[2.0, 1.0]], ..d.clone() }, "bands[0]"),
            (LocalisationSettings { scales_per_octave: 0, ..d.clone() }, "scales_per_octave"),
            (LocalisationSettings { window_half_length: f64::NAN, ..d.clone() }, "window_half_length"),
            (LocalisationSettings { peak_fraction: 1.5, ..d.clone() }, "peak_fraction"),
            (LocalisationSettings { min_separation: -1.0, ..d.clone() }, "min_separation"),
        ] {
            assert!(bad.validate().unwrap_err().starts_with(field), "{field}");
        }
        let read =
            LocalisationSettings::deserialize(MapDeserializer::<_, ValueError>::new([("peak_fraction", 0.5), ("min_separation", 2.0)].into_iter()))
                .unwrap();
        assert_eq!(read, LocalisationSettings { peak_fraction: 0.5, min_separation: 2.0, ..d.clone() });
        let read =
            LocalisationSettings::deserialize(MapDeserializer::<_, ValueError>::new([("wavelet", "sym8"), ("extension", "zero")].into_iter()))
                .unwrap();
        assert_eq!(read, LocalisationSettings { wavelet: Wavelet::Sym8, extension: Extension::Zero, ..d.clone() });
        let err = LocalisationSettings::deserialize(MapDeserializer::<_, ValueError>::new([("peak_fraktion", 0.5)].into_iter())).unwrap_err();
        assert!(err.to_string().contains("peak_fraktion"), "{err}");
        let err = LocalisationSettings::deserialize(MapDeserializer::<_, ValueError>::new([("wavelet", "db7")].into_iter())).unwrap_err();
        assert!(err.to_string().contains("db7"), "{err}");
    }
}
