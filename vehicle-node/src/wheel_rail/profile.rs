//! Wheel and rail profiles: a cross-section curve `z(y)` given as points, resampled on a fine
//! grid with its slope and curvature from local quadratic fits (the data are points, often
//! rounded to 0.01 mm: differentiating them directly would make noise of the curvature).

use tttz_node::SolverError;

/// Grid step of the resampled profiles, m.
pub const STEP: f64 = 2.0e-5;
/// Half widths of the windows of the local quadratic fits for the slope and for the curvature,
/// m: published coordinates are rounded to 0.01 mm, which would make a curvature from a window
/// of less than a few mm mostly noise.
const SLOPE_WINDOW: f64 = 1.0e-3;
const CURVATURE_WINDOW: f64 = 3.0e-3;

/// A profile curve `z(y)`, m, on a uniform grid, with `dz/dy` and `d²z/dy²`.
#[derive(Debug, Clone)]
pub struct Profile {
    pub y0: f64,
    pub z: Vec<f64>,
    pub slope: Vec<f64>,
    pub curvature: Vec<f64>,
}

/// The first and second derivative of a least-squares parabola over `±window` about each point
/// of `z` (spacing [`STEP`]).
fn fit(z: &[f64], window: f64) -> Vec<(f64, f64)> {
    let n = z.len();
    let w = (window / STEP).round() as usize;
    (0..n)
        .map(|k| {
            let (lo, hi) = (k.saturating_sub(w), (k + w).min(n - 1));
            let (mut s, mut t) = ([0.0; 5], [0.0; 3]);
            for (j, &v) in z.iter().enumerate().take(hi + 1).skip(lo) {
                // Scaled to the window: well-conditioned normal equations.
                let x = (j as f64 - k as f64) * STEP / window;
                let mut p = 1.0;
                for (i, si) in s.iter_mut().enumerate() {
                    *si += p;
                    if i < 3 {
                        t[i] += v * p;
                    }
                    p *= x;
                }
            }
            let m = nalgebra::Matrix3::new(s[0], s[1], s[2], s[1], s[2], s[3], s[2], s[3], s[4]);
            let c = m.lu().solve(&nalgebra::Vector3::new(t[0], t[1], t[2])).unwrap_or_default();
            (c[1] / window, 2.0 * c[2] / (window * window))
        })
        .collect()
}

impl Profile {
    /// The verification pair of the contact tests: a flange-less cone of conicity `lambda`
    /// (y from -60 to 60 mm) and an upright rail head of radius 300 mm with a 1:8 gauge face
    /// from y = 25 mm, on which the contact stays where the rail's slope is `lambda`.
    pub fn cone_on_round_head(lambda: f64) -> (Profile, Profile) {
        let wheel: Vec<(f64, f64)> = (0..=1200).map(|i| {
            let y = -0.06 + i as f64 * 1e-4;
            (y, lambda * y)
        }).collect();
        let crown = |y: f64| 0.3 - (0.09 - y * y).sqrt();
        let rail: Vec<(f64, f64)> = (0..=640).map(|i| {
            let y = -0.035 + i as f64 * 1e-4;
            (y, if y <= 0.025 { crown(y) } else { crown(0.025) + 8.0 * (y - 0.025) })
        }).collect();
        (Profile::from_points(&wheel, "cone").expect("monotonic"), Profile::from_points(&rail, "round head").expect("monotonic"))
    }

    /// From points `(y, z)`, m, y strictly increasing.
    pub fn from_points(points: &[(f64, f64)], what: &str) -> Result<Self, SolverError> {
        if points.len() < 5 {
            return Err(SolverError::config(what, format!("a profile needs at least 5 points, has {}", points.len())));
        }
        if let Some(i) = points.windows(2).position(|w| !(w[1].0 > w[0].0) || !w[1].1.is_finite()) {
            return Err(SolverError::config(what, format!("y must increase and z be finite (points {} and {})", i + 1, i + 2)));
        }
        let (y0, y1) = (points[0].0, points[points.len() - 1].0);
        let n = ((y1 - y0) / STEP).floor() as usize + 1;
        let interp = |y: f64| {
            let i = points.partition_point(|p| p.0 <= y).clamp(1, points.len() - 1);
            let (a, b) = (points[i - 1], points[i]);
            a.1 + (b.1 - a.1) * (y - a.0) / (b.0 - a.0)
        };
        let z: Vec<f64> = (0..n).map(|k| interp(y0 + k as f64 * STEP)).collect();
        // Local least-squares parabolas: the slope and the curvature at each grid point.
        let slope = fit(&z, SLOPE_WINDOW).into_iter().map(|c| c.0).collect();
        let curvature = fit(&z, CURVATURE_WINDOW).into_iter().map(|c| c.1).collect();
        Ok(Profile { y0, z, slope, curvature })
    }

