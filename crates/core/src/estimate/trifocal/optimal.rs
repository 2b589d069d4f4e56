//! The consistent, statistically optimal trifocal tensor: the gold-standard estimate over the
//! projection-matrix parametrization `P_i = [I | 0]`, `P_j`, `P_k` (24 entries, 6 gauge
//! freedoms: the choice of plane `(3)`, the shared fourth-column scale `(1)` and the scales of
//! `P_j`, `P_k` `(2)`; 18 degrees of freedom), minimizing the reprojection error of the point
//! triples over the cameras and the world points.
//!
//! Each world point is a feature with its own parameters (a unit homogeneous 4-vector with a
//! 3-dimensional tangent step). Its system is eliminated per feature: with the whitened
//! reprojection residual `e` (6 rows), `E = de/dX` (6 × 3) and `J = de/dP` (6 × 24), the
//! model step sees `Q₂ᵀ(e + J δ)` with `Q₂` the orthogonal complement of `E`'s range — the
//! part of the error the point cannot absorb. After each step every point is re-triangulated
//! optimally for the new cameras (Gauss–Newton), so the cost is the exact reprojection error
//! and the tensor `T = trifocal_from_cameras(P_i, P_j, P_k)` is consistent by construction.

use super::cameras::cameras_from_trifocal;
use super::linear::{normalized, trifocal_linear_raw, TrifocalFeatures};
use crate::error::{MvgError, Result};
use crate::geom::{Mat34, Vec2, Vec3, Vec4};
use crate::optimize::{self, NormalCholesky, Problem, SolverOptions, Summary};
use crate::standardize::{hartley, ImageTransform};
use crate::tensor::{trifocal_from_cameras, Trifocal};
use crate::triangulate::triangulate_point_reweighted;
use nalgebra::{DMatrix, Matrix4x3, SMatrix, Vector6};

/// Options of [`trifocal_optimal`] (the image noise σ comes with the data).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrifocalOptions {
    /// Search control and robust kernel.
    pub solver: SolverOptions,
    /// Cameras in pixels to start from (`None`: those of the normalized linear tensor of the
    /// triples, the default); a robust refit over data with outliers starts from the
    /// consensus' cameras.
    pub initial: Option<[Mat34; 3]>,
}

impl TrifocalOptions {
    /// Check the options as a whole: [`MvgError::InvalidInput`] naming the solver option
    /// that is invalid (a bad loss, no iteration allowed, a negative or non-finite tolerance
    /// or damping), or starting cameras with a non-finite entry.
    pub fn validate(&self) -> Result<()> {
        self.solver.validate()?;
        if self
            .initial
            .is_some_and(|cams| cams.iter().any(|p| p.iter().any(|v| !v.is_finite())))
        {
            return Err(MvgError::argument(
                "initial",
                "the starting cameras must be finite",
            ));
        }
        Ok(())
    }
}

/// The result of [`trifocal_optimal`].
#[derive(Debug, Clone)]
pub struct OptimalTrifocal {
    /// The consistent tensor in pixels (unit Frobenius norm, sign as [`super::trifocal_linear`]).
    pub t: Trifocal,
    /// Cameras in pixels with `trifocal_from_cameras(P_i, P_j, P_k) ∝ t`, `P_i ≃ T_i⁻¹ [I | 0]`.
    pub cameras: [Mat34; 3],
    /// The optimal world points (unit homogeneous 4-vectors, in the cameras' frame).
    pub points: Vec<Vec4>,
    /// Squared normalized reprojection error of each triple (χ², σ units).
    pub residuals_sq: Vec<f64>,
    /// The search report.
    pub summary: Summary,
}

/// An orthonormal basis (4 × 3) of the tangent space of the unit sphere at `x`.
fn sphere_tangent(x: &Vec4) -> Matrix4x3<f64> {
    // Householder reflection mapping x to ±e₄; its first three columns span x⊥.
    let s = if x.w >= 0.0 { 1.0 } else { -1.0 };
    let mut v = *x;
    v.w += s;
    let vv = v.norm_squared();
    let h = nalgebra::Matrix4::identity() - v * v.transpose() * (2.0 / vv);
    h.fixed_columns::<3>(0).into_owned()
}

