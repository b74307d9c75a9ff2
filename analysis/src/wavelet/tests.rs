//! Tests of the filters, the cascade and the wavelet's spectrum against their defining
//! identities.

use super::*;

/// `Σ_k a_k b_{k + shift}` over the common index range.
fn correlation(a: &[f64], b: &[f64], shift: isize) -> f64 {
    (0..a.len() as isize)
        .filter(|&k| (0..b.len() as isize).contains(&(k + shift)))
        .map(|k| a[k as usize] * b[(k + shift) as usize])
        .sum()
}

/// `Σ_k k^p f_k`, relative to `Σ_k |k^p f_k|` (so large powers do not swamp the tolerance).
fn relative_moment(f: &[f64], p: i32) -> f64 {
    let terms: Vec<f64> = f.iter().enumerate().map(|(k, &c)| (k as f64).powi(p) * c).collect();
    terms.iter().sum::<f64>().abs() / terms.iter().map(|t| t.abs()).sum::<f64>()
}

#[test]
fn low_pass_filters_sum_to_root_two_and_high_pass_to_zero() {
    for w in Wavelet::ALL {
        let f = w.filters();
        for (name, taps, expected) in [
            ("dec_lo", &f.dec_lo, std::f64::consts::SQRT_2),
            ("rec_lo", &f.rec_lo, std::f64::consts::SQRT_2),
            ("dec_hi", &f.dec_hi, 0.0),
            ("rec_hi", &f.rec_hi, 0.0),
        ] {
            let sum: f64 = taps.iter().sum();
            assert!((sum - expected).abs() < 2e-15, "{w} {name}: {sum}");
        }
    }
}

#[test]
fn orthogonal_filters_are_orthonormal_under_even_shifts() {
    for w in Wavelet::ALL.into_iter().filter(|w| w.is_orthogonal()) {
        let f = w.filters();
        let n = f.len() as isize;
        for m in -(n / 2)..=(n / 2) {
            let delta = if m == 0 { 1.0 } else { 0.0 };
            for (name, a, b, expected) in [
                ("lo lo", &f.rec_lo, &f.rec_lo, delta),
                ("hi hi", &f.rec_hi, &f.rec_hi, delta),
                ("lo hi", &f.rec_lo, &f.rec_hi, 0.0),
            ] {
                let got = correlation(a, b, 2 * m);
                assert!((got - expected).abs() < 1e-15, "{w} {name}, shift {}: {got}", 2 * m);
            }
        }
        // Decomposition filters are the time-reversed reconstruction filters.
        let reversed: Vec<f64> = f.rec_hi.iter().rev().copied().collect();
        assert_eq!(f.dec_hi, reversed, "{w}");
    }
}

#[test]
fn bior44_filters_are_biorthogonal() {
    let f = Wavelet::Bior44.filters();
    // Duals in the same orientation as the synthesis filters.
    let dual_lo: Vec<f64> = f.dec_lo.iter().rev().copied().collect();
    let dual_hi: Vec<f64> = f.dec_hi.iter().rev().copied().collect();
    for m in -5..=5 {
        let delta = if m == 0 { 1.0 } else { 0.0 };
        for (name, a, b, expected) in [
            ("lo, dual lo", &f.rec_lo, &dual_lo, delta),
            ("hi, dual hi", &f.rec_hi, &dual_hi, delta),
            ("lo, dual hi", &f.rec_lo, &dual_hi, 0.0),
            ("hi, dual lo", &f.rec_hi, &dual_lo, 0.0),
        ] {
            let got = correlation(a, b, 2 * m);
            assert!((got - expected).abs() < 1e-15, "{name}, shift {}: {got}", 2 * m);
        }
    }
    // Not orthogonal: the synthesis low-pass is not orthonormal to its own shifts.
    assert!((correlation(&f.rec_lo, &f.rec_lo, 0) - 1.0).abs() > 0.01);
}

#[test]
fn high_pass_filters_have_the_stated_vanishing_moments() {
    for w in Wavelet::ALL {
        let f = w.filters();
        let p = w.vanishing_moments() as i32;
        for (name, taps) in [("rec_hi", &f.rec_hi), ("dec_hi", &f.dec_hi)] {
            for q in 0..p {
                let m = relative_moment(taps, q);
                assert!(m < 1e-14, "{w} {name} moment {q}: {m}");
            }
            // ... and no more.
            let m = relative_moment(taps, p);
            assert!(m > 1e-5, "{w} {name} moment {p} should not vanish: {m}");
        }
    }
}

