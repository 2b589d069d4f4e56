//! Projective bundle adjustment: cameras `P_i` (3 × 4) and homogeneous points `X_j` refined
//! against pixel observations, with the 15-dimensional projective gauge fixed explicitly.
//!
//! # Coordinates
//! Each image is standardized by Hartley's transform `T_i` of its own observations
//! ([`crate::standardize::hartley`]: centroid 0, mean distance √2, isotropic scale `s_i`) and
//! the world by the similarity `H` of [`crate::standardize::hartley_3d`] of the finite input
//! points (centroid 0, mean distance √3; the identity when no point is finite). The
//! parameters are `P̃_i = T_i P_i H⁻¹` and `X̃_j = H X_j`, each scaled to unit norm (Frobenius
//! for cameras), and the result is returned as `P_i = T_i⁻¹ P̃_i H` and `X_j = H⁻¹ X̃_j`, again
//! of unit norm. Points at infinity (`X̃_j` with last coordinate 0) are ordinary states.
//!
//! # Residuals
//! Observation `x_ij` (px) contributes the whitened residual
//! `e_ij = (dehom(P̃_i X̃_j) − T_i x_ij) / (s_i σ)`: the standardized error divided by `s_i` is the
//! pixel error, so `‖e_ij‖²` is the squared pixel error over `σ²` and the cost is a χ² value
//! for the squared loss.
//!
//! # Parametrization and gauge
//! A camera's step is `δ ∈ ℝ¹¹` in an orthonormal basis of the complement of `vec P̃_i`, with
//! the retraction `P̃_i ← (P̃_i + Σ δ_l Q_l) / ‖·‖_F`; a point's is `δ ∈ ℝ³` in an orthonormal
//! basis of the complement of `X̃_j`, with `X̃_j ← (X̃_j + Σ δ_l q_l) / ‖·‖`. The basis of a unit
//! vector `u` is the columns other than `k = argmax |u_k|` of the Householder reflection that
//! maps `u` to `∓e_k`. This removes each block's scale; the remaining gauge is the world
//! homography `P ↦ P G⁻¹`, `X ↦ G X` (15 degrees of freedom), fixed by
//! - **camera `a` held fixed** (0 parameters), which leaves the homographies with `P_a G ∝
//!   P_a`, i.e. `G = s I + C_a vᵀ` (`C_a` the centre of `P_a`): to first order they move
//!   `P_b` along `P_b` itself (scale) and along `e vᵀ` for `v ∈ ℝ⁴`, `e = P_b C_a` the epipole;
//! - **camera `b` restricted** to the 7-dimensional orthogonal complement of `{vec P̃_b,
//!   vec(e ε_kᵀ), k = 1..4}` (an orthonormal basis from the symmetric eigen-decomposition of
//!   the complementary projector), with the same retraction.
//!
//! The step therefore has `11m − 15 + 3n` parameters, the essential dimension of a projective
//! reconstruction. `a < b` are the two views that share the most tracks (the first such pair
//! in lexicographic order), whose relative geometry is best determined.

use crate::camera::camera_center;
use crate::error::{MvgError, Result};
use crate::geom::{dehom3, Mat34, Vec2, Vec4};
use crate::metrics::{reprojection_residuals, ReprojectionStats};
use crate::optimize::{
    converged, minimize, BundleProblem, BundleState, ReducedSolver, SchurMethod, SolverOptions,
    Summary,
};
use crate::reconstruction::{Frame, Reconstruction, ViewCamera};
use crate::standardize::{hartley, hartley_3d, ImageTransform, WorldTransform};
use crate::tracks::Tracks;
use nalgebra::{Matrix4x3, SMatrix, SVector, SymmetricEigen};

/// Fewest observations of a camera: the 11 parameters of a projective camera need at least
/// 6 points.
pub const MIN_CAMERA_OBSERVATIONS: usize = 6;

/// Options of [`bundle_adjust_projective`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BundleOptions {
    /// The search and its error model (loss, robust correction); the default search options.
    pub solver: SolverOptions,
    /// Noise level `σ` (px) by which pixel residuals are divided. Default 1.
    pub sigma: f64,
    /// How the reduced camera system is factored. Default [`ReducedSolver::default`].
    pub reduced: ReducedSolver,
}

impl Default for BundleOptions {
    fn default() -> Self {
        Self {
            solver: SolverOptions::default(),
            sigma: 1.0,
            reduced: ReducedSolver::default(),
        }
    }
}

