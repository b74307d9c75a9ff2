//! The continuous wavelet transform of a sampled record, its inverse over a band of scales,
//! and the scalogram energy: the paper's Eqs. 12-15 (L572-600).
//!
//! **Transform (Eq. 12).** For a record `S(x_m)`, `x_m = m dx`, and a scale `v = a dx` (m;
//! `a` dimensionless, in samples, MATLAB's convention):
//!
//! `W(v, τ) = v^{-1/2} ∫ S(x) ψ_c((x - τ)/v) dx`,   units of `S` times m^{1/2},
//!
//! at the sample positions `τ = x_n`. `ψ_c(u) = ψ(u + c)` is the wavelet placed with its energy
//! centroid `c` (= the midpoint of its support here) at `u = 0`, so that `W(v, τ)` describes the
//! record around `τ` (MATLAB's `cwt` centres its wavelets the same way); `ψ` is real for every
//! family here, so `ψ* = ψ`.
//!
//! **Discretisation.** The integral is evaluated exactly for the band-limited (Shannon)
//! interpolant of the samples, by FFT: `W(v, ·)` is the inverse transform of
//! `Ŝ(φ) √v Ψ_c*(aφ)`, `φ` in cycles per sample, with `Ψ` the exact Fourier transform of `ψ`
//! ([`super::spectrum`]). This is the CWT with the wavelet sampled at scale `v` after an ideal
//! anti-aliasing low-pass. We chose it over plainly sampling the cascade `ψ` at `k/a`: at the
//! smallest scales (a wavelength of two samples puts only 1.5 samples per unit of `ψ`'s
//! argument) the plainly sampled kernel aliases and loses its zero mean (db6 near
//! `a = 2 F_c`: kernel sum -0.21 against 0 for the wavelet, so a 20 mm trend would leak into
//! the 0-2 m band), and MATLAB's cell-averaged ("integrated wavelet") kernel keeps the zero
//! mean but attenuates short waves by `sinc²(φ)` (a 1 m wave sampled at 0.25 m keeps a gain of
//! 0.83, 68 % of its energy, in the inverse). The band-limited kernel has all of `ψ`'s
//! vanishing moments (polynomials up to degree `p - 1` give `W = 0`), no aliasing, and
//! reconstructs to better than 1e-3 where the scales cover the wavelet's spectrum. Its price:
//! at the smallest scales the kernel is cut at the Nyquist frequency and so is no longer
//! compactly supported (tails decaying like 1/distance, weighted by the record's content near
//! the Nyquist frequency).
//!
//! **Inverse over a band (Eqs. 13-15).** With `C_ψ` the admissibility constant for positive
//! scales ([`super::Wavelet::admissibility`]; half of Eq. 15's two-sided integral, see there),
//!
//! `S(x, band) = (1/C_ψ) ∫_{v_low}^{v_high} ∫ W(v, τ) v^{-1/2} ψ_c((x - τ)/v) dτ dv / v²`.
//!
//! The scales are log-spaced ([`ScaleGrid`]), `dv / v² = Δ ln v / v`, midpoints of equal
//! `Δ ln v` cells, so adjacent bands tile the scale axis and the sum of the band components is
//! the inverse over their union. In the frequency domain the band component is the record
//! filtered by the zero-phase gain `G(φ) = (1/C_ψ) Σ_j Δ |Ψ(a_j φ)|²`, which is how it is
//! computed. We use the numerically computed `C_ψ` (the tests check `C_ψ = ln 2` for the
//! orthonormal families) rather than normalising the discrete sum: then a band's gain is the
//! continuous transform's up to the log-spacing (whose ripple is below 1e-3 already at 4
//! scales per octave), and content outside every band, such as a trend longer than the
//! longest band, stays out of the bands, as the paper intends by discarding the approximation.
//!
//! **Boundary.** Outside the record `[x_0, x_{n-1}]` the signal is extended ([`Extension`]):
//! by zeros (MATLAB's `cwt`: a record that does not end at zero then has a step at each end,
//! which the transform sees at every scale, the classic boundary effect), symmetrically, or
//! antisymmetrically about the end samples (the default for the band components: continues
//! value and slope, so a smooth trend leaves only a curvature jump at the ends). The
//! extension is exact over the reach of the largest scale's wavelet (its support times the
//! scale) on either side, and then tapered smoothly to zero (Hann) over the same length, so
//! that the FFT's zero padding adds no step that the small scales' tails would see; the FFT
//! length is the next power of two beyond record plus extensions.