/// The projection `(u, v)` of `X` by `P` and `1/(P X)₃`; `None` when it is at infinity.
fn project(p: &Mat34, x: &Vec4) -> Option<(f64, f64, f64)> {
    let q = p * x;
    if q.z.abs() < 1e-300 {
        return None;
    }
    let iz = 1.0 / q.z;
    Some((q.x * iz, q.y * iz, iz))
}

/// `‖π(P X) − x‖² / σ²` of one view (infinite when `X` projects to infinity).
fn view_cost(p: &Mat34, x: &Vec4, obs: &Vec2, sigma: f64) -> f64 {
    project(p, x).map_or(f64::INFINITY, |(u, v, _)| {
        ((u - obs.x) / sigma).powi(2) + ((v - obs.y) / sigma).powi(2)
    })
}

/// Whitened residual `(π(P X) − x)/σ` of one view and its Jacobians in `X` (2 × 4) and in the
/// 12 entries of `P` (2 × 12, row-major). `None` when the point projects to infinity.
fn view_system(
    p: &Mat34,
    x: &Vec4,
    obs: &Vec2,
    sigma: f64,
) -> Option<([f64; 2], SMatrix<f64, 2, 4>, SMatrix<f64, 2, 12>)> {
    let (u, v, iz) = project(p, x)?;
    let d = SMatrix::<f64, 2, 3>::new(iz, 0.0, -u * iz, 0.0, iz, -v * iz) / sigma;
    let jx = d * p;
    // ∂(P X)_r / ∂P[r][c] = X_c: the Kronecker product of d with Xᵀ.
    let jp = d.kronecker(&x.transpose());
    Some(([(u - obs.x) / sigma, (v - obs.y) / sigma], jx, jp))
}

/// A unit homogeneous point with the orthonormal basis of its tangent space
/// ([`sphere_tangent`]), computed once per state.
#[derive(Debug, Clone, Copy)]
struct SpherePoint {
    x: Vec4,
    tangent: Matrix4x3<f64>,
}

impl SpherePoint {
    fn new(x: Vec4) -> Self {
        Self {
            tangent: sphere_tangent(&x),
            x,
        }
    }
}

/// The optimal point for fixed cameras as a least-squares [`Problem`]: the state is a unit
/// homogeneous `X`, the step `δ ∈ ℝ³` moves it along the orthonormal tangent basis `B(X)` of
/// the unit sphere ([`SpherePoint`]), `X ← (X + B δ)/‖X + B δ‖`, and each view is a group
/// with the whitened residual `(π(P_v X) − x_v)/σ_v` and Jacobian `(∂π/∂X) B / σ_v`.
struct PointProblem<'a> {
    cameras: &'a [Mat34],
    obs: &'a [Vec2],
    sigma: &'a [f64],
}

impl Problem for PointProblem<'_> {
    type State = SpherePoint;
    fn dim(&self) -> usize {
        3
    }
    fn groups(&self) -> usize {
        self.cameras.len()
    }
    fn group_dim(&self) -> usize {
        2
    }
    fn linearize_group(&self, s: &SpherePoint, v: usize, e: &mut [f64], jac: &mut [f64]) {
        let Some((ev, jx, _)) = view_system(&self.cameras[v], &s.x, &self.obs[v], self.sigma[v])
        else {
            e.fill(0.0);
            jac.fill(0.0);
            return;
        };
        e.copy_from_slice(&ev);
        // Row-major 2 × 3: the column-major entries of the transpose.
        jac.copy_from_slice((jx * s.tangent).transpose().as_slice());
    }
    fn group_cost(&self, s: &SpherePoint, v: usize) -> f64 {
        view_cost(&self.cameras[v], &s.x, &self.obs[v], self.sigma[v])
    }
    fn retract(&self, s: &SpherePoint, delta: &[f64]) -> SpherePoint {
        SpherePoint::new((s.x + s.tangent * Vec3::from_column_slice(delta)).normalize())
    }
}