impl BundleOptions {
    /// Checks the search options ([`SolverOptions::validate`]) and `σ` (finite, `> 0`).
    pub fn validate(&self) -> Result<()> {
        self.solver.validate()?;
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(MvgError::argument(
                "sigma",
                format!("must be finite and > 0, got {}", self.sigma),
            ));
        }
        Ok(())
    }
}

/// The report of [`bundle_adjust_projective`].
#[derive(Debug, Clone, PartialEq)]
pub struct BundleSummary {
    /// Reprojection figures of the result against the tracks, in pixels; its
    /// `normalized_cost_px = sqrt(E / 2V)`.
    pub stats: ReprojectionStats,
    /// Per view `i`, `sqrt(E_i / 2V_i)` (px) over its `V_i` observations (per-coordinate RMS,
    /// as `normalized_cost_px`).
    pub per_view_rms_px: Vec<f64>,
    /// The search report.
    pub optimizer: Summary,
    /// The view `a` whose camera was held fixed.
    pub fixed_view: usize,
    /// The view `b` whose camera was restricted to 7 parameters.
    pub restricted_view: usize,
}

/// One camera block: `P̃` of unit Frobenius norm and the orthonormal basis of its step
/// (columns of row-major `vec P̃` directions; only the first `c_i` are used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectiveCamera {
    /// The standardized camera.
    pub p: Mat34,
    basis: SMatrix<f64, 12, 11>,
}

/// One point block: `X̃` of unit norm and the orthonormal basis of its complement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectivePoint {
    /// The standardized homogeneous point.
    pub x: Vec4,
    basis: Matrix4x3<f64>,
}

/// How a camera is parametrized.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    /// Held fixed (0 parameters).
    Fixed,
    /// Restricted to the complement of the gauge motions that keep the fixed camera,
    /// whose centre is given (7 parameters).
    Restricted(Vec4),
    /// Free (11 parameters).
    Free,
}

/// The projective bundle on the [`BundleProblem`] interface (module documentation).
#[derive(Debug, Clone)]
pub struct ProjectiveBundle {
    /// `(view, track)` of each observation, view-major.
    obs: Vec<(usize, usize)>,
    /// The standardized observations.
    x: Vec<Vec2>,
    /// `1 / (s_i σ)` per view.
    weight: Vec<f64>,
    roles: Vec<Role>,
    images: Vec<ImageTransform>,
    world: WorldTransform,
    gauge: (usize, usize),
    tracks: usize,
}

/// The orthonormal complement of the unit vector `u` (the Householder basis of the module
/// documentation), as the `N − 1` columns of an `N × (N − 1)` matrix.
fn complement<const N: usize, const M: usize>(u: &SVector<f64, N>) -> SMatrix<f64, N, M> {
    let k = u.iamax();
    // v = u + sign(u_k) e_k, the sign of 0 taken as +.
    let mut v = *u;
    v[k] += if u[k] < 0.0 { -1.0 } else { 1.0 };
    let vv = v.norm_squared();
    SMatrix::from_fn(|r, c| {
        let l = if c < k { c } else { c + 1 };
        f64::from(u8::from(r == l)) - 2.0 * v[r] * v[l] / vv
    })
}

/// Row-major `vec P`.
fn vec_of(p: &Mat34) -> SVector<f64, 12> {
    SVector::from_fn(|r, _| p[(r / 4, r % 4)])
}

/// The camera of row-major `vec` entries.
fn mat_of(v: &SVector<f64, 12>) -> Mat34 {
    Mat34::from_fn(|a, b| v[4 * a + b])
}

