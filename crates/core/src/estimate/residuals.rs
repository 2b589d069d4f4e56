//! Two-view error functions for fundamental matrices (`x_jᵀ F x_i = 0`) and homographies
//! (`x_j ≃ H x_i`).
//!
//! Every function takes pixel points `x_i`, `x_j` (homogenized as `(u, v, 1)`) and returns a
//! **squared** error in the squared units
//! of the coordinates given (px² for pixels). The geometric ones are invariant to the scale of
//! `F` or `H` and to Euclidean motions of either image, and scale by `s²` when both images are
//! scaled by `s`.
//!
//! The Sampson errors are the first-order approximation of the gold-standard cost
//! `min ‖x_i − x̂_i‖² + ‖x_j − x̂_j‖²` over corrected points satisfying the constraint exactly:
//! for a constraint vector `c(x_i, x_j) = 0` with Jacobian `J = ∂c/∂(x_i, x_j)`, it is
//! `cᵀ (J Jᵀ)⁻¹ c` (Hartley–Zisserman §4.2.6).

use crate::geom::{dehom, hom, Mat3, Vec2, Vec3};

/// `r²/d` with the conventions of a squared distance to a degenerate line: `0` when the residual
/// is exactly zero, `+∞` when only the normalizer vanishes.
#[inline]
fn ratio_or_inf(r2: f64, d: f64) -> f64 {
    if r2 == 0.0 {
        0.0
    } else if d > 0.0 {
        r2 / d
    } else {
        f64::INFINITY
    }
}

/// Sampson (first-order geometric) error of a correspondence under `F`, squared:
/// `(x_jᵀ F x_i)² / ((F x_i)_0² + (F x_i)_1² + (Fᵀ x_j)_0² + (Fᵀ x_j)_1²)`.
///
/// It approximates the squared distance the two points must move (jointly) to satisfy the
/// epipolar constraint. `0` on exact correspondences; `+∞` when both points sit on the epipoles
/// (both epipolar lines undefined) but the residual is not zero.
#[inline]
pub fn sampson_fundamental_sq(f: &Mat3, xi: &Vec2, xj: &Vec2) -> f64 {
    sampson_fundamental_scaled_sq(f, xi, xj, (1.0, 1.0))
}

/// [`sampson_fundamental_sq`] of points given in rescaled coordinates, measured in the units
/// of the original ones.
///
/// For `x'_i = s_i x_i + c_i`, `x'_j = s_j x_j + c_j` (an isotropic standardization of each
/// image, e.g. Hartley's) and `F'` the relation between them, the Jacobian of the constraint
/// in the original coordinates is the rescaled one times `diag(s_i, s_i, s_j, s_j)`, and the
/// algebraic residuals of the two frames differ by a constant factor, to which `cᵀ (J Jᵀ)⁻¹ c`
/// is invariant. So the original-unit error is
/// `(x'_jᵀ F' x'_i)² / (s_j² ‖(F' x'_i)₀₁‖² + s_i² ‖(F'ᵀ x'_j)₀₁‖²)`, with
/// `scales_sq = (s_i², s_j²)`; `(1, 1)` gives [`sampson_fundamental_sq`].
#[inline]
pub fn sampson_fundamental_scaled_sq(
    f: &Mat3,
    xi: &Vec2,
    xj: &Vec2,
    (si2, sj2): (f64, f64),
) -> f64 {
    let (hi, hj) = (hom(xi), hom(xj));
    let lj = f * hi;
    let li = f.transpose() * hj;
    let r = hj.dot(&lj);
    let d = sj2 * (lj.x * lj.x + lj.y * lj.y) + si2 * (li.x * li.x + li.y * li.y);
    ratio_or_inf(r * r, d)
}

