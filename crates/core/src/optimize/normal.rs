//! The small dense numerical method: damped normal equations of fixed size, for small
//! unconstrained, gauge-free problems solved many times over (the optimal point of a track
//! for fixed cameras, inside every step of a bundle).
//!
//! At a state the groups' effective residuals and Jacobians ([`apply_robust`]) are summed into
//! `H = J̃ᵀJ̃` (`N × N`), `g = J̃ᵀẽ` and `‖ẽ‖²`; the damped step solves `(H + μ I) δ = −g` by
//! Cholesky (Levenberg's identity damping, as [`super::DenseMethod`] on its admissible space),
//! and the model cost is `m(δ) = ‖ẽ‖² + 2 gᵀδ + δᵀHδ`. Forming `H` squares the condition number,
//! which is harmless for the few well-scaled parameters this method is meant for and saves the
//! QR/SVD machinery of the general method; nothing is allocated but the step.

use super::dense::DenseMethod;
use super::kernel::apply_robust;
use super::method::{LocalModel, NumericalMethod};
use super::problem::Problem;
use super::search::SolverOptions;
use nalgebra::{SMatrix, SVector};

/// Largest `group_dim` the method accepts.
const MAX_GROUP_DIM: usize = 8;

/// Damped normal equations of a problem with `N` parameters, no internal constraints and no
/// gauge (module documentation).
///
/// Preconditions: the problem's dimension is `N`, its groups have at most 8 rows, and it
/// declares no constraints or gauge directions (which this method does not eliminate).
#[derive(Debug, Clone, Copy)]
pub struct NormalCholesky<'a, P, const N: usize>(DenseMethod<'a, P>);

impl<'a, P: Problem, const N: usize> NormalCholesky<'a, P, N> {
    /// The method for `problem`, with the loss and robust correction limit of `opts`.
    pub fn new(problem: &'a P, opts: &SolverOptions) -> Self {
        Self(DenseMethod::new(problem, opts))
    }
}

/// The normal equations at one state.
#[derive(Debug, Clone, Copy)]
pub struct NormalLocal<const N: usize> {
    h: SMatrix<f64, N, N>,
    g: SVector<f64, N>,
    cost: f64,
}

impl<P: Problem, const N: usize> NumericalMethod for NormalCholesky<'_, P, N> {
    type State = P::State;
    type Local = NormalLocal<N>;

    fn groups(&self) -> usize {
        self.0.groups()
    }

    fn cost(&self, state: &P::State) -> f64 {
        self.0.cost(state)
    }

    fn linearize(&self, state: &P::State) -> NormalLocal<N> {
        let DenseMethod {
            problem,
            loss,
            max_alpha,
        } = &self.0;
        let k = problem.group_dim();
        let mut e = [0.0; MAX_GROUP_DIM];
        let mut jac = [[0.0; N]; MAX_GROUP_DIM];
        let mut local = NormalLocal {
            h: SMatrix::zeros(),
            g: SVector::zeros(),
            cost: 0.0,
        };
        for i in 0..problem.groups() {
            let jac = jac.as_flattened_mut();
            problem.linearize_group(state, i, &mut e[..k], &mut jac[..k * N]);
            apply_robust(loss, *max_alpha, &mut e[..k], &mut jac[..k * N], N);
            for r in 0..k {
                let row = SVector::<f64, N>::from_column_slice(&jac[r * N..(r + 1) * N]);
                local.h += row * row.transpose();
                local.g += row * e[r];
                local.cost += e[r] * e[r];
            }
        }
        local
    }

    fn retract(&self, state: &P::State, delta: &[f64]) -> P::State {
        self.0.retract(state, delta)
    }

    fn parameter_scale(&self, state: &P::State) -> f64 {
        self.0.parameter_scale(state)
    }
}

impl<const N: usize> LocalModel for NormalLocal<N> {
    type Covariance = SMatrix<f64, N, N>;

    fn model_cost(&self) -> f64 {
        self.cost
    }

    /// `δ = −(H + μ I)⁻¹ g`; `None` when the damped matrix is not numerically positive
    /// definite (the search then raises the damping).
    fn step(&self, damping: f64) -> Option<(Vec<f64>, f64)> {
        let damped = self.h + SMatrix::<f64, N, N>::identity() * damping;
        let delta = -damped.cholesky()?.solve(&self.g);
        let predicted = self.cost + 2.0 * self.g.dot(&delta) + delta.dot(&(self.h * delta));
        Some((delta.as_slice().to_vec(), predicted))
    }

    fn gradient_max(&self) -> f64 {
        self.g.amax()
    }

    fn restoration_norm(&self) -> f64 {
        0.0
    }

    /// The largest diagonal entry of `H` (within a factor `N` of its largest eigenvalue).
    fn curvature(&self) -> f64 {
        self.h.diagonal().max()
    }

    fn model_dof(&self) -> usize {
        N
    }

    /// `H⁻¹` (zero when `H` is singular).
    fn covariance(&self) -> SMatrix<f64, N, N> {
        self.h
            .cholesky()
            .map_or_else(SMatrix::zeros, |c| c.inverse())
    }
}
