//! Linear triangulation from any number of views, by the reduced `2m × 4` system.
//!
//! Each view contributes the two pivoted rows `x^k P^a − x^a P^k` of
//! [`crate::tensor::reduced_rows`]; the point is the least-squares null vector. The batch
//! entry point standardizes each image (and the world frame) first, so results do not depend
//! on the pixel scale, and returns the projective depths `λ_i = x_iᵀ (P_i X) / ‖x_i‖²`.

use crate::error::{MvgError, Result};
use crate::geom::{Mat34, Vec3, Vec4};
use crate::linalg::null_vector;
use crate::standardize::{self, ImageTransform, Standardization, WorldTransform};
use crate::tensor::reduced_rows;
use crate::tracks::Tracks;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// A triangulated point.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangulatedPoint {
    /// Homogeneous world point, unit norm, sign chosen so that most depths are positive.
    pub x: Vec4,
    /// `(view, λ)` for each view used: `λ = x_iᵀ (P_i X) / ‖x_i‖²` with the cameras and
    /// homogeneous points as passed in.
    pub depths: Vec<(usize, f64)>,
    /// Singular values of the row-normalized reduced system, decreasing; `σ₄/σ₃` measures the
    /// fit and `σ₃/σ₁` the conditioning.
    pub singular_values: [f64; 4],
}

/// Options of [`triangulate_tracks`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulateOptions {
    /// Image standardization applied per view before solving (default Hartley).
    pub standardization: Standardization,
    /// Tracks seen in fewer views are left out (default 2, the minimum).
    pub min_views: usize,
}

impl Default for TriangulateOptions {
    fn default() -> Self {
        Self {
            standardization: Standardization::Hartley,
            min_views: 2,
        }
    }
}

/// Triangulate one point from `(camera, homogeneous image point)` pairs, as given (no
/// standardization: pass standardized cameras and points, or use [`triangulate_tracks`]).
///
/// Each pair of reduced rows is scaled to unit norm so that every view has comparable weight.
/// Errors: fewer than two views (invalid input); a rank-deficient system, such as all centres
/// on one line with the point on it or a point at a camera centre (degenerate).
pub fn triangulate_point(cameras: &[Mat34], xs: &[Vec3]) -> Result<TriangulatedPoint> {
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
    let mut a = DMatrix::zeros(2 * cameras.len(), 4);
    for (i, (p, x)) in cameras.iter().zip(xs).enumerate() {
        let rows = reduced_rows(p, x);
        for (r, row) in rows.iter().enumerate() {
            let n = row.norm();
            let row = if n > 0.0 { row / n } else { *row };
            a.row_mut(2 * i + r).copy_from(&row);
        }
    }
    let (v, sv) = null_vector(&a)?;
    let mut s = [0.0; 4];
    s.iter_mut().zip(&sv).for_each(|(d, v)| *d = *v);
    if s[0].is_nan() || s[0] <= 0.0 || s[2] <= 1e-12 * s[0] {
        return Err(MvgError::degenerate(
            "the viewing rays do not fix the point (rank < 3): the point lies on the line of the camera centres or at a centre",
            "add a view whose centre is off that line",
        ));
    }
    let mut x = Vec4::new(v[0], v[1], v[2], v[3]);
    let depth = |x: &Vec4, i: usize| xs[i].dot(&(cameras[i] * x)) / xs[i].norm_squared();
    let positive = (0..cameras.len()).filter(|&i| depth(&x, i) > 0.0).count();
    if 2 * positive < cameras.len() {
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
/// Each image is standardized from its own observations ([`standardize::transform_for`]; a
/// view with fewer than two distinct observations keeps pixel coordinates), cameras are scaled to unit norm,
/// and the world frame is standardized from a first pass (centroid 0, mean distance √3)
/// before the final solve. Points come back in the cameras' world frame; depths refer to the
/// cameras as given and the pixel points `(u, v, 1)`. Entry `j` is `None` for a track seen too
/// rarely or whose rays are degenerate.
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
    let transforms: Vec<ImageTransform> = (0..tracks.views())
        .map(|i| {
            standardize::transform_for(
                opts.standardization,
                tracks.view_observations(i).map(|(_, p)| p),
            )
            .unwrap_or_else(|_| ImageTransform::identity())
        })
        .collect();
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
                triangulate_point(&cs, &xs).ok()
            })
            .collect()
    };
    let first = solve(&std_cams);
    let finite: Vec<_> = first
        .iter()
        .flatten()
        .filter_map(|t| crate::geom::dehom3(&t.x))
        .collect();
    let world = standardize::hartley_3d(finite).unwrap_or_else(|_| WorldTransform::identity());
    let world_cams: Vec<Mat34> = std_cams
        .iter()
        .map(|p| crate::camera::normalize_frobenius(&world.standardize_camera(p)))
        .collect();
    let second = solve(&world_cams);
    Ok(second
        .into_iter()
        .enumerate()
        .map(|(j, t)| {
            let mut t = t?;
            let x = world.h_inv * t.x;
            let mut x = x / x.norm();
            // Depths in the caller's frame: cameras as given, pixel points (u, v, 1).
            let depth = |x: &Vec4, i: usize, p: &nalgebra::Vector2<f64>| {
                let xh = Vec3::new(p.x, p.y, 1.0);
                xh.dot(&(cameras[i] * x)) / xh.norm_squared()
            };
            let obs: Vec<_> = tracks.track_observations(j).collect();
            let positive = obs.iter().filter(|(i, p)| depth(&x, *i, p) > 0.0).count();
            if 2 * positive < obs.len() {
                x = -x;
            }
            t.depths = obs.iter().map(|(i, p)| (*i, depth(&x, *i, p))).collect();
            t.x = x;
            Some(t)
        })
        .collect())
}
