//! A field given per soil surface column, sampled anywhere on the surface.
//!
//! The settlement node reports the settlement per surface column (x, y); the study samples it on
//! the centre line (S at A and B, the bending angle, the profiles) and the track node at its
//! support points (the track at rest on the settled surface). Both go through [`Surface`].

use crate::peaks::interpolate;

/// Values given per surface column (x, y), sampled anywhere on the surface: linear in y within
/// each cross-section of columns, then linear in x; clamped beyond the outermost columns (the
/// track beyond the soil model settles like the model's end).
pub struct Surface {
    /// Per cross-section: x, and its columns as (y, column index) sorted by y.
    slices: Vec<(f64, Vec<(f64, usize)>)>,
}

impl Surface {
    /// From the columns' (x, y), m; columns whose x agree to 1e-6 m form one cross-section.
    pub fn new(columns: &[[f64; 2]]) -> Self {
        let mut slices: Vec<(f64, Vec<(f64, usize)>)> = Vec::new();
        for (i, c) in columns.iter().enumerate() {
            match slices.iter_mut().find(|(x, _)| (x - c[0]).abs() < 1e-6) {
                Some((_, cols)) => cols.push((c[1], i)),
                None => slices.push((c[0], vec![(c[1], i)])),
            }
        }
        slices.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, cols) in &mut slices {
            cols.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        Surface { slices }
    }

    /// The cross-sections' x, ascending, m.
    pub fn xs(&self) -> Vec<f64> {
        self.slices.iter().map(|s| s.0).collect()
    }

    fn in_slice(cols: &[(f64, usize)], y: f64, v: &dyn Fn(usize) -> f64) -> f64 {
        let ys: Vec<f64> = cols.iter().map(|c| c.0).collect();
        let vs: Vec<f64> = cols.iter().map(|c| v(c.1)).collect();
        interpolate(&ys, &vs, y)
    }

    /// The field `v` (a value per column index) at (x, y).
    pub fn at(&self, x: f64, y: f64, v: &dyn Fn(usize) -> f64) -> f64 {
        let xs = self.xs();
        let per_slice: Vec<f64> = self.slices.iter().map(|(_, cols)| Self::in_slice(cols, y, v)).collect();
        interpolate(&xs, &per_slice, x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surface_interpolates_between_columns_and_clamps_beyond() {
        // Two cross-sections at x = 0 and 2, columns at y = -1 and 1; value = x + y.
        let columns = [[0.0, -1.0], [0.0, 1.0], [2.0, -1.0], [2.0, 1.0]];
        let v = [-1.0, 1.0, 1.0, 3.0];
        let s = Surface::new(&columns);
        let f = |c: usize| v[c];
        assert!((s.at(1.0, 0.5, &f) - 1.5).abs() < 1e-12);
        assert!((s.at(5.0, 0.0, &f) - 2.0).abs() < 1e-12);
        assert!((s.at(1.0, 7.0, &f) - 2.0).abs() < 1e-12);
    }
}
