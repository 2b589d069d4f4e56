//! Coordinate standardization before estimation.
//!
//! Two schemes from the sources, both exposed:
//! - **Hartley**: per image, translate the centroid to the origin and scale isotropically so the
//!   mean distance from it is √2.
//! - **Triggs unit box** (CVPR'96): scale the image (the points' bounding box, or a given image
//!   size) isotropically into `[−1, 1]²`, homogenize, and normalize each homogeneous 3-vector to
//!   unit length ([`unit_norm`]); also usable for lines and for points near infinity.
//!
//! A camera estimated in standardized coordinates `x' = T x` is returned to pixels by
//! `P = T⁻¹ P'` ([`ImageTransform::unstandardize_camera`]).

use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat34, Mat4, Vec2, Vec3, Vec4};
use nalgebra::Vector3;

/// Which standardization an estimator applies to each image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Standardization {
    /// Use pixel coordinates as given (for ablations: the sources report results hundreds of
    /// times worse).
    None,
    /// Centroid to 0, mean distance √2.
    #[default]
    Hartley,
    /// Bounding box isotropically into `[−1, 1]²`.
    TriggsUnitBox,
}

/// A similarity `x' = T x` of the image plane (isotropic scale and translation), with its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageTransform {
    /// `T`, applied to homogeneous pixel points.
    pub t: Mat3,
    /// `T⁻¹`.
    pub t_inv: Mat3,
}

impl ImageTransform {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            t: Mat3::identity(),
            t_inv: Mat3::identity(),
        }
    }

    /// `x' = s (x − c)`: scale `s > 0` about centre `c`.
    pub fn scale_about(s: f64, c: Vec2) -> Self {
        let t = Mat3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0);
        let t_inv = Mat3::new(1.0 / s, 0.0, c.x, 0.0, 1.0 / s, c.y, 0.0, 0.0, 1.0);
        Self { t, t_inv }
    }

    /// The isotropic scale factor `s`.
    pub fn scale(&self) -> f64 {
        self.t[(0, 0)]
    }

    /// `T x` for a homogeneous point.
    #[inline]
    pub fn apply(&self, x: &Vec3) -> Vec3 {
        self.t * x
    }

    /// `T (u, v, 1)ᵀ` dehomogenized (an affine map, so never at infinity).
    #[inline]
    pub fn apply_point(&self, p: &Vec2) -> Vec2 {
        let s = self.t[(0, 0)];
        Vec2::new(s * p.x + self.t[(0, 2)], s * p.y + self.t[(1, 2)])
    }

    /// `T⁻ᵀ l` for a homogeneous line (lines map contravariantly).
    #[inline]
    pub fn apply_line(&self, l: &Vec3) -> Vec3 {
        self.t_inv.transpose() * l
    }

    /// `T P`: a pixel camera into standardized coordinates.
    pub fn standardize_camera(&self, p: &Mat34) -> Mat34 {
        self.t * p
    }

    /// `T⁻¹ P'`: a camera estimated in standardized coordinates back to pixels.
    pub fn unstandardize_camera(&self, p: &Mat34) -> Mat34 {
        self.t_inv * p
    }
}

fn no_points(what: &str) -> MvgError {
    MvgError::degenerate(
        format!("cannot standardize {what}: no points or all points coincide"),
        "provide at least two distinct points per image",
    )
}

/// Hartley standardization of a set of pixel points: centroid to 0, mean distance √2.
///
/// Errors with [`MvgError::Degenerate`] when there are no points or they all coincide.
pub fn hartley<I: IntoIterator<Item = Vec2>>(points: I) -> Result<ImageTransform> {
    let pts: Vec<Vec2> = points.into_iter().collect();
    hartley_of(&pts)
}

/// [`hartley`] of a slice of points, without copying them.
pub fn hartley_of(pts: &[Vec2]) -> Result<ImageTransform> {
    if pts.is_empty() {
        return Err(no_points("image points"));
    }
    let (c, mean) = centroid_and_mean_distance(pts);
    if !(mean > 0.0 && mean.is_finite()) {
        return Err(no_points("image points"));
    }
    Ok(ImageTransform::scale_about(
        std::f64::consts::SQRT_2 / mean,
        c,
    ))
}

/// The centroid `c` of `pts` (not empty) and their mean distance from it.
fn centroid_and_mean_distance(pts: &[Vec2]) -> (Vec2, f64) {
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vec2::zeros(), |a, p| a + p) / n;
    (c, pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n)
}

