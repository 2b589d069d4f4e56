//! The interface between a model (with its parametrization and feature groups) and the
//! numerical method.

use nalgebra::DMatrix;

/// A nonlinear least-squares problem over a model with internal constraints and gauge freedom,
/// organized in feature groups (Triggs' "feature systems").
///
/// The state is a point of the model space (for the direct method it also carries the
/// corrected features). Steps `δ ∈ ℝᵖ` live in a local tangent parametrization of dimension
/// [`Problem::dim`], and [`Problem::retract`] maps `state ⊕ δ` back onto the model variety.
///
/// Each group `i` contributes a normalized residual `e_i ∈ ℝᵏ` (covariance-whitened, so that
/// `‖e_i‖²` is a squared Mahalanobis distance) with Jacobian `J_i = de_i/dδ` (`k × p`). For the
/// direct method with per-feature elimination, `e_i` and `J_i` are the residual and Jacobian of
/// the *reduced* feature system: the feature's own correction has already been eliminated to
/// first order, so the model step sees exactly the error left after the best feature update.
pub trait Problem: Sync {
    /// A point of the (possibly augmented) model space.
    type State: Clone + Send + Sync;

    /// Dimension `p` of the local step `δ`.
    fn dim(&self) -> usize;

    /// Number of feature groups.
    fn groups(&self) -> usize;

    /// Rows `k` of every group's residual.
    fn group_dim(&self) -> usize;

    /// Writes group `i`'s residual `e_i` (`k` values) and Jacobian `J_i` (`k × p`, row-major)
    /// at `state`.
    fn linearize_group(&self, state: &Self::State, i: usize, e: &mut [f64], jac: &mut [f64]);

    /// `‖e_i‖²` of group `i` at `state` (the robust kernel is applied by the solver).
    fn group_cost(&self, state: &Self::State, i: usize) -> f64;

    /// Internal model constraints `k(state)` and their Jacobian `dk/dδ` (`c × p`); the step
    /// satisfies `k + K δ = 0`. Default: none.
    fn constraints(&self, _state: &Self::State) -> (Vec<f64>, DMatrix<f64>) {
        (Vec::new(), DMatrix::zeros(0, self.dim()))
    }

    /// Gauge directions at `state` (`p × g`): motions that change no residual. Steps are kept
    /// orthogonal to them (an explicit free-gauge choice). Default: none.
    fn gauge(&self, _state: &Self::State) -> DMatrix<f64> {
        DMatrix::zeros(self.dim(), 0)
    }

    /// The state reached by the step `δ`, mapped back onto the model variety (normalization,
    /// constraint projection, feature back-substitution).
    fn retract(&self, state: &Self::State, delta: &[f64]) -> Self::State;

    /// Typical size of the parameters, for the relative step test. Default 1.
    fn parameter_scale(&self, _state: &Self::State) -> f64 {
        1.0
    }
}
