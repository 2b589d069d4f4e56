//! Linear triangulation from any number of views, by the reduced `2m × 4` system.
//!
//! Each view contributes the two pivoted rows `x^k P^a − x^a P^k` of
//! [`crate::tensor::reduced_rows`]; the point is the least-squares null vector. The batch
//! entry point standardizes each image (and the world frame) first, so results do not depend
//! on the pixel scale, and returns the projective depths `λ_i = x_iᵀ (P_i X) / ‖x_i‖²`.

use crate::error::{MvgError, Result};
use crate::geom::{mostly_negative, Mat34, Vec3, Vec4};
use crate::linalg::TriangularAccumulator;
use crate::standardize::{self, ImageTransform, Standardization};
use crate::tensor::{pivot_index, reduced_rows};
use crate::tracks::Tracks;
use rayon::prelude::*;

/// A triangulated point.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangulatedPoint {
    /// Homogeneous world point, unit norm, sign chosen so that most depths are positive.
    pub x: Vec4,
    /// `(view, λ)` for each view used: `λ = x_iᵀ (P_i X) / ‖x_i‖²` with the cameras and
    /// homogeneous points as passed in.
    pub depths: Vec<(usize, f64)>,
    /// Singular values of the (last) weighted reduced system, decreasing; `σ₄/σ₃` measures
    /// the fit and `σ₃/σ₁` the conditioning.
    pub singular_values: [f64; 4],
}

/// Options of [`triangulate_tracks`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulateOptions {
    /// Image standardization applied per view before solving (default Hartley).
    pub standardization: Standardization,
    /// Tracks seen in fewer views are left out (default 2, the minimum).
    pub min_views: usize,
    /// Reweighted solves after the first ([`triangulate_point_reweighted`]; default 2, which
    /// brings the reprojection error to within a few per cent of the geometric optimum).
    pub reweight_iterations: usize,
}

impl Default for TriangulateOptions {
    fn default() -> Self {
        Self {
            standardization: Standardization::Hartley,
            min_views: 2,
            reweight_iterations: 2,
        }
    }
}

/// Triangulate one point from `(camera, homogeneous image point)` pairs, as given (no
/// standardization: pass standardized cameras and points, or use [`triangulate_tracks`]).
///
/// Each pair of reduced rows is scaled to unit norm so that every view has comparable weight.
/// Errors: fewer than two views, a zero or non-finite point or camera (invalid input); a
/// rank-deficient system, such as all centres on one line with the point on it or a point at a
/// camera centre (degenerate).
///
/// # Examples
///
/// ```
/// use mvg::geom::{Mat34, Vec3, Vec4};
/// use mvg::triangulate::triangulate_point;
///
/// let cameras = [
///     Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
///     Mat34::new(0.9, 0.1, 0.3, -1.0, -0.1, 1.0, 0.0, 0.2, -0.3, 0.0, 0.9, 0.1),
///     Mat34::new(1.0, -0.2, 0.0, 0.1, 0.2, 1.0, 0.1, -1.0, 0.0, -0.1, 1.0, 0.3),
/// ];
/// let x = Vec4::new(0.3, -0.2, 4.0, 1.0);
/// let images: Vec<Vec3> = cameras.iter().map(|p| p * x).collect();
///
/// let t = triangulate_point(&cameras, &images).unwrap();
/// // The point up to scale (unit norm, oriented so that the depths are positive) ...
/// assert!((t.x - x / x.norm()).norm() < 1e-10);
/// // ... and its depths λ_i = x_iᵀ (P_i X) / ‖x_i‖²: here 1/‖x‖ in every view.
/// assert!(t.depths.iter().all(|&(_, l)| (l * x.norm() - 1.0).abs() < 1e-10));
///
/// // One view does not fix a point.
/// assert!(triangulate_point(&cameras[..1], &images[..1]).is_err());
/// ```
pub fn triangulate_point(cameras: &[Mat34], xs: &[Vec3]) -> Result<TriangulatedPoint> {
    triangulate_point_reweighted(cameras, xs, 0)
}

