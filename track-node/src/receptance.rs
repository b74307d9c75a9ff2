//! The rails' receptance to wheel loads within one vehicle-track step: how the track's outputs
//! (the rail deflection under every wheel, the baseplate's at every support point, and their
//! velocities) change with the wheel-rail forces, so that a trial which changes only those
//! forces is answered without a solve.
//!
//! Why: the wheel-rail contact iterates the forces of one step, 2-4 times on the default
//! passage, and each iteration was one track solve. The track is linear, and in a step its
//! right-hand side depends on the forces only through `Σ_j f_j N_j(x_j)` (the rails' Hermite
//! shape functions at the wheels), so
//!
//! `u(f) = u(f_0) + Σ_j (f_j - f_0j) K_eff⁻¹ N_j`,  `v(f) = v(f_0) + (dv1/du1) (u(f) - u(f_0))`
//!
//! exactly (Newmark's velocity is affine in the new displacement). `K_eff⁻¹ N_j` is a
//! combination of the responses to a unit load at the four rail DOFs under wheel `j`; each of
//! those columns is solved once, the first time a wheel stands on it, and only the rows the
//! outputs read are kept (every rail DOF and every support point), and of those only the
//! entries above [`DROP`] of the column's largest: the step matrix is mass-dominated
//! (`M / (beta dt²)`), so a unit load's response dies out within a few metres of the rail.
//! The trial whose forces the contact accepts is then solved in full once, to give the state
//! its exact value ([`crate::slab_track`]).
//!
//! The lateral rails (a spatial train's lateral forces and roll moments) take the same
//! superposition in [`LateralReceptance`]: their system has no soil input, so every trial of a
//! step after its first differs from it only by those loads. Their columns are kept over the
//! whole lateral state (a few metres of one rail), so the accepted trial's state is the solved
//! one plus the columns' sum, without a solve: each contact iteration after a step's first
//! solved the lateral rails in full before (a quarter of a spatial trial's track time).

use tttz_numerics::sparse::{SparseNewmark, State};

use crate::assembly::SupportPoint;
use crate::mesh::Beam;

/// Entries of a column below this fraction of its largest are dropped: far below the rounding
/// of a solve (the change they leave out is 1e-14 of the change of the outputs).
pub const DROP: f64 = 1e-14;

/// One column `K_eff⁻¹ e_d`: its rail rows and its support points, each as (index, value)
/// of the entries kept, m per N.
struct Column {
    rails: Vec<(u32, f64)>,
    supports: Vec<(u32, f64)>,
}

/// The columns `K_eff⁻¹ e_d` of the rail DOFs `d`, restricted to the rows the outputs read.
pub struct Receptance {
    /// The first DOF and DOF count of each rail (contiguous: `Beam::dof`).
    rails: [(usize, usize); 2],
    /// Per rail DOF (rail 0's, then rail 1's): its column, once solved: the displacement of
    /// the rail DOFs (same order) and `Σ w u` of the support points.
    columns: Vec<Option<Column>>,
    supports: usize,
    /// `dv1/du1` of the factorised step, 1/s.
    velocity_per_displacement: f64,
    /// Columns solved so far.
    solved: usize,
    /// Scratch: the change of the displacement outputs (rails' then supports').
    delta: Vec<f64>,
}

impl Receptance {
    pub fn new(rails: &[Beam; 2], supports: usize, newmark: &SparseNewmark) -> Self {
        let span = |b: &Beam| (b.first_dof, b.xs.len() * b.dofs_per_node);
        let rails = [span(&rails[0]), span(&rails[1])];
        let n = rails[0].1 + rails[1].1;
        Receptance {
            rails,
            columns: (0..n).map(|_| None).collect(),
            supports,
            velocity_per_displacement: newmark.coefficients().velocity_per_displacement(),
            solved: 0,
            delta: vec![0.0; n + supports],
        }
    }

