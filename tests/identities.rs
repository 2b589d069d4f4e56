//! Property tests of every identity of docs/conventions.md, on random cameras and points.

use mvg::camera::{camera_center, decompose, pseudo_inverse};
use mvg::geom::{projective_distance, skew, Mat3, Mat34, Mat4, Vec3, Vec4};
use mvg::tensor::*;
use nalgebra::DMatrix;
use proptest::prelude::*;

fn mat34(v: &[f64]) -> Mat34 {
    Mat34::from_row_slice(v)
}

/// `m` random cameras and `n` random points, all points at depth ≥ 0.1 in every camera
/// and every camera of rank 3 with distinct centres.
fn scene(m: usize, n: usize) -> impl Strategy<Value = (Vec<Mat34>, Vec<Vec4>)> {
    (
        prop::collection::vec(-1.0..1.0f64, 12 * m),
        prop::collection::vec(-1.0..1.0f64, 3 * n),
    )
        .prop_filter_map("ill-conditioned draw", move |(c, x)| {
            let cams: Vec<Mat34> = c
                .chunks(12)
                .map(|v| {
                    let mut p = mat34(v);
                    p[(2, 3)] += 3.0; // keep the scene in front
                    p
                })
                .collect();
            let pts: Vec<Vec4> = x
                .chunks(3)
                .map(|v| Vec4::new(v[0], v[1], v[2], 1.0))
                .collect();
            for p in &cams {
                let m3: Mat3 = p.fixed_view::<3, 3>(0, 0).into();
                if m3.determinant().abs() < 0.05 {
                    return None;
                }
                if pts.iter().any(|x| (p * x).z.abs() < 0.1) {
                    return None;
                }
            }
            for i in 0..m {
                for j in 0..i {
                    if projective_distance(
                        camera_center(&cams[i]).as_slice(),
                        camera_center(&cams[j]).as_slice(),
                    ) < 0.05
                    {
                        return None;
                    }
                }
            }
            Some((cams, pts))
        })
}

fn rel(a: f64, scale: f64) -> f64 {
    a.abs() / scale.max(1e-300)
}

