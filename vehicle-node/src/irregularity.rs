//! Rail irregularity of both rails, vertical and lateral: sampled from the Chinese ballastless
//! high-speed track spectra (TB/T 3352-2014) or read from a CSV file.
//!
//! TB/T 3352-2014 gives four one-sided spectra, each `S(f) = A / f^n` piecewise, S in
//! mm²/(1/m), f the spatial frequency in 1/m (fitted for wavelengths of 2 to 200 m): the
//! vertical profile z_v, the alignment y_a, the cross level c and the gauge g. The rails are built
//! from them coherently (`kind = "spectrum"`):
//!
//! `z_L = z_v + c/2`, `z_R = z_v - c/2`, `y_L = y_a - g/2`, `y_R = y_a + g/2`,
//!
//! (z downward: c > 0 lowers the left rail; y to the right: g > 0 widens the gauge), so the
//! rails' mean is the profile and alignment and their difference the cross level and gauge. The
//! earlier model, an independent sample of the vertical profile spectrum per rail and no lateral
//! irregularity, stays as `kind = "independent_vertical"`. A sample is a sum of harmonics of
//! amplitude `sqrt(2 S(f_i) df)` with random phases (Shinozuka and Jan 1972), sampled on a grid
//! and interpolated linearly at the wheel.

use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use tttz_node::{section, SolverError};

/// A piecewise power-law one-sided spectrum: breakpoints (1/m), then (A, n) per band.
#[derive(Debug, Clone, Copy)]
pub struct Spectrum {
    pub name: &'static str,
    breaks: &'static [f64],
    bands: &'static [(f64, f64)],
}

impl Spectrum {
    /// One-sided PSD at spatial frequency `f` (1/m), mm²/(1/m).
    pub fn psd(&self, f: f64) -> f64 {
        let band = self.breaks.iter().position(|&b| f < b).unwrap_or(self.breaks.len());
        let (a, n) = self.bands[band];
        a / f.powf(n)
    }

    /// The variance over `[f0, f1]`, mm² (the integral of the PSD, by the midpoint rule).
    pub fn variance(&self, f0: f64, f1: f64) -> f64 {
        let n = 200_000;
        let df = (f1 - f0) / n as f64;
        (0..n).map(|i| self.psd(f0 + (i as f64 + 0.5) * df) * df).sum()
    }
}

/// TB/T 3352-2014, ballastless track: vertical profile.
pub const VERTICAL: Spectrum = Spectrum { name: "vertical profile", breaks: &[0.0187, 0.0474, 0.1533], bands: &[(1.0544e-5, 3.3891), (3.5588e-3, 1.9271), (1.9784e-2, 1.3643), (3.9488e-4, 3.4516)] };
/// TB/T 3352-2014, ballastless track: alignment.
pub const ALIGNMENT: Spectrum = Spectrum { name: "alignment", breaks: &[0.0450, 0.1234], bands: &[(3.9513e-3, 1.8670), (1.1047e-2, 1.5354), (7.5633e-4, 2.8171)] };
/// TB/T 3352-2014, ballastless track: cross level (height difference of the rails, mm).
pub const CROSS_LEVEL: Spectrum = Spectrum { name: "cross level", breaks: &[0.0258, 0.1163], bands: &[(3.6148e-3, 1.7278), (4.3685e-2, 1.0461), (4.5867e-3, 2.0939)] };
/// TB/T 3352-2014, ballastless track: gauge (deviation from the nominal gauge, mm).
pub const GAUGE: Spectrum = Spectrum { name: "gauge", breaks: &[0.1090, 0.2938], bands: &[(5.4978e-2, 0.8282), (5.0701e-3, 1.9037), (1.8778e-4, 4.5948)] };

/// One-sided PSD of the vertical profile, mm²/(1/m).
pub fn tbt3352_vertical(f: f64) -> f64 {
    VERTICAL.psd(f)
}

