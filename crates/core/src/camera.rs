//! Projective and metric cameras.
//!
//! A projective camera is a 3×4 matrix `P` with `λ x = P X` (`λ` the projective depth).
//! Its centre is taken by cofactors with the sign of docs/conventions.md (“Points and cameras”),
//! `C[k] = (−1)^k det(P without column k)`, so that `P C = 0` and `[I | 0]` has `C = (0,0,0,−1)`;
//! the epipoles `e_i^j = P_j C_i` and every tensor identity of [`crate::tensor`] depend on it.
//!
//! Metric cameras are world-to-camera, `x ≃ K (R X + t)` with `t = −R c`, `K` upper triangular
//! with positive diagonal and `K[2][2] = 1`, `det R = +1` (the OpenCV / COLMAP convention).

use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat34, Mat4, Vec4};
use nalgebra::{Matrix3, Vector3};

/// Determinant of the 3×3 matrix made of columns `cols` of `p`.
fn det3_cols(p: &Mat34, cols: [usize; 3]) -> f64 {
    let c = |k: usize| -> Vector3<f64> { p.column(k).into_owned() };
    Matrix3::from_columns(&[c(cols[0]), c(cols[1]), c(cols[2])]).determinant()
}

/// Centre of a projective camera by cofactors: `C[k] = (−1)^k det(P without column k)`.
///
/// `P C = 0` exactly in exact arithmetic; `C` is zero when `P` has rank < 3.
pub fn camera_center(p: &Mat34) -> Vec4 {
    Vec4::new(
        det3_cols(p, [1, 2, 3]),
        -det3_cols(p, [0, 2, 3]),
        det3_cols(p, [0, 1, 3]),
        -det3_cols(p, [0, 1, 2]),
    )
}

/// Scale `P` to unit Frobenius norm (the gauge used before autocalibration and in tensor tests).
pub fn normalize_frobenius(p: &Mat34) -> Mat34 {
    let n = p.norm();
    if n > 0.0 {
        p / n
    } else {
        *p
    }
}

/// Camera after a change of image coordinates `x' = T x`: `P' = T P`.
pub fn transform_image(t: &Mat3, p: &Mat34) -> Mat34 {
    t * p
}

/// Camera after a change of world coordinates `X' = H X`: `P' = P H⁻¹`.
///
/// Returns `None` when `H` is singular.
pub fn transform_world(p: &Mat34, h: &Mat4) -> Option<Mat34> {
    h.try_inverse().map(|hi| p * hi)
}

/// Moore–Penrose pseudo-inverse `P⁺ = Pᵀ (P Pᵀ)⁻¹` of a full-rank camera (4×3).
pub fn pseudo_inverse(p: &Mat34) -> Option<nalgebra::Matrix4x3<f64>> {
    (p * p.transpose()).try_inverse().map(|m| p.transpose() * m)
}

/// A calibrated (metric) camera `P = K [R | t]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricCamera {
    /// Intrinsics: upper triangular, positive diagonal, `K[2][2] = 1`.
    pub k: Mat3,
    /// World-to-camera rotation, `det R = +1`.
    pub r: Mat3,
    /// Translation, `t = −R c`.
    pub t: Vector3<f64>,
}

impl MetricCamera {
    /// `K [R | t]` as a 3×4 matrix.
    pub fn projection(&self) -> Mat34 {
        let mut rt = Mat34::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        rt.set_column(3, &self.t);
        self.k * rt
    }

    /// The camera centre `c = −Rᵀ t` in world coordinates.
    pub fn center(&self) -> Vector3<f64> {
        -(self.r.transpose() * self.t)
    }

    /// Build from intrinsics, rotation and centre (`t = −R c`).
    pub fn from_center(k: Mat3, r: Mat3, c: Vector3<f64>) -> Self {
        Self { k, r, t: -(r * c) }
    }

    /// A camera at `c` looking at `target`, with image `y` down along `up`'s opposite
    /// (`up` is the world direction that appears upwards in the image).
    ///
    /// Returns `None` when the viewing direction is parallel to `up` or `c == target`.
    pub fn look_at(
        k: Mat3,
        c: Vector3<f64>,
        target: Vector3<f64>,
        up: Vector3<f64>,
    ) -> Option<Self> {
        let z = (target - c).try_normalize(1e-12)?;
        let x = z.cross(&up).try_normalize(1e-12)?;
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        Some(Self::from_center(k, r, c))
    }

    /// Cheirality: the depth of a Euclidean point in front of the camera (`> 0` when in front).
    pub fn depth(&self, x: &Vector3<f64>) -> f64 {
        (self.r * x + self.t).z
    }
}

/// Intrinsics matrix `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`.
pub fn intrinsics(fx: f64, fy: f64, cx: f64, cy: f64, skew: f64) -> Mat3 {
    Mat3::new(fx, skew, cx, 0.0, fy, cy, 0.0, 0.0, 1.0)
}