impl ProjectiveBundle {
    /// The problem and its starting state for `cameras` (per view), homogeneous `points` (per
    /// track) and the pixel observations `tracks`, whitened by `sigma` (module documentation).
    ///
    /// Errors: [`MvgError::InvalidInput`] when the numbers of cameras and points differ from
    /// the tracks' views and tracks, an entry is not finite, a camera or point is zero, or
    /// `sigma` is not finite and positive; [`MvgError::Degenerate`] for fewer than 2 views, a
    /// track seen in fewer than 2 views, a view with fewer than
    /// [`MIN_CAMERA_OBSERVATIONS`] observations, or a view whose observations coincide.
    pub fn new(
        cameras: &[Mat34],
        points: &[Vec4],
        tracks: &Tracks,
        sigma: f64,
    ) -> Result<(Self, BundleState<ProjectiveCamera, ProjectivePoint>)> {
        let (m, n) = (tracks.views(), tracks.tracks());
        if cameras.len() != m || points.len() != n {
            return Err(MvgError::argument(
                "tracks",
                format!(
                    "{} cameras and {} points for tracks of {m} views × {n} tracks",
                    cameras.len(),
                    points.len()
                ),
            ));
        }
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(MvgError::argument(
                "sigma",
                format!("must be finite and > 0, got {sigma}"),
            ));
        }
        let usable = |v: &[f64]| v.iter().all(|x| x.is_finite()) && v.iter().any(|x| *x != 0.0);
        if let Some(i) = (0..m).find(|&i| !usable(cameras[i].as_slice())) {
            return Err(MvgError::argument(
                "cameras",
                format!("camera {i} is zero or has a non-finite entry"),
            ));
        }
        if let Some(j) = (0..n).find(|&j| !usable(points[j].as_slice())) {
            return Err(MvgError::argument(
                "points",
                format!("point {j} is zero or has a non-finite entry"),
            ));
        }
        if m < 2 {
            return Err(MvgError::degenerate(
                format!("{m} view: a projective bundle needs at least 2"),
                "add views",
            ));
        }
        if let Some(j) = (0..n).find(|&j| tracks.track_length(j) < 2) {
            return Err(MvgError::degenerate(
                format!(
                    "track {j} is seen in {} view(s): a point needs at least 2",
                    tracks.track_length(j)
                ),
                "drop the tracks seen in fewer than 2 views (or their points)",
            ));
        }
        let counts: Vec<usize> = (0..m)
            .map(|i| tracks.view_observations(i).count())
            .collect();
        if let Some(i) = (0..m).find(|&i| counts[i] < MIN_CAMERA_OBSERVATIONS) {
            return Err(MvgError::degenerate(
                format!(
                    "view {i} has {} observations: a projective camera needs at least \
                     {MIN_CAMERA_OBSERVATIONS}",
                    counts[i]
                ),
                "drop the view or add tracks seen in it",
            ));
        }
        let images = (0..m)
            .map(|i| hartley(tracks.view_observations(i).map(|(_, x)| x)))
            .collect::<Result<Vec<_>>>()?;
        let world = hartley_3d(points.iter().filter_map(dehom3))
            .unwrap_or_else(|_| WorldTransform::identity());
        let (a, b) = best_pair(tracks);
        let mut obs = Vec::with_capacity(tracks.observations());
        let mut x = Vec::with_capacity(obs.capacity());
        for (i, t) in images.iter().enumerate() {
            for (j, xij) in tracks.view_observations(i) {
                obs.push((i, j));
                x.push(t.apply_point(&xij));
            }
        }
        let std_cameras: Vec<Mat34> = (0..m)
            .map(|i| {
                let p = images[i].standardize_camera(&world.standardize_camera(&cameras[i]));
                p / p.norm()
            })
            .collect();
        let centre = camera_center(&std_cameras[a]);
        let roles = (0..m)
            .map(|i| match i {
                _ if i == a => Role::Fixed,
                _ if i == b => Role::Restricted(centre / centre.norm()),
                _ => Role::Free,
            })
            .collect();
        let problem = Self {
            obs,
            x,
            weight: images.iter().map(|t| 1.0 / (t.scale() * sigma)).collect(),
            roles,
            images,
            world,
            gauge: (a, b),
            tracks: n,
        };
        let state = BundleState {
            cameras: std_cameras
                .iter()
                .enumerate()
                .map(|(i, p)| problem.camera_block(i, *p))
                .collect(),
            points: points
                .iter()
                .map(|xj| point_block(world.apply(xj)))
                .collect(),
        };
        Ok((problem, state))
    }

    /// `(a, b)`: the view whose camera is held fixed and the one restricted to 7 parameters.
    pub fn gauge_views(&self) -> (usize, usize) {
        self.gauge
    }

    /// The cameras (unit Frobenius norm, per view) and points (unit norm, per track) of
    /// `state` in the input's pixel and world coordinates.
    pub fn unstandardize(
        &self,
        state: &BundleState<ProjectiveCamera, ProjectivePoint>,
    ) -> (Vec<Mat34>, Vec<Vec4>) {
        let cameras = state
            .cameras
            .iter()
            .zip(&self.images)
            .map(|(c, t)| {
                let p = self
                    .world
                    .unstandardize_camera(&t.unstandardize_camera(&c.p));
                p / p.norm()
            })
            .collect();
        let points = state
            .points
            .iter()
            .map(|x| {
                let y = self.world.h_inv * x.x;
                y / y.norm()
            })
            .collect();
        (cameras, points)
    }

    /// Camera `i`'s block at the unit camera `p`, with the step basis of its role.
    fn camera_block(&self, i: usize, p: Mat34) -> ProjectiveCamera {
        let v = vec_of(&p);
        let basis = match self.roles[i] {
            Role::Fixed => SMatrix::zeros(),
            Role::Free => complement::<12, 11>(&v),
            Role::Restricted(centre) => restricted_basis(&p, &centre),
        };
        ProjectiveCamera { p, basis }
    }

    /// `y = P̃ X̃`, `dehom(y)` and the whitened residual of observation `k`.
    fn project(&self, k: usize, p: &Mat34, x: &Vec4) -> (nalgebra::Vector3<f64>, [f64; 2]) {
        let (i, _) = self.obs[k];
        let y = p * x;
        let w = self.weight[i];
        let r = [w * (y.x / y.z - self.x[k].x), w * (y.y / y.z - self.x[k].y)];
        (y, r)
    }
}