/// Triggs standardization: the bounding box of the points, scaled isotropically into `[−1, 1]²`
/// (the longer side spans `[−1, 1]`).
pub fn unit_box<I: IntoIterator<Item = Vec2>>(points: I) -> Result<ImageTransform> {
    let mut lo = Vec2::repeat(f64::INFINITY);
    let mut hi = Vec2::repeat(f64::NEG_INFINITY);
    let mut any = false;
    for p in points {
        lo = lo.inf(&p);
        hi = hi.sup(&p);
        any = true;
    }
    let side = (hi - lo).max();
    if !(any && side > 0.0 && side.is_finite()) {
        return Err(no_points("image points"));
    }
    Ok(ImageTransform::scale_about(2.0 / side, (lo + hi) / 2.0))
}

/// Triggs standardization for a known image size: `[0, w] × [0, h]` into `[−1, 1]²` isotropically.
pub fn unit_box_for_size(width: f64, height: f64) -> Result<ImageTransform> {
    let side = width.max(height);
    if !(side > 0.0 && side.is_finite()) {
        return Err(MvgError::argument(
            "image size",
            "width and height must be positive and finite",
        ));
    }
    Ok(ImageTransform::scale_about(
        2.0 / side,
        Vec2::new(width / 2.0, height / 2.0),
    ))
}

/// Scale a homogeneous 3-vector to unit length (the last step of Triggs' scheme).
#[inline]
pub fn unit_norm(x: &Vec3) -> Vec3 {
    let n = x.norm();
    if n > 0.0 {
        x / n
    } else {
        *x
    }
}

/// The standardizing transform of one set of points under `scheme`.
pub fn transform_for<I: IntoIterator<Item = Vec2>>(
    scheme: Standardization,
    points: I,
) -> Result<ImageTransform> {
    match scheme {
        Standardization::None => Ok(ImageTransform::identity()),
        Standardization::Hartley => hartley(points),
        Standardization::TriggsUnitBox => unit_box(points),
    }
}

/// [`transform_for`] of a slice of points, without copying them.
pub fn transform_of(scheme: Standardization, points: &[Vec2]) -> Result<ImageTransform> {
    match scheme {
        Standardization::Hartley => hartley_of(points),
        other => transform_for(other, points.iter().copied()),
    }
}

/// Image points standardized per view.
#[derive(Debug, Clone, PartialEq)]
pub struct StandardizedViews {
    /// `x[i][p] = T_i (u, v, 1)ᵀ`; for [`Standardization::TriggsUnitBox`] scaled to unit norm
    /// as that scheme prescribes ([`unit_norm`]).
    pub x: Vec<Vec<Vec3>>,
    /// `T_i`, one per view.
    pub transforms: Vec<ImageTransform>,
}

/// The one standardization entry point for many views: each view's pixel points
/// (`points_px[i][p]`) standardized with its own transform under `scheme`, homogenized.
///
/// Errors: a non-finite coordinate (invalid input, naming the point and view); a view whose
/// points all coincide (degenerate).
pub fn standardize_views(
    points_px: &[Vec<Vec2>],
    scheme: Standardization,
) -> Result<StandardizedViews> {
    let mut x = Vec::with_capacity(points_px.len());
    let mut transforms = Vec::with_capacity(points_px.len());
    for (i, view) in points_px.iter().enumerate() {
        if let Some(p) = view
            .iter()
            .position(|q| !(q.x.is_finite() && q.y.is_finite()))
        {
            return Err(MvgError::argument(
                "x",
                format!("point {p} of view {i} is not finite"),
            ));
        }
        let t = transform_of(scheme, view)?;
        let mut row = in_frame(view, &t);
        if scheme == Standardization::TriggsUnitBox {
            row.iter_mut().for_each(|y| *y = unit_norm(y));
        }
        x.push(row);
        transforms.push(t);
    }
    Ok(StandardizedViews { x, transforms })
}

/// `T (u, v, 1)ᵀ` for each pixel `(u, v)` of `view`.
fn in_frame(view: &[Vec2], t: &ImageTransform) -> Vec<Vec3> {
    view.iter()
        .map(|q| t.apply(&Vec3::new(q.x, q.y, 1.0)))
        .collect()
}

/// The homogeneous points `T_i (u, v, 1)ᵀ` of every view in the given frames (the points
/// of [`standardize_views`] when the transforms are already known).
pub fn homogeneous_in_frames(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
) -> Vec<Vec<Vec3>> {
    pixels
        .iter()
        .zip(transforms)
        .map(|(view, t)| in_frame(view, t))
        .collect()
}

/// A world similarity `X' = H X` with its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldTransform {
    /// `H`, applied to homogeneous world points.
    pub h: Mat4,
    /// `H⁻¹`; cameras transform as `P' = P H⁻¹`.
    pub h_inv: Mat4,
}

