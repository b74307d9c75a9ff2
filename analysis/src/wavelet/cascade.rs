//! The scaling function `φ` and the wavelet `ψ` by the cascade algorithm: their values on a
//! dyadic grid from the two-scale relations of the reconstruction (synthesis) filters `g =
//! rec_lo`, `h = rec_hi` of `N` taps,
//!
//! `φ(x) = √2 Σ_k g_k φ(2x - k)`,  `ψ(x) = √2 Σ_k h_k φ(2x - k)`,
//!
//! with `φ` supported in `[0, N-1]` and normalised by `∫φ = 1`. This is the convention of
//! MATLAB's `wavefun` and PyWavelets' `Wavelet.wavefun` (for `bior4.4` their "reconstruction"
//! pair `phi_r`, `psi_r`; PyWavelets' `psi_r` has the opposite sign, which changes nothing in a
//! wavelet transform's energy or reconstruction, as `ψ` enters both twice).
//!
//! Rather than iterating from a delta (which converges only as the grid refines), the values
//! at the integers are the eigenvector of the two-scale relation for eigenvalue 1,
//! `φ(n) = √2 Σ_k g_k φ(2n - k)`, normalised by `Σ_n φ(n) = 1` (partition of unity); each
//! level then halves the grid step exactly, `φ(m / 2^(j+1)) = √2 Σ_k g_k φ(m/2^j - k)`, so the
//! samples are the exact function values at the dyadic points up to round-off.

/// `φ` and `ψ` sampled at `x = i · step`, `i = 0..=(N-1) / step`, over MATLAB's domain
/// `[0, N-1]` of an `N`-tap filter (zero where the functions vanish).
#[derive(Debug, Clone, PartialEq)]
pub struct Cascade {
    /// Grid step `2^-levels`, in units of the wavelet's argument.
    pub step: f64,
    /// `φ(i · step)`.
    pub phi: Vec<f64>,
    /// `ψ(i · step)`.
    pub psi: Vec<f64>,
    /// Support `[a, b]` of `φ`: the first and last non-zero tap of `rec_lo`.
    pub phi_support: [f64; 2],
    /// Support of `ψ`: `[(a + c) / 2, (b + d) / 2]` with `[c, d]` the non-zero taps of `rec_hi`.
    pub psi_support: [f64; 2],
}

/// Default number of dyadic levels: a grid step of 2^-10.
pub const DEFAULT_LEVELS: u32 = 10;

impl Cascade {
    /// `φ` and `ψ` of the synthesis filters `rec_lo`, `rec_hi` (same length `N >= 2`) on the
    /// grid of step `2^-levels`. `levels` is capped at 20.
    pub fn new(rec_lo: &[f64], rec_hi: &[f64], levels: u32) -> Cascade {
        let levels = levels.min(20);
        let n = rec_lo.len();
        assert!(n >= 2 && rec_hi.len() == n, "filters of at least 2 taps and equal length");
        let s2 = std::f64::consts::SQRT_2;

        let mut phi = integer_values(rec_lo);
        for j in 0..levels {
            let half = 1usize << j; // grid points per unit at level j
            let len = (n - 1) * 2 * half + 1;
            let mut next = vec![0.0; len];
            for (m, value) in next.iter_mut().enumerate() {
                // φ(m / 2^(j+1)) = √2 Σ_k g_k φ_j[m - k 2^j]
                let mut sum = 0.0;
                for (k, &g) in rec_lo.iter().enumerate() {
                    if let Some(i) = m.checked_sub(k * half)
                        && i < phi.len()
                    {
                        sum += g * phi[i];
                    }
                }
                *value = s2 * sum;
            }
            phi = next;
        }

        let per_unit = 1usize << levels;
        let psi: Vec<f64> = (0..phi.len())
            .map(|m| {
                // ψ(m / 2^J) = √2 Σ_k h_k φ_J[2m - k 2^J]
                let mut sum = 0.0;
                for (k, &h) in rec_hi.iter().enumerate() {
                    if let Some(i) = (2 * m).checked_sub(k * per_unit)
                        && i < phi.len()
                    {
                        sum += h * phi[i];
                    }
                }
                s2 * sum
            })
            .collect();

        let (a, b) = nonzero_range(rec_lo);
        let (c, d) = nonzero_range(rec_hi);
        Cascade {
            step: 1.0 / per_unit as f64,
            phi,
            psi,
            phi_support: [a as f64, b as f64],
            psi_support: [(a + c) as f64 / 2.0, (b + d) as f64 / 2.0],
        }
    }

