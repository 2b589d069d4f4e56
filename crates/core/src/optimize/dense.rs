//! The dense numerical method: Givens QR of the stacked effective system, with the internal
//! constraints and the gauge eliminated locally — the method every [`Problem`] of the library
//! uses today.
//!
//! At a state:
//! 1. every group is linearized and its effective residual/Jacobian formed ([`apply_robust`]);
//!    the rows `[J̃_i | ẽ_i]` are folded by Givens rotations into an upper-triangular
//!    `(p+1) × (p+1)` factor — a QR factorization of the stacked system that never stores it.
//!    Groups are processed in fixed chunks whose factors are merged in chunk order, so the
//!    result does not depend on the number of threads;
//! 2. the linearized constraints `K δ = −k` and the gauge conditions `Gᵀ δ = 0` are eliminated:
//!    `δ = δ₀ + Z z` with `δ₀` their minimum-norm solution and `Z` an orthonormal basis of their
//!    null space (SVD, which also tolerates redundant constraint rows);
//! 3. the reduced problem `min ‖R Z z + (R δ₀ + q)‖² + μ ‖z‖²` is solved through the SVD of
//!    `R Z`, so each damping trial costs `O(p²)` and rank deficiency is handled by the
//!    damping rather than by failure.

use super::kernel::{apply_robust, Loss};
use super::method::{LocalModel, NumericalMethod};
use super::problem::Problem;
use super::search::SolverOptions;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Groups per chunk of the deterministic parallel accumulation.
const CHUNK: usize = 256;

/// An upper-triangular factor accumulated row by row with Givens rotations.
#[derive(Debug, Clone)]
pub struct GivensTriangle {
    n: usize,
    r: Vec<f64>,
}

impl GivensTriangle {
    /// An empty `n × n` factor.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            r: vec![0.0; n * n],
        }
    }

    /// Folds `row` (length `n`, overwritten) into the factor.
    pub fn push(&mut self, row: &mut [f64]) {
        let n = self.n;
        for k in 0..n {
            let b = row[k];
            if b == 0.0 {
                continue;
            }
            let a = self.r[k * n + k];
            // `hypot` only where the squares leave the normal range.
            let h = (a * a + b * b).sqrt();
            let h = if h.is_normal() { h } else { a.hypot(b) };
            let inv = 1.0 / h;
            let (c, s) = (a * inv, b * inv);
            let rk = &mut self.r[k * n..(k + 1) * n];
            for (rj, xj) in rk[k..].iter_mut().zip(row[k..].iter_mut()) {
                let (a, b) = (*rj, *xj);
                *rj = c * a + s * b;
                *xj = c * b - s * a;
            }
        }
    }

    /// Folds every row of another factor of the same size into this one.
    pub fn merge(&mut self, other: &GivensTriangle) {
        for row in other.r.chunks_exact(other.n) {
            self.push(&mut row.to_vec());
        }
    }

    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.r[i * self.n + j]
    }
}

/// The dense method over a [`Problem`] with the robust kernel of the options.
#[derive(Debug, Clone, Copy)]
pub struct DenseMethod<'a, P> {
    pub(super) problem: &'a P,
    pub(super) loss: Loss,
    pub(super) max_alpha: f64,
}

impl<'a, P: Problem> DenseMethod<'a, P> {
    /// The method for `problem`, with the loss and robust correction limit of `opts`.
    pub fn new(problem: &'a P, opts: &SolverOptions) -> Self {
        Self {
            problem,
            loss: opts.loss,
            max_alpha: opts.max_alpha,
        }
    }
}

impl<P: Problem> NumericalMethod for DenseMethod<'_, P> {
    type State = P::State;
    type Local = DenseLocal;

    fn groups(&self) -> usize {
        self.problem.groups()
    }

    fn cost(&self, state: &P::State) -> f64 {
        robust_cost(self.problem, state, &self.loss)
    }

    /// A non-finite Jacobian or constraint gives a local model without steps (on which the
    /// SVD would not terminate): the search then stops for lack of progress.
    fn linearize(&self, state: &P::State) -> DenseLocal {
        let p = self.problem.dim();
        let (r, q, rest_sq) = factor(self.problem, state, &self.loss, self.max_alpha);
        let finite = r.iter().chain(q.iter()).all(|v| v.is_finite());
        let (k, kjac) = self.problem.constraints(state);
        let gauge = self.problem.gauge(state);
        let space = admissible_steps(p, &k, &kjac, &gauge).filter(|_| finite);
        let finite = space.is_some();
        let (delta0, basis) = space.unwrap_or_else(|| (DVector::zeros(p), DMatrix::zeros(p, 0)));
        // The SVD of the reduced system `R Z z ≈ −b`.
        let a = &r * &basis;
        let b = &r * &delta0 + &q;
        let (s, g, v) = if a.ncols() == 0 {
            (DVector::zeros(0), DVector::zeros(0), DMatrix::zeros(0, 0))
        } else {
            let svd = a.svd(true, true);
            let g = svd.u.expect("requested").transpose() * &b;
            let v = svd.v_t.expect("requested").transpose();
            (svd.singular_values, g, v)
        };
        DenseLocal {
            outside_sq: (b.norm_squared() - g.norm_squared()).max(0.0),
            model_cost: q.norm_squared() + rest_sq,
            rest_sq,
            delta0,
            basis,
            s,
            g,
            v,
            finite,
        }
    }

    fn retract(&self, state: &P::State, delta: &[f64]) -> P::State {
        self.problem.retract(state, delta)
    }

    fn parameter_scale(&self, state: &P::State) -> f64 {
        self.problem.parameter_scale(state)
    }
}

