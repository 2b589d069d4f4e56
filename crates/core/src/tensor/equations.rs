//! The reconstruction equations of the joint image.
//!
//! The basic system stacks `P_i X − λ_i x_i = 0` for all views (unknowns `X` and the depths
//! `λ_i`); eliminating each depth leaves the reduced `2m × 4` system whose null vector is `X`.

use crate::geom::{other_two, Mat34, Vec3};
use nalgebra::{DMatrix, RowVector4};

/// The pivot used to eliminate the depth of `x`: the homogeneous coordinate `w` for a finite
/// point (`|w| ≥ 0.1 max(|x|, |y|)`, always true for standardized pixels), else the coordinate
/// of largest magnitude.
///
/// Pivoting on `w` makes each reduced row the depth times an image error,
/// `(w P^a − x^a P^w) X = λ (x̂^a − x^a)`, the weighting closest to the geometric error; the
/// fallback keeps the rows well conditioned for points near infinity.
#[inline]
pub fn pivot_index(x: &Vec3) -> usize {
    let a = x.map(f64::abs);
    if a.z >= 0.1 * a.x.max(a.y) {
        2
    } else if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    }
}

/// The two reduced rows of one view with pivoting on `k` = [`pivot_index`]`(x)`:
/// `x^k P^a − x^a P^k` for the two `a ≠ k` (`P^a` = row `a` of `P`).
///
#[inline]
pub fn reduced_rows(p: &Mat34, x: &Vec3) -> [RowVector4<f64>; 2] {
    let k = pivot_index(x);
    let others = other_two(k);
    let pk = p.row(k).into_owned();
    others.map(|a| p.row(a) * x[k] - pk * x[a])
}

/// Basic reconstruction system `[P_i | 0 … −x_i … 0]` of size `3m × (4 + m)`, unknowns
/// `(X, λ_1, …, λ_m)`: its null vector gives the point and its projective depths together.
pub fn basic_system(cameras: &[Mat34], xs: &[Vec3]) -> DMatrix<f64> {
    let m = cameras.len().min(xs.len());
    let mut a = DMatrix::zeros(3 * m, 4 + m);
    for (i, (p, x)) in cameras.iter().zip(xs).enumerate() {
        a.view_mut((3 * i, 0), (3, 4)).copy_from(p);
        for r in 0..3 {
            a[(3 * i + r, 4 + i)] = -x[r];
        }
    }
    a
}

/// Reduced reconstruction system of size `2m × 4` ([`reduced_rows`] of every view).
pub fn reduced_system(cameras: &[Mat34], xs: &[Vec3]) -> DMatrix<f64> {
    let m = cameras.len().min(xs.len());
    let mut a = DMatrix::zeros(2 * m, 4);
    for (i, (p, x)) in cameras.iter().zip(xs).enumerate() {
        let rows = reduced_rows(p, x);
        a.row_mut(2 * i).copy_from(&rows[0]);
        a.row_mut(2 * i + 1).copy_from(&rows[1]);
    }
    a
}