/// The search options of [`refine_point`]: at most 30 iterations.
fn point_options() -> SolverOptions {
    SolverOptions {
        max_iterations: 30,
        ..SolverOptions::default()
    }
}

/// The optimal (maximum-likelihood) point for fixed cameras: Levenberg–Marquardt
/// ([`crate::optimize::minimize`]) on the whitened reprojection error from `start`, on the unit
/// sphere, by the fixed-size [`NormalCholesky`] method (it runs for every point at every step
/// of the bundle), with the search options `opts` ([`point_options`] in the library). The
/// damping starts near zero, so almost every point converges by Gauss–Newton steps in a few
/// iterations; a step that raises the cost is retried with more damping instead of ending the
/// search — near an epipole, or from an algebraic triangulation far along a ray whose depth is
/// poorly fixed, the undamped step overshoots through the plane at infinity. Returns the point
/// and the search's summary (its final cost is the point's). The last point of an unconverged
/// search is returned too: both callers need the best point within the budget (the bundle
/// re-triangulates after every step, and the 30-iteration limit is reached there by points far
/// along poorly conditioned rays while their cost is already orders of magnitude below the
/// start's), and [`optimize::converged`] turns the pair into [`MvgError::NotConverged`] for a
/// caller that needs a stationary point.
fn refine_point(
    cameras: &[Mat34],
    obs: &[Vec2],
    sigma: &[f64],
    start: &Vec4,
    opts: &SolverOptions,
) -> (Vec4, Summary) {
    let problem = PointProblem {
        cameras,
        obs,
        sigma,
    };
    let method = NormalCholesky::<_, 3>::new(&problem, opts);
    let (point, summary, _) =
        optimize::minimize(&method, SpherePoint::new(start.normalize()), opts);
    (point.x, summary)
}

#[derive(Debug, Clone)]
struct BundleState {
    /// `P_j`, `P_k` (standardized coordinates); `P_i = [I | 0]`.
    pj: Mat34,
    pk: Mat34,
    points: Vec<Vec4>,
}

impl BundleState {
    fn cameras(&self) -> [Mat34; 3] {
        [Mat34::identity(), self.pj, self.pk]
    }
}

struct BundleProblem<'a> {
    obs: &'a [[Vec2; 3]],
    sigma: [f64; 3],
}

impl BundleProblem<'_> {
    fn point_system(
        &self,
        s: &BundleState,
        i: usize,
    ) -> Option<(Vector6<f64>, SMatrix<f64, 6, 3>, SMatrix<f64, 6, 24>)> {
        let cams = s.cameras();
        let x = s.points[i];
        let b = sphere_tangent(&x);
        let mut e = Vector6::zeros();
        let mut ex = SMatrix::<f64, 6, 3>::zeros();
        let mut jp = SMatrix::<f64, 6, 24>::zeros();
        for v in 0..3 {
            let (ev, jx, jpv) = view_system(&cams[v], &x, &self.obs[i][v], self.sigma[v])?;
            e[2 * v] = ev[0];
            e[2 * v + 1] = ev[1];
            ex.fixed_view_mut::<2, 3>(2 * v, 0).copy_from(&(jx * b));
            if v > 0 {
                jp.fixed_view_mut::<2, 12>(2 * v, 12 * (v - 1))
                    .copy_from(&jpv);
            }
        }
        Some((e, ex, jp))
    }
}

