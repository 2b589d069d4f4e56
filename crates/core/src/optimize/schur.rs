//! The sparse numerical method of bundle adjustment: camera and point blocks, the points
//! eliminated by their 3 × 3 blocks, and the reduced camera system solved by dense or sparse
//! Cholesky (faer) — the "sparse method under the same search" of [`super::NumericalMethod`]'s
//! module, for any [`BundleProblem`].
//!
//! A bundle problem has `m` camera blocks (camera `i` with a local step of `c_i` parameters;
//! `c_i` may differ between cameras so that a gauge can hold some parameters, and may be 0),
//! `n` point blocks of 3 parameters and `V` observations, each of one camera `i` and one point
//! `j` with a whitened residual `e ∈ ℝ²`, a camera Jacobian `A = ∂e/∂δc_i` (`2 × c_i`) and a
//! point Jacobian `B = ∂e/∂δp_j` (`2 × 3`). The step is `δ = (δc_0, …, δc_{m−1}, δp_0, …,
//! δp_{n−1})`.
//!
//! At a state, [`SchurMethod`] linearizes every observation, applies the robust correction of
//! the loss ([`apply_robust`]: `ẽ`, `Ã`, `B̃`) and accumulates
//!
//! `U_i = Σ_k Ãᵀ Ã`, `V_j = Σ_k B̃ᵀ B̃`, `W_k = Ãᵀ B̃` (one per observation), `g_c,i = Σ_k Ãᵀ ẽ`,
//! `g_p,j = Σ_k B̃ᵀ ẽ`,
//!
//! the blocks of `JᵀJ` and `g = Jᵀẽ` of the stacked effective system. The damped step solves
//! `(JᵀJ + μ D²) δ = −g` with Marquardt's scaling `D² = diag(JᵀJ)`, each entry clamped to
//! [`DIAGONAL_RANGE`] `= [10⁻⁶, 10³²]` (the range Ceres uses; it keeps the damping of a
//! parameter that no observation constrains positive and bounds it above): with `V*_j = V_j +
//! μ D_j²` and `U*_i = U_i + μ D_i²`, the points are eliminated,
//!
//! `S = U* − Σ_j W_j V*_j⁻¹ W_jᵀ`, `S δc = −g_c + Σ_j W_j V*_j⁻¹ g_p,j`,
//!
//! `S` — the reduced camera system, with a block `(i, i')` only for cameras that share a point —
//! is factored by Cholesky, and the points are back-substituted, `δp_j = −V*_j⁻¹ (g_p,j +
//! Σ_k W_kᵀ δc_i)`. The predicted cost `m(δ) = ‖ẽ‖² + 2 gᵀδ + δᵀ JᵀJ δ` is evaluated exactly,
//! block by block: `δᵀ JᵀJ δ = Σ_i δc_iᵀ U_i δc_i + Σ_j δp_jᵀ V_j δp_j + 2 Σ_k δc_iᵀ W_k δp_j`.
//!
//! The reduced system is factored densely (faer's `LLᵀ`) when it has at most
//! [`ReducedSolver::Auto`]'s `dense_max` rows, and by faer's sparse supernodal Cholesky
//! otherwise, with the fill-reducing ordering and symbolic analysis of its block pattern
//! computed once, when the method is built, and reused by every step of every iteration.
//!
//! Every sum runs in a fixed order: points are processed in parallel, each owning its
//! observations (`V_j`, `W_k`, `g_p,j`, the elimination and back-substitution), cameras in
//! parallel, each owning its observations and its block column of `S` (`U_i`, `g_c,i`);
//! the per-block results are gathered in index order and the factorizations are sequential,
//! so the results do not depend on the number of threads.

use super::kernel::{apply_robust, Loss};
use super::method::{LocalModel, NumericalMethod};
use super::search::SolverOptions;
use crate::error::{MvgError, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Mat, Par, Side};
use nalgebra::{DMatrix, DMatrixView, DVector, DVectorView, Matrix3, SMatrix, Vector3};
use rayon::prelude::*;
use std::sync::Arc;

/// The range `[10⁻⁶, 10³²]` to which each diagonal entry of `JᵀJ` is clamped in Marquardt's
/// scaling `D²`.
pub const DIAGONAL_RANGE: (f64, f64) = (1e-6, 1e32);