    /// Abscissa of sample `i`.
    pub fn x(&self, i: usize) -> f64 {
        i as f64 * self.step
    }

    /// Length of MATLAB's domain `[0, N-1]`.
    pub fn domain_length(&self) -> f64 {
        (self.psi.len() - 1) as f64 * self.step
    }

    /// `ψ(x)` by linear interpolation between the grid values; zero outside `[0, N-1]`.
    pub fn psi_at(&self, x: f64) -> f64 {
        interpolate(&self.psi, self.step, x)
    }

    /// `φ(x)` by linear interpolation between the grid values; zero outside `[0, N-1]`.
    pub fn phi_at(&self, x: f64) -> f64 {
        interpolate(&self.phi, self.step, x)
    }

    /// `∫ f(x) dx` of grid samples by the trapezoidal rule.
    pub fn integrate(&self, f: impl Fn(usize) -> f64) -> f64 {
        let n = self.psi.len();
        let inner: f64 = (1..n - 1).map(&f).sum();
        self.step * (inner + 0.5 * (f(0) + f(n - 1)))
    }

    /// Energy centroid `∫ x ψ² dx / ∫ ψ² dx`: where along its argument the wavelet is. For
    /// every family here it is the midpoint of the support (to 1e-9; tested).
    pub fn centroid(&self) -> f64 {
        self.integrate(|i| self.x(i) * self.psi[i] * self.psi[i]) / self.integrate(|i| self.psi[i] * self.psi[i])
    }
}

/// First and last index of a non-zero entry.
fn nonzero_range(f: &[f64]) -> (usize, usize) {
    let first = f.iter().position(|&c| c != 0.0).unwrap_or(0);
    let last = f.iter().rposition(|&c| c != 0.0).unwrap_or(f.len() - 1);
    (first, last)
}

fn interpolate(values: &[f64], step: f64, x: f64) -> f64 {
    let t = x / step;
    if !(t >= 0.0) || t > (values.len() - 1) as f64 {
        return 0.0;
    }
    let i = (t.floor() as usize).min(values.len() - 2);
    let w = t - i as f64;
    values[i] * (1.0 - w) + values[i + 1] * w
}

/// `φ(0), ..., φ(N-1)`: the solution of `(A - I) φ = 0`, `Σ φ = 1` with `A[n][m] = √2 g[2n - m]`,
/// by Gaussian elimination with partial pivoting on the `N + 1` equations (rank `N`).
fn integer_values(g: &[f64]) -> Vec<f64> {
    let n = g.len();
    let s2 = std::f64::consts::SQRT_2;
    // Rows 0..n: (A - I); row n: ones. Augmented with the right-hand side.
    let mut rows: Vec<Vec<f64>> = (0..=n)
        .map(|r| {
            let mut row = vec![0.0; n + 1];
            if r < n {
                for (m, entry) in row.iter_mut().enumerate().take(n) {
                    let k = 2 * r as isize - m as isize;
                    if (0..n as isize).contains(&k) {
                        *entry = s2 * g[k as usize];
                    }
                }
                row[r] -= 1.0;
            } else {
                row.iter_mut().take(n).for_each(|e| *e = 1.0);
                row[n] = 1.0;
            }
            row
        })
        .collect();
    for col in 0..n {
        let pivot = (col..=n)
            .max_by(|&a, &b| rows[a][col].abs().total_cmp(&rows[b][col].abs()))
            .expect("non-empty range");
        rows.swap(col, pivot);
        let p = rows[col][col];
        for r in col + 1..=n {
            let factor = rows[r][col] / p;
            if factor != 0.0 {
                for c in col..=n {
                    rows[r][c] -= factor * rows[col][c];
                }
            }
        }
    }
    let mut phi = vec![0.0; n];
    for r in (0..n).rev() {
        let tail: f64 = (r + 1..n).map(|c| rows[r][c] * phi[c]).sum();
        phi[r] = (rows[r][n] - tail) / rows[r][r];
    }
    phi
}