impl Problem for BundleProblem<'_> {
    type State = BundleState;
    fn dim(&self) -> usize {
        24
    }
    fn groups(&self) -> usize {
        self.obs.len()
    }
    fn group_dim(&self) -> usize {
        3
    }
    fn linearize_group(&self, s: &BundleState, i: usize, e: &mut [f64], jac: &mut [f64]) {
        let Some((ev, ex, jp)) = self.point_system(s, i) else {
            e.fill(0.0);
            jac.fill(0.0);
            return;
        };
        // Q₂: the last three columns of the full QR of E.
        let q = ex.insert_columns(3, 3, 0.0).qr().q();
        let q2 = q.fixed_columns::<3>(3).into_owned();
        let qe = q2.transpose() * ev;
        let qj = q2.transpose() * jp;
        e.copy_from_slice(qe.as_slice());
        jac.copy_from_slice(qj.transpose().as_slice());
    }
    fn group_cost(&self, s: &BundleState, i: usize) -> f64 {
        let cams = s.cameras();
        (0..3)
            .map(|v| view_cost(&cams[v], &s.points[i], &self.obs[i][v], self.sigma[v]))
            .sum()
    }
    fn gauge(&self, s: &BundleState) -> DMatrix<f64> {
        let mut g = DMatrix::zeros(24, 6);
        for (v, p) in [s.pj, s.pk].iter().enumerate() {
            for r in 0..3 {
                for c in 0..4 {
                    g[(12 * v + 4 * r + c, v)] = p[(r, c)];
                    // dP = a eₖᵀ (a = fourth column): the plane and fourth-column freedoms.
                    g[(12 * v + 4 * r + c, 2 + c)] = p[(r, 3)];
                }
            }
        }
        g
    }
    fn retract(&self, s: &BundleState, delta: &[f64]) -> BundleState {
        let pj = s.pj + Mat34::from_row_slice(&delta[..12]);
        let pk = s.pk + Mat34::from_row_slice(&delta[12..24]);
        let (pj, pk) = (pj / pj.norm(), pk / pk.norm());
        let cams = [Mat34::identity(), pj, pk];
        let points = s
            .points
            .iter()
            .zip(self.obs)
            .map(|(x, o)| refine_point(&cams, o, &self.sigma, x, &point_options()).0)
            .collect();
        BundleState { pj, pk, points }
    }
    fn parameter_scale(&self, _s: &BundleState) -> f64 {
        1.0
    }
}

/// Brings cameras with a general first camera to the form `P_i = [I | 0]` by a world
/// homography (requires the left 3×3 block of `P_i` to be invertible).
fn canonical_frame(cams: &[Mat34; 3]) -> Option<[Mat34; 2]> {
    let p = cams[0];
    let m = p.fixed_view::<3, 3>(0, 0).into_owned();
    let mi = m.try_inverse()?;
    let c = crate::camera::camera_center(&p);
    if c.w.abs() < 1e-300 {
        return None;
    }
    // H = [M⁻¹ | C/C_w ; 0 | 1]-type: P_i H = [I | 0].
    let mut h = nalgebra::Matrix4::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&mi);
    h.set_column(3, &(c / c.w));
    let out = [cams[1] * h, cams[2] * h];
    Some(out.map(|q| q / q.norm()))
}