/// The triangular factor of the effective system at `state`: `‖J̃ δ + ẽ‖² = ‖R δ + q‖² + rest²`.
fn factor<P: Problem>(
    problem: &P,
    state: &P::State,
    loss: &Loss,
    max_alpha: f64,
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let p = problem.dim();
    let k = problem.group_dim();
    let n = problem.groups();
    let chunk = |c: usize| {
        let mut tri = GivensTriangle::new(p + 1);
        let mut e = vec![0.0; k];
        let mut jac = vec![0.0; k * p];
        let mut row = vec![0.0; p + 1];
        for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
            problem.linearize_group(state, i, &mut e, &mut jac);
            apply_robust(loss, max_alpha, &mut e, &mut jac, p);
            for r in 0..k {
                row[..p].copy_from_slice(&jac[r * p..(r + 1) * p]);
                row[p] = e[r];
                tri.push(&mut row);
            }
        }
        tri
    };
    let total = chunked(n, chunk)
        .into_iter()
        .reduce(|mut total, tri| {
            total.merge(&tri);
            total
        })
        .unwrap_or_else(|| GivensTriangle::new(p + 1));
    let r = DMatrix::from_fn(p, p, |i, j| total.get(i, j));
    let q = DVector::from_fn(p, |i, _| total.get(i, p));
    let rest = total.get(p, p);
    (r, q, rest * rest)
}

/// `Σ_i ρ(‖e_i‖²)` at `state`, summed in a fixed order.
pub fn robust_cost<P: Problem>(problem: &P, state: &P::State, loss: &Loss) -> f64 {
    let n = problem.groups();
    let chunk = |c: usize| -> f64 {
        (c * CHUNK..((c + 1) * CHUNK).min(n))
            .map(|i| loss.rho(problem.group_cost(state, i)))
            .sum()
    };
    chunked(n, chunk).iter().sum()
}

/// `f` of every chunk of `n` groups, in chunk order; in parallel when there are several.
fn chunked<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    let chunks = n.div_ceil(CHUNK);
    if chunks > 1 {
        (0..chunks).into_par_iter().map(f).collect()
    } else {
        (0..chunks).map(f).collect()
    }
}

/// An orthonormal basis (`p × (p − rank K)`) of the steps that satisfy the problem's
/// linearized internal constraints to first order (gauge directions included); no columns
/// when the constraints are not finite.
pub(crate) fn constraint_tangent_basis<P: Problem>(problem: &P, state: &P::State) -> DMatrix<f64> {
    let (k, kjac) = problem.constraints(state);
    let p = problem.dim();
    admissible_steps(p, &k, &kjac, &DMatrix::zeros(p, 0))
        .map_or_else(|| DMatrix::zeros(p, 0), |(_, basis)| basis)
}

/// The admissible steps `δ = δ₀ + Z z`: the minimum-norm solution `δ₀` of `K δ = −k`,
/// `Gᵀ δ = 0` and an orthonormal basis `Z` of the null space of `[K; Gᵀ]` (gauge columns
/// normalized); `None` when an entry is not finite.
fn admissible_steps(
    p: usize,
    k: &[f64],
    kjac: &DMatrix<f64>,
    gauge: &DMatrix<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let finite = |v: &f64| v.is_finite();
    if !(k.iter().all(finite) && kjac.iter().all(finite) && gauge.iter().all(finite)) {
        return None;
    }
    let rows = kjac.nrows() + gauge.ncols();
    if rows == 0 {
        return Some((DVector::zeros(p), DMatrix::identity(p, p)));
    }
    // Pad to a square matrix so that the SVD returns a full right basis.
    let mut c = DMatrix::zeros(rows.max(p), p);
    let mut d = DVector::zeros(rows.max(p));
    c.rows_mut(0, kjac.nrows()).copy_from(kjac);
    for (di, ki) in d.iter_mut().zip(k) {
        *di = -ki;
    }
    for g in 0..gauge.ncols() {
        let norm = gauge.column(g).norm();
        if norm > 0.0 {
            c.row_mut(kjac.nrows() + g)
                .copy_from(&(gauge.column(g).transpose() / norm));
        }
    }
    let svd = c.svd(true, true);
    let tol = 1e-10 * svd.singular_values.max().max(f64::MIN_POSITIVE);
    let vt = svd.v_t.as_ref().expect("requested");
    let null: Vec<usize> = (0..p).filter(|&i| svd.singular_values[i] <= tol).collect();
    Some((
        svd.solve(&d, tol).expect("requested"),
        DMatrix::from_fn(p, null.len(), |r, j| vt[(null[j], r)]),
    ))
}

