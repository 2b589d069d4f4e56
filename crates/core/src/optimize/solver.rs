//! Levenberg–Marquardt over a [`Problem`], with internal constraints and gauge handled by local
//! elimination, robust kernels through Triggs' effective residuals, and a [`Summary`].
//!
//! One iteration:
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
//!    damping rather than by failure;
//! 4. the step is accepted when the true robust cost decreases; the damping follows Nielsen's
//!    gain-ratio rule.

use super::kernel::{apply_robust, Loss, RobustCorrection};
use super::problem::Problem;
use super::summary::{Summary, Termination};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Groups per chunk of the deterministic parallel accumulation.
const CHUNK: usize = 256;

/// Options of the Levenberg–Marquardt search. The defaults suit σ-normalized residuals in
/// standardized coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Iteration (linearization) limit. Default 100.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction. Default 1e-12.
    pub cost_tolerance: f64,
    /// Stop when `‖δ‖ ≤ tol · (scale + tol)`. Default 1e-12.
    pub step_tolerance: f64,
    /// Stop when the projected gradient's largest entry is below this. Default 1e-14.
    pub gradient_tolerance: f64,
    /// Initial damping relative to the largest squared singular value. Default 1e-8.
    pub initial_damping: f64,
    /// Robust kernel applied to each group. Default squared.
    pub loss: Loss,
    /// How the kernel enters the Gauss–Newton step. Default clamped Triggs correction.
    pub correction: RobustCorrection,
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
            correction: RobustCorrection::default(),
        }
    }
}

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
            let h = a.hypot(b);
            let (c, s) = (a / h, b / h);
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
        let mut row = vec![0.0; self.n];
        for k in 0..other.n {
            row.copy_from_slice(&other.r[k * other.n..(k + 1) * other.n]);
            self.push(&mut row);
        }
    }

    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.r[i * self.n + j]
    }
}

/// The linearized, compressed problem at one state: `‖J̃ δ + ẽ‖² = ‖R δ + q‖² + rest²`.
struct Linearization {
    r: DMatrix<f64>,
    q: DVector<f64>,
    rest_sq: f64,
    robust_cost: f64,
}

fn linearize<P: Problem>(problem: &P, state: &P::State, opts: &SolverOptions) -> Linearization {
    let p = problem.dim();
    let k = problem.group_dim();
    let n = problem.groups();
    let chunks: Vec<(GivensTriangle, f64)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut tri = GivensTriangle::new(p + 1);
            let mut e = vec![0.0; k];
            let mut jac = vec![0.0; k * p];
            let mut row = vec![0.0; p + 1];
            let mut cost = 0.0;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                problem.linearize_group(state, i, &mut e, &mut jac);
                cost += apply_robust(&opts.loss, &opts.correction, &mut e, &mut jac, p);
                for r in 0..k {
                    row[..p].copy_from_slice(&jac[r * p..(r + 1) * p]);
                    row[p] = e[r];
                    tri.push(&mut row);
                }
            }
            (tri, cost)
        })
        .collect();
    let mut total = GivensTriangle::new(p + 1);
    let mut robust_cost = 0.0;
    for (tri, cost) in &chunks {
        total.merge(tri);
        robust_cost += cost;
    }
    let r = DMatrix::from_fn(p, p, |i, j| total.get(i, j));
    let q = DVector::from_fn(p, |i, _| total.get(i, p));
    let rest = total.get(p, p);
    Linearization {
        r,
        q,
        rest_sq: rest * rest,
        robust_cost,
    }
}

/// `Σ_i ρ(‖e_i‖²)` at `state`, summed in a fixed order.
pub fn robust_cost<P: Problem>(problem: &P, state: &P::State, loss: &Loss) -> f64 {
    let n = problem.groups();
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            (c * CHUNK..((c + 1) * CHUNK).min(n))
                .map(|i| loss.rho(problem.group_cost(state, i)))
                .sum()
        })
        .collect();
    parts.iter().sum()
}

/// The affine set of admissible steps `δ = δ₀ + Z z`.
struct StepSpace {
    delta0: DVector<f64>,
    basis: DMatrix<f64>,
}

fn step_space<P: Problem>(problem: &P, state: &P::State) -> StepSpace {
    let p = problem.dim();
    let (k, kjac) = problem.constraints(state);
    let gauge = problem.gauge(state);
    let rows = kjac.nrows() + gauge.ncols();
    if rows == 0 {
        return StepSpace {
            delta0: DVector::zeros(p),
            basis: DMatrix::identity(p, p),
        };
    }
    // Pad to a square matrix so that the SVD returns a full right basis.
    let size = rows.max(p);
    let mut c = DMatrix::zeros(size, p);
    let mut d = DVector::zeros(size);
    for i in 0..kjac.nrows() {
        c.row_mut(i).copy_from(&kjac.row(i));
        d[i] = -k[i];
    }
    for g in 0..gauge.ncols() {
        let norm = gauge.column(g).norm();
        if norm > 0.0 {
            c.row_mut(kjac.nrows() + g)
                .copy_from(&(gauge.column(g).transpose() / norm));
        }
    }
    let svd = c.svd(true, true);
    let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let smax = svd.singular_values.max();
    let tol = 1e-10 * smax.max(f64::MIN_POSITIVE);
    let mut delta0 = DVector::zeros(p);
    let mut null = Vec::new();
    for (i, &s) in svd.singular_values.iter().enumerate() {
        let v = vt.row(i).transpose();
        if s > tol {
            delta0 += &v * (u.column(i).dot(&d) / s);
        } else {
            null.push(v);
        }
    }
    let basis = if null.is_empty() {
        DMatrix::zeros(p, 0)
    } else {
        DMatrix::from_columns(&null)
    };
    StepSpace { delta0, basis }
}

