//! The jump step of the long-term settlement (paper section 4.1, Eq. 13a–c).
//!
//! The state is the plastic strain of every cell and the cumulative cycle count N_p
//! ([`Accumulation`]). One jump step applies ΔN_k load cycles at once, at the representative
//! stresses σ_d,k obtained from the last train passage (Eq. 13a), and sums the strain increments
//! layerwise into settlement increments ΔS_k per column (Eq. 13c). ΔN_k is the largest integer in
//! [1, min(ΔN_max, N_total − N_p)] with max over columns ΔS_k <= ΔS (paper step 4). ΔS_k grows
//! monotonically with ΔN_k, so ΔN_k is found by bisection on integers. ΔN counts load cycles (not
//! passages), as the paper's Table 2 does.

use serde::{Deserialize, Serialize};

use crate::layerwise::Columns;
use crate::li_selig::{Hardening, LiSelig};

/// Settings of the jump-step loop (paper section 4.1 step 1 and L464/L476).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JumpSettings {
    /// Settlement-increment threshold ΔS per step, m (paper: 0.2 mm).
    pub threshold: f64,
    /// Largest number of cycles ΔN per step, cycles (paper: 15625 trains × 32 = 500,000).
    /// A value of 0 is treated as 1.
    pub max_cycles_per_step: u64,
    /// Total number of load cycles N_T of the study, cycles (paper: 6,408,441).
    pub total_cycles: u64,
    /// How the strain is carried between stress levels.
    pub hardening: Hardening,
}

impl Default for JumpSettings {
    fn default() -> Self {
        JumpSettings {
            threshold: 0.2e-3,
            max_cycles_per_step: 15625 * 32,
            total_cycles: 6_408_441,
            hardening: Hardening::Time,
        }
    }
}

/// The state advanced by jump steps: plastic strain per cell and the cumulative cycle count N_p.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Accumulation {
    /// Plastic strain of each cell (fraction).
    pub strain: Vec<f64>,
    /// Cumulative load cycles N_p.
    pub cycles: u64,
}

/// What one jump step did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JumpStep {
    /// Cycles applied in this step, ΔN_k (0 only if the study was already done).
    pub cycles: u64,
    /// Largest settlement increment over the columns, max ΔS_k, m.
    pub max_increment: f64,
    /// True if even one cycle exceeded the threshold (the step was then taken with ΔN_k = 1).
    pub threshold_exceeded: bool,
}

impl Accumulation {
    /// Zero strain in `n_cells` cells, N_p = 0.
    pub fn new(n_cells: usize) -> Self {
        Accumulation { strain: vec![0.0; n_cells], cycles: 0 }
    }

    /// True once N_p has reached the study's total number of cycles.
    pub fn done(&self, s: &JumpSettings) -> bool {
        self.cycles >= s.total_cycles
    }

    /// Settlement of each column (m) for the current strain (Eq. 11b).
    pub fn settlement(&self, columns: &Columns) -> Vec<f64> {
        columns.settlement(&self.strain)
    }

    /// The strain increments (fraction) of every cell for `dn` more cycles at the per-cell
    /// representative deviator stress `stress` (Pa), into `out`; does not change `self`.
    ///
    /// `models`, `stress` and `out` are per cell and should have `self.strain.len()` entries;
    /// `out` entries without a model, stress or strain are set to 0.
    pub fn increments(&self, models: &[LiSelig], stress: &[f64], hardening: Hardening, dn: u64, out: &mut [f64]) {
        debug_assert_eq!(models.len(), self.strain.len(), "one Li-Selig model per cell");
        debug_assert_eq!(stress.len(), self.strain.len(), "one stress per cell");
        debug_assert_eq!(out.len(), self.strain.len(), "one output per cell");
        out.fill(0.0);
        let n0 = self.cycles as f64;
        let dn = dn as f64;
        for (((o, model), &s), &eps0) in out.iter_mut().zip(models).zip(stress).zip(&self.strain) {
            *o = model.increment(hardening, s, n0, eps0, dn);
        }
    }