use std::sync::Arc;

use rustfft::{Fft, FftPlanner, num_complex::Complex};
use serde::{Deserialize, Serialize};

use super::Wavelet;

/// How the record is continued beyond its ends for the transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Extension {
    /// `S = 0` outside the record (MATLAB's `cwt`).
    Zero,
    /// Half-sample mirror, `S(-1) = S(0)`, `S(-k) = S(k - 1)` (MATLAB's `sym`): continuous
    /// value, slope reversed (a kink for a sloping record).
    Symmetric,
    /// Point reflection about the end sample, `S(-k) = 2 S(0) - S(k)` (and the same at the
    /// right end): continuous value and slope, only the curvature jumps. A straight line is
    /// continued exactly. Implemented as the chord between the end samples (whose transform is
    /// zero: `ψ` has at least two vanishing moments) plus the odd, bounded extension of the
    /// rest.
    #[default]
    Antisymmetric,
}

/// Log-spaced scales covering one band of wavelengths.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleGrid {
    /// Scales `a_j` (dimensionless, samples), ascending: the midpoints of `n` cells of equal
    /// `Δ ln a` between the band's scale limits.
    pub scales: Vec<f64>,
    /// `Δ ln a` of each cell.
    pub log_step: f64,
    /// The wavelength limits actually covered, m: the band's, with the lower one raised to the
    /// Nyquist wavelength `2 dx` (the smallest scale available, `a = 2 F_c`).
    pub wavelengths: [f64; 2],
}

impl ScaleGrid {
    /// The scales of the wavelength band `[λ_low, λ_high]` (m) in a record sampled every `dx`
    /// (m), Eq. 14: `a = F_c λ / dx`, with `λ_low` raised to `2 dx` (so a band `[0, 2]` starts at
    /// the Nyquist wavelength), and `ceil(octaves × scales_per_octave)` scales (at least one;
    /// `scales_per_octave` below 1 counts as 1). A band that is empty after raising `λ_low`
    /// (`λ_high <= 2 dx`), NaN, or a `dx` that is not positive and finite gives no scales.
    pub fn for_band(wavelet: Wavelet, dx: f64, band: [f64; 2], scales_per_octave: usize) -> ScaleGrid {
        let low = band[0].max(2.0 * dx);
        let high = band[1];
        if !(dx > 0.0 && dx.is_finite() && high > low && high.is_finite()) {
            return ScaleGrid { scales: Vec::new(), log_step: 0.0, wavelengths: [low, high] };
        }
        let (a_low, a_high) = (wavelet.scale_for_wavelength(low, dx), wavelet.scale_for_wavelength(high, dx));
        let span = (a_high / a_low).ln();
        let n = ((span / std::f64::consts::LN_2) * scales_per_octave.max(1) as f64).ceil().max(1.0) as usize;
        let log_step = span / n as f64;
        let scales = (0..n).map(|j| a_low * ((j as f64 + 0.5) * log_step).exp()).collect();
        ScaleGrid { scales, log_step, wavelengths: [low, high] }
    }

    /// Largest scale, or 0 for an empty grid.
    pub fn largest(&self) -> f64 {
        self.scales.last().copied().unwrap_or(0.0)
    }
}

/// A record prepared for the transform: chord removed (antisymmetric extension), extended,
/// zero-padded to a power of two and Fourier transformed once; coefficients, band components
/// and scalogram energies of any scales up to the largest one given are then one inverse FFT
/// each.
pub struct Transform {
    wavelet: Wavelet,
    dx: f64,
    len: usize,
    pad: usize,
    spectrum: Vec<Complex<f64>>,
    inverse: Option<Arc<dyn Fft<f64>>>,
}