/// The SVD of the reduced system `R Z z ≈ −b` and the solution for a damping `μ`.
struct ReducedSystem {
    s: DVector<f64>,
    g: DVector<f64>,
    v: DMatrix<f64>,
    outside_sq: f64,
}

impl ReducedSystem {
    fn new(a: &DMatrix<f64>, b: &DVector<f64>) -> Self {
        if a.ncols() == 0 {
            return Self {
                s: DVector::zeros(0),
                g: DVector::zeros(0),
                v: DMatrix::zeros(0, 0),
                outside_sq: b.norm_squared(),
            };
        }
        let svd = a.clone().svd(true, true);
        let u = svd.u.expect("requested");
        let v = svd.v_t.expect("requested").transpose();
        let g = u.transpose() * b;
        let outside_sq = (b.norm_squared() - g.norm_squared()).max(0.0);
        Self {
            s: svd.singular_values,
            g,
            v,
            outside_sq,
        }
    }

    /// `z(μ)` and the predicted `‖R Z z + b‖²`.
    fn solve(&self, mu: f64) -> (DVector<f64>, f64) {
        let mut zp = DVector::zeros(self.s.len());
        let mut predicted = self.outside_sq;
        for i in 0..self.s.len() {
            let (s, g) = (self.s[i], self.g[i]);
            let den = s * s + mu;
            if den > 0.0 {
                zp[i] = -s * g / den;
                let left = g * mu / den;
                predicted += left * left;
            } else {
                predicted += g * g;
            }
        }
        (&self.v * zp, predicted)
    }

    /// Largest entry of the reduced gradient `(R Z)ᵀ b`.
    fn gradient_max(&self) -> f64 {
        let grad = DVector::from_fn(self.s.len(), |i, _| self.s[i] * self.g[i]);
        (&self.v * grad).amax()
    }
}

/// Minimizes `Σ_i ρ(‖e_i‖²)` over the problem's model from `start`.
pub fn solve<P: Problem>(
    problem: &P,
    start: P::State,
    opts: &SolverOptions,
) -> (P::State, Summary) {
    let p = problem.dim();
    let mut state = start;
    let mut cost = robust_cost(problem, &state, &opts.loss);
    let initial_cost = cost;
    let mut summary = Summary {
        iterations: 0,
        accepted_steps: 0,
        rejected_steps: 0,
        initial_cost,
        final_cost: cost,
        termination: Termination::MaxIterations,
        groups: problem.groups(),
        model_dof: 0,
    };
    let mut mu = -1.0;
    let mut nu = 2.0;
    let zero_cost = 1e-28 * problem.groups().max(1) as f64;
    'outer: while summary.iterations < opts.max_iterations {
        if cost <= zero_cost {
            summary.termination = Termination::ZeroCost;
            break;
        }
        summary.iterations += 1;
        let lin = linearize(problem, &state, opts);
        let space = step_space(problem, &state);
        summary.model_dof = space.basis.ncols();
        let a = &lin.r * &space.basis;
        let b = &lin.r * &space.delta0 + &lin.q;
        let reduced = ReducedSystem::new(&a, &b);
        if reduced.gradient_max() <= opts.gradient_tolerance && space.delta0.norm() == 0.0 {
            summary.termination = Termination::GradientConverged;
            break;
        }
        let current_model = lin.q.norm_squared() + lin.rest_sq;
        if mu < 0.0 {
            let smax = reduced.s.iter().fold(0.0f64, |m, &s| m.max(s * s));
            mu = opts.initial_damping * smax.max(f64::MIN_POSITIVE);
        }
        let _ = lin.robust_cost;
        for _attempt in 0..40 {
            let (z, predicted) = reduced.solve(mu);
            let delta = &space.delta0 + &space.basis * z;
            let scale = problem.parameter_scale(&state);
            let step_norm = delta.norm();
            let trial = problem.retract(&state, delta.as_slice());
            let trial_cost = robust_cost(problem, &trial, &opts.loss);
            let predicted_gain = current_model - (predicted + lin.rest_sq);
            let actual_gain = cost - trial_cost;
            if trial_cost.is_finite() && actual_gain >= 0.0 {
                let ratio = if predicted_gain > 0.0 {
                    actual_gain / predicted_gain
                } else {
                    1.0
                };
                mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * ratio - 1.0).powi(3));
                nu = 2.0;
                state = trial;
                summary.accepted_steps += 1;
                let old = cost;
                cost = trial_cost;
                if actual_gain <= opts.cost_tolerance * old {
                    summary.termination = Termination::CostConverged;
                    break 'outer;
                }
                if step_norm <= opts.step_tolerance * (scale + opts.step_tolerance) {
                    summary.termination = Termination::StepConverged;
                    break 'outer;
                }
                continue 'outer;
            }
            summary.rejected_steps += 1;
            if step_norm <= opts.step_tolerance * (scale + opts.step_tolerance) {
                summary.termination = Termination::StepConverged;
                break 'outer;
            }
            mu *= nu;
            nu *= 2.0;
        }
        summary.termination = Termination::NoProgress;
        break;
    }
    if p == 0 {
        summary.termination = Termination::GradientConverged;
    }
    summary.final_cost = cost;
    (state, summary)
}

