//! Tangential wheel-rail contact: Kalker's linear creep theory with his table of creep
//! coefficients, saturated by the friction limit after Shen, Hedrick and Elkins (1983).
//!
//! For creepages ξ_x (longitudinal), ξ_η (lateral, in the contact plane) and φ (spin, 1/m) of a
//! contact ellipse with semi-axes a (rolling direction) and b, shear modulus G:
//!
//! `F_x = -f11 ξ_x`, `F_η = -f22 ξ_η - f23 φ`, `M_z = f23 ξ_η - f33 φ`,
//!
//! `f11 = G ab C11`, `f22 = G ab C22`, `f23 = G (ab)^(3/2) C23`, `f33 = G (ab)² C33`, with Kalker's
//! coefficients C_ij(a/b, ν) interpolated in his table (data/kalker.csv; Kalker, *Three-
//! dimensional elastic bodies in rolling contact*, 1990, Table E3, as reproduced in the
//! Handbook of Railway Vehicle Dynamics). Saturation: the resultant `F = |(F_x, F_η)|` becomes
//! `μN (u - u²/3 + u³/27)` for `u = F/(μN) <= 3`, else `μN`; both forces and the spin moment are
//! scaled alike.

use serde::{Deserialize, Serialize};

/// Kalker's table: rows `ratio_kind,g,nu,c11,c22,c23,c33`.
const KALKER_TABLE: &str = include_str!("../../data/kalker.csv");

/// How the creep forces saturate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Saturation {
    /// Shen, Hedrick and Elkins (1983).
    ShenHedrickElkins,
    /// Kalker's linear theory without a friction limit (small creepages, verification).
    Linear,
}

/// Kalker's four coefficients at one ellipse ratio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    pub c11: f64,
    pub c22: f64,
    pub c23: f64,
    pub c33: f64,
}

/// The table's rows for one Poisson's ratio, over g = a/b (a <= b: "a/b") and g = b/a.
#[derive(Debug, Clone)]
pub struct KalkerTable {
    /// `(kind_is_a_over_b, g, nu, coefficients)`.
    rows: Vec<(bool, f64, f64, Coefficients)>,
}

impl KalkerTable {
    pub fn standard() -> Self {
        let mut rows = Vec::new();
        for line in KALKER_TABLE.lines().skip(1).filter(|l| !l.trim().is_empty() && !l.starts_with('#')) {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let num = |i: usize| f[i].parse::<f64>().expect("the bundled Kalker table is numeric");
            rows.push((f[0] == "a/b", num(1), num(2), Coefficients { c11: num(3), c22: num(4), c23: num(5), c33: num(6) }));
        }
        KalkerTable { rows }
    }

    /// The tabulated Poisson's ratios.
    pub fn ratios(&self) -> Vec<f64> {
        let mut nu: Vec<f64> = self.rows.iter().map(|r| r.2).collect();
        nu.sort_by(f64::total_cmp);
        nu.dedup();
        nu
    }

    /// The row at a tabulated point, if any.
    pub fn row(&self, a_over_b: bool, g: f64, nu: f64) -> Option<Coefficients> {
        self.rows.iter().find(|r| r.0 == a_over_b && (r.1 - g).abs() < 1e-9 && (r.2 - nu).abs() < 1e-9).map(|r| r.3)
    }

    /// Linear interpolation in g (clamped to 0.1..1) within one kind and Poisson's ratio.
    fn in_g(&self, a_over_b: bool, g: f64, nu: f64) -> Coefficients {
        let mut pts: Vec<&(bool, f64, f64, Coefficients)> = self.rows.iter().filter(|r| r.0 == a_over_b && (r.2 - nu).abs() < 1e-9).collect();
        pts.sort_by(|p, q| p.1.total_cmp(&q.1));
        let g = g.clamp(pts[0].1, pts[pts.len() - 1].1);
        let i = pts.partition_point(|p| p.1 <= g).clamp(1, pts.len() - 1);
        let (p, q) = (&pts[i - 1].3, &pts[i].3);
        let w = (g - pts[i - 1].1) / (pts[i].1 - pts[i - 1].1);
        let l = |x: f64, y: f64| x + (y - x) * w;
        Coefficients { c11: l(p.c11, q.c11), c22: l(p.c22, q.c22), c23: l(p.c23, q.c23), c33: l(p.c33, q.c33) }
    }

