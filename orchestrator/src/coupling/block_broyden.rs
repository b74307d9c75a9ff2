//! Block Broyden: a quasi-Newton iteration whose inverse Jacobian is block-diagonal, one small
//! dense block per wheel-rail contact, learned by Broyden's second ("bad") update (Broyden,
//! Math. Comp. 19 (1965) 577-593; the form of Eyert, J. Comput. Phys. 124 (1996) 271-285,
//! Eq. 4) and carried from one instant to the next.
//!
//! Why blocks: the stiff part of the wheel-rail coupling is local. A wheel's lateral creep force
//! acts on the rail head, whose torsion answers within one vehicle-track step, so one contact's
//! lateral force, vertical force and roll moment feed back on themselves with a Gauss-Seidel
//! gain of about -3, while two contacts 2.5 m apart hardly see each other within a step. A
//! block per contact (its entries in every port) captures the cross terms of that contact that
//! a scalar relaxation factor cannot, and costs a few 4x4 products. Carrying the blocks gives
//! the first iterate of an instant the last instant's approximate inverse Jacobian instead of
//! a Gauss-Seidel step that would diverge.
//!
//! Residual `r = H(x) - x`, iterate `x_{k+1} = x_k - G r_k` with `G ≈ (dr/dx)^-1` per block,
//! starting from `G = -omega I` (relaxed Gauss-Seidel). After each iteration
//! `G += (Δx - G Δr) Δrᵀ / (Δrᵀ Δr)`, also when the residual grew (a wheel lost contact, the
//! model was stale): the update corrects the block along the step it took. Resetting such a
//! block to `-omega I` instead is worse: where plain Gauss-Seidel diverges (the lateral gain of
//! -3) the reset block diverges again and keeps being reset.

use nalgebra::{DMatrix, DVector};

use super::Accelerator;

/// Residual changes below this fraction of the residual are round-off: no update.
const ROUND_OFF: f64 = 1e-13;

/// A block's step is at most this many times its residual. The contact's fixed-point gains are
/// negative (more force, more rail deflection, less penetration) or, for a wheel off the rail,
/// zero, so the exact step `(I - A)^-1 r` is at most `|r|` in size; a learned block that asks for
/// far more is stale (the contact changed), and its full step is what sends a wheel 1 MN into
/// the rail. The step is then shortened and the update corrects the block along it.
const STEP_LIMIT: f64 = 2.0;

/// After this many iterations of one instant without convergence the learned blocks are
/// dropped for a relaxed fixed-point step, `omega` halved at each restart (to `omega / 8`): a wheel that
/// loses and regains contact from iterate to iterate makes the residual non-smooth, and
/// secants across the kink mislead, while a small enough relaxation contracts (a gain of
/// -3 needs omega < 1/2). Seen twice in the default study's first thousands of steps
/// (relative residual 0.6 after 300 iterations at a wheel's lift-off).
const RESTART_AFTER: usize = 25;

/// Trust region about the instant's first iterate (the prediction from the last steps): a
/// block's iterate stays within this fraction of the larger of its own and the mean block's
/// size there (doubled at each restart). Within one vehicle-track step (0.2 ms) a wheel's
/// forces change by a few kN; a quasi-Newton step across a contact kink can instead land on the
/// flange branch of the contact, where a second, spurious fixed point exists (a wheel at
/// 1.87 MN pushing its rail aside, accepted in the spatial default study's third passage; the
/// records up to the step before were smooth at 70-80 kN). Not in the first two instants (the
/// static start and the first step), whose first iterates are no prediction. (Later found: the
/// blocks then held the wheels' positions too, and a learned block moved a wheel off its rail,
/// a spurious fixed point at 1.8 MN; positions now pass through the iteration,
/// `crate::wiring::iterated`. That may have been the 1.87 MN case too; the region stays.)
const TRUST_RADIUS: f64 = 0.5;

pub struct BlockBroyden {
    blocks: Vec<Vec<usize>>,
    inverse: Vec<DMatrix<f64>>,
    previous: Option<(Vec<f64>, Vec<f64>)>,
    omega0: f64,
    /// Iterations of the current instant.
    iteration: usize,
    /// The instant's first iterate and each block's trust radius about it.
    start: Vec<f64>,
    radius: Vec<f64>,
    /// Instants converged so far: the first two (the static start and the first step, whose
    /// predictions are poor) have no trust region.
    instants: usize,
}

