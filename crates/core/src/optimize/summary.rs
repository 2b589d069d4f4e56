//! The report of an iterative estimation: what was done, how each iteration went, and why it
//! stopped.

use serde::Serialize;

/// Why the search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The relative cost change of a step (the decrease of an accepted one, the rise of a
    /// rejected one) fell below the cost tolerance.
    CostConverged,
    /// The step (relative to the parameters) fell below the step tolerance.
    StepConverged,
    /// The projected gradient fell below the gradient tolerance.
    GradientConverged,
    /// The residuals vanished (noise-free data).
    ZeroCost,
    /// The iteration limit was reached (the default, before the search has stopped).
    #[default]
    MaxIterations,
    /// No cost-reducing step could be found even with very large damping, or the starting
    /// cost was not finite (nothing to compare a step against).
    NoProgress,
}

impl Termination {
    /// True for every reason except the iteration limit and lack of progress.
    pub fn converged(&self) -> bool {
        !matches!(self, Termination::MaxIterations | Termination::NoProgress)
    }

    /// The snake_case name used in JSON and Python.
    pub fn as_str(&self) -> &'static str {
        match self {
            Termination::CostConverged => "cost_converged",
            Termination::StepConverged => "step_converged",
            Termination::GradientConverged => "gradient_converged",
            Termination::ZeroCost => "zero_cost",
            Termination::MaxIterations => "max_iterations",
            Termination::NoProgress => "no_progress",
        }
    }
}

/// One iteration of the search — one linearization and the damped steps tried from it (cf.
/// Ceres' `IterationSummary`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IterationSummary {
    /// Cost `Σ_i ρ(‖e_i‖²)` of the state the iteration leaves (after its accepted step, if any).
    pub cost: f64,
    /// Largest entry of the projected gradient at the linearization.
    pub gradient_max: f64,
    /// Norm `‖δ‖` of the last step tried (0 when the iteration stopped before trying one).
    pub step_norm: f64,
    /// Damping `μ` of the last step tried (0 before the first damping was set).
    pub damping: f64,
    /// Steps rejected in this iteration.
    pub rejected_steps: usize,
    /// Whether the iteration ended on an accepted step.
    pub accepted: bool,
}

/// Summary of a Levenberg–Marquardt search (cf. Ceres' `Solver::Summary`).
///
/// Costs are `Σ_i ρ(‖e_i‖²)` over the feature groups, in squared normalized units (for the
/// squared loss with `σ`-normalized residuals, a χ² value).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Summary {
    /// Linearizations performed (outer iterations); `history.len()`.
    pub iterations: usize,
    /// Steps accepted.
    pub accepted_steps: usize,
    /// Steps rejected (the damping was raised and the step recomputed).
    pub rejected_steps: usize,
    /// Cost at the starting point.
    pub initial_cost: f64,
    /// Cost at the returned point.
    pub final_cost: f64,
    /// Why the search stopped.
    pub termination: Termination,
    /// Number of feature groups (e.g. correspondences).
    pub groups: usize,
    /// Essential degrees of freedom of the model: tangent dimension minus constraints and gauge.
    pub model_dof: usize,
    /// One record per iteration, in order.
    pub history: Vec<IterationSummary>,
}
