//! Fill-reducing orderings for the sparse Cholesky factor.
//!
//! The soil mesh is a long extrusion along the track: approximate minimum degree leaves a factor
//! as wide as the cross-section band. Geometric nested dissection (George 1973; recursive
//! coordinate bisection with vertex separators taken from the matrix graph) splits along the
//! longest extent first, so the dense fronts are cross-sections only at the top levels.

use super::csc::Csc;

/// Leaves smaller than this are ordered as they come.
const LEAF: usize = 48;

/// A nested-dissection ordering of the symmetric matrix `a` whose unknown `i` sits at
/// `coordinates[i]`: `order[new] = old`.
pub fn nested_dissection(a: &Csc, coordinates: &[[f64; 3]]) -> Vec<usize> {
    let n = a.nrows();
    assert_eq!(coordinates.len(), n, "one coordinate per unknown");
    let sym = a.symbolic();
    let (col_ptr, row_idx) = (sym.col_ptr(), sym.row_idx());
    let neighbours = |i: usize| &row_idx[col_ptr[i]..col_ptr[i + 1]];
    // side[i]: 0 = not in the current set, 1 = left half, 2 = right half.
    let mut side = vec![0u8; n];
    let mut order = Vec::with_capacity(n);
    let mut stack: Vec<Task> = vec![Task::Split((0..n).collect())];
    while let Some(task) = stack.pop() {
        let mut set = match task {
            Task::Emit(s) => {
                order.extend(s);
                continue;
            }
            Task::Split(s) => s,
        };
        if set.len() <= LEAF {
            order.extend(set);
            continue;
        }
        // Widest axis of the set.
        let axis = (0..3)
            .max_by(|&p, &q| {
                let extent = |k: usize| {
                    let (lo, hi) = set.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &i| (lo.min(coordinates[i][k]), hi.max(coordinates[i][k])));
                    hi - lo
                };
                extent(p).total_cmp(&extent(q))
            })
            .expect("three axes");
        set.sort_by(|&p, &q| coordinates[p][axis].total_cmp(&coordinates[q][axis]).then(p.cmp(&q)));
        // Split at the median, moved to the nearest change of coordinate within a quarter of the
        // set, so that a mesh plane is not cut through.
        let mid = set.len() / 2;
        let c = |k: usize| coordinates[set[k]][axis];
        let quarter = set.len() / 4;
        let split = (0..=quarter)
            .flat_map(|d| [mid + d, mid.saturating_sub(d)])
            .find(|&k| k > 0 && k < set.len() && c(k) > c(k - 1) + 1e-12)
            .unwrap_or(mid);
        for (k, &i) in set.iter().enumerate() {
            side[i] = if k < split { 1 } else { 2 };
        }
        // Vertex separator: the right-half unknowns touching the left half.
        let (mut left, mut right, mut separator) = (Vec::new(), Vec::new(), Vec::new());
        for &i in &set {
            if side[i] == 1 {
                left.push(i);
            } else if neighbours(i).iter().any(|&j| side[j] == 1) {
                separator.push(i);
            } else {
                right.push(i);
            }
        }
        for &i in &set {
            side[i] = 0;
        }
        if left.is_empty() || right.is_empty() {
            order.extend(left);
            order.extend(right);
            order.extend(separator);
            continue;
        }
        // Processed last-in first-out: left, then right, then the separator.
        stack.push(Task::Emit(separator));
        stack.push(Task::Split(right));
        stack.push(Task::Split(left));
    }
    order
}

enum Task {
    Split(Vec<usize>),
    Emit(Vec<usize>),
}