impl BlockBroyden {
    /// `blocks`: the entries of each block (entries in no block take the plain fixed-point step).
    pub fn new(omega0: f64, blocks: Vec<Vec<usize>>) -> Self {
        let mut bb = BlockBroyden { blocks, inverse: Vec::new(), previous: None, omega0, iteration: 0, start: Vec::new(), radius: Vec::new(), instants: 0 };
        bb.reset(omega0);
        bb
    }

    fn reset(&mut self, omega: f64) {
        self.inverse = self.blocks.iter().map(|b| -omega * DMatrix::identity(b.len(), b.len())).collect();
        self.previous = None;
    }
}

impl Accelerator for BlockBroyden {
    fn begin(&mut self) {
        self.previous = None;
        self.iteration = 0;
    }

    fn next(&mut self, x: &[f64], x_tilde: &[f64], next: &mut [f64]) {
        self.iteration += 1;
        if self.iteration == 1 {
            self.start = x.to_vec();
            let sizes: Vec<f64> = self.blocks.iter().map(|b| b.iter().map(|&i| x[i] * x[i]).sum::<f64>().sqrt()).collect();
            let mean = sizes.iter().sum::<f64>() / sizes.len().max(1) as f64;
            let trusted = if self.instants >= 2 { TRUST_RADIUS } else { 0.0 };
            self.radius = sizes.iter().map(|&n| trusted * n.max(mean)).collect();
        }
        if self.iteration % RESTART_AFTER == 0 {
            let restarts = (self.iteration / RESTART_AFTER) as i32;
            // Halved, to an eighth at most: a relaxation of omega0 / 8 contracts for gains down to
            // -15, and halving on and on (2^-12 after 300 iterations) only crawls: the spatial
            // default study's 13th passage stalled so at a relative residual of 5.5e-4.
            self.reset(self.omega0 * 0.5f64.powi(restarts.min(3)));
            self.radius.iter_mut().for_each(|r| *r *= 2.0);
        }
        let r: Vec<f64> = x_tilde.iter().zip(x).map(|(b, a)| b - a).collect();
        next.copy_from_slice(x_tilde);
        for (b, (block, g)) in self.blocks.iter().zip(self.inverse.iter_mut()).enumerate() {
            let rb = DVector::from_iterator(block.len(), block.iter().map(|&i| r[i]));
            if let Some((x_prev, r_prev)) = &self.previous {
                let dx = DVector::from_iterator(block.len(), block.iter().map(|&i| x[i] - x_prev[i]));
                let dr = DVector::from_iterator(block.len(), block.iter().map(|&i| r[i] - r_prev[i]));
                let prev_norm = block.iter().map(|&i| r_prev[i] * r_prev[i]).sum::<f64>().sqrt();
                let dr2 = dr.norm_squared();
                if dr2.sqrt() > ROUND_OFF * prev_norm.max(rb.norm()) && dr2 > 0.0 {
                    let correction = (&dx - &*g * &dr) / dr2;
                    *g += correction * dr.transpose();
                }
            }
            let mut step = &*g * &rb;
            let (size, limit) = (step.norm(), STEP_LIMIT * rb.norm());
            if size > limit {
                step *= limit / size;
            }
            for (k, &i) in block.iter().enumerate() {
                next[i] = x[i] - step[k];
            }
            // Back into the trust region (none at rest: a zero start has a zero radius).
            let radius = self.radius[b];
            let away = block.iter().map(|&i| (next[i] - self.start[i]).powi(2)).sum::<f64>().sqrt();
            if radius > 0.0 && away > radius {
                for &i in block {
                    next[i] = self.start[i] + (next[i] - self.start[i]) * radius / away;
                }
            }
        }
        self.previous = Some((x.to_vec(), r));
    }