/// Camera blocks of at most this many parameters (a projective camera's 11) take the
/// fixed-size path of the point elimination.
const PADDED: usize = 11;

/// Default largest reduced system (rows) that [`ReducedSolver::Auto`] factors densely.
pub const DENSE_MAX: usize = 300;

/// A block-sparse least-squares problem of camera and point blocks (module documentation).
///
/// Preconditions: every observation's camera and point indices are in range; each camera's
/// step dimension is fixed for the problem's lifetime.
pub trait BundleProblem: Sync {
    /// The state of one camera block.
    type Camera: Clone + Send + Sync;
    /// The state of one point block.
    type Point: Clone + Send + Sync;

    /// Number of cameras `m`.
    fn cameras(&self) -> usize;

    /// Number of points `n`.
    fn points(&self) -> usize;

    /// Step dimension `c_i` of camera `i` (0 for a camera held fixed).
    fn camera_dim(&self, camera: usize) -> usize;

    /// Number of observations `V`.
    fn observations(&self) -> usize;

    /// `(camera, point)` of observation `k`.
    fn observation(&self, k: usize) -> (usize, usize);

    /// The whitened residual `e` of observation `k` at the states of its camera and point.
    fn residual(&self, k: usize, camera: &Self::Camera, point: &Self::Point) -> [f64; 2];

    /// Writes observation `k`'s residual `e` and its Jacobian `[A | B]` (`2 × (c_i + 3)`,
    /// row-major: the camera columns, then the point columns) at the states of its camera and
    /// point.
    fn linearize(
        &self,
        k: usize,
        camera: &Self::Camera,
        point: &Self::Point,
        e: &mut [f64; 2],
        jac: &mut [f64],
    );

    /// Camera `i` moved by the step `delta` (`c_i` values), back on its model variety.
    fn retract_camera(&self, camera: usize, state: &Self::Camera, delta: &[f64]) -> Self::Camera;

    /// Point `j` moved by the step `delta`, back on its model variety.
    fn retract_point(&self, point: usize, state: &Self::Point, delta: &[f64; 3]) -> Self::Point;

    /// Typical size of the parameters at `state`, for the relative step test. Default 1.
    fn parameter_scale(&self, _state: &BundleState<Self::Camera, Self::Point>) -> f64 {
        1.0
    }
}

/// The state of a bundle: one block per camera and per point.
#[derive(Debug, Clone, PartialEq)]
pub struct BundleState<C, X> {
    /// Camera blocks, by camera index.
    pub cameras: Vec<C>,
    /// Point blocks, by point index.
    pub points: Vec<X>,
}

/// How the reduced camera system is factored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReducedSolver {
    /// Dense Cholesky when the system has at most `dense_max` rows, sparse Cholesky otherwise.
    Auto {
        /// Largest dense system (rows).
        dense_max: usize,
    },
    /// Always dense Cholesky.
    Dense,
    /// Always sparse Cholesky.
    Sparse,
}

impl Default for ReducedSolver {
    /// `Auto` with [`DENSE_MAX`].
    fn default() -> Self {
        ReducedSolver::Auto {
            dense_max: DENSE_MAX,
        }
    }
}

/// The layout of a bundle problem: observations in point-major order, the blocks they touch,
/// the pattern of the reduced camera system and, for the sparse solver, its symbolic
/// factorization.
#[derive(Debug)]
struct Structure {
    /// Step dimension of each camera.
    dims: Vec<usize>,
    /// Offset of each camera's step (`m + 1` entries); the last is the reduced size.
    cam_off: Vec<usize>,
    /// Observations `(camera, point, index in the problem)`, sorted by point, then camera.
    obs: Vec<(usize, usize, usize)>,
    /// First observation of each point (`n + 1` entries).
    point_start: Vec<usize>,
    /// Observations of each camera, in point order.
    camera_obs: Vec<Vec<usize>>,
    /// Offsets of each observation's `A` (`2 c_i` values) and `W` (`3 c_i`).
    a_off: Vec<usize>,
    w_off: Vec<usize>,
    /// Per camera `i` of positive dimension: the cameras `i' ≥ i` of positive dimension that
    /// share a point with it (`i` first), the rows of its block column in the lower triangle.
    neighbours: Vec<Vec<usize>>,
    /// The lower-triangle pattern of `S` (compressed columns, sorted rows).
    pattern: SymbolicSparseColMat<usize>,
    /// The sparse symbolic factorization, when the sparse solver is used.
    symbolic: Option<SymbolicCholesky<usize>>,
}

