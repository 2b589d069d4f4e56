//! The joint-image Grassmannian: 4×4 minors of the stacked cameras, evaluated on demand.

use crate::camera::camera_center;
use crate::geom::{Mat3, Mat34, Vec3, Vec4};
use nalgebra::{Matrix4, RowVector4};

use super::{Quadrifocal, Trifocal};

/// `det` of the 4×4 matrix whose rows are `rows` (in order).
#[inline]
pub fn minor(rows: [RowVector4<f64>; 4]) -> f64 {
    Matrix4::from_rows(&rows).determinant()
}

/// The rows of `p` other than `a`, in increasing order.
#[inline]
pub(crate) fn rows_without(p: &Mat34, a: usize) -> [RowVector4<f64>; 2] {
    let (r0, r1) = match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    [p.row(r0).into_owned(), p.row(r1).into_owned()]
}

/// The stacked cameras `P_1 … P_m` viewed as the joint image's Grassmann coordinates.
///
/// Nothing is precomputed: each tensor entry is one 4×4 minor, evaluated when asked for. A
/// minor is addressed by four `(view, row)` pairs; the matching tensors are particular
/// arrangements of them with the signs of CONVENTIONS.md.
#[derive(Debug, Clone, Copy)]
pub struct JointImage<'a> {
    cameras: &'a [Mat34],
}

impl<'a> JointImage<'a> {
    /// Borrow the stacked cameras.
    pub fn new(cameras: &'a [Mat34]) -> Self {
        Self { cameras }
    }

    /// Number of views.
    pub fn views(&self) -> usize {
        self.cameras.len()
    }

    /// The cameras.
    pub fn cameras(&self) -> &'a [Mat34] {
        self.cameras
    }

    /// The Grassmann coordinate `det[row r₁ of P_{v₁}; …; row r₄ of P_{v₄}]`.
    pub fn coordinate(&self, rows: [(usize, usize); 4]) -> f64 {
        minor(rows.map(|(v, r)| self.cameras[v].row(r).into_owned()))
    }

    /// Centre of view `i` (cofactors, `P_i C_i = 0`).
    pub fn center(&self, i: usize) -> Vec4 {
        camera_center(&self.cameras[i])
    }

    /// Epipole `e_i^j = P_j C_i`: the image of centre `i` in view `j`.
    pub fn epipole(&self, i: usize, j: usize) -> Vec3 {
        self.cameras[j] * self.center(i)
    }

    /// Fundamental matrix `F_ji` (`x_jᵀ F_ji x_i = 0`).
    pub fn fundamental(&self, i: usize, j: usize) -> Mat3 {
        super::fundamental_from_cameras(&self.cameras[i], &self.cameras[j])
    }

    /// Trifocal tensor based in view `i`, with views `j`, `k`.
    pub fn trifocal(&self, i: usize, j: usize, k: usize) -> Trifocal {
        super::trifocal_from_cameras(&self.cameras[i], &self.cameras[j], &self.cameras[k])
    }

    /// Quadrifocal tensor of views `a, b, c, d`.
    pub fn quadrifocal(&self, a: usize, b: usize, c: usize, d: usize) -> Quadrifocal {
        super::quadrifocal_from_cameras(
            &self.cameras[a],
            &self.cameras[b],
            &self.cameras[c],
            &self.cameras[d],
        )
    }
}