/// RQ decomposition `M = K R` of a nonsingular 3×3 matrix with `K` upper triangular,
/// positive diagonal, and `R` orthogonal with `det R = sign(det M)`.
pub fn rq3(m: &Mat3) -> (Mat3, Mat3) {
    // With the row-reversing permutation E: (E M)ᵀ = Q U gives M = (E Uᵀ E)(E Qᵀ),
    // where E Uᵀ E is upper triangular and E Qᵀ orthogonal.
    let e = Mat3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (e * m).transpose().qr();
    let (q, u) = (qr.q(), qr.r());
    let mut k = e * u.transpose() * e;
    let mut r = e * q.transpose();
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            // K D, D R with D = diag(±1): the product is unchanged.
            for row in 0..3 {
                k[(row, i)] = -k[(row, i)];
            }
            for col in 0..3 {
                r[(i, col)] = -r[(i, col)];
            }
        }
    }
    (k, r)
}

/// Decompose a finite projective camera as `P = s K [R | t]`.
///
/// Sign fixes (docs/conventions.md, “Metric cameras”): the overall sign of `P` is chosen so that `det R = +1`, then
/// `diag K > 0` and `K[2][2] = 1`. Returns the metric camera and the scale `s` (which carries
/// the sign of `P`).
///
/// Errors with [`MvgError::Degenerate`] when the left 3×3 block is singular (a camera at
/// infinity, such as an affine camera, has no such decomposition).
///
/// # Examples
///
/// ```
/// use mvg::camera::{decompose, intrinsics, MetricCamera};
/// use nalgebra::{Rotation3, Vector3};
///
/// let k = intrinsics(800.0, 780.0, 320.0, 240.0, 0.5);
/// let r = *Rotation3::from_euler_angles(0.1, -0.2, 0.3).matrix();
/// let c = Vector3::new(1.0, 2.0, -5.0);
/// let p = MetricCamera::from_center(k, r, c).projection() * -2.5; // any scale, either sign
///
/// let (cam, s) = decompose(&p).unwrap();
/// assert!((cam.k - k).norm() < 1e-9 * k.norm() && (cam.r - r).norm() < 1e-12);
/// assert!((cam.center() - c).norm() < 1e-9 && (s + 2.5).abs() < 1e-12);
/// assert!((cam.r.determinant() - 1.0).abs() < 1e-12);
/// assert!((cam.projection() * s - p).norm() < 1e-9 * p.norm());
///
/// // An affine camera (centre at infinity) has no such decomposition.
/// let mut affine = p;
/// affine.fixed_view_mut::<1, 3>(2, 0).fill(0.0);
/// assert!(decompose(&affine).is_err());
/// ```
pub fn decompose(p: &Mat34) -> Result<(MetricCamera, f64)> {
    let m: Mat3 = p.fixed_view::<3, 3>(0, 0).into();
    let det = m.determinant();
    let scale_ref = m.norm().powi(3);
    if !det.is_finite() || det.abs() <= 1e-12 * scale_ref || scale_ref == 0.0 {
        return Err(MvgError::degenerate(
            "the camera's left 3×3 block is singular (centre at infinity)",
            "decompose only finite cameras; upgrade an affine or projective camera to a metric frame first",
        ));
    }
    let sign = det.signum();
    let (k_raw, r) = rq3(&(m * sign));
    let s = k_raw[(2, 2)];
    let p4: Vector3<f64> = p.column(3).into_owned() * sign;
    let k_inv = k_raw
        .try_inverse()
        .ok_or_else(|| MvgError::degenerate("singular intrinsics", "check the camera"))?;
    let t = k_inv * p4;
    Ok((MetricCamera { k: k_raw / s, r, t }, s * sign))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_puts_up_at_the_top_of_the_image() {
        let k = intrinsics(100.0, 100.0, 50.0, 50.0, 0.0);
        let up = Vector3::new(0.0, 0.0, 1.0);
        let cam =
            MetricCamera::look_at(k, Vector3::new(-5.0, 0.0, 0.0), Vector3::zeros(), up).unwrap();
        assert!((cam.r.determinant() - 1.0).abs() < 1e-12);
        let project = |x: Vector3<f64>| {
            let y = cam.projection() * Vec4::new(x.x, x.y, x.z, 1.0);
            (y.x / y.z, y.y / y.z)
        };
        let (_, v_top) = project(up);
        let (u0, v0) = project(Vector3::zeros());
        assert!((u0 - 50.0).abs() < 1e-9 && (v0 - 50.0).abs() < 1e-9);
        assert!(v_top < v0, "image y points down, so `up` has a smaller v");
        assert!(cam.depth(&Vector3::zeros()) > 0.0);
        assert!(MetricCamera::look_at(k, Vector3::zeros(), up, up).is_none());
    }

    #[test]
    fn rq_factors_are_triangular_and_orthogonal() {
        let m = Mat3::new(2.0, 1.0, 3.0, -1.0, 4.0, 0.5, 0.3, 0.2, 1.0);
        let (k, r) = rq3(&m);
        assert!((k * r - m).norm() < 1e-12);
        assert!((r * r.transpose() - Mat3::identity()).norm() < 1e-12);
        assert!(k[(1, 0)].abs() < 1e-15 && k[(2, 0)].abs() < 1e-15 && k[(2, 1)].abs() < 1e-15);
        assert!((0..3).all(|i| k[(i, i)] > 0.0));
    }
}