/// The statistically optimal consistent trifocal tensor from `n ≥ 7` point triples
/// (pixels; the triple `k` is `(xi[k], xj[k], xk[k])`), starting from the normalized linear
/// estimate (or from [`TrifocalOptions::initial`]), by Levenberg–Marquardt over cameras and points with per-point elimination, for
/// image noise `sigma_px` (px per coordinate). Its ground-truth feature residual follows
/// `χ²_18` whatever `n`.
///
/// Preconditions (checked by [`crate::estimate::estimate_trifocal`]): three lists of equal
/// length with finite coordinates, `sigma_px` finite and positive, valid options
/// ([`TrifocalOptions::validate`]).
///
/// Errors: a configuration that does not determine the tensor (fewer than 7 triples, coplanar
/// points, coincident points in a view) → degenerate.
pub fn trifocal_optimal(
    xi: &[Vec2],
    xj: &[Vec2],
    xk: &[Vec2],
    sigma_px: f64,
    options: &TrifocalOptions,
) -> Result<OptimalTrifocal> {
    let n = xi.len();
    if n < 7 {
        return Err(MvgError::degenerate(
            format!("{n} point triples do not determine a trifocal tensor"),
            "give at least 7 point triples",
        ));
    }
    let views = [xi, xj, xk];
    let frames: Vec<ImageTransform> = views
        .iter()
        .map(|pts| hartley(pts.iter().copied()))
        .collect::<Result<_>>()?;
    let obs: Vec<[Vec2; 3]> = (0..n)
        .map(|k| [0, 1, 2].map(|v| frames[v].apply_point(&views[v][k])))
        .collect();
    let features = TrifocalFeatures {
        points: obs.clone(),
        ..Default::default()
    };
    let degenerate = || {
        MvgError::degenerate(
            "the point triples do not determine a trifocal tensor (rank-deficient linear system)",
            "add triples off any dominant plane",
        )
    };
    let sigma = [0, 1, 2].map(|v| sigma_px * frames[v].scale());
    let problem = BundleProblem { obs: &obs, sigma };
    // The bundle from cameras in standardized coordinates.
    let run = |cams: &[Mat34; 3]| -> Result<(BundleState, Summary)> {
        let [pj, pk] = canonical_frame(cams).ok_or_else(degenerate)?;
        let cams = [Mat34::identity(), pj, pk];
        let points = obs
            .iter()
            .map(|o| optimal_point(&cams, o, &sigma).map_or(Vec4::w(), |(x, _)| x))
            .collect();
        Ok(optimize::solve(
            &problem,
            BundleState { pj, pk, points },
            &options.solver,
        ))
    };
    let (s, summary) = match &options.initial {
        Some(px) => run(&[0, 1, 2].map(|v| frames[v].standardize_camera(&px[v])))?,
        None => {
            let t0 = trifocal_linear_raw(&features, None).ok_or_else(degenerate)?;
            let (mut s, mut summary) = run(&cameras_from_trifocal(&t0)?)?;
            // A cost far above its χ² expectation (3n − 18 degrees of freedom) means the
            // linear start led to a poor local minimum (it happens for few, noisy triples):
            // try again from the consistent algebraic estimate and keep the better solution.
            let expected = (3 * n).saturating_sub(18).max(1) as f64;
            if summary.final_cost > 4.0 * expected + 50.0 {
                let again = super::cameras::trifocal_algebraic(&features)
                    .and_then(|t1| run(&cameras_from_trifocal(&t1)?));
                if let Ok((s1, summary1)) = again {
                    if summary1.final_cost < summary.final_cost {
                        (s, summary) = (s1, summary1);
                    }
                }
            }
            (s, summary)
        }
    };
    let residuals_sq = (0..n).map(|i| problem.group_cost(&s, i)).collect();
    let cameras = s.cameras();
    let px: [Mat34; 3] = [0, 1, 2].map(|v| {
        let p = frames[v].t_inv * cameras[v];
        p / p.norm()
    });
    let t = normalized(&trifocal_from_cameras(&px[0], &px[1], &px[2]));
    Ok(OptimalTrifocal {
        t,
        cameras: px,
        points: s.points,
        residuals_sq,
        summary,
    })
}

/// The maximum-likelihood world point of the observations `obs` (one per camera, ≥ 2 views,
/// per-view noise `sigma`) and its cost `Σ ‖π(P_v X) − x_v‖² / σ_v²`, minimized over unit
/// homogeneous `X` (or `None` when no start triangulates).
///
/// The search starts from the reweighted algebraic triangulation of all views. When the
/// refined cost is implausible for a consistent observation (above `6(2m − 3) + 6` for m views,
/// far in the tail of its χ²_{2m−3} law), it restarts from the triangulation of each pair of
/// views and keeps the lowest cost: for a point near an epipole the rays are nearly parallel,
/// the depth is barely fixed, and the all-view start can lie in the basin of a spurious
/// minimum across the plane at infinity, whose cost is thousands of σ² while the true one is
/// at the noise level.
pub fn optimal_point(cameras: &[Mat34], obs: &[Vec2], sigma: &[f64]) -> Option<(Vec4, f64)> {
    let m = cameras.len();
    let xs: Vec<Vec3> = obs.iter().map(|p| Vec3::new(p.x, p.y, 1.0)).collect();
    let fit = |start: &Vec4| {
        let (x, summary) = refine_point(cameras, obs, sigma, start, &point_options());
        (x, summary.final_cost)
    };
    let mut best = triangulate_point_reweighted(cameras, &xs, 2)
        .ok()
        .map(|t| fit(&t.x));
    let plausible = (6 * (2 * m).saturating_sub(3) + 6) as f64;
    if best.as_ref().is_some_and(|b| b.1 <= plausible) {
        return best;
    }
    for a in 0..m {
        for b in a + 1..m {
            let Ok(t) = triangulate_point_reweighted(&[cameras[a], cameras[b]], &[xs[a], xs[b]], 2)
            else {
                continue;
            };
            let candidate = fit(&t.x);
            if best.as_ref().is_none_or(|b| candidate.1 < b.1) {
                best = Some(candidate);
            }
        }
    }
    best
}