    /// Entries kept in the columns solved so far.
    pub fn entries(&self) -> usize {
        self.columns.iter().flatten().map(|c| c.rails.len() + c.supports.len()).sum()
    }

    /// Columns solved so far (one track solve each).
    pub fn solved(&self) -> usize {
        self.solved
    }

    /// Index of a rail DOF among the rails' DOFs.
    fn rail_index(&self, dof: usize) -> usize {
        let [(a, na), (b, nb)] = self.rails;
        if (a..a + na).contains(&dof) {
            dof - a
        } else {
            assert!((b..b + nb).contains(&dof), "DOF {dof} is not a rail DOF");
            na + dof - b
        }
    }

    /// The column of rail DOF `dof`, solved if it is not yet.
    fn column(&mut self, dof: usize, newmark: &mut SparseNewmark, supports: &[SupportPoint]) -> usize {
        let k = self.rail_index(dof);
        if self.columns[k].is_none() {
            let mut e = vec![0.0; newmark.dofs()];
            e[dof] = 1.0;
            newmark.solve_effective(&mut e);
            let [(a, na), (b, nb)] = self.rails;
            let rail: Vec<f64> = e[a..a + na].iter().chain(&e[b..b + nb]).copied().collect();
            let support: Vec<f64> = supports.iter().map(|p| p.weights.iter().map(|&(d, w)| w * e[d]).sum::<f64>()).collect();
            let largest = rail.iter().chain(&support).fold(0.0f64, |m, v| m.max(v.abs()));
            let keep = |v: &[f64]| v.iter().enumerate().filter(|(_, g)| g.abs() > DROP * largest).map(|(i, &g)| (i as u32, g)).collect();
            self.columns[k] = Some(Column { rails: keep(&rail), supports: keep(&support) });
            self.solved += 1;
        }
        k
    }

    /// Add to the outputs of the trial with forces `base` the change that the forces `forces`
    /// make: `rail_u`, `rail_v` under each wheel (wheel `j` on rail `j % 2`, interpolation
    /// `wheels[j]`: `(dof, weight)`), `track_u`, `track_v` at each support point.
    #[allow(clippy::too_many_arguments)]
    pub fn add_change(
        &mut self,
        wheels: &[Vec<(usize, f64)>],
        base: &[f64],
        forces: &[f64],
        newmark: &mut SparseNewmark,
        supports: &[SupportPoint],
        rail_u: &mut [f64],
        rail_v: &mut [f64],
        track_u: &mut [f64],
        track_v: &mut [f64],
    ) {
        let ns = self.supports;
        let rails = self.rails[0].1 + self.rails[1].1;
        let mut delta = std::mem::take(&mut self.delta);
        delta.iter_mut().for_each(|d| *d = 0.0);
        for (j, w) in wheels.iter().enumerate() {
            let df = forces[j] - base[j];
            if df == 0.0 {
                continue;
            }
            for &(dof, c) in w {
                let k = self.column(dof, newmark, supports);
                let column = self.columns[k].as_ref().expect("just solved");
                let scale = c * df;
                let (rail_delta, support_delta) = delta.split_at_mut(rails);
                for &(i, g) in &column.rails {
                    rail_delta[i as usize] += scale * g;
                }
                for &(i, g) in &column.supports {
                    support_delta[i as usize] += scale * g;
                }
            }
        }
        let (rail_delta, support_delta) = delta.split_at(rails);
        let vpd = self.velocity_per_displacement;
        for (i, w) in wheels.iter().enumerate() {
            let du: f64 = w.iter().map(|&(dof, c)| c * rail_delta[self.rail_index(dof)]).sum();
            rail_u[i] += du;
            rail_v[i] += vpd * du;
        }
        for s in 0..ns {
            track_u[s] += support_delta[s];
            track_v[s] += vpd * support_delta[s];
        }
        self.delta = delta;
    }
}