/// `[vehicle.irregularity]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum IrregularitySection {
    /// Perfectly smooth rails.
    None,
    /// The four TB/T 3352-2014 spectra, built into both rails coherently (module docs).
    Spectrum {
        #[serde(default = "default_seed")]
        seed: u64,
        /// Shortest and longest wavelength, m (the paper, L476: 1 to 100 m).
        #[serde(default = "default_min_wavelength")]
        min_wavelength: f64,
        #[serde(default = "default_max_wavelength")]
        max_wavelength: f64,
        /// Harmonics in each sum.
        #[serde(default = "default_harmonics")]
        harmonics: usize,
        /// Factor on the amplitudes (1 = the standard's mean spectrum).
        #[serde(default = "one")]
        scale: f64,
        /// Include alignment and gauge (false: vertical profile and cross level only).
        #[serde(default = "yes")]
        lateral: bool,
    },
    /// The earlier model: an independent sample of the vertical profile spectrum per rail, no
    /// lateral irregularity (its defaults 2 to 200 m, as before).
    IndependentVertical {
        #[serde(default = "default_seed")]
        seed: u64,
        #[serde(default = "two")]
        min_wavelength: f64,
        #[serde(default = "two_hundred")]
        max_wavelength: f64,
        #[serde(default = "default_harmonics")]
        harmonics: usize,
        #[serde(default = "one")]
        scale: f64,
    },
    /// Columns `x_m`, `left_m`, `right_m` (vertical, positive downward) and optionally
    /// `lateral_left_m`, `lateral_right_m` (positive to the right); a path relative to the
    /// working directory.
    Csv { path: String },
}

fn default_seed() -> u64 {
    1
}
fn default_min_wavelength() -> f64 {
    1.0
}
fn default_max_wavelength() -> f64 {
    100.0
}
fn two() -> f64 {
    2.0
}
fn two_hundred() -> f64 {
    200.0
}
fn default_harmonics() -> usize {
    2000
}
fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}

impl Default for IrregularitySection {
    fn default() -> Self {
        IrregularitySection::Spectrum { seed: 1, min_wavelength: 1.0, max_wavelength: 100.0, harmonics: 2000, scale: 1.0, lateral: true }
    }
}

/// Most grid points of a profile (four rails' profiles of f64: 1.6 GB).
pub const MAX_GRID: usize = 50_000_000;

/// Grid spacing of a sampled spectrum: 20 points per shortest wavelength, at most 5 cm.
fn spectrum_dx(min_wavelength: f64) -> f64 {
    (min_wavelength / 20.0).min(0.05)
}

/// Linear interpolation in an increasing `xs`, clamped beyond its ends.
fn interpolate(xs: &[f64], v: &[f64], x: f64) -> f64 {
    let i = xs.partition_point(|&a| a <= x).clamp(1, xs.len() - 1);
    let w = ((x - xs[i - 1]) / (xs[i] - xs[i - 1])).clamp(0.0, 1.0);
    v[i - 1] * (1.0 - w) + v[i] * w
}

/// A sample of `spectrum` over `n` grid points from `x0` in steps of `dx`, m.
fn sample(spectrum: &Spectrum, seed: u64, (min_wavelength, max_wavelength): (f64, f64), harmonics: usize, scale: f64, (x0, dx, n): (f64, f64, usize)) -> Vec<f64> {
    let (f0, f1) = (1.0 / max_wavelength, 1.0 / min_wavelength);
    let df = (f1 - f0) / harmonics as f64;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut z = vec![0.0; n];
    for i in 0..harmonics {
        let f = f0 + (i as f64 + 0.5) * df;
        let amplitude = scale * (2.0 * spectrum.psd(f) * df).sqrt() * 1e-3;
        let phase: f64 = rng.random::<f64>() * std::f64::consts::TAU;
        for (k, v) in z.iter_mut().enumerate() {
            *v += amplitude * (std::f64::consts::TAU * f * (x0 + k as f64 * dx) + phase).cos();
        }
    }
    z
}