const TOL: f64 = 1e-9;

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn centre_is_null_vector((cams, _) in scene(1, 1)) {
        let c = camera_center(&cams[0]);
        prop_assert!((cams[0] * c).norm() <= TOL * cams[0].norm().powi(4));
    }

    #[test]
    fn epipolar_constraint_and_null_vectors((cams, pts) in scene(2, 5)) {
        let (pi, pj) = (&cams[0], &cams[1]);
        let f = fundamental_from_cameras(pi, pj);
        for x in &pts {
            let (xi, xj) = (pi * x, pj * x);
            prop_assert!(rel(epipolar_residual(&f, &xi, &xj), f.norm() * xi.norm() * xj.norm()) < TOL);
        }
        let e_ji = pi * camera_center(pj); // image of C_j in view i: right null vector
        prop_assert!((f * e_ji).norm() <= TOL * f.norm() * e_ji.norm());
        let e_ij = epipole(pi, pj); // e_i^j: left null vector
        prop_assert!((f.transpose() * e_ij).norm() <= TOL * f.norm() * e_ij.norm());
    }

    #[test]
    fn fundamental_equals_skew_epipole_times_pseudo_inverse((cams, _) in scene(2, 1)) {
        let (pi, pj) = (&cams[0], &cams[1]);
        let f = fundamental_from_cameras(pi, pj);
        let g = skew(&epipole(pi, pj)) * pj * pseudo_inverse(pi).unwrap();
        prop_assert!((f - g).norm() <= 1e-9 * f.norm());
    }

    #[test]
    fn fundamental_depth_relation((cams, pts) in scene(2, 5)) {
        let (pi, pj) = (&cams[0], &cams[1]);
        let f = fundamental_from_cameras(pi, pj);
        let e = epipole(pi, pj);
        for x in &pts {
            let (yi, yj) = (pi * x, pj * x);
            let lhs = f * yi;
            let rhs = e.cross(&yj);
            prop_assert!((lhs - rhs).norm() <= 1e-9 * (f.norm() * yi.norm()));
            // The least-squares depth ratio recovers λ_j from λ_i exactly.
            let (xi, xj) = (yi / yi.z, yj / yj.z);
            let ex = e.cross(&xj);
            let lam_j = ex.dot(&(f * xi)) / ex.norm_squared() * yi.z;
            prop_assert!((lam_j - yj.z).abs() <= 1e-7 * yj.z.abs().max(1.0));
        }
    }

    #[test]
    fn closure_and_grassmann_consistency((cams, _) in scene(3, 1)) {
        let (pi, pj, pk) = (&cams[0], &cams[1], &cams[2]);
        let f_ji = fundamental_from_cameras(pi, pj);
        let closure = f_ji * pi - skew(&epipole(pi, pj)) * pj;
        prop_assert!(closure.norm() <= 1e-9 * f_ji.norm() * pi.norm());
        let f_ki = fundamental_from_cameras(pi, pk);
        let lhs = f_ki * (pi * camera_center(pj));
        let rhs = epipole(pi, pk).cross(&epipole(pj, pk));
        prop_assert!((lhs - rhs).norm() <= 1e-9 * rhs.norm().max(lhs.norm()));
    }

    #[test]
    fn trifocal_depth_relation_constraints_and_transfer((cams, pts) in scene(3, 4)) {
        let (pi, pj, pk) = (&cams[0], &cams[1], &cams[2]);
        let t = trifocal_from_cameras(pi, pj, pk);
        let (eij, eik) = (epipole(pi, pj), epipole(pi, pk));
        for x in &pts {
            let (yi, yj, yk) = (pi * x, pj * x, pk * x);
            let m = t.contract_point(&yi);
            let rhs = eij * yk.transpose() - yj * eik.transpose();
            prop_assert!((m - rhs).norm() <= 1e-9 * t.norm() * yi.norm());
            let r = trifocal_point_residuals(&t, &yi, &yj, &yk);
            prop_assert!(r.norm() <= 1e-9 * t.norm() * yi.norm() * yj.norm() * yk.norm());
            let xk = t.transfer_point(&yi, &yj).unwrap();
            prop_assert!(projective_distance(xk.as_slice(), yk.as_slice()) < 1e-7);
            // Lines through x_j and x_k: point–line–line incidence and point–line–point.
            let lj = yj.cross(&Vec3::new(0.3, -0.7, 1.0));
            let lk = yk.cross(&Vec3::new(-0.2, 0.5, 1.0));
            let s = t.norm() * yi.norm() * lj.norm() * lk.norm();
            prop_assert!(rel(trifocal_point_line_line(&t, &yi, &lj, &lk), s) < TOL);
            prop_assert!(trifocal_point_line_point(&t, &yi, &lj, &yk).norm() <= TOL * s * yk.norm());
            prop_assert!(trifocal_point_point_line(&t, &yi, &yj, &lk).norm() <= TOL * s * yj.norm());
        }
        // Line transfer: the images of one world line.
        let (a, b) = (pts[0], pts[1]);
        let line = |p: &Mat34| (p * a).cross(&(p * b));
        let (li, lj, lk) = (line(pi), line(pj), line(pk));
        prop_assert!(projective_distance(t.transfer_line(&lj, &lk).as_slice(), li.as_slice()) < 1e-7);
        prop_assert!(trifocal_line_residual(&t, &li, &lj, &lk).norm() <= 1e-9 * t.norm() * li.norm() * lj.norm() * lk.norm());
    }

    #[test]
    fn quadrifocal_constraint((cams, pts) in scene(4, 3), dirs in prop::collection::vec(-1.0..1.0f64, 12)) {
        let q = quadrifocal_from_cameras(&cams[0], &cams[1], &cams[2], &cams[3]);
        for x in &pts {
            let ys: Vec<Vec3> = cams.iter().map(|p| p * x).collect();
            let ls: Vec<Vec3> = (0..4).map(|v| ys[v].cross(&Vec3::new(dirs[3 * v], dirs[3 * v + 1], dirs[3 * v + 2]))).collect();
            let s = q.norm() * ls.iter().map(|l| l.norm()).product::<f64>();
            prop_assert!(rel(quadrifocal_line_residual(&q, [&ls[0], &ls[1], &ls[2], &ls[3]]), s) < TOL);
            let r = quadrifocal_point_residuals(&q, [&ys[0], &ys[1], &ys[2], &ys[3]]);
            let sp = q.norm() * ys.iter().map(|y| y.norm()).product::<f64>();
            prop_assert!(r.iter().all(|v| rel(*v, sp) < TOL));
        }
    }

    #[test]
    fn tensors_are_invariant_under_world_homographies((cams, _) in scene(4, 1), h in prop::collection::vec(-1.0..1.0f64, 16)) {
        let mut hm = Mat4::from_row_slice(&h);
        hm += Mat4::identity() * 2.0;
        let d = hm.determinant();
        prop_assume!(d.abs() > 0.1);
        let moved: Vec<Mat34> = cams.iter().map(|p| p * hm).collect();
        // Every 4×4 minor scales by det H: one global scale per tensor, the same for all.
        let f0 = fundamental_from_cameras(&cams[0], &cams[1]);
        let f1 = fundamental_from_cameras(&moved[0], &moved[1]);
        prop_assert!((f1 - f0 * d).norm() <= 1e-9 * f1.norm());
        let t0 = trifocal_from_cameras(&cams[0], &cams[1], &cams[2]).to_array();
        let t1 = trifocal_from_cameras(&moved[0], &moved[1], &moved[2]).to_array();
        prop_assert!(t0.iter().zip(&t1).all(|(a, b)| (b - a * d).abs() <= 1e-9 * t1.iter().map(|v| v.abs()).fold(0.0, f64::max)));
        let q0 = quadrifocal_from_cameras(&cams[0], &cams[1], &cams[2], &cams[3]);
        let q1 = quadrifocal_from_cameras(&moved[0], &moved[1], &moved[2], &moved[3]);
        prop_assert!(projective_distance(&q1.q, &q0.q) < 1e-9);
        // Epipoles: e = P_j C_i; the centre moves by adj(H), so e scales by det H too.
        let e0 = epipole(&cams[0], &cams[1]);
        let e1 = epipole(&moved[0], &moved[1]);
        prop_assert!((e1 - e0 * d).norm() <= 1e-9 * e1.norm());
    }

    #[test]
    fn plane_homography_maps_plane_points((cams, _) in scene(2, 1), pl in prop::collection::vec(-1.0..1.0f64, 3), uv in prop::collection::vec(-1.0..1.0f64, 8)) {
        let plane = Vec4::new(pl[0], pl[1], 1.0, pl[2]);
        let c = camera_center(&cams[0]);
        prop_assume!(plane.dot(&c).abs() > 1e-2 * c.norm());
        let h = homography_from_cameras(&cams[0], &cams[1], &plane);
        let g = homography_through_plane(&cams[0], &cams[1], &plane).unwrap();
        prop_assert!(projective_distance(h.as_slice(), g.as_slice()) < 1e-8);
        for k in 0..4 {
            // A point on the plane: z = −(a x + b y + d).
            let (x, y) = (uv[2 * k], uv[2 * k + 1]);
            let pt = Vec4::new(x, y, -(pl[0] * x + pl[1] * y + pl[2]), 1.0);
            let (xi, xj) = (cams[0] * pt, cams[1] * pt);
            prop_assert!(projective_distance((h * xi).as_slice(), xj.as_slice()) < 1e-8);
        }
    }

    #[test]
    fn reconstruction_equations((cams, pts) in scene(4, 1)) {
        let x = pts[0];
        let ys: Vec<Vec3> = cams.iter().map(|p| p * x).collect();
        let xs: Vec<Vec3> = ys.iter().map(|y| y / y.z).collect();
        // Basic system: (X, λ_1 … λ_m) is its null vector, λ_i the true depths.
        let a = basic_system(&cams, &xs);
        let mut v = x.as_slice().to_vec();
        v.extend(ys.iter().map(|y| y.z));
        let r = &a * nalgebra::DVector::from_vec(v.clone());
        prop_assert!(r.norm() <= 1e-12 * a.norm() * nalgebra::DVector::from_vec(v).norm());
        // Reduced system: rank 3, null vector X.
        let b = reduced_system(&cams, &xs);
        let (nv, sv) = mvg::linalg::null_vector(&b).unwrap();
        prop_assert!(sv[3] <= 1e-10 * sv[0]);
        prop_assert!(projective_distance(nv.as_slice(), x.as_slice()) < 1e-7);
    }

    #[test]
    fn rq_decomposition_recovers_k_r_t((cams, _) in scene(1, 1), s in -5.0..5.0f64) {
        prop_assume!(s.abs() > 0.1);
        let p = cams[0] * s;
        let (m, scale) = decompose(&p).unwrap();
        prop_assert!((m.r.determinant() - 1.0).abs() < 1e-10);
        prop_assert!((m.r * m.r.transpose() - Mat3::identity()).norm() < 1e-10);
        prop_assert!(m.k[(0, 0)] > 0.0 && m.k[(1, 1)] > 0.0 && m.k[(2, 2)] == 1.0);
        prop_assert!(m.k[(1, 0)] == 0.0 && m.k[(2, 0)] == 0.0 && m.k[(2, 1)] == 0.0);
        prop_assert!((m.projection() * scale - p).norm() <= 1e-9 * p.norm());
    }
}

