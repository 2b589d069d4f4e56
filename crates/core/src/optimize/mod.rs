//! The optimization framework every optimizer of the library goes through: problems, robust
//! kernels, the constrained Levenberg–Marquardt method and its summary (parts 2–4 of the
//! architecture in [`crate::estimate`]).
//!
//! A model implements [`Problem`]: its tangent parametrization, internal constraints, gauge
//! directions, retraction and the normalized residuals of its feature groups. [`solve`] then
//! minimizes `Σ ρ(‖e_i‖²)` and reports a [`Summary`]; [`covariance`] gives the first-order
//! covariance of the estimate.

mod implicit;
mod kernel;
mod problem;
mod solver;
mod summary;

pub use implicit::{
    fit_implicit, DirectProblem, DirectState, ImplicitFit, ImplicitModel, Observations,
    OptimalMethod, ReducedProblem,
};
pub use kernel::{apply_robust, Loss, RobustCorrection};
pub use problem::Problem;
pub use solver::{
    covariance, gauss_newton_step, robust_cost, solve, GivensTriangle, SolverOptions,
};
pub use summary::{Summary, Termination};