/// The 7-parameter basis of the restricted camera `p` (unit) given the fixed camera's unit
/// centre: the orthonormal complement of `{vec p, vec(e ε_kᵀ)}`, `e = p C_a`.
fn restricted_basis(p: &Mat34, centre: &Vec4) -> SMatrix<f64, 12, 11> {
    let e = p * centre;
    let mut span = SMatrix::<f64, 12, 5>::zeros();
    span.set_column(0, &vec_of(p));
    for k in 0..4 {
        for a in 0..3 {
            span[(4 * a + k, k + 1)] = e[a];
        }
    }
    let q = span.qr().q();
    let projector = SMatrix::<f64, 12, 12>::identity() - q * q.transpose();
    let eigen = SymmetricEigen::new(projector);
    let mut order: Vec<usize> = (0..12).collect();
    order.sort_by(|&r, &s| eigen.eigenvalues[s].total_cmp(&eigen.eigenvalues[r]));
    let mut basis = SMatrix::<f64, 12, 11>::zeros();
    for (c, &r) in order[..7].iter().enumerate() {
        basis.set_column(c, &eigen.eigenvectors.column(r));
    }
    basis
}

/// A point block at `x` (scaled to unit norm).
fn point_block(x: Vec4) -> ProjectivePoint {
    let x = x / x.norm();
    ProjectivePoint {
        x,
        basis: complement::<4, 3>(&x),
    }
}

/// The two views `a < b` sharing the most tracks (the first such pair).
fn best_pair(tracks: &Tracks) -> (usize, usize) {
    let m = tracks.views();
    let mut shared = vec![0usize; m * m];
    for j in 0..tracks.tracks() {
        let views: Vec<usize> = tracks.track_observations(j).map(|(i, _)| i).collect();
        for (s, &a) in views.iter().enumerate() {
            for &b in &views[s + 1..] {
                shared[a * m + b] += 1;
            }
        }
    }
    let mut best = (0, 1);
    for a in 0..m {
        for b in a + 1..m {
            if shared[a * m + b] > shared[best.0 * m + best.1] {
                best = (a, b);
            }
        }
    }
    best
}

impl BundleProblem for ProjectiveBundle {
    type Camera = ProjectiveCamera;
    type Point = ProjectivePoint;

    fn cameras(&self) -> usize {
        self.roles.len()
    }

    fn points(&self) -> usize {
        self.tracks
    }

    fn camera_dim(&self, camera: usize) -> usize {
        match self.roles[camera] {
            Role::Fixed => 0,
            Role::Restricted(_) => 7,
            Role::Free => 11,
        }
    }

    fn observations(&self) -> usize {
        self.obs.len()
    }

    fn observation(&self, k: usize) -> (usize, usize) {
        self.obs[k]
    }

    fn residual(&self, k: usize, camera: &ProjectiveCamera, point: &ProjectivePoint) -> [f64; 2] {
        self.project(k, &camera.p, &point.x).1
    }

