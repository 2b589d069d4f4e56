//! Fundamental matrices and epipoles from cameras.

use super::joint_image::{minor, rows_without};
use crate::camera::camera_center;
use crate::geom::{Mat3, Mat34, Vec3};

/// Fundamental matrix from view `i` to view `j`:
/// `F_ji[b][a] = (−1)^(a+b) det[P_i without row a ; P_j without row b]`.
///
/// Orientation as in OpenCV / Hartley–Zisserman: `x_jᵀ F_ji x_i = 0`, `l_j = F_ji x_i`.
/// Scale included, it equals `[e_i^j]× P_j P_i⁺`; its null vectors are `F_ji (P_i C_j) = 0`
/// and `(e_i^j)ᵀ F_ji = 0`.
pub fn fundamental_from_cameras(p_i: &Mat34, p_j: &Mat34) -> Mat3 {
    let mut f = Mat3::zeros();
    for a in 0..3 {
        let ri = rows_without(p_i, a);
        for b in 0..3 {
            let rj = rows_without(p_j, b);
            let s = if (a + b) % 2 == 0 { 1.0 } else { -1.0 };
            f[(b, a)] = s * minor([ri[0], ri[1], rj[0], rj[1]]);
        }
    }
    f
}

/// Epipole `e_i^j = P_j C_i`: the image in view `j` of the centre of view `i`
/// (centre by cofactors, so the sign is fixed).
pub fn epipole(p_i: &Mat34, p_j: &Mat34) -> Vec3 {
    p_j * camera_center(p_i)
}