/// [`triangulate_point`] followed by `iterations` reweighted solves (iterative linear
/// triangulation): each view's reduced rows, `λ (x̂^a − x^a)` with the `w` pivot, are divided
/// by the depth `|(P_i X)_k|` of the previous estimate, so the algebraic residual becomes the
/// image error and the solution approaches the geometric (maximum-likelihood) one.
pub fn triangulate_point_reweighted(
    cameras: &[Mat34],
    xs: &[Vec3],
    iterations: usize,
) -> Result<TriangulatedPoint> {
    if cameras.len() != xs.len() {
        return Err(MvgError::argument(
            "xs",
            format!("{} cameras but {} points", cameras.len(), xs.len()),
        ));
    }
    if cameras.len() < 2 {
        return Err(MvgError::argument(
            "xs",
            "triangulation needs at least two views",
        ));
    }
    if let Some(i) = xs
        .iter()
        .position(|x| !x.iter().all(|v| v.is_finite()) || x.norm() == 0.0)
    {
        return Err(MvgError::argument(
            "xs",
            format!("image point {i} is zero or not finite"),
        ));
    }
    if let Some(i) = cameras
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(MvgError::argument(
            "cameras",
            format!("camera {i} is not finite"),
        ));
    }
    let rows: Vec<[nalgebra::RowVector4<f64>; 2]> = cameras
        .iter()
        .zip(xs)
        .map(|(p, x)| reduced_rows(p, x))
        .collect();
    let pivots: Vec<usize> = xs.iter().map(pivot_index).collect();
    // First pass: unit rows. Later passes: rows divided by the previous depths.
    let mut weights: Vec<[f64; 2]> = rows
        .iter()
        .map(|r| {
            r.map(|row| row.norm())
                .map(|n| if n > 0.0 { 1.0 / n } else { 1.0 })
        })
        .collect();
    let mut solution = None;
    for pass in 0..=iterations {
        let mut acc = TriangularAccumulator::<4>::new();
        for (r, w) in rows.iter().zip(&weights) {
            acc.push(&(r[0] * w[0]));
            acc.push(&(r[1] * w[1]));
        }
        let (v, sv) = acc.null_vector()?;
        let s = sv;
        if s[0].is_nan() || s[0] <= 0.0 || s[2] <= 1e-12 * s[0] {
            if pass > 0 {
                break; // keep the previous, well-posed estimate
            }
            return Err(MvgError::degenerate(
                "the viewing rays do not fix the point (rank < 3): the point lies on the line of the camera centres or at a centre",
                "add a view whose centre is off that line",
            ));
        }
        let x = Vec4::new(v[0], v[1], v[2], v[3]);
        solution = Some((x, s));
        if pass < iterations {
            for (i, w) in weights.iter_mut().enumerate() {
                let depth = (cameras[i] * x)[pivots[i]].abs();
                if depth > 1e-12 * (cameras[i].norm() * x.norm()) {
                    *w = [1.0 / depth; 2];
                }
            }
        }
    }
    let (mut x, s) = solution.expect("the first pass either succeeds or returns");
    let depth = |x: &Vec4, i: usize| xs[i].dot(&(cameras[i] * x)) / xs[i].norm_squared();
    if mostly_negative((0..cameras.len()).map(|i| depth(&x, i))) {
        x = -x;
    }
    let depths = (0..cameras.len()).map(|i| (i, depth(&x, i))).collect();
    Ok(TriangulatedPoint {
        x,
        depths,
        singular_values: s,
    })
}

