//! The double-beam element of the CRTS III baseplate (paper L61): two Euler-Bernoulli beams
//! along the member's edges `y = ∓B/2`, Hermite cubic along x, the cross-section rigid and
//! straight between them (linear in y). Its four corner deflections are the paper's
//! `w5 … w8` of Eq. 7 (Fig. 4); each corner also carries the slope `θ = ∂w/∂x` of its beam.
//!
//! The paper cites \[44\] for the element without defining it; this reading (two beams at the
//! edges of a 4-node rectangle) is the one its Eq. 7 and Fig. 4 describe, and it is what is
//! built here (README, "The plate track"). It carries vertical bending and torsion, not
//! bending across the track.
//!
//! Local DOFs `[wL1, θL1, wL2, θL2, wR1, θR1, wR2, θR2]` (L at `y = -B/2`, R at `+B/2`; 1, 2
//! the element's ends). With the mean deflection `w̄ = (wL + wR)/2` and the roll
//! `φ = (wL - wR)/B` (a point at y moves `w̄ - y φ`):
//! - bending: each beam carries half the section's `EI`, so the pair has `EI` in `w̄` (and a
//!   warping-like `EI B²/4` in `φ''`, the price of the straight cross-section);
//! - torsion: `½ GJ ∫ φ'² dx`, St-Venant;
//! - mass: `½ ρA ∫ w̄² + ½ ρ I_p ∫ φ²`, `I_p = (b t³ + b³ t)/12`, both with Hermite shapes.

use crate::beam;

/// An 8×8 element matrix, row-major.
pub type Element8 = [[f64; 8]; 8];

/// Section properties of a rectangular member `width × thickness`.
#[derive(Debug, Clone, Copy)]
pub struct DoubleBeamSection {
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    pub poisson: f64,
    /// Width `B` (the beams' distance), m.
    pub width: f64,
    pub thickness: f64,
    /// kg/m³.
    pub density: f64,
}

impl DoubleBeamSection {
    /// Bending rigidity of the whole section, N m².
    pub fn bending(&self) -> f64 {
        self.youngs_modulus * self.width * self.thickness.powi(3) / 12.0
    }

    /// St-Venant torsion rigidity `GJ` (Roark, Table 10.7: `J = b t³/3 (1 - 0.63 t/b)`), N m².
    pub fn torsion(&self) -> f64 {
        let (b, t) = (self.width, self.thickness);
        self.youngs_modulus / (2.0 * (1.0 + self.poisson)) * b * t.powi(3) / 3.0 * (1.0 - 0.63 * t / b)
    }
}

/// `[[a, b], [b, a]]` blocks of 4×4 matrices into an 8×8.
fn blocks(a: &beam::Element4, sa: f64, b: &beam::Element4, sb: f64) -> Element8 {
    let mut m = [[0.0; 8]; 8];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = sa * a[i][j];
            m[i + 4][j + 4] = sa * a[i][j];
            m[i][j + 4] = sb * b[i][j];
            m[i + 4][j] = sb * b[i][j];
        }
    }
    m
}

/// `∫ N'ᵀ N' dx` of the Hermite shapes over an element of length `l`.
fn slope_products(l: f64) -> beam::Element4 {
    let a = 1.0 / (30.0 * l);
    [
        [36.0 * a, 3.0 * l * a, -36.0 * a, 3.0 * l * a],
        [3.0 * l * a, 4.0 * l * l * a, -3.0 * l * a, -l * l * a],
        [-36.0 * a, -3.0 * l * a, 36.0 * a, -3.0 * l * a],
        [3.0 * l * a, -l * l * a, -3.0 * l * a, 4.0 * l * l * a],
    ]
}

/// Stiffness of an element of length `l`.
pub fn stiffness(s: &DoubleBeamSection, l: f64) -> Element8 {
    let bend = beam::stiffness(s.bending() / 2.0, l);
    let twist = slope_products(l);
    let kt = s.torsion() / (s.width * s.width);
    let mut k = blocks(&bend, 1.0, &[[0.0; 4]; 4], 0.0);
    let t = blocks(&twist, kt, &twist, -kt);
    for i in 0..8 {
        for j in 0..8 {
            k[i][j] += t[i][j];
        }
    }
    k
}

/// Consistent mass of an element of length `l`.
pub fn consistent_mass(s: &DoubleBeamSection, l: f64) -> Element8 {
    let (b, t) = (s.width, s.thickness);
    let mass = s.density * b * t;
    let polar = s.density * (b * t.powi(3) + b.powi(3) * t) / 12.0;
    let m1 = beam::consistent_mass(1.0, l);
    let (same, other) = (mass / 4.0 + polar / (b * b), mass / 4.0 - polar / (b * b));
    blocks(&m1, same, &m1, other)
}

/// Interpolation weights of the deflection at `ξ = x/l ∈ [0, 1]` and `s = (y + B/2)/B ∈ [0, 1]`
/// over the element's 8 local DOFs.
pub fn shape(xi: f64, s: f64, l: f64) -> [f64; 8] {
    let n = beam::shape(xi, l);
    let mut w = [0.0; 8];
    for k in 0..4 {
        w[k] = (1.0 - s) * n[k];
        w[k + 4] = s * n[k];
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section() -> DoubleBeamSection {
        DoubleBeamSection { youngs_modulus: 3.25e10, poisson: 0.2, width: 3.1, thickness: 0.3, density: 2500.0 }
    }

    fn quad(m: &Element8, u: &[f64; 8]) -> f64 {
        (0..8).map(|i| (0..8).map(|j| u[i] * m[i][j] * u[j]).sum::<f64>()).sum()
    }

    /// Rigid motions store no energy; the mass of a translation is the element's mass, and of
    /// a roll `φ = 1` its polar moment.
    #[test]
    fn rigid_motions_and_mass() {
        let (s, l) = (section(), 0.315);
        let k = stiffness(&s, l);
        let m = consistent_mass(&s, l);
        let translation = [1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
        let tilt = [0.0, 1.0, l, 1.0, 0.0, 1.0, l, 1.0];
        let b = s.width;
        // A roll φ = 1: wL = +B/2, wR = -B/2.
        let roll = [b / 2.0, 0.0, b / 2.0, 0.0, -b / 2.0, 0.0, -b / 2.0, 0.0];
        for u in [translation, tilt, roll] {
            assert!(quad(&k, &u).abs() < 1e-6 * s.bending());
        }
        let mass = s.density * b * s.thickness * l;
        assert!((quad(&m, &translation) - mass).abs() < 1e-12 * mass);
        let polar = s.density * (b * s.thickness.powi(3) + b.powi(3) * s.thickness) / 12.0 * l;
        assert!((quad(&m, &roll) - polar).abs() < 1e-12 * polar);
        // A uniform twist rate φ' = 1 stores GJ l / 2 (here with wL - wR = B x).
        let twist = [0.0, b / 2.0, l * b / 2.0, b / 2.0, 0.0, -b / 2.0, -l * b / 2.0, -b / 2.0];
        let e = quad(&k, &twist) / 2.0;
        assert!((e - s.torsion() * l / 2.0).abs() < 1e-9 * e, "{e} vs {}", s.torsion() * l / 2.0);
    }
}
