//! Implicit feature groups: features `x_i` tied to the model by constraints `c(x_i, u) = 0`
//! (Triggs, SMILE'98, §2.1–§2.2: the direct and reduced approaches), and the two numerical methods built on them.
//!
//! A model type says how its constraint and the Jacobians `A = dc/dx` (`K × D`) and
//! `B = dc/dδ` (`K × P`) look ([`ImplicitModel`]); the generic [`ImplicitProblem`] then fits it
//! by either [`OptimalMethod`]:
//! - reduced: the features are eliminated to first order at the observations,
//!   `e_i = −L_i⁻¹ c(x̲_i, u)` with `L_i L_iᵀ = A_i Σ_i A_iᵀ` — the Sampson / gradient-weighted
//!   error, a `K`-vector whose squared norm is the first-order Mahalanobis distance of the
//!   observation from the constraint surface;
//! - direct: the state carries corrected features; each feature system is eliminated
//!   to first order around the current corrected feature (the constraint Jacobian projects the
//!   whitened feature error `r` onto the constraint normals), leaving the reduced residual
//!   `L⁻¹(Â r − c − B δ)` for the model step; after each step the corrected features are
//!   projected exactly onto the new constraint surface, so the cost is the exact geometric
//!   error and the corrected features are consistent.

use super::dense::DenseMethod;
use super::method::{LocalModel, NumericalMethod};
use super::problem::Problem;
use super::search::{minimize, SolverOptions};
use super::summary::Summary;
use nalgebra::{DMatrix, SMatrix, SVector};

/// A model defining `K` implicit constraints on `D`-dimensional features, with a `P`-dimensional
/// local step.
pub trait ImplicitModel<const D: usize, const K: usize, const P: usize>: Sync {
    /// The model (a point of the model variety).
    type Model: Clone + Send + Sync;

    /// `(c, A, B)`: the constraint value at feature `x`, `A = dc/dx`, `B = dc/dδ`.
    fn constraint(
        &self,
        model: &Self::Model,
        x: &SVector<f64, D>,
    ) -> (SVector<f64, K>, SMatrix<f64, K, D>, SMatrix<f64, K, P>);

    /// Internal constraints of the model and their Jacobian (`c × P`). Default none.
    fn model_constraints(&self, _model: &Self::Model) -> (Vec<f64>, DMatrix<f64>) {
        (Vec::new(), DMatrix::zeros(0, P))
    }

    /// Gauge directions (`P × g`). Default none.
    fn gauge(&self, _model: &Self::Model) -> DMatrix<f64> {
        DMatrix::zeros(P, 0)
    }

    /// The model reached by the step `δ`, back on the model variety.
    fn retract(&self, model: &Self::Model, delta: &[f64]) -> Self::Model;

    /// The reduced residual and its exact Jacobian, when the model provides them in closed
    /// form; `None` (the default) makes [`ImplicitProblem`] differentiate numerically.
    fn reduced_residual(
        &self,
        _model: &Self::Model,
        _observed: &SVector<f64, D>,
        _sigma: &SVector<f64, D>,
        _jac: Option<&mut SMatrix<f64, K, P>>,
    ) -> Option<SVector<f64, K>> {
        None
    }
}

/// Observed features and their per-coordinate standard deviations (independent noise).
#[derive(Debug, Clone)]
pub struct Observations<const D: usize> {
    /// The observed features `x̲_i`.
    pub observed: Vec<SVector<f64, D>>,
    /// Per-coordinate standard deviation, shared by all features.
    pub sigma: SVector<f64, D>,
}

/// Whitened system of one feature at `x`: the whitened error `r = Σ^{-½}(x − x̲)`, the
/// constraint `c`, `Â = A Σ^{½}`, `B`.
struct FeatureSystem<const D: usize, const K: usize, const P: usize> {
    r: SVector<f64, D>,
    c: SVector<f64, K>,
    a: SMatrix<f64, K, D>,
    b: SMatrix<f64, K, P>,
}

/// The problem of an implicit model fitted by the reduced or the direct method (module
/// documentation): the state is an [`ImplicitState`] whose corrected features are used by the
/// direct method only.
pub struct ImplicitProblem<'a, M, const D: usize, const K: usize, const P: usize> {
    /// The model type.
    pub model: &'a M,
    /// The observations.
    pub obs: &'a Observations<D>,
    /// The reduced (Sampson) or the direct (gold-standard) method.
    pub method: OptimalMethod,
}

