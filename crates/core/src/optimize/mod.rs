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
//!    kernel `ρ` with Triggs' second-order correction: [`Loss`], [`RobustCorrection`]
//!    (`kernel.rs`);
//! 3. **the numerical method** — how the problem is linearized and the damped step solved.
//!    Feature elimination (reduced / Sampson, or direct with per-feature elimination,
//!    [`ReducedProblem`], [`DirectProblem`]) shapes the residual groups; the linear algebra
//!    behind the [`NumericalMethod`] / [`LocalModel`] interface (`method.rs`) is
//!    [`DenseMethod`] (`dense.rs`: Givens QR with local elimination of the constraints and
//!    the gauge) or, for tiny unconstrained problems solved by the thousand, [`NormalCholesky`]
//!    (`normal.rs`: fixed-size damped normal equations). A large sparse problem is another
//!    implementation of the same two traits, not a [`Problem`]: bundle adjustment's method
//!    linearizes every observation into its camera and point blocks, and its damped step
//!    eliminates the points (3 × 3 blocks), factors the reduced camera system (the Schur
//!    complement on the camera block) by faer's sparse Cholesky and back-substitutes the
//!    points, returning the whole step and its predicted cost — see "A sparse method under the
//!    same search" in [`NumericalMethod`]'s module (`method.rs`);
//! 4. **the search control** — Levenberg–Marquardt damping, gain ratio, acceptance and
//!    convergence tests: [`minimize`] with [`SolverOptions`] (`search.rs`), reporting a
//!    [`Summary`] with per-iteration records (`summary.rs`).
//!
//! Whatever the method, the search control, its options and the [`Summary`] are the same;
//! [`converged`] turns an unconverged search into [`crate::MvgError::NotConverged`] carrying
//! its summary, for callers whose answer is only valid at a stationary point.
//!
//! [`solve`] runs the search with the dense method; [`covariance`] gives the first-order
//! covariance of the estimate; [`check_derivatives`] (`check.rs`) compares any problem's
//! analytic Jacobians with central differences through its retraction.

mod check;
#[cfg(test)]
mod checks_tests;
mod dense;
mod implicit;
mod kernel;
mod method;
mod normal;
mod problem;
mod search;
mod summary;
#[cfg(test)]
pub(crate) mod summary_checks;
#[cfg(test)]
mod toy;

pub use check::{
    check_derivatives, DerivativeReport, DerivativeTolerances, Discrepancy, GroupCheck, Tolerance,
};
pub use dense::{
    covariance, gauss_newton_step, robust_cost, DenseLocal, DenseMethod, GivensTriangle,
};
pub use implicit::{
    fit_implicit, DirectProblem, DirectState, ImplicitFit, ImplicitModel, Observations,
    OptimalMethod, ReducedProblem,
};
pub use kernel::{apply_robust, Loss, RobustCorrection};
pub use method::{LocalModel, NumericalMethod};
pub use normal::{NormalCholesky, NormalLocal};
pub use problem::Problem;
pub use search::{converged, minimize, solve, SolverOptions};
pub use summary::{IterationSummary, Summary, Termination};