/// Symmetric epipolar distance, squared: `d²(x_j, F x_i) + d²(x_i, Fᵀ x_j)`, the squared
/// distances of each point to the epipolar line of the other,
/// `r² (1/((Fx_i)_0² + (Fx_i)_1²) + 1/((Fᵀx_j)_0² + (Fᵀx_j)_1²))` with `r = x_jᵀ F x_i`.
///
/// A term whose epipolar line is undefined (the other point is on its epipole) is `+∞` unless
/// `r = 0`.
pub fn symmetric_epipolar_sq(f: &Mat3, xi: &Vec2, xj: &Vec2) -> f64 {
    let (hi, hj) = (hom(xi), hom(xj));
    let lj = f * hi;
    let li = f.transpose() * hj;
    let r = hj.dot(&lj);
    ratio_or_inf(r * r, lj.x * lj.x + lj.y * lj.y) + ratio_or_inf(r * r, li.x * li.x + li.y * li.y)
}

/// One-sided transfer error, squared: `‖x_j − π(H x_i)‖²` with `π` the dehomogenization.
/// `+∞` when `H x_i` is (numerically) at infinity (`|w| ≤ 1e-14 ‖H x_i‖`, see [`dehom`]).
pub fn transfer_sq(h: &Mat3, xi: &Vec2, xj: &Vec2) -> f64 {
    transfer_hom_sq(&(h * hom(xi)), xj)
}

fn transfer_hom_sq(y: &Vec3, target: &Vec2) -> f64 {
    dehom(y).map_or(f64::INFINITY, |p| (target - p).norm_squared())
}

/// The cofactor matrix of a 3×3 matrix: column `k` is the cross product of the other two
/// columns (cyclically), so that `Mᵀ cof(M) = det(M) I` and `adj(M) = cof(M)ᵀ`.
#[inline]
pub(crate) fn cofactor(m: &Mat3) -> Mat3 {
    let (c0, c1, c2) = (m.column(0), m.column(1), m.column(2));
    Mat3::from_columns(&[c1.cross(&c2), c2.cross(&c0), c0.cross(&c1)])
}

/// Symmetric transfer error, squared: `‖x_j − π(H x_i)‖² + ‖x_i − π(H⁻¹ x_j)‖²`.
///
/// `H⁻¹` is applied as the adjugate (equal up to scale, so no division by `det H`); `+∞` when
/// `H` is exactly singular or either transferred point is at infinity.
pub fn symmetric_transfer_sq(h: &Mat3, xi: &Vec2, xj: &Vec2) -> f64 {
    if h.determinant() == 0.0 {
        return f64::INFINITY;
    }
    let adj = cofactor(h).transpose();
    transfer_sq(h, xi, xj) + transfer_hom_sq(&(adj * hom(xj)), xi)
}

/// Sampson (first-order geometric) error of a correspondence under the homography `H`,
/// squared.
///
/// With `x_i = (u, v, 1)`, `x_j = (u', v', 1)` and `h_k` the rows of `H`, the two independent
/// components of `x_j × H x_i` are `c = (v' h_3·x_i − h_2·x_i, h_1·x_i − u' h_3·x_i)`; with
/// `J = ∂c/∂(u, v, u', v')` (2×4) the error is `cᵀ (J Jᵀ)⁻¹ c`. It is exact for affine `H`
/// (then `c` is linear in the points: `rᵀ (I + A Aᵀ)⁻¹ r` with `r = x_j − A x_i − t`), and
/// for `H = I` it is `‖x_j − x_i‖² / 2` (each point moves half way).
///
/// `0` on exact correspondences; `+∞` when `J Jᵀ` is singular but `c ≠ 0` (only for
/// degenerate `H`, for example when `x_i` maps to infinity and `H` is not affine there).
#[inline]
pub fn sampson_homography_sq(h: &Mat3, xi: &Vec2, xj: &Vec2) -> f64 {
    sampson_homography_scaled_sq(h, xi, xj, (1.0, 1.0))
}