impl Structure {
    fn new<P: BundleProblem>(problem: &P, solver: ReducedSolver) -> Result<Self> {
        let (m, n) = (problem.cameras(), problem.points());
        let dims: Vec<usize> = (0..m).map(|i| problem.camera_dim(i)).collect();
        let cam_off = prefix(dims.iter().copied());
        let mut obs: Vec<(usize, usize, usize)> = (0..problem.observations())
            .map(|k| {
                let (i, j) = problem.observation(k);
                assert!(i < m && j < n, "observation {k} of camera {i}, point {j}");
                (i, j, k)
            })
            .collect();
        obs.sort_by_key(|&(i, j, k)| (j, i, k));
        let mut point_start = vec![0; n + 1];
        for &(_, j, _) in &obs {
            point_start[j + 1] += 1;
        }
        for j in 0..n {
            point_start[j + 1] += point_start[j];
        }
        let mut camera_obs = vec![Vec::new(); m];
        for (k, &(i, _, _)) in obs.iter().enumerate() {
            camera_obs[i].push(k);
        }
        let a_off = prefix(obs.iter().map(|o| 2 * dims[o.0]));
        let w_off = prefix(obs.iter().map(|o| 3 * dims[o.0]));
        let mut neighbours: Vec<Vec<usize>> = (0..m)
            .map(|i| if dims[i] > 0 { vec![i] } else { Vec::new() })
            .collect();
        for j in 0..n {
            let seen = &obs[point_start[j]..point_start[j + 1]];
            for (s, &(i, _, _)) in seen.iter().enumerate() {
                if dims[i] == 0 {
                    continue;
                }
                for &(i2, _, _) in &seen[s..] {
                    if i2 > i && dims[i2] > 0 {
                        neighbours[i].push(i2);
                    }
                }
            }
        }
        for list in &mut neighbours {
            list.sort_unstable();
            list.dedup();
        }
        let size = cam_off[m];
        let (mut col_ptr, mut row_idx) = (vec![0usize], Vec::new());
        for i in 0..m {
            for l in 0..dims[i] {
                for &i2 in &neighbours[i] {
                    let first = if i2 == i { l } else { 0 };
                    row_idx.extend((first..dims[i2]).map(|r| cam_off[i2] + r));
                }
                col_ptr.push(row_idx.len());
            }
        }
        let pattern = SymbolicSparseColMat::new_checked(size, size, col_ptr, None, row_idx);
        let sparse = match solver {
            ReducedSolver::Auto { dense_max } => size > dense_max,
            ReducedSolver::Dense => false,
            ReducedSolver::Sparse => true,
        };
        let symbolic = if sparse && size > 0 {
            let analysis = factorize_symbolic_cholesky(
                pattern.as_ref(),
                Side::Lower,
                SymmetricOrdering::Amd,
                Default::default(),
            )
            .map_err(|e| {
                MvgError::degenerate(
                    format!("the reduced camera system ({size} rows) cannot be analysed: {e:?}"),
                    "use the dense solver or a smaller problem",
                )
            })?;
            Some(analysis)
        } else {
            None
        };
        Ok(Self {
            dims,
            cam_off,
            obs,
            point_start,
            camera_obs,
            a_off,
            w_off,
            neighbours,
            pattern,
            symbolic,
        })
    }

    fn points(&self) -> usize {
        self.point_start.len() - 1
    }

    fn reduced_size(&self) -> usize {
        *self.cam_off.last().expect("m + 1 offsets")
    }

    /// Observations of point `j` (internal indices).
    fn of_point(&self, j: usize) -> std::ops::Range<usize> {
        self.point_start[j]..self.point_start[j + 1]
    }
}

/// `[0, a_0, a_0 + a_1, …]`.
fn prefix(values: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut out = vec![0];
    for v in values {
        out.push(out.last().expect("non-empty") + v);
    }
    out
}

/// `data` cut at the increasing `bounds` (first 0, last `data.len()`) into consecutive pieces.
fn split_at_bounds<'a>(mut data: &'a mut [f64], bounds: &[usize]) -> Vec<&'a mut [f64]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (head, tail) = std::mem::take(&mut data).split_at_mut(w[1] - w[0]);
        out.push(head);
        data = tail;
    }
    out
}

