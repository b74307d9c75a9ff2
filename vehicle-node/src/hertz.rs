//! Nonlinear Hertzian normal contact (Zhai, *Vehicle-Track Coupled Dynamics*, 2020, Eq. 2.23):
//! `P = (δ/G)^(3/2)` for a compression `δ > 0`, else 0 (loss of contact), with
//! `G = 4.57 R^-0.149 1e-8 m/N^(2/3)` for a conical tread and `3.86 R^-0.115 1e-8` for a worn
//! tread (R the wheel radius, m).

use tttz_node::SolverError;

#[derive(Debug, Clone, Copy)]
pub struct Hertz {
    /// m/N^(2/3).
    pub g: f64,
}

impl Hertz {
    pub fn new(tread: &str, constant: Option<f64>, radius: f64) -> Result<Self, SolverError> {
        let g = match (constant, tread) {
            (Some(g), _) if g > 0.0 && g.is_finite() => g,
            (Some(g), _) => return Err(SolverError::config("vehicle.hertz_constant", format!("must be a positive number, m/N^(2/3), got {g}"))),
            (None, "conical") => 4.57 * radius.powf(-0.149) * 1e-8,
            (None, "worn") => 3.86 * radius.powf(-0.115) * 1e-8,
            (None, other) => return Err(SolverError::config("vehicle.tread", format!("unknown tread {other:?}: conical or worn"))),
        };
        Ok(Hertz { g })
    }

    /// Force (N) and its derivative (N/m) at compression `delta` (m).
    pub fn force(&self, delta: f64) -> (f64, f64) {
        if delta <= 0.0 {
            return (0.0, 0.0);
        }
        let x = delta / self.g;
        let p = x * x.sqrt(); // x^(3/2), cheaper than powf in the contact's inner loop
        (p, 1.5 * p / delta)
    }

    /// The compression that carries `p` (N).
    pub fn compression(&self, p: f64) -> f64 {
        self.g * p.max(0.0).powf(2.0 / 3.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_and_inverse() {
        let h = Hertz::new("conical", None, 0.46).unwrap();
        assert!((h.g - 5.130e-8).abs() < 2e-11, "G = {}", h.g);
        let d = h.compression(7.0e4);
        let (p, dp) = h.force(d);
        assert!((p - 7.0e4).abs() < 1e-6);
        // Linearised stiffness at 70 kN: about 1.2e9 N/m (the chain scenario's 1.4e9).
        assert!(dp > 1.0e9 && dp < 1.6e9, "{dp}");
        assert_eq!(h.force(-1e-6), (0.0, 0.0));
    }
}
