//! The search control: Levenberg–Marquardt over any [`NumericalMethod`], with its options and
//! its [`Summary`].
//!
//! One iteration linearizes at the current state and tries damped steps from that local model
//! until one lowers the true cost: a rejected step doubles the damping factor's growth
//! (`μ ← μ ν`, `ν ← 2ν`); an accepted one sets `μ ← μ · max(1/3, 1 − (2ϱ − 1)³)` with the gain
//! ratio `ϱ = (cost − new cost) / (m(0) − m(δ))` of actual to predicted decrease (Nielsen's
//! rule: H. B. Nielsen, *Damping parameter in Marquardt's method*, IMM-REP-1999-05, DTU, 1999;
//! Madsen, Nielsen & Tingleff, *Methods for non-linear least squares problems*, 2004, §3.2).
//! The first damping is the initial-damping option times the local model's curvature scale.

use super::dense::DenseMethod;
use super::kernel::Loss;
use super::method::{LocalModel, NumericalMethod};
use super::problem::Problem;
use super::summary::{IterationSummary, Summary, Termination};
use crate::error::{MvgError, Result};

/// Damped steps tried from one linearization before the search gives up.
const MAX_TRIALS: usize = 40;

/// Options of the Levenberg–Marquardt search. The defaults suit σ-normalized residuals in
/// standardized coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Iteration (linearization) limit. Default 100.
    pub max_iterations: usize,
    /// Stop when a step changes the cost by at most this fraction of the cost before it: an
    /// accepted step's decrease, or a rejected step's rise. Default 1e-12.
    pub cost_tolerance: f64,
    /// Stop when `‖δ‖ ≤ tol · (scale + tol)`, `scale` the problem's parameter scale.
    /// Default 1e-12.
    pub step_tolerance: f64,
    /// Stop when the projected gradient's largest entry is at most this and the state
    /// satisfies the internal constraints exactly. Default 1e-14.
    pub gradient_tolerance: f64,
    /// Initial damping relative to the local model's curvature scale (dense method: the
    /// largest squared singular value of the reduced Jacobian). Default 1e-8.
    pub initial_damping: f64,
    /// Robust kernel applied to each group. Default squared.
    pub loss: Loss,
    /// Upper limit of Triggs' correction coefficient `α` with which the kernel enters the
    /// Gauss–Newton step ([`super::correction_alpha`]): 0 reweights, values towards 1 give the
    /// full second-order correction. Default 0.5.
    pub max_alpha: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            cost_tolerance: 1e-12,
            step_tolerance: 1e-12,
            gradient_tolerance: 1e-14,
            initial_damping: 1e-8,
            loss: Loss::Squared,
            max_alpha: 0.5,
        }
    }
}

impl SolverOptions {
    /// Checks the options: a valid loss, at least one iteration, tolerances finite and `≥ 0`,
    /// initial damping finite and `> 0`; [`MvgError::InvalidInput`] naming the first that
    /// is not.
    pub fn validate(&self) -> Result<()> {
        self.loss.validate()?;
        if self.max_iterations == 0 {
            return Err(MvgError::argument("max_iterations", "must be at least 1"));
        }
        for (name, v, bound) in [
            ("cost_tolerance", self.cost_tolerance, "≥"),
            ("step_tolerance", self.step_tolerance, "≥"),
            ("gradient_tolerance", self.gradient_tolerance, "≥"),
            ("initial_damping", self.initial_damping, ">"),
        ] {
            if !(v.is_finite() && (v > 0.0 || v == 0.0 && bound == "≥")) {
                let message = format!("must be finite and {bound} 0, got {v}");
                return Err(MvgError::argument(name, message));
            }
        }
        Ok(())
    }
}

/// Minimizes `Σ_i ρ(‖e_i‖²)` over the problem's model from `start` with the dense method
/// ([`DenseMethod`]) and the search control of [`minimize`].
pub fn solve<P: Problem>(
    problem: &P,
    start: P::State,
    opts: &SolverOptions,
) -> (P::State, Summary) {
    let (state, summary, _) = minimize(&DenseMethod::new(problem, opts), start, opts);
    (state, summary)
}

/// The result of a search when it converged ([`super::Termination::converged`]); otherwise
/// [`MvgError::NotConverged`] carrying its summary, with `reason` (what was being computed and
/// what might help). For callers whose answer is only valid at a stationary point; a caller that
/// can use the last state of an unfinished search keeps the pair from [`minimize`] instead.
pub fn converged<S>(run: (S, Summary), reason: &str) -> Result<(S, Summary)> {
    if run.1.termination.converged() {
        Ok(run)
    } else {
        Err(MvgError::not_converged(run.1, reason))
    }
}