/// The sparse bundle method over a [`BundleProblem`] with the robust kernel of the options.
#[derive(Debug)]
pub struct SchurMethod<'a, P> {
    problem: &'a P,
    loss: Loss,
    max_alpha: f64,
    structure: Arc<Structure>,
}

impl<'a, P: BundleProblem> SchurMethod<'a, P> {
    /// The method for `problem`, with the loss and robust correction limit of `opts` and the
    /// reduced-system factorization `solver`; the sparse symbolic analysis, if any, is done
    /// here once.
    ///
    /// Errors with [`MvgError::Degenerate`] when the symbolic analysis fails (memory).
    pub fn new(problem: &'a P, opts: &SolverOptions, solver: ReducedSolver) -> Result<Self> {
        Ok(Self {
            problem,
            loss: opts.loss,
            max_alpha: opts.max_alpha,
            structure: Arc::new(Structure::new(problem, solver)?),
        })
    }

    /// Whether the reduced camera system is factored by the sparse Cholesky.
    pub fn is_sparse(&self) -> bool {
        self.structure.symbolic.is_some()
    }

    /// Rows of the reduced camera system, `Σ_i c_i`.
    pub fn reduced_size(&self) -> usize {
        self.structure.reduced_size()
    }
}

impl<P: BundleProblem> NumericalMethod for SchurMethod<'_, P> {
    type State = BundleState<P::Camera, P::Point>;
    type Local = SchurLocal;

    fn groups(&self) -> usize {
        self.structure.obs.len()
    }

    /// `Σ_k ρ(‖e_k‖²)`, summed point by point in point order.
    fn cost(&self, state: &Self::State) -> f64 {
        let s = &*self.structure;
        let per_point: Vec<f64> = (0..s.points())
            .into_par_iter()
            .map(|j| {
                s.of_point(j)
                    .map(|k| {
                        let (i, j, orig) = s.obs[k];
                        let e = self
                            .problem
                            .residual(orig, &state.cameras[i], &state.points[j]);
                        self.loss.rho(e[0] * e[0] + e[1] * e[1])
                    })
                    .sum::<f64>()
            })
            .collect();
        per_point.iter().sum()
    }

    /// A non-finite residual or Jacobian gives a local model without steps (the search then
    /// stops for lack of progress).
    fn linearize(&self, state: &Self::State) -> SchurLocal {
        let s = &*self.structure;
        let (n, nobs) = (s.points(), s.obs.len());
        let mut a = vec![0.0; s.a_off[nobs]];
        let mut e = vec![0.0; 2 * nobs];
        let mut w = vec![0.0; s.w_off[nobs]];
        let bounds =
            |off: &[usize]| -> Vec<usize> { s.point_start.iter().map(|&k| off[k]).collect() };
        let e_bounds: Vec<usize> = s.point_start.iter().map(|&k| 2 * k).collect();
        let parts = split_at_bounds(&mut a, &bounds(&s.a_off))
            .into_iter()
            .zip(split_at_bounds(&mut e, &e_bounds))
            .zip(split_at_bounds(&mut w, &bounds(&s.w_off)));
        // Points: each owns its observations (their A, ẽ and W) and its V_j, g_p,j.
        let points: Vec<(Matrix3<f64>, Vector3<f64>, f64)> = parts
            .collect::<Vec<_>>()
            .into_par_iter()
            .enumerate()
            .map(|(j, ((a, e), w))| {
                let (mut v, mut g, mut cost) = (Matrix3::zeros(), Vector3::zeros(), 0.0);
                let (mut ao, mut wo) = (0, 0);
                let mut jac = Vec::new();
                for (t, k) in s.of_point(j).enumerate() {
                    let (i, j, orig) = s.obs[k];
                    let c = s.dims[i];
                    let cols = c + 3;
                    jac.clear();
                    jac.resize(2 * cols, 0.0);
                    let mut ek = [0.0; 2];
                    let (cam, pt) = (&state.cameras[i], &state.points[j]);
                    self.problem.linearize(orig, cam, pt, &mut ek, &mut jac);
                    apply_robust(&self.loss, self.max_alpha, &mut ek, &mut jac, cols);
                    cost += ek[0] * ek[0] + ek[1] * ek[1];
                    e[2 * t..2 * t + 2].copy_from_slice(&ek);
                    for r in 0..2 {
                        a[ao + r * c..ao + (r + 1) * c]
                            .copy_from_slice(&jac[r * cols..r * cols + c]);
                        let b = Vector3::from_column_slice(&jac[r * cols + c..(r + 1) * cols]);
                        v += b * b.transpose();
                        g += b * ek[r];
                    }
                    for p in 0..c {
                        for q in 0..3 {
                            w[wo + 3 * p + q] = (0..2)
                                .map(|r| jac[r * cols + p] * jac[r * cols + c + q])
                                .sum();
                        }
                    }
                    ao += 2 * c;
                    wo += 3 * c;
                }
                (v, g, cost)
            })
            .collect();
        // Cameras: each owns its observations' contributions to U_i and g_c,i.
        let cameras: Vec<(DMatrix<f64>, DVector<f64>)> = (0..s.dims.len())
            .into_par_iter()
            .map(|i| {
                let c = s.dims[i];
                let (mut u, mut g) = (DMatrix::zeros(c, c), DVector::zeros(c));
                for &k in &s.camera_obs[i] {
                    // A (2 × c, row-major) and ẽ.
                    let ak = DMatrixView::from_slice_with_strides(
                        &a[s.a_off[k]..s.a_off[k + 1]],
                        2,
                        c,
                        c,
                        1,
                    );
                    let ek = DVectorView::from_slice(&e[2 * k..2 * k + 2], 2);
                    u.gemm_tr(1.0, &ak, &ak, 1.0);
                    g.gemv_tr(1.0, &ak, &ek, 1.0);
                }
                (u, g)
            })
            .collect();
        let nc = s.reduced_size();
        let mut grad = vec![0.0; nc + 3 * n];
        let mut diag = vec![0.0; nc + 3 * n];
        for (i, (u, g)) in cameras.iter().enumerate() {
            let o = s.cam_off[i];
            grad[o..o + g.len()].copy_from_slice(g.as_slice());
            for p in 0..g.len() {
                diag[o + p] = u[(p, p)];
            }
        }
        for (j, (v, g, _)) in points.iter().enumerate() {
            for q in 0..3 {
                grad[nc + 3 * j + q] = g[q];
                diag[nc + 3 * j + q] = v[(q, q)];
            }
        }
        let cost: f64 = points.iter().map(|p| p.2).sum();
        let finite = cost.is_finite()
            && grad.iter().chain(&diag).chain(&w).all(|x| x.is_finite())
            && cameras.iter().all(|(u, _)| u.iter().all(|x| x.is_finite()))
            && points
                .iter()
                .all(|(v, _, _)| v.iter().all(|x| x.is_finite()));
        let scaling = diag
            .iter()
            .map(|d| d.clamp(DIAGONAL_RANGE.0, DIAGONAL_RANGE.1))
            .collect();
        let padded = (s.dims.iter().all(|&c| c <= PADDED)).then(|| {
            (0..nobs)
                .into_par_iter()
                .map(|k| {
                    let mut wt = SMatrix::<f64, 3, PADDED>::zeros();
                    let wk = &w[s.w_off[k]..s.w_off[k + 1]];
                    wt.as_mut_slice()[..wk.len()].copy_from_slice(wk);
                    wt
                })
                .collect()
        });
        SchurLocal {
            structure: self.structure.clone(),
            padded,
            u: cameras.into_iter().map(|c| c.0).collect(),
            v: points.iter().map(|p| p.0).collect(),
            w,
            grad,
            diag,
            scaling,
            cost,
            finite,
        }
    }

    fn retract(&self, state: &Self::State, delta: &[f64]) -> Self::State {
        let s = &*self.structure;
        let nc = s.reduced_size();
        let cameras = state
            .cameras
            .par_iter()
            .enumerate()
            .map(|(i, c)| {
                self.problem
                    .retract_camera(i, c, &delta[s.cam_off[i]..s.cam_off[i + 1]])
            })
            .collect();
        let points = state
            .points
            .par_iter()
            .enumerate()
            .map(|(j, p)| {
                let d = &delta[nc + 3 * j..nc + 3 * j + 3];
                self.problem.retract_point(j, p, &[d[0], d[1], d[2]])
            })
            .collect();
        BundleState { cameras, points }
    }

    fn parameter_scale(&self, state: &Self::State) -> f64 {
        self.problem.parameter_scale(state)
    }
}

