//! Aitken dynamic relaxation (Irons and Tuck 1969, in the vector form of Küttler and Wall,
//! Comput. Mech. 43 (2008) 61-72, Eq. 44):
//! `omega_k = -omega_{k-1} r_{k-1}ᵀ(r_k - r_{k-1}) / |r_k - r_{k-1}|²`, `x_{k+1} = x_k + omega_k r_k`.
//!
//! The factor is computed per *group* of entries (one group per interface port by default): the
//! wheel-rail contact couples a mildly iterating vertical part (Gauss-Seidel gain about 0.03)
//! with a lateral part whose Gauss-Seidel gain is about -3 (a stiff creep force against the
//! rail head's soft torsion), and one factor for both would damp the vertical part as hard as
//! the lateral one needs. With `carry`, an instant starts from the previous instant's factors
//! (clamped to `[OMEGA_MIN, omega0]`) instead of `omega0`: the coupling changes little from one
//! step to the next, so the first iterate is already well relaxed.

use std::ops::Range;

use super::Accelerator;

/// Smallest factor carried into a new instant (a factor from a round-off-sized residual can be
/// anything; this keeps the first iterate of the next instant useful).
const OMEGA_MIN: f64 = 0.05;

pub struct Aitken {
    omega0: f64,
    carry: bool,
    groups: Vec<Range<usize>>,
    omega: Vec<f64>,
    /// The last factor of each group in the last converged instant.
    carried: Vec<f64>,
    previous_residual: Option<Vec<f64>>,
}

impl Aitken {
    /// One factor for all entries, starting every instant from `omega0` (the classical scheme).
    pub fn new(omega0: f64) -> Self {
        Self::grouped(omega0, Vec::new(), false)
    }

    /// One factor per range of `groups` (entries outside every range take the plain fixed-point
    /// step); with `carry`, each instant starts from the previous instant's factors.
    pub fn grouped(omega0: f64, groups: Vec<Range<usize>>, carry: bool) -> Self {
        let n = groups.len().max(1);
        Aitken { omega0, carry, groups, omega: vec![omega0; n], carried: vec![omega0; n], previous_residual: None }
    }

    fn group_ranges(&self, n: usize) -> Vec<Range<usize>> {
        if self.groups.is_empty() { vec![0..n] } else { self.groups.clone() }
    }
}

impl Accelerator for Aitken {
    fn begin(&mut self) {
        let start = if self.carry { self.carried.iter().map(|w| w.clamp(OMEGA_MIN, self.omega0)).collect() } else { vec![self.omega0; self.omega.len()] };
        self.omega = start;
        self.previous_residual = None;
    }

    fn next(&mut self, x: &[f64], x_tilde: &[f64], next: &mut [f64]) {
        let r: Vec<f64> = x_tilde.iter().zip(x).map(|(b, a)| b - a).collect();
        let groups = self.group_ranges(r.len());
        if let Some(prev) = &self.previous_residual {
            for (g, range) in groups.iter().enumerate() {
                let (mut num, mut den) = (0.0, 0.0);
                for i in range.clone() {
                    let d = r[i] - prev[i];
                    num += prev[i] * d;
                    den += d * d;
                }
                if den > 0.0 {
                    self.omega[g] = -self.omega[g] * num / den;
                }
            }
        }
        next.copy_from_slice(x_tilde);
        for (g, range) in groups.iter().enumerate() {
            for i in range.clone() {
                next[i] = x[i] + self.omega[g] * r[i];
            }
        }
        self.previous_residual = Some(r);
    }

    fn end(&mut self) {
        self.carried.clone_from(&self.omega);
    }
}