/// Triangulate every track seen in at least `opts.min_views` views, in parallel.
///
/// The images are standardized by one transform computed from all observations
/// ([`standardize::transform_for`]; one for all views keeps pixel errors comparable across
/// views) and cameras are scaled to unit norm. Points come back in the cameras' world frame; depths refer to the
/// cameras as given and the pixel points `(u, v, 1)`. Entry `j` is `None` for a track seen too
/// rarely or whose rays are degenerate.
///
/// # Examples
///
/// ```
/// use mvg::camera::{intrinsics, MetricCamera};
/// use mvg::geom::{dehom, Vec4};
/// use mvg::triangulate::{triangulate_tracks, TriangulateOptions};
/// use mvg::Tracks;
/// use nalgebra::Vector3;
///
/// let k = intrinsics(500.0, 500.0, 320.0, 240.0, 0.0);
/// let up = Vector3::new(0.0, -1.0, 0.0);
/// let cameras: Vec<_> = [-1.0, 0.0, 1.0]
///     .iter()
///     .map(|&u| {
///         let c = Vector3::new(u, 0.0, -10.0);
///         MetricCamera::look_at(k, c, Vector3::zeros(), up).unwrap().projection()
///     })
///     .collect();
/// let points = [Vec4::new(0.5, 0.2, 0.1, 1.0), Vec4::new(-0.3, 0.4, -0.2, 1.0)];
///
/// // Track 0 is seen in every view, track 1 only in view 2.
/// let mut tracks = Tracks::new(3, 2);
/// for (i, p) in cameras.iter().enumerate() {
///     tracks.set(i, 0, dehom(&(p * points[0])).unwrap());
/// }
/// tracks.set(2, 1, dehom(&(cameras[2] * points[1])).unwrap());
///
/// let found = triangulate_tracks(&cameras, &tracks, &TriangulateOptions::default()).unwrap();
/// let x = found[0].as_ref().unwrap().x;
/// assert!((x / x.w - points[0]).norm() < 1e-9);
/// assert!(found[1].is_none()); // seen in one view only
/// ```
pub fn triangulate_tracks(
    cameras: &[Mat34],
    tracks: &Tracks,
    opts: &TriangulateOptions,
) -> Result<Vec<Option<TriangulatedPoint>>> {
    if cameras.len() != tracks.views() {
        return Err(MvgError::argument(
            "cameras",
            format!("{} cameras for {} views", cameras.len(), tracks.views()),
        ));
    }
    // One transform for every image: the weighted rows are then the same multiple of the
    // pixel error in every view, so reweighting converges to the pixel-space optimum.
    let all = || (0..tracks.views()).flat_map(|i| tracks.view_observations(i).map(|(_, p)| p));
    let common = standardize::transform_for(opts.standardization, all())
        .unwrap_or_else(|_| ImageTransform::identity());
    let transforms = vec![common; tracks.views()];
    let std_cams: Vec<Mat34> = cameras
        .iter()
        .zip(&transforms)
        .map(|(p, t)| crate::camera::normalize_frobenius(&t.standardize_camera(p)))
        .collect();
    let solve = |cams: &[Mat34]| -> Vec<Option<TriangulatedPoint>> {
        (0..tracks.tracks())
            .into_par_iter()
            .map(|j| {
                let (views, xs): (Vec<usize>, Vec<Vec3>) = tracks
                    .track_observations(j)
                    .map(|(i, p)| (i, transforms[i].apply(&Vec3::new(p.x, p.y, 1.0))))
                    .unzip();
                if views.len() < opts.min_views.max(2) {
                    return None;
                }
                let cs: Vec<Mat34> = views.iter().map(|&i| cams[i]).collect();
                triangulate_point_reweighted(&cs, &xs, opts.reweight_iterations).ok()
            })
            .collect()
    };
    // No world standardization: with the images standardized and the cameras normalized the
    // systems are well conditioned, and on real data with gross mismatches a data-driven
    // world frame moved the linear solutions of the bad tracks away from the pixel optimum.
    let second = solve(&std_cams);
    Ok(second
        .into_iter()
        .enumerate()
        .map(|(j, t)| {
            let mut t = t?;
            let mut x = t.x / t.x.norm();
            // Depths in the caller's frame: cameras as given, pixel points (u, v, 1).
            let depth = |x: &Vec4, i: usize, p: &nalgebra::Vector2<f64>| {
                let xh = Vec3::new(p.x, p.y, 1.0);
                xh.dot(&(cameras[i] * x)) / xh.norm_squared()
            };
            let obs: Vec<_> = tracks.track_observations(j).collect();
            if mostly_negative(obs.iter().map(|(i, p)| depth(&x, *i, p))) {
                x = -x;
            }
            t.depths = obs.iter().map(|(i, p)| (*i, depth(&x, *i, p))).collect();
            t.x = x;
            Some(t)
        })
        .collect())
}