/// Levenberg–Marquardt from `start` with the local models of `method` (module
/// documentation). Uses the search fields of `opts` (the method holds the error model).
///
/// Stops when the cost is at rounding level (`≤ 10⁻²⁸` per group), when a step changes the
/// cost by at most `cost_tolerance` of it (an accepted decrease, or a rejected rise), when a
/// step is below `step_tolerance`,
/// when the projected gradient is below `gradient_tolerance` at a feasible state, after
/// `max_iterations` linearizations, or when no damping up to `2⁴⁰` times the current one
/// lowers the cost; a start of non-finite cost is returned at once.
///
/// Also returns the local model of the last linearization (`None` when it made none): at a
/// converged search, the solution's to within the step and cost tolerances (the last accepted
/// step, if any, came from it).
pub fn minimize<M: NumericalMethod>(
    method: &M,
    start: M::State,
    opts: &SolverOptions,
) -> (M::State, Summary, Option<M::Local>) {
    let mut state = start;
    let mut last = None;
    let mut cost = method.cost(&state);
    let mut summary = Summary {
        initial_cost: cost,
        final_cost: cost,
        groups: method.groups(),
        ..Default::default()
    };
    if !cost.is_finite() {
        summary.termination = Termination::NoProgress;
        return (state, summary, None);
    }
    let mut mu = -1.0f64;
    let mut nu = 2.0;
    let zero_cost = 1e-28 * method.groups().max(1) as f64;
    while summary.iterations < opts.max_iterations {
        if cost <= zero_cost {
            summary.termination = Termination::ZeroCost;
            break;
        }
        summary.iterations += 1;
        let local = method.linearize(&state);
        summary.model_dof = local.model_dof();
        let mut record = IterationSummary {
            cost,
            gradient_max: local.gradient_max(),
            step_norm: 0.0,
            damping: mu.max(0.0),
            rejected_steps: 0,
            accepted: false,
        };
        if record.gradient_max <= opts.gradient_tolerance && local.restoration_norm() == 0.0 {
            summary.history.push(record);
            summary.termination = Termination::GradientConverged;
            last = Some(local);
            break;
        }
        let current_model = local.model_cost();
        if mu < 0.0 {
            mu = opts.initial_damping * local.curvature().max(f64::MIN_POSITIVE);
        }
        let mut stop = Some(Termination::NoProgress);
        for _ in 0..MAX_TRIALS {
            record.damping = mu;
            // Why to stop after this step, if at all; a step the method cannot compute at
            // this damping is rejected.
            let mut stop_rejected = None;
            if let Some((delta, predicted)) = local.step(mu) {
                record.step_norm = delta.iter().map(|d| d * d).sum::<f64>().sqrt();
                let scale = method.parameter_scale(&state);
                let trial = method.retract(&state, &delta);
                let trial_cost = method.cost(&trial);
                let actual_gain = cost - trial_cost;
                // A change of the cost within the tolerance — a decrease, or a rise of a
                // rejected step — means it has converged to rounding level (as Ceres' function
                // tolerance), whatever the damping.
                let why = if actual_gain.abs() <= opts.cost_tolerance * cost {
                    Some(Termination::CostConverged)
                } else if record.step_norm <= opts.step_tolerance * (scale + opts.step_tolerance) {
                    Some(Termination::StepConverged)
                } else {
                    None
                };
                if trial_cost.is_finite() && actual_gain >= 0.0 {
                    let predicted_gain = current_model - predicted;
                    let ratio = if predicted_gain > 0.0 {
                        actual_gain / predicted_gain
                    } else {
                        1.0
                    };
                    mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * ratio - 1.0).powi(3));
                    nu = 2.0;
                    (state, cost) = (trial, trial_cost);
                    summary.accepted_steps += 1;
                    (record.cost, record.accepted) = (cost, true);
                    stop = why;
                    break;
                }
                stop_rejected = why;
            }
            summary.rejected_steps += 1;
            record.rejected_steps += 1;
            if stop_rejected.is_some() {
                stop = stop_rejected;
                break;
            }
            mu *= nu;
            nu *= 2.0;
        }
        summary.history.push(record);
        last = Some(local);
        if let Some(reason) = stop {
            summary.termination = reason;
            break;
        }
    }
    summary.final_cost = cost;
    (state, summary, last)
}

#[cfg(test)]
mod tests {
    use super::super::toy::{circle_points, Circle};
    use super::super::NormalCholesky;
    use super::*;
    use nalgebra::DVector;

