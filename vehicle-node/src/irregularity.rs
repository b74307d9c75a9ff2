//! Vertical rail irregularity, per rail: generated from the Chinese ballastless high-speed track
//! spectrum (TB/T 3352-2014) or read from a CSV file.
//!
//! The spectrum is one-sided, `S(f) = A / f^n` piecewise, S in mm²/(1/m), f the spatial
//! frequency in 1/m, valid for wavelengths of 2 to 200 m. A sample is a sum of harmonics of
//! amplitude `sqrt(2 S(f_i) df)` with random phases (Shinozuka and Jan 1972), sampled on a
//! grid and interpolated linearly at the wheel.

use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use tttz_node::SolverError;

/// Vertical profile of TB/T 3352-2014: breakpoints (1/m), then (A, n) per band.
const BREAKS: [f64; 3] = [0.0187, 0.0474, 0.1533];
const BANDS: [(f64, f64); 4] = [(1.0544e-5, 3.3891), (3.5588e-3, 1.9271), (1.9784e-2, 1.3643), (3.9488e-4, 3.4516)];

/// One-sided PSD of the vertical profile, mm²/(1/m).
pub fn tbt3352_vertical(f: f64) -> f64 {
    let band = BREAKS.iter().position(|&b| f < b).unwrap_or(BREAKS.len());
    let (a, n) = BANDS[band];
    a / f.powf(n)
}

/// `[vehicle.irregularity]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum IrregularitySection {
    /// A perfectly smooth rail.
    None,
    /// A sample of the TB/T 3352-2014 vertical spectrum.
    Spectrum {
        #[serde(default = "default_seed")]
        seed: u64,
        /// Shortest and longest wavelength, m (the spectrum's range is 2 to 200 m).
        #[serde(default = "default_min_wavelength")]
        min_wavelength: f64,
        #[serde(default = "default_max_wavelength")]
        max_wavelength: f64,
        /// Harmonics in the sum.
        #[serde(default = "default_harmonics")]
        harmonics: usize,
        /// Factor on the amplitudes (1 = the standard's mean spectrum).
        #[serde(default = "one")]
        scale: f64,
    },
    /// Columns `x_m`, `left_m`, `right_m` (positive downward); a path relative to the working
    /// directory.
    Csv { path: String },
}

fn default_seed() -> u64 {
    1
}
fn default_min_wavelength() -> f64 {
    2.0
}
fn default_max_wavelength() -> f64 {
    200.0
}
fn default_harmonics() -> usize {
    2000
}
fn one() -> f64 {
    1.0
}

impl Default for IrregularitySection {
    fn default() -> Self {
        IrregularitySection::Spectrum {
            seed: 1,
            min_wavelength: 2.0,
            max_wavelength: 200.0,
            harmonics: 2000,
            scale: 1.0,
        }
    }
}

/// Both rails' profiles on a regular grid.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Irregularity {
    x0: f64,
    dx: f64,
    /// Left and right rail, m, positive downward (a dip).
    rails: [Vec<f64>; 2],
}

impl Irregularity {
    pub fn smooth() -> Self {
        Irregularity { x0: 0.0, dx: 1.0, rails: [vec![0.0], vec![0.0]] }
    }

