//! A supernodal Cholesky factor re-blocked into panels of up to [`WIDTH`] columns, in f32, with
//! the rows of each panel whose entries are all negligible dropped.
//!
//! Why: the soil's step matrix `K + c0 M + c1 C` is dominated by its mass term at the soil's
//! time step (about 30 times the stiffness of a 1 m element of subgrade), so its inverse, and
//! its Cholesky factor with it, decay fast with the distance between DOFs (like
//! `exp(-r sqrt(c0 rho / E))`, a factor 1e-3 per metre in the subgrade). The exact factor of
//! an elongated mesh is dense over each cross-section, though: most of its entries couple DOFs
//! metres apart and are far below the f32 rounding the step's solve works at. A solve is bound
//! by the memory traffic of reading the factor twice, so dropping them saves what they cost.
//!
//! Each panel keeps its `w x w` lower triangle and the rows below it (in the panel's own
//! supernode and in the supernode's pattern) in which some entry exceeds `tolerance` times
//! that row's diagonal entry of `L`; a kept row stores its `WIDTH` entries side by side
//! (zero-padded), so both substitutions run over contiguous 8-wide rows. The error this makes
//! is measured where the factor is used (the soil's tests), not assumed.

/// Columns per panel.
pub const WIDTH: usize = 8;

/// The dropped-panel factor `L̃ ≈ L` of `P A Pᵀ = L Lᵀ`, with the permutation.
#[derive(Debug, Clone)]
pub struct PanelFactor {
    n: usize,
    /// `fwd[new] = old`, `inv[old] = new`.
    perm: Option<(Vec<usize>, Vec<usize>)>,
    /// Per panel: its first column, width, and the range of its kept rows.
    panels: Vec<Panel>,
    /// Per panel: the `w x w` lower triangle, row-major in a `WIDTH x WIDTH` block.
    diagonal: Vec<[f32; WIDTH * WIDTH]>,
    /// Per kept row: its index (in the permuted order) and its entries in the panel's columns.
    rows: Vec<u32>,
    values: Vec<[f32; WIDTH]>,
    /// Entries of the exact factor (lower part) and of this one, for reports.
    exact_entries: usize,
    x: Vec<f32>,
}

#[derive(Debug, Clone, Copy)]
struct Panel {
    start: u32,
    width: u32,
    rows: (u32, u32),
}

/// One supernode of an LLᵀ factor: its columns `start..start + ncols`, the row indices below
/// its diagonal block, and its values, column-major, `(ncols + pattern.len()) x ncols`.
pub struct Supernode<'a, T> {
    pub start: usize,
    pub ncols: usize,
    pub pattern: &'a [usize],
    pub values: &'a [T],
}

impl PanelFactor {
    /// From the supernodes of `P A Pᵀ = L Lᵀ` (in order), keeping the rows of each panel with
    /// an entry above `tolerance x` that row's diagonal of `L`.
    pub fn new<'a, T: Copy + Into<f64> + 'a>(
        n: usize,
        perm: Option<(Vec<usize>, Vec<usize>)>,
        supernodes: impl Iterator<Item = Supernode<'a, T>> + Clone,
        tolerance: f64,
    ) -> Self {
        // The diagonal of L first: the drop test of a row needs its own.
        let mut diag = vec![0.0f64; n];
        for s in supernodes.clone() {
            let nrows = s.ncols + s.pattern.len();
            for j in 0..s.ncols {
                diag[s.start + j] = s.values[j * nrows + j].into();
            }
        }
        let (mut panels, mut diagonal, mut rows, mut values) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut exact_entries = 0;
        for s in supernodes {
            let nrows = s.ncols + s.pattern.len();
            let at = |r: usize, c: usize| -> f64 { s.values[c * nrows + r].into() };
            // Row `r` of the supernode's block (r < ncols: a column of the supernode).
            let global = |r: usize| if r < s.ncols { s.start + r } else { s.pattern[r - s.ncols] };
            let mut c0 = 0;
            while c0 < s.ncols {
                let w = WIDTH.min(s.ncols - c0);
                let mut d = [0.0f32; WIDTH * WIDTH];
                for i in 0..w {
                    for k in 0..=i {
                        d[i * WIDTH + k] = at(c0 + i, c0 + k) as f32;
                    }
                }
                diagonal.push(d);
                let first = rows.len() as u32;
                for r in c0 + w..nrows {
                    let g = global(r);
                    exact_entries += w;
                    let limit = tolerance * diag[g].abs();
                    if (0..w).any(|k| at(r, c0 + k).abs() > limit) {
                        let mut v = [0.0f32; WIDTH];
                        for (k, vk) in v.iter_mut().enumerate().take(w) {
                            *vk = at(r, c0 + k) as f32;
                        }
                        rows.push(g as u32);
                        values.push(v);
                    }
                }
                exact_entries += w * (w + 1) / 2;
                panels.push(Panel { start: (s.start + c0) as u32, width: w as u32, rows: (first, rows.len() as u32) });
                c0 += w;
            }
        }
        PanelFactor { n, perm, panels, diagonal, rows, values, exact_entries, x: vec![0.0; n] }
    }