impl IrregularitySection {
    /// The values a sample needs; `field` is the section's path.
    pub fn validate(&self, field: &str) -> Result<(), SolverError> {
        let (min_wavelength, max_wavelength, harmonics, scale) = match self {
            IrregularitySection::Spectrum { min_wavelength, max_wavelength, harmonics, scale, .. } | IrregularitySection::IndependentVertical { min_wavelength, max_wavelength, harmonics, scale, .. } => {
                (*min_wavelength, *max_wavelength, *harmonics, *scale)
            }
            _ => return Ok(()),
        };
        section::positive(format!("{field}.min_wavelength"), min_wavelength)?;
        section::positive(format!("{field}.max_wavelength"), max_wavelength)?;
        if max_wavelength <= min_wavelength {
            return Err(SolverError::config(format!("{field}.max_wavelength"), format!("{max_wavelength} m must be longer than min_wavelength ({min_wavelength} m)")));
        }
        section::count(format!("{field}.harmonics"), harmonics, 1_000_000)?;
        section::non_negative(format!("{field}.scale"), scale)
    }

    /// Grid points, memory (bytes) and time (s, at about 5 ns per harmonic and point) of the
    /// sample over `[x_min, x_max]`.
    pub fn cost(&self, x_min: f64, x_max: f64) -> (f64, u64, f64) {
        let (min_wavelength, harmonics, sums) = match self {
            IrregularitySection::Spectrum { min_wavelength, harmonics, lateral, .. } => (*min_wavelength, *harmonics, if *lateral { 4.0 } else { 2.0 }),
            IrregularitySection::IndependentVertical { min_wavelength, harmonics, .. } => (*min_wavelength, *harmonics, 2.0),
            _ => return (0.0, 0, 0.0),
        };
        let n = ((x_max - x_min) / spectrum_dx(min_wavelength)).ceil().max(0.0) + 2.0;
        (n, (8.0 * (2.0 + sums) * n) as u64, sums * 5e-9 * n * harmonics as f64)
    }
}

/// Both rails' profiles on a regular grid: vertical (positive downward) and lateral (positive
/// to the right), m.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Irregularity {
    x0: f64,
    dx: f64,
    /// Left and right rail, vertical.
    rails: [Vec<f64>; 2],
    /// Left and right rail, lateral (empty: none).
    lateral: [Vec<f64>; 2],
}

fn at(z: &[f64], x0: f64, dx: f64, x: f64) -> f64 {
    match z.len() {
        0 => 0.0,
        1 => z[0],
        n => {
            let s = ((x - x0) / dx).clamp(0.0, (n - 1) as f64);
            let i = (s.floor() as usize).min(n - 2);
            let w = s - i as f64;
            z[i] * (1.0 - w) + z[i + 1] * w
        }
    }
}

impl Irregularity {
    pub fn smooth() -> Self {
        Irregularity { x0: 0.0, dx: 1.0, rails: [vec![0.0], vec![0.0]], lateral: [vec![], vec![]] }
    }

    /// Build the profile over `[x_min, x_max]`.
    pub fn new(section: &IrregularitySection, x_min: f64, x_max: f64) -> Result<Self, SolverError> {
        section.validate("vehicle.irregularity")?;
        let grid = |min_wavelength: f64| {
            let dx = spectrum_dx(min_wavelength);
            (x_min, dx, ((x_max - x_min) / dx).ceil() as usize + 2)
        };
        match section {
            IrregularitySection::None => Ok(Self::smooth()),
            &IrregularitySection::Spectrum { seed, min_wavelength, max_wavelength, harmonics, scale, lateral } => {
                let g = grid(min_wavelength);
                let band = (min_wavelength, max_wavelength);
                // One random stream per spectrum, apart from the independent model's.
                let stream = |k: u64| seed.wrapping_mul(8).wrapping_add(4 + k);
                let z_v = sample(&VERTICAL, stream(0), band, harmonics, scale, g);
                let c = sample(&CROSS_LEVEL, stream(1), band, harmonics, scale, g);
                let rails = rails_from_mean_and_difference(&z_v, &c, 1.0);
                let lateral = if lateral {
                    let y_a = sample(&ALIGNMENT, stream(2), band, harmonics, scale, g);
                    let gauge = sample(&GAUGE, stream(3), band, harmonics, scale, g);
                    rails_from_mean_and_difference(&y_a, &gauge, -1.0)
                } else {
                    [vec![], vec![]]
                };
                Ok(Irregularity { x0: g.0, dx: g.1, rails, lateral })
            }
            &IrregularitySection::IndependentVertical { seed, min_wavelength, max_wavelength, harmonics, scale } => {
                let g = grid(min_wavelength);
                let rails = [0, 1].map(|r| sample(&VERTICAL, seed.wrapping_mul(2).wrapping_add(r), (min_wavelength, max_wavelength), harmonics, scale, g));
                Ok(Irregularity { x0: g.0, dx: g.1, rails, lateral: [vec![], vec![]] })
            }
            IrregularitySection::Csv { path } => Self::from_csv(path, "vehicle.irregularity.path"),
        }
    }