/// A reverse Cuthill-McKee ordering of the symmetric matrix `a` (`order[new] = old`): a
/// breadth-first search from a pseudo-peripheral unknown (George and Liu 1981, section 4.3),
/// neighbours by increasing degree, reversed. It keeps a banded matrix's factor inside a
/// narrow envelope, which [`super::envelope`] solves with contiguous loops.
pub fn reverse_cuthill_mckee(a: &Csc) -> Vec<usize> {
    let n = a.nrows();
    let sym = a.symbolic();
    let (col_ptr, row_idx) = (sym.col_ptr(), sym.row_idx());
    let neighbours = |i: usize| row_idx[col_ptr[i]..col_ptr[i + 1]].iter().copied().filter(move |&j| j != i);
    let degree: Vec<usize> = (0..n).map(|i| neighbours(i).count()).collect();
    let mut visited = vec![false; n];
    let mut order = Vec::with_capacity(n);
    // Breadth-first levels from `root` over the unvisited part, without marking it.
    let levels = |root: usize, visited: &[bool]| -> Vec<Vec<usize>> {
        let mut seen = visited.to_vec();
        seen[root] = true;
        let mut levels = vec![vec![root]];
        loop {
            let mut next = Vec::new();
            for &i in levels.last().unwrap() {
                for j in neighbours(i) {
                    if !seen[j] {
                        seen[j] = true;
                        next.push(j);
                    }
                }
            }
            if next.is_empty() {
                return levels;
            }
            levels.push(next);
        }
    };
    while order.len() < n {
        let start = (0..n).filter(|&i| !visited[i]).min_by_key(|&i| degree[i]).expect("an unvisited unknown");
        // Pseudo-peripheral root: move to a least-degree unknown of the last level while the
        // eccentricity grows.
        let mut root = start;
        let mut depth = levels(root, &visited).len();
        for _ in 0..8 {
            let last = levels(root, &visited).pop().unwrap();
            let candidate = *last.iter().min_by_key(|&&i| degree[i]).unwrap();
            let d = levels(candidate, &visited).len();
            if d <= depth {
                break;
            }
            (root, depth) = (candidate, d);
        }
        let first = order.len();
        visited[root] = true;
        order.push(root);
        let mut head = first;
        while head < order.len() {
            let i = order[head];
            head += 1;
            let mut next: Vec<usize> = neighbours(i).filter(|&j| !visited[j]).collect();
            next.sort_by_key(|&j| degree[j]);
            for j in next {
                visited[j] = true;
                order.push(j);
            }
        }
    }
    order.reverse();
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::{Cholesky, Triplets};

    /// A 3D grid Laplacian: the ordering is a permutation, and on a cube (where a band is a
    /// poor ordering) its Cholesky factor has less fill than the natural, banded order's.
    #[test]
    fn nested_dissection_is_a_permutation_and_reduces_fill_on_a_cube() {
        let (nx, ny, nz) = (12, 12, 12);
        let id = |i: usize, j: usize, k: usize| (i * ny + j) * nz + k;
        let n = nx * ny * nz;
        let mut t = Triplets::new(n);
        let mut coords = vec![[0.0; 3]; n];
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    let p = id(i, j, k);
                    coords[p] = [i as f64, j as f64, k as f64];
                    t.add(p, p, 1.0);
                    if i + 1 < nx { t.add_spring(p, Some(id(i + 1, j, k)), 1.0); }
                    if j + 1 < ny { t.add_spring(p, Some(id(i, j + 1, k)), 1.0); }
                    if k + 1 < nz { t.add_spring(p, Some(id(i, j, k + 1)), 1.0); }
                }
            }
        }
        let a = t.build().unwrap();
        let order = nested_dissection(&a, &coords);
        let mut seen = vec![false; n];
        for &o in &order {
            assert!(!seen[o]);
            seen[o] = true;
        }
        assert_eq!(order.len(), n);
        let natural: Vec<usize> = (0..n).collect();
        let fill_nd = Cholesky::with_ordering(&a, "grid", Some(&order)).unwrap().factor_nonzeros();
        let fill_band = Cholesky::with_ordering(&a, "grid", Some(&natural)).unwrap().factor_nonzeros();
        println!("12^3 grid: factor nonzeros {fill_nd} with nested dissection, {fill_band} in natural order");
        assert!(fill_nd < fill_band * 3 / 4, "nested dissection {fill_nd} vs natural {fill_band}");
    }
}