    /// Build the profile over `[x_min, x_max]`.
    pub fn new(section: &IrregularitySection, x_min: f64, x_max: f64) -> Result<Self, SolverError> {
        match section {
            IrregularitySection::None => Ok(Self::smooth()),
            IrregularitySection::Spectrum { seed, min_wavelength, max_wavelength, harmonics, scale } => {
                if !(*min_wavelength > 0.0 && max_wavelength > min_wavelength) || *harmonics == 0 {
                    return Err(SolverError::config("vehicle.irregularity", "needs 0 < min_wavelength < max_wavelength and harmonics > 0"));
                }
                let (f0, f1) = (1.0 / max_wavelength, 1.0 / min_wavelength);
                let df = (f1 - f0) / *harmonics as f64;
                let dx = (min_wavelength / 20.0).min(0.05);
                let n = ((x_max - x_min) / dx).ceil() as usize + 2;
                let mut rails = [vec![0.0; n], vec![0.0; n]];
                for (r, rail) in rails.iter_mut().enumerate() {
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_mul(2).wrapping_add(r as u64));
                    for i in 0..*harmonics {
                        let f = f0 + (i as f64 + 0.5) * df;
                        let amplitude = scale * (2.0 * tbt3352_vertical(f) * df).sqrt() * 1e-3;
                        let phase: f64 = rng.random::<f64>() * std::f64::consts::TAU;
                        for (k, z) in rail.iter_mut().enumerate() {
                            *z += amplitude * (std::f64::consts::TAU * f * (x_min + k as f64 * dx) + phase).cos();
                        }
                    }
                }
                Ok(Irregularity { x0: x_min, dx, rails })
            }
            IrregularitySection::Csv { path } => Self::from_csv(path, "vehicle.irregularity.path"),
        }
    }

    /// Read columns `x_m`, `left_m`, `right_m` (evenly spaced x); errors name `field`.
    pub fn from_csv(path: &str, field: &str) -> Result<Self, SolverError> {
        let mut reader = csv::Reader::from_path(path).map_err(|e| SolverError::config(field, format!("{path}: {e}")))?;
        let (mut xs, mut left, mut right) = (Vec::new(), Vec::new(), Vec::new());
        for (line, row) in reader.records().enumerate() {
            let row = row.map_err(|e| SolverError::config(field, format!("{path}: {e}")))?;
            let get = |i: usize| -> Result<f64, SolverError> {
                row.get(i)
                    .and_then(|v| v.trim().parse().ok())
                    .ok_or_else(|| SolverError::config(field, format!("{path}, row {}: column {} is not a number", line + 2, i + 1)))
            };
            xs.push(get(0)?);
            left.push(get(1)?);
            right.push(get(2)?);
        }
        if xs.len() < 2 {
            return Err(SolverError::config(field, format!("{path}: needs at least two rows")));
        }
        let dx = xs[1] - xs[0];
        if !(dx > 0.0) || xs.windows(2).any(|w| ((w[1] - w[0]) - dx).abs() > 1e-6 * dx.abs().max(1e-9)) {
            return Err(SolverError::config(field, format!("{path}: x_m must be evenly spaced and increasing")));
        }
        Ok(Irregularity { x0: xs[0], dx, rails: [left, right] })
    }

    /// The irregularity of `rail` (0 left, 1 right) at `x`, m; constant beyond the grid.
    pub fn at(&self, rail: usize, x: f64) -> f64 {
        let z = &self.rails[rail];
        let s = ((x - self.x0) / self.dx).clamp(0.0, (z.len() - 1) as f64);
        let i = (s.floor() as usize).min(z.len().saturating_sub(2));
        if z.len() == 1 {
            return z[0];
        }
        let w = s - i as f64;
        z[i] * (1.0 - w) + z[i + 1] * w
    }

    /// The sum of two profiles on the finer of their grids over `[x_min, x_max]`.
    pub fn plus(&self, other: &Irregularity, x_min: f64, x_max: f64) -> Irregularity {
        let dx = self.dx.min(other.dx);
        let n = ((x_max - x_min) / dx).ceil() as usize + 1;
        let rails = [0, 1].map(|r| (0..n).map(|k| {
            let x = x_min + k as f64 * dx;
            self.at(r, x) + other.at(r, x)
        }).collect());
        Irregularity { x0: x_min, dx, rails }
    }

    /// Both rails' samples on the grid, m.
    pub fn rails(&self) -> &[Vec<f64>; 2] {
        &self.rails
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_variance_matches_the_spectrum() {
        // Variance of the sample = integral of the one-sided PSD over the band. Waves up to
        // 20 m, so 1 km holds 50 or more of each and the sampling scatter stays near 10%.
        let section = IrregularitySection::Spectrum { seed: 7, min_wavelength: 2.0, max_wavelength: 20.0, harmonics: 1000, scale: 1.0 };
        let irr = Irregularity::new(&section, 0.0, 1000.0).unwrap();
        let z = &irr.rails()[0];
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / z.len() as f64;
        let (f0, f1, n) = (1.0 / 20.0, 0.5, 200_000);
        let df = (f1 - f0) / n as f64;
        let target: f64 = (0..n).map(|i| tbt3352_vertical(f0 + (i as f64 + 0.5) * df) * df).sum::<f64>() * 1e-6;
        let ratio = var / target;
        assert!((0.85..1.15).contains(&ratio), "variance {var:e} vs spectrum {target:e}");
        // The two rails are independent samples.
        assert_ne!(irr.rails()[0][100], irr.rails()[1][100]);
        // The 2-20 m band of a ballastless-track profile: a standard deviation below a millimetre.
        assert!(var.sqrt() > 1e-5 && var.sqrt() < 1e-3, "std {}", var.sqrt());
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
        std::fs::write(&path, "x_m,left_m,right_m\n0.0,0.0,abc\n").unwrap();
        let e = Irregularity::new(&IrregularitySection::Csv { path: path.display().to_string() }, 0.0, 2.0).unwrap_err();
        assert!(e.to_string().contains("vehicle.irregularity.path"), "{e}");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn profiles_add_on_the_finer_grid() {
        let a = Irregularity { x0: 0.0, dx: 0.5, rails: [vec![0.0, 1.0, 2.0, 3.0, 4.0], vec![1.0; 5]] };
        let b = Irregularity { x0: 0.0, dx: 1.0, rails: [vec![0.0, 10.0, 20.0], vec![0.0, 0.0, 5.0]] };
        let s = a.plus(&b, 0.0, 2.0);
        assert!((s.at(0, 1.25) - (2.5 + 12.5)).abs() < 1e-12);
        assert!((s.at(1, 2.0) - 6.0).abs() < 1e-12);
    }
}