    /// Entries kept (the panels' triangles and kept rows, padding not counted).
    pub fn entries(&self) -> usize {
        let tri: usize = self.panels.iter().map(|p| (p.width * (p.width + 1) / 2) as usize).sum();
        let kept: usize = self.panels.iter().map(|p| (p.rows.1 - p.rows.0) as usize * p.width as usize).sum();
        tri + kept
    }

    /// Entries of the exact factor this one was made from.
    pub fn exact_entries(&self) -> usize {
        self.exact_entries
    }

    /// Bytes a solve reads (twice: forward and backward).
    pub fn bytes(&self) -> usize {
        self.values.len() * (4 * WIDTH + 4) + self.diagonal.len() * 4 * WIDTH * WIDTH
    }

    /// Overwrite `b` with `(L̃ L̃ᵀ)⁻¹ b`, in f32 arithmetic.
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n);
        let x = &mut self.x;
        match &self.perm {
            Some((fwd, _)) => x.iter_mut().zip(fwd).for_each(|(xi, &f)| *xi = b[f] as f32),
            None => x.iter_mut().zip(b.iter()).for_each(|(xi, &v)| *xi = v as f32),
        }
        forward(&self.panels, &self.diagonal, &self.rows, &self.values, x);
        backward(&self.panels, &self.diagonal, &self.rows, &self.values, x);
        match &self.perm {
            Some((_, inv)) => b.iter_mut().zip(inv).for_each(|(bi, &i)| *bi = x[i] as f64),
            None => b.iter_mut().zip(x.iter()).for_each(|(bi, &v)| *bi = v as f64),
        }
    }
}

/// `L̃ y = x`, in place.
fn forward(panels: &[Panel], diagonal: &[[f32; WIDTH * WIDTH]], rows: &[u32], values: &[[f32; WIDTH]], x: &mut [f32]) {
    for (p, d) in panels.iter().zip(diagonal) {
        let (c0, w) = (p.start as usize, p.width as usize);
        let mut y = [0.0f32; WIDTH];
        for i in 0..w {
            let mut s = x[c0 + i];
            for k in 0..i {
                s -= d[i * WIDTH + k] * y[k];
            }
            y[i] = s / d[i * WIDTH + i];
            x[c0 + i] = y[i];
        }
        let (a, b) = (p.rows.0 as usize, p.rows.1 as usize);
        for (&r, l) in rows[a..b].iter().zip(&values[a..b]) {
            let mut s = 0.0f32;
            for k in 0..WIDTH {
                s += l[k] * y[k];
            }
            x[r as usize] -= s;
        }
    }
}

/// `L̃ᵀ x = y`, in place.
fn backward(panels: &[Panel], diagonal: &[[f32; WIDTH * WIDTH]], rows: &[u32], values: &[[f32; WIDTH]], x: &mut [f32]) {
    for (p, d) in panels.iter().zip(diagonal).rev() {
        let (c0, w) = (p.start as usize, p.width as usize);
        let (a, b) = (p.rows.0 as usize, p.rows.1 as usize);
        let mut acc = [0.0f32; WIDTH];
        for (&r, l) in rows[a..b].iter().zip(&values[a..b]) {
            let xr = x[r as usize];
            for k in 0..WIDTH {
                acc[k] += l[k] * xr;
            }
        }
        for i in (0..w).rev() {
            let mut s = x[c0 + i] - acc[i];
            for k in i + 1..w {
                s -= d[k * WIDTH + i] * x[c0 + k];
            }
            x[c0 + i] = s / d[i * WIDTH + i];
        }
    }
}