impl Transform {
    /// Prepares `signal` (any unit, sampled every `dx` m) for scales up to `largest_scale`
    /// (samples). Larger scales still give numbers, but their wavelets reach past the
    /// extension into the FFT's zero padding.
    pub fn new(signal: &[f64], dx: f64, wavelet: Wavelet, extension: Extension, largest_scale: f64) -> Transform {
        let len = signal.len();
        let [a, b] = wavelet.support();
        let reach = (largest_scale.max(0.0) * (b - a)).ceil();
        let reach = if reach.is_finite() { reach as usize + 1 } else { 1 };
        // The exact extension over `reach`, then a Hann taper to zero over another `reach`.
        let pad = 2 * reach;
        if len == 0 || !(dx > 0.0 && dx.is_finite()) {
            return Transform { wavelet, dx, len, pad, spectrum: Vec::new(), inverse: None };
        }
        let fft_len = (len + 2 * pad).next_power_of_two();
        let residual = residual(signal, extension);
        let mut spectrum = vec![Complex::new(0.0, 0.0); fft_len];
        for (i, slot) in spectrum.iter_mut().take(len + 2 * pad).enumerate() {
            let j = i as isize - pad as isize;
            let distance = if j < 0 { (-j) as usize } else { (j as usize + 1).saturating_sub(len) };
            let taper = if distance <= reach {
                1.0
            } else {
                0.5 * (1.0 + (std::f64::consts::PI * (distance - reach) as f64 / reach as f64).cos())
            };
            *slot = Complex::new(taper * extended(&residual, j, extension), 0.0);
        }
        let mut planner = FftPlanner::new();
        planner.plan_fft_forward(fft_len).process(&mut spectrum);
        let inverse = Some(planner.plan_fft_inverse(fft_len));
        Transform { wavelet, dx, len, pad, spectrum, inverse }
    }

    /// Number of record samples.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for an empty record.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `W(v, x_m)` for `v = scale · dx`, at every record sample `m`; units of the signal times
    /// m^{1/2}. NaN everywhere for a bad `dx`.
    pub fn coefficients(&self, scale: f64) -> Vec<f64> {
        let spectrum = self.wavelet.spectrum();
        let gain = (scale * self.dx).sqrt();
        self.filtered(|phi| spectrum.value(scale * phi).conj() * gain)
    }

    /// The band component `S(x_m, band)` (Eq. 13) over the scales of `grid`, in the units of
    /// the signal. Zeros for an empty grid, NaN everywhere for a bad `dx`.
    pub fn band_component(&self, grid: &ScaleGrid) -> Vec<f64> {
        let gain = band_gain(self.wavelet, grid);
        self.filtered(|phi| Complex::new(gain(phi), 0.0))
    }

    /// Scalogram energy density over the scales of `grid`:
    /// `e(x_m) = (1/C_ψ) Σ_j Δ |W(v_j, x_m)|² / v_j`, the discretised
    /// `(1/C_ψ) ∫ |W(v, x)|² dv / v²`, in the units of the signal squared. Its integral over `x`
    /// is the record's energy in the band (for content well inside the band, `∫ e dx = ∫ S² dx`;
    /// a sine of amplitude `A` gives `e ≈ A²/2`), so it compares with the short-time energy.
    /// No window: this is the plain wavelet-transform energy the paper compares against.
    pub fn scalogram_energy(&self, grid: &ScaleGrid) -> Vec<f64> {
        if self.inverse.is_none() {
            return vec![if self.len == 0 { 0.0 } else { f64::NAN }; self.len];
        }
        let c = self.wavelet.admissibility();
        let mut energy = vec![0.0; self.len];
        for &a in &grid.scales {
            let w = self.coefficients(a);
            let weight = grid.log_step / (c * a * self.dx);
            for (e, wi) in energy.iter_mut().zip(&w) {
                *e += weight * wi * wi;
            }
        }
        energy
    }