    fn end(&mut self) {
        self.instants += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear fixed point `x = A x + b` with block-diagonal `A` whose blocks have a
    /// Gauss-Seidel gain of -3 in one direction (plain iteration diverges, as the spatial
    /// contact's lateral loop would): block Broyden converges in at most 7 evaluations per
    /// instant (2n + 1 for blocks of n = 3), and the blocks it carries into the next instant,
    /// with another `b`, do not slow it down.
    #[test]
    fn learns_local_blocks_and_carries_them() {
        let a_block = DMatrix::from_row_slice(3, 3, &[-3.0, 0.4, 0.0, 0.2, 0.02, 0.1, 0.0, 0.3, -0.5]);
        let n_blocks = 4;
        let h = |x: &[f64], b: &[f64]| -> Vec<f64> {
            let mut y = b.to_vec();
            for blk in 0..n_blocks {
                for i in 0..3 {
                    for j in 0..3 {
                        // Port-major layout: entry (port i, contact blk) at i * n_blocks + blk.
                        y[i * n_blocks + blk] += a_block[(i, j)] * x[j * n_blocks + blk];
                    }
                }
            }
            y
        };
        let blocks: Vec<Vec<usize>> = (0..n_blocks).map(|c| (0..3).map(|p| p * n_blocks + c).collect()).collect();
        let mut acc = BlockBroyden::new(1.0, blocks);
        let solve = |acc: &mut BlockBroyden, b: &[f64]| -> usize {
            let mut x = vec![0.0; 3 * n_blocks];
            acc.begin();
            for k in 1..200 {
                let xt = h(&x, b);
                let r: f64 = xt.iter().zip(&x).map(|(p, q)| (p - q) * (p - q)).sum::<f64>().sqrt();
                if r < 1e-10 {
                    acc.end();
                    return k;
                }
                let mut next = vec![0.0; x.len()];
                acc.next(&x, &xt, &mut next);
                x = next;
            }
            panic!("no convergence");
        };
        let b1: Vec<f64> = (0..12).map(|i| 1.0 + i as f64).collect();
        let first = solve(&mut acc, &b1);
        let b2: Vec<f64> = (0..12).map(|i| (i as f64).sin()).collect();
        let second = solve(&mut acc, &b2);
        println!("first instant {first}, second {second} evaluations");
        assert!(first <= 7 && second <= first, "evaluations per instant: {first}, then {second}");
        // Plain Gauss-Seidel on the same problem diverges.
        let mut x = vec![0.0; 12];
        for _ in 0..20 {
            x = h(&x, &b1);
        }
        assert!(x.iter().any(|v| v.abs() > 1e6), "Gauss-Seidel should diverge here");
    }

    /// A step that would leave the trust region about the instant's first iterate ends on its
    /// boundary.
    #[test]
    fn steps_stay_in_the_trust_region() {
        let mut acc = BlockBroyden::new(1.0, vec![vec![0, 1]]);
        acc.instants = 2;
        acc.begin();
        let mut next = [0.0; 2];
        // Start at (80, 0): radius 40. A residual of (1000, 0) asks for a step to 1080 (the first
        // step is the relaxed fixed-point step, limited to twice the residual).
        acc.next(&[80.0, 0.0], &[1080.0, 0.0], &mut next);
        assert!((next[0] - 120.0).abs() < 1e-9 && next[1].abs() < 1e-12, "{next:?}");
    }

    /// An instant that has not converged after `RESTART_AFTER` iterations drops its blocks: the
    /// next step is the fixed-point step relaxed by half of `omega`, by a quarter after the
    /// second restart, and never by less than an eighth.
    #[test]
    fn a_stalled_instant_restarts_with_more_relaxation() {
        let mut acc = BlockBroyden::new(1.0, vec![vec![0, 1]]);
        acc.begin();
        let mut next = [0.0; 2];
        for k in 1..=5 * RESTART_AFTER {
            // Iterates that teach the blocks nonsense: a residual that does not follow x.
            // (About 100 from zero: the trust region, 70 wide, does not cut these steps.)
            let x = [100.0 + (k as f64).sin(), 100.0 + (k as f64 * 1.7).cos()];
            let x_tilde = [x[0] + 1.0, x[1] - 2.0];
            acc.next(&x, &x_tilde, &mut next);
            let omega = match k {
                k if k == RESTART_AFTER => Some(0.5),
                k if k == 2 * RESTART_AFTER => Some(0.25),
                k if k == 5 * RESTART_AFTER => Some(0.125),
                _ => None,
            };
            if let Some(omega) = omega {
                assert!((next[0] - (x[0] + omega)).abs() < 1e-12 && (next[1] - (x[1] - 2.0 * omega)).abs() < 1e-12, "iteration {k}: {next:?}");
            }
        }
    }
}
