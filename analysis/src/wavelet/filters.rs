//! Filter coefficients of the wavelet families (Daubechies, *Ten Lectures on Wavelets*, 1992,
//! ch. 6 and 8; Cohen, Daubechies and Feauveau 1992 for `bior4.4`), in the order and sign
//! convention of MATLAB's `wfilters` and PyWavelets 1.8 (`pywt.Wavelet(name).dec_lo`).
//!
//! The values are the exact ones of the spectral factorisation, evaluated in 50-digit
//! arithmetic and rounded to `f64` (17 significant digits):
//!
//! - `dbN`: `m₀(z) ∝ (1 + z)^N L(z)` with `|L|² = P_N(sin² πξ)`,
//!   `P_N(y) = Σ_{k<N} C(N-1+k, k) y^k`, all roots of `L` inside the unit circle (extremal
//!   phase). These agree with PyWavelets' tables to the last bit.
//! - `symN`: the same `P_N` with the least-asymmetric choice of roots (the choice that
//!   reproduces MATLAB's and PyWavelets' `symN`). Their tables carry only about 12 correct
//!   digits (orthonormality fails there by 8e-13 for sym6); ours differ from them by at most
//!   1.5e-12 (sym6) and 9e-13 (sym8) and satisfy orthonormality to round-off.
//! - `bior4.4` (CDF 9/7): `P_4(y) = 1 + 4y + 10y² + 20y³` split at its real root `y₁`:
//!   synthesis `∝ cos⁴(πξ)(1 - y/y₁)` (7 taps), analysis `∝ cos⁴(πξ) P_4(y)/(1 - y/y₁)` (9 taps),
//!   each normalised to sum `√2`. The 12-digit tables of MATLAB and PyWavelets differ from
//!   these by up to 6e-13.
//!
//! The tests check the defining identities (sum `√2`, orthonormality or biorthogonality,
//! vanishing moments) to about 1e-15.
//!
//! Only the low-pass filters are written out; the high-pass filters follow from them by the
//! quadrature-mirror rules of PyWavelets and MATLAB (`N` taps, `k = 0..N`):
//!
//! - orthogonal families: `rec_lo[k] = dec_lo[N-1-k]`;
//! - all families: `dec_hi[k] = (-1)^(k+1) rec_lo[k]` and `rec_hi[k] = (-1)^k dec_lo[k]`.
//!
//! The biorthogonal `bior4.4` (Cohen-Daubechies-Feauveau 9/7) is padded with zeros to ten taps
//! for both filters, as in PyWavelets and MATLAB, so that both share one index range.

/// Daubechies 5, decomposition low-pass (10 taps).
pub const DB5_DEC_LO: [f64; 10] = [
    0.0033357252854737712,
    -0.012580751999081999,
    -0.006241490212798274,
    0.07757149384004572,
    -0.032244869584638375,
    -0.24229488706638203,
    0.13842814590132074,
    0.7243085284377729,
    0.6038292697971896,
    0.16010239797419293,
];

/// Daubechies 6, decomposition low-pass (12 taps).
pub const DB6_DEC_LO: [f64; 12] = [
    -0.0010773010853084796,
    0.004777257510945511,
    0.0005538422011614961,
    -0.03158203931748603,
    0.027522865530305727,
    0.09750160558732304,
    -0.12976686756726194,
    -0.22626469396543983,
    0.31525035170919763,
    0.7511339080210954,
    0.49462389039845306,
    0.11154074335010947,
];

/// Symlet 6, decomposition low-pass (12 taps).
pub const SYM6_DEC_LO: [f64; 12] = [
    0.015404109327044824,
    0.0034907120842221626,
    -0.11799011114852002,
    -0.04831174258569806,
    0.49105594192797375,
    0.787641141028651,
    0.3379294217281658,
    -0.07263752278637658,
    -0.02106029251237085,
    0.04472490177078139,
    0.0017677118642540077,
    -0.00780070832503238,
];

/// Symlet 8, decomposition low-pass (16 taps).
pub const SYM8_DEC_LO: [f64; 16] = [
    -0.0033824159510050028,
    -0.0005421323318000107,
    0.03169508781152599,
    0.007607487324976609,
    -0.14329423835127267,
    -0.061273359067811076,
    0.4813596512590534,
    0.777185751699628,
    0.36444189483617895,
    -0.0519458381078818,
    -0.027219029917103486,
    0.04913717967373029,
    0.0038087520138944896,
    -0.014952258337062199,
    -0.0003029205147241331,
    0.001889950332767689,
];

/// Biorthogonal 4.4 (CDF 9/7), decomposition (analysis) low-pass: 9 taps, zero-padded to 10.
pub const BIOR44_DEC_LO: [f64; 10] = [
    0.0,
    0.03782845550699546,
    -0.02384946501938,
    -0.1106244044184234,
    0.37740285561265374,
    0.8526986790094034,
    0.37740285561265374,
    -0.1106244044184234,
    -0.02384946501938,
    0.03782845550699546,
];

/// Biorthogonal 4.4 (CDF 9/7), reconstruction (synthesis) low-pass: 7 taps, zero-padded to 10.
pub const BIOR44_REC_LO: [f64; 10] = [
    0.0,
    -0.06453888262893843,
    -0.04068941760955844,
    0.4180922732222122,
    0.7884856164056644,
    0.4180922732222122,
    -0.04068941760955844,
    -0.06453888262893843,
    0.0,
    0.0,
];

/// The four filters of a two-channel filter bank, all of one length `N`.
#[derive(Debug, Clone, PartialEq)]
pub struct Filters {
    /// Decomposition (analysis) low-pass.
    pub dec_lo: Vec<f64>,
    /// Decomposition (analysis) high-pass.
    pub dec_hi: Vec<f64>,
    /// Reconstruction (synthesis) low-pass: the two-scale coefficients of the scaling function.
    pub rec_lo: Vec<f64>,
    /// Reconstruction (synthesis) high-pass: the two-scale coefficients of the wavelet.
    pub rec_hi: Vec<f64>,
}

impl Filters {
    /// The filter bank of an orthogonal family from its decomposition low-pass.
    pub fn orthogonal(dec_lo: &[f64]) -> Filters {
        let rec_lo: Vec<f64> = dec_lo.iter().rev().copied().collect();
        Filters::biorthogonal(dec_lo, &rec_lo)
    }

    /// The filter bank of a biorthogonal family from its two low-pass filters (same length).
    pub fn biorthogonal(dec_lo: &[f64], rec_lo: &[f64]) -> Filters {
        let sign = |k: usize| if k % 2 == 0 { 1.0 } else { -1.0 };
        Filters {
            dec_lo: dec_lo.to_vec(),
            dec_hi: rec_lo.iter().enumerate().map(|(k, &c)| -sign(k) * c).collect(),
            rec_lo: rec_lo.to_vec(),
            rec_hi: dec_lo.iter().enumerate().map(|(k, &c)| sign(k) * c).collect(),
        }
    }

    /// Number of taps `N` (zero padding included).
    pub fn len(&self) -> usize {
        self.rec_lo.len()
    }

    /// Never true for the families here.
    pub fn is_empty(&self) -> bool {
        self.rec_lo.is_empty()
    }
}
