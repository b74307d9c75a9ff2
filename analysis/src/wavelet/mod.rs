//! Wavelets for the continuous wavelet transform (CWT) of settlement profiles, the paper's
//! section 5.2.2 (Eqs. 12-15, L565-620).
//!
//! - [`filters`]: the published filter coefficients of the families `db6` (the paper's choice
//!   and the default), `db5`, `sym6`, `sym8` and `bior4.4` (the alternatives of the paper's
//!   Fig. 32).
//! - [`cascade`]: `φ` and `ψ` on a dyadic grid by the cascade algorithm.
//! - [`spectrum`]: the Fourier transform `Ψ`, MATLAB's centre frequency `F_c`, the
//!   admissibility constant `C_ψ`.
//! - [`cwt`](mod@cwt): the CWT of a sampled record, its inverse over a band of wavelengths, the
//!   scalogram energy.
//!
//! For `bior4.4` every function here uses the **reconstruction (synthesis)** wavelet (the
//! `psi2`/`psi_r` of MATLAB's and PyWavelets' `wavefun`), built from `rec_lo` and `rec_hi`; for
//! the orthogonal families analysis and synthesis wavelets are the same.

pub mod cascade;
pub mod cwt;
pub mod filters;
pub mod spectrum;

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

use rustfft::num_complex::Complex;
use serde::{Deserialize, Serialize};

pub use cascade::Cascade;
pub use cwt::{Extension, ScaleGrid, Transform, band_component, cwt};
pub use filters::Filters;
pub use spectrum::SpectrumTable;

/// A wavelet family, named as in MATLAB and PyWavelets (`"db6"`, `"bior4.4"`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Wavelet {
    /// Daubechies with 5 vanishing moments, 10 taps, support `[0, 9]`.
    #[serde(rename = "db5")]
    Db5,
    /// Daubechies with 6 vanishing moments, 12 taps, support `[0, 11]`: the paper's choice.
    #[default]
    #[serde(rename = "db6")]
    Db6,
    /// Symlet (least-asymmetric Daubechies) with 6 vanishing moments, 12 taps.
    #[serde(rename = "sym6")]
    Sym6,
    /// Symlet with 8 vanishing moments, 16 taps.
    #[serde(rename = "sym8")]
    Sym8,
    /// Biorthogonal spline wavelet (CDF 9/7), 4 vanishing moments for analysis and synthesis;
    /// the transform uses its synthesis wavelet, support `[1, 8]`.
    #[serde(rename = "bior4.4")]
    Bior44,
}

impl Wavelet {
    /// All families, in the order of [`Wavelet::name`]'s table.
    pub const ALL: [Wavelet; 5] = [Wavelet::Db5, Wavelet::Db6, Wavelet::Sym6, Wavelet::Sym8, Wavelet::Bior44];