/// Jacobian of all bilinear, trilinear and quadrilinear point constraints of `m` views with
/// respect to the `2m` image coordinates, by central differences (exact for these
/// multilinear constraints up to rounding).
fn constraint_jacobian(cams: &[Mat34], x: &Vec4) -> DMatrix<f64> {
    let m = cams.len();
    let base: Vec<Vec3> = cams
        .iter()
        .map(|p| {
            let y = p * x;
            y / y.z
        })
        .collect();
    let eval = |pts: &[Vec3]| -> Vec<f64> {
        let mut out = Vec::new();
        for i in 0..m {
            for j in 0..m {
                if i < j {
                    out.push(epipolar_residual(
                        &fundamental_from_cameras(&cams[i], &cams[j]),
                        &pts[i],
                        &pts[j],
                    ));
                }
                for k in 0..m {
                    if i != j && i != k && j < k {
                        let t = trifocal_from_cameras(&cams[i], &cams[j], &cams[k]);
                        out.extend(trifocal_point_residuals(&t, &pts[i], &pts[j], &pts[k]).iter());
                    }
                }
            }
        }
        if m >= 4 {
            let q = quadrifocal_from_cameras(&cams[0], &cams[1], &cams[2], &cams[3]);
            out.extend(quadrifocal_point_residuals(
                &q,
                [&pts[0], &pts[1], &pts[2], &pts[3]],
            ));
        }
        out
    };
    let rows = eval(&base).len();
    let h = 1e-4;
    let mut jac = DMatrix::zeros(rows, 2 * m);
    for v in 0..m {
        for c in 0..2 {
            let mut plus = base.clone();
            let mut minus = base.clone();
            plus[v][c] += h;
            minus[v][c] -= h;
            let (a, b) = (eval(&plus), eval(&minus));
            for r in 0..rows {
                jac[(r, 2 * v + c)] = (a[r] - b[r]) / (2.0 * h);
            }
        }
    }
    jac
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// A point correspondence in m views has 2m − 3 independent matching constraints.
    #[test]
    fn independent_constraints_per_view_set((cams, pts) in scene(5, 1)) {
        for m in 2..=5 {
            let jac = constraint_jacobian(&cams[..m], &pts[0]);
            let sv = jac.singular_values();
            let mut s: Vec<f64> = sv.iter().copied().collect();
            s.sort_by(|a, b| b.total_cmp(a));
            let rank = s.iter().filter(|&&v| v > 1e-7 * s[0]).count();
            prop_assert_eq!(rank, 2 * m - 3, "m = {}, singular values {:?}", m, s);
        }
    }
}

