//! The fit: Nelder-Mead (argmin) on half the sum of squared weighted residuals, over the
//! parameters mapped onto [0, 1] on their scales. A step outside the bounds is evaluated at
//! the nearest bound plus a penalty that grows with the distance, so the simplex comes back.

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;

use super::spec::Parameter;
use crate::error::RunError;

/// One evaluation of the objective.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Evaluation {
    pub values: Vec<f64>,
    pub residuals: Vec<f64>,
    pub objective: f64,
}

/// What the fit found: the best evaluation and how many it took.
#[derive(Debug, Clone)]
pub struct FitResult {
    pub best: Evaluation,
    pub evaluations: usize,
}

/// Half the sum of the squared residuals.
pub fn objective(residuals: &[f64]) -> f64 {
    0.5 * residuals.iter().map(|r| r * r).sum::<f64>()
}

struct Problem<'a> {
    parameters: &'a [Parameter],
    residuals: RefCell<&'a mut dyn FnMut(&[f64]) -> Result<Vec<f64>, RunError>>,
    log: RefCell<Vec<Evaluation>>,
    failure: RefCell<Option<RunError>>,
    budget: usize,
}

const OUTSIDE_PENALTY: f64 = 1e3;

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        if self.log.borrow().len() >= self.budget {
            return Err(argmin::core::Error::msg("evaluation budget spent"));
        }
        let values: Vec<f64> = self.parameters.iter().zip(u).map(|(p, &u)| p.value(u)).collect();
        let outside: f64 = u.iter().map(|&u| (u - u.clamp(0.0, 1.0)).powi(2)).sum();
        let residuals = match (self.residuals.borrow_mut())(&values) {
            Ok(r) => r,
            Err(e) => {
                *self.failure.borrow_mut() = Some(e);
                return Err(argmin::core::Error::msg("evaluation failed"));
            }
        };
        let objective = objective(&residuals);
        self.log.borrow_mut().push(Evaluation { values, residuals, objective });
        Ok(objective + OUTSIDE_PENALTY * outside)
    }
}

/// Minimise from `start` (values), at most `budget` evaluations of `residuals`; stops when the
/// simplex' objective values agree within `tolerance` (their standard deviation).
pub fn fit(parameters: &[Parameter], start: &[f64], step: f64, budget: usize, tolerance: f64, residuals: &mut dyn FnMut(&[f64]) -> Result<Vec<f64>, RunError>) -> Result<FitResult, RunError> {
    let u0: Vec<f64> = parameters.iter().zip(start).map(|(p, &v)| p.unit(v).clamp(0.0, 1.0)).collect();
    // The first simplex: the start and a step (a fraction of the bounds on the scale) along
    // each parameter, inward at the upper bound.
    let mut simplex = vec![u0.clone()];
    for i in 0..u0.len() {
        let mut u = u0.clone();
        u[i] = if u[i] + step <= 1.0 { u[i] + step } else { u[i] - step };
        simplex.push(u);
    }
    let problem = Problem { parameters, residuals: RefCell::new(residuals), log: RefCell::new(Vec::new()), failure: RefCell::new(None), budget };
    let solver = NelderMead::new(simplex).with_sd_tolerance(tolerance).expect("a non-negative tolerance");
    // The budget, not the iteration count, ends a long search (an iteration evaluates 1 to n+1
    // points); its error is the normal end then.
    let result = Executor::new(&problem, solver).configure(|s| s.max_iters(budget as u64)).run();
    if let Some(e) = problem.failure.borrow_mut().take() {
        return Err(e);
    }
    if let Err(e) = &result {
        if problem.log.borrow().is_empty() {
            return Err(RunError::malformed("(calibration)", format!("the optimiser failed: {e}")));
        }
    }
    let log = problem.log.into_inner();
    let evaluations = log.len();
    let best = log.into_iter().min_by(|a, b| a.objective.total_cmp(&b.objective)).expect("one evaluation at least");
    Ok(FitResult { best, evaluations })
}

impl CostFunction for &Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        (*self).cost(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::spec::Scale;

    /// A power law y = c x^-k observed at two points: the fit finds c and k (log scales).
    #[test]
    fn nelder_mead_recovers_a_power_law() {
        let p = |key: &str, lower: f64, upper: f64| Parameter { key: key.into(), lower, upper, scale: Scale::Log, start: (lower * upper).sqrt() };
        let parameters = [p("c", 0.1, 100.0), p("k", 0.3, 3.0)];
        let (c, k) = (7.0, 1.4);
        let xs = [2.0, 5.0];
        let observed: Vec<f64> = xs.iter().map(|&x: &f64| c * x.powf(-k)).collect();
        let mut residuals = |v: &[f64]| -> Result<Vec<f64>, RunError> { Ok(xs.iter().zip(&observed).map(|(&x, &o): (&f64, &f64)| (v[0] * x.powf(-v[1]) - o) / o).collect()) };
        let start: Vec<f64> = parameters.iter().map(|p| p.start).collect();
        let r = fit(&parameters, &start, 0.15, 2000, 1e-20, &mut residuals).unwrap();
        assert!((r.best.values[0] / c - 1.0).abs() < 1e-5, "{:?}", r.best);
        assert!((r.best.values[1] / k - 1.0).abs() < 1e-5, "{:?}", r.best);
    }
}