/// [`sampson_homography_sq`] of points given in rescaled coordinates `x' = s x + c` (per
/// image), measured in the units of the original ones: `cᵀ (J D² Jᵀ)⁻¹ c` with `J` the
/// Jacobian in the rescaled coordinates and `D = diag(s_i, s_i, s_j, s_j)`, for
/// `scales_sq = (s_i², s_j²)` (see [`sampson_fundamental_scaled_sq`]).
#[inline]
pub fn sampson_homography_scaled_sq(h: &Mat3, xi: &Vec2, xj: &Vec2, (si2, sj2): (f64, f64)) -> f64 {
    let hx = h * hom(xi);
    let (up, vp) = (xj.x, xj.y);
    let c0 = vp * hx.z - hx.y;
    let c1 = hx.x - up * hx.z;
    if c0 == 0.0 && c1 == 0.0 {
        return 0.0;
    }
    // The rows of J over (u, v, u', v') are (j00, j01, 0, h_z) and (j10, j11, −h_z, 0).
    let (j00, j01) = (vp * h[(2, 0)] - h[(1, 0)], vp * h[(2, 1)] - h[(1, 1)]);
    let (j10, j11) = (h[(0, 0)] - up * h[(2, 0)], h[(0, 1)] - up * h[(2, 1)]);
    let w = hx.z * hx.z * sj2;
    // M = J D² Jᵀ = [[a, b], [b, d]]; cᵀ M⁻¹ c via the adjugate [[d, −b], [−b, a]].
    let a = si2 * (j00 * j00 + j01 * j01) + w;
    let b = si2 * (j00 * j10 + j01 * j11);
    let d = si2 * (j10 * j10 + j11 * j11) + w;
    let num = d * c0 * c0 - 2.0 * b * c0 * c1 + a * c1 * c1;
    let det = a * d - b * b;
    if det > 0.0 {
        num / det
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn scene(seed: u64, n: usize) -> (Vec<Vec2>, Vec<Vec2>, Mat3) {
        crate::estimate::fundamental::eight_point::tests::two_views(seed, n, 0.0)
    }

    /// The perturbations of a seed's trial: a stream of the seed apart from the scene's.
    fn perturbations(seed: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        rng
    }

    /// Unit normal of the line `l` in the image.
    fn unit_normal(l: &Vec3) -> Vec2 {
        Vec2::new(l.x, l.y).normalize()
    }

    /// Squared distance of `p` to the line `l`.
    fn line_dist_sq(l: &Vec3, p: &Vec2) -> f64 {
        l.dot(&hom(p)).powi(2) / (l.x * l.x + l.y * l.y)
    }

    /// The gold-standard cost under `F`: `min_{x̂_i} ‖x_i − x̂_i‖² + d²(x_j, F x̂_i)` (the best
    /// `x̂_j` is the foot of the perpendicular onto `F x̂_i`), by Gauss–Newton on x̂_i with a
    /// central-difference Jacobian.
    fn gold_standard_f(f: &Mat3, xi: &Vec2, xj: &Vec2) -> f64 {
        let res = |p: &Vec2| {
            let l = f * hom(p);
            let d = l.dot(&hom(xj)) / (l.x * l.x + l.y * l.y).sqrt();
            nalgebra::Vector3::new(xi.x - p.x, xi.y - p.y, d)
        };
        gauss_newton(res, *xi)
    }

    /// The gold-standard cost under `H`: `min_{x̂_i} ‖x_i − x̂_i‖² + ‖x_j − π(H x̂_i)‖²`.
    fn gold_standard_h(h: &Mat3, xi: &Vec2, xj: &Vec2) -> f64 {
        let res = |p: &Vec2| {
            let q = dehom(&(h * hom(p))).unwrap();
            nalgebra::Vector4::new(xi.x - p.x, xi.y - p.y, xj.x - q.x, xj.y - q.y)
        };
        gauss_newton(res, *xi)
    }

    fn gauss_newton<D: nalgebra::Dim + nalgebra::DimName>(
        res: impl Fn(&Vec2) -> nalgebra::OVector<f64, D>,
        start: Vec2,
    ) -> f64
    where
        nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<D>
            + nalgebra::allocator::Allocator<D, nalgebra::U2>
            + nalgebra::allocator::Allocator<nalgebra::U2, D>,
    {
        let mut p = start;
        let h = 1e-6;
        for _ in 0..50 {
            let r = res(&p);
            let dx = (res(&(p + Vec2::new(h, 0.0))) - res(&(p - Vec2::new(h, 0.0)))) / (2.0 * h);
            let dy = (res(&(p + Vec2::new(0.0, h))) - res(&(p - Vec2::new(0.0, h)))) / (2.0 * h);
            let mut j = nalgebra::OMatrix::<f64, D, nalgebra::U2>::zeros();
            j.set_column(0, &dx);
            j.set_column(1, &dy);
            let jt = j.transpose();
            let step = (&jt * &j).try_inverse().unwrap() * (jt * &r);
            p -= step;
            if step.norm() < 1e-13 {
                break;
            }
        }
        res(&p).norm_squared()
    }

    #[test]
    fn zero_on_exact_correspondences() {
        for seed in 0..50 {
            let (xi, xj, f) = scene(seed, 30);
            for (a, b) in xi.iter().zip(&xj) {
                let l = f * hom(a);
                let scale = (f * hom(a)).norm() * hom(b).norm();
                assert!(hom(b).dot(&(f * hom(a))).abs() < 1e-12 * scale);
                assert!(sampson_fundamental_sq(&f, a, b) < 1e-18);
                assert!(symmetric_epipolar_sq(&f, a, b) < 1e-18);
                assert!(line_dist_sq(&l, b) < 1e-18);
            }
            let h = Mat3::new(1.1, 0.05, 30.0, -0.02, 0.9, -12.0, 1e-4, -2e-4, 1.0);
            for a in &xi {
                let b = dehom(&(h * hom(a))).unwrap();
                assert!(transfer_sq(&h, a, &b) < 1e-18);
                assert!(symmetric_transfer_sq(&h, a, &b) < 1e-18);
                assert!(sampson_homography_sq(&h, a, &b) < 1e-18);
            }
        }
    }

    #[test]
    fn sampson_f_matches_the_gold_standard_to_first_order() {
        for seed in 0..50 {
            let (xi, xj, f) = scene(seed, 10);
            let mut rng = perturbations(seed);
            for (a, b) in xi.iter().zip(&xj) {
                // Move x_j off its epipolar line by 0.3 px (plus a shift along the line, which
                // changes nothing) and x_i by a random 0.2 px.
                let lj = f * hom(a);
                let n = unit_normal(&lj);
                let along = Vec2::new(-n.y, n.x);
                let bj = b + 0.3 * n + rng.random_range(-1.0..1.0) * along;
                let ai = a + Vec2::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
                let gold = gold_standard_f(&f, &ai, &bj);
                let s = sampson_fundamental_sq(&f, &ai, &bj);
                assert!(
                    gold > 1e-4,
                    "the perturbation must move off the epipolar variety"
                );
                assert!(
                    (s - gold).abs() < 1e-3 * gold,
                    "seed {seed}: Sampson {s} vs gold {gold}"
                );
                // Perturbing x_j alone: the one-sided distance is exactly the offset.
                assert!((line_dist_sq(&lj, &bj) - 0.09).abs() < 1e-9);
                let sym_one_sided = symmetric_epipolar_sq(&f, a, &bj);
                let other = line_dist_sq(&(f.transpose() * hom(&bj)), a);
                assert!((sym_one_sided - 0.09 - other).abs() < 1e-9 * sym_one_sided);
            }
        }
    }

    #[test]
    fn geometric_errors_are_invariant_to_scale_of_f_and_similarities() {
        for seed in 0..50 {
            let (xi, xj, f) = scene(seed, 10);
            // x' = s R x + d in both images: F' = A_j⁻ᵀ F A_i⁻¹; squared errors scale by s².
            let (s, th) = (3.5f64, 0.4f64);
            let a = Mat3::new(
                s * th.cos(),
                -s * th.sin(),
                100.0,
                s * th.sin(),
                s * th.cos(),
                -40.0,
                0.0,
                0.0,
                1.0,
            );
            let ainv = a.try_inverse().unwrap();
            let g = -42.0 * ainv.transpose() * f * ainv;
            let map = |p: &Vec2| dehom(&(a * hom(p))).unwrap();
            for (p, q) in xi.iter().zip(&xj) {
                let q = q + Vec2::new(0.7, -0.4);
                let (p2, q2) = (map(p), map(&q));
                for err in [sampson_fundamental_sq, symmetric_epipolar_sq] {
                    let (e1, e2) = (err(&f, p, &q), err(&g, &p2, &q2));
                    assert!((e2 - s * s * e1).abs() < 1e-9 * e2, "{e1} {e2}");
                }
            }
        }
    }

    #[test]
    fn homography_errors_have_their_closed_forms() {
        let xi = Vec2::new(120.0, -35.0);
        let d = Vec2::new(0.3, -0.8);
        // A translation: transfer is ‖δ‖² each way; Sampson splits δ between the images.
        let t = Mat3::new(1.0, 0.0, 5.0, 0.0, 1.0, -2.0, 0.0, 0.0, 1.0);
        let xj = xi + Vec2::new(5.0, -2.0) + d;
        assert!((transfer_sq(&t, &xi, &xj) - d.norm_squared()).abs() < 1e-12);
        assert!(
            (symmetric_transfer_sq(&(3.0 * t), &xi, &xj) - 2.0 * d.norm_squared()).abs() < 1e-12
        );
        assert!(
            (sampson_homography_sq(&(-2.0 * t), &xi, &xj) - d.norm_squared() / 2.0).abs() < 1e-12
        );
        // A general affinity: Sampson is the exact gold standard rᵀ (I + A Aᵀ)⁻¹ r.
        let a = nalgebra::Matrix2::new(1.3, -0.4, 0.2, 0.7);
        let tr = Vec2::new(-20.0, 14.0);
        let h = Mat3::new(
            a[(0, 0)],
            a[(0, 1)],
            tr.x,
            a[(1, 0)],
            a[(1, 1)],
            tr.y,
            0.0,
            0.0,
            1.0,
        );
        let r = xj - a * xi - tr;
        let m = nalgebra::Matrix2::identity() + a * a.transpose();
        let exact = r.dot(&(m.try_inverse().unwrap() * r));
        assert!((sampson_homography_sq(&h, &xi, &xj) - exact).abs() < 1e-12 * exact);
        assert!((gold_standard_h(&h, &xi, &xj) - exact).abs() < 1e-9 * exact);
        // A point mapped to infinity has an infinite transfer error.
        let p = Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
        assert_eq!(transfer_sq(&p, &Vec2::new(0.0, 3.0), &xj), f64::INFINITY);
        assert_eq!(
            symmetric_transfer_sq(&Mat3::zeros(), &xi, &xj),
            f64::INFINITY
        );
    }

    #[test]
    fn sampson_h_matches_the_gold_standard_for_a_projective_h() {
        for seed in 0..50 {
            let h = Mat3::new(1.1, 0.05, 30.0, -0.02, 0.9, -12.0, 4e-4, -3e-4, 1.0);
            let mut rng = perturbations(seed);
            for xi in scene(seed, 10).0 {
                let exact = dehom(&(h * hom(&xi))).unwrap();
                let d = Vec2::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
                let xj = exact + d;
                let gold = gold_standard_h(&h, &xi, &xj);
                let s = sampson_homography_sq(&h, &xi, &xj);
                assert!(
                    (s - gold).abs() < 1e-3 * gold,
                    "seed {seed}: Sampson {s} vs gold {gold}"
                );
                // Perturbing x_j only, the one-sided transfer error is exactly ‖δ‖².
                assert!((transfer_sq(&h, &xi, &xj) - d.norm_squared()).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn cofactor_gives_the_adjugate() {
        let m = Mat3::new(2.0, -1.0, 0.5, 0.3, 4.0, 1.0, -2.0, 0.7, 3.0);
        let adj = cofactor(&m).transpose();
        assert!((m * adj - Mat3::identity() * m.determinant()).norm() < 1e-12);
    }
}