/// The lateral rails' columns `K_eff⁻¹ e_d` over their whole state, for the DOFs the wheels
/// load, each kept as the run of DOFs from its first to its last entry above [`DROP`] of its
/// largest (the lateral DOFs are numbered node by node along each rail, and the step matrix is
/// mass-dominated, so a column is a few metres of one rail).
pub struct LateralReceptance {
    /// Per lateral DOF: its column's first DOF and values, once solved.
    columns: Vec<Option<(usize, Vec<f64>)>>,
    /// Newmark's `du1 -> da1` (`1 / (beta dt²)`) and `du1 -> dv1` of the factorised step, 1/s², 1/s.
    acceleration_per_displacement: f64,
    velocity_per_displacement: f64,
    solved: usize,
}

impl LateralReceptance {
    pub fn new(newmark: &SparseNewmark) -> Self {
        let k = newmark.coefficients();
        LateralReceptance { columns: (0..newmark.dofs()).map(|_| None).collect(), acceleration_per_displacement: k.c0, velocity_per_displacement: k.velocity_per_displacement(), solved: 0 }
    }

    /// Columns solved so far (one lateral solve each).
    pub fn solved(&self) -> usize {
        self.solved
    }

    /// Entries kept in the columns solved so far.
    pub fn entries(&self) -> usize {
        self.columns.iter().flatten().map(|c| c.1.len()).sum()
    }

    pub fn velocity_per_displacement(&self) -> f64 {
        self.velocity_per_displacement
    }

    /// The column of `dof`, solved if it is not yet.
    fn column(&mut self, dof: usize, newmark: &mut SparseNewmark) -> &(usize, Vec<f64>) {
        if self.columns[dof].is_none() {
            let mut e = vec![0.0; newmark.dofs()];
            e[dof] = 1.0;
            newmark.solve_effective(&mut e);
            let largest = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let kept = |v: &f64| v.abs() > DROP * largest;
            let first = e.iter().position(kept).unwrap_or(dof);
            let end = e.iter().rposition(kept).map_or(first, |i| i + 1);
            self.columns[dof] = Some((first, e[first..end].to_vec()));
            self.solved += 1;
        }
        self.columns[dof].as_ref().expect("just solved")
    }

    /// The change of the displacement read by the weights `at` (`(DOF, weight)`) that the load
    /// change `load` (`(DOF, N or N m)`) makes within the step.
    pub fn displacement_change(&mut self, newmark: &mut SparseNewmark, load: &[(usize, f64)], at: &[(usize, f64)]) -> f64 {
        let (Some(lo), Some(hi)) = (at.iter().map(|a| a.0).min(), at.iter().map(|a| a.0).max()) else { return 0.0 };
        let mut change = 0.0;
        for &(dof, f) in load {
            let (first, values) = self.column(dof, newmark);
            // Most wheels are metres from most loads: their columns do not reach them.
            if hi < *first || lo >= first + values.len() {
                continue;
            }
            for &(i, w) in at {
                if let Some(g) = i.checked_sub(*first).and_then(|k| values.get(k)) {
                    change += f * w * g;
                }
            }
        }
        change
    }

    /// Add to the step's trial `state` the change the load change `load` makes: the
    /// displacement's, and the velocity's and acceleration's, which Newmark's update makes
    /// affine in it.
    pub fn add_to_state(&mut self, newmark: &mut SparseNewmark, load: &[(usize, f64)], state: &mut State) {
        let (ca, cv) = (self.acceleration_per_displacement, self.velocity_per_displacement);
        for &(dof, f) in load {
            let (first, values) = self.column(dof, newmark);
            let range = *first..*first + values.len();
            for (((u, v), a), g) in state.u[range.clone()].iter_mut().zip(&mut state.v[range.clone()]).zip(&mut state.a[range]).zip(values) {
                let du = f * g;
                *u += du;
                *v += cv * du;
                *a += ca * du;
            }
        }
    }
}