#[test]
fn cascade_functions_have_unit_integral_zero_mean_and_unit_norm() {
    for w in Wavelet::ALL {
        let c = w.cascade();
        assert_eq!(c.step, 1.0 / 1024.0);
        assert_eq!(c.psi.len(), (w.filters().len() - 1) * 1024 + 1);
        let phi_integral = c.integrate(|i| c.phi[i]);
        let psi_integral = c.integrate(|i| c.psi[i]);
        assert!((phi_integral - 1.0).abs() < 1e-12, "{w}: ∫φ = {phi_integral}");
        assert!(psi_integral.abs() < 1e-12, "{w}: ∫ψ = {psi_integral}");
        if w.is_orthogonal() {
            let norm = c.integrate(|i| c.psi[i] * c.psi[i]);
            assert!((norm - 1.0).abs() < 1e-8, "{w}: ∫ψ² = {norm}");
        }
    }
}

#[test]
fn cascade_integer_shifts_are_orthonormal_for_orthogonal_families() {
    for w in Wavelet::ALL.into_iter().filter(|w| w.is_orthogonal()) {
        let c = w.cascade();
        let per_unit = 1024;
        let n = c.psi.len();
        let shifted = |f: &[f64], g: &[f64], k: usize| -> f64 {
            // ∫ f(x) g(x - k) dx on the grid
            c.integrate(|i| if i >= k * per_unit { f[i] * g[i - k * per_unit] } else { 0.0 })
        };
        for k in 0..(n / per_unit) {
            let delta = if k == 0 { 1.0 } else { 0.0 };
            let pp = shifted(&c.phi, &c.phi, k);
            let ss = shifted(&c.psi, &c.psi, k);
            let ps = shifted(&c.phi, &c.psi, k);
            let sp = shifted(&c.psi, &c.phi, k);
            assert!((pp - delta).abs() < 1e-7, "{w} <φ, φ(·-{k})> = {pp}");
            assert!((ss - delta).abs() < 1e-7, "{w} <ψ, ψ(·-{k})> = {ss}");
            assert!(ps.abs() < 1e-7 && sp.abs() < 1e-7, "{w} <φ, ψ(·-{k})> = {ps}, {sp}");
        }
    }
}

#[test]
fn cascade_satisfies_partition_of_unity_and_support() {
    for w in Wavelet::ALL {
        let c = w.cascade();
        let per_unit = 1024;
        for offset in [0, 1, 137, 512, 1000] {
            let sum: f64 = (0..).map(|k| offset + k * per_unit).take_while(|&i| i < c.phi.len()).map(|i| c.phi[i]).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{w} offset {offset}: Σφ = {sum}");
        }
        let [a, b] = c.psi_support;
        for (i, &v) in c.psi.iter().enumerate() {
            let x = c.x(i);
            if x <= a || x >= b {
                assert!(v.abs() < 1e-12, "{w}: ψ({x}) = {v} outside [{a}, {b}]");
            }
        }
    }
    assert_eq!(Wavelet::Db6.support(), [0.0, 11.0]);
    assert_eq!(Wavelet::Db5.support(), [0.0, 9.0]);
    assert_eq!(Wavelet::Sym8.support(), [0.0, 15.0]);
    assert_eq!(Wavelet::Bior44.support(), [1.0, 8.0]);
}

#[test]
fn db6_matches_pywavelets_wavefun() {
    // pywt.Wavelet('db6').wavefun(level=12) interpolated at x; PyWavelets' cascade from a delta is
    // itself only accurate to about 5e-4 at these points, so this checks orientation and sign.
    let c = Wavelet::Db6.cascade();
    for (x, psi) in [(3.5, -0.2035441), (5.0, -0.2392326), (5.5, -0.6986385), (6.0, 0.9775517), (7.25, -0.0763900)] {
        assert!((c.psi_at(x) - psi).abs() < 1e-3, "ψ({x}) = {} vs {psi}", c.psi_at(x));
    }
}

#[test]
fn centroid_is_the_support_midpoint() {
    for w in Wavelet::ALL {
        let [a, b] = w.support();
        assert!((w.centre() - 0.5 * (a + b)).abs() < 1e-9, "{w}: {}", w.centre());
    }
}

#[test]
fn product_formula_matches_the_fourier_transform_of_the_cascade() {
    for w in Wavelet::ALL {
        let c = w.cascade();
        for xi in [0.05, 0.3, 0.6880, 1.0, 1.7, 3.3, 7.9] {
            let direct = c.integrate(|i| c.psi[i] * (-2.0 * std::f64::consts::PI * xi * c.x(i)).cos());
            let direct_im = c.integrate(|i| c.psi[i] * (-2.0 * std::f64::consts::PI * xi * c.x(i)).sin());
            let exact = w.fourier_transform(xi);
            let err = ((exact.re - direct).powi(2) + (exact.im - direct_im).powi(2)).sqrt();
            assert!(err < 1e-8, "{w} ξ = {xi}: {exact} vs {direct} + {direct_im}i");
        }
        // The centred table is the transform times e^{2πiξc}, so the same magnitude.
        let t = w.spectrum();
        for xi in [0.37, 0.9, 2.5] {
            // Linear interpolation on steps of 1/1024: error about δ²/8 |P''|, a few 1e-6.
            assert!((t.power(xi) - w.fourier_transform(xi).norm_sqr()).abs() < 1e-5, "{w} ξ = {xi}");
        }
    }
}

