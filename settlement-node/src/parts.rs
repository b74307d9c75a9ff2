//! Graded Li-Selig layers: a soil element that several layers share (the wedge's sloped face
//! cuts through elements) settles as the sum of its layers' parts.
//!
//! The soil describes such elements by their layers' volume fractions
//! ([`tttz_protocol::MixedCell`]). Each part is a sublayer cell of the summation over depth
//! (Eq. 10a) with the element's column and stress history, its layer's Li-Selig model and the
//! element's height times the fraction: S = Σ_j Σ_l f_jl h_j ε_l(σ_j). Li-Selig's strain
//! depends on the layer, not on the cell's size, so a part's strain is its layer's at the
//! element's stress, and an element settles as the volume average of its layers, not as the
//! layer of its centroid (the staircase of whole elements along a sloped boundary). An element
//! in one layer is one part, exactly the ungraded cell.

use serde::{Deserialize, Serialize};
use tttz_protocol::Cells;

use crate::layerwise::Cell;

/// How the settlement takes an element's layer (`[settlement] cell_layers`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CellLayers {
    /// Each layer's part of an element the soil describes as mixed (its graded material
    /// assignment); the centroid's layer for the others.
    #[default]
    Graded,
    /// The centroid's layer for every element, the soil's fractions ignored (the model before
    /// the grading).
    Centroid,
}

/// The elements' parts, element after element (element e's are `start[e]..start[e + 1]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Parts {
    /// Per part: its column, height (m) and layer.
    pub cells: Vec<Cell>,
    /// Per part: the element it belongs to.
    pub element: Vec<usize>,
    start: Vec<usize>,
    heights: Vec<f64>,
}

impl Parts {
    /// The parts of `cells` (one per element and layer it holds); `Centroid` or a soil that
    /// sends no fractions gives one part per element. Errors say what is wrong with the soil's
    /// description.
    pub fn new(cells: &Cells, how: CellLayers) -> Result<Self, String> {
        let n = cells.heights.len();
        let mut mixed: Vec<Option<&tttz_protocol::MixedCell>> = vec![None; n];
        if how == CellLayers::Graded {
            for m in &cells.mixed {
                let e = m.cell as usize;
                let slot = mixed.get_mut(e).ok_or_else(|| format!("mixed cell {e} of {n} cells"))?;
                if slot.is_some() {
                    return Err(format!("cell {e} is listed twice as mixed"));
                }
                if m.layers.is_empty() || m.layers.len() != m.fractions.len() {
                    return Err(format!("mixed cell {e}: {} layers and {} fractions", m.layers.len(), m.fractions.len()));
                }
                if let Some(&l) = m.layers.iter().find(|&&l| l as usize >= cells.layers.len()) {
                    return Err(format!("mixed cell {e}: layer {l} has no name"));
                }
                if m.fractions.iter().any(|f| !(*f > 0.0 && *f <= 1.0)) || (m.fractions.iter().sum::<f64>() - 1.0).abs() > 1e-9 {
                    return Err(format!("mixed cell {e}: fractions {:?} are not positive with sum 1", m.fractions));
                }
                *slot = Some(m);
            }
        }
        let mut parts = Parts { cells: Vec::with_capacity(n), element: Vec::with_capacity(n), start: Vec::with_capacity(n + 1), heights: cells.heights.clone() };
        for e in 0..n {
            parts.start.push(parts.cells.len());
            let column = cells.column[e] as usize;
            match mixed[e] {
                None => parts.push(e, Cell { column, height: cells.heights[e], layer: cells.layer[e] as usize }),
                Some(m) => {
                    for (&l, &f) in m.layers.iter().zip(&m.fractions) {
                        parts.push(e, Cell { column, height: cells.heights[e] * f, layer: l as usize });
                    }
                }
            }
        }
        parts.start.push(parts.cells.len());
        Ok(parts)
    }

    fn push(&mut self, element: usize, cell: Cell) {
        self.cells.push(cell);
        self.element.push(element);
    }

    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// True if every element is one part (nothing graded).
    pub fn one_per_element(&self) -> bool {
        self.cells.len() == self.heights.len()
    }

    /// The parts of element `e`.
    pub fn of(&self, e: usize) -> std::ops::Range<usize> {
        self.start[e]..self.start[e + 1]
    }

    /// Each element's strain (fraction) from its parts': their mean weighted by height, so that
    /// the element's strain times its height is its settlement.
    pub fn element_strain(&self, part_strain: &[f64]) -> Vec<f64> {
        (0..self.heights.len())
            .map(|e| {
                let r = self.of(e);
                if r.len() == 1 {
                    return part_strain[r.start];
                }
                let h = self.heights[e];
                r.map(|p| part_strain[p] * self.cells[p].height).sum::<f64>() / if h > 0.0 { h } else { 1.0 }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tttz_protocol::MixedCell;

    fn cells() -> Cells {
        Cells {
            heights: vec![1.0, 2.0],
            layer: vec![0, 1],
            layers: vec!["gravel".into(), "body".into()],
            column: vec![0, 0],
            columns: vec![[0.0, 0.0]],
            mixed: vec![MixedCell { cell: 1, layers: vec![0, 1], fractions: vec![0.25, 0.75] }],
            ..Default::default()
        }
    }

    #[test]
    fn a_mixed_element_splits_its_height_by_the_fractions() {
        let p = Parts::new(&cells(), CellLayers::Graded).unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p.element, vec![0, 1, 1]);
        assert_eq!((p.cells[1].height, p.cells[1].layer), (0.5, 0));
        assert_eq!((p.cells[2].height, p.cells[2].layer), (1.5, 1));
        // Part strains 0.1 (gravel) and 0.2 (body): 0.5*0.1 + 1.5*0.2 = 0.35 over 2 m.
        let s = p.element_strain(&[0.3, 0.1, 0.2]);
        assert_eq!(s[0], 0.3);
        assert!((s[1] - 0.175).abs() < 1e-15);
        let c = Parts::new(&cells(), CellLayers::Centroid).unwrap();
        assert!(c.one_per_element());
        assert_eq!(c.cells[1], Cell { column: 0, height: 2.0, layer: 1 });
    }

    #[test]
    fn a_bad_description_is_refused() {
        let mut c = cells();
        c.mixed[0].fractions = vec![0.25, 0.7];
        assert!(Parts::new(&c, CellLayers::Graded).unwrap_err().contains("sum 1"));
        let mut c = cells();
        c.mixed[0].cell = 7;
        assert!(Parts::new(&c, CellLayers::Graded).unwrap_err().contains("mixed cell 7"));
        let mut c = cells();
        c.mixed[0].layers = vec![0, 9];
        assert!(Parts::new(&c, CellLayers::Graded).unwrap_err().contains("layer 9"));
        let mut c = cells();
        c.mixed.push(c.mixed[0].clone());
        assert!(Parts::new(&c, CellLayers::Graded).unwrap_err().contains("twice"));
    }
}