    /// `∂e/∂y = (w / y₃) [[1, 0, −u], [0, 1, −v]]` for `y = P̃ X̃`, `(u, v) = dehom(y)`;
    /// `∂y_a/∂P̃_ab = X̃_b` and `∂y/∂X̃ = P̃`, each composed with its block's step basis.
    fn linearize(
        &self,
        k: usize,
        camera: &ProjectiveCamera,
        point: &ProjectivePoint,
        e: &mut [f64; 2],
        jac: &mut [f64],
    ) {
        let (i, _) = self.obs[k];
        let (y, r) = self.project(k, &camera.p, &point.x);
        *e = r;
        let s = self.weight[i] / y.z;
        let dy = nalgebra::Matrix2x3::new(s, 0.0, -s * y.x / y.z, 0.0, s, -s * y.y / y.z);
        let c = self.camera_dim(i);
        let cols = c + 3;
        let x = &point.x;
        for row in 0..2 {
            // ∂e_row/∂vec P̃ (row-major), then onto the step basis.
            let dp = SVector::<f64, 12>::from_fn(|q, _| dy[(row, q / 4)] * x[q % 4]);
            for l in 0..c {
                jac[row * cols + l] = dp.dot(&camera.basis.column(l));
            }
        }
        let b = dy * camera.p * point.basis;
        for row in 0..2 {
            for l in 0..3 {
                jac[row * cols + c + l] = b[(row, l)];
            }
        }
    }

    fn retract_camera(
        &self,
        camera: usize,
        state: &ProjectiveCamera,
        delta: &[f64],
    ) -> ProjectiveCamera {
        if delta.is_empty() {
            return *state;
        }
        let mut v = vec_of(&state.p);
        for (l, d) in delta.iter().enumerate() {
            v += state.basis.column(l) * *d;
        }
        self.camera_block(camera, mat_of(&(v / v.norm())))
    }

    fn retract_point(
        &self,
        _point: usize,
        state: &ProjectivePoint,
        delta: &[f64; 3],
    ) -> ProjectivePoint {
        point_block(state.x + state.basis * nalgebra::Vector3::from_column_slice(delta))
    }

    /// `√(m + n)`: every block has unit norm.
    fn parameter_scale(&self, state: &BundleState<ProjectiveCamera, ProjectivePoint>) -> f64 {
        ((state.cameras.len() + state.points.len()) as f64).sqrt()
    }
}

/// Projective bundle adjustment of `cameras` (per view) and homogeneous `points` (per track)
/// against the pixel observations `tracks`: minimizes `Σ_ij ρ(‖x_ij − dehom(P_i X_j)‖² / σ²)`
/// over the `11m + 3n − 15` essential parameters ([`ProjectiveBundle`]; loss, search and
/// factorization from `opts`). Returns the reconstruction (projective frame, cameras of unit
/// Frobenius norm, points of unit norm, the reprojection figures as its stats; camera `a` of
/// [`BundleSummary::fixed_view`] is the input's, rescaled) and its report.
///
/// Errors: those of [`ProjectiveBundle::new`] and [`BundleOptions::validate`];
/// [`MvgError::NotConverged`] carrying the search's summary when the search stops before
/// converging (raise `max_iterations`, or start closer to the optimum).
pub fn bundle_adjust_projective(
    cameras: &[Mat34],
    points: &[Vec4],
    tracks: &Tracks,
    opts: &BundleOptions,
) -> Result<(Reconstruction, BundleSummary)> {
    opts.validate()?;
    let (problem, start) = ProjectiveBundle::new(cameras, points, tracks, opts.sigma)?;
    let method = SchurMethod::new(&problem, &opts.solver, opts.reduced)?;
    let (state, summary, _) = minimize(&method, start, &opts.solver);
    let (state, summary) = converged(
        (state, summary),
        "projective bundle adjustment (raise max_iterations or start closer to the optimum)",
    )?;
    let (cams, pts) = problem.unstandardize(&state);
    let cams_opt: Vec<Option<Mat34>> = cams.iter().copied().map(Some).collect();
    let pts_opt: Vec<Option<Vec4>> = pts.iter().copied().map(Some).collect();
    let residuals = reprojection_residuals(&cams_opt, &pts_opt, tracks)?;
    let stats = ReprojectionStats::from_residuals(&residuals)?;
    let mut per_view = vec![(0.0, 0usize); cams.len()];
    for r in &residuals.residuals {
        per_view[r.view].0 += r.r.norm_squared();
        per_view[r.view].1 += 1;
    }
    let per_view_rms_px = per_view
        .iter()
        .map(|&(e, v)| {
            if v == 0 {
                0.0
            } else {
                (e / (2 * v) as f64).sqrt()
            }
        })
        .collect();
    let (a, b) = problem.gauge_views();
    let rec = Reconstruction {
        frame: Frame::Projective,
        cameras: cams
            .into_iter()
            .map(|p| Some(ViewCamera::projective(p)))
            .collect(),
        points: pts_opt,
        lines: Vec::new(),
        stats: stats.to_stats(),
    };
    Ok((
        rec,
        BundleSummary {
            stats,
            per_view_rms_px,
            optimizer: summary,
            fixed_view: a,
            restricted_view: b,
        },
    ))
}