#[test]
fn spectrum_satisfies_parseval() {
    for w in Wavelet::ALL {
        let c = w.cascade();
        let t = w.spectrum();
        let step = spectrum::TABLE_STEP;
        let n = (spectrum::TABLE_END / step) as usize;
        // ∫|Ψ|² over all ξ = 2 ∫_0^∞ (real ψ)
        let power: f64 = 2.0 * step * ((1..n).map(|k| t.power(k as f64 * step)).sum::<f64>() + 0.5 * t.power(0.0));
        let norm = c.integrate(|i| c.psi[i] * c.psi[i]);
        assert!((power - norm).abs() < 1e-6, "{w}: {power} vs {norm}");
    }
}

#[test]
fn admissibility_constant_is_ln_two_for_orthonormal_wavelets() {
    for w in Wavelet::ALL.into_iter().filter(|w| w.is_orthogonal()) {
        let c = w.admissibility();
        assert!((c - std::f64::consts::LN_2).abs() < 1e-8, "{w}: {c}");
    }
    // bior4.4's synthesis wavelet is not orthonormal (∫ψ² = 1.0896): an independent quadrature
    // (numpy, 4e5 points of the product formula to ξ = 400) gives 0.8206042692.
    let c = Wavelet::Bior44.admissibility();
    assert!((c - 0.8206042692).abs() < 1e-7, "bior4.4: {c}");
}

#[test]
fn centre_frequencies_match_matlab_centfrq() {
    // MATLAB centfrq: db6 0.7273, db5 0.6667, sym6 0.7273, sym8 0.6667 (bins 8/11, 6/9, 8/11, 10/15).
    for (w, matlab) in [(Wavelet::Db6, 0.7273), (Wavelet::Db5, 0.6667), (Wavelet::Sym6, 0.7273), (Wavelet::Sym8, 0.6667)] {
        assert!((w.centre_frequency() - matlab).abs() < 1e-3, "{w}: {}", w.centre_frequency());
    }
    assert!((Wavelet::Db6.centre_frequency() - 8.0 / 11.0).abs() < 1e-15);
    assert!((Wavelet::Bior44.centre_frequency() - 6.0 / 9.0).abs() < 1e-15);
    // MATLAB's value is the FFT bin (spacing 1/(N-1)) nearest the true peak of |Ψ|.
    for w in Wavelet::ALL {
        let bin = 1.0 / (w.filters().len() - 1) as f64;
        assert!((w.centre_frequency() - w.peak_frequency()).abs() <= 0.5 * bin, "{w}: {} vs {}", w.centre_frequency(), w.peak_frequency());
    }
    assert!((Wavelet::Db6.peak_frequency() - 0.688).abs() < 1e-3);
}

#[test]
fn scale_and_wavelength_are_inverse_maps() {
    let (w, dx) = (Wavelet::Db6, 0.25);
    // Eq. 14: a = F_c / (Ω dx) with Ω = 1/λ.
    assert!((w.scale_for_wavelength(2.0, dx) - (8.0 / 11.0) * 2.0 / 0.25).abs() < 1e-12);
    for a in [1.5, 7.0, 120.0] {
        assert!((w.scale_for_wavelength(w.wavelength_for_scale(a, dx), dx) - a).abs() < 1e-12 * a);
    }
    // The Nyquist wavelength 2 dx is the scale 2 F_c.
    assert!((w.scale_for_wavelength(2.0 * dx, dx) - 2.0 * w.centre_frequency()).abs() < 1e-15);
}

#[test]
fn names_round_trip() {
    for w in Wavelet::ALL {
        assert_eq!(w.name().parse::<Wavelet>(), Ok(w));
        assert_eq!(w.to_string(), w.name());
    }
    assert_eq!("DB6".parse::<Wavelet>(), Ok(Wavelet::Db6));
    assert!("db7".parse::<Wavelet>().unwrap_err().contains("bior4.4"));
    assert_eq!(Wavelet::default(), Wavelet::Db6);
    use serde::de::IntoDeserializer;
    let de: serde::de::value::StrDeserializer<serde::de::value::Error> = "bior4.4".into_deserializer();
    assert_eq!(Wavelet::deserialize(de), Ok(Wavelet::Bior44));
}
