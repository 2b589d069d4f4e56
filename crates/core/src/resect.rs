//! Camera resection by the direct linear transform from ≥ 6 known world points.
//!
//! Both point sets are standardized (Hartley in the image, centroid 0 / mean distance √3 in the
//! world) and each correspondence gives the two pivoted rows
//! `x^k (P^a · X) − x^a (P^k · X) = 0`, linear in the 12 entries of `P`.

use crate::error::{MvgError, Result};
use crate::geom::{mostly_negative, other_two, Mat34, Vec2, Vec3, Vec4};
use crate::linalg::null_vector;
use crate::standardize::{hartley, hartley_3d};
use crate::tensor::pivot_index;
use nalgebra::{DMatrix, Matrix3, Vector3};

/// A resected camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Resection {
    /// The camera in pixels, `λ (u, v, 1)ᵀ = P X`, unit Frobenius norm, sign chosen so that
    /// most depths are positive.
    pub p: Mat34,
    /// `λ_p = x_pᵀ (P X_p) / ‖x_p‖²` for each point, `x_p = (u, v, 1)`, `X_p = (X, 1)`.
    pub depths: Vec<f64>,
    /// Singular values of the standardized `2n × 12` system, decreasing.
    pub singular_values: Vec<f64>,
}

/// Resect a camera from `n ≥ 6` world points and their pixel images.
///
/// Errors: mismatched lengths, fewer than 6 points or non-finite values (invalid input);
/// coplanar or collinear world points, for which the DLT has no unique solution (degenerate).
///
/// # Examples
///
/// ```
/// use mvg::camera::{intrinsics, MetricCamera};
/// use mvg::geom::{dehom, Vec2, Vec4};
/// use mvg::resect::resect_dlt;
/// use nalgebra::Vector3;
///
/// let k = intrinsics(500.0, 500.0, 320.0, 240.0, 0.0);
/// let up = Vector3::new(0.0, -1.0, 0.0);
/// let c = Vector3::new(2.0, 1.0, -10.0);
/// let truth = MetricCamera::look_at(k, c, Vector3::zeros(), up).unwrap().projection();
///
/// let world: Vec<Vector3<f64>> = (0..8)
///     .map(|n| {
///         let s = n as f64;
///         Vector3::new((1.3 * s).sin(), (0.7 * s).cos(), (2.1 * s).sin())
///     })
///     .collect();
/// let image: Vec<Vec2> = world
///     .iter()
///     .map(|w| dehom(&(truth * Vec4::new(w.x, w.y, w.z, 1.0))).unwrap())
///     .collect();
///
/// let r = resect_dlt(&world, &image).unwrap();
/// // The camera up to scale: unit Frobenius norm, with the points in front (λ > 0).
/// assert!((r.p - truth / truth.norm()).norm() < 1e-9);
/// assert!(r.depths.iter().all(|&l| l > 0.0));
///
/// // Coplanar points do not fix the camera.
/// let flat: Vec<_> = world.iter().map(|w| Vector3::new(w.x, w.y, 0.0)).collect();
/// assert!(resect_dlt(&flat, &image).is_err());
/// ```
pub fn resect_dlt(world: &[Vector3<f64>], image: &[Vec2]) -> Result<Resection> {
    if world.len() != image.len() {
        return Err(MvgError::argument(
            "image",
            format!(
                "{} world points but {} image points",
                world.len(),
                image.len()
            ),
        ));
    }
    if world.len() < 6 {
        return Err(MvgError::argument(
            "world",
            format!("DLT resection needs at least 6 points, got {}", world.len()),
        ));
    }
    if let Some(k) = world.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(MvgError::argument(
            "world",
            format!("point {k} has a non-finite coordinate"),
        ));
    }
    if let Some(k) = image.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(MvgError::argument(
            "image",
            format!("point {k} has a non-finite coordinate"),
        ));
    }
    let tw = hartley_3d(world.iter().copied())?;
    let ti = hartley(image.iter().copied())?;
    let xw: Vec<Vec4> = world
        .iter()
        .map(|p| tw.apply(&Vec4::new(p.x, p.y, p.z, 1.0)))
        .collect();
    // Coplanarity: smallest eigenvalue of the standardized scatter matrix.
    let scatter = xw.iter().fold(Matrix3::zeros(), |m, x| {
        let v = Vector3::new(x.x, x.y, x.z);
        m + v * v.transpose()
    });
    let eig = scatter.symmetric_eigenvalues();
    if eig.min() <= 1e-10 * eig.max() {
        return Err(MvgError::degenerate(
            "the world points are coplanar (or collinear), so DLT resection has no unique solution",
            "add points off the plane, or use a planar pose method",
        ));
    }
    let n = world.len();
    let mut a = DMatrix::zeros(2 * n, 12);
    for (p, (x, u)) in xw.iter().zip(image).enumerate() {
        let x2 = ti.apply(&Vec3::new(u.x, u.y, 1.0));
        let k = pivot_index(&x2);
        for (r, &c) in other_two(k).iter().enumerate() {
            let row = 2 * p + r;
            for q in 0..4 {
                a[(row, 4 * c + q)] = x2[k] * x[q];
                a[(row, 4 * k + q)] = -x2[c] * x[q];
            }
        }
    }
    let (v, sv) = null_vector(&a)?;
    let p_std = Mat34::from_row_slice(v.as_slice());
    let mut p = crate::camera::normalize_frobenius(&(ti.t_inv * p_std * tw.h));
    let depth = |p: &Mat34, i: usize| {
        let x = Vec3::new(image[i].x, image[i].y, 1.0);
        x.dot(&(p * Vec4::new(world[i].x, world[i].y, world[i].z, 1.0))) / x.norm_squared()
    };
    if mostly_negative((0..n).map(|i| depth(&p, i))) {
        p = -p;
    }
    let depths = (0..n).map(|i| depth(&p, i)).collect();
    Ok(Resection {
        p,
        depths,
        singular_values: sv,
    })
}
