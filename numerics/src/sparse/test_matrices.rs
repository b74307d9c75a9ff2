//! Matrices the sparse modules' tests share.

use super::csc::{Csc, Triplets};

/// A 3D-like SPD band matrix (a 27-point stencil of 3 x 3 blocks).
pub fn stencil(nx: usize, ny: usize, nz: usize) -> Csc {
    let id = |i: usize, j: usize, k: usize| (i * ny + j) * nz + k;
    let mut t = Triplets::new(3 * nx * ny * nz);
    for (i, j, k) in (0..nx).flat_map(|i| (0..ny).flat_map(move |j| (0..nz).map(move |k| (i, j, k)))) {
        for (di, dj, dk) in (-1i64..=1).flat_map(|a| (-1i64..=1).flat_map(move |b| (-1i64..=1).map(move |c| (a, b, c)))) {
            let (a, b, c) = (i as i64 + di, j as i64 + dj, k as i64 + dk);
            if a < 0 || b < 0 || c < 0 || a >= nx as i64 || b >= ny as i64 || c >= nz as i64 {
                continue;
            }
            for p in 0..3 {
                for q in 0..3 {
                    let v = if (di, dj, dk) == (0, 0, 0) && p == q { 30.0 } else { -0.1 * (1 + p + q) as f64 };
                    t.add(3 * id(i, j, k) + p, 3 * id(a as usize, b as usize, c as usize) + q, v);
                }
            }
        }
    }
    t.build().unwrap()
}

/// The entries of `a` as triplets, unknown `i` renumbered `to(i)`.
pub fn triplets_of(a: &Csc, to: &dyn Fn(usize) -> usize) -> Triplets {
    let n = a.ncols();
    let mut t = Triplets::new(n);
    let sym = a.symbolic();
    for j in 0..n {
        for p in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
            t.add(to(sym.row_idx()[p]), to(j), a.val()[p]);
        }
    }
    t
}