    /// The coefficients of an ellipse with semi-axes a (rolling direction) and b, for Poisson's
    /// ratio ν (linear between the tabulated ratios).
    pub fn coefficients(&self, a: f64, b: f64, nu: f64) -> Coefficients {
        let (a_over_b, g) = if a <= b { (true, a / b) } else { (false, b / a) };
        let ratios = self.ratios();
        if ratios.len() == 1 {
            return self.in_g(a_over_b, g, ratios[0]);
        }
        let nu = nu.clamp(ratios[0], ratios[ratios.len() - 1]);
        let j = ratios.partition_point(|&r| r <= nu).clamp(1, ratios.len() - 1);
        let (n0, n1) = (ratios[j - 1], ratios[j]);
        let (p, q) = (self.in_g(a_over_b, g, n0), self.in_g(a_over_b, g, n1));
        let w = (nu - n0) / (n1 - n0);
        let l = |x: f64, y: f64| x + (y - x) * w;
        Coefficients { c11: l(p.c11, q.c11), c22: l(p.c22, q.c22), c23: l(p.c23, q.c23), c33: l(p.c33, q.c33) }
    }
}

/// The creep law of a wheel on a rail.
#[derive(Debug, Clone)]
pub struct CreepLaw {
    pub table: KalkerTable,
    /// Shear modulus, Pa, and Poisson's ratio of wheel and rail steel.
    pub shear_modulus: f64,
    pub poisson: f64,
    /// Coefficient of friction.
    pub friction: f64,
    pub saturation: Saturation,
}

/// Forces of one contact in its own frame: longitudinal, lateral (in the contact plane), N,
/// and the spin moment about the normal, N m.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CreepForces {
    pub fx: f64,
    pub feta: f64,
    pub mz: f64,
}

impl CreepLaw {
    /// Kalker's coefficients f11, f22, f23, f33 of an ellipse with semi-axes a, b.
    pub fn stiffnesses(&self, a: f64, b: f64) -> [f64; 4] {
        let c = self.table.coefficients(a, b, self.poisson);
        let ab = a * b;
        let g = self.shear_modulus;
        [g * ab * c.c11, g * ab * c.c22, g * ab.powf(1.5) * c.c23, g * ab * ab * c.c33]
    }

    /// The creep forces of normal force `normal` for creepages (ξ_x, ξ_η, φ) on an ellipse with
    /// semi-axes a, b.
    pub fn forces(&self, normal: f64, (a, b): (f64, f64), creepages: (f64, f64, f64)) -> CreepForces {
        self.forces_with(normal, self.stiffnesses(a, b), creepages)
    }