/// The squared Mahalanobis distance (σ units) of a point triple from the trifocal geometry of
/// `cameras`: the optimal 3-view reprojection error of its best world point
/// ([`optimal_point`]; infinite when the triple does not triangulate).
pub fn triple_distance_sq(cameras: &[Mat34; 3], triple: &[Vec2; 3], sigma: f64) -> f64 {
    optimal_point(cameras, triple, &[sigma; 3]).map_or(f64::INFINITY, |(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::projective_distance;
    use crate::optimize::summary_checks::{
        assert_converged_run, assert_stopped_after_one, not_converged_parts,
    };
    use crate::synth::protocol_j::{trial, Geometry, Motion, Trial};
    use approx::assert_relative_eq;

    /// The optimal tensor of a trial's noisy triples.
    fn fit_noisy(t: &Trial) -> OptimalTrifocal {
        trifocal_optimal(
            &t.noisy[0],
            &t.noisy[1],
            &t.noisy[2],
            1.0,
            &TrifocalOptions::default(),
        )
        .unwrap()
    }

    /// The bundle of a trial in standardized coordinates (clean or noisy triples) at the true
    /// cameras, with every point at its optimum for them.
    fn true_bundle(t: &Trial, clean: bool) -> (Vec<[Vec2; 3]>, [f64; 3], BundleState) {
        let pts = if clean { &t.clean } else { &t.noisy };
        let frames: Vec<ImageTransform> = (0..3)
            .map(|v| hartley(pts[v].iter().copied()).unwrap())
            .collect();
        let obs: Vec<[Vec2; 3]> = (0..pts[0].len())
            .map(|k| [0, 1, 2].map(|v| frames[v].apply_point(&pts[v][k])))
            .collect();
        let sigma = [0, 1, 2].map(|v| frames[v].scale());
        let cams = [0, 1, 2].map(|v| frames[v].t * t.cameras[v].projection());
        let [pj, pk] = canonical_frame(&cams).unwrap();
        let cams = [Mat34::identity(), pj, pk];
        let points = obs
            .iter()
            .map(|o| optimal_point(&cams, o, &sigma).unwrap().0)
            .collect();
        (obs, sigma, BundleState { pj, pk, points })
    }

    /// The bundle problem's reduced residuals: Jacobian exact at zero residual; gradient, cost
    /// and gauge (plane, scales) at any state whose points are optimal.
    #[test]
    fn bundle_derivatives_match_central_differences() {
        use crate::optimize::{check_derivatives, DerivativeTolerances, Tolerance};
        let t = trial(3, Geometry::Strong, Motion::Lateral, 12, 1.0, 2).unwrap();
        let tol = DerivativeTolerances::all(Tolerance::new(1e-9, 1e-6));
        for (clean, tol) in [
            (true, tol.without_gradient()),
            (false, tol.without_jacobian()),
        ] {
            let (obs, sigma, state) = true_bundle(&t, clean);
            let problem = BundleProblem { obs: &obs, sigma };
            let report = check_derivatives(&problem, &state, 1e-6);
            report
                .verify(&tol)
                .map_err(|m| format!("clean = {clean}: {m}"))
                .unwrap();
        }
    }

    /// Three views of a seeded scene in pixels (σ = 1 px) and, per point, its observations
    /// and a start off the true point (by about 2 % of the unit homogeneous vector).
    fn point_cases(n: usize, seed: u64) -> ([Mat34; 3], Vec<([Vec2; 3], Vec4)>) {
        let t = trial(3, Geometry::Strong, Motion::Forward, n, 1.0, seed).unwrap();
        let cams = [0, 1, 2].map(|v| t.cameras[v].projection());
        let cases = (0..n)
            .map(|k| {
                let start = t.points[k].push(1.0).normalize() + Vec4::new(0.01, -0.02, 0.0, 0.01);
                ([0, 1, 2].map(|v| t.noisy[v][k]), start)
            })
            .collect();
        (cams, cases)
    }

    /// `Σ_v ‖π(P_v X) − x_v‖²` (σ = 1).
    fn point_cost(cams: &[Mat34; 3], obs: &[Vec2; 3], x: &Vec4) -> f64 {
        (0..3).map(|v| view_cost(&cams[v], x, &obs[v], 1.0)).sum()
    }

    /// The point problem against central differences (explicit residuals: every check).
    #[test]
    fn point_derivatives_match_central_differences() {
        use crate::optimize::{check_derivatives, DerivativeTolerances, Tolerance};
        let (cams, cases) = point_cases(5, 4);
        let tol = DerivativeTolerances::all(Tolerance::new(1e-9, 1e-6));
        for (k, (obs, start)) in cases.iter().enumerate() {
            let problem = PointProblem {
                cameras: &cams,
                obs,
                sigma: &[1.0; 3],
            };
            let report = check_derivatives(&problem, &SpherePoint::new(start.normalize()), 1e-6);
            report
                .verify(&tol)
                .map_err(|m| format!("{k}: {m}"))
                .unwrap();
        }
    }

    /// Every one of 50 seeded points converges from its start, within 6 iterations for all
    /// but 2 of them; the summary's costs are the reprojection errors of the start and of the
    /// returned point.
    #[test]
    fn point_refinement_reports_convergence() {
        let (cams, cases) = point_cases(50, 6);
        let mut slow = 0;
        for (k, (obs, start)) in cases.iter().enumerate() {
            let (x, summary) = refine_point(&cams, obs, &[1.0; 3], start, &point_options());
            assert_converged_run(&summary);
            slow += usize::from(summary.iterations > 6);
            let initial = point_cost(&cams, obs, &start.normalize());
            assert_relative_eq!(summary.initial_cost, initial, max_relative = 1e-12);
            let last = point_cost(&cams, obs, &x);
            assert_relative_eq!(summary.final_cost, last, max_relative = 1e-12);
            assert_eq!((summary.groups, summary.model_dof), (3, 3), "{k}");
        }
        assert!(slow <= 2, "{slow} of 50 points took more than 6 iterations");
    }

    /// A point refinement stopped after one iteration returns its last point with a summary
    /// that says so, and that summary is the one [`optimize::converged`] puts in
    /// [`MvgError::NotConverged`].
    #[test]
    fn point_refinement_stopped_early_is_not_converged() {
        let (cams, cases) = point_cases(5, 6);
        let (obs, start) = &cases[0];
        let (_, full) = refine_point(&cams, obs, &[1.0; 3], start, &point_options());
        let one = SolverOptions {
            max_iterations: 1,
            ..point_options()
        };
        let (x, summary) = refine_point(&cams, obs, &[1.0; 3], start, &one);
        assert_stopped_after_one(&summary, &full);
        let last = point_cost(&cams, obs, &x);
        assert_relative_eq!(summary.final_cost, last, max_relative = 1e-12);
        let err = optimize::converged((x, summary.clone()), "a point").unwrap_err();
        assert_eq!(not_converged_parts(err).0, summary);
    }

    #[test]
    fn noise_free_triples_give_the_true_tensor() {
        let t = trial(3, Geometry::Strong, Motion::Lateral, 20, 0.0, 1).unwrap();
        let p: Vec<Mat34> = t.cameras.iter().map(|c| c.projection()).collect();
        let truth = trifocal_from_cameras(&p[0], &p[1], &p[2]);
        let est = trifocal_optimal(
            &t.clean[0],
            &t.clean[1],
            &t.clean[2],
            1.0,
            &TrifocalOptions::default(),
        )
        .unwrap();
        let d = projective_distance(&est.t.to_array(), &truth.to_array());
        assert!(d < 1e-8, "{d}");
    }

    #[test]
    fn optimal_trifocal_reaches_the_chi2_floor() {
        let trials = 40;
        let mut sum = 0.0;
        for seed in 0..trials {
            let t = trial(3, Geometry::Strong, Motion::Forward, 60, 1.0, 700 + seed).unwrap();
            let est = fit_noisy(&t);
            assert_eq!(est.summary.model_dof, 18);
            sum += (0..60)
                .map(|k| {
                    triple_distance_sq(
                        &est.cameras,
                        &[t.clean[0][k], t.clean[1][k], t.clean[2][k]],
                        1.0,
                    )
                })
                .sum::<f64>();
        }
        let mean = sum / (18.0 * trials as f64);
        assert!(mean > 0.75 && mean < 1.3, "GFR/18 = {mean}");
    }

    /// The distance of a noise-free triple can exceed the fitted distance of its noisy copy
    /// only by the noise: `d(c) ≤ (√d(y) + ‖y − c‖/σ)²`. Near the epipoles of forward motion
    /// the all-view triangulation can start in a spurious basin thousands of σ² up; the
    /// pairwise restarts of `optimal_point` must find the true minimum for every triple.
    #[test]
    fn clean_distances_are_bounded_by_the_noisy_fit() {
        let mut checked = 0;
        // 20 triples per scene: few enough that some fits leave a triple near an epipole
        // poorly fixed (seeds 142, 383, 426 and 570 failed before the restarts).
        let n = 20;
        for seed in 0..600 {
            let t = trial(3, Geometry::Strong, Motion::Forward, n, 1.0, seed).unwrap();
            let est = fit_noisy(&t);
            for k in 0..n {
                let clean = [0, 1, 2].map(|v| t.clean[v][k]);
                let noisy = [0, 1, 2].map(|v| t.noisy[v][k]);
                let noise: f64 = (0..3).map(|v| (noisy[v] - clean[v]).norm_squared()).sum();
                let fit = triple_distance_sq(&est.cameras, &noisy, 1.0);
                let d = triple_distance_sq(&est.cameras, &clean, 1.0);
                let bound = (fit.sqrt() + noise.sqrt()).powi(2) * (1.0 + 1e-6) + 1e-9;
                assert!(
                    d <= bound,
                    "seed {seed} triple {k}: {d} > {bound} (fit {fit})"
                );
                checked += 1;
            }
        }
        assert_eq!(checked, 600 * n);
    }

    /// Few noisy triples: the linear start sometimes leads to a poor local minimum; the
    /// algebraic restart and the pairwise restarts of the point fits keep breakdowns
    /// (GFR > 10 ν) rare (none of these 60 trials).
    #[test]
    fn few_triples_rarely_break_down() {
        let trials = 60;
        let mut breakdowns = 0;
        for seed in 0..trials {
            let t = trial(3, Geometry::Strong, Motion::Forward, 12, 1.0, 4000 + seed).unwrap();
            let Ok(est) = trifocal_optimal(
                &t.noisy[0],
                &t.noisy[1],
                &t.noisy[2],
                1.0,
                &TrifocalOptions::default(),
            ) else {
                continue;
            };
            let gfr: f64 = (0..12)
                .map(|k| {
                    triple_distance_sq(
                        &est.cameras,
                        &[t.clean[0][k], t.clean[1][k], t.clean[2][k]],
                        1.0,
                    )
                })
                .sum();
            if gfr > 180.0 {
                breakdowns += 1;
            }
        }
        println!("breakdowns: {breakdowns} of {trials}");
        assert!(breakdowns <= 1, "{breakdowns} of {trials}");
    }
}