/// State of an [`ImplicitProblem`]: the model and, for the direct method, the corrected
/// features (empty for the reduced method).
#[derive(Debug, Clone)]
pub struct ImplicitState<T, const D: usize> {
    /// The model.
    pub model: T,
    /// Corrected features, consistent with the model (direct method only).
    pub corrected: Vec<SVector<f64, D>>,
}

impl<M, const D: usize, const K: usize, const P: usize> ImplicitProblem<'_, M, D, K, P>
where
    M: ImplicitModel<D, K, P>,
{
    /// The starting state: the model, with (direct method) every observation projected onto it.
    pub fn start(&self, model: M::Model) -> ImplicitState<M::Model, D> {
        let corrected = match self.method {
            OptimalMethod::Reduced => Vec::new(),
            OptimalMethod::Direct => (0..self.obs.observed.len())
                .map(|i| self.project(&model, i, &self.obs.observed[i]))
                .collect(),
        };
        ImplicitState { model, corrected }
    }

    /// The whitened system of feature `i` at `x` for the model `u`.
    fn feature_system(
        &self,
        u: &M::Model,
        i: usize,
        x: &SVector<f64, D>,
    ) -> FeatureSystem<D, K, P> {
        let (c, a, b) = self.model.constraint(u, x);
        let r = (x - self.obs.observed[i]).component_div(&self.obs.sigma);
        let a = SMatrix::from_fn(|row, col| a[(row, col)] * self.obs.sigma[col]);
        FeatureSystem { r, c, a, b }
    }

    /// The Mahalanobis-closest feature to observation `i` on the constraint surface of `u`,
    /// by iterated first-order projection from `start`.
    pub fn project(&self, u: &M::Model, i: usize, start: &SVector<f64, D>) -> SVector<f64, D> {
        let mut x = *start;
        for _ in 0..8 {
            let s = self.feature_system(u, i, &x);
            let Some(ch) = (s.a * s.a.transpose()).cholesky() else {
                break;
            };
            // y = Âᵀ (ÂÂᵀ)⁻¹ (Â r − c): the whitened correction from the observation.
            let rhs = s.a * s.r - s.c;
            let y = s.a.transpose() * ch.solve(&rhs);
            let next = self.obs.observed[i] + y.component_mul(&self.obs.sigma);
            let moved = (next - x).component_div(&self.obs.sigma).amax();
            x = next;
            if moved < 1e-12 {
                break;
            }
        }
        x
    }

    /// The reduced (Sampson) residual of observation `i` for the model `u`.
    fn reduced_residual(&self, u: &M::Model, i: usize) -> SVector<f64, K> {
        let x = &self.obs.observed[i];
        if let Some(e) = self.model.reduced_residual(u, x, &self.obs.sigma, None) {
            return e;
        }
        let s = self.feature_system(u, i, x);
        // −L⁻¹ c with L Lᵀ = Â Âᵀ; zero where the constraint normals are dependent.
        (s.a * s.a.transpose())
            .cholesky()
            .and_then(|ch| ch.l().solve_lower_triangular(&s.c))
            .map_or_else(SVector::zeros, |e| -e)
    }

    /// The reduced residual of observation `i` and its Jacobian (`K × P`): closed form when
    /// the model provides it, otherwise central differences through the retraction, exact to
    /// first order along every admissible (tangent, non-gauge) direction.
    fn reduced_system(&self, u: &M::Model, i: usize) -> (SVector<f64, K>, SMatrix<f64, K, P>) {
        let x = &self.obs.observed[i];
        let mut jm = SMatrix::<f64, K, P>::zeros();
        if let Some(e) = self
            .model
            .reduced_residual(u, x, &self.obs.sigma, Some(&mut jm))
        {
            return (e, jm);
        }
        let h = 1e-6;
        let mut delta = [0.0; P];
        for k in 0..P {
            delta[k] = h;
            let plus = self.reduced_residual(&self.model.retract(u, &delta), i);
            delta[k] = -h;
            let minus = self.reduced_residual(&self.model.retract(u, &delta), i);
            delta[k] = 0.0;
            jm.set_column(k, &((plus - minus) / (2.0 * h)));
        }
        (self.reduced_residual(u, i), jm)
    }

    /// The reduced feature system of the direct method around the corrected feature `x`:
    /// `L⁻¹(Â r − c)` and `−L⁻¹ B` (zero where the constraint normals are dependent).
    fn direct_system(
        &self,
        u: &M::Model,
        i: usize,
        x: &SVector<f64, D>,
    ) -> (SVector<f64, K>, SMatrix<f64, K, P>) {
        let f = self.feature_system(u, i, x);
        let Some(ch) = (f.a * f.a.transpose()).cholesky() else {
            return (SVector::zeros(), SMatrix::zeros());
        };
        let l = ch.l();
        let e = l
            .solve_lower_triangular(&(f.a * f.r - f.c))
            .unwrap_or_else(SVector::zeros);
        let jac = -l
            .solve_lower_triangular(&f.b)
            .unwrap_or_else(SMatrix::zeros);
        (e, jac)
    }
}