/// One undamped Gauss–Newton step at `state` on the admissible space: the minimizer of the
/// linearized cost `‖J̃ δ + ẽ‖²` subject to `K δ = −k` and `Gᵀ δ = 0` (minimum-norm within any
/// remaining rank deficiency). This is one SQP step of the constrained problem.
pub fn gauss_newton_step<P: Problem>(
    problem: &P,
    state: &P::State,
    opts: &SolverOptions,
) -> Vec<f64> {
    let lin = linearize(problem, state, opts);
    let space = step_space(problem, state);
    let a = &lin.r * &space.basis;
    let b = &lin.r * &space.delta0 + &lin.q;
    let reduced = ReducedSystem::new(&a, &b);
    let smax = reduced.s.iter().fold(0.0f64, |m, &s| m.max(s));
    let mut zp = DVector::zeros(reduced.s.len());
    for i in 0..reduced.s.len() {
        if reduced.s[i] > 1e-12 * smax {
            zp[i] = -reduced.g[i] / reduced.s[i];
        }
    }
    let delta = &space.delta0 + &space.basis * (&reduced.v * zp);
    delta.as_slice().to_vec()
}

/// Covariance of the step parameters at `state` (`p × p`): `Z (Zᵀ J̃ᵀ J̃ Z)⁺ Zᵀ`, the inverse
/// Gauss–Newton Hessian restricted to the directions allowed by the constraints and gauge.
/// With σ-normalized residuals this is the first-order covariance of the estimate, of rank
/// `p − constraints − gauge`.
pub fn covariance<P: Problem>(problem: &P, state: &P::State, opts: &SolverOptions) -> DMatrix<f64> {
    let lin = linearize(problem, state, opts);
    let space = step_space(problem, state);
    let a = &lin.r * &space.basis;
    if a.ncols() == 0 {
        return DMatrix::zeros(problem.dim(), problem.dim());
    }
    let svd = a.svd(false, true);
    let v = svd.v_t.expect("requested").transpose();
    let smax = svd.singular_values.max();
    let mut inner = DMatrix::zeros(v.nrows(), v.nrows());
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s > 1e-12 * smax {
            let col = v.column(i);
            inner += col * col.transpose() / (s * s);
        }
    }
    &space.basis * inner * space.basis.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fit a circle (centre, radius) to noisy points: residual = distance − radius, with the
    /// gauge-free parametrization (cx, cy, r) and an artificial constraint cx = cy in one test.
    struct Circle {
        pts: Vec<(f64, f64)>,
        tie_centre: bool,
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

    fn circle_points(outliers: usize) -> Vec<(f64, f64)> {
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
        let cov = covariance(&problem, &s, &SolverOptions::default());
        // No variance along the constrained direction (1, −1, 0).
        let d = nalgebra::Vector3::new(1.0, -1.0, 0.0);
        let dm = DVector::from_column_slice(d.as_slice());
        assert!((dm.transpose() * &cov * &dm)[0].abs() < 1e-20);
    }

    #[test]
    fn robust_kernels_reject_outliers() {
        let problem = Circle {
            pts: circle_points(6),
            tie_centre: false,
        };
        let plain = solve(&problem, [2.2, 1.8, 3.2], &SolverOptions::default()).0;
        for correction in [
            RobustCorrection::Reweighting,
            RobustCorrection::Full,
            RobustCorrection::default(),
        ] {
            let opts = SolverOptions {
                loss: Loss::Cauchy { scale: 0.05 },
                correction,
                ..Default::default()
            };
            let (s, summary) = solve(&problem, [2.2, 1.8, 3.2], &opts);
            assert!(
                (s[2] - 3.0).abs() < 0.01 && (s[0] - 2.0).abs() < 0.01,
                "{correction:?}: {s:?} {summary:?}"
            );
        }
        assert!(
            (plain[0] - 2.0).abs() > 0.05,
            "outliers should bias least squares"
        );
    }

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