    /// [`CreepLaw::forces`] with Kalker's stiffnesses `[f11, f22, f23, f33]` given.
    pub fn forces_with(&self, normal: f64, [f11, f22, f23, f33]: [f64; 4], (xi_x, xi_eta, spin): (f64, f64, f64)) -> CreepForces {
        if normal <= 0.0 {
            return CreepForces::default();
        }
        let mut f = CreepForces { fx: -f11 * xi_x, feta: -f22 * xi_eta - f23 * spin, mz: f23 * xi_eta - f33 * spin };
        if self.saturation == Saturation::ShenHedrickElkins {
            let limit = self.friction * normal;
            let resultant = (f.fx * f.fx + f.feta * f.feta).sqrt();
            if resultant > 0.0 {
                let u = resultant / limit;
                let saturated = if u <= 3.0 { limit * (u - u * u / 3.0 + u * u * u / 27.0) } else { limit };
                let scale = saturated / resultant;
                f.fx *= scale;
                f.feta *= scale;
                f.mz *= scale;
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 16: Kalker's coefficients for three ellipse ratios, within 1% of his table (the
    /// interpolation reproduces the tabulated points; between points it lies within the
    /// table's own spread).
    #[test]
    fn kalker_coefficients_match_his_table() {
        let t = KalkerTable::standard();
        // (a, b) -> the row: a/b = 0.3, a/b = 1, b/a = 0.5; ν = 0.25.
        for (a, b, kind, g) in [(0.3, 1.0, true, 0.3), (1.0, 1.0, true, 1.0), (1.0, 0.5, false, 0.5)] {
            let c = t.coefficients(a, b, 0.25);
            let row = t.row(kind, g, 0.25).expect("tabulated");
            for (x, y) in [(c.c11, row.c11), (c.c22, row.c22), (c.c23, row.c23), (c.c33, row.c33)] {
                assert!((x / y - 1.0).abs() < 0.01, "a = {a}, b = {b}: {x} vs {y}");
            }
        }
        // The circle: C11 = 4.12, C22 = 3.67, C23 = 1.47 at ν = 0.25 (Kalker's values).
        let c = t.coefficients(1.0, 1.0, 0.25);
        assert!((c.c11 - 4.12).abs() < 0.005 && (c.c22 - 3.67).abs() < 0.005 && (c.c23 - 1.47).abs() < 0.005, "{c:?}");
        // An independent check of the transcription: a boundary-element solve of Kalker's
        // linear theory (about 2000 cells, run once for this check; see the header of
        // data/kalker.csv) at ν = 0.25 and a/b = 0.5, 1 and b/a = 0.5 gives, in C11, C22, C23,
        // C33 order, these values; the table lies within 7% (the BEM is slightly stiff).
        for ((a, b), bem) in [((0.5, 1.0), [3.6544, 3.0408, 0.9118, 1.9886]), ((1.0, 1.0), [4.1361, 3.6938, 1.4485, 1.22]), ((1.0, 0.5), [5.1212, 4.9335, 2.6035, 0.8691])] {
            let c = t.coefficients(a, b, 0.25);
            for (x, y) in [(c.c11, bem[0]), (c.c22, bem[1]), (c.c23, bem[2]), (c.c33, bem[3])] {
                assert!((x / y - 1.0).abs() < 0.07, "a = {a}, b = {b}: table {x} vs BEM {y}");
            }
        }
        // Steel's ν = 0.28 lies between the tabulated 0.25 and 0.5: linear in ν.
        let (c25, c50, c28) = (t.coefficients(0.5, 1.0, 0.25), t.coefficients(0.5, 1.0, 0.5), t.coefficients(0.5, 1.0, 0.28));
        assert!((c28.c33 - (c25.c33 + 0.12 * (c50.c33 - c25.c33))).abs() < 1e-9);
        // Continuous through the circle, between the a/b and b/a halves.
        let (l, r) = (t.coefficients(0.999, 1.0, 0.25), t.coefficients(1.0, 0.999, 0.25));
        assert!((l.c11 - r.c11).abs() < 0.01);
    }

    /// Small creepage: the linear law; large: the friction limit, approached smoothly.
    #[test]
    fn saturation_of_the_creep_force() {
        let law = CreepLaw { table: KalkerTable::standard(), shear_modulus: 8.0e10, poisson: 0.28, friction: 0.3, saturation: Saturation::ShenHedrickElkins };
        let (n, ellipse) = (7.0e4, (6.4e-3, 4.8e-3));
        let [f11, ..] = law.stiffnesses(ellipse.0, ellipse.1);
        let tiny = law.forces(n, ellipse, (1e-7, 0.0, 0.0));
        assert!((tiny.fx / (-f11 * 1e-7) - 1.0).abs() < 1e-3);
        let huge = law.forces(n, ellipse, (1.0, 0.0, 0.0));
        assert!((huge.fx.abs() - 0.3 * n).abs() < 1e-6 * n);
        let mid = law.forces(n, ellipse, (1e-3, 1e-3, 0.0));
        assert!(mid.fx.hypot(mid.feta) < 0.3 * n && mid.fx < 0.0 && mid.feta < 0.0);
    }
}