    /// Read `y_mm,z_mm` columns (by header name) from a CSV file.
    pub fn from_csv(path: &str, field: &str) -> Result<Self, SolverError> {
        let bad = |why: String| SolverError::config(field, format!("{path}: {why}"));
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let points = Profile::parse_csv(&text).map_err(bad)?;
        Profile::from_points(&points, field).map_err(|e| match e {
            SolverError::Config { reason, .. } => bad(reason),
            other => other,
        })
    }

    /// `y_mm,z_mm` rows (lines starting with `#` are comments), in m.
    pub fn parse_csv(text: &str) -> Result<Vec<(f64, f64)>, String> {
        let mut reader = csv::ReaderBuilder::new().comment(Some(b'#')).trim(csv::Trim::All).from_reader(text.as_bytes());
        let headers = reader.headers().map_err(|e| e.to_string())?.clone();
        let col = |name: &str| headers.iter().position(|h| h == name).ok_or_else(|| format!("has no column `{name}` (it needs y_mm, z_mm)"));
        let (cy, cz) = (col("y_mm")?, col("z_mm")?);
        let mut points = Vec::new();
        for (i, row) in reader.records().enumerate() {
            let row = row.map_err(|e| e.to_string())?;
            let get = |c: usize| row.get(c).and_then(|v| v.parse::<f64>().ok()).filter(|v| v.is_finite()).ok_or_else(|| format!("row {}: not a finite number", i + 2));
            points.push((get(cy)? * 1e-3, get(cz)? * 1e-3));
        }
        Ok(points)
    }

    pub fn y_max(&self) -> f64 {
        self.y0 + (self.z.len() - 1) as f64 * STEP
    }

    /// Index and fraction of `y`, None outside the profile.
    fn locate(&self, y: f64) -> Option<(usize, f64)> {
        let s = (y - self.y0) / STEP;
        if s < 0.0 || s > (self.z.len() - 1) as f64 {
            return None;
        }
        let i = (s.floor() as usize).min(self.z.len() - 2);
        Some((i, s - i as f64))
    }

    fn lerp(v: &[f64], (i, w): (usize, f64)) -> f64 {
        v[i] * (1.0 - w) + v[i + 1] * w
    }

    /// `(z, dz/dy, d²z/dy²)` at `y`, None outside the profile.
    pub fn at(&self, y: f64) -> Option<(f64, f64, f64)> {
        let at = self.locate(y)?;
        Some((Self::lerp(&self.z, at), Self::lerp(&self.slope, at), Self::lerp(&self.curvature, at)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A circular arc's slope and curvature from its rounded points.
    #[test]
    fn slope_and_curvature_of_an_arc() {
        let r = 0.3;
        let points: Vec<(f64, f64)> = (0..=600).map(|i| {
            let y = -0.03 + i as f64 * 1e-4;
            (y, ((r - (r * r - y * y).sqrt()) * 1e6).round() / 1e6)
        }).collect();
        let p = Profile::from_points(&points, "t").unwrap();
        for y in [-0.02, 0.0, 0.015] {
            let (z, s, c) = p.at(y).unwrap();
            let exact = r - (r * r - y * y).sqrt();
            assert!((z - exact).abs() < 1e-5, "z({y})");
            assert!((s - y / (r * r - y * y).sqrt()).abs() < 1e-3, "slope({y}) {s}");
            let kappa = c / (1.0 + s * s).powf(1.5);
            assert!((kappa * r - 1.0).abs() < 0.05, "curvature({y}) {kappa}");
        }
        assert!(p.at(0.05).is_none());
    }
}
