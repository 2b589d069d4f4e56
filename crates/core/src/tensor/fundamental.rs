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
