//! Li-Selig cumulative plastic strain, paper Eq. 8, and its incremental forms (Eq. 12a/13a).
//!
//! ε(N) = a/100 · (σ_d/σ_s)^m · N^b, with `a` in percent (Li & Selig 1996; see
//! `docs/paper-notes.md` §3 for why the paper's Table A.5 values must be read as percent), σ_d
//! the deviator stress and σ_s the static strength of the soil (both Pa), N the number of load
//! cycles. The strain returned is a fraction (m/m).
//!
//! Under a stress that changes between jump steps the strain is advanced either by
//! *time hardening* (the paper's Eq. 13a: the cycle count carries over, the strain follows the
//! new stress's curve from the same N) or by *strain hardening* (the strain carries over: the new
//! stress's curve is entered at the equivalent cycle count that gives the strain already
//! accumulated). Under a constant stress both give Eq. 8 exactly.

use serde::{Deserialize, Serialize};

/// Li-Selig parameters of one material (paper Table A.5 gives a, b, m per layer).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiSelig {
    /// Strain coefficient a, in percent (dimensionless strain = a/100 · ...).
    pub a_percent: f64,
    /// Cycle exponent b (dimensionless, 0 < b < 1 for soils).
    pub b: f64,
    /// Stress exponent m (dimensionless, > 0).
    pub m: f64,
    /// Static strength σ_s, Pa (> 0).
    pub static_strength: f64,
}

/// How the strain is carried from one stress level to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Hardening {
    /// The cumulative cycle count carries over (paper Eq. 13a).
    #[default]
    Time,
    /// The accumulated strain carries over, through an equivalent cycle count under the new stress.
    Strain,
}

impl LiSelig {
    /// Checks that the parameters are finite and physically meaningful; on failure names the
    /// offending field.
    /// Finite parameters, a >= 0 and b, m, sigma_s > 0: the name of the bad one and why.
    pub fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        if !(self.a_percent.is_finite() && self.a_percent >= 0.0) {
            return Err(("a_percent", "must be finite and >= 0 (percent)"));
        }
        if !(self.b.is_finite() && self.b > 0.0) {
            return Err(("b", "must be finite and > 0"));
        }
        if !(self.m.is_finite() && self.m > 0.0) {
            return Err(("m", "must be finite and > 0"));
        }
        if !(self.static_strength.is_finite() && self.static_strength > 0.0) {
            return Err(("static_strength", "must be finite and > 0 (Pa)"));
        }
        Ok(())
    }

    /// The stress factor a/100 · (σ_d/σ_s)^m of Eq. 8 (dimensionless); 0 for σ_d <= 0.
    ///
    /// `sigma_d` in Pa. A NaN stress gives NaN, so that it is caught where the result is checked.
    pub fn coefficient(&self, sigma_d: f64) -> f64 {
        if sigma_d <= 0.0 {
            return 0.0;
        }
        self.a_percent / 100.0 * (sigma_d / self.static_strength).powf(self.m)
    }

    /// Eq. 8: cumulative plastic strain (fraction) after `cycles` load cycles at deviator stress
    /// `sigma_d` (Pa). 0 for σ_d <= 0 or cycles <= 0.
    pub fn strain(&self, sigma_d: f64, cycles: f64) -> f64 {
        if cycles <= 0.0 {
            return 0.0;
        }
        self.coefficient(sigma_d) * cycles.powf(self.b)
    }

    /// The cycle count that gives strain `eps` under deviator stress `sigma_d` (Pa), the inverse
    /// of [`LiSelig::strain`]: (ε / (a/100 (σ_d/σ_s)^m))^(1/b). `None` if σ_d gives no strain
    /// (σ_d <= 0) or the count overflows.
    pub fn equivalent_cycles(&self, sigma_d: f64, eps: f64) -> Option<f64> {
        let c = self.coefficient(sigma_d);
        if !(c > 0.0) {
            return None;
        }
        if eps <= 0.0 {
            return Some(0.0);
        }
        let n = (eps / c).powf(1.0 / self.b);
        n.is_finite().then_some(n)
    }

    /// Strain increment (fraction) for `dn` more cycles at deviator stress `sigma_d` (Pa), from a
    /// state of `n0` cumulative cycles and strain `eps0` (fraction).
    ///
    /// - [`Hardening::Time`] (Eq. 13a): a/100 (σ_d/σ_s)^m ((n0+dn)^b − n0^b); `eps0` is unused.
    /// - [`Hardening::Strain`]: the same with n0 replaced by the equivalent cycle count
    ///   N_eq = (eps0 / (a/100 (σ_d/σ_s)^m))^(1/b); `n0` is unused.
    ///
    /// 0 for σ_d <= 0 or dn <= 0. The difference of powers is evaluated as
    /// n0^b · expm1(b · ln1p(dn/n0)), which keeps full relative precision when dn << n0.
    pub fn increment(&self, hardening: Hardening, sigma_d: f64, n0: f64, eps0: f64, dn: f64) -> f64 {
        if dn <= 0.0 {
            return 0.0;
        }
        let c = self.coefficient(sigma_d);
        if c == 0.0 {
            return 0.0;
        }
        let start = match hardening {
            Hardening::Time => n0.max(0.0),
            Hardening::Strain => {
                if eps0 <= 0.0 {
                    0.0
                } else {
                    let n_eq = (eps0 / c).powf(1.0 / self.b);
                    if n_eq.is_infinite() {
                        // The accumulated strain is far beyond what this stress would ever give:
                        // the curve is flat there.
                        return 0.0;
                    }
                    n_eq
                }
            }
        };
        c * power_difference(start, dn, self.b)
    }
}

