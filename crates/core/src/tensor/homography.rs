//! Plane homographies from cameras.

use super::joint_image::{minor, rows_without};
use crate::camera::{camera_center, pseudo_inverse};
use crate::geom::{Mat3, Mat34, Mat4, Vec4};
use nalgebra::RowVector4;

/// Homography induced by the world plane `p` (`p · X = 0`) from view `i` to view `j`,
/// `x_j ≃ H x_i`, as minors of the joint image (Triggs, Joint Image (1995), §7.6):
/// `H[c][a] = (−1)^a det[p ; P_i without row a ; row c of P_j]`.
///
/// Degenerate (zero) when the plane passes through the centre of view `i`.
pub fn homography_from_cameras(p_i: &Mat34, p_j: &Mat34, plane: &Vec4) -> Mat3 {
    let pr = RowVector4::new(plane[0], plane[1], plane[2], plane[3]);
    Mat3::from_fn(|c, a| {
        let sign = if a % 2 == 0 { 1.0 } else { -1.0 };
        let ri = rows_without(p_i, a);
        sign * minor([pr, ri[0], ri[1], p_j.row(c).into_owned()])
    })
}

/// The same homography by back-projection: `H = P_j (I − C_i p / (p · C_i)) P_i⁺`.
///
/// Equal to [`homography_from_cameras`] up to scale; `None` when the plane contains `C_i`.
pub fn homography_through_plane(p_i: &Mat34, p_j: &Mat34, plane: &Vec4) -> Option<Mat3> {
    let c = camera_center(p_i);
    let pc = plane.dot(&c);
    if pc.abs() <= 1e-300 {
        return None;
    }
    let pinv = pseudo_inverse(p_i)?;
    let m: Mat4 = Mat4::identity() - c * plane.transpose() / pc;
    Some(p_j * m * pinv)
}
