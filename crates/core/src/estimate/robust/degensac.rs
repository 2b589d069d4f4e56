//! DEGENSAC (Chum, Werner & Matas, *Two-view geometry estimation unaffected by a dominant
//! plane*, CVPR 2005): detecting 7-point samples dominated by one plane, and recovering `F` by
//! plane and parallax.
//!
//! **Homographies compatible with F.** Every plane homography of a two-view geometry
//! `x_jᵀ F x_i = 0` has the form `H = A − e vᵀ` with `A = [e]× F` and `e` the epipole in view
//! `j` (`eᵀ F = 0`): indeed `F = [e]× H`, so `[e]× F = [e]×[e]× H = e (eᵀ H) − ‖e‖² H`. A point
//! on the plane satisfies `x_j ≃ H x_i`, i.e. `x_j × (A x_i) = (vᵀ x_i) (x_j × e)`. For a
//! correspondence consistent with `F` both sides are parallel (both are normal to the plane
//! spanned by `x_j` and `e`), so each of three correspondences gives one linear equation
//! `x_iᵀ v = b`, `b = (x_j × A x_i)·(x_j × e) / ‖x_j × e‖²`, and three of them fix `v`.
//!
//! **Dominant plane in a sample.** If ≥ 5 of the 7 correspondences of a sample lie on one
//! plane, one of the five triplets `{0,1,2}, {3,4,5}, {0,1,6}, {3,4,6}, {2,5,6}` lies inside
//! those 5 (each pair left out misses at least one triplet), so testing the homographies of the
//! five triplets finds it.
//!
//! **Plane and parallax.** Given the plane's `H`, an off-plane correspondence moves along its
//! epipolar line: `x_j`, `H x_i` and `e` are collinear, so `e` is the meet of the lines
//! `(H x_i) × x_j` of two off-plane correspondences and `F = [e]× H`.

use crate::geom::{skew, Mat3, Vec3};

/// The five triplets of a 7-sample of which at least one lies within any 5 of its points.
pub(crate) const TRIPLETS: [[usize; 3]; 5] =
    [[0, 1, 2], [3, 4, 5], [0, 1, 6], [3, 4, 6], [2, 5, 6]];

/// The epipole `e` in view `j` of `F` (`eᵀ F = 0`): the cross product of the pair of columns
/// of `F` with the largest cross product. `None` for a zero or rank-1 `F`.
pub(crate) fn left_epipole(f: &Mat3) -> Option<Vec3> {
    let c = [f.column(0), f.column(1), f.column(2)];
    let candidates = [c[0].cross(&c[1]), c[1].cross(&c[2]), c[2].cross(&c[0])];
    let best = candidates
        .into_iter()
        .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))?;
    let n = best.norm();
    (n > 1e-12 * f.norm_squared() && n.is_finite()).then(|| best / n)
}

/// The homography compatible with `F` (epipole `e` in view `j`) through three correspondences
/// `(x_i, x_j)` (homogeneous): `H = [e]× F − e vᵀ` with `v` solving `x_iᵀ v = b` (see the module
/// documentation). `None` when the three `x_i` are collinear or an `x_j` is at the epipole.
pub(crate) fn compatible_homography(
    f: &Mat3,
    e: &Vec3,
    xi: &[Vec3; 3],
    xj: &[Vec3; 3],
) -> Option<Mat3> {
    let a = skew(e) * f;
    let mut m = Mat3::zeros();
    let mut b = Vec3::zeros();
    for k in 0..3 {
        let xe = xj[k].cross(e);
        let d = xe.norm_squared();
        if d <= 1e-24 * xj[k].norm_squared() * e.norm_squared() {
            return None;
        }
        b[k] = xj[k].cross(&(a * xi[k])).dot(&xe) / d;
        m.set_row(k, &xi[k].transpose());
    }
    // Collinear x_i leave v undetermined; the bound is relative to the points' size so that
    // it means the same in pixels and in standardized coordinates.
    if m.determinant().abs() <= 1e-10 * xi[0].norm() * xi[1].norm() * xi[2].norm() {
        return None;
    }
    let v = m.lu().solve(&b)?;
    let h = a - e * v.transpose();
    h.iter().all(|x| x.is_finite()).then_some(h)
}

/// The epipole from two off-plane correspondences: the meet of `(H x_i) × x_j` for both.
/// `None` when the two lines coincide (or a point is on the plane, giving a zero line).
pub(crate) fn epipole_from_parallax(
    h: &Mat3,
    a: (&Vec3, &Vec3),
    b: (&Vec3, &Vec3),
) -> Option<Vec3> {
    let line = |x: &Vec3, y: &Vec3| {
        let hx = h * x;
        let l = hx.cross(y);
        // A point on the plane has no parallax: its line is rounding noise, not a direction.
        (l.norm() > 1e-12 * hx.norm() * y.norm()).then_some(l)
    };
    let (la, lb) = (line(a.0, a.1)?, line(b.0, b.1)?);
    let e = la.cross(&lb);
    let n = e.norm();
    (n > 1e-12 * la.norm() * lb.norm() && n.is_finite()).then(|| e / n)
}