impl WorldTransform {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            h: Mat4::identity(),
            h_inv: Mat4::identity(),
        }
    }

    /// `X' = s (X − c)`.
    pub fn scale_about(s: f64, c: Vector3<f64>) -> Self {
        let mut h = Mat4::identity() * s;
        h[(3, 3)] = 1.0;
        h.fixed_view_mut::<3, 1>(0, 3).copy_from(&(-s * c));
        let mut h_inv = Mat4::identity() / s;
        h_inv[(3, 3)] = 1.0;
        h_inv.fixed_view_mut::<3, 1>(0, 3).copy_from(&c);
        Self { h, h_inv }
    }

    /// `H X`.
    pub fn apply(&self, x: &Vec4) -> Vec4 {
        self.h * x
    }

    /// `P H⁻¹`: a camera into the standardized world frame.
    pub fn standardize_camera(&self, p: &Mat34) -> Mat34 {
        p * self.h_inv
    }

    /// `P' H`: a camera from the standardized world frame back to the original one.
    pub fn unstandardize_camera(&self, p: &Mat34) -> Mat34 {
        p * self.h
    }
}

/// Hartley standardization of 3D points: centroid to 0, mean distance √3.
pub fn hartley_3d<I: IntoIterator<Item = Vector3<f64>>>(points: I) -> Result<WorldTransform> {
    let pts: Vec<Vector3<f64>> = points.into_iter().collect();
    if pts.is_empty() {
        return Err(no_points("world points"));
    }
    let c = pts.iter().fold(Vector3::zeros(), |a, p| a + p) / pts.len() as f64;
    let mean = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / pts.len() as f64;
    if !(mean > 0.0 && mean.is_finite()) {
        return Err(no_points("world points"));
    }
    Ok(WorldTransform::scale_about(3f64.sqrt() / mean, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_distance_is_the_plain_mean() {
        // Counts on and off a multiple of the four lanes, far from the origin.
        for n in 1..=11usize {
            let pts: Vec<Vec2> = (0..n)
                .map(|k| Vec2::new(500.0 + (k as f64 * 1.7).sin() * 90.0, 300.0 + k as f64))
                .collect();
            let c = pts.iter().fold(Vec2::zeros(), |a, p| a + p) / n as f64;
            let mean = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n as f64;
            let (c2, mean2) = centroid_and_mean_distance(&pts);
            assert!((c2 - c).norm() <= 1e-12 * c.norm(), "n = {n}");
            assert!((mean2 - mean).abs() <= 1e-12 * mean.max(1.0), "n = {n}");
        }
    }

    #[test]
    fn hartley_centres_and_scales() {
        let pts = [
            Vec2::new(100.0, 50.0),
            Vec2::new(300.0, 80.0),
            Vec2::new(120.0, 400.0),
        ];
        let t = hartley(pts).unwrap();
        let q: Vec<Vec2> = pts.iter().map(|p| t.apply_point(p)).collect();
        let c = q.iter().fold(Vec2::zeros(), |a, p| a + p) / 3.0;
        assert!(c.norm() < 1e-12);
        let mean = q.iter().map(|p| p.norm()).sum::<f64>() / 3.0;
        assert!((mean - 2f64.sqrt()).abs() < 1e-12);
        assert!((t.t * t.t_inv - Mat3::identity()).norm() < 1e-12);
    }

    #[test]
    fn unit_box_fits_square() {
        let pts = [
            Vec2::new(0.0, 0.0),
            Vec2::new(640.0, 480.0),
            Vec2::new(10.0, 5.0),
        ];
        let t = unit_box(pts).unwrap();
        for p in pts {
            let q = t.apply_point(&p);
            assert!(q.x.abs() <= 1.0 + 1e-12 && q.y.abs() <= 1.0 + 1e-12);
        }
        assert!((t.apply_point(&Vec2::new(640.0, 240.0)).x - 1.0).abs() < 1e-12);
    }

    #[test]
    fn coincident_points_are_degenerate() {
        assert!(hartley([Vec2::new(1.0, 1.0), Vec2::new(1.0, 1.0)])
            .unwrap_err()
            .is_degenerate());
        assert!(unit_box(std::iter::empty()).is_err());
        assert!(hartley_3d([Vector3::new(1.0, 2.0, 3.0)]).is_err());
    }

    #[test]
    fn world_transform_inverts() {
        let w = hartley_3d([Vector3::new(1.0, 2.0, 3.0), Vector3::new(-4.0, 0.5, 9.0)]).unwrap();
        assert!((w.h * w.h_inv - Mat4::identity()).norm() < 1e-12);
    }
}
