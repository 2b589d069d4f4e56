//! Fundamental matrices and epipoles from cameras.

use super::joint_image::{complementary_pairs, meet};
use crate::camera::camera_center;
use crate::geom::{Mat3, Mat34, Vec3};

/// Fundamental matrix from view `i` to view `j`:
/// `F_ji[b][a] = (−1)^(a+b) det[P_i without row a ; P_j without row b]`.
///
/// Orientation as in OpenCV / Hartley–Zisserman: `x_jᵀ F_ji x_i = 0`, `l_j = F_ji x_i`.
/// Scale included, it equals `[e_i^j]× P_j P_i⁺`; its null vectors are `F_ji (P_i C_j) = 0`
/// and `(e_i^j)ᵀ F_ji = 0`.
///
/// # Examples
///
/// ```
/// use mvg::geom::{Mat34, Vec4};
/// use mvg::tensor::{epipole, fundamental_from_cameras};
///
/// let p_i = Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
/// let p_j = Mat34::new(0.9, 0.1, 0.3, -1.0, -0.1, 1.0, 0.0, 0.2, -0.3, 0.0, 0.9, 0.1);
/// let f = fundamental_from_cameras(&p_i, &p_j);
///
/// let x = Vec4::new(0.3, -0.2, 4.0, 1.0);
/// let (y_i, y_j) = (p_i * x, p_j * x); // λ x = P X in each view
/// assert!(y_j.dot(&(f * y_i)).abs() < 1e-12 * f.norm() * y_i.norm() * y_j.norm());
///
/// // Scale included, the depth relation holds with ratio +1: F_ji y_i = e_i^j × y_j.
/// let e = epipole(&p_i, &p_j);
/// assert!((f * y_i - e.cross(&y_j)).norm() < 1e-12 * (f * y_i).norm());
/// // The epipole is the left null vector.
/// assert!((e.transpose() * f).norm() < 1e-12 * e.norm() * f.norm());
/// ```
pub fn fundamental_from_cameras(p_i: &Mat34, p_j: &Mat34) -> Mat3 {
    // Each entry pairs two rows of P_i with two rows of P_j: expand along the first pair.
    let (si, sj) = (complementary_pairs(p_i), complementary_pairs(p_j));
    Mat3::from_fn(|b, a| {
        let s = if (a + b) % 2 == 0 { 1.0 } else { -1.0 };
        s * meet(&si[a], &sj[b])
    })
}

/// Epipole `e_i^j = P_j C_i`: the image in view `j` of the centre of view `i`
/// (centre by cofactors, so the sign is fixed).
pub fn epipole(p_i: &Mat34, p_j: &Mat34) -> Vec3 {
    p_j * camera_center(p_i)
}
