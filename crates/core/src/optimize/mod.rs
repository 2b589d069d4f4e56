//! The optimization framework every optimizer of the library goes through: nonlinear least
//! squares `min Σ_i ρ(‖e_i‖²)` over a model with internal constraints and gauge freedom, in
//! the four separable parts of Triggs' library architecture (Triggs, *Optimal estimation of
//! matching constraints*, SMILE 1998, §4):
//!
//! 1. **the model** — its tangent parametrization, internal constraints, gauge directions,
//!    retraction, and the normalized residuals of its feature groups: [`Problem`]
//!    (`problem.rs`); implicit feature models `c(x_i, u) = 0` declare only their constraint
//!    ([`ImplicitModel`], `implicit.rs`);
//! 2. **the error model** — covariance-whitened residuals (in each [`Problem`]) and the robust
//!    kernel `ρ` with Triggs' second-order correction: [`Loss`], [`correction_alpha`]
//!    (`kernel.rs`);
//! 3. **the numerical method** — how the problem is linearized and the damped step solved.
//!    Feature elimination (reduced / Sampson, or direct with per-feature elimination:
//!    [`OptimalMethod`] of an [`ImplicitProblem`]) shapes the residual groups; the linear algebra
//!    behind the [`NumericalMethod`] / [`LocalModel`] interface (`method.rs`) is
//!    [`DenseMethod`] (`dense.rs`: Givens QR with local elimination of the constraints and
//!    the gauge) or, for tiny unconstrained problems solved by the thousand, [`NormalCholesky`]
//!    (`normal.rs`: fixed-size damped normal equations). A large sparse problem is another
//!    implementation of the same two traits, not a [`Problem`]: [`SchurMethod`] (`schur.rs`)
//!    over a [`BundleProblem`] of camera and point blocks linearizes every observation into
//!    its camera and point blocks, and its damped step eliminates the points (3 × 3 blocks),
//!    factors the reduced camera system (the Schur complement on the camera block) by dense or
//!    sparse Cholesky (faer) and back-substitutes the points, returning the whole step and its
//!    predicted cost — see "A sparse method under the same search" in [`NumericalMethod`]'s
//!    module (`method.rs`);
//! 4. **the search control** — Levenberg–Marquardt damping, gain ratio, acceptance and
//!    convergence tests: [`minimize`] with [`SolverOptions`] (`search.rs`), reporting a
//!    [`Summary`] with per-iteration records (`summary.rs`).
//!
//! Whatever the method, the search control, its options and the [`Summary`] are the same;
//! [`converged`] turns an unconverged search into [`crate::MvgError::NotConverged`] carrying
//! its summary, for callers whose answer is only valid at a stationary point.
//!
//! [`solve`] runs the search with the dense method; [`LocalModel::covariance`] of a
//! linearization gives the first-order covariance of the estimate (`Z (Zᵀ J̃ᵀ J̃ Z)⁺ Zᵀ` for the
//! dense method); [`check_derivatives`] (`check.rs`) compares any problem's
//! analytic Jacobians with central differences through its retraction, and
//! [`check_bundle_derivatives`] those of a bundle's observations through its block
//! retractions.

mod check;
#[cfg(test)]
mod checks_tests;
mod dense;
mod implicit;
mod kernel;
mod method;
mod normal;
mod problem;
mod schur;
mod search;
mod summary;

pub use check::{
    check_bundle_derivatives, check_derivatives, DerivativeReport, DerivativeTolerances,
    Discrepancy, GroupCheck, Tolerance,
};
pub use dense::{robust_cost, DenseLocal, DenseMethod, GivensTriangle};
pub use implicit::{
    fit_implicit, ImplicitFit, ImplicitModel, ImplicitProblem, ImplicitState, Observations,
    OptimalMethod,
};
pub use kernel::{apply_robust, correction_alpha, Loss};
pub use method::{LocalModel, NumericalMethod};
pub use normal::{NormalCholesky, NormalLocal};
pub use problem::Problem;
pub use schur::{
    BundleProblem, BundleState, ReducedSolver, SchurLocal, SchurMethod, DENSE_MAX, DIAGONAL_RANGE,
};
pub use search::{converged, minimize, solve, SolverOptions};
pub use summary::{IterationSummary, Summary, Termination};

#[cfg(test)]
pub(crate) mod summary_checks {
    //! Assertions on a [`Summary`] shared by the tests of every problem.

    use super::summary::{Summary, Termination};
    use crate::error::MvgError;