impl<M, const D: usize, const K: usize, const P: usize> Problem for ImplicitProblem<'_, M, D, K, P>
where
    M: ImplicitModel<D, K, P>,
{
    type State = ImplicitState<M::Model, D>;
    fn dim(&self) -> usize {
        P
    }
    fn groups(&self) -> usize {
        self.obs.observed.len()
    }
    fn group_dim(&self) -> usize {
        K
    }
    fn linearize_group(&self, s: &Self::State, i: usize, e: &mut [f64], jac: &mut [f64]) {
        let (ev, jm) = match self.method {
            OptimalMethod::Reduced => self.reduced_system(&s.model, i),
            OptimalMethod::Direct => self.direct_system(&s.model, i, &s.corrected[i]),
        };
        e.copy_from_slice(ev.as_slice());
        jac.copy_from_slice(jm.transpose().as_slice());
    }
    fn group_cost(&self, s: &Self::State, i: usize) -> f64 {
        match self.method {
            OptimalMethod::Reduced => self.reduced_residual(&s.model, i).norm_squared(),
            OptimalMethod::Direct => (s.corrected[i] - self.obs.observed[i])
                .component_div(&self.obs.sigma)
                .norm_squared(),
        }
    }
    fn constraints(&self, s: &Self::State) -> (Vec<f64>, DMatrix<f64>) {
        self.model.model_constraints(&s.model)
    }
    fn gauge(&self, s: &Self::State) -> DMatrix<f64> {
        self.model.gauge(&s.model)
    }
    fn retract(&self, s: &Self::State, delta: &[f64]) -> Self::State {
        let model = self.model.retract(&s.model, delta);
        let corrected = (0..s.corrected.len())
            .map(|i| self.project(&model, i, &s.corrected[i]))
            .collect();
        ImplicitState { model, corrected }
    }
}

/// Which numerical method fits an implicit model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OptimalMethod {
    /// Minimize the first-order (Sampson, gradient-weighted) error over the model alone.
    Reduced,
    /// Minimize the exact geometric error over the model and corrected features (gold
    /// standard), with per-feature elimination. The default.
    #[default]
    Direct,
}

/// The result of [`fit_implicit`].
#[derive(Debug, Clone)]
pub struct ImplicitFit<T, const D: usize> {
    /// The fitted model.
    pub model: T,
    /// The search report.
    pub summary: Summary,
    /// Squared normalized error of each feature at the solution (χ² units).
    pub residuals_sq: Vec<f64>,
    /// Corrected, exactly consistent features (direct method only).
    pub corrected: Option<Vec<SVector<f64, D>>>,
    /// First-order covariance of the local step parameters (`P × P`).
    pub covariance: DMatrix<f64>,
}

/// Fits an implicit model to observations by the reduced or the direct method from `start`,
/// and evaluates the residuals and the covariance at the solution (from the search's last
/// linearization when it converged).
pub fn fit_implicit<M, const D: usize, const K: usize, const P: usize>(
    model: &M,
    obs: &Observations<D>,
    start: M::Model,
    method: OptimalMethod,
    solver: &SolverOptions,
) -> ImplicitFit<M::Model, D>
where
    M: ImplicitModel<D, K, P>,
{
    let problem = ImplicitProblem { model, obs, method };
    let dense = DenseMethod::new(&problem, solver);
    let (state, summary, last) = minimize(&dense, problem.start(start), solver);
    let local = match last {
        Some(local) if summary.termination.converged() => local,
        _ => dense.linearize(&state),
    };
    ImplicitFit {
        residuals_sq: (0..problem.groups())
            .map(|i| problem.group_cost(&state, i))
            .collect(),
        covariance: local.covariance(),
        corrected: (method == OptimalMethod::Direct).then_some(state.corrected),
        model: state.model,
        summary,
    }
}
