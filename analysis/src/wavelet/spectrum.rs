//! The wavelet in the frequency domain: its Fourier transform, centre frequency and
//! admissibility constant.
//!
//! Fourier convention: `Ψ(ξ) = ∫ ψ(x) e^{-2πiξx} dx`, `ξ` in cycles per unit of the wavelet's
//! argument (unitary: `∫|Ψ|² dξ = ∫ψ² dx`). From the two-scale relations (see
//! [`super::cascade`]) it is the infinite product
//!
//! `Ψ(ξ) = m₁(ξ/2) Π_{j≥2} m₀(ξ/2^j)`,  `m(η) = (1/√2) Σ_k f_k e^{-2πikη}`
//!
//! with `f = rec_lo` for `m₀` and `rec_hi` for `m₁`. [`fourier_transform`] evaluates it exactly
//! (factors down to `η < 1e-9`, the rest as `e^{-2πiμη}` to first order, `μ` the first moment
//! of `m₀`), independently of the cascade; the tests check the two against each other.

use rustfft::{FftPlanner, num_complex::Complex};

use super::cascade::Cascade;
use super::filters::Filters;

/// Step of the tabulated transform, cycles per unit of the wavelet's argument.
pub const TABLE_STEP: f64 = 1.0 / 1024.0;
/// The table ends here; beyond it `|Ψ|²` is taken as zero. For the families here the part of
/// `∫|Ψ|²/ξ dξ` beyond `ξ = 16` is below 3e-8 of the whole (beyond 64, below 2e-11).
pub const TABLE_END: f64 = 32.0;

/// `Ψ(ξ)` of the synthesis wavelet of `filters` (on its natural support, not centred).
pub fn fourier_transform(filters: &Filters, xi: f64) -> Complex<f64> {
    let m = |f: &[f64], eta: f64| -> Complex<f64> {
        let z = Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * eta);
        // Horner in z: Σ f_k z^k
        let mut acc = Complex::new(0.0, 0.0);
        for &c in f.iter().rev() {
            acc = acc * z + c;
        }
        acc / std::f64::consts::SQRT_2
    };
    let mu: f64 = filters.rec_lo.iter().enumerate().map(|(k, &g)| k as f64 * g).sum::<f64>() / std::f64::consts::SQRT_2;
    let mut product = m(&filters.rec_hi, xi / 2.0);
    let mut eta = xi / 2.0;
    loop {
        eta /= 2.0;
        if eta.abs() < 1e-9 {
            // Π_{i≥j} m₀(ξ/2^i) ≈ exp(-2πiμ Σ_{i≥j} ξ/2^i) = exp(-2πiμ · 2η)
            product *= Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * mu * 2.0 * eta);
            return product;
        }
        product *= m(&filters.rec_lo, eta);
    }
}

/// `Ψ` tabulated on `ξ = k · TABLE_STEP`, `0 <= ξ <= TABLE_END`, centred on the wavelet's
/// energy centroid `c`: `Ψ_c(ξ) = Ψ(ξ) e^{2πiξc}`, the transform of `ψ(x + c)`.
#[derive(Debug, Clone)]
pub struct SpectrumTable {
    centred: Vec<Complex<f64>>,
    power: Vec<f64>,
}

impl SpectrumTable {
    /// Tabulates [`fourier_transform`] of `filters`, centred at `centre`.
    pub fn new(filters: &Filters, centre: f64) -> SpectrumTable {
        let len = (TABLE_END / TABLE_STEP).round() as usize + 1;
        let centred: Vec<Complex<f64>> = (0..len)
            .map(|k| {
                let xi = k as f64 * TABLE_STEP;
                fourier_transform(filters, xi) * Complex::from_polar(1.0, 2.0 * std::f64::consts::PI * xi * centre)
            })
            .collect();
        let power = centred.iter().map(|c| c.norm_sqr()).collect();
        SpectrumTable { centred, power }
    }

    /// Centred `Ψ_c(ξ)` by linear interpolation; `Ψ_c(-ξ) = conj Ψ_c(ξ)` (real `ψ`); zero
    /// beyond `TABLE_END`.
    pub fn value(&self, xi: f64) -> Complex<f64> {
        let v = lookup(&self.centred, xi.abs()).unwrap_or_default();
        if xi < 0.0 { v.conj() } else { v }
    }

    /// `|Ψ(ξ)|²` by linear interpolation (even in `ξ`); zero beyond `TABLE_END`.
    pub fn power(&self, xi: f64) -> f64 {
        lookup(&self.power, xi.abs()).unwrap_or(0.0)
    }

    /// Admissibility constant for positive scales, `C_ψ = ∫_0^∞ |Ψ(ξ)|² / ξ dξ`, by the
    /// trapezoidal rule on the table (the integrand vanishes like `ξ^(2p-1)` at 0).
    pub fn admissibility(&self) -> f64 {
        let f = |k: usize| if k == 0 { 0.0 } else { self.power[k] / (k as f64 * TABLE_STEP) };
        let n = self.power.len();
        TABLE_STEP * ((1..n - 1).map(f).sum::<f64>() + 0.5 * (f(0) + f(n - 1)))
    }

    /// Frequency of the maximum of `|Ψ(ξ)|`, refined by a parabola through the three table
    /// points around it, cycles per unit.
    pub fn peak_frequency(&self) -> f64 {
        let k = (1..self.power.len() - 1).max_by(|&a, &b| self.power[a].total_cmp(&self.power[b])).unwrap_or(1);
        let (l, c, r) = (self.power[k - 1], self.power[k], self.power[k + 1]);
        let curvature = l - 2.0 * c + r;
        let shift = if curvature < 0.0 { (0.5 * (l - r) / curvature).clamp(-0.5, 0.5) } else { 0.0 };
        (k as f64 + shift) * TABLE_STEP
    }
}

fn lookup<T>(table: &[T], xi: f64) -> Option<T>
where
    T: Copy + std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T>,
{
    let t = xi / TABLE_STEP;
    if !(t <= (table.len() - 1) as f64) {
        return None;
    }
    let i = (t.floor() as usize).min(table.len() - 2);
    let w = t - i as f64;
    Some(table[i] * (1.0 - w) + table[i + 1] * w)
}

/// Centre frequency as MATLAB's `centfrq` computes it (and PyWavelets' `central_frequency`):
/// the FFT of the sampled `ψ` over the whole domain `[0, N-1]` (length `T = N - 1`), the bin
/// `k` of largest magnitude among `1..=len/2`, and `F_c = k / T` cycles per unit. `F_c` is
/// therefore a multiple of `1/T` (db6: 8/11 = 0.7273), not the exact maximum of `|Ψ|` (db6:
/// 0.688, [`SpectrumTable::peak_frequency`]); we keep MATLAB's value because the paper's
/// scale-to-wavelength map (Eq. 14) was made with it.
pub fn centre_frequency(cascade: &Cascade) -> f64 {
    let mut buffer: Vec<Complex<f64>> = cascade.psi.iter().map(|&v| Complex::new(v, 0.0)).collect();
    let len = buffer.len();
    FftPlanner::new().plan_fft_forward(len).process(&mut buffer);
    let k = (1..=len / 2).max_by(|&a, &b| buffer[a].norm().total_cmp(&buffer[b].norm())).unwrap_or(1);
    k as f64 / cascade.domain_length()
}