    /// A converged search whose records account for it: one per iteration, a cost that never
    /// rises and ends at the final cost, below the initial one.
    pub(crate) fn assert_converged_run(summary: &Summary) {
        assert!(summary.termination.converged(), "{summary:?}");
        assert_eq!(summary.history.len(), summary.iterations, "{summary:?}");
        let costs: Vec<f64> = summary.history.iter().map(|r| r.cost).collect();
        assert!(costs.windows(2).all(|w| w[1] <= w[0]), "{costs:?}");
        assert_eq!(costs.last(), Some(&summary.final_cost), "{summary:?}");
        assert!(summary.final_cost < summary.initial_cost, "{summary:?}");
    }

    /// `stopped` is the same search as `full` stopped by a limit of one iteration: one record,
    /// the iteration limit as the reason, one accepted step that lowered the cost but not below
    /// the converged cost, the same problem size.
    pub(crate) fn assert_stopped_after_one(stopped: &Summary, full: &Summary) {
        assert!(full.iterations > 1, "{full:?}");
        assert_eq!(stopped.termination, Termination::MaxIterations);
        assert_eq!((stopped.iterations, stopped.history.len()), (1, 1));
        assert_eq!(stopped.initial_cost, full.initial_cost);
        assert_eq!(stopped.history[0].cost, stopped.final_cost);
        assert_eq!(stopped.rejected_steps, stopped.history[0].rejected_steps);
        assert_eq!(stopped.accepted_steps, 1);
        assert!(stopped.final_cost < stopped.initial_cost, "{stopped:?}");
        assert!(stopped.final_cost >= full.final_cost, "{stopped:?}");
        assert_eq!(
            (stopped.groups, stopped.model_dof),
            (full.groups, full.model_dof)
        );
    }

    /// The summary and reason carried by an [`MvgError::NotConverged`]; panics on any other error.
    pub(crate) fn not_converged_parts(err: MvgError) -> (Summary, String) {
        match err {
            MvgError::NotConverged { summary, reason } => (*summary, reason),
            other => panic!("expected NotConverged, got {other:?}"),
        }
    }
}

#[cfg(test)]
mod toy {
    //! A toy problem for the framework's own tests.

    use super::problem::Problem;
    use nalgebra::DMatrix;

    /// Fit a circle (centre, radius) to points: residual = distance − radius, with the gauge-free
    /// parametrization (cx, cy, r) and, when `tie_centre`, the artificial constraint cx = cy.
    pub(crate) struct Circle {
        pub pts: Vec<(f64, f64)>,
        pub tie_centre: bool,
    }

    impl Problem for Circle {
        type State = [f64; 3];
        fn dim(&self) -> usize {
            3
        }
        fn groups(&self) -> usize {
            self.pts.len()
        }
        fn group_dim(&self) -> usize {
            1
        }
        fn linearize_group(&self, s: &[f64; 3], i: usize, e: &mut [f64], jac: &mut [f64]) {
            let (x, y) = self.pts[i];
            let d = ((x - s[0]).powi(2) + (y - s[1]).powi(2)).sqrt();
            e[0] = d - s[2];
            jac[0] = -(x - s[0]) / d;
            jac[1] = -(y - s[1]) / d;
            jac[2] = -1.0;
        }
        fn group_cost(&self, s: &[f64; 3], i: usize) -> f64 {
            let (x, y) = self.pts[i];
            let d = ((x - s[0]).powi(2) + (y - s[1]).powi(2)).sqrt();
            (d - s[2]).powi(2)
        }
        fn constraints(&self, s: &[f64; 3]) -> (Vec<f64>, DMatrix<f64>) {
            if self.tie_centre {
                (
                    vec![s[0] - s[1]],
                    DMatrix::from_row_slice(1, 3, &[1.0, -1.0, 0.0]),
                )
            } else {
                (Vec::new(), DMatrix::zeros(0, 3))
            }
        }
        fn retract(&self, s: &[f64; 3], d: &[f64]) -> [f64; 3] {
            [s[0] + d[0], s[1] + d[1], s[2] + d[2]]
        }
    }

    /// 60 points near the circle of centre (2, 2) and radius 3, the first `outliers` multiples of
    /// 5 replaced by far points.
    pub(crate) fn circle_points(outliers: usize) -> Vec<(f64, f64)> {
        let mut pts: Vec<(f64, f64)> = (0..60)
            .map(|i| {
                let a = i as f64 * 0.1;
                let wobble = 0.01 * ((i * 7919) % 13) as f64 / 13.0 - 0.005;
                (
                    2.0 + (3.0 + wobble) * a.cos(),
                    2.0 + (3.0 + wobble) * a.sin(),
                )
            })
            .collect();
        for k in 0..outliers {
            pts[5 * k] = (9.0 + k as f64, -7.0);
        }
        pts
    }
}
