//! The interface between the search control ([`super::minimize`]) and a numerical method: what
//! the Levenberg–Marquardt loop needs from the linear algebra, and nothing else.
//!
//! The search control owns the damping `μ`, the gain ratio, the acceptance of steps, the
//! convergence tests and the [`super::Summary`]. A numerical method owns the cost, the
//! linearization at a state and the solution of the damped linear system. At a state `s` it
//! builds a local model of the cost
//!
//! `m(δ) = ‖ẽ + J̃ δ‖²`  over the admissible steps `δ` (internal constraints `K δ = −k`,
//! gauge conditions),
//!
//! with `ẽ`, `J̃` the effective (robust-corrected) residuals and Jacobians of all groups, and
//! for a damping `μ ≥ 0` returns the minimizer of `m(δ) + μ ‖D δ‖²` over that set (the method
//! chooses the scaling `D`) together with `m(δ)`. The search compares the predicted decrease
//! `m(0) − m(δ)` with the true one to adapt `μ`.
//!
//! # A sparse method under the same search
//! Bundle adjustment fits this interface unchanged ([`super::SchurMethod`]). Its state holds
//! cameras and points; its `linearize` evaluates each observation's residual with its camera
//! block `A_ij` and point block `B_ij`, and accumulates `U_i = Σ_j A_ijᵀA_ij`,
//! `V_j = Σ_i B_ijᵀB_ij` (3 × 3 per point), `W_ij = A_ijᵀB_ij` and the gradients `g_c`, `g_p`.
//! Its `step(μ)` damps the diagonal blocks, eliminates every point locally (`V_j + μ D_j` is a
//! 3 × 3 inverse), forms the reduced camera system `S = U + μ D_c − Σ_j W_j (V_j + μ D_j)⁻¹
//! W_jᵀ` — sparse, with a block `(i, i')` only for cameras that share a point — factors it by
//! Cholesky (faer; dense for small systems, sparse otherwise), back-substitutes the point
//! steps, and returns the whole step with its predicted cost evaluated block by block. Its
//! `gradient_max` is the largest entry of `J̃ᵀẽ`, its `curvature` the largest diagonal entry
//! of `JᵀJ` scaled by the damping matrix (Marquardt's `D² = diag JᵀJ`), and its `covariance`
//! the camera block `S⁻¹` at `μ = 0` from the same
//! factorization (point blocks are not formed). The gauge of a projective or similarity bundle is
//! fixed there by holding parameters or by a prior rather than by the dense elimination of
//! [`super::DenseMethod`]. The summary, the damping schedule and the convergence tests stay
//! those of [`super::minimize`].

/// A numerical method: the cost, the retraction and the local model of a least-squares
/// problem at any state (see the module documentation).
pub trait NumericalMethod {
    /// A point of the model space.
    type State: Clone;
    /// The local model built at one state.
    type Local: LocalModel;

    /// Number of feature groups (for the summary and the zero-cost test).
    fn groups(&self) -> usize;

    /// The true cost `Σ_i ρ(‖e_i‖²)` at `state`, the quantity the search decreases.
    fn cost(&self, state: &Self::State) -> f64;

    /// The local model of the cost at `state`.
    fn linearize(&self, state: &Self::State) -> Self::Local;

    /// The state reached by the step `δ` (`state ⊕ δ`, back on the model variety).
    fn retract(&self, state: &Self::State, delta: &[f64]) -> Self::State;

    /// Typical size of the parameters at `state`, for the relative step test.
    fn parameter_scale(&self, state: &Self::State) -> f64;
}

/// The local quadratic model `m(δ) = ‖ẽ + J̃ δ‖²` of the cost at one state, restricted to the
/// admissible steps.
pub trait LocalModel {
    /// The covariance the method can report (dense: a `p × p` matrix).
    type Covariance;

    /// `m(0) = ‖ẽ‖²`, the model's value at the linearization point.
    fn model_cost(&self) -> f64;

    /// The damped step: the admissible `δ` minimizing `m(δ) + μ ‖D δ‖²` for `μ = damping ≥ 0`,
    /// and the predicted cost `m(δ)` (without the damping term); `None` when the damped
    /// system cannot be solved at this damping (e.g. a Cholesky factorization fails), which
    /// the search treats as a rejected step.
    fn step(&self, damping: f64) -> Option<(Vec<f64>, f64)>;

    /// Largest entry (in absolute value) of the gradient `J̃ᵀẽ` projected on the admissible
    /// directions: zero at a constrained stationary point.
    fn gradient_max(&self) -> f64;

    /// Norm of the part of every step that restores the linearized internal constraints (the
    /// minimum-norm solution of `K δ = −k`); zero when the state satisfies them exactly, which
    /// the gradient test requires.
    fn restoration_norm(&self) -> f64;

    /// A curvature scale of the model (dense: the largest eigenvalue of the reduced
    /// Gauss–Newton matrix); the first damping is this times the initial damping option.
    fn curvature(&self) -> f64;

    /// Essential degrees of freedom: the dimension of the admissible steps.
    fn model_dof(&self) -> usize;

    /// First-order covariance of the step parameters at the linearization point: the inverse
    /// Gauss–Newton matrix restricted to the admissible directions.
    fn covariance(&self) -> Self::Covariance;
}