/// The local model of a bundle at one state: the blocks of `JᵀJ` and `g = Jᵀẽ` (module
/// documentation).
#[derive(Debug)]
pub struct SchurLocal {
    structure: Arc<Structure>,
    /// `U_i` per camera (`c_i × c_i`).
    u: Vec<DMatrix<f64>>,
    /// `V_j` per point.
    v: Vec<Matrix3<f64>>,
    /// `W_k` per observation (`c_i × 3`, row-major), internal order.
    w: Vec<f64>,
    /// `W_kᵀ` padded with zero columns to `3 × PADDED`, when every camera has at most
    /// [`PADDED`] parameters (the fixed-size path of the elimination).
    padded: Option<Vec<SMatrix<f64, 3, PADDED>>>,
    /// `g` in step order.
    grad: Vec<f64>,
    /// `diag(JᵀJ)` in step order.
    diag: Vec<f64>,
    /// Marquardt's `D²`: `diag` clamped to [`DIAGONAL_RANGE`].
    scaling: Vec<f64>,
    /// `‖ẽ‖²`.
    cost: f64,
    finite: bool,
}

/// The eliminated points and the reduced system at one damping.
struct Reduced {
    /// `V*_j⁻¹`.
    v_inv: Vec<Matrix3<f64>>,
    /// `V*_j⁻¹ g_p,j`.
    q: Vec<Vector3<f64>>,
    /// The values of `S` on its lower-triangle pattern.
    values: Vec<f64>,
    /// `−g_c + Σ_j W_j V*_j⁻¹ g_p,j`.
    rhs: Vec<f64>,
}