#[test]
fn centre_of_canonical_camera_has_the_convention_sign() {
    let p = Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    assert_eq!(camera_center(&p), Vec4::new(0.0, 0.0, 0.0, -1.0));
}

#[test]
fn degenerate_camera_is_reported() {
    let p = Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let err = decompose(&p).unwrap_err();
    assert!(err.is_degenerate(), "{err}");
}

/// The determinant of the rows `(view, row)` of the stacked cameras by nalgebra's LU
/// factorization: independent of the Laplace expansion the library uses.
fn lu_det(cams: &[Mat34], rows: [(usize, usize); 4]) -> f64 {
    nalgebra::Matrix4::from_rows(&rows.map(|(v, r)| cams[v].row(r).into_owned())).determinant()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, .. ProptestConfig::default() })]

    /// F, T and Q are arrangements of the joint image's Grassmann coordinates, with the signs
    /// of the conventions.
    #[test]
    fn tensors_are_views_of_the_joint_image((cams, _) in scene(4, 1)) {
        let j = JointImage::new(&cams);
        let without = |a: usize| -> [usize; 2] { match a { 0 => [1, 2], 1 => [0, 2], _ => [0, 1] } };
        let f = j.fundamental(0, 1);
        let t = j.trifocal(0, 1, 2);
        let q = j.quadrifocal(0, 1, 2, 3);
        for a in 0..3 {
            let [a1, a2] = without(a);
            for b in 0..3 {
                let [b1, b2] = without(b);
                let sign = if (a + b) % 2 == 0 { 1.0 } else { -1.0 };
                let g = sign * lu_det(&cams, [(0, a1), (0, a2), (1, b1), (1, b2)]);
                prop_assert!((f[(b, a)] - g).abs() <= 1e-12 * f.norm());
                for c in 0..3 {
                    let sa = if a % 2 == 0 { 1.0 } else { -1.0 };
                    let g = sa * lu_det(&cams, [(0, a1), (0, a2), (1, b), (2, c)]);
                    prop_assert!((t.get(a, b, c) - g).abs() <= 1e-12 * t.norm());
                    for d in 0..3 {
                        let g = lu_det(&cams, [(0, a), (1, b), (2, c), (3, d)]);
                        prop_assert!((q.get(a, b, c, d) - g).abs() <= 1e-12 * q.norm());
                    }
                }
            }
        }
        prop_assert!((j.epipole(0, 1) - epipole(&cams[0], &cams[1])).norm() == 0.0);
        // The coordinate accessor agrees with the independent determinant as well.
        let rows = [(0, 2), (1, 0), (2, 1), (3, 2)];
        prop_assert!((j.coordinate(rows) - lu_det(&cams, rows)).abs() <= 1e-12 * q.norm());
    }

    /// World and image changes of coordinates act on cameras as `T P H⁻¹`.
    #[test]
    fn camera_transforms_preserve_projections((cams, pts) in scene(1, 3), h in prop::collection::vec(-0.5..0.5f64, 16), s in 0.01..100.0f64) {
        let hm = Mat4::from_row_slice(&h) + Mat4::identity();
        prop_assume!(hm.determinant().abs() > 0.1);
        let t = Mat3::new(s, 0.0, 3.0, 0.0, s, -7.0, 0.0, 0.0, 1.0);
        let moved = mvg::camera::transform_image(&t, &mvg::camera::transform_world(&cams[0], &hm).unwrap());
        for x in &pts {
            let a = moved * (hm * x);
            let b = t * (cams[0] * x);
            prop_assert!((a - b).norm() <= 1e-9 * b.norm());
        }
        let unit = mvg::camera::normalize_frobenius(&cams[0]);
        prop_assert!((unit.norm() - 1.0).abs() < 1e-12);
        prop_assert!(projective_distance(unit.as_slice(), cams[0].as_slice()) < 1e-12);
    }
}