    /// Read either the rails, columns `x_m`, `left_m`, `right_m` and, if there,
    /// `lateral_left_m`, `lateral_right_m`; or the four irregularities of TB/T 3352, columns
    /// `x_m`, `profile_m`, `alignment_m`, `cross_level_m`, `gauge_m`, built into the rails as
    /// the sampled spectra are (module docs). Columns by their header names, in any order, other
    /// columns ignored; x strictly increasing, every value finite. Unevenly spaced x is
    /// interpolated linearly onto the smallest spacing. Errors name `field` and the file.
    pub fn from_csv(path: &str, field: &str) -> Result<Self, SolverError> {
        let bad = |why: String| SolverError::config(field, format!("{path}: {why}"));
        let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
        let headers = reader.headers().map_err(|e| bad(e.to_string()))?.clone();
        let find = |name: &str| headers.iter().position(|h| h.trim() == name);
        let found = || headers.iter().collect::<Vec<_>>().join(", ");
        const COMPONENTS: [&str; 4] = ["profile_m", "alignment_m", "cross_level_m", "gauge_m"];
        let components = find("left_m").is_none() && COMPONENTS.iter().any(|c| find(c).is_some());
        let column = |name: &str| {
            let needs = if components { "x_m, profile_m, alignment_m, cross_level_m, gauge_m" } else { "x_m, left_m, right_m" };
            find(name).ok_or_else(|| bad(format!("has no column `{name}` (it needs {needs}; found {})", found())))
        };
        let mut columns = vec![column("x_m")?];
        let lateral = if components {
            for c in COMPONENTS {
                columns.push(column(c)?);
            }
            true
        } else {
            columns.extend([column("left_m")?, column("right_m")?]);
            match (find("lateral_left_m"), find("lateral_right_m")) {
                (Some(l), Some(r)) => {
                    columns.extend([l, r]);
                    true
                }
                (None, None) => false,
                _ => return Err(bad("gives one of lateral_left_m and lateral_right_m without the other".into())),
            }
        };
        let mut values: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
        for (line, row) in reader.records().enumerate() {
            let row = row.map_err(|e| bad(e.to_string()))?;
            for (c, v) in columns.iter().zip(values.iter_mut()) {
                let x = row.get(*c).and_then(|v| v.trim().parse::<f64>().ok()).filter(|x| x.is_finite());
                v.push(x.ok_or_else(|| bad(format!("row {}, column `{}`: not a finite number", line + 2, &headers[*c])))?);
            }
        }
        let xs = &values[0];
        if xs.len() < 2 {
            return Err(bad("needs at least two rows".into()));
        }
        if let Some(i) = xs.windows(2).position(|w| !(w[1] > w[0])) {
            return Err(bad(format!("x_m must increase from row to row (rows {} and {}: {} and {})", i + 2, i + 3, xs[i], xs[i + 1])));
        }
        let dx = xs.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        let even = xs.windows(2).all(|w| ((w[1] - w[0]) - dx).abs() <= 1e-6 * dx);
        let n = ((xs[xs.len() - 1] - xs[0]) / dx).round() as usize + 1;
        if !even && n > MAX_GRID {
            return Err(bad(format!("x_m is spaced unevenly down to {dx} m: {n} points on an even grid, more than {MAX_GRID}")));
        }
        let grid = |v: &[f64]| if even { v.to_vec() } else { (0..n).map(|k| interpolate(xs, v, xs[0] + k as f64 * dx)).collect() };
        let (rails, lateral) = if components {
            let [z_v, y_a, c, g] = [1, 2, 3, 4].map(|k| grid(&values[k]));
            (rails_from_mean_and_difference(&z_v, &c, 1.0), rails_from_mean_and_difference(&y_a, &g, -1.0))
        } else {
            ([grid(&values[1]), grid(&values[2])], if lateral { [grid(&values[3]), grid(&values[4])] } else { [vec![], vec![]] })
        };
        Ok(Irregularity { x0: xs[0], dx, rails, lateral })
    }

