//! What a continuum soil will cost, from its section and the track's support points alone:
//! the size guard that refuses a mesh the machine cannot hold before anything is built, and
//! the estimates `orchestrator check` prints.
//!
//! The one quantity that is not a count is the size of the Cholesky factor of the effective
//! stiffness. For these meshes (an embankment on a ground block, extruded along x: `S`
//! cross-sections of `n_s` nodes, `N = 3 S n_s` DOFs) it is, under minimum degree (and, near
//! enough, nested dissection),
//!
//! `nnz(L) ≈ 2.25 N (3 n_s)^0.70 S^0.34`,
//!
//! a least-squares fit to faer's symbolic factorisation of seven meshes from 4,200 to 750,000
//! DOFs (the `quick`, `default` and `paper-resolution` soils among them), all within 7%; and
//! ordered along the track, a band one cross-section wide, `nnz(L) ≈ 1.14 N 3 n_s` (the
//! paper-size mesh and one of 1 m elements with its section: 1.14 and 1.13, measured).
//! Minimum degree does better across the section (the exponent 0.70) and worse along a longer
//! mesh (0.34): on the paper-size mesh (S = 301) the band is the smaller.
//!
//! The memory follows the order in which the setup holds things ([`super::Continuum::new`]):
//! the element triplets until the matrices are built; then the step factor (f64, or f32 with
//! `factor_precision = "single"`) beside the matrices, with the interface condensation's
//! columns while they are solved; then the dropped-panel step factor; and the static factor.
//! In f64 the whole step factor stays (block solves use it); in f32 only its dropped panels
//! stay, freed before the static factor is made.

use super::mesh::MeshCounts;
use super::condensation::response_block;
use super::section::{ContinuumSection, InterfaceCondensation, Ordering};
use tttz_numerics::sparse::Precision;

/// Bytes of one assembly triplet (row, column, value).
const TRIPLET: f64 = 24.0;
/// Flops per second of the numeric factorisation and of the block solves on this class of
/// machine (2 cores; the default soil's 3.1e10-flop factorisation took 3.5 s, measured).
const FACTOR_RATE: f64 = 0.9e10;
const SOLVE_RATE: f64 = 1.5e10;
/// The fraction of the step factor's entries its dropped panels keep at the default drop
/// tolerance (1e-8; the default mesh: 26%), with the padding of their 8-wide rows.
const PANEL_FRACTION: f64 = 0.35;

/// The estimate; counts as f64 (a typo may ask for more than usize holds).
#[derive(Debug, Clone, Copy)]
pub struct SizeEstimate {
    pub counts: MeshCounts,
    pub dofs: f64,
    /// Entries of one Cholesky factor.
    pub factor_entries: f64,
    /// Support points on the mesh (the columns of the interface condensation).
    pub support_points: f64,
    /// Peak resident memory, bytes (the larger of the setup's and the time stepping's), and
    /// its parts.
    pub memory_bytes: f64,
    pub assembly_bytes: f64,
    pub factor_bytes: f64,
    pub condensation_bytes: f64,
    /// Setup time, s: two factorisations (the step's and the static start's) and, with the
    /// condensation, one block solve per support point.
    pub setup_seconds: f64,
}

/// Entries of the Cholesky factor of a mesh's stiffness under `ordering` (module docs).
pub fn factor_entries(c: &MeshCounts, ordering: Ordering) -> f64 {
    let n = 3.0 * c.nodes;
    match ordering {
        Ordering::AlongTrack => 1.14 * n * 3.0 * c.nodes_per_slice,
        Ordering::MinimumDegree | Ordering::NestedDissection => 2.25 * n * (3.0 * c.nodes_per_slice).powf(0.70) * c.slices.powf(0.34),
    }
}