/// `F = [e]× H` with `e` the epipole of two off-plane correspondences `(x_i, x_j)`
/// ([`epipole_from_parallax`]), scaled to unit Frobenius norm.
pub(crate) fn fundamental_from_parallax(
    h: &Mat3,
    a: &(Vec3, Vec3),
    b: &(Vec3, Vec3),
) -> Option<Mat3> {
    let f = skew(&epipole_from_parallax(h, (&a.0, &a.1), (&b.0, &b.1))?) * h;
    let n = f.norm();
    (n > 0.0 && n.is_finite()).then(|| f / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{hom, Mat34, Vec4};
    use crate::tensor::{epipole, fundamental_from_cameras, homography_from_cameras};
    use nalgebra::{Rotation3, Vector3};

    fn cameras() -> (Mat34, Mat34) {
        let k = Mat3::new(800.0, 0.0, 320.0, 0.0, 810.0, 240.0, 0.0, 0.0, 1.0);
        let pi = k * Mat34::identity();
        let r = Rotation3::from_euler_angles(0.05, -0.2, 0.03).into_inner();
        let t = Vector3::new(-1.0, 0.2, 0.3);
        let mut rt = Mat34::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rt.set_column(3, &t);
        (pi, k * rt)
    }

    fn project(p: &Mat34, x: &Vec4) -> Vec3 {
        let y = p * x;
        y / y.z
    }

    #[test]
    fn recovers_the_plane_homography_and_the_epipole() {
        let (pi, pj) = cameras();
        let f = fundamental_from_cameras(&pi, &pj);
        let plane = Vec4::new(0.1, -0.2, 1.0, -7.0); // z = 7 − 0.1 x + 0.2 y
        let h_true = homography_from_cameras(&pi, &pj, &plane);
        let on_plane = |x: f64, y: f64| Vec4::new(x, y, 7.0 - 0.1 * x + 0.2 * y, 1.0);
        let world = [on_plane(-1.0, 0.5), on_plane(1.5, 1.0), on_plane(0.3, -1.2)];
        let xi = world.map(|w| project(&pi, &w));
        let xj = world.map(|w| project(&pj, &w));
        let e = left_epipole(&f).unwrap();
        assert!((f.transpose() * e).norm() < 1e-12 * f.norm());
        let h = compatible_homography(&f, &e, &xi, &xj).unwrap();
        // H maps any plane point, not only the three used.
        let w = on_plane(-0.7, -0.4);
        let mapped = h * project(&pi, &w);
        assert!((mapped / mapped.z - project(&pj, &w)).norm() < 1e-9);
        assert!(
            crate::geom::projective_distance(h.as_slice(), h_true.as_slice()) < 1e-9,
            "{h} vs {h_true}"
        );
        // Two off-plane points give the epipole and F back.
        let off = [
            Vec4::new(0.4, 0.3, 4.0, 1.0),
            Vec4::new(-1.0, -0.8, 11.0, 1.0),
        ];
        let oi = off.map(|w| project(&pi, &w));
        let oj = off.map(|w| project(&pj, &w));
        let e2 = epipole_from_parallax(&h, (&oi[0], &oj[0]), (&oi[1], &oj[1])).unwrap();
        let e_true = epipole(&pi, &pj);
        assert!(crate::geom::projective_distance(e2.as_slice(), e_true.as_slice()) < 1e-9);
        let f2 = fundamental_from_parallax(&h, &(oi[0], oj[0]), &(oi[1], oj[1])).unwrap();
        assert!(crate::geom::projective_distance(f2.as_slice(), f.as_slice()) < 1e-9);
        // A plane point carries no parallax: its line is zero and gives no epipole.
        let p = hom(&nalgebra::Vector2::new(xi[0].x, xi[0].y));
        assert!(epipole_from_parallax(&h, (&p, &xj[0]), (&oi[0], &oj[0])).is_none());
    }

    #[test]
    fn every_five_points_contain_a_triplet() {
        for a in 0..7 {
            for b in (a + 1)..7 {
                assert!(
                    TRIPLETS.iter().any(|t| !t.contains(&a) && !t.contains(&b)),
                    "leaving out {a}, {b}"
                );
            }
        }
    }

    #[test]
    fn collinear_triplets_are_refused() {
        let (pi, pj) = cameras();
        let f = fundamental_from_cameras(&pi, &pj);
        let e = left_epipole(&f).unwrap();
        let world = [
            Vec4::new(0.0, 0.0, 5.0, 1.0),
            Vec4::new(1.0, 0.0, 5.0, 1.0),
            Vec4::new(2.0, 0.0, 5.0, 1.0),
        ];
        let xi = world.map(|w| project(&pi, &w));
        let xj = world.map(|w| project(&pj, &w));
        assert!(compatible_homography(&f, &e, &xi, &xj).is_none());
        assert!(left_epipole(&Mat3::zeros()).is_none());
    }
}