    /// Multiplies the record's spectrum by `h(φ)` (`φ` in cycles per sample, `h(-φ) = h(φ)*`)
    /// and returns the real part of the record samples of the inverse transform.
    fn filtered(&self, h: impl Fn(f64) -> Complex<f64>) -> Vec<f64> {
        let Some(inverse) = &self.inverse else {
            return vec![if self.len == 0 { 0.0 } else { f64::NAN }; self.len];
        };
        let n = self.spectrum.len();
        let mut buffer: Vec<Complex<f64>> = self
            .spectrum
            .iter()
            .enumerate()
            .map(|(k, &s)| {
                let phi = if 2 * k <= n { k as f64 / n as f64 } else { k as f64 / n as f64 - 1.0 };
                let g = if phi >= 0.0 { h(phi) } else { h(-phi).conj() };
                s * g
            })
            .collect();
        inverse.process(&mut buffer);
        buffer[self.pad..self.pad + self.len].iter().map(|c| c.re / n as f64).collect()
    }
}

/// The zero-phase gain `G(φ) = (1/C_ψ) Σ_j Δ |Ψ(a_j φ)|²` of the inverse over `grid`.
fn band_gain(wavelet: Wavelet, grid: &ScaleGrid) -> impl Fn(f64) -> f64 + '_ {
    let spectrum = wavelet.spectrum();
    let weight = grid.log_step / wavelet.admissibility();
    move |phi: f64| weight * grid.scales.iter().map(|&a| spectrum.power(a * phi)).sum::<f64>()
}

/// CWT coefficients `W(v, x_m)` (Eq. 12) of `signal` (sampled every `dx` m) at each of `scales`
/// (samples), one row per scale; see the module header.
pub fn cwt(signal: &[f64], dx: f64, wavelet: Wavelet, scales: &[f64], extension: Extension) -> Vec<Vec<f64>> {
    let largest = scales.iter().copied().fold(0.0, f64::max);
    let transform = Transform::new(signal, dx, wavelet, extension, largest);
    scales.iter().map(|&a| transform.coefficients(a)).collect()
}

/// The band component (Eq. 13) of `signal` (sampled every `dx` m) over the scales of `grid`.
pub fn band_component(signal: &[f64], dx: f64, wavelet: Wavelet, grid: &ScaleGrid, extension: Extension) -> Vec<f64> {
    Transform::new(signal, dx, wavelet, extension, grid.largest()).band_component(grid)
}

/// The part of the signal that is extended: all of it, or (antisymmetric) the signal less the
/// chord between its end samples.
fn residual(signal: &[f64], extension: Extension) -> Vec<f64> {
    let n = signal.len();
    if extension != Extension::Antisymmetric || n < 2 {
        return signal.to_vec();
    }
    let (first, last) = (signal[0], signal[n - 1]);
    let slope = (last - first) / (n - 1) as f64;
    signal.iter().enumerate().map(|(i, &s)| s - (first + slope * i as f64)).collect()
}

/// The extended signal at index `j` (any integer), by repeated reflection at both ends.
fn extended(s: &[f64], j: isize, extension: Extension) -> f64 {
    let n = s.len() as isize;
    if (0..n).contains(&j) {
        return s[j as usize];
    }
    match extension {
        Extension::Zero => 0.0,
        Extension::Symmetric => {
            // Period 2n: fold into [0, 2n), then mirror the upper half.
            let k = j.rem_euclid(2 * n);
            s[if k < n { k } else { 2 * n - 1 - k } as usize]
        }
        Extension::Antisymmetric => {
            if n == 1 {
                return s[0];
            }
            // Point reflection about both end samples: one reflection at each end is a shift by
            // the period 2(n - 1) plus 2(S(n-1) - S(0)) (zero for a residual, which is then
            // odd-periodic), and within a period the right end's reflection.
            let period = 2 * (n - 1);
            let (first, last) = (s[0], s[(n - 1) as usize]);
            let (q, k) = (j.div_euclid(period), j.rem_euclid(period));
            let within = if k < n { s[k as usize] } else { 2.0 * last - s[(period - k) as usize] };
            q as f64 * 2.0 * (last - first) + within
        }
    }
}