    /// One jump step: chooses ΔN_k, the largest number of cycles in
    /// [1, min(max_cycles_per_step, total_cycles − N_p)] whose largest column settlement
    /// increment is at most `threshold`, and applies it (strain += increments, N_p += ΔN_k).
    ///
    /// If one cycle already exceeds the threshold the step is taken with ΔN_k = 1 and
    /// `threshold_exceeded` is set. If the study is done nothing changes and `cycles` is 0.
    /// Stresses must be finite (check them where they are received): a NaN stress gives a NaN
    /// `max_increment`, a step of 1 cycle and NaN strain.
    pub fn jump(&mut self, models: &[LiSelig], stress: &[f64], columns: &Columns, s: &JumpSettings) -> JumpStep {
        let remaining = s.total_cycles.saturating_sub(self.cycles);
        let cap = s.max_cycles_per_step.max(1).min(remaining);
        if cap == 0 {
            return JumpStep { cycles: 0, max_increment: 0.0, threshold_exceeded: false };
        }
        let mut inc = vec![0.0; self.strain.len()];
        let max_increment = |dn: u64, inc: &mut [f64]| {
            self.increments(models, stress, s.hardening, dn, inc);
            columns.max_settlement(inc)
        };
        // `inc` always holds the increments of the last evaluated count; remember which.
        let (dn, evaluated, threshold_exceeded) = if max_increment(cap, &mut inc) <= s.threshold {
            (cap, cap, false)
        } else if !(max_increment(1, &mut inc) <= s.threshold) {
            (1, 1, true)
        } else {
            // Invariant: `good` satisfies the threshold, `bad` does not.
            let (mut good, mut bad, mut evaluated) = (1u64, cap, 1u64);
            // Under time hardening the columns' increments have a closed form in a few powers
            // per column: the bisection runs on it, and the exact per-cell sum then confirms
            // the boundary (the two differ by rounding only), so the step is the same.
            let closed = (s.hardening == Hardening::Time).then(|| TimeHardeningColumns::new(models, stress, columns));
            while bad - good > 1 {
                let mid = good + (bad - good) / 2;
                let within = match &closed {
                    Some(c) => c.max_increment(self.cycles as f64, mid as f64) <= s.threshold,
                    None => {
                        evaluated = mid;
                        max_increment(mid, &mut inc) <= s.threshold
                    }
                };
                if within {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            if closed.is_some() {
                // The exact sums at 1 and at `cap` are known to bracket the threshold; walk
                // from the closed form's answer to the exact one (normally 0 steps each way).
                evaluated = good;
                while !(max_increment(good, &mut inc) <= s.threshold) {
                    good -= 1;
                    evaluated = good;
                }
                while good + 1 < cap {
                    if max_increment(good + 1, &mut inc) <= s.threshold {
                        good += 1;
                        evaluated = good;
                    } else {
                        evaluated = good + 1;
                        break;
                    }
                }
            }
            (good, evaluated, false)
        };
        let max_increment = if evaluated == dn { columns.max_settlement(&inc) } else { max_increment(dn, &mut inc) };
        for (e, d) in self.strain.iter_mut().zip(&inc) {
            *e += d;
        }
        self.cycles += dn;
        JumpStep { cycles: dn, max_increment, threshold_exceeded }
    }
}

/// Under time hardening, the settlement increment of column c for dn more cycles from N0 is
/// Σ_g C[c][g] ((N0 + dn)^b_g − N0^b_g), with C[c][g] = Σ a/100 (σ_d/σ_s)^m h over the column's
/// cells whose exponent is b_g (Eqs. 13a and 13c).
struct TimeHardeningColumns {
    exponents: Vec<f64>,
    /// `coefficients[c * exponents.len() + g]`, m.
    coefficients: Vec<f64>,
}

impl TimeHardeningColumns {
    fn new(models: &[LiSelig], stress: &[f64], columns: &Columns) -> Self {
        let mut exponents: Vec<f64> = Vec::new();
        for m in models {
            if !exponents.contains(&m.b) {
                exponents.push(m.b);
            }
        }
        let ng = exponents.len();
        let mut coefficients = vec![0.0; columns.n_columns() * ng];
        for c in 0..columns.n_columns() {
            for &i in columns.cells_of(c) {
                let g = exponents.iter().position(|&b| b == models[i].b).expect("listed");
                coefficients[c * ng + g] += models[i].coefficient(stress[i]) * columns.cell_height(i);
            }
        }
        TimeHardeningColumns { exponents, coefficients }
    }

    /// The largest column settlement increment, m, for `dn` cycles from `n0`.
    fn max_increment(&self, n0: f64, dn: f64) -> f64 {
        let powers: Vec<f64> = self.exponents.iter().map(|&b| crate::li_selig::power_difference(n0.max(0.0), dn, b)).collect();
        self.coefficients.chunks(powers.len().max(1)).map(|c| c.iter().zip(&powers).map(|(a, p)| a * p).sum::<f64>()).fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layerwise::Cell;

    /// The closed-form search under time hardening takes the step the exact per-cell bisection
    /// takes: the largest ΔN whose exact largest column increment is within the threshold.
    #[test]
    fn time_hardening_search_takes_the_exact_step() {
        let m = build(&LAYERS, 0.1, &[6e3, 8e3, 7.5e3]);
        for (threshold, n0) in [(0.2e-3, 0u64), (0.05e-3, 37), (0.2e-3, 5_000), (1e-6, 100_000)] {
            let s = JumpSettings { threshold, max_cycles_per_step: 500_000, total_cycles: 10_000_000, hardening: Hardening::Time };
            let mut acc = Accumulation::new(m.cells.len());
            acc.cycles = n0;
            let before = acc.clone();
            let step = acc.jump(&m.models, &m.stress, &m.columns, &s);
            let exact = |dn: u64| {
                let mut inc = vec![0.0; m.cells.len()];
                before.increments(&m.models, &m.stress, Hardening::Time, dn, &mut inc);
                m.columns.max_settlement(&inc)
            };
            assert!(!step.threshold_exceeded && exact(step.cycles) <= threshold, "{threshold} from {n0}: {step:?}");
            assert!(step.cycles == 500_000 || exact(step.cycles + 1) > threshold, "{threshold} from {n0}: {step:?} is not the largest");
            assert_eq!(step.max_increment, exact(step.cycles));
        }
    }

    /// Table A.5 (a, b, m) per layer: surface, bed bottom, body, subsoil (gravel row), with
    /// thicknesses 0.4, 2.3, 2.7 and 5 m and assumed static strengths (not given in the paper).
    const LAYERS: [(f64, LiSelig); 4] = [
        (0.4, LiSelig { a_percent: 0.52, b: 0.15, m: 1.49, static_strength: 300e3 }),
        (2.3, LiSelig { a_percent: 0.39, b: 0.11, m: 1.45, static_strength: 300e3 }),
        (2.7, LiSelig { a_percent: 0.85, b: 0.14, m: 1.16, static_strength: 250e3 }),
        (5.0, LiSelig { a_percent: 0.52, b: 0.15, m: 1.47, static_strength: 200e3 }),
    ];
    const DECAY: f64 = 0.279; // 1/m, σ_d = σ_d0 exp(−0.279 z) (paper section 3.4)

    struct Model {
        cells: Vec<Cell>,
        models: Vec<LiSelig>,
        stress: Vec<f64>,
        columns: Columns,
    }

    /// Columns of cells of height `h` through `layers`, column c under surface stress
    /// `surface_stress[c]` decaying as exp(−0.279 z) with the depth z of the cell centre.
    fn build(layers: &[(f64, LiSelig)], h: f64, surface_stress: &[f64]) -> Model {
        let (mut cells, mut models, mut stress) = (Vec::new(), Vec::new(), Vec::new());
        for (c, &sd0) in surface_stress.iter().enumerate() {
            let mut top = 0.0;
            for (l, &(thickness, model)) in layers.iter().enumerate() {
                let n = (thickness / h).round() as usize;
                for j in 0..n {
                    let z = top + (j as f64 + 0.5) * h;
                    cells.push(Cell { column: c, height: h, layer: l });
                    models.push(model);
                    stress.push(sd0 * (-DECAY * z).exp());
                }
                top += n as f64 * h;
            }
        }
        let columns = Columns::new(&cells, layers.len());
        Model { cells, models, stress, columns }
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Closed-form layerwise settlement Σ_j a/100 (σ_j/σ_s)^m N^b h_j of column `c`.
    fn closed_form(m: &Model, c: usize, n: f64) -> f64 {
        m.cells
            .iter()
            .zip(&m.models)
            .zip(&m.stress)
            .filter(|((cell, _), _)| cell.column == c)
            .map(|((cell, model), &s)| model.strain(s, n) * cell.height)
            .sum()
    }

    /// Paper section 3.4: one homogeneous 5 m column, σ_d = σ_d0 exp(−0.279 z). Jump steps
    /// reproduce the layerwise closed form at every N_p (to 1e-9), and the thin-cell sum
    /// converges to ∫ ε dz = a/100 (σ_d0/σ_s)^m N^b (1 − exp(−0.279 m H))/(0.279 m) at the
    /// midpoint rule's second order (relative error ≈ (0.279 m h)²/24, 1.8e-5 at h = 0.05 m).
    #[test]
    fn exponential_stress_column_matches_closed_form_and_integral() {
        let soil = LiSelig { a_percent: 0.52, b: 0.15, m: 1.49, static_strength: 150e3 };
        let (height, sd0) = (5.0, 40e3);
        let integral = |n: f64| {
            let k = DECAY * soil.m;
            soil.strain(sd0, n) * (1.0 - (-k * height).exp()) / k
        };
        for hardening in [Hardening::Time, Hardening::Strain] {
            let m = build(&[(height, soil)], 0.05, &[sd0]);
            let settings = JumpSettings { hardening, ..JumpSettings::default() };
            let mut acc = Accumulation::new(m.cells.len());
            let mut steps = 0;
            while !acc.done(&settings) {
                acc.jump(&m.models, &m.stress, &m.columns, &settings);
                steps += 1;
                let n = acc.cycles as f64;
                let s = acc.settlement(&m.columns)[0];
                assert!(rel(s, closed_form(&m, 0, n)) < 1e-9, "{hardening:?} step {steps}");
                assert!(rel(s, integral(n)) < 3e-5, "{hardening:?} step {steps}: {}", rel(s, integral(n)));
            }
            assert_eq!(acc.cycles, settings.total_cycles);
        }

        // Second-order convergence of the layerwise sum to the integral.
        let n = 6_408_441.0;
        let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
            .iter()
            .map(|&h| {
                let m = build(&[(height, soil)], h, &[sd0]);
                rel(closed_form(&m, 0, n), integral(n))
            })
            .collect();
        for (w, h) in errors.windows(2).zip([0.2, 0.1, 0.05]) {
            let ratio = w[0] / w[1];
            assert!((ratio - 4.0).abs() < 0.05, "ratio {ratio} at h = {h}, errors {errors:?}");
        }
        let kh = DECAY * soil.m * 0.05;
        assert!(rel(errors[2], kh * kh / 24.0) < 1e-2, "{errors:?}");
    }

    /// Adaptive steps on three four-layer columns (Table A.5 a, b, m; surface stresses 20–30
    /// kPa): a few mm of settlement after 6.4e6 cycles; the steps start small, grow
    /// monotonically up to the 500,000 cap, each one is the largest within the threshold, and
    /// they add up to the total.
    #[test]
    fn adaptive_steps_grow_to_the_cap_within_the_threshold() {
        let m = build(&LAYERS, 0.1, &[20e3, 25e3, 30e3]);
        let settings = JumpSettings::default();
        let mut acc = Accumulation::new(m.cells.len());
        let mut scratch = vec![0.0; m.cells.len()];
        let mut steps: Vec<JumpStep> = Vec::new();
        while !acc.done(&settings) {
            let before = acc.clone();
            let step = acc.jump(&m.models, &m.stress, &m.columns, &settings);
            assert!(step.cycles >= 1);
            if step.threshold_exceeded {
                assert_eq!(step.cycles, 1);
                assert!(step.max_increment > settings.threshold);
            } else {
                assert!(step.max_increment <= settings.threshold, "{step:?}");
            }
            // The largest: one more cycle would exceed the threshold, unless capped.
            let limit = settings.max_cycles_per_step.min(settings.total_cycles - before.cycles);
            if step.cycles < limit && !step.threshold_exceeded {
                before.increments(&m.models, &m.stress, settings.hardening, step.cycles + 1, &mut scratch);
                assert!(m.columns.max_settlement(&scratch) > settings.threshold, "{step:?} not maximal");
            }
            // The reported increment is the applied one.
            let applied = acc.settlement(&m.columns);
            let old = before.settlement(&m.columns);
            let max_applied = applied.iter().zip(&old).map(|(a, o)| a - o).fold(0.0, f64::max);
            assert!((max_applied - step.max_increment).abs() < 1e-15);
            steps.push(step);
            assert!(steps.len() < 1000, "no progress");
        }
        let dn: Vec<u64> = steps.iter().map(|s| s.cycles).collect();

        // First steps small (the paper's Table 2 starts 1, 7, 30, ...).
        assert_eq!(dn[0], 1);
        assert!(dn[1] < 10 && dn[2] < 30, "{dn:?}");
        // Non-decreasing until the cap; only the last step (the remainder) may be smaller.
        let last = dn.len() - 1;
        for k in 1..last {
            assert!(dn[k] >= dn[k - 1], "step {k}: {dn:?}");
        }
        let first_cap = dn.iter().position(|&d| d == settings.max_cycles_per_step).expect("reaches the cap");
        assert!(dn[first_cap..last].iter().all(|&d| d == settings.max_cycles_per_step), "{dn:?}");
        assert_eq!(dn.iter().sum::<u64>(), settings.total_cycles);
        assert_eq!(acc.cycles, settings.total_cycles);

        // A few mm in total, as the closed form says (time hardening, constant stress).
        let s = acc.settlement(&m.columns);
        for c in 0..3 {
            assert!(rel(s[c], closed_form(&m, c, settings.total_cycles as f64)) < 1e-9);
        }
        assert!(s[0] > 2e-3 && s[2] < 10e-3, "{s:?}");
        // Layer shares add up to the column settlement.
        for (c, shares) in m.columns.layer_settlement(&acc.strain).iter().enumerate() {
            assert!(rel(shares.iter().sum::<f64>(), s[c]) < 1e-12);
        }
        // A further jump does nothing.
        let after = acc.jump(&m.models, &m.stress, &m.columns, &settings);
        assert_eq!((after.cycles, after.max_increment), (0, 0.0));
    }

    /// For a single cell, ΔS(ΔN) = K ((N_p+ΔN)^b − N_p^b), so the largest step within ΔS is
    /// floor((N_p^b + ΔS/K)^(1/b)) − N_p: the bisection finds exactly that sequence.
    #[test]
    fn single_cell_steps_follow_the_analytic_recursion() {
        let soil = LiSelig { a_percent: 0.52, b: 0.15, m: 1.49, static_strength: 150e3 };
        let cells = [Cell { column: 0, height: 1.0, layer: 0 }];
        let columns = Columns::new(&cells, 1);
        let stress = [40e3];
        let settings =
            JumpSettings { max_cycles_per_step: u64::MAX, total_cycles: 10_000_000, ..JumpSettings::default() };
        let k = soil.coefficient(stress[0]);
        let mut acc = Accumulation::new(1);
        let mut n = 0.0f64;
        for _ in 0..15 {
            let step = acc.jump(&[soil], &stress, &columns, &settings);
            let next = (n.powf(soil.b) + settings.threshold / k).powf(1.0 / soil.b).floor();
            let expect = ((next - n) as u64).max(1);
            assert_eq!(step.cycles, expect, "{step:?}");
            n += step.cycles as f64;
            if acc.done(&settings) {
                break;
            }
        }
    }

    #[test]
    fn zero_stress_takes_the_whole_cap_and_zero_cap_still_progresses() {
        let cells = [Cell { column: 0, height: 1.0, layer: 0 }];
        let columns = Columns::new(&cells, 1);
        let soil = LAYERS[0].1;
        let mut acc = Accumulation::new(1);
        let s = JumpSettings::default();
        let step = acc.jump(&[soil], &[0.0], &columns, &s);
        assert_eq!((step.cycles, step.max_increment, step.threshold_exceeded), (s.max_cycles_per_step, 0.0, false));
        let s0 = JumpSettings { max_cycles_per_step: 0, ..s };
        assert_eq!(acc.jump(&[soil], &[0.0], &columns, &s0).cycles, 1);
    }
}