/// (n0 + dn)^b − n0^b for n0 >= 0, dn > 0, accurate also when dn << n0.
pub(crate) fn power_difference(n0: f64, dn: f64, b: f64) -> f64 {
    if n0 > 0.0 {
        n0.powf(b) * (b * (dn / n0).ln_1p()).exp_m1()
    } else {
        dn.powf(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn surface() -> LiSelig {
        LiSelig { a_percent: 0.52, b: 0.15, m: 1.49, static_strength: 150e3 }
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
    }

    #[test]
    fn strain_is_eq8_with_a_in_percent() {
        let m = surface();
        // ε = 0.52/100 · (30/150)^1.49 · 1000^0.15
        let expect = 0.0052 * 0.2f64.powf(1.49) * 1000f64.powf(0.15);
        assert!(rel(m.strain(30e3, 1000.0), expect) < 1e-14);
        assert_eq!(m.strain(0.0, 1000.0), 0.0);
        assert_eq!(m.strain(-5.0, 1000.0), 0.0);
        assert_eq!(m.strain(30e3, 0.0), 0.0);
        assert!(m.strain(f64::NAN, 10.0).is_nan());
    }

    #[test]
    fn constant_stress_accumulation_equals_closed_form_for_any_step_sequence() {
        let m = surface();
        let s = 42e3;
        let sequences: [&[f64]; 4] = [
            &[1.0, 7.0, 30.0, 99.0, 5e5],
            &[1.0; 50],
            &[5e5, 1.0, 1.0, 3.0, 5e5, 5e5, 123_456.0, 1.0],
            &[1.0, 7.0, 30.0, 99.0, 269.0, 638.0, 1361.0, 2674.0, 4919.0, 8570.0, 5e5, 5e5, 5e5],
        ];
        for seq in sequences {
            for hardening in [Hardening::Time, Hardening::Strain] {
                let (mut n, mut eps) = (0.0, 0.0);
                for &dn in seq {
                    eps += m.increment(hardening, s, n, eps, dn);
                    n += dn;
                }
                let closed = m.strain(s, n);
                assert!(rel(eps, closed) < 1e-9, "{hardening:?} {seq:?}: {eps} vs {closed}");
            }
        }
    }

    /// Stress rises from s1 to s2 > s1 after N1 cycles. Time hardening continues on the s2 curve
    /// from N1; strain hardening enters the s2 curve at N_eq = (s1/s2)^(m/b) N1 < N1. For b < 1
    /// the curve N^b is concave, so (N+dN)^b − N^b decreases with N: strain hardening gives the
    /// LARGER increment when the stress rises, and the smaller one when it falls.
    #[test]
    fn strain_hardening_exceeds_time_hardening_after_a_stress_rise_and_not_after_a_drop() {
        let m = surface();
        let n1 = 10_000.0;
        let dn = 1_000.0;
        for (s1, s2, rises) in [(30e3, 60e3, true), (60e3, 30e3, false)] {
            let eps0 = m.strain(s1, n1);
            let time = m.increment(Hardening::Time, s2, n1, eps0, dn);
            let strain = m.increment(Hardening::Strain, s2, n1, eps0, dn);
            // Analytic values.
            let c2 = m.coefficient(s2);
            let n_eq = (s1 / s2).powf(m.m / m.b) * n1;
            let time_expect = c2 * ((n1 + dn).powf(m.b) - n1.powf(m.b));
            let strain_expect = c2 * ((n_eq + dn).powf(m.b) - n_eq.powf(m.b));
            assert!(rel(time, time_expect) < 1e-9);
            assert!(rel(strain, strain_expect) < 1e-9);
            if rises {
                assert!(n_eq < n1);
                assert!(strain > time * 1.01, "rise: strain {strain} time {time}");
            } else {
                assert!(n_eq > n1);
                assert!(strain < time / 1.01, "drop: strain {strain} time {time}");
            }
            // Strain hardening is history-independent: the total follows the new stress's curve.
            assert!(rel(eps0 + strain, m.strain(s2, n_eq + dn)) < 1e-9);
        }
    }

    #[test]
    fn zero_stress_or_zero_cycles_give_no_increment() {
        let m = surface();
        for h in [Hardening::Time, Hardening::Strain] {
            assert_eq!(m.increment(h, 0.0, 100.0, 1e-3, 10.0), 0.0);
            assert_eq!(m.increment(h, 30e3, 100.0, 1e-3, 0.0), 0.0);
        }
        // A vanishing stress against a large strain: equivalent count overflows, increment is 0.
        assert_eq!(m.increment(Hardening::Strain, 1e-300, 0.0, 1.0, 10.0), 0.0);
        assert_eq!(m.equivalent_cycles(0.0, 1e-3), None);
    }

    #[test]
    fn increment_keeps_precision_for_one_cycle_after_millions() {
        let m = surface();
        let s = 40e3;
        let n0 = 6_000_000.0;
        let inc = m.increment(Hardening::Time, s, n0, 0.0, 1.0);
        // d/dN of c N^b, plus the second-order term.
        let c = m.coefficient(s);
        let b = m.b;
        let series = c * b * n0.powf(b - 1.0) * (1.0 + (b - 1.0) / (2.0 * n0));
        assert!(rel(inc, series) < 1e-10);
    }

    #[test]
    fn validate_names_the_bad_field() {
        assert!(surface().validate().is_ok());
        let bad = LiSelig { static_strength: 0.0, ..surface() };
        assert_eq!(bad.validate().unwrap_err().0, "static_strength");
        let bad = LiSelig { b: f64::NAN, ..surface() };
        assert_eq!(bad.validate().unwrap_err().0, "b");
    }
}