#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sine(len: usize, dx: f64, amplitude: f64, wavelength: f64, phase: f64) -> Vec<f64> {
        (0..len).map(|m| amplitude * (2.0 * PI * m as f64 * dx / wavelength + phase).sin()).collect()
    }

    /// Root-mean-square of `a - b` relative to the rms of `b`, over samples `from..to`.
    fn relative_rms(a: &[f64], b: &[f64], from: usize, to: usize) -> f64 {
        let err: f64 = (from..to).map(|i| (a[i] - b[i]).powi(2)).sum();
        let norm: f64 = (from..to).map(|i| b[i] * b[i]).sum();
        (err / norm).sqrt()
    }

    fn mean_square(a: &[f64], from: usize, to: usize) -> f64 {
        a[from..to].iter().map(|v| v * v).sum::<f64>() / (to - from) as f64
    }

    #[test]
    fn extensions_reflect_as_documented() {
        let s = [1.0, 2.0, 4.0, 7.0];
        let at = |j, e| extended(&s, j, e);
        assert_eq!(at(-1, Extension::Zero), 0.0);
        assert_eq!(at(5, Extension::Zero), 0.0);
        // Half-sample mirror: ... 2 1 | 1 2 4 7 | 7 4 2 1 | 1 2 ...
        assert_eq!([at(-2, Extension::Symmetric), at(-1, Extension::Symmetric)], [2.0, 1.0]);
        assert_eq!([at(4, Extension::Symmetric), at(7, Extension::Symmetric), at(8, Extension::Symmetric)], [7.0, 1.0, 1.0]);
        // Point reflection: S(-k) = 2 S(0) - S(k), S(3 + k) = 2 S(3) - S(3 - k).
        assert_eq!([at(-1, Extension::Antisymmetric), at(-3, Extension::Antisymmetric)], [0.0, -5.0]);
        assert_eq!([at(4, Extension::Antisymmetric), at(6, Extension::Antisymmetric)], [10.0, 13.0]);
        // Twice reflected: S(-4) = 2 S(0) - S(4) = 2 - 10.
        assert_eq!(at(-4, Extension::Antisymmetric), -8.0);
        // A straight line is continued exactly, however far.
        let line: Vec<f64> = (0..5).map(|i| 3.0 - 0.5 * i as f64).collect();
        for j in -23..30 {
            assert!((extended(&line, j, Extension::Antisymmetric) - (3.0 - 0.5 * j as f64)).abs() < 1e-12, "j = {j}");
        }
        assert_eq!(extended(&[2.0], 7, Extension::Antisymmetric), 2.0);
    }

    #[test]
    fn scale_grid_follows_eq_14_and_tiles_adjacent_bands() {
        let (w, dx) = (Wavelet::Db6, 0.1);
        let fc = w.centre_frequency();
        let short = ScaleGrid::for_band(w, dx, [0.0, 2.0], 16);
        let long = ScaleGrid::for_band(w, dx, [2.0, 30.0], 16);
        assert_eq!(short.wavelengths, [0.2, 2.0]);
        // Cell edges: a_low = F_c · 2 dx / dx = 2 F_c (Nyquist), a_high = F_c · 2 m / dx.
        let first_edge = short.scales[0] * (-0.5 * short.log_step).exp();
        let last_edge = short.scales.last().unwrap() * (0.5 * short.log_step).exp();
        assert!((first_edge - 2.0 * fc).abs() < 1e-12);
        assert!((last_edge - fc * 2.0 / dx).abs() < 1e-10);
        assert!((long.scales[0] * (-0.5 * long.log_step).exp() - last_edge).abs() < 1e-10);
        assert_eq!(short.scales.len(), (10.0f64.log2() * 16.0).ceil() as usize);
        assert_eq!(long.scales.len(), (15.0f64.log2() * 16.0).ceil() as usize);
        assert!(ScaleGrid::for_band(w, dx, [0.0, 0.15], 16).scales.is_empty());
        assert!(ScaleGrid::for_band(w, 0.0, [0.0, 2.0], 16).scales.is_empty());
    }

    #[test]
    fn band_limited_signal_is_reconstructed_from_all_scales() {
        // Waves of 4 m and 10 m on 200 m sampled at 0.1 m; the 0-2 m and 2-30 m bands together
        // reconstruct them to 2 % rms from 10 m away from the ends (measured: 0.9 %; 0.1 % from
        // 40 m), with either extension.
        let (w, dx, len) = (Wavelet::Db6, 0.1, 2001);
        let s: Vec<f64> =
            sine(len, dx, 3e-3, 4.0, 0.0).iter().zip(sine(len, dx, 2e-3, 10.0, 0.3)).map(|(a, b)| a + b).collect();
        let grids = [ScaleGrid::for_band(w, dx, [0.0, 2.0], 16), ScaleGrid::for_band(w, dx, [2.0, 30.0], 16)];
        for extension in [Extension::Zero, Extension::Antisymmetric] {
            let t = Transform::new(&s, dx, w, extension, grids[1].largest());
            let parts: Vec<Vec<f64>> = grids.iter().map(|g| t.band_component(g)).collect();
            let sum: Vec<f64> = parts[0].iter().zip(&parts[1]).map(|(a, b)| a + b).collect();
            let err = relative_rms(&sum, &s, 100, len - 100);
            assert!(err < 0.02, "{extension:?}: {err}");
            assert!(relative_rms(&sum, &s, 400, len - 400) < 0.002, "{extension:?}");
            // Both waves are longer than 2 m: nearly nothing in the short band.
            assert!(mean_square(&parts[0], 400, len - 400) < 1e-3 * mean_square(&s, 400, len - 400));
        }
        // Other families reconstruct as well.
        for w in [Wavelet::Db5, Wavelet::Sym8, Wavelet::Bior44] {
            let grid = ScaleGrid::for_band(w, dx, [0.0, 30.0], 16);
            let r = band_component(&s, dx, w, &grid, Extension::Antisymmetric);
            assert!(relative_rms(&r, &s, 400, len - 400) < 0.005, "{w}");
        }
    }

    #[test]
    fn one_metre_wave_goes_into_the_short_band() {
        for (dx, kept) in [(0.1, 0.99), (0.25, 0.97)] {
            let len = (200.0 / dx) as usize + 1;
            let s = sine(len, dx, 1e-3, 1.0, 0.2);
            let w = Wavelet::Db6;
            let short = band_component(&s, dx, w, &ScaleGrid::for_band(w, dx, [0.0, 2.0], 16), Extension::Antisymmetric);
            let long = band_component(&s, dx, w, &ScaleGrid::for_band(w, dx, [2.0, 30.0], 16), Extension::Antisymmetric);
            let (from, to) = (len / 10, len - len / 10);
            let total = mean_square(&s, from, to);
            let in_short = mean_square(&short, from, to) / total;
            let in_long = mean_square(&long, from, to) / total;
            assert!(in_short > kept && in_short < 1.0 + 1e-3, "dx {dx}: {in_short}");
            // The wavelet's spectral tail beyond 2 F_c (gain 5e-4, energy 2.5e-7) and, mostly, the
            // record ends seen by the long band's wide wavelets (1.6e-5 at dx = 0.1).
            assert!(in_long < 1e-4, "dx {dx}: {in_long}");
        }
    }

    #[test]
    fn coefficients_of_a_sine_match_the_closed_form() {
        // W(v, τ) of A sin(2πx/λ) is A √v |Ψ(v/λ)| sin(2πτ/λ + arg): its amplitude over τ.
        let (w, dx, len) = (Wavelet::Db6, 0.1, 4001);
        let (amplitude, wavelength) = (2.0, 3.0);
        let s = sine(len, dx, amplitude, wavelength, 0.0);
        for a in [5.0, 21.8, 40.0] {
            let coefficients = Transform::new(&s, dx, w, Extension::Antisymmetric, a).coefficients(a);
            let v = a * dx;
            let expected = amplitude * v.sqrt() * w.fourier_transform(v / wavelength).norm();
            let rms = (mean_square(&coefficients, 1000, 3000)).sqrt() * std::f64::consts::SQRT_2;
            assert!((rms - expected).abs() < 2e-3 * expected, "a = {a}: {rms} vs {expected}");
        }
    }

    #[test]
    fn scalogram_energy_of_a_sine_is_its_mean_square() {
        // A real wavelet's |W|² ripples at twice the wave's frequency, so the check is on the
        // mean over whole half-periods: ∫ e dx = ∫ S² dx. Whole periods from a zero, so that the
        // antisymmetric extension continues the sine exactly (no end effect).
        let (w, dx, len) = (Wavelet::Db6, 0.1, 3001);
        let s = sine(len, dx, 1.5, 6.0, 0.0);
        let grid = ScaleGrid::for_band(w, dx, [0.0, 60.0], 16);
        let e = Transform::new(&s, dx, w, Extension::Antisymmetric, grid.largest()).scalogram_energy(&grid);
        let mean = e[1000..1990].iter().sum::<f64>() / 990.0;
        assert!((mean - 1.125).abs() < 0.01 * 1.125, "{mean}");
    }

    #[test]
    fn polynomials_have_no_coefficients() {
        // Vanishing moments: a cubic has W = 0 away from the ends (with the antisymmetric
        // extension a line and a constant have W = 0 everywhere).
        let (w, dx, len) = (Wavelet::Db6, 0.1, 1001);
        let cubic: Vec<f64> = (0..len).map(|m| {
            let x = m as f64 * dx - 50.0;
            2.0 + 0.3 * x - 0.01 * x * x + 1e-4 * x * x * x
        }).collect();
        let scale = 20.0;
        let t = Transform::new(&cubic, dx, w, Extension::Antisymmetric, scale);
        let wc = t.coefficients(scale);
        // Away from the ends by the wavelet's reach (values of the cubic up to 14, slope 0.3).
        let reach = (scale * 11.0) as usize;
        for &c in &wc[reach..len - reach] {
            assert!(c.abs() < 1e-9, "{c}");
        }
        for (signal, name) in [(vec![3.0; 300], "constant"), ((0..300).map(|m| 1.0 - 0.02 * m as f64).collect(), "line")] {
            let t = Transform::new(&signal, dx, w, Extension::Antisymmetric, 50.0);
            for a in [1.5, 10.0, 50.0] {
                assert!(t.coefficients(a).iter().all(|c| c.abs() < 1e-12), "{name}, a = {a}");
            }
        }
    }

    #[test]
    fn zero_extension_shows_the_boundary_effect() {
        // A constant record: zero padding makes a step at each end, seen at every scale near the
        // ends; in the interior the coefficients vanish.
        let (w, dx) = (Wavelet::Db6, 0.1);
        let s = vec![1.0; 600];
        let t = Transform::new(&s, dx, w, Extension::Zero, 10.0);
        let c = t.coefficients(10.0);
        assert!(c[0].abs() > 0.1, "{}", c[0]);
        // Not exactly zero 30 m from the steps: the band-limited kernel's tails (module header).
        assert!(c[300].abs() < 1e-4 * c[0].abs(), "{} vs {}", c[300], c[0]);
        let ts = Transform::new(&s, dx, w, Extension::Symmetric, 10.0);
        assert!(ts.coefficients(10.0).iter().all(|v| v.abs() < 1e-9));
    }

    #[test]
    fn degenerate_records() {
        let (w, grid) = (Wavelet::Db6, ScaleGrid::for_band(Wavelet::Db6, 0.1, [0.0, 2.0], 8));
        assert!(band_component(&[], 0.1, w, &grid, Extension::Zero).is_empty());
        assert!(band_component(&[1.0; 10], -1.0, w, &grid, Extension::Zero).iter().all(|v| v.is_nan()));
        assert_eq!(band_component(&[4.0], 0.1, w, &grid, Extension::Antisymmetric).len(), 1);
        assert!(cwt(&[1.0, 2.0], 0.1, w, &[], Extension::Zero).is_empty());
        let rows = cwt(&[1.0; 40], 0.1, w, &[2.0, 3.0], Extension::Symmetric);
        assert_eq!((rows.len(), rows[0].len()), (2, 40));
    }
}