    /// MATLAB's and PyWavelets' name.
    pub fn name(self) -> &'static str {
        match self {
            Wavelet::Db5 => "db5",
            Wavelet::Db6 => "db6",
            Wavelet::Sym6 => "sym6",
            Wavelet::Sym8 => "sym8",
            Wavelet::Bior44 => "bior4.4",
        }
    }

    /// Orthogonal (analysis = synthesis) or only biorthogonal.
    pub fn is_orthogonal(self) -> bool {
        !matches!(self, Wavelet::Bior44)
    }

    /// Vanishing moments of the wavelet (of both wavelets for `bior4.4`): `∫ x^p ψ = 0` for
    /// `p < this`.
    pub fn vanishing_moments(self) -> usize {
        match self {
            Wavelet::Db5 => 5,
            Wavelet::Db6 | Wavelet::Sym6 => 6,
            Wavelet::Sym8 => 8,
            Wavelet::Bior44 => 4,
        }
    }

    /// The filter bank ([`filters`]).
    pub fn filters(self) -> Filters {
        match self {
            Wavelet::Db5 => Filters::orthogonal(&filters::DB5_DEC_LO),
            Wavelet::Db6 => Filters::orthogonal(&filters::DB6_DEC_LO),
            Wavelet::Sym6 => Filters::orthogonal(&filters::SYM6_DEC_LO),
            Wavelet::Sym8 => Filters::orthogonal(&filters::SYM8_DEC_LO),
            Wavelet::Bior44 => Filters::biorthogonal(&filters::BIOR44_DEC_LO, &filters::BIOR44_REC_LO),
        }
    }

    /// `φ` and `ψ` by the cascade algorithm on a grid of step 2^-10 (computed once per process).
    pub fn cascade(self) -> &'static Cascade {
        &self.properties().cascade
    }

    /// Support `[a, b]` of `ψ`, in units of its argument.
    pub fn support(self) -> [f64; 2] {
        self.cascade().psi_support
    }

    /// Energy centroid of `ψ` (the midpoint of its support for every family here). The CWT
    /// places the wavelet so that this point sits at the shift `τ`.
    pub fn centre(self) -> f64 {
        self.properties().centre
    }

    /// Centre frequency `F_c` as MATLAB's `centfrq(name)`, cycles per unit of the wavelet's
    /// argument ([`spectrum::centre_frequency`]): db6 and sym6 8/11 = 0.7273, db5 6/9 = 0.6667,
    /// sym8 10/15 = 0.6667, bior4.4 (synthesis wavelet) 6/9 = 0.6667.
    pub fn centre_frequency(self) -> f64 {
        self.properties().centre_frequency
    }

    /// The exact frequency of the maximum of `|Ψ|` (db6: 0.688), for comparison with
    /// [`Wavelet::centre_frequency`].
    pub fn peak_frequency(self) -> f64 {
        self.properties().spectrum.peak_frequency()
    }

    /// Admissibility constant for positive scales, `C_ψ = ∫_0^∞ |Ψ(ξ)|²/ξ dξ` (dimensionless).
    ///
    /// The paper's Eq. 15 integrates over all `ξ`, which is the constant of a reconstruction
    /// over positive *and* negative scales; Eq. 13 integrates over positive scales only, and for
    /// a real wavelet that needs half of Eq. 15's integral, this value. For an orthonormal
    /// wavelet it is `ln 2` exactly (`Σ_j |Ψ(2^j ξ)|² = 1`), a check of the numerics.
    pub fn admissibility(self) -> f64 {
        self.properties().admissibility
    }

    /// `Ψ(ξ) = ∫ ψ(x) e^{-2πiξx} dx` of `ψ` on its natural support, exact
    /// ([`spectrum::fourier_transform`]).
    pub fn fourier_transform(self, xi: f64) -> Complex<f64> {
        spectrum::fourier_transform(&self.filters(), xi)
    }

    /// `Ψ` tabulated and centred on [`Wavelet::centre`] (computed once per process).
    pub fn spectrum(self) -> &'static SpectrumTable {
        &self.properties().spectrum
    }

    /// Scale `a` (dimensionless, in samples, as MATLAB's `cwt` scales) whose wavelength is
    /// `wavelength` metres in a record sampled every `dx` metres: `a = F_c λ / dx` (Eq. 14 with
    /// the spatial frequency `Ω = 1/λ`, or MATLAB's `scal2frq` inverted).
    pub fn scale_for_wavelength(self, wavelength: f64, dx: f64) -> f64 {
        self.centre_frequency() * wavelength / dx
    }

    /// Wavelength `λ = a dx / F_c` (m) of scale `a` (samples) in a record sampled every `dx` m;
    /// its spatial frequency is `1/λ = F_c / (a dx)` (1/m).
    pub fn wavelength_for_scale(self, scale: f64, dx: f64) -> f64 {
        scale * dx / self.centre_frequency()
    }

    fn properties(self) -> &'static Properties {
        static CACHE: [OnceLock<Properties>; 5] = [const { OnceLock::new() }; 5];
        let index = Wavelet::ALL.iter().position(|&w| w == self).expect("every family is in ALL");
        CACHE[index].get_or_init(|| Properties::new(self))
    }
}

/// What is computed once per family.
struct Properties {
    cascade: Cascade,
    centre: f64,
    centre_frequency: f64,
    spectrum: SpectrumTable,
    admissibility: f64,
}

impl Properties {
    fn new(wavelet: Wavelet) -> Properties {
        let filters = wavelet.filters();
        let cascade = Cascade::new(&filters.rec_lo, &filters.rec_hi, cascade::DEFAULT_LEVELS);
        let centre = cascade.centroid();
        let centre_frequency = spectrum::centre_frequency(&cascade);
        let spectrum = SpectrumTable::new(&filters, centre);
        let admissibility = spectrum.admissibility();
        Properties { cascade, centre, centre_frequency, spectrum, admissibility }
    }
}

impl fmt::Display for Wavelet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Wavelet {
    type Err = String;

    /// A name of [`Wavelet::name`], case-insensitive.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Wavelet::ALL.into_iter().find(|w| w.name().eq_ignore_ascii_case(s)).ok_or_else(|| {
            let names: Vec<&str> = Wavelet::ALL.iter().map(|w| w.name()).collect();
            format!("unknown wavelet `{s}`; known: {}", names.join(", "))
        })
    }
}

#[cfg(test)]
mod tests;