    /// The vertical irregularity of `rail` (0 left, 1 right) at `x`, m; constant beyond the grid.
    pub fn at(&self, rail: usize, x: f64) -> f64 {
        at(&self.rails[rail], self.x0, self.dx, x)
    }

    /// The lateral irregularity of `rail` at `x`, m (0 without one).
    pub fn lateral_at(&self, rail: usize, x: f64) -> f64 {
        at(&self.lateral[rail], self.x0, self.dx, x)
    }

    /// The sum of two profiles on the finer of their grids over `[x_min, x_max]`.
    pub fn plus(&self, other: &Irregularity, x_min: f64, x_max: f64) -> Irregularity {
        let dx = self.dx.min(other.dx);
        let n = ((x_max - x_min) / dx).ceil() as usize + 1;
        let xs = |k: usize| x_min + k as f64 * dx;
        let rails = [0, 1].map(|r| (0..n).map(|k| self.at(r, xs(k)) + other.at(r, xs(k))).collect());
        let has_lateral = !self.lateral[0].is_empty() || !other.lateral[0].is_empty();
        let lateral = if has_lateral { [0, 1].map(|r| (0..n).map(|k| self.lateral_at(r, xs(k)) + other.lateral_at(r, xs(k))).collect()) } else { [vec![], vec![]] };
        Irregularity { x0: x_min, dx, rails, lateral }
    }