    #[test]
    fn fits_a_circle_and_reports_convergence() {
        let problem = Circle {
            pts: circle_points(0),
            tie_centre: false,
        };
        let (s, summary) = solve(&problem, [1.0, 1.5, 2.0], &SolverOptions::default());
        assert!((s[0] - 2.0).abs() < 1e-2 && (s[1] - 2.0).abs() < 1e-2);
        assert!((s[2] - 3.0).abs() < 1e-2);
        assert!(summary.termination.converged(), "{summary:?}");
        assert!(summary.final_cost < summary.initial_cost);
        assert_eq!(summary.model_dof, 3);
        // One record per iteration; costs never increase and end at the final cost.
        assert_eq!(summary.history.len(), summary.iterations);
        let costs: Vec<f64> = summary.history.iter().map(|r| r.cost).collect();
        assert!(costs.windows(2).all(|w| w[1] <= w[0]), "{costs:?}");
        assert_eq!(*costs.last().unwrap(), summary.final_cost);
        let rejected: usize = summary.history.iter().map(|r| r.rejected_steps).sum();
        assert_eq!(rejected, summary.rejected_steps);
    }

    #[test]
    fn constraint_is_satisfied_by_the_solution() {
        let problem = Circle {
            pts: circle_points(0),
            tie_centre: true,
        };
        let (s, summary) = solve(&problem, [1.0, 1.4, 2.0], &SolverOptions::default());
        assert!((s[0] - s[1]).abs() < 1e-12, "{s:?}");
        assert_eq!(summary.model_dof, 2);
        let opts = SolverOptions::default();
        let cov = DenseMethod::new(&problem, &opts).linearize(&s).covariance();
        // No variance along the constrained direction (1, −1, 0).
        let dm = DVector::from_column_slice(&[1.0, -1.0, 0.0]);
        assert!((dm.transpose() * &cov * &dm)[0].abs() < 1e-20);
    }

    #[test]
    fn robust_kernels_reject_outliers() {
        let problem = Circle {
            pts: circle_points(6),
            tie_centre: false,
        };
        let plain = solve(&problem, [2.2, 1.8, 3.2], &SolverOptions::default()).0;
        for max_alpha in [0.0, 1.0, 0.5] {
            let opts = SolverOptions {
                loss: Loss::Cauchy { scale: 0.05 },
                max_alpha,
                ..Default::default()
            };
            let (s, summary) = solve(&problem, [2.2, 1.8, 3.2], &opts);
            assert!(
                (s[2] - 3.0).abs() < 0.01 && (s[0] - 2.0).abs() < 0.01,
                "α ≤ {max_alpha}: {s:?} {summary:?}"
            );
        }
        assert!(
            (plain[0] - 2.0).abs() > 0.05,
            "outliers should bias least squares"
        );
    }

    /// A second numerical method (fixed-size normal equations) under the same search control
    /// reaches the same minimum as the dense QR method, and reports through the same summary.
    #[test]
    fn another_method_runs_under_the_same_search() {
        let problem = Circle {
            pts: circle_points(0),
            tie_centre: false,
        };
        let opts = SolverOptions::default();
        let start = [1.0, 1.5, 2.0];
        let (qr, qr_summary) = solve(&problem, start, &opts);
        let method = NormalCholesky::<_, 3>::new(&problem, &opts);
        let (ne, ne_summary, _) = minimize(&method, start, &opts);
        for k in 0..3 {
            assert!((qr[k] - ne[k]).abs() < 1e-9, "{qr:?} vs {ne:?}");
        }
        assert!(ne_summary.termination.converged(), "{ne_summary:?}");
        assert_eq!(ne_summary.history.len(), ne_summary.iterations);
        assert_eq!(ne_summary.model_dof, 3);
        let rel = (ne_summary.final_cost - qr_summary.final_cost).abs() / qr_summary.final_cost;
        assert!(
            rel < 1e-9,
            "{} vs {}",
            ne_summary.final_cost,
            qr_summary.final_cost
        );
    }

    /// A data point at the circle's centre has a finite residual but a 0/0 Jacobian: the
    /// search stops (it would not, were the non-finite system handed to the SVD).
    #[test]
    fn a_non_finite_jacobian_ends_the_search() {
        let mut pts = circle_points(0);
        pts[10] = (1.0, 1.5);
        let problem = Circle {
            pts,
            tie_centre: false,
        };
        let (s, summary) = solve(&problem, [1.0, 1.5, 2.0], &SolverOptions::default());
        assert_eq!(s, [1.0, 1.5, 2.0]);
        assert_eq!(summary.termination, Termination::NoProgress);
        assert_eq!(summary.iterations, 1);
        assert_eq!(summary.rejected_steps, MAX_TRIALS);
    }

    #[test]
    fn a_start_of_infinite_cost_is_returned_unchanged() {
        let problem = Circle {
            pts: vec![(f64::INFINITY, 0.0), (1.0, 0.0)],
            tie_centre: false,
        };
        let (s, summary) = solve(&problem, [0.0, 0.0, 1.0], &SolverOptions::default());
        assert_eq!(s, [0.0, 0.0, 1.0]);
        assert_eq!(summary.termination, Termination::NoProgress);
        assert_eq!(summary.iterations, 0);
    }
}
