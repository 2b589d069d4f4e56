//! The joint-image Grassmannian: 4×4 minors of the stacked cameras, evaluated on demand.

use crate::camera::camera_center;
use crate::geom::{other_two, Mat3, Mat34, Vec3, Vec4};
use nalgebra::RowVector4;

use super::{Quadrifocal, Trifocal};

/// The six 2×2 minors of a pair of 4-vector rows, `p_jk = r0[j] r1[k] − r0[k] r1[j]` in the
/// order `(01, 02, 03, 12, 13, 23)`: the Plücker coordinates of the line the two rows span.
#[inline]
pub fn pair_minors(r0: &RowVector4<f64>, r1: &RowVector4<f64>) -> [f64; 6] {
    let m = |j: usize, k: usize| r0[j] * r1[k] - r0[k] * r1[j];
    [m(0, 1), m(0, 2), m(0, 3), m(1, 2), m(1, 3), m(2, 3)]
}

/// `det[a; b]` of the 4×4 matrix whose first two rows have pair minors `top` and last two
/// rows `bottom` (Laplace expansion along the first two rows).
#[inline]
pub fn meet(top: &[f64; 6], bottom: &[f64; 6]) -> f64 {
    top[0] * bottom[5] - top[1] * bottom[4] + top[2] * bottom[3] + top[3] * bottom[2]
        - top[4] * bottom[1]
        + top[5] * bottom[0]
}

/// `det` of the 4×4 matrix whose rows are `rows` (in order), by Laplace expansion along the
/// first two rows ([`pair_minors`], [`meet`]).
#[inline]
pub fn minor(rows: [RowVector4<f64>; 4]) -> f64 {
    meet(
        &pair_minors(&rows[0], &rows[1]),
        &pair_minors(&rows[2], &rows[3]),
    )
}

/// Pair minors of the two rows of `p` other than `a`, for `a = 0, 1, 2`.
#[inline]
pub(crate) fn complementary_pairs(p: &Mat34) -> [[f64; 6]; 3] {
    [0, 1, 2].map(|a| {
        let [r0, r1] = rows_without(p, a);
        pair_minors(&r0, &r1)
    })
}

/// The rows of `p` other than `a`, in increasing order.
#[inline]
pub(crate) fn rows_without(p: &Mat34, a: usize) -> [RowVector4<f64>; 2] {
    other_two(a).map(|r| p.row(r).into_owned())
}

/// The stacked cameras `P_1 … P_m` viewed as the joint image's Grassmann coordinates.
///
/// Nothing is precomputed: each tensor entry is one 4×4 minor, evaluated when asked for. A
/// minor is addressed by four `(view, row)` pairs; the matching tensors are particular
/// arrangements of them with the signs of docs/conventions.md (“Matching tensors are minors of
/// the joint image”).
///
/// # Examples
///
/// ```
/// use mvg::geom::Mat34;
/// use mvg::tensor::JointImage;
///
/// let cameras = [
///     Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
///     Mat34::new(0.9, 0.1, 0.3, -1.0, -0.1, 1.0, 0.0, 0.2, -0.3, 0.0, 0.9, 0.1),
///     Mat34::new(1.0, -0.2, 0.0, 0.1, 0.2, 1.0, 0.1, -1.0, 0.0, -0.1, 1.0, 0.3),
///     Mat34::new(0.95, 0.0, -0.3, 1.0, 0.0, 1.0, 0.0, 0.5, 0.3, 0.0, 0.95, -0.2),
/// ];
/// let joint = JointImage::new(&cameras);
/// let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
///
/// // F_10[b][a] = (−1)^(a+b) det[P_0 without row a ; P_1 without row b], here a = 0, b = 2.
/// let f = joint.fundamental(0, 1);
/// assert!(close(f[(2, 0)], joint.coordinate([(0, 1), (0, 2), (1, 0), (1, 1)])));
/// // T[a][b][c] = (−1)^a det[P_0 without row a ; row b of P_1 ; row c of P_2], a = 1.
/// let t = joint.trifocal(0, 1, 2);
/// assert!(close(t.get(1, 0, 2), -joint.coordinate([(0, 0), (0, 2), (1, 0), (2, 2)])));
/// // Q[a][b][c][d] = det[row a of P_0 ; row b of P_1 ; row c of P_2 ; row d of P_3].
/// let q = joint.quadrifocal(0, 1, 2, 3);
/// assert!(close(q.get(2, 0, 1, 2), joint.coordinate([(0, 2), (1, 0), (2, 1), (3, 2)])));
///
/// // One consistent scale for all of them: the closure F_10 P_0 = [e_0^1]× P_1 holds exactly.
/// let e = joint.epipole(0, 1);
/// let closure = f * cameras[0] - mvg::geom::skew(&e) * cameras[1];
/// assert!(closure.norm() < 1e-12 * f.norm());
/// ```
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