impl SchurLocal {
    /// `W_k` as a `c × 3` slice.
    fn w_of(&self, k: usize) -> &[f64] {
        let s = &*self.structure;
        &self.w[s.w_off[k]..s.w_off[k + 1]]
    }

    /// Eliminates the points at damping `mu`; `None` when some `V*_j` is not positive
    /// definite.
    fn reduce(&self, mu: f64) -> Option<Reduced> {
        let s = &*self.structure;
        let nc = s.reduced_size();
        let eliminated: Vec<Option<(Matrix3<f64>, Vector3<f64>)>> = (0..s.points())
            .into_par_iter()
            .map(|j| {
                let mut vs = self.v[j];
                for q in 0..3 {
                    vs[(q, q)] += mu * self.scaling[nc + 3 * j + q];
                }
                let inv = vs.cholesky()?.inverse();
                let g = Vector3::from_column_slice(&self.grad[nc + 3 * j..nc + 3 * j + 3]);
                Some((inv, inv * g))
            })
            .collect();
        let (v_inv, q): (Vec<_>, Vec<_>) = eliminated
            .into_iter()
            .collect::<Option<Vec<_>>>()?
            .into_iter()
            .unzip();
        // Block column i of the lower triangle of S, and row i of the right-hand side.
        let columns: Vec<(Vec<f64>, DVector<f64>)> = (0..s.dims.len())
            .into_par_iter()
            .map(|i| {
                let c = s.dims[i];
                let nbrs = &s.neighbours[i];
                let mut blocks: Vec<DMatrix<f64>> = nbrs
                    .iter()
                    .map(|&i2| DMatrix::zeros(s.dims[i2], c))
                    .collect();
                let mut rhs =
                    -DVector::from_column_slice(&self.grad[s.cam_off[i]..s.cam_off[i + 1]]);
                if c == 0 {
                    return (Vec::new(), rhs);
                }
                blocks[0] += &self.u[i];
                for p in 0..c {
                    blocks[0][(p, p)] += mu * self.scaling[s.cam_off[i] + p];
                }
                for &k in &s.camera_obs[i] {
                    let wkt = DMatrixView::from_slice(self.w_of(k), 3, c);
                    rhs.gemv_tr(1.0, &wkt, &q[s.obs[k].1], 1.0);
                }
                // S_(i2, i) −= W_k2 V*_j⁻¹ W_kᵀ over the pairs of observations k (camera i)
                // and k2 (camera i2 ≥ i) of each point j, in fixed-size blocks when every
                // camera has at most PADDED parameters.
                let pairs = |k: usize| {
                    s.of_point(s.obs[k].1).filter_map(move |k2| {
                        let i2 = s.obs[k2].0;
                        (i2 >= i && s.dims[i2] > 0)
                            .then(|| (k2, nbrs.binary_search(&i2).expect("a neighbour")))
                    })
                };
                if let Some(wp) = &self.padded {
                    let mut fixed = vec![SMatrix::<f64, PADDED, PADDED>::zeros(); nbrs.len()];
                    for &k in &s.camera_obs[i] {
                        let yt = v_inv[s.obs[k].1] * wp[k];
                        for (k2, t) in pairs(k) {
                            fixed[t].gemm_tr(-1.0, &wp[k2], &yt, 1.0);
                        }
                    }
                    for (b, f) in blocks.iter_mut().zip(&fixed) {
                        *b += f.view((0, 0), (b.nrows(), c));
                    }
                } else {
                    for &k in &s.camera_obs[i] {
                        let wkt = DMatrixView::from_slice(self.w_of(k), 3, c);
                        let yt = v_inv[s.obs[k].1] * wkt;
                        for (k2, t) in pairs(k) {
                            let c2 = s.dims[s.obs[k2].0];
                            let w2t = DMatrixView::from_slice(self.w_of(k2), 3, c2);
                            blocks[t].gemm_tr(-1.0, &w2t, &yt, 1.0);
                        }
                    }
                }
                let mut values = Vec::new();
                for l in 0..c {
                    for (t, &i2) in nbrs.iter().enumerate() {
                        let first = if i2 == i { l } else { 0 };
                        values.extend((first..s.dims[i2]).map(|r| blocks[t][(r, l)]));
                    }
                }
                (values, rhs)
            })
            .collect();
        let mut values = Vec::with_capacity(s.pattern.row_idx().len());
        let mut rhs = Vec::with_capacity(nc);
        for (v, r) in columns {
            values.extend(v);
            rhs.extend(r.iter());
        }
        Some(Reduced {
            v_inv,
            q,
            values,
            rhs,
        })
    }

