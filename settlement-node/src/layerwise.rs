//! Layerwise summation of the plastic strain into settlement, paper Eq. 10a/11b:
//! S(x, y) = ∫ ε(x, y, z) dz ≈ Σ_j ε(x, y, z_j) h_j over the cells of a vertical column, and each
//! layer's share of it (the paper's S1–S4 split).
//!
//! The cells are the settlement model's sublayers: each belongs to one column (a surface point
//! (x, y)), has a height h_j (m) and a layer id. The column structure is built once
//! ([`Columns::new`]); the sums are then allocation-free loops over compressed column lists.

use serde::{Deserialize, Serialize};

/// One sublayer cell of the settlement model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Index of the column (surface point) the cell lies under.
    pub column: usize,
    /// Height h_j of the cell, m.
    pub height: f64,
    /// Layer id (0-based, e.g. surface layer, bed bottom, body, subsoil).
    pub layer: usize,
}

/// The cells grouped by column, for layerwise summation.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    n_cells: usize,
    n_layers: usize,
    /// Cells of column c are `order[start[c]..start[c + 1]]`.
    start: Vec<usize>,
    order: Vec<usize>,
    height: Vec<f64>,
    layer: Vec<usize>,
}

impl Columns {
    /// Groups `cells` (indexed as the strain vectors will be) by column. The number of columns is
    /// one more than the largest column index (columns without cells settle by 0); the number of
    /// layers is `n_layers`, or more if a cell names a larger layer id.
    pub fn new(cells: &[Cell], n_layers: usize) -> Self {
        let n_columns = cells.iter().map(|c| c.column + 1).max().unwrap_or(0);
        let n_layers = cells.iter().map(|c| c.layer + 1).max().unwrap_or(0).max(n_layers);
        let mut start = vec![0usize; n_columns + 1];
        for c in cells {
            start[c.column + 1] += 1;
        }
        for i in 0..n_columns {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut order = vec![0usize; cells.len()];
        for (i, c) in cells.iter().enumerate() {
            order[fill[c.column]] = i;
            fill[c.column] += 1;
        }
        Columns {
            n_cells: cells.len(),
            n_layers,
            start,
            order,
            height: cells.iter().map(|c| c.height).collect(),
            layer: cells.iter().map(|c| c.layer).collect(),
        }
    }

    /// Number of columns.
    pub fn n_columns(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// Number of layers.
    pub fn n_layers(&self) -> usize {
        self.n_layers
    }

    /// Height of cell `i`, m.
    pub fn cell_height(&self, i: usize) -> f64 {
        self.height[i]
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// The cell indices of column `c` (empty if there is no such column).
    pub fn cells_of(&self, c: usize) -> &[usize] {
        match (self.start.get(c), self.start.get(c + 1)) {
            (Some(&a), Some(&b)) => &self.order[a..b],
            _ => &[],
        }
    }

    /// Σ_j value_j h_j over the cells of column `c` (m, for a strain); a missing value counts as 0.
    fn column_sum(&self, c: usize, strain: &[f64]) -> f64 {
        self.cells_of(c)
            .iter()
            .map(|&i| strain.get(i).map_or(0.0, |e| e * self.height[i]))
            .sum()
    }

    /// Eq. 11b: settlement of each column (m) for a per-cell strain (fraction), into `out`
    /// (`out[c]` for c < min(out.len(), n_columns); a strain vector shorter than the cells
    /// counts the missing cells as 0).
    pub fn settlement_into(&self, strain: &[f64], out: &mut [f64]) {
        for (c, o) in out.iter_mut().enumerate().take(self.n_columns()) {
            *o = self.column_sum(c, strain);
        }
    }

    /// Eq. 11b: settlement of each column (m) for a per-cell strain (fraction).
    pub fn settlement(&self, strain: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.n_columns()];
        self.settlement_into(strain, &mut out);
        out
    }

    /// The largest column settlement (m) for a per-cell strain (fraction), 0 without columns;
    /// allocation-free. NaN if any column's sum is NaN.
    pub fn max_settlement(&self, strain: &[f64]) -> f64 {
        let mut max = 0.0f64;
        for c in 0..self.n_columns() {
            let s = self.column_sum(c, strain);
            if s.is_nan() {
                return f64::NAN;
            }
            max = max.max(s);
        }
        max
    }

    /// Each layer's share of each column's settlement, `[column][layer]`, m; the shares of a
    /// column sum to its [`Columns::settlement`].
    pub fn layer_settlement(&self, strain: &[f64]) -> Vec<Vec<f64>> {
        (0..self.n_columns())
            .map(|c| {
                let mut per_layer = vec![0.0; self.n_layers];
                for &i in self.cells_of(c) {
                    if let Some(e) = strain.get(i) {
                        per_layer[self.layer[i]] += e * self.height[i];
                    }
                }
                per_layer
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two columns; cells listed interleaved (as a mesh would give them), three layers.
    fn cells() -> Vec<Cell> {
        vec![
            Cell { column: 0, height: 0.2, layer: 0 },
            Cell { column: 1, height: 0.2, layer: 0 },
            Cell { column: 0, height: 0.5, layer: 1 },
            Cell { column: 1, height: 0.5, layer: 1 },
            Cell { column: 0, height: 0.5, layer: 1 },
            Cell { column: 1, height: 1.0, layer: 2 },
            Cell { column: 0, height: 1.0, layer: 2 },
        ]
    }

    #[test]
    fn settlement_is_strain_times_height_summed_per_column() {
        let cols = Columns::new(&cells(), 3);
        assert_eq!((cols.n_columns(), cols.n_layers(), cols.n_cells()), (2, 3, 7));
        let strain = [1e-3, 2e-3, 4e-4, 3e-4, 2e-4, 1e-4, 5e-4];
        let s = cols.settlement(&strain);
        let s0 = 1e-3 * 0.2 + 4e-4 * 0.5 + 2e-4 * 0.5 + 5e-4 * 1.0;
        let s1 = 2e-3 * 0.2 + 3e-4 * 0.5 + 1e-4 * 1.0;
        assert!((s[0] - s0).abs() < 1e-18 && (s[1] - s1).abs() < 1e-18, "{s:?}");
        assert!((cols.max_settlement(&strain) - s0.max(s1)).abs() < 1e-18);
    }

    #[test]
    fn layer_shares_sum_to_column_settlement() {
        let cols = Columns::new(&cells(), 3);
        let strain = [1e-3, 2e-3, 4e-4, 3e-4, 2e-4, 1e-4, 5e-4];
        let total = cols.settlement(&strain);
        let layers = cols.layer_settlement(&strain);
        assert_eq!(layers.len(), 2);
        for (c, shares) in layers.iter().enumerate() {
            assert_eq!(shares.len(), 3);
            assert!((shares.iter().sum::<f64>() - total[c]).abs() < 1e-18);
        }
        assert!((layers[0][1] - (4e-4 * 0.5 + 2e-4 * 0.5)).abs() < 1e-18);
        assert!((layers[1][2] - 1e-4).abs() < 1e-18);
    }

    #[test]
    fn uniform_strain_settles_by_strain_times_column_height() {
        let cols = Columns::new(&cells(), 3);
        let s = cols.settlement(&[2e-3; 7]);
        assert!((s[0] - 2e-3 * 2.2).abs() < 1e-15 && (s[1] - 2e-3 * 1.7).abs() < 1e-15);
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let empty = Columns::new(&[], 4);
        assert_eq!((empty.n_columns(), empty.n_layers()), (0, 4));
        assert!(empty.settlement(&[]).is_empty());
        assert_eq!(empty.max_settlement(&[]), 0.0);
        // Layer id beyond n_layers widens the layer count; a short strain vector counts as 0.
        let cols = Columns::new(&[Cell { column: 1, height: 1.0, layer: 5 }], 2);
        assert_eq!((cols.n_columns(), cols.n_layers()), (2, 6));
        assert_eq!(cols.settlement(&[]), vec![0.0, 0.0]);
        assert_eq!(cols.layer_settlement(&[1e-3])[1][5], 1e-3);
        assert!(cols.cells_of(7).is_empty());
    }
}
