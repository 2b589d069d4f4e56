//! Matching-constraint residuals: bilinear (F), trilinear (T) and quadrilinear (Q), for points,
//! lines and point–line incidences. All are algebraic residuals, zero for exact matches; the
//! estimators of later stages weight them into normalized (Mahalanobis) residuals.

use super::{Quadrifocal, Trifocal};
use crate::geom::{skew, Mat3, Vec3};

/// Epipolar (bilinear) residual `x_jᵀ F_ji x_i`.
#[inline]
pub fn epipolar_residual(f_ji: &Mat3, x_i: &Vec3, x_j: &Vec3) -> f64 {
    x_j.dot(&(f_ji * x_i))
}

/// Trilinear point residuals `[x_j]× M(x_i) [x_k]×` (9 equations, 4 independent),
/// with `M(x_i) = Σ_a x_i^a T[a]`.
pub fn trifocal_point_residuals(t: &Trifocal, x_i: &Vec3, x_j: &Vec3, x_k: &Vec3) -> Mat3 {
    skew(x_j) * t.contract_point(x_i) * skew(x_k)
}

/// Point–line–line incidence `l_jᵀ M(x_i) l_k` (one equation): the point of view `i` and the
/// lines of views `j`, `k` are images of one point on one world line.
#[inline]
pub fn trifocal_point_line_line(t: &Trifocal, x_i: &Vec3, l_j: &Vec3, l_k: &Vec3) -> f64 {
    l_j.dot(&(t.contract_point(x_i) * l_k))
}

/// Point–line–point incidence `(l_jᵀ M(x_i)) × x_k` (3 equations, 2 independent).
pub fn trifocal_point_line_point(t: &Trifocal, x_i: &Vec3, l_j: &Vec3, x_k: &Vec3) -> Vec3 {
    (t.contract_point(x_i).transpose() * l_j).cross(x_k)
}

/// Point–point–line incidence `x_j × (M(x_i) l_k)` (3 equations, 2 independent).
pub fn trifocal_point_point_line(t: &Trifocal, x_i: &Vec3, x_j: &Vec3, l_k: &Vec3) -> Vec3 {
    x_j.cross(&(t.contract_point(x_i) * l_k))
}

/// Line residual `l_i × T(l_j, l_k)` (3 equations, 2 independent): the transferred line
/// equals the measured one up to scale.
pub fn trifocal_line_residual(t: &Trifocal, l_i: &Vec3, l_j: &Vec3, l_k: &Vec3) -> Vec3 {
    l_i.cross(&t.transfer_line(l_j, l_k))
}

/// Quadrilinear line residual `Q(l_1, l_2, l_3, l_4)` for four lines through four image points.
#[inline]
pub fn quadrifocal_line_residual(q: &Quadrifocal, l: [&Vec3; 4]) -> f64 {
    q.contract(l[0], l[1], l[2], l[3])
}

/// Quadrilinear point residuals: `Q` contracted with `[x_1]×, …, [x_4]×` (81 equations,
/// 16 independent), entry `27a + 9b + 3c + d` using the `a`-th … `d`-th columns of the
/// cross-product matrices (each a line through its point).
pub fn quadrifocal_point_residuals(q: &Quadrifocal, x: [&Vec3; 4]) -> [f64; 81] {
    let s: [Mat3; 4] = x.map(skew);
    let mut out = [0.0; 81];
    for a in 0..3 {
        for b in 0..3 {
            for c in 0..3 {
                for d in 0..3 {
                    let (l1, l2, l3, l4) = (
                        s[0].column(a).into_owned(),
                        s[1].column(b).into_owned(),
                        s[2].column(c).into_owned(),
                        s[3].column(d).into_owned(),
                    );
                    out[27 * a + 9 * b + 3 * c + d] = q.contract(&l1, &l2, &l3, &l4);
                }
            }
        }
    }
    out
}