    /// Solves `S X = B` in place for the `S` with lower-triangle `values`; `None` when `S` is
    /// not numerically positive definite.
    fn solve(&self, values: &[f64], rhs: &mut Mat<f64>) -> Option<()> {
        let s = &*self.structure;
        let size = s.reduced_size();
        if size == 0 {
            return Some(());
        }
        let pattern = s.pattern.as_ref();
        let cols = rhs.ncols();
        match &s.symbolic {
            Some(symbolic) => {
                let a = SparseColMatRef::new(pattern, values);
                let mut l = vec![0.0; symbolic.len_val()];
                let mut mem = MemBuffer::new(
                    symbolic
                        .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
                        .or(symbolic.solve_in_place_scratch::<f64>(cols, Par::Seq)),
                );
                let stack = MemStack::new(&mut mem);
                symbolic
                    .factorize_numeric_llt(
                        &mut l,
                        a,
                        Side::Lower,
                        Default::default(),
                        Par::Seq,
                        stack,
                        Default::default(),
                    )
                    .ok()?
                    .solve_in_place_with_conj(Conj::No, rhs.as_mut(), Par::Seq, stack);
            }
            None => {
                let mut dense = Mat::<f64>::zeros(size, size);
                let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
                for col in 0..size {
                    for p in col_ptr[col]..col_ptr[col + 1] {
                        dense[(row_idx[p], col)] = values[p];
                    }
                }
                let mut mem = MemBuffer::new(
                    llt::factor::cholesky_in_place_scratch::<f64>(
                        size,
                        Par::Seq,
                        Default::default(),
                    )
                    .or(llt::solve::solve_in_place_scratch::<f64>(
                        size,
                        cols,
                        Par::Seq,
                    )),
                );
                let stack = MemStack::new(&mut mem);
                llt::factor::cholesky_in_place(
                    dense.as_mut(),
                    Default::default(),
                    Par::Seq,
                    stack,
                    Default::default(),
                )
                .ok()?;
                llt::solve::solve_in_place(dense.as_ref(), rhs.as_mut(), Par::Seq, stack);
            }
        }
        rhs.col_iter()
            .all(|c| c.iter().all(|v| v.is_finite()))
            .then_some(())
    }
}