    /// Grid points per rail.
    pub fn len(&self) -> usize {
        self.rails[0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.rails[0].is_empty()
    }

    /// Both rails' vertical samples on the grid, m.
    pub fn rails(&self) -> &[Vec<f64>; 2] {
        &self.rails
    }

    /// Both rails' lateral samples on the grid, m (empty without).
    pub fn lateral(&self) -> &[Vec<f64>; 2] {
        &self.lateral
    }

    pub fn dx(&self) -> f64 {
        self.dx
    }
}

/// Left and right rail from their mean and difference: `mean + sign d/2` and `mean - sign d/2`
/// (vertical: profile and cross level, sign +1, c > 0 lowers the left rail; lateral:
/// alignment and gauge, sign -1, g > 0 moves the rails apart).
fn rails_from_mean_and_difference(mean: &[f64], difference: &[f64], sign: f64) -> [Vec<f64>; 2] {
    [mean.iter().zip(difference).map(|(m, d)| m + sign * d / 2.0).collect(), mean.iter().zip(difference).map(|(m, d)| m - sign * d / 2.0).collect()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variance(z: &[f64]) -> f64 {
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / z.len() as f64
    }

    /// Issue 16: each of the four spectra, sampled over a long record, has the band RMS of its
    /// TB/T 3352 spectrum within 15%, in bands of a few wavelengths each; and the rails'
    /// mean and difference give back the profile, alignment, cross level and gauge.
    #[test]
    fn the_four_spectra_are_sampled_with_their_band_rms_and_built_into_the_rails() {
        let (x1, min, max) = (2000.0, 1.0, 100.0);
        let section = IrregularitySection::Spectrum { seed: 3, min_wavelength: min, max_wavelength: max, harmonics: 2000, scale: 1.0, lateral: true };
        let irr = Irregularity::new(&section, 0.0, x1).unwrap();
        let [zl, zr] = irr.rails();
        let [yl, yr] = irr.lateral();
        let mean = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| 0.5 * (a + b)).collect::<Vec<f64>>();
        let diff = |a: &[f64], b: &[f64], s: f64| a.iter().zip(b).map(|(a, b)| s * (a - b)).collect::<Vec<f64>>();
        let components = [(VERTICAL, mean(zl, zr)), (CROSS_LEVEL, diff(zl, zr, 1.0)), (ALIGNMENT, mean(yl, yr)), (GAUGE, diff(yr, yl, 1.0))];
        // Each component is recovered exactly from the rails: the samples themselves.
        let g = (0.0, irr.dx(), irr.len());
        let stream = |k: u64| 3u64.wrapping_mul(8).wrapping_add(4 + k);
        for (k, spectrum) in [VERTICAL, CROSS_LEVEL, ALIGNMENT, GAUGE].iter().enumerate() {
            let direct = sample(spectrum, stream(k as u64), (min, max), 2000, 1.0, g);
            let built = &components[k].1;
            let err = direct.iter().zip(built).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(err < 1e-15, "{}: built from the rails differs by {err:e}", spectrum.name);
        }
        // The band RMS of each record from its periodogram (FFT), against the spectrum's
        // integral over the band, in four wavelength bands from 1 to 100 m.
        let bands = [(1.0, 3.0), (3.0, 10.0), (10.0, 30.0), (30.0, 100.0)];
        for (spectrum, z) in &components {
            let power = band_power(z, irr.dx(), &bands);
            for (&(l0, l1), p) in bands.iter().zip(&power) {
                let target = spectrum.variance(1.0 / l1, 1.0 / l0) * 1e-6;
                let ratio = (p / target).sqrt();
                println!("{} {l0}-{l1} m: rms {:.4} mm, TB/T 3352 {:.4} mm ({ratio:.3})", spectrum.name, 1e3 * p.sqrt(), 1e3 * target.sqrt());
                assert!((ratio - 1.0).abs() < 0.15, "{} {l0}-{l1} m: rms ratio {ratio}", spectrum.name);
            }
        }
    }

    /// The variance of `z` (sampled every `dx`) within each wavelength band, from its
    /// periodogram: `2 |Z_k|² / N²` for each frequency k / (N dx) in the band.
    fn band_power(z: &[f64], dx: f64, bands: &[(f64, f64)]) -> Vec<f64> {
        use rustfft::num_complex::Complex;
        let n = z.len();
        let mean = z.iter().sum::<f64>() / n as f64;
        let mut buffer: Vec<Complex<f64>> = z.iter().map(|v| Complex::new(v - mean, 0.0)).collect();
        rustfft::FftPlanner::new().plan_fft_forward(n).process(&mut buffer);
        bands
            .iter()
            .map(|&(l0, l1)| {
                (1..n / 2).filter(|&k| (1.0 / l1..1.0 / l0).contains(&(k as f64 / (n as f64 * dx)))).map(|k| 2.0 * buffer[k].norm_sqr() / (n as f64).powi(2)).sum()
            })
            .collect()
    }

    #[test]
    fn independent_vertical_samples_keep_the_earlier_model() {
        // The earlier model: independent rails, the vertical spectrum's variance, no lateral.
        let section = IrregularitySection::IndependentVertical { seed: 7, min_wavelength: 2.0, max_wavelength: 20.0, harmonics: 1000, scale: 1.0 };
        let irr = Irregularity::new(&section, 0.0, 1000.0).unwrap();
        let ratio = variance(&irr.rails()[0]) / (VERTICAL.variance(1.0 / 20.0, 0.5) * 1e-6);
        assert!((0.85..1.15).contains(&ratio), "variance ratio {ratio}");
        assert_ne!(irr.rails()[0][100], irr.rails()[1][100]);
        assert!(irr.lateral()[0].is_empty() && irr.lateral_at(0, 10.0) == 0.0);
    }

    #[test]
    fn csv_profile_is_read_and_interpolated() {
        let dir = std::env::temp_dir().join(format!("irr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("irr.csv");
        std::fs::write(&path, "x_m,left_m,right_m\n0.0,0.0,1e-3\n1.0,2e-3,1e-3\n2.0,0.0,1e-3\n").unwrap();
        let irr = Irregularity::new(&IrregularitySection::Csv { path: path.display().to_string() }, 0.0, 2.0).unwrap();
        assert!((irr.at(0, 0.5) - 1e-3).abs() < 1e-15);
        assert!((irr.at(1, 1.7) - 1e-3).abs() < 1e-15);
        // Columns by name, in any order, others ignored; uneven x interpolated onto the finest
        // spacing (a linear profile stays exact); lateral columns optional.
        std::fs::write(&path, "note,right_m,x_m,left_m,lateral_left_m,lateral_right_m\na,0.0,0.0,0.0,0,0\nb,1e-3,0.5,1e-3,1e-3,0\nc,3e-3,1.5,3e-3,3e-3,0\n").unwrap();
        let irr = Irregularity::new(&IrregularitySection::Csv { path: path.display().to_string() }, 0.0, 1.5).unwrap();
        assert_eq!(irr.len(), 4);
        for x in [0.25, 1.0, 1.25] {
            assert!((irr.at(0, x) - 2e-3 * x).abs() < 1e-15 && (irr.at(1, x) - 2e-3 * x).abs() < 1e-15, "x = {x}");
            assert!((irr.lateral_at(0, x) - 2e-3 * x).abs() < 1e-15 && irr.lateral_at(1, x) == 0.0, "x = {x}");
        }
        // The four TB/T 3352 irregularities instead of the rails: the rails' mean and difference
        // give them back.
        std::fs::write(&path, "x_m,gauge_m,profile_m,alignment_m,cross_level_m\n0.0,4e-3,1e-3,2e-3,3e-3\n1.0,0,0,0,0\n").unwrap();
        let irr = Irregularity::new(&IrregularitySection::Csv { path: path.display().to_string() }, 0.0, 1.0).unwrap();
        let (zl, zr, yl, yr) = (irr.at(0, 0.0), irr.at(1, 0.0), irr.lateral_at(0, 0.0), irr.lateral_at(1, 0.0));
        for (got, want) in [(0.5 * (zl + zr), 1e-3), (0.5 * (yl + yr), 2e-3), (zl - zr, 3e-3), (yr - yl, 4e-3)] {
            assert!((got - want).abs() < 1e-15, "{got} against {want}");
        }
        for (text, words) in [
            ("x_m,profile_m,alignment_m,gauge_m\n0.0,0.0,0.0,0.0\n1.0,0.0,0.0,0.0\n", "no column `cross_level_m`"),
            ("x_m,left_m,right_m\n0.0,0.0,abc\n", "not a finite number"),
            ("x_m,left_m,right_m\n0.0,0.0,0.0\n1.0,NaN,0.0\n", "not a finite number"),
            ("x_m,left_m,right_m\n0.0,0.0,0.0\n2.0,0.0,0.0\n1.0,0.0,0.0\n", "must increase"),
            ("x,left,right\n0.0,0.0,0.0\n1.0,0.0,0.0\n", "no column `x_m`"),
            ("x_m,left_m,right_m\n0.0,0.0,0.0\n", "at least two rows"),
            ("x_m,left_m,right_m,lateral_left_m\n0.0,0.0,0.0,0.0\n1.0,0.0,0.0,0.0\n", "without the other"),
        ] {
            std::fs::write(&path, text).unwrap();
            let e = Irregularity::new(&IrregularitySection::Csv { path: path.display().to_string() }, 0.0, 2.0).unwrap_err();
            assert!(e.to_string().contains("vehicle.irregularity.path") && e.to_string().contains(words), "{words}: {e}");
        }
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn profiles_add_on_the_finer_grid() {
        let a = Irregularity { x0: 0.0, dx: 0.5, rails: [vec![0.0, 1.0, 2.0, 3.0, 4.0], vec![1.0; 5]], lateral: [vec![], vec![]] };
        let b = Irregularity { x0: 0.0, dx: 1.0, rails: [vec![0.0, 10.0, 20.0], vec![0.0, 0.0, 5.0]], lateral: [vec![1.0; 3], vec![2.0; 3]] };
        let s = a.plus(&b, 0.0, 2.0);
        assert!((s.at(0, 1.25) - (2.5 + 12.5)).abs() < 1e-12);
        assert!((s.at(1, 2.0) - 6.0).abs() < 1e-12);
        assert!((s.lateral_at(1, 1.3) - 2.0).abs() < 1e-12);
    }
}