/// The dense local model on the admissible steps `δ = δ₀ + Z z`, through the SVD
/// `R Z = U diag(s) Vᵀ` of the reduced system `R Z z ≈ −b`, `b = R δ₀ + q`.
pub struct DenseLocal {
    delta0: DVector<f64>,
    basis: DMatrix<f64>,
    s: DVector<f64>,
    /// `Uᵀ b`.
    g: DVector<f64>,
    v: DMatrix<f64>,
    /// `‖b‖² − ‖Uᵀ b‖²`, the part of `b` outside the range of `R Z`.
    outside_sq: f64,
    model_cost: f64,
    rest_sq: f64,
    /// Whether the linearization was finite (otherwise no step is offered).
    finite: bool,
}

impl DenseLocal {
    /// The full step `δ₀ + Z V zp` for the coefficients `zp` in the singular basis.
    fn full_step(&self, zp: &DVector<f64>) -> Vec<f64> {
        (&self.delta0 + &self.basis * (&self.v * zp))
            .as_slice()
            .to_vec()
    }

    /// Singular values above `1e-12` of the largest (the numerical rank's).
    fn significant(&self) -> impl Iterator<Item = usize> + '_ {
        let smax = self.s.iter().fold(0.0f64, |m, &s| m.max(s));
        (0..self.s.len()).filter(move |&i| self.s[i] > 1e-12 * smax)
    }

    /// The undamped Gauss–Newton step on the admissible space: the minimizer of the
    /// linearized cost `‖J̃ δ + ẽ‖²` subject to `K δ = −k` and `Gᵀ δ = 0` (minimum-norm within
    /// any remaining rank deficiency). This is one SQP step of the constrained problem.
    pub fn gauss_newton(&self) -> Vec<f64> {
        let mut zp = DVector::zeros(self.s.len());
        for i in self.significant() {
            zp[i] = -self.g[i] / self.s[i];
        }
        self.full_step(&zp)
    }
}

impl LocalModel for DenseLocal {
    type Covariance = DMatrix<f64>;

    fn model_cost(&self) -> f64 {
        self.model_cost
    }

    /// `z(μ) = −V diag(s/(s² + μ)) Uᵀb`: `D = Z`-coordinates (Levenberg's identity damping on
    /// the admissible space).
    fn step(&self, damping: f64) -> Option<(Vec<f64>, f64)> {
        if !self.finite {
            return None;
        }
        let mut zp = DVector::zeros(self.s.len());
        let mut predicted = self.outside_sq;
        for i in 0..self.s.len() {
            let (s, g) = (self.s[i], self.g[i]);
            let den = s * s + damping;
            if den > 0.0 {
                zp[i] = -s * g / den;
                let left = g * damping / den;
                predicted += left * left;
            } else {
                predicted += g * g;
            }
        }
        Some((self.full_step(&zp), predicted + self.rest_sq))
    }

    /// `‖(R Z)ᵀ b‖_∞` (infinite for a non-finite linearization).
    fn gradient_max(&self) -> f64 {
        if !self.finite {
            return f64::INFINITY;
        }
        (&self.v * self.s.component_mul(&self.g)).amax()
    }

    fn restoration_norm(&self) -> f64 {
        self.delta0.norm()
    }

    /// The largest squared singular value of `R Z`.
    fn curvature(&self) -> f64 {
        self.s.iter().fold(0.0f64, |m, &s| m.max(s * s))
    }

    fn model_dof(&self) -> usize {
        self.basis.ncols()
    }

    /// `Z (Zᵀ J̃ᵀ J̃ Z)⁺ Zᵀ` (`p × p`, rank `p − constraints − gauge`), singular values below
    /// `1e-12` of the largest dropped.
    fn covariance(&self) -> DMatrix<f64> {
        let mut inner = DMatrix::zeros(self.v.nrows(), self.v.nrows());
        for i in self.significant() {
            let col = self.v.column(i);
            inner += col * col.transpose() / (self.s[i] * self.s[i]);
        }
        &self.basis * inner * self.basis.transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn givens_factor_reproduces_normal_equations() {
        let rows = [
            [1.0, 2.0, 0.5],
            [0.3, -1.0, 2.0],
            [4.0, 0.1, -0.2],
            [0.0, 1.0, 1.0],
        ];
        let mut tri = GivensTriangle::new(3);
        for r in rows {
            let mut r = r;
            tri.push(&mut r);
        }
        let a = DMatrix::from_fn(4, 3, |i, j| rows[i][j]);
        let r = DMatrix::from_fn(3, 3, |i, j| tri.get(i, j));
        let diff = a.transpose() * &a - r.transpose() * &r;
        assert!(diff.amax() < 1e-12);
    }
}