impl SizeEstimate {
    /// The soil of `section` under `support_points` of the track on its mesh, `voids` of them
    /// without support (a study's voids: the base system's factors with their springs removed).
    pub fn new(section: &ContinuumSection, support_points: usize, voids: usize) -> Self {
        let counts = section.geometry.counts();
        let dofs = 3.0 * counts.nodes;
        let elements = counts.elements;
        let nnz_l = factor_entries(&counts, section.ordering);
        let m = support_points as f64;
        // K (576 a hexahedron) and M (24) as triplets, until the matrices are built; then the
        // sparse matrices of about 72 entries a DOF (K, M, C, the effective stiffness, and K
        // again with u32 indices for the increment load) and per element its stress operator
        // (6 x 24) and connectivity, for good.
        let triplets = TRIPLET * 600.0 * elements;
        let matrices = 4.6 * 16.0 * 72.0 * dofs + (6.0 * 24.0 * 8.0 + 80.0) * elements + 24.0 * counts.nodes;
        let assembly_bytes = triplets + matrices;
        // A factor: values and about 10% of indices.
        let single = section.factor_precision == Precision::Single;
        let factor = if single { 4.4 } else { 8.8 } * nnz_l;
        // The step solves' f32 factors: f64 factors with single-precision steps keep the whole
        // factor rounded, and the dropped panels made from it; f32 factors their dropped panels.
        let single_steps = section.step_precision == Precision::Single;
        let dropping = section.factor_drop_tolerance > 0.0 && single_steps;
        let rounded = if single_steps && !single { 4.0 * nnz_l } else { 0.0 };
        let panels = rounded + if dropping { 4.0 * PANEL_FRACTION * nnz_l } else { 0.0 };
        // Full: Z_E in f64 while it is built (with its increment loads) and in f32 after, and
        // the m x m interface matrices. Response: the blocks of columns being solved (the
        // solution, its right-hand side and the refinement's residual) and `S`.
        let (z_build, z_kept) = match section.interface_condensation {
            InterfaceCondensation::Full => (dofs * m * 20.0 + 3.0 * 8.0 * m * m, dofs * m * 4.0 + 3.0 * 8.0 * m * m),
            InterfaceCondensation::Response => (24.0 * dofs * response_block(dofs as usize, m as usize) as f64 + 3.0 * 8.0 * m * m, 8.0 * m * m),
            InterfaceCondensation::Off => (0.0, 0.0),
        };
        let condensation_bytes = z_build;
        // A study keeps its setup (`setup_cache`): the static factor is made in the setup,
        // beside the step factor (in f32: after the step factor's values are written and freed).
        let kept_static = section.setup_cache.is_some() && !single;
        let step_factor_bytes = factor + panels;
        let setup_peak = (triplets + matrices).max(matrices + factor + z_build + if kept_static { factor } else { 0.0 });
        let run_peak = if single && (dropping || section.idle_factor_on_disk) {
            // The whole step factor is freed once its panels are built, or waits on disk while
            // the static one is in use (`idle_factor_on_disk`); then the static one.
            matrices + z_kept + (factor + panels).max(panels + factor)
        } else if single {
            // Both whole f32 factors at once.
            matrices + z_kept + 2.0 * factor
        } else {
            matrices + z_kept + step_factor_bytes + factor
        };
        let factor_bytes = if single { factor + panels } else { step_factor_bytes + factor };
        // Voids: the base system's stiffness with their springs put back (the static factor's
        // matrix) and, with f32 factors, its effective stiffness too (the refined solves'
        // residuals), held for the whole run, and per factor the Woodbury columns `Y C⁻¹`, n x r
        // in f64 (`tttz_numerics::sparse::spring_removal`). Measured on the paper-size mesh: a
        // passage with 10 / 18 voids peaked 1.92 / 1.98 GB above the one without.
        let voids_bytes = if voids > 0 { (if single { 2.0 } else { 1.0 }) * 16.0 * 72.0 * dofs + 2.0 * 8.0 * dofs * voids as f64 } else { 0.0 };
        let b = nnz_l / dofs.max(1.0);
        let factor_seconds = 1.1 * dofs * b * b / FACTOR_RATE;
        let condensation_seconds = if section.interface_condensation.is_on() { 4.0 * m * nnz_l / SOLVE_RATE } else { 0.0 };
        SizeEstimate {
            counts,
            dofs,
            factor_entries: nnz_l,
            support_points: m,
            memory_bytes: setup_peak.max(run_peak) + voids_bytes + tttz_node::section::PROCESS_BYTES as f64,
            assembly_bytes,
            factor_bytes,
            condensation_bytes,
            setup_seconds: 2.0 * factor_seconds + condensation_seconds + 2e-5 * elements,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuum::mesh::{Geometry, Mesh};
    use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
    use tttz_numerics::sparse::Triplets;

    /// The mesh's stiffness pattern (3 x 3 blocks per node pair).
    fn pattern(mesh: &Mesh) -> tttz_numerics::sparse::Csc {
        let n = 3 * mesh.nodes.len();
        let mut k = Triplets::new(n);
        for e in &mesh.elements {
            for &a in e {
                for &b in e {
                    for (i, j) in (0..3).flat_map(|i| (0..3).map(move |j| (i, j))) {
                        k.add(3 * a + i, 3 * b + j, 1.0);
                    }
                }
            }
        }
        k.build().unwrap()
    }

    /// Entries of faer's symbolic factor of `a` under `order` (`order[new] = old`), or
    /// approximate minimum degree.
    fn symbolic(a: &tttz_numerics::sparse::Csc, order: Option<&[usize]>) -> f64 {
        let inverse: Vec<usize>;
        let ordering = match order {
            Some(fwd) => {
                let mut inv = vec![0; fwd.len()];
                fwd.iter().enumerate().for_each(|(new, &old)| inv[old] = new);
                inverse = inv;
                SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(fwd, &inverse, fwd.len()))
            }
            None => SymmetricOrdering::Amd,
        };
        factorize_symbolic_cholesky(a.symbolic(), faer::Side::Lower, ordering, Default::default()).unwrap().len_val() as f64
    }

    fn symbolic_entries(g: &Geometry) -> f64 {
        symbolic(&pattern(&Mesh::new(g)), None)
    }

    /// The orderings on the paper-size section (`TTTZ_ELEMENT_X`, m along x: 0.2 is the
    /// paper-size mesh, 1.0 a fifth of it) against the estimates: minimum degree 2.77e9,
    /// nested dissection 2.58e9, along the track 2.13e9 entries at 0.2 m (measured; 25 s, 6 GB).
    /// Run: `TTTZ_ELEMENT_X=0.2 cargo test --release -p soil-node --lib orderings_of_the_paper_size_section -- --ignored --nocapture`.
    #[test]
    #[ignore = "a measurement: minutes and gigabytes at the paper's size"]
    fn orderings_of_the_paper_size_section() {
        let element_x: f64 = std::env::var("TTTZ_ELEMENT_X").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
        let g = Geometry { x_min: -10.0, x_max: 50.0, element_x, elements_across: 18, layer_elements: [4, 6, 6], ground_depth: 8.0, ground_elements: 16, ground_side_elements: 6, ..Default::default() };
        let mesh = Mesh::new(&g);
        let a = pattern(&mesh);
        let coordinates: Vec<[f64; 3]> = (0..a.nrows()).map(|i| mesh.nodes[i / 3]).collect();
        let nd = tttz_numerics::sparse::ordering::nested_dissection(&a, &coordinates);
        let counts = g.counts();
        for (name, order, ordering) in [("minimum degree", None, Ordering::MinimumDegree), ("nested dissection", Some(nd), Ordering::NestedDissection), ("along the track", Some(mesh.along_track_order()), Ordering::AlongTrack)] {
            let (actual, estimate) = (symbolic(&a, order.as_deref()), factor_entries(&counts, ordering));
            println!("{} DOFs, {name}: {actual:.3e} factor entries (estimated {estimate:.3e})", a.nrows());
        }
    }

    #[test]
    fn factor_estimate_matches_the_symbolic_factorisation() {
        let quick = Geometry { x_min: -4.0, x_max: 34.0, element_x: 2.0, elements_across: 5, layer_elements: [1, 2, 2], ground_depth: 6.0, ground_elements: 3, ground_side_elements: 2, ..Default::default() };
        let default = Geometry { x_min: -10.0, x_max: 50.0, element_x: 1.0, elements_across: 9, layer_elements: [2, 3, 3], ground_depth: 8.0, ground_elements: 8, ..Default::default() };
        for (name, g) in [("quick", quick), ("default", default)] {
            let (estimate, actual) = (factor_entries(&g.counts(), Ordering::MinimumDegree), symbolic_entries(&g));
            println!("{name}: estimated {estimate:.3e} factor entries, symbolic {actual:.3e}");
            assert!((estimate / actual - 1.0).abs() < 0.12, "{name}: {estimate} vs {actual}");
        }
    }

    #[test]
    fn a_mesh_of_a_hundred_thousand_elements_across_is_estimated_without_building_it() {
        let mut s = ContinuumSection::default();
        s.geometry.elements_across = 100_000;
        let e = SizeEstimate::new(&s, 500, 0);
        assert!(e.dofs > 1e7 && e.memory_bytes > 1e13, "{e:?}");
    }

    /// A study's voids add the base system's two matrices and the Woodbury columns: on the
    /// paper-size mesh (`paper-resolution`'s section, f32 factors along the track) the
    /// estimate's increase is within 10% of the measured one (its default study at 340efff:
    /// the soil's peak 15.25 GB in passage 1 without voids, 17.17 / 17.23 GB in passages 2 and
    /// 3 with 10 / 18 open voids).
    #[test]
    fn voids_add_what_the_paper_size_study_measured() {
        let mut s = ContinuumSection::default();
        s.geometry = Geometry { x_min: -10.0, x_max: 50.0, element_x: 0.2, elements_across: 18, layer_elements: [4, 6, 6], ground_depth: 8.0, ground_elements: 16, ground_side_elements: 6, ..Default::default() };
        s.factor_precision = Precision::Single;
        s.ordering = Ordering::AlongTrack;
        s.interface_condensation = InterfaceCondensation::Response;
        let without = SizeEstimate::new(&s, 573, 0);
        assert_eq!(without.dofs, 750_393.0);
        for (voids, measured) in [(10, 17.174605824e9 - 15.251648512e9), (18, 17.227395072e9 - 15.251648512e9)] {
            let more = SizeEstimate::new(&s, 573, voids).memory_bytes - without.memory_bytes;
            println!("{voids} voids: {:.3} GB more by the estimate, {:.3} GB measured", more / 1e9, measured / 1e9);
            assert!((more / measured - 1.0).abs() < 0.1, "{voids} voids: {more} vs {measured}");
        }
    }
}