impl LocalModel for SchurLocal {
    /// The camera block of `(JᵀJ)⁻¹` (`Σ c_i × Σ c_i`, cameras in index order, each in its
    /// step coordinates).
    type Covariance = DMatrix<f64>;

    fn model_cost(&self) -> f64 {
        self.cost
    }

    /// The step of `(JᵀJ + μ D²) δ = −g` by elimination of the points (module documentation);
    /// `None` when a damped point block or the reduced system is not numerically positive
    /// definite.
    fn step(&self, damping: f64) -> Option<(Vec<f64>, f64)> {
        if !self.finite {
            return None;
        }
        let s = &*self.structure;
        let (nc, n) = (s.reduced_size(), s.points());
        let reduced = self.reduce(damping)?;
        let mut x = Mat::from_fn(nc, 1, |r, _| reduced.rhs[r]);
        self.solve(&reduced.values, &mut x)?;
        let dc: Vec<f64> = (0..nc).map(|r| x[(r, 0)]).collect();
        // Back-substitution and the point terms of the predicted cost, point by point.
        let points: Vec<(Vector3<f64>, f64)> = (0..n)
            .into_par_iter()
            .map(|j| {
                let mut sum = Vector3::zeros();
                for k in s.of_point(j) {
                    let i = s.obs[k].0;
                    let wk = self.w_of(k);
                    for p in 0..s.dims[i] {
                        let d = dc[s.cam_off[i] + p];
                        for a in 0..3 {
                            sum[a] += wk[3 * p + a] * d;
                        }
                    }
                }
                let dp = -reduced.q[j] - reduced.v_inv[j] * sum;
                let g = Vector3::from_column_slice(&self.grad[nc + 3 * j..nc + 3 * j + 3]);
                // 2 g_pᵀδp + δpᵀ V δp + 2 Σ_k δc_iᵀ W_k δp.
                let term = 2.0 * g.dot(&dp) + dp.dot(&(self.v[j] * dp)) + 2.0 * sum.dot(&dp);
                (dp, term)
            })
            .collect();
        let cameras: Vec<f64> = (0..s.dims.len())
            .into_par_iter()
            .map(|i| {
                let (o, c) = (s.cam_off[i], s.dims[i]);
                let d = &dc[o..o + c];
                let mut term = 0.0;
                for p in 0..c {
                    term += 2.0 * self.grad[o + p] * d[p];
                    term += d[p] * (0..c).map(|q| self.u[i][(p, q)] * d[q]).sum::<f64>();
                }
                term
            })
            .collect();
        let predicted =
            self.cost + cameras.iter().sum::<f64>() + points.iter().map(|p| p.1).sum::<f64>();
        let mut delta = dc;
        for (dp, _) in &points {
            delta.extend(dp.iter());
        }
        Some((delta, predicted))
    }

    /// `‖g‖_∞` (infinite for a non-finite linearization).
    fn gradient_max(&self) -> f64 {
        if !self.finite {
            return f64::INFINITY;
        }
        self.grad.iter().fold(0.0, |m, g| m.max(g.abs()))
    }

    fn restoration_norm(&self) -> f64 {
        0.0
    }

    /// The largest diagonal entry of the Marquardt-scaled matrix `D⁻¹ JᵀJ D⁻¹`: 1 unless
    /// every diagonal entry of `JᵀJ` lies below the clamp, so that the first damping is the
    /// initial-damping option times the scaled diagonal.
    fn curvature(&self) -> f64 {
        self.diag
            .iter()
            .zip(&self.scaling)
            .fold(0.0, |m, (d, s)| m.max(d / s))
    }

    /// `Σ_i c_i + 3n`.
    fn model_dof(&self) -> usize {
        self.grad.len()
    }

    /// The camera block of `(JᵀJ)⁻¹`, `S⁻¹` at `μ = 0`; zero when `JᵀJ` is singular. Point
    /// blocks are not formed.
    fn covariance(&self) -> DMatrix<f64> {
        let nc = self.structure.reduced_size();
        let solved = self
            .finite
            .then(|| self.reduce(0.0))
            .flatten()
            .and_then(|r| {
                let mut x = Mat::<f64>::identity(nc, nc);
                self.solve(&r.values, &mut x).map(|_| x)
            });
        match solved {
            Some(x) => DMatrix::from_fn(nc, nc, |r, c| x[(r, c)]),
            None => DMatrix::zeros(nc, nc),
        }
    }
}
